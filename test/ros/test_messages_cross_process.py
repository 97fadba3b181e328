# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Every ego2hands_msgs type published by one process arrives intact in another (real rclpy)."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("ego2hands_msgs.msg")

pytestmark = pytest.mark.ros


def test_all_custom_types_cross_process() -> None:
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from .sample_messages import build_all

    expected = build_all()
    child = subprocess.Popen(
        [sys.executable, str(Path(__file__).with_name("pub_child.py"))],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("e2h_test_subscriber", context=ctx)
    got: dict = {}
    try:
        qos = QoSProfile(
            depth=10,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        for topic, msg in expected.items():
            node.create_subscription(
                type(msg), topic, lambda m, t=topic: got.setdefault(t, m), qos
            )
        from rclpy.executors import SingleThreadedExecutor

        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        deadline = time.monotonic() + 25
        while len(got) < len(expected) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.1)
    finally:
        child.kill()
        out, err = child.communicate(timeout=10)
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    missing = sorted(set(expected) - set(got))
    assert not missing, f"never received {missing}; child stderr: {err[-2000:]}"
    from rclpy.serialization import deserialize_message, serialize_message

    for topic, msg in expected.items():
        # float32 fields hold Python floats locally; compare with the float32-rounded local copy
        local = deserialize_message(serialize_message(msg), type(msg))
        assert got[topic] == local, f"{topic} differs after transport"
    # and the decoded content survives the round trip through the converters
    from ego2hands_ros import msgconv

    seg = msgconv.segmentation_from_msg(got["/t/segmentation"])
    assert [d.side.name for d in seg] == ["LEFT", "RIGHT"]
    assert seg[0].mask.sum() == 255 * 250 and seg[1].mask.sum() == 255 * 375
    tr = msgconv.tracks_from_msg(got["/t/tracks"])[0]
    assert tr.track_id == 7 and tr.state == "tracking" and tr.joints.shape == (21, 3)
