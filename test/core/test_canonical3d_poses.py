# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Stage 3 on stage-2 output: heatmap-frame mapping (mirroring), rays from K, left/right mirror."""

from __future__ import annotations

import numpy as np
import pytest

from ego2hands_ros.core.canonical3d import Canonical3DConfig, Canonical3DEstimator
from ego2hands_ros.core.canonical3d.model import Canonical3DNet
from ego2hands_ros.core.canonical3d.poses import heatmap_frame, predict_canonical
from ego2hands_ros.core.errors import InputError
from ego2hands_ros.core.geometry import heatmap_crop
from ego2hands_ros.core.types import CameraIntrinsics, HandPose2D, HandSide


def test_heatmap_frame_inverts_the_crop_and_falls_back_to_the_keypoint_box() -> None:
    kp = np.random.default_rng(0).uniform(100, 200, (21, 2))
    box = np.array([kp[:, 0].min(), kp[:, 1].min(), kp[:, 0].max() + 1, kp[:, 1].max() + 1])
    for side in (HandSide.LEFT, HandSide.RIGHT):
        ct = heatmap_crop(box, side, 1.25)
        uv, a = heatmap_frame(HandPose2D(side, kp, np.ones(21), crop_to_image=ct.crop_to_image))
        assert np.allclose(uv, ct.to_crop(kp)) and np.allclose(a, ct.crop_to_image)
        uv2, _ = heatmap_frame(HandPose2D(side, kp, np.ones(21)))
        assert np.allclose(uv2, uv)
    with pytest.raises(InputError, match="mirror left hands"):
        ct = heatmap_crop(box, HandSide.RIGHT, 1.25)
        heatmap_frame(HandPose2D(HandSide.LEFT, kp, np.ones(21), crop_to_image=ct.crop_to_image))
    with pytest.raises(InputError, match="fewer than 2"):
        heatmap_frame(HandPose2D(HandSide.RIGHT, kp, np.zeros(21)))


def test_left_hand_is_the_mirror_of_the_right() -> None:
    """A mirrored image of a right hand must give the mirrored canonical pose (x negated)."""
    torch = pytest.importorskip("torch")
    torch.manual_seed(0)
    est = Canonical3DEstimator(Canonical3DConfig(), net=Canonical3DNet())
    K = CameraIntrinsics(500.0, 500.0, 320.0, 240.0, 640, 480)
    rng = np.random.default_rng(1)
    kp = rng.uniform(250, 330, (21, 2))
    kp_m = kp.copy()
    kp_m[:, 0] = 2 * K.cx - kp[:, 0]  # the mirror image about the principal point

    def box(k: np.ndarray) -> np.ndarray:
        return np.array([k[:, 0].min(), k[:, 1].min(), k[:, 0].max(), k[:, 1].max()])

    right = HandPose2D(
        HandSide.RIGHT,
        kp,
        np.ones(21),
        crop_to_image=heatmap_crop(box(kp), HandSide.RIGHT, 1.25).crop_to_image,
    )
    left = HandPose2D(
        HandSide.LEFT,
        kp_m,
        np.ones(21),
        crop_to_image=heatmap_crop(box(kp_m), HandSide.LEFT, 1.25).crop_to_image,
    )
    r, lft = predict_canonical(est, [right, left], K)
    np.testing.assert_allclose(lft.joints[:, 0], -r.joints[:, 0], atol=1e-4)
    np.testing.assert_allclose(lft.joints[:, 1:], r.joints[:, 1:], atol=1e-4)
