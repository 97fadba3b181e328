# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Lifecycle (managed) nodes: the transitions, and weights that do not load.

``managed:=true`` waits unconfigured; configure loads the model, activate creates the
subscriptions, deactivate removes them, cleanup drops the model; weights that do not load make
configure fail (the node lives on), and an unmanaged node with them stops with one error line.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros

from ego2hands_msgs.msg import HandPoses2D, HandPoses3DCanonical  # noqa: E402
from lifecycle_msgs.msg import State, Transition  # noqa: E402
from lifecycle_msgs.srv import ChangeState, GetState  # noqa: E402

from ego2hands_ros import msgconv  # noqa: E402
from ego2hands_ros.core.types import HandPose2D, HandSide  # noqa: E402
from ego2hands_ros.nodes.canonical3d_node import Canonical3DNode  # noqa: E402

from .node_harness import NodeHarness  # noqa: E402
from .test_nodes_bad_input import F, K, hdr, next_stamp  # noqa: E402


def _call(h: NodeHarness, srv_type, name: str, request, timeout: float = 30.0):
    client = h.feeder.create_client(srv_type, name)
    assert client.wait_for_service(timeout_sec=10.0), name
    fut = client.call_async(request)
    deadline = time.monotonic() + timeout
    while not fut.done() and time.monotonic() < deadline:
        time.sleep(0.02)
    assert fut.done(), f"{name} did not answer"
    return fut.result()


def _state(h: NodeHarness, node: str) -> int:
    return _call(h, GetState, f"{node}/get_state", GetState.Request()).current_state.id


def _transition(h: NodeHarness, node: str, tid: int) -> bool:
    return _call(
        h, ChangeState, f"{node}/change_state", ChangeState.Request(transition=Transition(id=tid))
    ).success


def _poses(stamp: int):
    kp = np.random.default_rng(0).uniform(200, 300, (21, 2))
    return msgconv.poses2d_msg(
        F,
        hdr(stamp),
        [HandPose2D(HandSide.RIGHT, kp, np.ones(21), None, None, 0.9)],
        K.width,
        K.height,
    )


def _subscribers(h: NodeHarness, topic: str) -> int:
    return h.publisher(topic, HandPoses2D).get_subscription_count()


def _wait(cond, timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.05)
    return False


def test_managed_node_transitions() -> None:
    node = "/lc_test/canonical3d_node"
    with NodeHarness(
        Canonical3DNode,
        params={"managed": True},
        outputs={"hands/canonical3d": HandPoses3DCanonical},
        namespace="/lc_test",
    ) as h:
        assert _state(h, node) == State.PRIMARY_STATE_UNCONFIGURED
        assert h.node.estimator is None
        assert not _wait(
            lambda: _subscribers(h, "hands/poses2d") > 0, timeout=1.0
        ), "subscribed before activate"
        assert _transition(h, node, Transition.TRANSITION_CONFIGURE)
        assert _state(h, node) == State.PRIMARY_STATE_INACTIVE and h.node.estimator is not None
        assert _subscribers(h, "hands/poses2d") == 0
        assert _transition(h, node, Transition.TRANSITION_ACTIVATE)
        assert _state(h, node) == State.PRIMARY_STATE_ACTIVE
        assert _wait(lambda: _subscribers(h, "hands/poses2d") > 0)
        h.publish("hands/poses2d", HandPoses2D, _poses(next_stamp()))
        assert h.wait_for("hands/canonical3d", 1, timeout=30), dict(h.node.counts)
        assert _transition(h, node, Transition.TRANSITION_DEACTIVATE)
        assert _wait(
            lambda: _subscribers(h, "hands/poses2d") == 0
        ), "still subscribed after deactivate"
        assert _transition(h, node, Transition.TRANSITION_CLEANUP)
        assert _state(h, node) == State.PRIMARY_STATE_UNCONFIGURED and h.node.estimator is None


def test_configure_fails_on_bad_weights(tmp_path: Path) -> None:
    bad = tmp_path / "broken.pt"
    bad.write_bytes(b"not a checkpoint")
    node = "/lc_bad/canonical3d_node"
    with NodeHarness(
        Canonical3DNode, params={"managed": True, "weights": str(bad)}, namespace="/lc_bad"
    ) as h:
        assert not _transition(h, node, Transition.TRANSITION_CONFIGURE)
        assert _state(h, node) == State.PRIMARY_STATE_UNCONFIGURED  # the node lives on
        assert h.node.estimator is None


def test_unmanaged_bad_weights_is_one_error_line(tmp_path: Path) -> None:
    bad = tmp_path / "broken.pt"
    bad.write_bytes(b"not a checkpoint")
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "ego2hands_ros.nodes.canonical3d_node",
            "--ros-args",
            "-p",
            f"weights:={bad}",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    out = r.stdout + r.stderr
    assert r.returncode == 1 and "error: cannot start:" in out and str(bad) in out, out[-2000:]
    assert "Traceback" not in out, out[-2000:]
