# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""ego2hands synth bag: write -> read round trip, argument errors, and the committed sample bag."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ego2hands_ros.bags.reader import BagReader
from ego2hands_ros.cli.main import main
from ego2hands_ros.cli.synth_bag import GT_TOPICS, write_synth_bag
from ego2hands_ros.msgconv import image_to_array

SAMPLE = Path(__file__).resolve().parents[1] / "bags" / "sample"
EXPECTED = {
    "/camera/image_raw": "sensor_msgs/msg/Image",
    "/camera/camera_info": "sensor_msgs/msg/CameraInfo",
    **GT_TOPICS,
}


def _check_bag(path: Path, frames: int, width: int, height: int) -> None:
    r = BagReader(path)
    assert {t: i.msgtype for t, i in r.topics.items()} == EXPECTED
    assert all(i.count == frames for i in r.topics.values())
    by_stamp: dict[int, dict] = {}
    for raw, msg in r.decoded():
        st = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        assert st == raw.log_time_ns
        assert msg.header.frame_id == "camera_optical_frame"
        by_stamp.setdefault(st, {})[raw.topic] = msg
    assert len(by_stamp) == frames
    n_hands = 0
    for msgs in by_stamp.values():
        assert set(msgs) == set(EXPECTED)
        img = image_to_array(msgs["/camera/image_raw"])
        assert img.shape == (height, width, 3)
        seg = msgs["/hands/gt/segmentation"]
        mask = image_to_array(seg.mask)
        assert mask.shape == (height, width)
        for det in seg.hands:
            ys, xs = np.nonzero(mask == det.mask_label)
            assert det.mask_label == det.side and xs.size > 0  # 1 = left, 2 = right in both
            np.testing.assert_allclose(det.box, [xs.min(), ys.min(), xs.max() + 1, ys.max() + 1])
        p2d = {h.side: h for h in msgs["/hands/gt/poses2d"].hands}
        assert set(p2d) == {d.side for d in seg.hands}
        for side, h in p2d.items():
            kp = np.asarray(h.keypoints).reshape(21, 2)
            vis = np.asarray(h.confidence) > 0.5
            label = side  # the mask labels equal the message side values (1 left, 2 right)
            rows, cols = np.floor(kp[vis, 1]).astype(int), np.floor(kp[vis, 0]).astype(int)
            assert np.all(mask[rows, cols] == label)
            assert h.heatmap_size == 0 and len(h.heatmaps) == 0 and not np.any(h.crop_to_image)
        tracks = msgs["/hands/gt/tracks"]
        assert tracks.model == "open" and sorted(t.side for t in tracks.hands) == [1, 2]
        K = np.asarray(msgs["/camera/camera_info"].k).reshape(3, 3)
        can = {
            h.side: np.asarray(h.joints).reshape(21, 3)
            for h in msgs["/hands/gt/canonical3d"].hands
        }
        for t in tracks.hands:
            j = np.array([[p.x, p.y, p.z] for p in t.joints])
            if t.side in p2d:
                uv = (j @ K.T)[:, :2] / j[:, 2:]
                np.testing.assert_allclose(
                    uv, np.asarray(p2d[t.side].keypoints).reshape(21, 2), atol=1e-3
                )
                c = (j - j[9]) / np.linalg.norm(j[0] - j[9])
                np.testing.assert_allclose(c, can[t.side], atol=1e-4)
                n_hands += 1
    assert n_hands > 0


def test_synth_bag_round_trip(tmp_path: Path) -> None:
    out = tmp_path / "synth"
    res = write_synth_bag(
        out, frames=4, width=160, height=120, seed=2, start_time_s=100.0, progress=False
    )
    assert res.frames == 4
    _check_bag(out, 4, 160, 120)
    first = next(BagReader(out).messages(["/camera/image_raw"]))
    assert first.log_time_ns == 100_000_000_000


def test_synth_bag_cli_and_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "b"
    assert (
        main(
            [
                "synth",
                "bag",
                "-o",
                str(out),
                "--frames",
                "2",
                "--size",
                "96x72",
                "--view",
                "third",
                "--start-time",
                "5",
                "--quiet",
            ]
        )
        == 0
    )
    assert "wrote" in capsys.readouterr().out
    assert (
        main(["synth", "bag", "-o", str(out), "--frames", "2", "--size", "96x72", "--quiet"]) == 1
    )
    assert "exists" in capsys.readouterr().err
    assert main(["synth", "bag", "-o", str(tmp_path / "c"), "--size", "640by480"]) == 1
    assert "--size must be WxH" in capsys.readouterr().err
    assert main(["synth", "bag", "-o", str(tmp_path / "c"), "--frames", "0"]) == 1
    assert "--frames must be >= 1" in capsys.readouterr().err
    assert main(["synth", "bag", "-o", str(tmp_path / "c"), "--background-kinds", "plaid"]) == 1
    assert "unknown background kind" in capsys.readouterr().err
    assert (
        main(["synth", "bag", "-o", str(tmp_path / "c"), "--backgrounds", str(tmp_path / "none")])
        == 1
    )
    assert "does not exist" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()


def test_committed_sample_bag() -> None:
    if not (SAMPLE / "metadata.yaml").is_file():
        pytest.skip("bags/sample is not present (make it with bags/make_sample_bag.py)")
    size = sum(f.stat().st_size for f in SAMPLE.rglob("*") if f.is_file())
    assert size < 4.5e6
    r = BagReader(SAMPLE)
    frames = r.topics["/camera/image_raw"].count
    assert frames >= 60
    _check_bag(SAMPLE, frames, 640, 480)
