# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Per-hand 3D pose metrics in millimetres: root-relative MPJPE, PA-MPJPE, camera-space errors.

Conventions (shared by ``ego2hands eval real3d`` and anything else that scores 3D hands):

* joints are (N, 21, 3) arrays in metres, camera frame (x right, y down, z forward), 21-point
  order;
* the root is the middle MCP (joint 9), the origin of the paper's canonical frame;
* root-relative MPJPE: both poses centred on their own root, mean Euclidean error over the 20
  non-root joints (the root's error is 0 by construction), in mm;
* PA-MPJPE: the prediction aligned to the ground truth by the similarity transform (rotation,
  uniform scale, translation) that minimises the squared error (Umeyama 1991), then the mean error
  over all 21 joints, in mm;
* 3D PCK AUC in key-bone units: both poses root-centred and divided by their own key bone (wrist ->
  middle MCP), errors of the 20 non-root joints, PCK over 0..1 key bone (101 thresholds) ->
  normalised AUC (:func:`..pose_eval.errors_3d_canonical`, the paper's canonical metric: shape
  only);
* camera-space MPJPE: mean error over all 21 joints without any alignment, in mm;
* root error: |root_pred - root_gt| in mm, split as the paper's spherical PCK into the angle
  between the two rays from the camera centre (degrees) and the difference of their distances (mm).

A missed hand is a NaN row in ``pred``; every function returns NaN for it, and the summaries count
it separately (means and medians are over matched hands).
"""

from __future__ import annotations

import numpy as np

from ..joints import KEY_BONE, MIDDLE_MCP, NUM_KEYPOINTS
from .pose_eval import errors_3d_canonical, root_errors

NON_ROOT = [j for j in range(NUM_KEYPOINTS) if j != MIDDLE_MCP]


def _as3(a: np.ndarray, name: str) -> np.ndarray:
    x = np.asarray(a, float)
    if x.ndim == 2:
        x = x[None]
    if x.ndim != 3 or x.shape[1:] != (NUM_KEYPOINTS, 3):
        raise ValueError(f"{name} must be (N, 21, 3), got {np.asarray(a).shape}")
    return x


def root_centred(joints: np.ndarray) -> np.ndarray:
    """(N, 21, 3) -> the same with the middle MCP at the origin."""
    j = _as3(joints, "joints")
    return j - j[:, MIDDLE_MCP : MIDDLE_MCP + 1]


def key_bone_length(joints: np.ndarray) -> np.ndarray:
    """(N, 21, 3) -> (N,) wrist -> middle-MCP distance (same unit as the joints)."""
    j = _as3(joints, "joints")
    return np.linalg.norm(j[:, KEY_BONE[1]] - j[:, KEY_BONE[0]], axis=-1)


def canonical(joints: np.ndarray) -> np.ndarray:
    """Make (N, 21, 3) joints canonical: root-centred, key bone = 1 (the paper's canonical frame).

    NaN for a zero key bone.
    """
    kb = key_bone_length(joints)
    with np.errstate(invalid="ignore", divide="ignore"):
        return root_centred(joints) / np.where(kb > 0, kb, np.nan)[:, None, None]


def mpjpe_rr_mm(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """Root-relative MPJPE per hand (N,) in mm over the 20 non-root joints."""
    d = np.linalg.norm(root_centred(pred) - root_centred(gt), axis=-1)[:, NON_ROOT]
    return d.mean(-1) * 1e3


def similarity_align(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """Align every (21, 3) ``pred`` to ``gt`` by the least-squares similarity transform (Umeyama).

    Returns the aligned (N, 21, 3) prediction; rows with non-finite input come back NaN.
    """
    p, g = _as3(pred, "pred"), _as3(gt, "gt")
    out = np.full_like(p, np.nan)
    for i in range(p.shape[0]):
        if not (np.all(np.isfinite(p[i])) and np.all(np.isfinite(g[i]))):
            continue
        mp, mg = p[i].mean(0), g[i].mean(0)
        a, b = p[i] - mp, g[i] - mg
        var = float((a**2).sum())
        if var <= 0:
            continue
        u, s, vt = np.linalg.svd(b.T @ a)  # cov(gt, pred)
        d = np.ones(3)
        d[2] = np.sign(np.linalg.det(u @ vt)) or 1.0
        rot = u @ np.diag(d) @ vt
        scale = float((s * d).sum()) / var
        out[i] = scale * a @ rot.T + mg
    return out


def pa_mpjpe_mm(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """Procrustes-aligned MPJPE per hand (N,) in mm over all 21 joints."""
    g = _as3(gt, "gt")
    return np.linalg.norm(similarity_align(pred, g) - g, axis=-1).mean(-1) * 1e3


def cs_mpjpe_mm(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """Camera-space MPJPE per hand (N,) in mm over all 21 joints, no alignment."""
    return np.linalg.norm(_as3(pred, "pred") - _as3(gt, "gt"), axis=-1).mean(-1) * 1e3


def root_error_mm(pred: np.ndarray, gt: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return the camera-space root (middle MCP) error per hand.

    Distance (mm), ray angle (deg) and radius difference (mm).
    """
    p, g = _as3(pred, "pred")[:, MIDDLE_MCP], _as3(gt, "gt")[:, MIDDLE_MCP]
    dist = np.linalg.norm(p - g, axis=-1) * 1e3
    ang, rad_cm = root_errors(p, g)
    ang = np.where(np.isfinite(dist), ang, np.nan)
    return dist, ang, np.where(np.isfinite(dist), rad_cm * 10.0, np.nan)


def canonical_errors(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """(N, 20) key-bone-unit errors of the canonical poses (own key bones; for the PCK AUC)."""
    return errors_3d_canonical(canonical(pred), canonical(gt))


def per_joint_rr_mm(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """(N, 21) root-relative per-joint errors in mm (the root's is 0)."""
    return np.linalg.norm(root_centred(pred) - root_centred(gt), axis=-1) * 1e3


def best_scale_about_camera(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """(N,) the factor s minimising |s * pred - gt|^2 (scaling about the camera centre).

    Scaling a hand about the camera centre leaves its projection unchanged, so ``s * pred`` is what
    a fit with an s-times larger hand would give from the same 2D evidence: the size-oracle bound
    of the camera-space error.
    """
    p, g = _as3(pred, "pred"), _as3(gt, "gt")
    with np.errstate(invalid="ignore", divide="ignore"):
        return (p * g).sum((1, 2)) / (p * p).sum((1, 2))


__all__ = [
    "NON_ROOT",
    "root_centred",
    "key_bone_length",
    "canonical",
    "mpjpe_rr_mm",
    "similarity_align",
    "pa_mpjpe_mm",
    "cs_mpjpe_mm",
    "root_error_mm",
    "canonical_errors",
    "per_joint_rr_mm",
    "best_scale_about_camera",
]
