# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""ManoFit: explicit hand size (hand_scale) and the robust 2D loss."""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
import pytest
import torch

from ego2hands_ros.core.errors import InputError
from ego2hands_ros.core.manofit import HandObservation, ManoFitConfig, fit_unsupervised
from ego2hands_ros.core.manofit.synthetic import two_hand_sequence
from ego2hands_ros.core.types import CameraIntrinsics

if TYPE_CHECKING:
    from ego2hands_ros.core.handmodel import HandModel
    from ego2hands_ros.core.manofit.synthetic import SyntheticFrame

torch.set_num_threads(1)
K = CameraIntrinsics.estimate(640, 480, 70.0)


@pytest.fixture(scope="module")
def frame(model: HandModel) -> SyntheticFrame:
    return two_hand_sequence(model, 1, K, seed=5, sigma_px=0.0, sigma_3d=0.0)[0]


def _scaled(frame, s: float) -> tuple[list[HandObservation], dict]:
    """Make the frame's hands ``s`` times larger and farther away (the same image).

    Scaled about the camera centre: the same image and canonical pose, another depth.
    """
    obs, gt = [], {}
    for o in frame.observations:
        gt[o.side] = s * frame.joints_gt[o.side]
        obs.append(HandObservation(o.side, K.project(gt[o.side]), np.ones(21), o.canonical_3d))
    return obs, gt


def test_kinematics_scale_jacobian_matches_finite_differences(model: HandModel) -> None:
    kin = model.kinematics_np()
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.normal(0, 0.4, (2, 48)), [[0.05, -0.02, 0.4], [0.1, 0.0, 0.6]]], 1)
    s = np.array([0.8, 1.25])
    j, jac = kin.forward(x, True, s)
    j1, _ = kin.forward(x, False)
    # offsets from the wrist (joint 0 = transl) scale; the wrist stays
    assert np.allclose(j - j[:, :1], s[:, None, None] * (j1 - j1[:, :1]))
    assert np.allclose(j[:, 0], x[:, 48:51])
    eps = 1e-6
    for c in (0, 5, 20, 49):
        xp = x.copy()
        xp[:, c] += eps
        num = (kin.forward(xp, False, s)[0] - j) / eps
        assert np.abs(num - jac[..., c]).max() < 1e-4


@pytest.mark.parametrize("solver", ["fast", "adam"])
def test_hand_scale_sets_the_depth(model: HandModel, frame: SyntheticFrame, solver: str) -> None:
    s = 1.15
    obs, gt = _scaled(frame, s)
    right = ManoFitConfig(joint_offsets="none", solver=solver, hand_scale=s)
    for r in fit_unsupervised(obs, K, model, right):
        assert r.ok, r.message
        assert np.linalg.norm(r.joints[9] - gt[r.side][9]) < 0.006
        assert abs(np.linalg.norm(r.joints[0] - r.joints[9]) / model.key_bone_length() - s) < 0.02
        assert r.hand_scale == s and r.residual_3d < 0.02
    # the default size puts the same image 1/1.15 as far away: a 13 % depth error
    for r in fit_unsupervised(obs, K, model, ManoFitConfig(joint_offsets="none", solver=solver)):
        z = gt[r.side][9, 2]
        assert r.joints[9, 2] < z * 0.93


def test_robust_2d_loss_resists_an_outlier_joint(model: HandModel, frame: SyntheticFrame) -> None:
    o = frame.observations[1]
    g = frame.joints_gt[o.side]
    bad = o.keypoints_2d.copy()
    bad[8] += [80.0, -60.0]  # the index tip 100 px off
    obs = [HandObservation(o.side, bad, np.ones(21), o.canonical_3d)]
    cfg = ManoFitConfig(joint_offsets="none")
    ls = fit_unsupervised(obs, K, model, cfg)[0]
    rb = fit_unsupervised(obs, K, model, replace(cfg, fast_robust_px=5.0))[0]
    others = [k for k in range(21) if k not in (7, 8)]
    e_ls = np.linalg.norm(ls.joints[others] - g[others], axis=1).mean()
    e_rb = np.linalg.norm(rb.joints[others] - g[others], axis=1).mean()
    assert e_rb < 0.7 * e_ls, (e_rb, e_ls)


@pytest.mark.parametrize(
    "kw",
    [
        {"hand_scale": 0.0},
        {"hand_scale": float("nan")},
        {"hand_scale": 3.0},
        {"fast_robust_px": -1.0},
        {"fast_robust_px": float("inf")},
    ],
)
def test_bad_size_and_robust_settings_are_rejected(kw: dict) -> None:
    with pytest.raises(InputError, match=next(iter(kw))):
        ManoFitConfig(**kw)
