# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Hand frames on /tf: TFMessage's type hash, wrist and keypoint frames, decoding as Jazzy does.

tf2_msgs/TFMessage (built at install time where no wheel exists) with the same type hash as ROS 2
Jazzy's, wrist frames under the image frame_id, optional keypoint frames, and a message from the
node decoded with the standard Jazzy type definitions (rosbags' typestore).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest

from ego2hands_ros import msgconv
from ego2hands_ros.core.types import CameraIntrinsics, HandSide

if TYPE_CHECKING:
    from ego2hands_ros.core.manofit import HandFitResult

K = CameraIntrinsics(400.0, 400.0, 320.0, 240.0, 640, 480)


@pytest.fixture(scope="module")
def results() -> list[HandFitResult]:
    """Fit one synthetic two-hand frame (known joints) with ManoFit."""
    from ego2hands_ros.core.handmodel.model import default_hand_model
    from ego2hands_ros.core.manofit import HandTracker
    from ego2hands_ros.core.manofit.synthetic import two_hand_sequence

    frame = two_hand_sequence(default_hand_model(), 1, K, seed=3, sigma_px=0.0, sigma_3d=0.0)[0]
    res = HandTracker().update(frame.observations, K, 1_000_000_000)
    assert len(res) == 2 and all(r.ok for r in res)
    return res


def _compose(tf: dict, frame: str, parent: str, p: np.ndarray) -> np.ndarray:
    """Express a point given in ``frame`` in the root frame, following the transforms up."""
    while frame != parent:
        t, q, up = tf[frame]
        p = msgconv._quat_matrix(q) @ p + t
        frame = up
    return p


def _as_dict(msg) -> dict:
    return {
        ts.child_frame_id: (
            np.array(
                [
                    ts.transform.translation.x,
                    ts.transform.translation.y,
                    ts.transform.translation.z,
                ]
            ),
            np.array(
                [
                    ts.transform.rotation.x,
                    ts.transform.rotation.y,
                    ts.transform.rotation.z,
                    ts.transform.rotation.w,
                ]
            ),
            ts.header.frame_id,
        )
        for ts in msg.transforms
    }


def test_tf_message_frames_and_joints(results: list[HandFitResult]) -> None:
    f = msgconv.RosbagsFactory()
    tracks = msgconv.tracks_msg(
        f, msgconv.header(f, 1_000_000_000, "camera_optical_frame"), results
    )
    wrists = msgconv.tf_message(f, tracks)
    assert {ts.child_frame_id for ts in wrists.transforms} == {"left_hand", "right_hand"}
    assert all(ts.header.frame_id == "camera_optical_frame" for ts in wrists.transforms)
    assert all(msgconv.stamp_ns(ts.header) == 1_000_000_000 for ts in wrists.transforms)
    full = _as_dict(msgconv.tf_message(f, tracks, prefix="robot1/", joints=True))
    assert len(full) == 2 * 22
    for r in results:
        names = msgconv.hand_frame_names(r.side, "robot1/")
        assert np.allclose(
            full[names[0]][0], r.joints[0], atol=1e-6
        )  # wrist frame origin = wrist joint
        for k, name in enumerate(names[1:]):
            assert full[name][2] == names[0]
            got = _compose(full, name, "camera_optical_frame", np.zeros(3))
            assert np.allclose(got, r.joints[k], atol=1e-5), (name, got, r.joints[k])


def test_tf_leaves_out_lost_failed_and_nan(results: list[HandFitResult]) -> None:
    import dataclasses

    f = msgconv.RosbagsFactory()
    bad = [
        dataclasses.replace(results[0], state="lost", ok=False),
        dataclasses.replace(results[1], joints=np.full((21, 3), np.nan)),
    ]
    tracks = msgconv.tracks_msg(f, msgconv.header(f, 5, "cam"), bad)
    assert msgconv.tf_message(f, tracks, joints=True).transforms == []


def _generated_hash() -> str:
    try:
        import tf2_msgs
    except ImportError:
        pytest.skip("tf2_msgs is not installed")
    share = Path(sys.prefix) / "share" / "tf2_msgs" / "msg" / "TFMessage.json"
    if not share.is_file():
        pytest.skip(f"{share} is absent (tf2_msgs from elsewhere: {tf2_msgs.__file__})")
    hashes = json.loads(share.read_text())["type_hashes"]
    return next(h["hash_string"] for h in hashes if h["type_name"] == "tf2_msgs/msg/TFMessage")


def test_type_hash_matches_jazzy() -> None:
    """The installed TFMessage's RIHS01 hash equals ROS 2 Jazzy's, so a real ROS graph matches /tf.

    rosbags' Jazzy typestore computes it from the upstream definitions.
    """
    from rosbags.typesys import Stores, get_typestore

    assert _generated_hash() == get_typestore(Stores.ROS2_JAZZY).hash_rihs01(
        "tf2_msgs/msg/TFMessage"
    )


@pytest.mark.ros
def test_node_publishes_wrist_frames_decodable_with_the_standard_type() -> None:
    pytest.importorskip("tf2_msgs")
    import time

    from ego2hands_msgs.msg import HandTracks
    from rclpy.parameter import Parameter
    from rclpy.serialization import serialize_message
    from rosbags.typesys import Stores, get_typestore
    from tf2_msgs.msg import TFMessage

    from ego2hands_ros.core.handmodel.model import default_hand_model
    from ego2hands_ros.core.manofit.synthetic import two_hand_sequence
    from ego2hands_ros.nodes.manofit_node import ManoFitNode

    from .node_harness import NodeHarness
    from .test_nodes_bad_input import K as K_TEST
    from .test_nodes_bad_input import MANOFIT_IN, _send_info, _send_pair, next_stamp

    frames = two_hand_sequence(default_hand_model(), 2, K_TEST, seed=3, sigma_px=0.0, sigma_3d=0.0)
    with NodeHarness(
        ManoFitNode,
        params={"publish_annotated": False},
        outputs={"hands/tracks": HandTracks, "/tf": TFMessage},
        namespace="/tf_test",
    ) as h:
        h.wait_connected(MANOFIT_IN)
        h.wait_matched(h.node.tf_pub)
        _send_info(h)
        while h.node.intrinsics is None:
            time.sleep(0.01)
        stamp = next_stamp()
        _send_pair(h, stamp, frames[0])
        assert h.wait_for("/tf", 1, timeout=30), dict(h.node.counts)
        msg = h.received["/tf"][-1]
        tracks = msgconv.tracks_from_msg(h.received["hands/tracks"][-1])
        # decode the bytes as a ROS 2 Jazzy graph would, with the upstream definition
        std = get_typestore(Stores.ROS2_JAZZY).deserialize_cdr(
            serialize_message(msg), "tf2_msgs/msg/TFMessage"
        )
        frames_std = {ts.child_frame_id: ts for ts in std.transforms}
        assert set(frames_std) == {"left_hand", "right_hand"}
        for t in tracks:
            ts = frames_std[msgconv.hand_frame_names(t.side)[0]]
            assert ts.header.frame_id == "cam" and msgconv.stamp_ns(ts.header) == stamp
            tr = ts.transform.translation
            assert np.allclose([tr.x, tr.y, tr.z], t.joints[0], atol=1e-6)
        # run-time switch: the keypoints too
        (res,) = h.node.set_parameters([Parameter("tf_joints", value=True)])
        assert res.successful
        n = h.count("/tf")
        _send_pair(h, next_stamp(), frames[1])
        assert h.wait_for("/tf", n + 1, timeout=30)
        assert len(h.received["/tf"][-1].transforms) == 2 * 22
        assert HandSide.LEFT in {t.side for t in tracks}
