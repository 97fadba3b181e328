# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""manofit_node with ``depth_topic``: good and bad aligned depth images.

A good depth image sets the root depth and the hand size; a missing, malformed, misregistered, NaN
or zero depth image is dropped (counted, warned) and the frame is fitted from colour alone, never a
crash.
"""

from __future__ import annotations

import itertools
import time
from typing import TYPE_CHECKING, Iterator

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros

from ego2hands_msgs.msg import HandPoses2D, HandPoses3DCanonical, HandTracks  # noqa: E402
from sensor_msgs.msg import CameraInfo, Image  # noqa: E402

from ego2hands_ros import msgconv  # noqa: E402
from ego2hands_ros.core.types import (  # noqa: E402
    CameraIntrinsics,
    HandPose2D,
    HandPose3DCanonical,
)

from .node_harness import NodeHarness  # noqa: E402

if TYPE_CHECKING:
    from std_msgs.msg import Header

    from ego2hands_ros.core.manofit.synthetic import SyntheticFrame

F = msgconv.RclpyFactory()
K = CameraIntrinsics(400.0, 400.0, 320.0, 240.0, 640, 480)
SIZE = 1.15  # the hands are 15 % larger (and farther) than the model's default: the same image
DEPTH = "camera/depth/image_raw"
_stamps = itertools.count(1_700_000_100_000_000_000, 33_000_000)


def hdr(stamp: int) -> Header:
    return msgconv.header(F, stamp, "cam")


@pytest.fixture(scope="module")
def frame() -> SyntheticFrame:
    from ego2hands_ros.core.handmodel.model import default_hand_model
    from ego2hands_ros.core.manofit.synthetic import two_hand_sequence

    return two_hand_sequence(default_hand_model(), 1, K, seed=3, sigma_px=0.0, sigma_3d=0.0)[0]


def depth_mm(frame: SyntheticFrame) -> np.ndarray:
    """16UC1 depth: a wall at 1.5 m, the skin 1 cm in front of each (SIZE-scaled) joint."""
    d = np.full((K.height, K.width), 1500, np.uint16)
    for o in frame.observations:
        g = SIZE * frame.joints_gt[o.side]
        for (u, v), z in zip(o.keypoints_2d, g[:, 2]):
            u, v = int(round(u)), int(round(v))
            d[max(v - 3, 0) : v + 4, max(u - 3, 0) : u + 4] = int(round((z - 0.01) * 1000))
    return d


def depth_msg(stamp: int, frame: SyntheticFrame, kind: str = "good") -> Image:
    mm = depth_mm(frame)
    if kind == "good":
        return msgconv.depth_image_msg(F, mm, hdr(stamp))
    if kind == "small":
        return msgconv.depth_image_msg(F, np.ascontiguousarray(mm[::2, ::2]), hdr(stamp))
    if kind == "zeros":
        return msgconv.depth_image_msg(F, np.zeros_like(mm), hdr(stamp))
    m = Image(header=hdr(stamp), height=K.height, width=K.width, is_bigendian=0)
    if kind == "nan":
        m.encoding, m.step = "32FC1", K.width * 4
        m.data = np.full((K.height, K.width), np.nan, np.float32).tobytes()
    elif kind == "rgb8":
        m.encoding, m.step, m.data = "rgb8", K.width * 3, bytes(K.width * K.height * 3)
    elif kind == "short":
        m.encoding, m.step, m.data = "16UC1", K.width * 2, bytes(100)
    return m


def send(h: NodeHarness, frame: SyntheticFrame, depth: str | None) -> int:
    stamp = next(_stamps)
    if depth is not None:
        h.publish(DEPTH, Image, depth_msg(stamp, frame, depth))
        deadline = time.monotonic() + 10.0  # a camera's depth comes long before stage 3's output
        while stamp not in h.node._depths and time.monotonic() < deadline:
            time.sleep(0.01)
    h.publish(
        "hands/canonical3d",
        HandPoses3DCanonical,
        msgconv.canonical_msg(
            F,
            hdr(stamp),
            [HandPose3DCanonical(o.side, o.canonical_3d, np.ones(21)) for o in frame.observations],
        ),
    )
    h.publish(
        "hands/poses2d",
        HandPoses2D,
        msgconv.poses2d_msg(
            F,
            hdr(stamp),
            [
                HandPose2D(o.side, o.keypoints_2d, np.ones(21), None, None, 0.9)
                for o in frame.observations
            ],
            K.width,
            K.height,
        ),
    )
    return stamp


def root_errors(h: NodeHarness, frame: SyntheticFrame, n_before: int) -> list[float]:
    assert h.wait_for("hands/tracks", n_before + 1, timeout=30), dict(h.node.counts)
    tracks = msgconv.tracks_from_msg(h.received["hands/tracks"][-1])
    assert len(tracks) == 2
    return [float(np.linalg.norm(t.joints[9] - SIZE * frame.joints_gt[t.side][9])) for t in tracks]


@pytest.fixture(scope="module")
def node(frame: SyntheticFrame) -> Iterator[NodeHarness]:
    from ego2hands_ros.nodes.manofit_node import ManoFitNode

    # max_gap_s 0: every frame a new fit
    params = {"publish_annotated": False, "depth_topic": DEPTH, "max_gap_s": 0.0}
    with NodeHarness(ManoFitNode, params=params, outputs={"hands/tracks": HandTracks}) as h:
        h.wait_connected(
            {
                "hands/poses2d": HandPoses2D,
                "hands/canonical3d": HandPoses3DCanonical,
                "camera/camera_info": CameraInfo,
                DEPTH: Image,
            }
        )
        info = msgconv.camera_info_msg(F, K, hdr(next(_stamps)))
        h.publish("camera/camera_info", CameraInfo, info)
        while h.node.intrinsics is None:
            pass
        yield h


def test_depth_sets_root_and_size(node: NodeHarness, frame: SyntheticFrame) -> None:
    n = node.count("hands/tracks")
    send(node, frame, "good")
    errs = root_errors(node, frame, n)
    assert max(errs) < 0.01, errs
    t = msgconv.tracks_from_msg(node.received["hands/tracks"][-1])
    assert all(abs(x.hand_scale - SIZE) < 0.05 for x in t), [x.hand_scale for x in t]


@pytest.mark.parametrize(
    "kind,reason",
    [
        ("small", "dropped_depth_size"),
        ("rgb8", "dropped_bad_depth"),
        ("short", "dropped_bad_depth"),
        (None, "dropped_no_depth"),
    ],
)
def test_bad_depth_is_dropped_and_the_frame_fitted_without(
    node: NodeHarness, frame: SyntheticFrame, kind: str | None, reason: str
) -> None:
    before = node.node.counts[reason]
    n = node.count("hands/tracks")
    send(node, frame, kind)
    errs = root_errors(node, frame, n)
    assert node.wait_counts(reason, before + 1), dict(node.node.counts)
    assert min(errs) > 0.03, errs  # the colour-only fit: the default size, 1/1.15 the depth


@pytest.mark.parametrize("kind", ["nan", "zeros"])
def test_depth_without_measurements_gives_the_colour_fit(
    node: NodeHarness, frame: SyntheticFrame, kind: str
) -> None:
    n = node.count("hands/tracks")
    send(node, frame, kind)
    errs = root_errors(node, frame, n)
    assert min(errs) > 0.03, errs
    send(node, frame, "good")  # still alive, and depth works again
    assert max(root_errors(node, frame, n + 1)) < 0.01
