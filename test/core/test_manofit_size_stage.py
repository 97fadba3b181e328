# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""ManoFit's size stage: a new hand's size from a fit whose 3D term is rotation-free (issue 9)."""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
import pytest
import torch

from ego2hands_ros.core.errors import InputError
from ego2hands_ros.core.handmodel.rotations import axis_angle_to_matrix_np
from ego2hands_ros.core.manofit import HandObservation, HandTracker, ManoFitConfig
from ego2hands_ros.core.manofit import lm
from ego2hands_ros.core.manofit.synthetic import two_hand_sequence
from ego2hands_ros.core.types import CameraIntrinsics

if TYPE_CHECKING:
    from ego2hands_ros.core.handmodel import HandModel
    from ego2hands_ros.core.manofit.synthetic import SyntheticFrame

torch.set_num_threads(1)
K = CameraIntrinsics.estimate(640, 480, 70.0)
OFF = ManoFitConfig(joint_offsets="none", fast_iters_size=0)


@pytest.fixture(scope="module")
def frames(model: HandModel) -> list[SyntheticFrame]:
    return two_hand_sequence(model, 3, K, seed=5, sigma_px=0.0, sigma_3d=0.0)


def _observations(f: SyntheticFrame, rot: np.ndarray) -> list[HandObservation]:
    """Exact 2D; the exact canonical pose turned by ``rot`` (a wrong global orientation)."""
    return [
        HandObservation(o.side, o.keypoints_2d, np.ones(21), o.canonical_3d @ rot.T, 0.99)
        for o in f.observations
    ]


def _fit(model: HandModel, cfg: ManoFitConfig, f: SyntheticFrame, rot: np.ndarray) -> list:
    return HandTracker(model, cfg).update(_observations(f, rot), K, f.stamp_ns)


def test_aligned_target_is_the_target_rotated_onto_the_fit() -> None:
    rng = np.random.default_rng(1)
    rel = rng.normal(size=(3, 21, 3))
    rel -= rel[:, 9:10]
    rots = axis_angle_to_matrix_np(rng.normal(0.0, 0.8, (3, 3)))
    target = np.einsum("bij,bkj->bki", rots, rel)  # rel, turned
    out = lm.aligned_target(target, rel)
    assert np.abs(out - rel).max() < 1e-9
    # a noisy target: a proper rotation of it (lengths kept, no mirror), and no worse than it
    noisy = target + rng.normal(0.0, 0.05, target.shape)
    out = lm.aligned_target(noisy, rel)
    assert np.allclose(np.linalg.norm(out, axis=-1), np.linalg.norm(noisy, axis=-1))
    assert np.all(np.sum((out - rel) ** 2, (1, 2)) < np.sum((noisy - rel) ** 2, (1, 2)))
    for a, b in zip(noisy, out):  # per hand: out = a @ rot, rot orthonormal with det +1
        rot = np.linalg.lstsq(a, b, rcond=None)[0]
        assert np.allclose(rot @ rot.T, np.eye(3)) and np.linalg.det(rot) > 0


def test_exact_input_keeps_the_size(model: HandModel, frames: list[SyntheticFrame]) -> None:
    for r in _fit(model, ManoFitConfig(joint_offsets="none"), frames[0], np.eye(3)):
        assert r.ok and abs(r.hand_scale - 1.0) < 0.01, r.hand_scale


@pytest.mark.parametrize("axis", [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0)])
def test_a_tilted_3d_input_no_longer_moves_the_depth(
    model: HandModel, frames: list[SyntheticFrame], axis: tuple[float, float, float]
) -> None:
    """The 3D input 15 degrees out of the image plane: its depth error is removed by the stage."""
    rot = axis_angle_to_matrix_np(np.radians(15.0) * np.array(axis))
    err_on, err_off = [], []
    for f in frames:
        for cfg, errs in ((ManoFitConfig(joint_offsets="none"), err_on), (OFF, err_off)):
            for r in _fit(model, cfg, f, rot):
                assert r.ok, r.message
                errs.append(abs(r.joints[9, 2] - f.joints_gt[r.side][9, 2]))
    assert max(err_on) < 0.004, err_on
    assert max(err_off) > 0.008 and max(err_on) < 0.5 * max(err_off), (err_on, err_off)


def test_the_size_is_measured_once_per_track(
    model: HandModel, frames: list[SyntheticFrame]
) -> None:
    """Measured when a hand appears; tracked frames keep it; sides and hands are unchanged."""
    rot = axis_angle_to_matrix_np(np.radians(15.0) * np.array([1.0, 0.0, 0.0]))
    on, off = HandTracker(model, ManoFitConfig(joint_offsets="none")), HandTracker(model, OFF)
    first: dict = {}
    for n, f in enumerate(frames):
        res_on = on.update(_observations(f, rot), K, f.stamp_ns)
        res_off = off.update(_observations(f, rot), K, f.stamp_ns)
        assert [(r.side, r.ok, r.track_id) for r in res_on] == [
            (r.side, r.ok, r.track_id) for r in res_off
        ]
        for r in res_on:
            assert r.state == ("new" if n == 0 else "tracking")
            first.setdefault(r.side, r.hand_scale)
            assert r.hand_scale == first[r.side] and r.hand_scale != 1.0
    assert all(tr.size.count == 1 for tr in on._tracks)


def test_2d_the_fit_cannot_explain_gives_no_size(
    model: HandModel, frames: list[SyntheticFrame]
) -> None:
    """Keypoints 6 % of the hand's size off at random: the copy's 2D RMS is above the limit."""
    rng = np.random.default_rng(0)
    rot = axis_angle_to_matrix_np(np.radians(15.0) * np.array([1.0, 0.0, 0.0]))
    obs = []
    for o in frames[0].observations:
        kp = o.keypoints_2d
        noise = rng.normal(0.0, 0.06 * np.linalg.norm(kp.max(0) - kp.min(0)), kp.shape)
        obs.append(HandObservation(o.side, kp + noise, np.ones(21), o.canonical_3d @ rot.T, 0.99))
    kept = HandTracker(model, ManoFitConfig(joint_offsets="none")).update(obs, K, 0)
    loose = HandTracker(model, ManoFitConfig(joint_offsets="none", size_max_rms_rel=10.0)).update(
        obs, K, 0
    )
    assert all(r.ok and r.hand_scale == 1.0 for r in kept)
    assert all(r.ok and r.hand_scale != 1.0 for r in loose)  # measured without the limit


def test_a_hand_without_3d_input_is_left_as_it_is(
    model: HandModel, frames: list[SyntheticFrame]
) -> None:
    f = frames[0]
    obs = [HandObservation(o.side, o.keypoints_2d, np.ones(21), None) for o in f.observations]
    for a, b in zip(
        HandTracker(model, ManoFitConfig(joint_offsets="none")).update(obs, K, 0),
        HandTracker(model, OFF).update(obs, K, 0),
    ):
        assert a.ok and a.hand_scale == 1.0 and np.array_equal(a.joints, b.joints)


@pytest.mark.parametrize(
    "kw",
    [
        {"fast_iters_size": -1},
        {"fast_iters_size": 5000},
        {"fast_w3d_size": -0.1},
        {"fast_w3d_size": float("nan")},
        {"size_max_rms_rel": 0.0},
        {"size_max_rms_rel": float("inf")},
    ],
)
def test_bad_size_stage_settings_are_rejected(kw: dict) -> None:
    with pytest.raises(InputError, match=next(iter(kw))):
        replace(ManoFitConfig(joint_offsets="none"), **kw)
