# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Open hand model: forward kinematics, Jacobian, mirroring, limits and regulariser."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pytest
import torch

from ego2hands_ros.core.errors import InputError
from ego2hands_ros.core.handmodel import HandModelOutput
from ego2hands_ros.core.handmodel.limits import (
    FREE_AXES_NP,
    POSE_LOWER,
    POSE_MEAN,
    POSE_REG_WEIGHTS,
    POSE_UPPER,
    clamp_pose,
    pose_regularizer,
)
from ego2hands_ros.core.handmodel.rotations import (
    axis_angle_to_matrix,
    axis_angle_to_matrix_np,
    matrix_to_axis_angle_np,
    wrap_axis_angle_np,
)
from ego2hands_ros.core.joints import FINGERS

if TYPE_CHECKING:
    from ego2hands_ros.core.handmodel import HandModel


def _params(b: int, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    return (
        torch.randn(b, 10, generator=g) * 0.5,
        torch.randn(b, 45, generator=g) * 0.3,
        torch.randn(b, 3, generator=g),
        torch.randn(b, 3, generator=g),
    )


def test_rest_pose_geometry(model: HandModel) -> None:
    z = torch.zeros(1, 3)
    out = model(torch.zeros(1, 10), torch.zeros(1, 45), z, z)
    assert isinstance(out, HandModelOutput) and out.vertices is None and model.faces is None
    j = out.joints[0].numpy()
    assert j.shape == (21, 3)
    assert np.allclose(j[0], 0.0)
    assert abs(np.linalg.norm(j[9] - j[0]) - 0.090) < 1e-6  # key bone 9 cm
    # fingers point along -x, thumb on the +z side (right hand)
    for chain in FINGERS[1:]:
        assert j[chain[3], 0] < j[chain[0], 0] - 0.05
    assert j[4, 2] > j[20, 2] + 0.1
    # hand length wrist -> middle tip about 18-19 cm (adult mean)
    assert 0.17 < np.linalg.norm(j[12]) < 0.20


def test_numpy_and_torch_kinematics_agree(model: HandModel) -> None:
    sh, po, go, tr = _params(3)
    out = model(sh, po, go, tr).joints.double().numpy()
    for i in range(3):
        kin = model.kinematics_np(sh[i].double().numpy())
        x = torch.cat([go[i], po[i], tr[i]]).double().numpy()[None]
        j, _ = kin.forward(x, jacobian=False)
        assert np.abs(j[0] - out[i]).max() < 1e-6


def test_analytic_jacobian_matches_finite_differences(model: HandModel) -> None:
    sh, po, go, tr = _params(1, seed=3)
    kin = model.kinematics_np(sh[0].double().numpy())
    x = torch.cat([go[0], po[0], tr[0]]).double().numpy()[None]
    _, jac = kin.forward(x)
    eps = 1e-6
    fd = np.zeros_like(jac)
    for i in range(51):
        xp, xm = x.copy(), x.copy()
        xp[0, i] += eps
        xm[0, i] -= eps
        fd[..., i] = (kin.forward(xp, False)[0] - kin.forward(xm, False)[0]) / (2 * eps)
    assert np.abs(jac - fd).max() < 1e-6


def test_flexion_curls_fingers_towards_palm(model: HandModel) -> None:
    z = torch.zeros(1, 3)
    pose = torch.zeros(1, 45)
    for n in (1, 2, 3):  # index MCP, PIP, DIP flexion (z axis)
        pose[0, (n - 1) * 3 + 2] = 1.0
    j = model(torch.zeros(1, 10), pose, z, z).joints[0].numpy()
    # the palm faces -y: a curled index tip moves to -y and back towards the wrist
    assert j[8, 1] < -0.03 and j[8, 0] > -0.12
    # thumb flexion (negative y at the MCP and IP) moves the tip across the palm (to -z and -y)
    base = clamp_pose(torch.zeros(1, 45))
    pose = base.clone()
    pose[0, 13 * 3 + 1] = -0.7
    pose[0, 14 * 3 + 1] = -1.0
    j2 = model(torch.zeros(1, 10), pose, z, z).joints[0].numpy()
    j0 = model(torch.zeros(1, 10), base, z, z).joints[0].numpy()
    assert j2[4, 2] < j0[4, 2] - 0.03 and j2[4, 1] < j0[4, 1] - 0.01


def test_left_hand_is_mirror_image(model: HandModel) -> None:
    sh, po, go, tr = _params(4, seed=1)
    right = model(sh, po, go, tr).joints
    left = model(sh, po, go, tr, is_left=True).joints
    assert torch.allclose(left[..., 0], -right[..., 0]) and torch.allclose(
        left[..., 1:], right[..., 1:]
    )
    mixed = model(sh, po, go, tr, is_left=torch.tensor([True, False, True, False])).joints
    assert torch.allclose(mixed[0], left[0]) and torch.allclose(mixed[1], right[1])


def test_shape_scales_bones(model: HandModel) -> None:
    z = torch.zeros(1, 3)
    shape = torch.zeros(1, 10)
    shape[0, 0] = 2.0
    j = model(shape, torch.zeros(1, 45), z, z).joints[0].numpy()
    assert abs(np.linalg.norm(j[9]) - 0.090 * 1.10) < 1e-6
    assert abs(model.key_bone_length(shape[0].numpy()) - 0.099) < 1e-6
    shape = torch.zeros(1, 10)
    shape[0, 5] = 2.0  # middle finger length only
    j1 = model(shape, torch.zeros(1, 45), z, z).joints[0].numpy()
    j0 = model(torch.zeros(1, 10), torch.zeros(1, 45), z, z).joints[0].numpy()
    assert (
        np.allclose(j1[:9], j0[:9])
        and np.linalg.norm(j1[12] - j1[9]) > np.linalg.norm(j0[12] - j0[9]) * 1.09
    )


def test_gradients_flow(model: HandModel) -> None:
    sh, po, go, tr = _params(2)
    po.requires_grad_(True)
    go.requires_grad_(True)
    model(sh, po, go, tr).joints.sum().backward()
    assert torch.isfinite(po.grad).all() and po.grad.abs().sum() > 0 and go.grad.abs().sum() > 0
    # differentiable at the zero pose too (no NaN from the axis-angle norm)
    p0 = torch.zeros(1, 45, requires_grad=True)
    model(torch.zeros(1, 10), p0, torch.zeros(1, 3), torch.zeros(1, 3)).joints.sum().backward()
    assert torch.isfinite(p0.grad).all()


def test_bad_shapes_raise(model: HandModel) -> None:
    with pytest.raises(InputError, match="pose must have shape"):
        model(torch.zeros(1, 10), torch.zeros(1, 44), torch.zeros(1, 3), torch.zeros(1, 3))


def test_limits_table() -> None:
    assert POSE_LOWER.shape == (45,) and (POSE_LOWER <= POSE_UPPER).all()
    # index MCP, pinky PIP, thumb CMC/IP as in the public code
    assert POSE_LOWER[0:3].tolist() == [-0.25, -0.5, -1.0] and POSE_UPPER[0:3].tolist() == [
        0.25,
        0.5,
        1.5,
    ]
    assert POSE_LOWER[21].item() == -1.0 and POSE_UPPER[21].item() == 1.0
    assert POSE_LOWER[36].item() == POSE_UPPER[36].item() == -0.5
    assert POSE_LOWER[44].item() == POSE_UPPER[44].item() == -0.5
    assert int(FREE_AXES_NP.sum()) == 25
    assert torch.allclose(POSE_MEAN, (POSE_LOWER + POSE_UPPER) / 2)


def test_clamp_and_regulariser() -> None:
    p = torch.full((2, 45), 3.0)
    c = clamp_pose(p)
    assert torch.allclose(c[0], POSE_UPPER)
    assert pose_regularizer(POSE_MEAN[None]).item() == 0.0
    q = POSE_MEAN.clone()[None]
    q[0, 0] += 0.1  # index MCP twist, weight 1e4
    q[0, 2] += 0.5  # index MCP flexion, weight 0
    assert abs(pose_regularizer(q).item() - 1e4 * 0.01) < 1e-2
    assert (
        POSE_REG_WEIGHTS[2].item() == 0.0
        and POSE_REG_WEIGHTS[1].item() == 0.0
        and POSE_REG_WEIGHTS[4].item() == 1e4
    )


def test_rotation_helpers_roundtrip() -> None:
    rng = np.random.default_rng(0)
    aa = rng.normal(size=(50, 3)) * 1.5
    aa[0] = [np.pi - 1e-9, 0, 0]
    aa[1] = 0.0
    r = axis_angle_to_matrix_np(aa)
    back = axis_angle_to_matrix_np(matrix_to_axis_angle_np(r))
    assert np.abs(back - r).max() < 1e-6
    assert np.abs(axis_angle_to_matrix(torch.tensor(aa)).numpy() - r).max() < 1e-6
    big = np.array([[0.0, 0.0, 2 * np.pi + 0.3]])
    w = wrap_axis_angle_np(big)
    assert np.linalg.norm(w) <= np.pi and np.allclose(
        axis_angle_to_matrix_np(w), axis_angle_to_matrix_np(big)
    )
