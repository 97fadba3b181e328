# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Bags written by the project read back with its own reader, rosbags and mcap-ros2-support."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ego2hands_ros.bags import BagReader, BagWriter
from ego2hands_ros.core.errors import BagError


def test_reader_counts_and_times(small_bag: Path) -> None:
    r = BagReader(small_bag)
    assert r.message_count == 20
    assert r.topics["/camera/image_raw"].count == 10
    assert r.topics["/camera/image_raw"].msgtype == "sensor_msgs/msg/Image"
    assert r.start_ns == 100_000_000_000
    assert abs(r.duration_s - 0.9) < 1e-9
    # the bare .mcap inside reads the same
    assert BagReader(next(small_bag.glob("*.mcap"))).message_count == 20


def test_rosbags_reads_project_bag(small_bag: Path) -> None:
    from rosbags.rosbag2 import Reader

    from ego2hands_ros.bags import get_typestore

    store = get_typestore()
    with Reader(small_bag) as reader:
        msgs = [
            (c.topic, t, store.deserialize_cdr(raw, c.msgtype)) for c, t, raw in reader.messages()
        ]
    imgs = [m for topic, _, m in msgs if topic == "/camera/image_raw"]
    assert len(imgs) == 10 and imgs[0].width == 64 and imgs[0].encoding == "rgb8"
    assert all(m.header.stamp.sec == 100 + (i // 10) for i, m in enumerate(imgs))


def test_mcap_ros2_reads_project_bag(small_bag: Path) -> None:
    from mcap_ros2.reader import read_ros2_messages

    msgs = list(read_ros2_messages(str(next(small_bag.glob("*.mcap")))))
    assert len(msgs) == 20
    info = [m.ros_msg for m in msgs if m.channel.topic == "/camera/camera_info"]
    assert list(info[0].k) == [50.0, 0.0, 32.0, 0.0, 50.0, 24.0, 0.0, 0.0, 1.0]


def test_custom_types_roundtrip_through_bag(tmp_path: Path) -> None:
    from ego2hands_ros import msgconv
    from ego2hands_ros.core.types import HandPose2D, HandSide

    f = msgconv.RosbagsFactory()
    rng = np.random.default_rng(1)
    kp = rng.uniform(0, 100, (21, 2))
    hm = rng.uniform(0, 1, (21, 56, 56)).astype(np.float32)
    pose = HandPose2D(
        HandSide.LEFT, kp, np.ones(21), hm, np.array([[1.0, 0, 5], [0, 1.0, 7]]), 0.9
    )
    msg = msgconv.poses2d_msg(f, msgconv.header(f, 123, "cam"), [pose], 640, 480)
    with BagWriter(tmp_path / "b") as w:
        w.write("/hands/poses2d", 123, msg, msgtype="ego2hands_msgs/msg/HandPoses2D")
    ((raw, back),) = list(BagReader(tmp_path / "b").decoded())
    got = msgconv.poses2d_from_msg(back)[0]
    assert got.side == HandSide.LEFT
    np.testing.assert_allclose(got.keypoints, kp, rtol=1e-6)
    np.testing.assert_array_equal(got.heatmaps, hm)
    from mcap_ros2.reader import read_ros2_messages

    (m,) = list(read_ros2_messages(str(next((tmp_path / "b").glob("*.mcap")))))
    assert m.ros_msg.hands[0].heatmap_size == 56


def test_writer_is_atomic_on_error(tmp_path: Path) -> None:
    out = tmp_path / "partial"
    with pytest.raises(RuntimeError):
        with BagWriter(out) as w:
            w.add_topic("/x", "std_msgs/msg/String")
            raise RuntimeError("boom")
    assert not out.exists()
    assert not list(tmp_path.iterdir()), "no partial output may stay behind"


def test_writer_refuses_existing_and_unknown(tmp_path: Path, small_bag: Path) -> None:
    with pytest.raises(BagError, match="exists already"):
        BagWriter(small_bag)
    with BagWriter(tmp_path / "u") as w:
        with pytest.raises(BagError, match="unknown message type"):
            w.add_topic("/x", "nope_msgs/msg/Nothing")


def test_reader_errors(tmp_path: Path, small_bag: Path) -> None:
    with pytest.raises(BagError, match="does not exist"):
        BagReader(tmp_path / "missing")
    (tmp_path / "empty_dir").mkdir()
    with pytest.raises(BagError, match="no metadata.yaml"):
        BagReader(tmp_path / "empty_dir")
    mcap = next(small_bag.glob("*.mcap"))
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    with pytest.raises(BagError, match="truncated or corrupt"):
        BagReader(cut)
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    with pytest.raises(BagError, match="truncated or corrupt"):
        BagReader(junk)
