# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Two-hand pose metrics of the paper's benchmark: 2D, 3D canonical, root PCK/AUC, global EPE.

The root metric is the spherical one.

Every ``*_errors`` function returns per-item errors with one convention that the PCK functions of
:mod:`.pck` understand:

* ``NaN``: the item does not count (no ground truth, e.g. an invisible 2D keypoint);
* ``inf``: the item counts and is wrong at every threshold (the hand was missed, or the prediction
  is NaN/inf);
* otherwise the finite error.

So a missed hand lowers PCK and AUC, and is left out of the EPE means (which are over matched
hands).

Thresholds (the paper gives none; ours, see docs/evaluation.md):

* 2D: pixels, 0..20 px;
* 3D canonical: key-bone units (middle-MCP centred, key bone = 1), 0..1.0 (as the paper's Table 2);
* root (middle MCP, joint 9) in spherical coordinates around the camera centre, following Lin et
  al. 2019: direction error = angle between the GT and predicted root rays, 0..10 degrees; distance
  error =
  |r_gt - r_pred|, 0..10 cm.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..joints import NUM_KEYPOINTS
from .pck import auc, pck_curve

ROOT = 9  # middle-finger MCP: the canonical frame's origin and the root of the spherical PCK

METRICS = ("2d", "3d_canonical", "root_angle", "root_radius")
METRIC_TITLES = {
    "2d": "2D PCK",
    "3d_canonical": "3D canonical PCK",
    "root_angle": "root direction PCK",
    "root_radius": "root distance PCK",
}
METRIC_UNITS = {
    "2d": "px",
    "3d_canonical": "key bones",
    "root_angle": "degrees",
    "root_radius": "cm",
}


@dataclass(frozen=True)
class EvalThresholds:
    """Threshold ranges ``(min, max)`` of the PCK curves (per metric) and their sample count."""

    pck2d_px: tuple[float, float] = (0.0, 20.0)
    pck3d_keybone: tuple[float, float] = (0.0, 1.0)
    root_angle_deg: tuple[float, float] = (0.0, 10.0)
    root_radius_cm: tuple[float, float] = (0.0, 10.0)
    steps: int = 101

    def range_of(self, metric: str) -> tuple[float, float]:
        return {
            "2d": self.pck2d_px,
            "3d_canonical": self.pck3d_keybone,
            "root_angle": self.root_angle_deg,
            "root_radius": self.root_radius_cm,
        }[metric]

    def thresholds(self, metric: str) -> np.ndarray:
        lo, hi = self.range_of(metric)
        return np.linspace(lo, hi, self.steps)


def _finalise(err: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Mark NaN where the item does not count, inf where it counts but the error is not finite."""
    err = np.asarray(err, float)
    counts = np.broadcast_to(np.asarray(counts, bool), err.shape)
    out = np.where(np.isfinite(err), err, np.inf)
    return np.where(counts, out, np.nan)


def keypoint_errors(
    pred: np.ndarray, gt: np.ndarray, valid: np.ndarray | None = None
) -> np.ndarray:
    """Per-keypoint Euclidean errors of matched-or-missed hands.

    Parameters
    ----------
    pred
        (N, K, D) predictions; a missed hand is a row of NaN.
    gt
        (N, K, D) ground truth.
    valid
        (N, K) bool, which GT keypoints count (default: those with finite GT).

    Returns
    -------
        (N, K) float64 errors with the module's NaN/inf convention.

    """
    p = np.asarray(pred, float)
    g = np.asarray(gt, float)
    if p.shape != g.shape:
        raise ValueError(f"pred and gt shapes differ: {p.shape} vs {g.shape}")
    ok = np.all(np.isfinite(g), axis=-1)
    if valid is not None:
        ok &= np.asarray(valid, bool)
    with np.errstate(invalid="ignore"):
        d = np.linalg.norm(p - g, axis=-1)
    return _finalise(d, ok)


def errors_2d(pred: np.ndarray, gt: np.ndarray, visible: np.ndarray | None = None) -> np.ndarray:
    """(N, 21, 2) pixel keypoints -> (N, 21) pixel errors over the visible GT keypoints."""
    return keypoint_errors(pred, gt, visible)


def errors_3d_canonical(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """Map (N, 21, 3) canonical joints (root-centred, key bone = 1) to (N, 20) key-bone errors.

    The root (joint 9) is 0 in both by construction and is left out, so it cannot inflate PCK.
    """
    keep = [j for j in range(NUM_KEYPOINTS) if j != ROOT]
    return keypoint_errors(np.asarray(pred, float)[:, keep], np.asarray(gt, float)[:, keep])


def spherical(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(..., 3) camera-frame points -> radius (...,) and unit ray direction (..., 3)."""
    p = np.asarray(points, float)
    r = np.linalg.norm(p, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = p / r[..., None]
    return r, u


def root_errors(pred_root: np.ndarray, gt_root: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Root spherical errors (Lin et al. 2019).

    Parameters
    ----------
    pred_root, gt_root
        (N, 3) metres, camera frame; a missed hand is a NaN row.

    Returns
    -------
        angle (N,) degrees between the two rays from the camera centre, radius (N,) |r_gt - r_pred|
        in cm.

    """
    rp, up = spherical(pred_root)
    rg, ug = spherical(gt_root)
    counts = np.isfinite(rg) & (rg > 0)
    with np.errstate(invalid="ignore"):
        cos = np.clip(np.sum(up * ug, axis=-1), -1.0, 1.0)
        # arctan2 of |cross| and dot is exact for tiny angles, where arccos loses precision.
        ang = np.degrees(np.arctan2(np.linalg.norm(np.cross(up, ug), axis=-1), cos))
        rad = np.abs(rg - rp) * 100.0
    return _finalise(ang, counts), _finalise(rad, counts)


def global_errors_cm(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """(N, 21, 3) camera-frame joints in metres -> (N, 21) errors in cm."""
    return keypoint_errors(pred, gt) * 100.0


def finite_mean(errors: np.ndarray) -> float | None:
    """Mean of the finite errors (matched, counted items); None when there are none."""
    e = np.asarray(errors, float).reshape(-1)
    e = e[np.isfinite(e)]
    return float(e.mean()) if e.size else None


def counted(errors: np.ndarray) -> int:
    """How many items count (not NaN)."""
    return int(np.sum(~np.isnan(np.asarray(errors, float))))


@dataclass
class MetricResult:
    """One metric of one sequence: its errors, PCK curve and AUC (None when nothing counted)."""

    name: str
    errors: np.ndarray  # flat, module convention
    auc: "float | None"
    curve: np.ndarray  # (T,) PCK at EvalThresholds.thresholds(name)
    mean_error: "float | None"  # over finite (matched) errors
    count: int  # counted items (keypoints or roots)

    @classmethod
    def from_errors(cls, name: str, errors: np.ndarray, th: EvalThresholds) -> MetricResult:
        e = np.asarray(errors, float).reshape(-1)
        n = counted(e)
        lo, hi = th.range_of(name)
        if n == 0:
            return cls(name, e, None, np.zeros(th.steps), None, 0)
        return cls(
            name, e, auc(e, lo, hi, th.steps), pck_curve(e, th.thresholds(name)), finite_mean(e), n
        )


@dataclass
class SequenceErrors:
    """Raw errors of one sequence, filled by the matcher; None where a stage was not evaluated."""

    name: str
    frames: int = 0
    gt_hands: int = 0
    detected_hands: int = 0
    errors_2d: "np.ndarray | None" = None  # (N, 21) px
    errors_3d: "np.ndarray | None" = None  # (N, 20) key bones
    root_angle: "np.ndarray | None" = None  # (N,) degrees
    root_radius: "np.ndarray | None" = None  # (N,) cm
    global_cm: "np.ndarray | None" = None  # (N, 21) cm
    notes: list[str] = field(default_factory=list)


@dataclass
class SequenceMetrics:
    """The table row of one sequence (or of the pooled / averaged set)."""

    name: str
    frames: int
    gt_hands: int
    detection_rate: "float | None"
    metrics: dict[str, MetricResult]
    epe_global_cm: "float | None"
    root_error_cm: "float | None"
    notes: list[str] = field(default_factory=list)

    def auc(self, metric: str) -> float | None:
        m = self.metrics.get(metric)
        return None if m is None else m.auc

    def to_dict(self) -> dict:
        d = {
            "name": self.name,
            "frames": self.frames,
            "gt_hands": self.gt_hands,
            "detection_rate": self.detection_rate,
        }
        for k in METRICS:
            m = self.metrics.get(k)
            d[f"auc_{k}"] = None if m is None else m.auc
            d[f"mean_{k}"] = None if m is None else m.mean_error
            d[f"count_{k}"] = 0 if m is None else m.count
        d["epe_global_cm"] = self.epe_global_cm
        d["root_error_cm"] = self.root_error_cm
        d["notes"] = list(self.notes)
        return d


def _root_dist_cm(global_cm: np.ndarray | None) -> float | None:
    if global_cm is None or global_cm.size == 0:
        return None
    return finite_mean(np.asarray(global_cm).reshape(-1, NUM_KEYPOINTS)[:, ROOT])


def sequence_metrics(se: SequenceErrors, th: EvalThresholds = EvalThresholds()) -> SequenceMetrics:
    """Errors of one sequence -> its PCK curves, AUCs, EPEs and detection rate."""
    metrics: dict[str, MetricResult] = {}
    for key, errs in (
        ("2d", se.errors_2d),
        ("3d_canonical", se.errors_3d),
        ("root_angle", se.root_angle),
        ("root_radius", se.root_radius),
    ):
        if errs is not None:
            metrics[key] = MetricResult.from_errors(key, errs, th)
    det = se.detected_hands / se.gt_hands if se.gt_hands else None
    epe = finite_mean(se.global_cm) if se.global_cm is not None else None
    return SequenceMetrics(
        se.name,
        se.frames,
        se.gt_hands,
        det,
        metrics,
        epe,
        _root_dist_cm(se.global_cm),
        list(se.notes),
    )


def _cat(arrs: list["np.ndarray | None"]) -> np.ndarray | None:
    got = [np.asarray(a, float).reshape(-1) for a in arrs if a is not None]
    return np.concatenate(got) if got else None


def pooled(
    seqs: list[SequenceErrors], th: EvalThresholds = EvalThresholds(), name: str = "pooled"
) -> SequenceMetrics:
    """All sequences' hands together (one curve over every frame)."""
    se = SequenceErrors(
        name,
        sum(s.frames for s in seqs),
        sum(s.gt_hands for s in seqs),
        sum(s.detected_hands for s in seqs),
        _cat([s.errors_2d for s in seqs]),
        _cat([s.errors_3d for s in seqs]),
        _cat([s.root_angle for s in seqs]),
        _cat([s.root_radius for s in seqs]),
        None,
    )
    out = sequence_metrics(se, th)
    g = [
        np.asarray(s.global_cm, float).reshape(-1, NUM_KEYPOINTS)
        for s in seqs
        if s.global_cm is not None
    ]
    if g:
        allg = np.concatenate(g)
        out.epe_global_cm = finite_mean(allg)
        out.root_error_cm = _root_dist_cm(allg)
    return out


def _mean(vals: list["float | None"]) -> float | None:
    v = [x for x in vals if x is not None]
    return float(np.mean(v)) if v else None


def average_row(
    rows: list[SequenceMetrics], th: EvalThresholds = EvalThresholds(), name: str = "Average"
) -> SequenceMetrics:
    """Return the paper table's "Average" row: the unweighted mean of the per-sequence values.

    Its curves are the mean of the per-sequence curves (sequences where the metric was evaluated).
    """
    metrics: dict[str, MetricResult] = {}
    for k in METRICS:
        ms = [r.metrics[k] for r in rows if k in r.metrics and r.metrics[k].count]
        if ms:
            metrics[k] = MetricResult(
                k,
                np.concatenate([m.errors for m in ms]),
                _mean([m.auc for m in ms]),
                np.mean([m.curve for m in ms], axis=0),
                _mean([m.mean_error for m in ms]),
                sum(m.count for m in ms),
            )
    return SequenceMetrics(
        name,
        sum(r.frames for r in rows),
        sum(r.gt_hands for r in rows),
        _mean([r.detection_rate for r in rows]),
        metrics,
        _mean([r.epe_global_cm for r in rows]),
        _mean([r.root_error_cm for r in rows]),
    )


TABLE_COLUMNS = (
    ("AUC_2D", "2d"),
    ("AUC_3D", "3d_canonical"),
    ("AUC_angle", "root_angle"),
    ("AUC_radius", "root_radius"),
)


def paper_table(rows: list[SequenceMetrics], average: SequenceMetrics | None = None) -> str:
    """Make a Markdown table like the paper's per-sequence one, plus EPE and detection columns."""

    def f(v: float | None, fmt: str = "{:.3f}") -> str:
        return "-" if v is None else fmt.format(v)

    head = [
        "Sequence",
        *[c for c, _ in TABLE_COLUMNS],
        "EPE global (cm)",
        "root err (cm)",
        "det. rate",
        "GT hands",
    ]
    lines = [
        "| " + " | ".join(head) + " |",
        "|" + "|".join(["---"] + ["---:"] * (len(head) - 1)) + "|",
    ]
    for r in [*rows, *([average] if average is not None else [])]:
        cells = [
            r.name,
            *[f(r.auc(k)) for _, k in TABLE_COLUMNS],
            f(r.epe_global_cm, "{:.2f}"),
            f(r.root_error_cm, "{:.2f}"),
            f(r.detection_rate),
            str(r.gt_hands),
        ]
        if average is not None and r is average:
            cells = [f"**{c}**" for c in cells]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
