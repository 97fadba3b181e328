# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""The wrist frame published with every track."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ego2hands_ros.core.geometry import wrist_frame
from ego2hands_ros.core.types import HandSide


def _hand(side: HandSide) -> np.ndarray:
    """Build a flat hand in the x-y plane, fingers along -y (up in the image), palm to camera.

    The palm faces the camera (-z).
    """
    j = np.zeros((21, 3))
    sign = 1.0 if side == HandSide.RIGHT else -1.0
    # a right hand held up with its palm towards the camera has its thumb on the image's right (+x)
    for k, x in zip((5, 9, 13, 17), (0.02, 0.0, -0.02, -0.04)):
        j[k] = [sign * x, -0.09, 0.5]
    j[:, 2] = 0.5
    return j


def test_wrist_frame_axes_both_sides() -> None:
    for side in (HandSide.RIGHT, HandSide.LEFT):
        j = _hand(side)
        pos, q = wrist_frame(j, side)
        np.testing.assert_allclose(pos, j[0])
        R = Rotation.from_quat(q).as_matrix()
        np.testing.assert_allclose(
            R @ [1, 0, 0], [0, -1, 0], atol=1e-9
        )  # x: towards the middle MCP
        # palm faces the camera, so the outward palm normal points at it (-z), for both sides
        np.testing.assert_allclose(R @ [0, 0, 1], [0, 0, -1], atol=1e-9)
        assert np.isclose(np.linalg.det(R), 1.0)


def test_wrist_frame_degenerate_is_identity() -> None:
    pos, q = wrist_frame(np.full((21, 3), np.nan), HandSide.LEFT)
    np.testing.assert_allclose(q, [0, 0, 0, 1])
    _, q = wrist_frame(np.zeros((21, 3)), HandSide.RIGHT)
    np.testing.assert_allclose(q, [0, 0, 0, 1])


def test_one_mirror_convention_for_crops_training_and_stage3() -> None:
    """A left hand's mirrored crop, the 3D-mirrored training crop and mirror_u all agree.

    That is: the stage-2 crop, the synthetic training crop of the 3D-mirrored hand and mirror_u of
    the unmirrored crop (u -> 56 - u about the crop centre 28).
    """
    import torch

    from ego2hands_ros.core.geometry import HEATMAP_SIZE, mirror_u, square_crop_transform
    from ego2hands_ros.core.synth.heatmaps import crop_keypoints

    rng = np.random.default_rng(0)
    pts = rng.uniform(100, 300, (21, 2))
    box = np.r_[pts.min(0), pts.max(0)]
    plain = square_crop_transform(box, HEATMAP_SIZE, 1.5).to_crop(pts)
    mirrored = square_crop_transform(box, HEATMAP_SIZE, 1.5, mirror=True).to_crop(pts)
    np.testing.assert_allclose(mirrored[:, 0], mirror_u(plain[:, 0]), atol=1e-9)
    np.testing.assert_allclose(mirrored[:, 1], plain[:, 1], atol=1e-9)
    # training: mirroring in 3D (x -> -x) and projecting is mirroring the image about the optical
    # axis; the crop of the mirrored points is mirror_u of the crop of the originals
    uvn = torch.as_tensor(rng.uniform(-0.3, 0.3, (1, 21, 2)))
    scale, shift = torch.full((1,), 1.5, dtype=uvn.dtype), torch.zeros(1, 2, dtype=uvn.dtype)
    a = crop_keypoints(uvn, HEATMAP_SIZE, scale, shift).numpy()[0]
    b = crop_keypoints(
        uvn * torch.tensor([-1.0, 1.0], dtype=uvn.dtype), HEATMAP_SIZE, scale, shift
    ).numpy()[0]
    np.testing.assert_allclose(b[:, 0], mirror_u(a[:, 0]), atol=1e-9)
