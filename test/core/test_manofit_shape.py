# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""ManoFit's shape stage (core/manofit/shape.py).

Its Jacobian, recovery of a known non-default shape's bone proportions, the uniform scale it may
not change, and the one-shot fit with and without it.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ego2hands_ros.core.errors import InputError
from ego2hands_ros.core.handmodel import HandModel
from ego2hands_ros.core.joints import PARENTS
from ego2hands_ros.core.manofit import HandObservation, ManoFitConfig, fit_unsupervised
from ego2hands_ros.core.manofit import shape as sh
from ego2hands_ros.core.manofit.prepare import prepare
from ego2hands_ros.core.manofit.synthetic import _canonical, _joints, _motion
from ego2hands_ros.core.manofit.tracker import Solver
from ego2hands_ros.core.types import CameraIntrinsics, HandSide

torch.set_num_threads(1)
K = CameraIntrinsics.estimate(640, 480, 70.0)
# fingers longer, palm shorter and wider, thumb base moved: far from the default shape 0
TRUE_SHAPE = np.array([0.0, 1.0, 2.0, 0.5, 1.5, 0.0, -1.0, 0.0, -1.5, 0.5])


@pytest.fixture(scope="module")
def basis(model: HandModel) -> sh.ShapeBasis:
    return sh.ShapeBasis(model)


def _bone_ratios(basis: sh.ShapeBasis, shape: np.ndarray) -> np.ndarray:
    r = basis.rest(shape)
    bones = np.linalg.norm(r[1:] - r[[PARENTS[k] for k in range(1, 21)]], axis=-1)
    return bones / basis.key_bone(shape)


def _paper_epe(pred: np.ndarray, gt: np.ndarray) -> float:
    p = (pred - pred[9]) * (np.linalg.norm(gt[0] - gt[9]) / np.linalg.norm(pred[0] - pred[9]))
    return float(np.linalg.norm(p + gt[9] - gt, axis=-1).mean())


@pytest.fixture(scope="module")
def hands(model: HandModel) -> list[tuple[HandObservation, np.ndarray]]:
    """Return 12 hands of TRUE_SHAPE (both sides, varied poses), 1 px noise, near-exact 3D."""
    rng = np.random.default_rng(1)
    params = _motion(rng, np.arange(6) * 0.3, 1.0)
    joints = _joints(model, params, TRUE_SHAPE)
    out = []
    for side in (HandSide.LEFT, HandSide.RIGHT):
        for j in joints[side]:
            uv = K.project(j) + rng.normal(0, 1.0, (21, 2))
            can = _canonical(j) + rng.normal(0, 0.03, (21, 3))
            out.append((HandObservation(side, uv, np.ones(21), can), j))
    return out


def test_shape_jacobian_matches_finite_differences(
    model: HandModel, basis: sh.ShapeBasis, hands: list
) -> None:
    cfg = ManoFitConfig(joint_offsets="none")
    obs, j = hands[3]  # a left hand: parameters and prepared keypoints in mirrored geometry
    prep = prepare([obs], K, cfg)
    x = fit_unsupervised([obs], K, model, cfg)[0]
    xv = np.concatenate([x.global_orient, x.pose, x.transl])
    cols = np.flatnonzero(sh._FREE)
    space, _ = basis.proportion_space()
    s = np.array([0.3, -0.2, 0.5, 0.0, 0.0, 0.1, 0.0, 0.0, -0.4, 0.0])
    reg = Solver(model, cfg).reg_mean
    for w3d in (0.25, 0.0):
        args = (prep, 0, K, cfg, reg, float(prep.kb_px[0]), w3d, False)
        r, jx, joints, pb = sh._residual(basis, s, xv, args, 10.0, np.zeros(10), cols, True)
        dp = basis.joint_jacobian(xv, 1.0) @ space.T
        dt, dkb = sh._target_derivatives(basis, s, prep.canonical[0], space, pb.target)
        cols_s = sh.shape_columns(pb, jx, cols, joints, dp, dt, dkb, 10.0, space)

        def moved(d: np.ndarray) -> np.ndarray:
            return sh._residual(basis, s + 1e-6 * d, xv, args, 10.0, np.zeros(10), cols, False)[0]

        fd = np.stack([(moved(d) - r) / 1e-6 for d in space], 1)
        assert np.abs(cols_s - fd).max() < 1e-3 * np.abs(fd).max()


def test_proportion_space_leaves_out_the_scale(basis: sh.ShapeBasis) -> None:
    space, fixed = basis.proportion_space()
    # the open model's 10 directions span 9 (all fingers = the four fingers together); one of
    # those 9 scales the whole hand
    assert space.shape == (8, 10) and fixed.shape == (10, 2)
    np.testing.assert_allclose(space @ fixed, 0.0, atol=1e-12)
    d = basis.scale_direction()
    grow = basis.dirs @ d  # a uniform scaling of the rest skeleton
    ratio = grow[9, 0] / basis.template[9, 0]
    np.testing.assert_allclose(grow, basis.template * ratio, atol=1e-9)
    s = basis.with_scale_of(TRUE_SHAPE, np.zeros(10), fixed)
    np.testing.assert_allclose(fixed.T @ s, 0.0, atol=1e-12)
    np.testing.assert_allclose(space @ s, space @ TRUE_SHAPE, atol=1e-12)


def test_shape_fit_recovers_a_non_default_shape(
    model: HandModel, basis: sh.ShapeBasis, hands: list
) -> None:
    err_default = np.abs(_bone_ratios(basis, np.zeros(10)) - _bone_ratios(basis, TRUE_SHAPE))
    rows = {False: [], True: []}
    for fit_shape in (False, True):
        cfg = ManoFitConfig(joint_offsets="none", shape_fit=fit_shape)
        for obs, j in hands:
            r = fit_unsupervised([obs], K, model, cfg)[0]
            assert r.ok, r.message
            ratio_err = np.abs(_bone_ratios(basis, r.shape) - _bone_ratios(basis, TRUE_SHAPE))
            rows[fit_shape].append((_paper_epe(r.joints, j), ratio_err.mean()))
            if fit_shape:
                # the uniform scale one camera cannot measure stays the prior's (0)
                assert abs(basis.scale_direction() @ r.shape) < 1e-9
                assert r.residual_3d < 0.1
            else:
                np.testing.assert_array_equal(r.shape, 0.0)
    base, shaped = np.mean(rows[False], 0), np.mean(rows[True], 0)
    assert base[1] == pytest.approx(err_default.mean())
    # bone proportions: the error to the truth at least halved; joints: clearly better
    assert shaped[1] < 0.5 * base[1], (base, shaped)
    assert shaped[0] < 0.75 * base[0], (base, shaped)


def test_shape_fit_leaves_a_default_hand_near_shape_zero(
    model: HandModel, basis: sh.ShapeBasis
) -> None:
    rng = np.random.default_rng(5)
    params = _motion(rng, np.arange(3) * 0.4, 1.0)
    joints = _joints(model, params, np.zeros(10))
    cfg = ManoFitConfig(joint_offsets="none", shape_fit=True)
    for side in (HandSide.LEFT, HandSide.RIGHT):
        for j in joints[side]:
            obs = HandObservation(side, K.project(j), np.ones(21), _canonical(j))
            r = fit_unsupervised([obs], K, model, cfg)[0]
            assert r.ok
            drift = _bone_ratios(basis, r.shape) - _bone_ratios(basis, 0 * r.shape)
            assert np.abs(drift).max() < 0.03
            assert _paper_epe(r.joints, j) < 0.003


def test_shape_fit_without_canonical_and_bad_input(model: HandModel, hands: list) -> None:
    cfg = ManoFitConfig(joint_offsets="none", shape_fit=True)
    obs, j = hands[0]
    r = fit_unsupervised([HandObservation(obs.side, obs.keypoints_2d)], K, model, cfg)[0]
    assert r.ok and np.all(np.isfinite(r.shape)) and np.abs(r.shape).max() <= cfg.shape_max_abs
    bad = HandObservation(obs.side, np.full((21, 2), np.nan))
    res = fit_unsupervised([bad, obs], K, model, cfg)
    assert not res[0].ok and "valid 2D joints" in res[0].message
    assert res[1].ok and np.abs(res[1].shape).max() > 0.1


@pytest.mark.parametrize("solver", ["fast", "adam"])
def test_supervised_fit_keeps_a_given_shape(model: HandModel, hands: list, solver: str) -> None:
    from ego2hands_ros.core.manofit import fit_supervised

    obs, j = hands[8]
    cfg = ManoFitConfig(joint_offsets="none", shape_fit=True)
    start = fit_unsupervised([obs], K, model, cfg)[0]
    moved = start.transl + np.array([0.004, -0.003, 0.0])
    args = (
        obs,
        K,
        start.pose,
        start.global_orient,
        moved,
        model,
        ManoFitConfig(joint_offsets="none", solver=solver),
    )
    kept = fit_supervised(*args, shape=start.shape)
    np.testing.assert_array_equal(kept.shape, start.shape)
    default = fit_supervised(*args)
    np.testing.assert_array_equal(default.shape, 0.0)
    # the hand's own proportions explain its keypoints better than the default's
    assert kept.residual_2d_px < default.residual_2d_px
    assert kept.residual_2d_px < start.residual_2d_px + 1.0
    with pytest.raises(InputError, match="shape"):
        fit_supervised(*args, shape=[0.0] * 3)
