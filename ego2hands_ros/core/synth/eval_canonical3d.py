# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Evaluation of the 3D canonical stage: 3D PCK / AUC, speed, cross-view, RHD.

PCK / AUC are of root-relative joints.

Metric (documented in docs/canonical3d.md): per-joint Euclidean error between predicted and true
canonical joints (middle-MCP centred, key bone = 1) over the 20 non-root joints (the root's error
is 0 by construction), PCK over thresholds 0..1.0 key-bone units (101 steps) -> normalised AUC, as
in the paper's cross-dataset table; the same errors times 100 mm (a 10 cm key bone, the public
fitter's scale) over 0..50 mm give ``auc_mm``.

Test sets: seeded MANO3DHands samples of each view, drawn from a seed stream disjoint from training
(``TEST_SEED``), inputs made with the training augmentation (crop jitter, keypoint noise, dropped
joints) and, separately, clean (keypoints exact, crop at 1.5x the keypoint box).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from ..camera import ray_rotation
from ..canonical3d.backend import Canonical3DEstimator
from ..canonical3d.model import normalise_canonical
from ..canonical3d.weights import VIEWS
from ..errors import InputError
from ..joints import MIDDLE_MCP, NUM_KEYPOINTS
from ..metrics.pck import auc, epe
from .heatmaps import CLEAN, HeatmapAugConfig, crop_image_keypoints, make_heatmap_batch
from .train_canonical3d import JointSource, synth_joint_source

TEST_SEED = 20240917  # test sets use rng([TEST_SEED, view]); training uses rng([seed, view, step])
KEY_BONE_MM = 100.0
AUC_RANGE = (0.0, 1.0)  # key-bone units
AUC_RANGE_MM = (0.0, 50.0)
NON_ROOT = [j for j in range(NUM_KEYPOINTS) if j != MIDDLE_MCP]


@dataclass
class EvalResult:
    auc: float  # key-bone units, 0..1.0
    auc_mm: float  # mm at a 10 cm key bone, 0..50 mm
    epe: float  # mean error, key-bone units
    epe_mm: float
    n: int

    def to_dict(self) -> dict:
        return {
            "auc": round(self.auc, 4),
            "auc_mm": round(self.auc_mm, 4),
            "epe": round(self.epe, 4),
            "epe_mm": round(self.epe_mm, 2),
            "n": self.n,
        }


def score(pred: np.ndarray, gt: np.ndarray) -> EvalResult:
    """pred, gt: (N, 21, 3) canonical joints -> :class:`EvalResult` over the non-root joints."""
    pred = np.asarray(pred, float)
    gt = np.asarray(gt, float)
    if pred.shape != gt.shape or pred.ndim != 3:
        raise InputError(f"pred and gt must both be (N, 21, 3), got {pred.shape} and {gt.shape}")
    e = epe(pred, gt)[:, NON_ROOT]
    return EvalResult(
        auc(e, *AUC_RANGE),
        auc(e * KEY_BONE_MM, *AUC_RANGE_MM),
        float(np.nanmean(e)),
        float(np.nanmean(e) * KEY_BONE_MM),
        int(pred.shape[0]),
    )


def make_test_set(
    view: str, n: int, source: JointSource = synth_joint_source, chunk: int = 2000
) -> tuple[np.ndarray, np.ndarray]:
    """Return the seeded held-out poses of ``view``: joints (n, 21, 3), is_left (n,).

    The first m of n are the same for every n (drawn in fixed chunks).
    """
    if view not in VIEWS:
        raise InputError(f"unknown view {view!r}: expected one of {VIEWS}")
    js, ls = [], []
    for i in range(0, n, chunk):
        rng = np.random.default_rng([TEST_SEED, VIEWS.index(view), i // chunk])
        j, left = source(chunk, view, rng)
        js.append(np.asarray(j))
        ls.append(np.asarray(left, bool))
    return np.concatenate(js)[:n], np.concatenate(ls)[:n]


@torch.inference_mode()
def predict_test_set(
    est: Canonical3DEstimator,
    joints: np.ndarray,
    is_left: np.ndarray,
    aug: HeatmapAugConfig,
    batch: int = 1000,
    seed: int = TEST_SEED,
) -> tuple[np.ndarray, np.ndarray]:
    """Run the network on a test set: (pred, gt) canonical joints in the right-hand view.

    Both are camera-aligned; the prediction is rotated from the crop's viewing frame with the
    crop-centre ray, as at run time.
    """
    gen = torch.Generator().manual_seed(seed)
    preds, gts = [], []
    for i in range(0, len(joints), batch):
        hb = make_heatmap_batch(
            torch.as_tensor(joints[i : i + batch], dtype=torch.float32),
            torch.as_tensor(is_left[i : i + batch]),
            gen,
            aug,
        )
        out = normalise_canonical(est.net(hb.heatmaps.to(est.device)).float()).cpu()
        preds.append((out @ ray_rotation(hb.ray).transpose(1, 2)).numpy())
        gts.append(hb.canonical.numpy())
    return np.concatenate(preds), np.concatenate(gts)


def benchmark_ms_per_hand(est: Canonical3DEstimator, repeats: int = 200, batch: int = 1) -> float:
    """Median wall time of ``predict_from_keypoints`` (heatmap rendering + network) per hand."""
    rng = np.random.default_rng(0)
    uv = rng.uniform(10, 46, (batch, NUM_KEYPOINTS, 2)).astype(np.float32)
    left = np.zeros(batch, bool)
    for _ in range(10):
        est.predict_from_keypoints(uv, None, left)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        est.predict_from_keypoints(uv, None, left)
        times.append(time.perf_counter() - t)
    return float(np.median(times) * 1e3 / batch)


# ----------------------------------------------------------------------------------------------
# RHD
def tips_first(joints: np.ndarray) -> np.ndarray:
    """Map (N, 21, 3) joints to (N,) bool: True where each finger is listed tip-to-base.

    That is RHD's raw order (wrist, then every finger tip..MCP), decided from 3D distances to the
    wrist.
    """
    j = np.asarray(joints, float)
    d = np.linalg.norm(j - j[:, :1], axis=-1)
    return d[:, [1, 5, 9, 13, 17]].sum(-1) > d[:, [4, 8, 12, 16, 20]].sum(-1)


def reverse_fingers(arr: np.ndarray, which: np.ndarray) -> np.ndarray:
    """Reverse every finger chain of the hands selected by ``which`` (N,) in (N, 21, D) ``arr``."""
    out = np.asarray(arr, float).copy()
    for base in (1, 5, 9, 13, 17):
        out[which, base : base + 4] = out[which, base : base + 4][:, ::-1]
    return out


def load_rhd(folder: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Load the RHD sample (mmpose test json).

    Returns joints_cam (N, 21, 3) mm, keypoints (N, 21, 2) px, is_left (N,), K (N, 3, 3).
    """
    folder = Path(folder)
    files = sorted(folder.glob("*.json"))
    if not files:
        raise InputError(f"no RHD json in {folder}")
    j3, k2, left, ks = [], [], [], []
    for f in files:
        d = json.loads(f.read_text())
        cams = {im["id"]: im.get("cam_param") for im in d.get("images", [])}
        for a in d.get("annotations", []):
            if "joint_cam" not in a:
                continue
            jc = np.asarray(a["joint_cam"], float).reshape(NUM_KEYPOINTS, 3)
            kp = np.asarray(a["keypoints"], float).reshape(NUM_KEYPOINTS, -1)[:, :2]
            j3.append(jc)
            k2.append(kp)
            left.append(str(a.get("hand_type", "right")).lower() == "left")
            cam = cams.get(a.get("image_id"))
            if not cam:
                raise InputError(f"{f}: image {a.get('image_id')} has no cam_param")
            (fx, fy), (cx, cy) = cam["focal"], cam["princpt"]
            ks.append(np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]]))
    if not j3:
        raise InputError(f"no annotation with joint_cam in {files}")
    j3a, k2a = np.stack(j3), np.stack(k2)
    flip = tips_first(j3a)
    return (
        reverse_fingers(j3a, flip),
        reverse_fingers(k2a, flip),
        np.asarray(left, bool),
        np.stack(ks),
    )


def evaluate_rhd(est: Canonical3DEstimator, folder: str | Path) -> dict:
    """Return the AUC on the RHD frames, inputs re-rendered from the given 2D keypoints.

    The crops are 1.5x the keypoints' box.
    """
    j3, k2, left, K = load_rhd(folder)
    uv56, centre = crop_image_keypoints(k2, scale=1.5, mirror=left)
    ray = np.stack(
        [
            (centre[:, 0] - K[:, 0, 2]) / K[:, 0, 0],
            (centre[:, 1] - K[:, 1, 2]) / K[:, 1, 1],
            np.ones(len(centre)),
        ],
        -1,
    )
    pred = est.predict_from_keypoints(uv56, None, left, mirrored=True, ray=ray)
    gt = normalise_canonical(torch.as_tensor(j3)).numpy()
    return score(pred, gt).to_dict()


def cross_view_table(
    estimators: dict[str, Canonical3DEstimator],
    n: int,
    source: JointSource = synth_joint_source,
    aug: HeatmapAugConfig = HeatmapAugConfig(),
    progress: Callable[[str], None] | None = None,
) -> dict[str, dict[str, dict]]:
    """{train_view: {test_view: EvalResult dict}} for every given estimator and both test views."""
    table: dict[str, dict[str, dict]] = {k: {} for k in estimators}
    for test_view in VIEWS:
        joints, left = make_test_set(test_view, n, source)
        for train_view, est in estimators.items():
            pred, gt = predict_test_set(est, joints, left, aug)
            table[train_view][test_view] = score(pred, gt).to_dict()
            if progress:
                progress(f"train {train_view} / test {test_view}: {table[train_view][test_view]}")
    return table


__all__ = [
    "CLEAN",
    "EvalResult",
    "score",
    "make_test_set",
    "predict_test_set",
    "benchmark_ms_per_hand",
    "load_rhd",
    "evaluate_rhd",
    "cross_view_table",
    "tips_first",
    "reverse_fingers",
]
