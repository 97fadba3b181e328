# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""A dataset's joint offsets: the moved skeleton, the estimate from residuals, the conversion."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from ego2hands_ros.core.errors import InputError
from ego2hands_ros.core.handmodel import default_hand_model
from ego2hands_ros.core.handmodel.limits import POSE_LOWER_NP, POSE_UPPER_NP
from ego2hands_ros.core.handmodel.rotations import axis_angle_to_matrix_np
from ego2hands_ros.core.manofit.offsets import (
    MAX_OFFSET_M,
    MIN_OFFSET_HANDS,
    clip_offsets,
    estimate_joint_offsets,
)
from ego2hands_ros.distributed import EngineConfig
from ego2hands_ros.evaluation import conversion as cv

K = np.array([[300.0, 0, 160], [0, 300.0, 120], [0, 0, 1]])
#: A convention: the wrist 6 mm towards the back of the hand, the index MCP 3 mm towards the
#: wrist, the ring MCP 2.5 mm towards the fingertips (metres, hand frame).
TRUE = np.zeros((6, 3))
TRUE[5] = [0.0, 0.006, 0.0]
TRUE[1] = [0.003, 0.0, 0.0]
TRUE[3] = [-0.0025, 0.0, 0.0]


def _params(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """Return a random plausible pose, orientation, translation and side."""
    rng = np.random.default_rng(seed)
    pose = rng.uniform(0.1, 0.4, 45) * (POSE_UPPER_NP - POSE_LOWER_NP) + POSE_LOWER_NP
    orient = np.array([1.2, 1.2, 1.2]) + rng.normal(0, 0.5, 3)
    transl = np.array([rng.uniform(-0.04, 0.04), rng.uniform(-0.03, 0.03), rng.uniform(0.4, 0.6)])
    return pose, orient, transl, bool(seed % 2)


def _joints(model, pose, orient, transl, left) -> np.ndarray:
    with torch.no_grad():
        j = model(
            torch.zeros(1, 10),
            torch.tensor(pose[None], dtype=torch.float32),
            torch.tensor(orient[None], dtype=torch.float32),
            torch.tensor(transl[None], dtype=torch.float32),
            is_left=left,
        ).joints[0]
    return j.double().numpy()


def _project(j: np.ndarray) -> np.ndarray:
    p = j @ K.T
    return p[:, :2] / p[:, 2:]


def test_offsets_move_whole_finger_chains_and_the_wrist() -> None:
    base = default_hand_model()
    assert np.allclose(
        base.with_joint_offsets(np.zeros((6, 3))).rest_joints_np(), base.rest_joints_np()
    )
    off = np.zeros((6, 3))
    off[1] = [0.002, -0.001, 0.003]  # the index chain
    off[5] = [0.0, 0.004, 0.0]  # the wrist
    moved = base.with_joint_offsets(off)
    for left in (False, True):
        pose, orient, transl, _ = _params(3)
        a, b = _joints(base, pose, orient, transl, left), _joints(
            moved, pose, orient, transl, left
        )
        rot = axis_angle_to_matrix_np(orient)
        mirror = np.diag([-1.0, 1.0, 1.0]) if left else np.eye(3)
        # relative to the middle MCP (the gauge; ``transl`` is the wrist's place, so moving the
        # wrist moves the rest of the hand the other way, which a fit's translation takes up)
        a, b = a - a[9], b - b[9]
        for j, g in ((5, 1), (6, 1), (8, 1), (0, 5)):
            assert np.allclose(b[j] - a[j], mirror @ rot @ off[g], atol=2e-6), (left, j)
        others = [j for j in range(21) if j not in (0, 5, 6, 7, 8)]
        assert np.allclose(a[others], b[others], atol=2e-6)
    # the uniform scale (shape 0) scales the moved skeleton, offsets included
    s = np.zeros(10)
    s[0] = 2.0
    assert np.allclose(moved.rest_joints_np(s), moved.rest_joints_np() * 1.1, atol=1e-7)


@pytest.mark.parametrize("bad", [np.zeros((5, 3)), np.full((6, 3), np.nan), "x"])
def test_bad_offsets_are_an_input_error(bad: object) -> None:
    with pytest.raises(InputError, match="joint offsets"):
        default_hand_model().with_joint_offsets(bad)


def test_mano_like_models_refuse_offsets() -> None:
    model = default_hand_model()
    model.has_mesh = True  # MANO's joints come from its mesh
    with pytest.raises(InputError, match="joints-only"):
        model.with_joint_offsets(np.zeros((6, 3)))


def test_clip_offsets_keeps_each_group_within_the_limit() -> None:
    off = np.zeros((6, 3))
    off[0] = [0.05, 0.0, 0.0]
    off[4] = [0.001, 0.0, 0.0]
    c = clip_offsets(off)
    assert np.isclose(np.linalg.norm(c[0]), MAX_OFFSET_M) and np.allclose(c[4], off[4])


def _residual_set(n: int, true: np.ndarray, fitted: np.ndarray | None = None) -> tuple:
    """Hands whose keypoints come from the moved skeleton, 'fitted' by the model's own.

    The 'fit' is the model's skeleton in the same pose, translated onto the true middle MCP (a
    fit's translation takes up a common shift).
    """
    base, moved = default_hand_model(), default_hand_model().with_joint_offsets(true)
    if fitted is not None:
        base = base.with_joint_offsets(fitted)
    rows = []
    for i in range(n):
        pose, orient, transl, left = _params(i)
        fit, truth = (_joints(m, pose, orient, transl, left) for m in (base, moved))
        rows.append((fit + truth[9] - fit[9], _project(truth), orient, left))
    joints, kp, orient, left = (np.stack(c) for c in zip(*rows))
    return joints, np.repeat(K[None], n, 0), kp, np.ones((n, 21), bool), orient, left


def test_estimate_recovers_a_convention_from_the_residuals_it_leaves() -> None:
    est = estimate_joint_offsets(*_residual_set(30, TRUE))
    assert est is not None and np.allclose(est[2], 0.0)  # the gauge
    # one step is damped by the ridge but points the true way; the rounds converge to it
    assert (est * TRUE).sum() / (TRUE * TRUE).sum() > 0.5, np.round(est * 1e3, 2)
    for _ in range(4):
        est = est + estimate_joint_offsets(*_residual_set(30, TRUE, est))
    assert np.abs(est - TRUE).max() < 0.1 * np.abs(TRUE).max(), np.round(est * 1e3, 2)
    # no convention, no offsets; unlabelled joints are left out
    j, k, kp, lab, o, left = _residual_set(12, np.zeros((6, 3)))
    assert np.abs(estimate_joint_offsets(j, k, kp, lab, o, left)).max() < 1e-5
    lab[:, 8] = False
    kp[:, 8] += 50.0  # an unlabelled joint's garbage is ignored
    assert np.abs(estimate_joint_offsets(j, k, kp, lab, o, left)).max() < 1e-5


def test_estimate_needs_enough_hands_and_consistent_arrays() -> None:
    j, k, kp, lab, o, left = _residual_set(MIN_OFFSET_HANDS, TRUE)
    assert estimate_joint_offsets(j[:-1], k[:-1], kp[:-1], lab[:-1], o[:-1], left[:-1]) is None
    lab[0, 0] = False  # no key bone: that hand is not used
    assert estimate_joint_offsets(j, k, kp, lab, o, left) is None
    with pytest.raises(InputError, match="shapes"):
        estimate_joint_offsets(j, k, kp[:, :20], lab, o, left)


def _dataset(n: int, noise: float, true: np.ndarray = TRUE) -> cv.LoadResult:
    """Make n hands of the moved skeleton: exact 2D, canonical poses with noise (key bones)."""
    moved = default_hand_model().with_joint_offsets(true)
    loaded = cv.LoadResult()
    for i in range(n):
        pose, orient, transl, left = _params(200 + i)
        j = _joints(moved, pose, orient, transl, left)
        inst = cv.Instance(
            f"h{i}", "left" if left else "right", _project(j), np.ones(21), K, 320, 240
        )
        c = j - j[9]
        rng = np.random.default_rng(500 + i)
        inst.canonical = c / np.linalg.norm(c[0]) + rng.normal(0, noise, (21, 3))
        inst.joints_gt = j
        loaded.instances.append(inst)
    return loaded


def _epe(folder: Path, loaded: cv.LoadResult) -> float:
    err = cv.ground_truth_errors(list(cv.read_records(folder).values()), loaded.instances)
    return err["accepted"]["epe_cm"]


def _both(tmp_path: Path, loaded: cv.LoadResult) -> tuple[float, float, dict]:
    """Convert without and with the calibration: (EPE off, EPE on, the calibrated prior)."""
    engine = EngineConfig(workers=0)
    base = cv.ConversionConfig(canonical="given", chunk_size=8, dataset_offset_rounds=0)
    cal = cv.ConversionConfig(canonical="given", chunk_size=8)
    assert cal.dataset_offset_rounds == 3
    cv.convert(loaded, tmp_path / "off", base, engine, progress=False, review=False)
    s = cv.convert(loaded, tmp_path / "on", cal, engine, progress=False, review=False)
    prior = json.loads((tmp_path / "on" / cv.PRIOR).read_text())
    assert s["dataset_prior"]["id"] == prior["id"]
    assert "offsets_m" not in json.loads((tmp_path / "off" / cv.PRIOR).read_text())
    # a rerun converts nothing (every round resumes)
    assert cv.convert(loaded, tmp_path / "on", cal, engine, False, False)["converted_now"] == 0
    return _epe(tmp_path / "off", loaded), _epe(tmp_path / "on", loaded), prior


def test_conversion_calibrates_the_dataset_convention(tmp_path: Path) -> None:
    loaded = _dataset(24, 0.03)
    e_off, e_on, prior = _both(tmp_path, loaded)
    assert e_on < 0.85 * e_off, (e_off, e_on)  # measured 0.872 -> 0.674 cm
    assert [r["round"] for r in prior["offset_rounds"]] == [1, 2, 3]
    # rounds 1..2 are kept (resumable), the last is pass 2
    assert len(cv.read_records(tmp_path / "on" / cv.ROUNDS / "round2")) == 24
    # the components the shape space cannot take up point the true way (the rest trade off
    # with the fitted proportions and pose: the offsets are a means, the skeleton the end)
    est = np.asarray(prior["offsets_m"])
    assert est[5, 1] > 0.3 * TRUE[5, 1] and est[1, 0] > 0.3 * TRUE[1, 0], np.round(est * 1e3, 1)


def test_calibration_does_no_harm_without_a_convention(tmp_path: Path) -> None:
    loaded = _dataset(24, 0.03, np.zeros((6, 3)))
    e_off, e_on, _ = _both(tmp_path, loaded)
    assert e_on < 1.02 * e_off, (e_off, e_on)


def test_too_few_hands_skip_the_calibration(tmp_path: Path) -> None:
    loaded = _dataset(4, 0.03)
    cv.convert(
        loaded,
        tmp_path,
        cv.ConversionConfig(canonical="given"),
        EngineConfig(workers=0),
        False,
        False,
    )
    prior = json.loads((tmp_path / cv.PRIOR).read_text())
    assert "offsets_m" not in prior and "skipped" in prior["offset_rounds"][0]
    assert all(r["dataset_prior"] == prior["id"] for r in cv.read_records(tmp_path).values())


@pytest.mark.parametrize("bad", [-1, cv.MAX_OFFSET_ROUNDS + 1, 1.5])
def test_config_rejects_bad_round_counts(bad: object) -> None:
    with pytest.raises(InputError, match="dataset_offset_rounds"):
        cv.ConversionConfig(dataset_offset_rounds=bad)


def test_annotate_draws_a_conversion_with_its_offsets(tmp_path: Path) -> None:
    from ego2hands_ros.annotate.session import _conversion_model

    assert _conversion_model(tmp_path) is None  # no dataset prior
    (tmp_path / cv.PRIOR).write_text(json.dumps({"mean": [0] * 10, "offsets_m": TRUE.tolist()}))
    model = _conversion_model(tmp_path)
    moved = default_hand_model().with_joint_offsets(TRUE)
    assert np.allclose(model.rest_joints_np(), moved.rest_joints_np())
    (tmp_path / cv.PRIOR).write_text("{not json")
    with pytest.raises(InputError, match="dataset prior"):
        _conversion_model(tmp_path)
