# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""PCK (percentage of correct keypoints) curves and their normalised area under the curve.

The same functions serve 2D (pixels), 3D (key-bone units or mm) and root errors: they take
per-keypoint errors and a threshold range. AUC is the trapezoidal area under the PCK curve divided
by the range, so it lies in [0, 1].
"""

from __future__ import annotations

import numpy as np


def epe(pred: np.ndarray, gt: np.ndarray, valid: np.ndarray | None = None) -> np.ndarray:
    """Per-keypoint Euclidean errors.

    Parameters
    ----------
    pred, gt
        (..., K, D) arrays.
    valid
        optional (..., K) boolean mask; invalid entries come back as NaN.

    Returns
    -------
        (..., K) float64 errors.

    """
    d = np.linalg.norm(np.asarray(pred, float) - np.asarray(gt, float), axis=-1)
    if valid is not None:
        d = np.where(np.asarray(valid, bool), d, np.nan)
    return d


def pck_curve(errors: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
    """Return the fraction of (non-NaN) errors <= each threshold, (T,) float64.

    All-NaN input gives zeros.
    """
    e = np.asarray(errors, float).reshape(-1)
    e = e[~np.isnan(e)]
    t = np.asarray(thresholds, float)
    if e.size == 0:
        return np.zeros_like(t)
    e = np.sort(e)
    return np.searchsorted(e, t, side="right") / e.size


def auc(errors: np.ndarray, t_min: float, t_max: float, steps: int = 101) -> float:
    """Return the normalised area under the PCK curve over [t_min, t_max].

    Trapezoidal, with ``steps`` thresholds.
    """
    if not t_max > t_min:
        raise ValueError(f"need t_max > t_min, got {t_min}..{t_max}")
    t = np.linspace(t_min, t_max, steps)
    curve = pck_curve(errors, t)
    return (
        float(np.trapezoid(curve, t) / (t_max - t_min))
        if hasattr(np, "trapezoid")
        else float(np.trapz(curve, t) / (t_max - t_min))
    )
