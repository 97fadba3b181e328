# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands eval video``: stability figures on real footage, their definitions, bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ego2hands_ros.core.errors import BagError, InputError
from ego2hands_ros.core.types import CameraIntrinsics, HandSide
from ego2hands_ros.evaluation.video import (
    FrameRecord,
    Frames,
    _report,
    open_frames,
    stability_from_recording,
)

REPO = Path(__file__).resolve().parents[1]
L, R = HandSide.LEFT, HandSide.RIGHT


def _cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "ego2hands_ros.cli.main", "eval", "video", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def _clean_error(res: subprocess.CompletedProcess, needle: str) -> None:
    assert res.returncode == 1, res.stderr
    lines = res.stderr.strip().splitlines()
    assert lines and lines[-1].startswith("error: ") and needle in lines[-1], res.stderr
    assert "Traceback" not in res.stderr


def test_clip_that_does_not_decode(tmp_path: Path) -> None:
    bad = tmp_path / "broken.mp4"
    bad.write_bytes(b"\x00\x00\x00\x18ftypmp42" + bytes(200))
    _clean_error(_cli(str(bad)), "cannot decode")
    _clean_error(_cli(str(tmp_path / "missing.gif")), "does not exist")


def _gif(path: Path, frames: int = 6) -> Path:
    from PIL import Image

    rng = np.random.default_rng(0)
    imgs = [
        Image.fromarray(rng.integers(0, 255, (48, 64, 3), dtype=np.uint8)) for _ in range(frames)
    ]
    imgs[0].save(path, save_all=True, append_images=imgs[1:], duration=50)
    return path


def test_cut_off_gif_says_so(tmp_path: Path) -> None:
    """A GIF cut mid-file decodes its first frames; the report says the file ended early."""
    whole = _gif(tmp_path / "whole.gif")
    src = open_frames(whole)
    assert len(list(src.frames)) == 6 and src.notes == []
    data = whole.read_bytes()
    cut = tmp_path / "cut.gif"
    cut.write_bytes(data[: len(data) // 2])
    src = open_frames(cut)
    n = len(list(src.frames))
    assert 1 <= n < 6
    assert any("ends early" in note and f"{n} frame" in note for note in src.notes), src.notes
    # the bag packer carries the same warning to its CLI
    from ego2hands_ros.bags.video import PackOptions, pack_video

    res = pack_video(cut, tmp_path / "bag", PackOptions(fx=80.0), progress=False)
    assert res.frames == n and any("ends early" in note for note in res.notes)


def test_bag_without_images(tmp_path: Path) -> None:
    from ego2hands_ros.bags import BagWriter, messages

    out = tmp_path / "info_only"
    K = CameraIntrinsics(50.0, 50.0, 32.0, 24.0, 64, 48)
    with BagWriter(out) as w:
        w.add_topic("/camera/camera_info", "sensor_msgs/msg/CameraInfo")
        w.write("/camera/camera_info", 1, messages.camera_info(K, 1, "cam", store=w.store))
    with pytest.raises(BagError, match="no sensor_msgs/Image"):
        open_frames(out)
    _clean_error(_cli(str(out)), "no sensor_msgs/Image or CompressedImage")
    with pytest.raises(BagError, match="not a recorded pipeline run"):
        stability_from_recording(out)
    # the demo refuses it before starting any node, and writes nothing
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "ego2hands_ros.cli.main",
            "demo",
            "--bag",
            str(out),
            "-o",
            str(tmp_path / "demo"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    _clean_error(res, "nothing to play")
    assert not (tmp_path / "demo").exists()


def test_frames_of_changing_size(tmp_path: Path) -> None:
    import cv2

    folder = tmp_path / "frames"
    folder.mkdir()
    cv2.imwrite(str(folder / "a.png"), np.zeros((48, 64, 3), np.uint8))
    cv2.imwrite(str(folder / "b.png"), np.zeros((60, 64, 3), np.uint8))
    src = open_frames(folder)
    with pytest.raises(InputError, match="changing size"):
        list(src.frames)
    _clean_error(_cli(str(folder), "--no-progress"), "changing size")


def test_bad_arguments(tmp_path: Path) -> None:
    _clean_error(_cli(str(tmp_path), "--hfov", "0"), "--hfov")
    gif = _gif(tmp_path / "c.gif")
    _clean_error(_cli(str(gif), "--joint-offsets", str(tmp_path / "absent.json")), "joint offsets")


def _rec(n: int, hands: list[tuple[HandSide, int, float]]) -> FrameRecord:
    tracked = [
        (s, tid, "tracking", np.array([x / 1000, 0.0, 0.5]), np.array([x, 100.0]))
        for s, tid, x in hands
    ]
    mp = [(s, np.array([x, 100.0])) for s, _, x in hands]
    return FrameRecord(n, mp, tracked, {"tracks": 1.0}, {"tracks": 1.0})


def test_metric_definitions() -> None:
    K = CameraIntrinsics.estimate(640, 480)
    # two hands at x = 100 and 500 px; frame 3: sides swap; frame 5: ids swap; frame 6: one hand
    frames = [[(L, 1, 100), (R, 2, 500)]] * 3 + [[(R, 1, 100), (L, 2, 500)]]
    frames += [[(R, 1, 100), (L, 2, 500)], [(R, 2, 101), (L, 1, 501)], [(R, 2, 102)]]
    recs = [_rec(n, f) for n, f in enumerate(frames)]
    src = Frames("synthetic", "video", 30.0, iter(()))
    from ego2hands_ros.core.manofit import ManoFitConfig

    r = _report(src, recs, recs, ManoFitConfig(), K, (640, 480))
    assert r.frames == 7 and r.first_both_frame == 0
    assert r.side_swaps == 2 and r.mediapipe_side_swaps == 2  # frame 3 swaps both hands
    assert r.id_switches == 2 and r.track_ids == 2
    assert r.two_hand_fraction == pytest.approx(6 / 7)
    assert r.tracked_hands_fraction == {
        "0": 0.0,
        "1": pytest.approx(1 / 7),
        "2": pytest.approx(6 / 7),
    }
    # second differences of the wrists (mm): zero while still, the id switch at frame 5 shows up
    expected = np.sqrt(np.mean(np.square([0, 0, 0, 200.5, 0, 0, 0, 199.5, 200.0])))
    assert r.jitter_mm == pytest.approx(expected)


def test_committed_holoassist_bag() -> None:
    bag = REPO / "bags" / "holoassist"
    src = open_frames(bag)
    frames = list(src.frames)
    assert len(frames) == 100 and frames[0][1].shape == (338, 600, 3)
    assert src.intrinsics is not None and src.intrinsics.width == 600
    assert np.all(np.diff([s for s, _ in frames]) == 50_000_000)  # 20 fps
    text = (REPO / "bags" / "README.md").read_text()
    assert "HoloAssist" in text and "CDLA-Permissive-2.0" in text
    licence = (REPO / "bags" / "CDLA-Permissive-2.0.txt").read_text()
    assert "Community Data License Agreement" in licence


def test_rashult_tracks_two_hands_with_two_ids(footage: Path) -> None:
    """The issue's targets on the first 40 frames of a real egocentric clip."""
    clip = footage / "holoassist" / "rashult_20.gif"
    res = _cli(str(clip), "--json", "--max-frames", "40", "--no-progress")
    assert res.returncode == 0, res.stderr
    r = json.loads(res.stdout)
    assert r["track_ids"] <= 2 and r["side_swaps"] == 0 and r["id_switches"] == 0
    assert r["two_hand_fraction"] >= 0.97 and r["mediapipe_two_hand_fraction"] is not None
    assert r["jitter_mm"] < r["jitter_mm_unsmoothed"]
