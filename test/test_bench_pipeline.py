# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""ego2hands bench pipeline: a bad --bag is one clear error; a tiny real run prints the JSON."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]


def _cli(*args: str, timeout: float) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.run(
        [sys.executable, "-m", "ego2hands_ros.cli.main", "bench", "pipeline", *args],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_missing_bag_is_one_error_line(tmp_path: Path) -> None:
    r = _cli("--bag", str(tmp_path / "nope"), "--quick", timeout=60)
    assert r.returncode == 1
    assert r.stderr.strip().splitlines()[-1].startswith("error: bag ")
    assert "Traceback" not in r.stderr


def test_bad_rate_rejected() -> None:
    r = _cli("--rate", "0", timeout=60)
    assert r.returncode == 1 and "--rate must be > 0" in r.stderr


@pytest.mark.parametrize(
    "args, what",
    [
        (("--rate", "nan"), "--rate must be finite"),
        (("--size", "640"), "--size must be WxH"),
        (("--size", "0x360"), "--size must be between"),
        (("--inprocess-frames", "-1"), "--inprocess-frames must be >= 0"),
        (("--frames", "0"), "--frames must be >= 1"),
    ],
)
def test_bad_arguments_rejected(args: tuple, what: str) -> None:
    r = _cli(*args, timeout=60)
    assert r.returncode == 1 and what in r.stderr and "Traceback" not in r.stderr


def test_bag_without_images_is_one_error_line(tmp_path: Path) -> None:
    bad = tmp_path / "not_a_bag.mcap"
    bad.write_bytes(b"this is not an MCAP file")
    r = _cli("--bag", str(bad), timeout=60)
    assert r.returncode == 1 and r.stderr.strip().splitlines()[-1].startswith("error: ")
    assert "Traceback" not in r.stderr


def test_real_default_input_is_two_hand_video(tmp_path: Path, footage: Path) -> None:
    """Without --bag the input is the HoloAssist clip at 640x360, looped; CompressedImage decodes.

    The clip is packed into a temporary bag when the committed one is absent, and looped forwards
    and backwards.
    """
    from ego2hands_ros.bench.pipeline import REAL_SIZE, default_input, load_frames

    bag, note = default_input(tmp_path)
    assert bag is not None and note.startswith("real egocentric two-hand video")
    frames, K, source = load_frames(bag, 150, REAL_SIZE, "pingpong")
    assert frames[0].shape == (360, 640, 3) and (K.width, K.height) == REAL_SIZE
    n = len(frames) // 2 + 1  # the clip's frames, then back without repeating the ends
    assert len(frames) == 2 * n - 2 and np.array_equal(frames[n], frames[n - 2])
    assert "forwards and backwards" in source
    # the same frames from a CompressedImage bag (as bags/holoassist stores them), resized with K
    from ego2hands_ros.bags.video import PackOptions, pack_video

    clip = footage / "holoassist" / "rashult_20.gif"
    out = tmp_path / "jpeg_bag"
    pack_video(
        clip, out, PackOptions(compressed="jpeg", max_frames=5, hfov_deg=60.0), progress=False
    )
    frames2, K2, _ = load_frames(out, 150, REAL_SIZE, "repeat")
    assert len(frames2) == 5 and frames2[0].shape == (360, 640, 3)
    assert K2.fx == pytest.approx(
        K.fx, rel=0.02
    )  # the same 60 degree field of view after the resize


@pytest.mark.slow
@pytest.mark.ros
def test_tiny_run_json(request: pytest.FixtureRequest) -> None:
    from ego2hands_ros.bench.pipeline import sample_bag_path

    if not sample_bag_path().is_dir():
        request.getfixturevalue("footage")  # the fallback input hands.jpg; skips without ../shared
    r = _cli(
        "--quick",
        "--seconds",
        "2",
        "--frames",
        "5",
        "--no-composed",
        "--inprocess-frames",
        "5",
        "--json",
        timeout=300,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    res = json.loads(r.stdout[r.stdout.index("{") :])
    for key in (
        "fps",
        "latency_p50_ms",
        "latency_p95_ms",
        "composed_fps",
        "mediapipe_fps",
        "drops",
        "stages_ms",
        "input",
        "load_average",
        "ratio_fps_mediapipe",
        "drop_fraction",
        "inprocess_ms_per_frame",
        "mediapipe_ms_per_frame",
        "hands_per_frame",
    ):
        assert key in res
    assert res["composed_fps"] is None  # skipped mode
    assert res["inprocess"]["frames"] == 5 and res["mediapipe"]["frames"] == 5  # the same frames
    assert res["inprocess_ms_per_frame"] > 0 and res["mediapipe_ms_per_frame"] > 0
    assert set(res["inprocess"]["steps_ms"]) >= {
        "segmentation",
        "poses2d_msg",
        "canonical3d",
        "manofit",
    }
    assert 0 <= res["drop_fraction"] <= 1 and 0 <= res["hands_per_frame"] <= 2
    assert res["sent"] > 0 and 0 <= res["drops"] <= res["sent"]
    assert res["fps"] > 0  # tracks came back through all four processes
    assert 0 < res["latency_p50_ms"] <= res["latency_p95_ms"]
    assert set(res["stages_ms"]) >= {"segmentation_node", "manofit_node"}
