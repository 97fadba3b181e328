# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Axis-angle rotations (Rodrigues) in torch and numpy, and the SO(3) right Jacobian.

The right Jacobian ``J_r(theta)`` relates a change of the axis-angle vector to a body-frame
rotation increment: ``Exp(theta + d) ~= Exp(theta) Exp(J_r(theta) d)`` (Chirikjian, *Stochastic
Models, Information Theory, and Lie Groups*, vol. 2, eq. 10.86). The fast ManoFit solver uses it
for analytic Jacobians of joint positions with respect to MANO's axis-angle parameters.
"""

from __future__ import annotations

import numpy as np
import torch

_EPS = 1e-8


# [v]x = v @ _SKEW_BASIS reshaped to 3x3 (one matmul instead of nine stacked components)
_SKEW_BASIS = np.zeros((3, 9))
_SKEW_BASIS[2, 1], _SKEW_BASIS[1, 2] = -1.0, 1.0
_SKEW_BASIS[2, 3], _SKEW_BASIS[0, 5] = 1.0, -1.0
_SKEW_BASIS[1, 6], _SKEW_BASIS[0, 7] = -1.0, 1.0


_NEG_SKEW_BASIS = -_SKEW_BASIS


def skew_np(v: np.ndarray) -> np.ndarray:
    """(..., 3) vectors -> (..., 3, 3) cross-product matrices ``[v]x``."""
    v = np.asarray(v, dtype=np.float64)
    return (v @ _SKEW_BASIS).reshape(v.shape[:-1] + (3, 3))


def neg_skew_np(v: np.ndarray) -> np.ndarray:
    """(..., 3) vectors -> ``-[v]x`` (exactly ``-skew_np(v)``, in one step)."""
    v = np.asarray(v, dtype=np.float64)
    return (v @ _NEG_SKEW_BASIS).reshape(v.shape[:-1] + (3, 3))


def _coeffs_np(angle: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """sin(a)/a, (1-cos a)/a^2, (a-sin a)/a^3 with Taylor series near 0. angle: (...,)."""
    small = angle < 1e-4
    any_small = bool(small.any())
    safe = np.where(small, 1.0, angle) if any_small else angle
    sin, cos = np.sin(safe), np.cos(safe)
    inv = 1.0 / safe
    inv2 = inv * inv
    a = sin * inv
    b = (1.0 - cos) * inv2
    c = (safe - sin) * (inv2 * inv)
    if any_small:
        a2 = angle * angle
        a = np.where(small, 1.0 - a2 / 6.0, a)
        b = np.where(small, 0.5 - a2 / 24.0, b)
        c = np.where(small, 1.0 / 6.0 - a2 / 120.0, c)
    return a, b, c


def rotation_series_np(
    aa: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return the coefficients a, b, c (...,), [aa]x and [aa]x^2 (..., 3, 3) of ``aa`` (..., 3).

    They are shared by Rodrigues' formula ``R = I + a [aa]x + b [aa]x^2`` and the right Jacobian
    ``J_r = I - b [aa]x + c [aa]x^2``.
    """
    aa = np.asarray(aa, dtype=np.float64)
    a, b, c = _coeffs_np(np.sqrt(np.add.reduce(aa * aa, -1)))  # np.linalg.norm's arithmetic
    k = skew_np(aa)
    return a, b, c, k, k @ k


def axis_angle_to_matrix_np(aa: np.ndarray) -> np.ndarray:
    """(..., 3) axis-angle -> (..., 3, 3) rotation matrices (float64)."""
    a, b, _, k, k2 = rotation_series_np(aa)
    return np.eye(3) + a[..., None, None] * k + b[..., None, None] * k2


def rotation_and_right_jacobian_np(aa: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Map (..., 3) axis-angle to rotation matrices and right Jacobians, both (..., 3, 3).

    Both come from one pass.
    """
    a, b, c, k, k2 = rotation_series_np(aa)
    eye = np.eye(3)
    return (
        eye + a[..., None, None] * k + b[..., None, None] * k2,
        eye - b[..., None, None] * k + c[..., None, None] * k2,
    )


def right_jacobian_np(aa: np.ndarray) -> np.ndarray:
    """(..., 3) axis-angle -> (..., 3, 3) SO(3) right Jacobian ``I - b[t]x + c[t]x^2``."""
    _, b, c, k, k2 = rotation_series_np(aa)
    return np.eye(3) - b[..., None, None] * k + c[..., None, None] * k2


def matrix_to_axis_angle_np(rot: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 3) axis-angle with angle in [0, pi]."""
    r = np.asarray(rot, dtype=np.float64)
    cos = np.clip((np.trace(r, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos)
    w = np.stack(
        [r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0], r[..., 1, 0] - r[..., 0, 1]], -1
    )
    sin = np.sin(angle)
    out = np.empty(r.shape[:-2] + (3,))
    general = sin > 1e-6
    out[general] = w[general] * (angle[general] / (2.0 * sin[general]))[..., None]
    small = (~general) & (angle < 1.0)
    out[small] = 0.5 * w[small]
    near_pi = (~general) & (angle >= 1.0)
    if np.any(near_pi):
        rp = r[near_pi]
        diag = np.clip((np.diagonal(rp, axis1=-2, axis2=-1) + 1.0) / 2.0, 0.0, None)
        axis = np.sqrt(diag)
        # fix signs from the off-diagonal terms relative to the largest component
        idx = np.argmax(axis, axis=-1)
        for n in range(rp.shape[0]):
            i = idx[n]
            for j in range(3):
                if j != i:
                    axis[n, j] = (rp[n, i, j] + rp[n, j, i]) / (4.0 * axis[n, i])
        axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
        out[near_pi] = axis * angle[near_pi][..., None]
    return out


def wrap_axis_angle_np(aa: np.ndarray) -> np.ndarray:
    """Map (..., 3) axis-angle to the same rotation with angle <= pi.

    This keeps the optimiser well conditioned.
    """
    aa = np.asarray(aa, dtype=np.float64)
    big = np.sqrt(np.add.reduce(aa * aa, -1)) > np.pi  # np.linalg.norm(aa, axis=-1) > pi
    if not big.any():
        return aa
    out = aa.copy()
    out[big] = matrix_to_axis_angle_np(axis_angle_to_matrix_np(aa[big]))
    return out


def axis_angle_to_matrix(aa: torch.Tensor) -> torch.Tensor:
    """Map (..., 3) axis-angle to (..., 3, 3) rotation matrices (differentiable, also at 0)."""
    angle2 = (aa * aa).sum(-1, keepdim=True)
    angle = torch.sqrt(angle2 + _EPS)
    axis = aa / angle
    cos = torch.cos(angle)[..., None]
    sin = torch.sin(angle)[..., None]
    x, y, z = axis.unbind(-1)
    zero = torch.zeros_like(x)
    k = torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], -1).reshape(aa.shape[:-1] + (3, 3))
    eye = torch.eye(3, dtype=aa.dtype, device=aa.device).expand(k.shape)
    return eye + sin * k + (1.0 - cos) * (k @ k)
