# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Initialisers: canonical-target preparation, closed-form orientation, the projection algorithm.

All functions work on right-hand geometry (left hands are mirrored by the caller).
"""

from __future__ import annotations

import numpy as np

from ..errors import FitError
from ..geometry.align import rotation_onto
from ..handmodel.kinematics import LEVELS
from ..joints import MIDDLE_MCP, PARENTS
from ..types import CameraIntrinsics

# Joints of the (nearly rigid) palm, used for the closed-form orientation.
PALM = (0, 1, 5, 9, 13, 17)
ROOT = MIDDLE_MCP
# the 20 bones in level order (LEVELS: bases, 2nd, 3rd joints, tips) and their parent joints
_CHILD = [c for level in LEVELS for c in level]
_PARENT = [PARENTS[c] for c in _CHILD]


def resize_bones(target: np.ndarray, model_rel: np.ndarray) -> np.ndarray:
    """Rebuild ``target`` with the model's bone lengths and centre it at the middle MCP.

    The target's bone directions are kept (the public fitter's preprocessing of the 3D target).

    Parameters
    ----------
    target
        (B, 21, 3) canonical joints (any centring, key-bone units).
    model_rel
        (B, 21, 3) or (21, 3) model joints in the same units.

    Returns
    -------
        (B, 21, 3) resized target centred at joint 9.

    """
    t = np.asarray(target, np.float64)
    m = np.broadcast_to(np.asarray(model_rel, np.float64), t.shape)
    # all 20 bones at once, in level order (bases, 2nd, 3rd joints, tips; thumb..pinky each)
    d = t[:, _CHILD] - t[:, _PARENT]
    n = np.linalg.norm(d, axis=-1, keepdims=True)
    length = np.linalg.norm(m[:, _CHILD] - m[:, _PARENT], axis=-1, keepdims=True)
    bone = np.where(n > 1e-9, d / np.maximum(n, 1e-12), 0.0) * length
    out = np.zeros_like(t)
    # each joint = its parent + its bone: the running sum down every finger (wrist at 0)
    out[:, _CHILD] = np.cumsum(bone.reshape(len(t), 4, 5, 3), 1).reshape(len(t), 20, 3)
    return out - out[:, ROOT : ROOT + 1]


def kabsch(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Return rotations R (B, 3, 3) minimising sum ||R src_k - dst_k||^2 (centred sets).

    The point sets are (B, N, 3).
    """
    return rotation_onto(src - src.mean(1, keepdims=True), dst - dst.mean(1, keepdims=True))


def _rays(intr: CameraIntrinsics, px: np.ndarray) -> np.ndarray:
    """(..., 2) pixels -> (..., 3) unit viewing rays."""
    r = intr.rays(px)
    return r / np.linalg.norm(r, axis=-1, keepdims=True)


def _rotation_to_z(d: np.ndarray) -> np.ndarray:
    """Minimal rotation taking unit vector d (3,) onto +z."""
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(d, z)
    s, c = np.linalg.norm(v), float(d @ z)
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]]) / s
    ang = np.arctan2(s, c)
    return np.eye(3) + np.sin(ang) * k + (1 - np.cos(ang)) * (k @ k)


def init_translation(
    keypoints_2d: np.ndarray,
    joints_rel: np.ndarray,
    intrinsics: CameraIntrinsics,
    valid: np.ndarray | None = None,
    method: str = "projection",
) -> np.ndarray:
    """Camera-frame position (3,) of the root joint (middle MCP, joint 9) of one hand.

    ``method='projection'`` is the paper's projection algorithm (Lin et al. 2019): the root's
    viewing ray fixes the direction; the partner joint (wrist or pinky MCP, whichever lies farther
    from the root in the image) is rotated with the pose into a virtual camera looking along that
    ray, and similar triangles ``r = h / l2d`` (h: the partner's lateral offset from the ray in
    metres, l2d its normalised image distance) give the partner's depth; the root's depth is
    ``r - w`` (w: the partner's depth offset). ``method='linear'`` solves the translation by linear
    least squares over all valid joints (the DLT form of the projection equations). The projection
    method falls back to the linear one when the root or both partners are missing or degenerate.

    Parameters
    ----------
    keypoints_2d
        (21, 2) pixels.
    joints_rel
        (21, 3) the hand's 3D joints in metres in camera-aligned axes, any origin (e.g. the
        canonical pose times the model's key bone, or the model's current joints).
    intrinsics
        the camera.
    valid
        (21,) bool mask of usable 2D joints (default: all finite).
    method
        'projection' or 'linear'.

    Raises
    ------
    FitError
        too few joints, or the solution puts the hand behind the camera.

    """
    q = np.asarray(keypoints_2d, np.float64)
    p = np.asarray(joints_rel, np.float64)
    p = p - p[ROOT]
    ok = np.all(np.isfinite(q), -1) & np.all(np.isfinite(p), -1)
    if valid is not None:
        ok &= np.asarray(valid, bool)
    if method == "projection" and ok[ROOT]:
        partners = [k for k in (0, 17) if ok[k]]
        if partners:
            k = max(partners, key=lambda j: float(np.linalg.norm(q[j] - q[ROOT])))
            d_root = _rays(intrinsics, q[ROOT])
            rc = _rotation_to_z(d_root)
            d_p = rc @ _rays(intrinsics, q[k])
            l2d = np.hypot(d_p[0], d_p[1]) / max(d_p[2], 1e-9)
            o = rc @ p[k]
            h, w = np.hypot(o[0], o[1]), o[2]
            if l2d > 1e-6 and h > 1e-6 and d_p[2] > 0:
                depth = h / l2d - w
                if depth > 0:
                    return depth * d_root
    if ok.sum() < 2:
        raise FitError(f"need at least 2 valid joints to place the hand, got {int(ok.sum())}")
    # linear least squares: fx (px + tx) + (cx - u)(pz + tz) = 0, likewise for y
    u, v = q[ok, 0], q[ok, 1]
    pk = p[ok]
    n = len(u)
    a = np.zeros((2 * n, 3))
    b = np.zeros(2 * n)
    a[:n, 0], a[:n, 2] = intrinsics.fx, intrinsics.cx - u
    b[:n] = -intrinsics.fx * pk[:, 0] - (intrinsics.cx - u) * pk[:, 2]
    a[n:, 1], a[n:, 2] = intrinsics.fy, intrinsics.cy - v
    b[n:] = -intrinsics.fy * pk[:, 1] - (intrinsics.cy - v) * pk[:, 2]
    t, *_ = np.linalg.lstsq(a, b, rcond=None)
    if not np.all(np.isfinite(t)) or t[2] <= 0:
        raise FitError(f"the keypoints place the hand behind the camera (root depth {t[2]:.3f} m)")
    return t
