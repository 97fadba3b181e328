# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Evaluation of stages 1 + 2 on labelled 2D hand sets (see :mod:`.datasets`).

Two protocols per set:
- ``pipeline``: stage 1 (segmentation backend, IMAGE mode) + stage 2 on the full image; each GT
  hand is matched to at most one predicted hand (greedy, smallest mean keypoint error, accepted
  when that error is below half the GT hand size). Detection rate = matched / GT hands; PCK/AUC
  over matched hands; handedness accuracy over matched hands whose GT side is known.
- ``gt_box``: stage 2 alone on the GT hand box (the paper's protocol, GT crops), no landmarks
  given: the mediapipe backend then runs the landmarker on the crop; ``found_rate`` = hands it
  returned a pose for; PCK/AUC over those.

PCK thresholds: 0..20 px (``auc_px``), and 0..0.2 x the GT size (the longer side of the visible
keypoints' box; ``auc_norm``). Only visible GT keypoints count.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..metrics.pck import auc, epe, pck_curve
from ..types import HandDetection, HandPose2D, HandSide
from .datasets import HandSample, find_sets, read_hand_json

PX_MAX = 20.0
NORM_MAX = 0.2
PX_T = np.linspace(0.0, PX_MAX, 41)
NORM_T = np.linspace(0.0, NORM_MAX, 41)


@dataclass
class _Acc:
    px: list
    norm: list
    hands: int = 0
    matched: int = 0
    side_known: int = 0
    side_ok: int = 0

    @classmethod
    def new(cls) -> _Acc:
        return cls([], [])

    def summary(self) -> dict[str, Any]:
        px = np.concatenate(self.px) if self.px else np.zeros(0)
        nm = np.concatenate(self.norm) if self.norm else np.zeros(0)
        return {
            "hands": self.hands,
            "matched": self.matched,
            "detection_rate": self.matched / self.hands if self.hands else None,
            "handedness_accuracy": self.side_ok / self.side_known if self.side_known else None,
            "handedness_known": self.side_known,
            "auc_px": auc(px, 0.0, PX_MAX) if px.size else None,
            "auc_norm": auc(nm, 0.0, NORM_MAX) if nm.size else None,
            "epe_px_median": float(np.nanmedian(px)) if px.size else None,
            "pck_px": pck_curve(px, PX_T).tolist(),
            "pck_norm": pck_curve(nm, NORM_T).tolist(),
        }


def _errors(pred: np.ndarray, s: HandSample) -> np.ndarray:
    return epe(pred, s.keypoints, s.visible)[s.visible]


def _load_rgb(path: Path) -> np.ndarray:
    import cv2

    from ..errors import InputError

    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise InputError(f"cannot read image {path}")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def evaluate(
    data: str | Path,
    segmenter: Callable[[np.ndarray], list[HandDetection]],
    pose: Callable[[np.ndarray, list[HandDetection]], list[HandPose2D]],
) -> dict[str, Any]:
    """Run both protocols on every set under ``data``. Returns the JSON-ready result dict."""
    sets = find_sets(data)
    total = {"pipeline": _Acc.new(), "gt_box": _Acc.new()}
    per_set: dict[str, Any] = {}
    for name, jpath in sets.items():
        samples = read_hand_json(jpath, name)
        by_image: dict[Path, list[HandSample]] = defaultdict(list)
        for s in samples:
            by_image[s.image].append(s)
        acc = {"pipeline": _Acc.new(), "gt_box": _Acc.new()}
        for path, gts in by_image.items():
            img = _load_rgb(path)
            poses = pose(img, segmenter(img))
            # greedy matching on mean error
            cands = []
            for gi, g in enumerate(gts):
                for pi, p in enumerate(poses):
                    cands.append((float(np.mean(_errors(p.keypoints, g))), gi, pi))
            used_g, used_p = set(), set()
            for err, gi, pi in sorted(cands):
                if gi in used_g or pi in used_p or err > 0.5 * gts[gi].size:
                    continue
                used_g.add(gi)
                used_p.add(pi)
                g, p = gts[gi], poses[pi]
                for a in (acc["pipeline"], total["pipeline"]):
                    e = _errors(p.keypoints, g)
                    a.px.append(e)
                    a.norm.append(e / g.size)
                    a.matched += 1
                    if g.side is not None:
                        a.side_known += 1
                        a.side_ok += int(p.side == g.side)
            for g in gts:
                side = g.side if g.side is not None else HandSide.RIGHT
                got = pose(img, [HandDetection(side=side, box=g.box.copy(), score=1.0)])
                for a in (acc["pipeline"], total["pipeline"]):
                    a.hands += 1
                for a in (acc["gt_box"], total["gt_box"]):
                    a.hands += 1
                    if got:
                        e = _errors(got[0].keypoints, g)
                        a.px.append(e)
                        a.norm.append(e / g.size)
                        a.matched += 1
        pipe, gtb = acc["pipeline"].summary(), acc["gt_box"].summary()
        gtb["found_rate"] = gtb.pop("detection_rate")
        for k in ("handedness_accuracy", "handedness_known"):
            gtb.pop(k)
        per_set[name] = {**pipe, "images": len(by_image), "gt_box": gtb}
    pipe, gtb = total["pipeline"].summary(), total["gt_box"].summary()
    gtb["found_rate"] = gtb.pop("detection_rate")
    for k in ("handedness_accuracy", "handedness_known"):
        gtb.pop(k)
    return {
        **pipe,
        "gt_box": gtb,
        "sets": per_set,
        "thresholds_px": PX_T.tolist(),
        "thresholds_norm": NORM_T.tolist(),
    }


def plot_curves(result: dict[str, Any], out_dir: str | Path, title: str = "") -> list[Path]:
    """PCK curves (pipeline and GT-box, px and normalised) as PNGs. Returns the files written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    files = []
    for unit, tkey, xlabel in (
        ("px", "thresholds_px", "threshold (px)"),
        ("norm", "thresholds_norm", "threshold (fraction of GT hand size)"),
    ):
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
        for ax, proto in zip(axes, ("pipeline", "gt_box")):
            for name, r in [*result["sets"].items(), ("all", result)]:
                rr = r if proto == "pipeline" else r["gt_box"]
                a = rr[f"auc_{unit}"]
                if a is None:
                    continue
                ax.plot(
                    result[tkey],
                    rr[f"pck_{unit}"],
                    lw=2.5 if name == "all" else 1.2,
                    label=f"{name} (AUC {a:.3f})",
                )
            ax.set_title(f"{title} {proto}".strip())
            ax.set_xlabel(xlabel)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8, loc="lower right")
        axes[0].set_ylabel("PCK")
        axes[0].set_ylim(0, 1)
        fig.tight_layout()
        f = d / f"pck_{unit}.png"
        fig.savefig(f, dpi=110)
        plt.close(fig)
        files.append(f)
    return files
