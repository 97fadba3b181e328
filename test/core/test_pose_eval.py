# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Known-answer tests of the two-hand pose metrics."""

from __future__ import annotations

import numpy as np
import pytest

from ego2hands_ros.core.metrics.pose_eval import (
    ROOT,
    EvalThresholds,
    SequenceErrors,
    average_row,
    errors_2d,
    errors_3d_canonical,
    global_errors_cm,
    paper_table,
    pooled,
    root_errors,
    sequence_metrics,
)

TH = EvalThresholds()


def _hands(n: int = 4, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    j = rng.normal(0, 0.03, (n, 21, 3))
    j[..., 2] += 0.5
    return j


def test_perfect_predictions_give_auc_one_and_zero_epe() -> None:
    gt = _hands()
    kp = np.random.default_rng(1).uniform(0, 640, (4, 21, 2))
    se = SequenceErrors(
        "s",
        frames=2,
        gt_hands=4,
        detected_hands=4,
        errors_2d=errors_2d(kp, kp),
        errors_3d=errors_3d_canonical(gt, gt),
    )
    se.root_angle, se.root_radius = root_errors(gt[:, ROOT], gt[:, ROOT])
    se.global_cm = global_errors_cm(gt, gt)
    m = sequence_metrics(se, TH)
    for k in ("2d", "3d_canonical", "root_angle", "root_radius"):
        assert m.auc(k) == pytest.approx(1.0)
    assert m.epe_global_cm == pytest.approx(0.0, abs=1e-9)
    assert m.root_error_cm == pytest.approx(0.0, abs=1e-9)
    assert m.detection_rate == 1.0


def test_shifted_2d_keypoints_give_known_pck_and_auc() -> None:
    gt = np.zeros((2, 21, 2))
    pred = gt + [3.0, 4.0]  # 5 px error everywhere
    e = errors_2d(pred, gt)
    assert np.allclose(e, 5.0)
    m = sequence_metrics(SequenceErrors("s", errors_2d=e), TH).metrics["2d"]
    t = TH.thresholds("2d")
    assert np.all(m.curve[t >= 5.0] == 1.0) and np.all(m.curve[t < 5.0] == 0.0)
    assert m.auc == pytest.approx(0.75, abs=0.01)  # correct from 5 px of a 0..20 px range
    assert m.mean_error == pytest.approx(5.0)


def test_invisible_keypoints_do_not_count_and_missed_hands_are_wrong() -> None:
    gt = np.zeros((2, 21, 2))
    pred = gt.copy()
    pred[1] = np.nan  # second hand missed
    vis = np.ones((2, 21), bool)
    vis[0, :10] = False
    e = errors_2d(pred, gt, vis)
    assert np.isnan(e[0, :10]).all() and np.all(e[0, 10:] == 0) and np.isinf(e[1]).all()
    m = sequence_metrics(SequenceErrors("s", errors_2d=e), TH).metrics["2d"]
    assert m.count == 11 + 21
    assert m.auc == pytest.approx(11 / 32)
    assert m.mean_error == 0.0  # EPE over matched keypoints only


def test_nan_predictions_count_as_wrong_not_crash() -> None:
    gt = _hands(2)
    pred = gt.copy()
    pred[0, 3] = np.nan
    e = errors_3d_canonical(pred, gt)
    assert e.shape == (2, 20)
    assert np.isinf(e).sum() == 1
    a, r = root_errors(
        np.array([[np.nan, 0, 1.0], [0, 0, 1.0]]), np.array([[0, 0, 1.0], [0, 0, 1.0]])
    )
    assert np.isinf(a[0]) and np.isinf(r[0]) and a[1] == 0 and r[1] == 0


def test_root_spherical_errors_known_geometry() -> None:
    gt = np.array([[0.0, 0.0, 0.5], [0.0, 0.0, 0.5]])
    ang = np.radians(5.0)
    pred = np.array(
        [[0.5 * np.sin(ang), 0.0, 0.5 * np.cos(ang)], [0.0, 0.0, 0.53]]  # 5 deg off, same distance
    )  # on the ray, 3 cm farther
    a, r = root_errors(pred, gt)
    assert a == pytest.approx([5.0, 0.0], abs=1e-9)
    assert r == pytest.approx([0.0, 3.0], abs=1e-9)
    m = sequence_metrics(SequenceErrors("s", root_angle=a, root_radius=r), TH)
    assert m.auc("root_angle") == pytest.approx(0.5 * 1.0 + 0.5 * 0.5, abs=0.01)
    assert m.auc("root_radius") == pytest.approx(0.5 * 1.0 + 0.5 * 0.7, abs=0.01)


def test_global_epe_in_cm_and_3d_canonical_threshold_range() -> None:
    gt = _hands(3)
    pred = gt + np.array([0.02, 0.0, 0.0])  # 2 cm everywhere
    assert np.allclose(global_errors_cm(pred, gt), 2.0)
    c = np.zeros((1, 21, 3))
    c[0, :, 0] = np.arange(21)
    e = errors_3d_canonical(c + [0.5, 0, 0], c)
    m = sequence_metrics(SequenceErrors("s", errors_3d=e), TH).metrics["3d_canonical"]
    assert m.auc == pytest.approx(0.5, abs=0.01)


def test_average_row_is_mean_of_sequences_and_pooled_weights_hands() -> None:
    a = SequenceErrors("a", frames=1, gt_hands=2, detected_hands=2, errors_2d=np.zeros((2, 21)))
    b = SequenceErrors(
        "b",
        frames=1,
        gt_hands=2,
        detected_hands=1,
        errors_2d=np.vstack([np.zeros((1, 21)), np.full((1, 21), np.inf)]),
    )
    rows = [sequence_metrics(a), sequence_metrics(b)]
    avg = average_row(rows)
    assert rows[0].auc("2d") == pytest.approx(1.0) and rows[1].auc("2d") == pytest.approx(0.5)
    assert avg.auc("2d") == pytest.approx(0.75)
    assert avg.detection_rate == pytest.approx(0.75)
    c = SequenceErrors("c", gt_hands=2, detected_hands=0, errors_2d=np.full((2, 21), np.inf))
    p = pooled([a, c])
    assert p.auc("2d") == pytest.approx(0.5) and p.detection_rate == pytest.approx(0.5)
    table = paper_table(rows, avg)
    assert "| a |" in table and "**Average**" in table and "AUC_radius" in table


def test_metric_without_counted_items_reports_none() -> None:
    e = errors_2d(np.zeros((1, 21, 2)), np.zeros((1, 21, 2)), np.zeros((1, 21), bool))
    m = sequence_metrics(SequenceErrors("s", errors_2d=e))
    assert m.auc("2d") is None and m.metrics["2d"].count == 0
    assert m.auc("root_angle") is None
