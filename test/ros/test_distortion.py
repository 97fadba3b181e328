# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Lens distortion (CameraInfo D): pixel models, CameraInfo conversion, ManoFit through a lens.

Raw <-> ideal pixels for the three models, CameraInfo conversion, and ManoFit on keypoints seen by
a distorted synthetic camera: undistorted with D, the fit matches the ground truth; with D ignored
it does not.
"""

from __future__ import annotations

import numpy as np
import pytest

from ego2hands_ros import msgconv
from ego2hands_ros.core.errors import CalibrationError
from ego2hands_ros.core.geometry.distortion import Distortion
from ego2hands_ros.core.types import CameraIntrinsics

K = CameraIntrinsics(260.0, 260.0, 320.0, 240.0, 640, 480)  # wide angle: 102 degrees horizontal
#: hands moved off the optical axis (metres, camera frame), where a lens distorts most
OFFSET = np.array([0.12, 0.07, 0.0])
#: a wide-angle lens (barrel distortion, like a typical 100-degree webcam or head-mounted camera)
PLUMB_BOB = [-0.32, 0.12, 0.0008, -0.0012, -0.02]
MODELS = {
    "plumb_bob": PLUMB_BOB,
    "rational_polynomial": [-0.32, 0.12, 0.0008, -0.0012, -0.02, 0.01, 0.0, 0.0],
    "equidistant": [0.1, -0.05, 0.01, 0.0],
}


@pytest.mark.parametrize("model", list(MODELS))
def test_round_trip(model: str) -> None:
    d = Distortion.create(model, MODELS[model], K.K)
    uv = np.random.default_rng(0).uniform([20, 20], [620, 460], (200, 2))
    raw = d.distort(uv)
    assert np.abs(raw - uv).max() > 20.0, "the lens does nothing"
    assert np.allclose(d.undistort(raw), uv, atol=1e-4)
    uv[3] = np.nan
    assert np.isnan(d.undistort(uv)[3]).all() and np.isfinite(d.undistort(uv)[4]).all()


def test_create_checks() -> None:
    assert Distortion.create("plumb_bob", [0, 0, 0, 0, 0], K.K) is None
    assert Distortion.create("", [], K.K) is None  # a driver without calibration
    with pytest.raises(CalibrationError, match="not supported"):
        Distortion.create("kannala", [0.1], K.K)
    with pytest.raises(CalibrationError, match="has 8 coefficients, got 5"):
        Distortion.create("rational_polynomial", PLUMB_BOB, K.K)
    with pytest.raises(CalibrationError, match="finite"):
        Distortion.create("plumb_bob", [np.nan, 0, 0, 0, 0], K.K)


def test_camera_info_conversion() -> None:
    f = msgconv.RosbagsFactory()
    info = msgconv.camera_info_msg(f, K, msgconv.header(f, 0, "cam"))
    assert msgconv.camera_info_distortion(info) is None
    info.d = np.asarray(PLUMB_BOB)
    d = msgconv.camera_info_distortion(info)
    assert d.model == "plumb_bob" and np.allclose(d.K_matrix, K.K)
    info.p = np.array([380.0, 0, 330, 0, 0, 380, 250, 0, 0, 0, 1, 0])  # a rectified camera
    rect = msgconv.camera_info_rectified_intrinsics(info)
    assert (rect.fx, rect.cx, rect.cy) == (380.0, 330.0, 250.0)
    info.p = np.zeros(12)
    with pytest.raises(CalibrationError, match="no projection matrix"):
        msgconv.camera_info_rectified_intrinsics(info)


def _fit_errors(d_in_info: bool, seed: int = 5) -> tuple[float, float]:
    """Median global joint error (cm) of manofit_node on 3 frames seen through the PLUMB_BOB lens.

    Also the median keypoint displacement (px) the lens causes.
    """
    import time

    from ego2hands_msgs.msg import HandTracks
    from sensor_msgs.msg import CameraInfo

    from ego2hands_ros.core.handmodel.model import default_hand_model
    from ego2hands_ros.core.manofit.synthetic import two_hand_sequence
    from ego2hands_ros.core.types import HandPose2D, HandPose3DCanonical
    from ego2hands_ros.nodes.manofit_node import ManoFitNode

    from .node_harness import NodeHarness
    from .test_nodes_bad_input import F, MANOFIT_IN, hdr, next_stamp, publish_fit_inputs

    lens = Distortion.create("plumb_bob", PLUMB_BOB, K.K)
    frames = two_hand_sequence(default_hand_model(), 3, K, seed=seed, sigma_px=0.0, sigma_3d=0.0)
    errs, shift = [], []
    ns = "/dist_on" if d_in_info else "/dist_off"
    with NodeHarness(
        ManoFitNode,
        params={"publish_annotated": False, "publish_tf": False},
        outputs={"hands/tracks": HandTracks},
        namespace=ns,
    ) as h:
        h.wait_connected(MANOFIT_IN)
        info = msgconv.camera_info_msg(F, K, hdr(next_stamp()))
        if d_in_info:
            info.d = list(PLUMB_BOB)
        h.publish("camera/camera_info", CameraInfo, info)
        while h.node.intrinsics is None:
            time.sleep(0.01)
        assert (h.node.distortion is not None) == d_in_info
        for fr in frames:
            stamp = next_stamp()
            p2d, can = [], []
            for o in fr.observations:
                ideal = K.project(fr.joints_gt[o.side] + OFFSET)
                raw = lens.distort(ideal)  # what the distorted camera sees
                shift.append(float(np.median(np.linalg.norm(raw - ideal, axis=1))))
                p2d.append(HandPose2D(o.side, raw, np.ones(21), None, None, 0.9))
                can.append(HandPose3DCanonical(o.side, o.canonical_3d, np.ones(21)))
            n = h.count("hands/tracks")
            publish_fit_inputs(h, stamp, can, p2d)
            assert h.wait_for("hands/tracks", n + 1, timeout=30)
            for t in msgconv.tracks_from_msg(h.received["hands/tracks"][-1]):
                if t.ok:
                    err = np.linalg.norm(t.joints - (fr.joints_gt[t.side] + OFFSET), axis=1).mean()
                    errs.append(float(err) * 100)
    assert errs, "no hand fitted"
    return float(np.median(errs)), float(np.median(shift))


@pytest.mark.ros
def test_manofit_undistorts_keypoints() -> None:
    pytest.importorskip("rclpy")
    with_d, shift = _fit_errors(True)
    without_d, _ = _fit_errors(False)
    print(
        f"lens moves keypoints by {shift:.1f} px (median); global joint error {with_d:.2f} cm "
        "with D, "
        f"{without_d:.2f} cm with D ignored"
    )
    assert shift > 2.0
    assert with_d < 1.0, with_d
    assert without_d > 2 * with_d and without_d > 1.0, (with_d, without_d)
