# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Stage 3's blend of MediaPipe's image-landmark depth into its world landmarks (issue 9).

The landmark depth travels from stage 1 (HandDetection.landmark_depth) through stage 2
(HandPose2D.landmark_depth) and the messages to :func:`predict_canonical`, which mixes it into each
joint's depth with ``Canonical3DConfig.image_depth_weight``.
"""

from __future__ import annotations

import numpy as np
import pytest

from ego2hands_ros import msgconv
from ego2hands_ros.core.canonical3d import Canonical3DConfig, Canonical3DEstimator
from ego2hands_ros.core.canonical3d.model import Canonical3DNet
from ego2hands_ros.core.canonical3d.poses import predict_canonical
from ego2hands_ros.core.canonical3d.world import blend_image_depth, canonical_from_world
from ego2hands_ros.core.errors import InputError
from ego2hands_ros.core.geometry.lifting import lift_relative_depth
from ego2hands_ros.core.pose2d import heatmap_crop
from ego2hands_ros.core.types import CameraIntrinsics, HandDetection, HandPose2D, HandSide

K = CameraIntrinsics(500.0, 500.0, 320.0, 240.0, 640, 480)


def _hand(seed: int = 3) -> np.ndarray:
    """(21, 3) metres: a hand-sized random skeleton 0.5 m in front of the camera."""
    rng = np.random.default_rng(seed)
    j = rng.normal(0.0, 0.03, (21, 3))
    j[0] = [0.0, 0.06, 0.0]
    j[9] = [0.0, -0.02, 0.01]
    return j + [0.02, -0.01, 0.5]


def _observed(joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(keypoints px, relative depth px in x's scale, wrist 0) of camera-space joints."""
    uv = K.project(joints)
    z = joints[:, 2]
    return uv, (z - z[0]) * K.fx / z[9]


def test_blend_moves_only_the_depth_towards_the_image_pose() -> None:
    j = _hand()
    uv, d = _observed(j)
    image = lift_relative_depth(uv, d, K.K)
    world = canonical_from_world(j - j[9] + np.random.default_rng(1).normal(0, 0.004, (21, 3)))[0]
    for w in (0.0, 0.5, 1.0):
        got = blend_image_depth(world, uv, d, K.K, w)
        assert got.shape == (21, 3) and got.dtype == np.float32
        assert np.allclose(got[9], 0.0) and np.linalg.norm(got[0]) == pytest.approx(1.0, abs=1e-6)
    assert np.allclose(blend_image_depth(world, uv, d, K.K, 0.0), world, atol=1e-6)
    # weight 1: each joint's z is the image pose's (before renormalising, x and y the world's)
    one = blend_image_depth(world, uv, d, K.K, 1.0)
    raw = np.array(world, float)
    raw[:, 2] = image[:, 2]
    raw = raw - raw[9]
    assert np.allclose(one, raw / np.linalg.norm(raw[0]), atol=1e-5)
    half = blend_image_depth(world, uv, d, K.K, 0.5)
    # the image pose is exact here: its depth error is smaller than the noisy world pose's
    assert np.abs(half[:, 2] - image[:, 2]).mean() < np.abs(world[:, 2] - image[:, 2]).mean()


@pytest.mark.parametrize("w", [-0.1, 1.5, float("nan")])
def test_weight_outside_zero_one_is_an_input_error(w: float) -> None:
    j = _hand()
    uv, d = _observed(j)
    with pytest.raises(InputError, match="weight"):
        blend_image_depth(canonical_from_world(j)[0], uv, d, K.K, w)
    with pytest.raises(InputError, match="image_depth_weight"):
        Canonical3DConfig(image_depth_weight=w)


def test_unliftable_depth_is_an_input_error() -> None:
    j = _hand()
    uv, d = _observed(j)
    world = canonical_from_world(j)[0]
    bad = d.copy()
    bad[4] = -2 * K.fx  # a joint behind the camera
    for depth, match in ((bad, "behind"), (d[:20], "21"), (np.full(21, np.nan), "finite")):
        with pytest.raises(InputError, match=match):
            blend_image_depth(world, uv, depth, K.K, 0.5)


def _pose(j: np.ndarray, depth: np.ndarray | None) -> HandPose2D:
    uv, _ = _observed(j)
    box = np.array([uv[:, 0].min(), uv[:, 1].min(), uv[:, 0].max(), uv[:, 1].max()])
    return HandPose2D(
        HandSide.RIGHT,
        uv,
        np.ones(21),
        crop_to_image=heatmap_crop(box, HandSide.RIGHT, 1.25).crop_to_image,
        world_landmarks=j - j[9] + np.random.default_rng(2).normal(0, 0.004, (21, 3)),
        landmark_depth=depth,
    )


def test_predict_canonical_blends_the_depth_and_drops_what_it_cannot_use() -> None:
    pytest.importorskip("torch")
    j = _hand()
    _, d = _observed(j)
    est = Canonical3DEstimator(Canonical3DConfig(), net=Canonical3DNet())
    plain = predict_canonical(est, [_pose(j, None)], K)[0]
    blended = predict_canonical(est, [_pose(j, d)], K)[0]
    assert plain.source == blended.source == "mediapipe"
    truth = (j - j[9]) / np.linalg.norm(j[0] - j[9])
    assert (
        np.abs(blended.joints[:, 2] - truth[:, 2]).mean()
        < np.abs(plain.joints[:, 2] - truth[:, 2]).mean()
    )
    # weight 0, no K, or a depth that cannot be lifted: the world landmarks' pose as it is
    est0 = Canonical3DEstimator(Canonical3DConfig(image_depth_weight=0.0), net=Canonical3DNet())
    assert np.array_equal(predict_canonical(est0, [_pose(j, d)], K)[0].joints, plain.joints)
    no_k = predict_canonical(est, [_pose(j, d)], None)[0].joints
    assert np.array_equal(no_k, predict_canonical(est, [_pose(j, None)], None)[0].joints)
    bad = d.copy()
    bad[4] = -2 * K.fx
    assert np.array_equal(predict_canonical(est, [_pose(j, bad)], K)[0].joints, plain.joints)
    # fused blends the depth-blended MediaPipe pose
    fused_plain = predict_canonical(est, [_pose(j, None)], K, source="fused")[0].joints
    fused = predict_canonical(est, [_pose(j, d)], K, source="fused")[0].joints
    assert not np.allclose(fused, fused_plain)


@pytest.fixture(scope="module")
def factory() -> msgconv.RosbagsFactory:
    return msgconv.RosbagsFactory()


def test_landmark_depth_survives_both_messages(factory: msgconv.RosbagsFactory) -> None:
    j = _hand()
    uv, d = _observed(j)
    hdr = msgconv.header(factory, 5, "cam")
    det = HandDetection(
        HandSide.LEFT,
        np.array([200.0, 150.0, 300.0, 260.0]),
        0.9,
        keypoints=uv,
        keypoint_confidence=np.full(21, 0.9),
        world_landmarks=j - j[9],
        landmark_depth=d,
    )
    (back,) = msgconv.segmentation_from_msg(
        msgconv.segmentation_msg(factory, hdr, [det], 640, 480), with_masks=False
    )
    assert np.allclose(back.landmark_depth, d, atol=1e-3)
    none = msgconv.segmentation_from_msg(
        msgconv.segmentation_msg(
            factory,
            hdr,
            [HandDetection(HandSide.LEFT, det.box, 0.9)],
            640,
            480,
        ),
        with_masks=False,
    )
    assert none[0].landmark_depth is None
    pose = _pose(j, d)
    msg = msgconv.poses2d_msg(factory, hdr, [pose], 640, 480)
    (back2,) = msgconv.poses2d_from_msg(msg)
    assert np.allclose(back2.landmark_depth, d, atol=1e-3)
    # a depth of the wrong size or with NaN is an input error, not a silent wrong depth
    for values, match in (
        (np.ones(20, np.float32), "21"),
        (np.full(21, np.nan, np.float32), "NaN"),
    ):
        msg.hands[0].landmark_depth = values
        with pytest.raises(InputError, match=match):
            msgconv.poses2d_from_msg(msg)
