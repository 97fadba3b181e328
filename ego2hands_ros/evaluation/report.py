# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""The evaluation report: a JSON summary, a Markdown page (the paper-shaped table), PCK curve PNGs.

``write_report`` writes everything into a temporary sibling folder and moves it into place (a new
folder is renamed in one step; into an existing folder each file is moved with an atomic replace),
so a failed run never leaves a half-written report.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core.errors import InputError
from ..core.metrics.pose_eval import (
    METRIC_TITLES,
    METRIC_UNITS,
    METRICS,
    EvalThresholds,
    SequenceMetrics,
    paper_table,
)


@dataclass
class EvalReport:
    """Per-sequence rows, the table's Average row (mean over sequences) and all hands pooled."""

    sequences: list[SequenceMetrics]
    mean: SequenceMetrics
    pooled: SequenceMetrics
    thresholds: EvalThresholds
    mode: str = "recorded"  # 'recorded' | 'offline' | 'isolated'
    notes: list[str] = field(default_factory=list)
    timings_ms: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        th = self.thresholds
        mean = self.mean.to_dict()
        return {
            "mode": self.mode,
            "thresholds": {
                "pck2d_px": list(th.pck2d_px),
                "pck3d_keybone": list(th.pck3d_keybone),
                "root_angle_deg": list(th.root_angle_deg),
                "root_radius_cm": list(th.root_radius_cm),
                "steps": th.steps,
            },
            "sequences": [s.to_dict() for s in self.sequences],
            "mean": mean,
            "pooled": self.pooled.to_dict(),
            # Flat keys of the mean row, for scripts.
            **{
                k: mean[k]
                for k in (
                    "auc_2d",
                    "auc_3d_canonical",
                    "auc_root_angle",
                    "auc_root_radius",
                    "epe_global_cm",
                    "root_error_cm",
                    "detection_rate",
                )
            },
            "notes": list(self.notes),
            "timings_ms": self.timings_ms,
        }


def _dedupe(notes: list[str], limit: int = 40) -> list[str]:
    out: list[str] = []
    for n in notes:
        if n not in out:
            out.append(n)
    return out[:limit] + ([f"... and {len(out) - limit} more notes"] if len(out) > limit else [])


def markdown(report: EvalReport, plots: list[str] | None = None) -> str:
    th = report.thresholds
    lines = [
        "# Pose evaluation report",
        "",
        f"Mode: **{report.mode}** ({len(report.sequences)} sequence(s)). AUC is the normalised "
        "area under the PCK "
        "curve over the range given below; a ground-truth hand without a prediction counts as "
        "wrong at every "
        "threshold, and NaN predictions count as wrong.",
        "",
        paper_table(report.sequences, report.mean),
        "",
        f"Pooled over all hands: AUC_2D {_f(report.pooled.auc('2d'))}, AUC_3D "
        f"{_f(report.pooled.auc('3d_canonical'))}, "
        f"AUC_angle {_f(report.pooled.auc('root_angle'))}, AUC_radius "
        f"{_f(report.pooled.auc('root_radius'))}, "
        f"EPE global {_f(report.pooled.epe_global_cm, '{:.2f}')} cm, detection rate "
        f"{_f(report.pooled.detection_rate)}.",
        "",
        "## Metrics",
        "",
        f"- **AUC_2D**: PCK of the 2D keypoints (visible GT keypoints only), thresholds "
        f"{th.pck2d_px[0]:g}-{th.pck2d_px[1]:g} px.",
        "- **AUC_3D**: PCK of the canonical 3D joints (middle-MCP centred, key bone = 1; the "
        "root itself left out), "
        f"thresholds {th.pck3d_keybone[0]:g}-{th.pck3d_keybone[1]:g} key bones.",
        "- **AUC_angle**: root (middle MCP) in spherical coordinates around the camera (Lin et "
        "al. 2019): angle "
        "between the GT and predicted root rays, "
        f"{th.root_angle_deg[0]:g}-{th.root_angle_deg[1]:g} degrees.",
        f"- **AUC_radius**: |r_gt - r_pred| of the root's distance from the camera, "
        f"{th.root_radius_cm[0]:g}-{th.root_radius_cm[1]:g} cm.",
        "- **EPE global**: mean 3D distance over the 21 joints of matched hands, camera frame, "
        "cm; "
        "**root err**: the same for the root joint only.",
        "- **det. rate**: matched GT hands / GT hands (stamp and side), from the earliest "
        "recorded stage.",
        "- **Average** row: unweighted mean of the sequences' values (as the paper's table).",
        "",
    ]
    if plots:
        lines += (
            ["## PCK curves", ""] + [f"![{Path(p).stem}]({Path(p).name})" for p in plots] + [""]
        )
    if report.timings_ms:  # {sequence: {stage: median ms or None}}
        lines += ["## Stage times (median ms per call, this machine)", ""]
        for seq, med in report.timings_ms.items():
            got = ", ".join(f"{k} {v:.1f}" for k, v in med.items() if v is not None)
            lines.append(f"- {seq}: {got or 'no stage ran'}")
        lines.append("")
    notes = _dedupe(report.notes + [f"{s.name}: {n}" for s in report.sequences for n in s.notes])
    if notes:
        lines += ["## Notes", ""] + [f"- {n}" for n in notes] + [""]
    return "\n".join(lines)


def _f(v: float | None, fmt: str = "{:.3f}") -> str:
    return "-" if v is None else fmt.format(v)


def plot_curves(report: EvalReport, out_dir: str | Path) -> list[Path]:
    """One PNG per evaluated metric: a PCK curve per sequence plus the pooled curve."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    paths: list[Path] = []
    th = report.thresholds
    for key in METRICS:
        rows = [s for s in report.sequences if key in s.metrics and s.metrics[key].count]
        if not rows:
            continue
        t = th.thresholds(key)
        fig, ax = plt.subplots(figsize=(5, 4), dpi=100)
        for s in rows:
            m = s.metrics[key]
            ax.plot(t, m.curve, lw=1.2, label=f"{s.name} (AUC {m.auc:.3f})")
        pm = report.pooled.metrics.get(key)
        if pm is not None and pm.count and len(rows) > 1:
            ax.plot(t, pm.curve, "k--", lw=2, label=f"pooled (AUC {pm.auc:.3f})")
        ax.set_xlabel(f"threshold ({METRIC_UNITS[key]})")
        ax.set_ylabel("PCK")
        ax.set_ylim(0, 1.02)
        ax.set_xlim(t[0], t[-1])
        ax.grid(alpha=0.3)
        ax.set_title(f"{METRIC_TITLES[key]} ({report.mode})")
        ax.legend(fontsize=7, loc="lower right")
        fig.tight_layout()
        p = out_dir / f"pck_{key}.png"
        fig.savefig(p)
        plt.close(fig)
        paths.append(p)
    return paths


def write_report(report: EvalReport, out: str | Path) -> list[Path]:
    """Write report.md, report.json and pck_*.png into ``out`` atomically; return their paths."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a folder")
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"--out {out}: the parent folder {parent} does not exist")
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=parent))
    try:
        plots = plot_curves(report, tmp)
        (tmp / "report.json").write_text(
            json.dumps(report.to_dict(), indent=2, default=_json_default) + "\n"
        )
        (tmp / "report.md").write_text(markdown(report, [p.name for p in plots]))
        names = [p.name for p in sorted(tmp.iterdir())]
        if not out.exists():
            os.rename(tmp, out)
        else:
            for n in names:
                os.replace(tmp / n, out / n)
            tmp.rmdir()
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return [out / n for n in names]


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


__all__ = ["EvalReport", "markdown", "plot_curves", "write_report"]
