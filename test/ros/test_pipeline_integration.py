# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""The four stage nodes as separate processes on a bag, over DDS (restarts: test_node_restarts.py).

Bag: the committed sample bag bags/sample when it exists (rendered hands, ground truth on
/hands/gt/*), else 12 copies of ../shared/footage/tfjs_hands/hands.jpg (two real hands) at 640x480,
5 fps. canonical3d uses the committed default weights when present, else a random-init file (the
checks here are about the plumbing and the geometry of the outputs, not the 3D accuracy).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytestmark = [pytest.mark.ros, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "bags" / "sample"
DEFAULT_WEIGHTS = REPO / "ego2hands_ros" / "weights" / "canonical3d_ego.pt"
STAGE_TOPICS = ("/hands/segmentation", "/hands/poses2d", "/hands/canonical3d", "/hands/tracks")
#: median over hands of the per-hand median 2D keypoint error of /hands/poses2d vs the nearest
# /hands/gt/poses2d
#: hand (px). Matched by position, not side label: on the sample bag MediaPipe's handedness often
# disagrees with
#: the GT side (measured agreement 25-35%), which the print shows. Measured on bags/sample at rate
# 0.3:
#: median 13.4-27.0 px over 74-81 detected hands (of 168 GT hands; MediaPipe misses about half of
# them) in 3 runs.
GT_MEDIAN_PX = 40.0
#: playback rate: the 30 fps sample bag at full rate leaves ~1 frame in 6 on a loaded 2-core
# machine
RATE = 0.3


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "ego2hands_ros.cli.main", *args]


CAMERA_TOPICS = ("/camera/image_raw", "/camera/camera_info")


@pytest.fixture(scope="module")
def gt_bag() -> Path | None:
    return SAMPLE if SAMPLE.is_dir() else None


@pytest.fixture(scope="module")
def bag(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory, gt_bag: Path | None
) -> Path:
    """Write the sample bag's camera topics (GT compared from the original), else hands.jpg copies.

    Only the camera topics: ``ego2hands demo`` on a bag with /hands/gt/* waits forever for its
    recorder (see the report; the recorder's ready file needs every recorded topic in the graph
    before play starts).
    """
    if gt_bag is not None:
        from ego2hands_ros.bags import BagReader, BagWriter

        out = tmp_path_factory.mktemp("bag") / "sample_camera"
        r = BagReader(gt_bag)
        with BagWriter(out) as w:
            for t in CAMERA_TOPICS:
                w.add_topic(t, r.topics[t].msgtype)
            for m in r.messages(list(CAMERA_TOPICS)):
                w.write(m.topic, m.log_time_ns, m.data)
        return out
    footage = request.getfixturevalue("footage")
    src = footage / "tfjs_hands" / "hands.jpg"
    if not src.is_file():
        pytest.skip(f"{src} is absent")
    d = tmp_path_factory.mktemp("bag")
    for i in range(12):
        shutil.copy(src, d / f"frame{i:02d}.jpg")
    out = d / "bag"
    r = subprocess.run(
        _cli(
            "bag",
            "from-images",
            str(d),
            "-o",
            str(out),
            "--size",
            "640x480",
            "--fps",
            "5",
            "--frame-id",
            "cam_test",
            "--quiet",
        ),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    return out


@pytest.fixture(scope="module")
def weights(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if DEFAULT_WEIGHTS.is_file():
        return DEFAULT_WEIGHTS
    from ego2hands_ros.core.canonical3d.model import Canonical3DNet
    from ego2hands_ros.core.canonical3d.weights import save_weights

    path = tmp_path_factory.mktemp("w") / "random_ego.pt"
    save_weights(path, Canonical3DNet(), "ego")
    return path


def _by_stamp(bag: Path, topic: str) -> dict[int, object]:
    from ego2hands_ros.bags import BagReader
    from ego2hands_ros.msgconv import stamp_ns

    r = BagReader(bag)
    if topic not in r.topics:
        return {}
    return {stamp_ns(m.header): m for _, m in r.decoded([topic])}


def test_demo_processes_on_bag(
    bag: Path, gt_bag: Path | None, weights: Path, tmp_path: Path
) -> None:
    """Every stage publishes with the input images' stamps and frame_id; tracks are plausible.

    Tracks are finite and in front of the camera; with ground truth in the bag, 2D keypoints are
    within GT_MEDIAN_PX (median) of it.
    """
    from ego2hands_ros import msgconv

    out = tmp_path / "demo"
    r = subprocess.run(
        _cli(
            "demo",
            "--bag",
            str(bag),
            "-o",
            str(out),
            "--no-eval",
            "--rate",
            str(RATE),
            "-p",
            f"canonical3d_node:weights:={weights}",
        ),
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    rec = out / "outputs"
    images = _by_stamp(bag, "/camera/image_raw")
    frame_ids = {m.header.frame_id for m in images.values()}
    assert images
    for topic in STAGE_TOPICS:
        got = _by_stamp(rec, topic)
        assert got, f"{topic}: nothing recorded; stdout:\n{r.stdout}"
        assert set(got) <= set(images), f"{topic}: stamps that no input image had"
        # drops (stale frames on a loaded machine) are allowed, silence is not
        print(f"{topic}: {len(got)}/{len(images)} frames")
        assert len(got) >= min(5, len(images)), f"{topic}: only {len(got)}/{len(images)} frames"
        assert {m.header.frame_id for m in got.values()} <= frame_ids, topic
    poses = {s: msgconv.poses2d_from_msg(m) for s, m in _by_stamp(rec, "/hands/poses2d").items()}
    assert sum(len(p) for p in poses.values()) > 0, "no hand detected in any frame"
    states = []
    for m in _by_stamp(rec, "/hands/tracks").values():
        for t in msgconv.tracks_from_msg(m):
            states.append(t.state)
            assert np.all(np.isfinite(t.joints)), t
            if t.state in ("tracking", "new"):
                assert np.all(
                    t.joints[:, 2] > 0.05
                ), f"{t.state} joints behind the camera: {t.joints[:, 2]}"
    assert states, "no hand in /hands/tracks"
    print("track states:", {s: states.count(s) for s in set(states)})
    gt = _by_stamp(gt_bag, "/hands/gt/poses2d") if gt_bag is not None else {}
    if gt:
        err, same_side = _gt_errors(poses, gt)
        assert err.size, "no predicted hand on a frame with ground truth"
        med = float(np.median(err))
        print(
            f"2D vs GT: median {med:.2f} px over {err.size} hands (nearest GT hand), "
            f"side label agrees for {same_side.mean():.0%}"
        )
        assert med < GT_MEDIAN_PX, f"median 2D keypoint error {med:.1f} px"


def _gt_errors(poses: dict, gt: dict) -> tuple[np.ndarray, np.ndarray]:
    """Per predicted hand: median keypoint error (px) to the nearest GT hand; side agreement."""
    from ego2hands_ros import msgconv

    errs, same = [], []
    for s, m in gt.items():
        g = msgconv.poses2d_from_msg(m)
        for p in poses.get(s, []):
            d = [
                float(
                    np.median(
                        np.linalg.norm(
                            p.keypoints[h.confidence > 0] - h.keypoints[h.confidence > 0], axis=1
                        )
                    )
                )
                for h in g
            ]
            if d:
                k = int(np.argmin(d))
                errs.append(d[k])
                same.append(g[k].side == p.side)
    return np.array(errs), np.array(same, bool)
