# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Coordinate frames attached to a hand's 21 joints (the wrist frame published per track)."""

from __future__ import annotations

import math

import numpy as np

from ..joints import MIDDLE_MCP, WRIST
from ..types import HandSide

_INDEX_MCP, _PINKY_MCP = 5, 17


def wrist_frame(joints: np.ndarray, side: HandSide) -> tuple[np.ndarray, np.ndarray]:
    """Return the wrist frame of one hand, in the joints' frame.

    Origin at the wrist; x towards the middle MCP; z the palm normal pointing out of the palm; y =
    z x x. The frame is right-handed for both sides (a left hand's palm normal is computed with the
    mirrored cross product), so a TF consumer can use it directly.

    Parameters
    ----------
    joints
        (21, 3) joints in the project's order (metres, any right-handed frame).
    side
        which hand.

    Returns
    -------
        position (3,) and orientation quaternion (4,) as (x, y, z, w); the identity orientation
        when the joints are degenerate or not finite (position then is the wrist as given, possibly
        NaN).

    """
    j = np.asarray(joints, dtype=float).reshape(21, 3)
    pos = j[WRIST].copy()
    if not np.all(np.isfinite(j)):
        return pos, np.array([0.0, 0.0, 0.0, 1.0])
    w, m, a, b = j[[WRIST, MIDDLE_MCP, _INDEX_MCP, _PINKY_MCP]].tolist()
    x = [m[0] - w[0], m[1] - w[1], m[2] - w[2]]
    a = [a[0] - w[0], a[1] - w[1], a[2] - w[2]]
    b = [b[0] - w[0], b[1] - w[1], b[2] - w[2]]
    z = _cross(a, b) if HandSide(side) == HandSide.RIGHT else _cross(b, a)
    nx = math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2])
    if not nx > 1e-9:
        return pos, np.array([0.0, 0.0, 0.0, 1.0])
    x = [x[0] / nx, x[1] / nx, x[2] / nx]
    d = z[0] * x[0] + z[1] * x[1] + z[2] * x[2]
    z = [z[0] - d * x[0], z[1] - d * x[1], z[2] - d * x[2]]
    nz = math.sqrt(z[0] * z[0] + z[1] * z[1] + z[2] * z[2])
    if nz < 1e-9:
        return pos, np.array([0.0, 0.0, 0.0, 1.0])
    z = [z[0] / nz, z[1] / nz, z[2] / nz]
    y = _cross(z, x)
    # columns x, y, z
    rot = ((x[0], y[0], z[0]), (x[1], y[1], z[1]), (x[2], y[2], z[2]))
    return pos, _matrix_to_quat(rot)


def _cross(a: list, b: list) -> list:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _matrix_to_quat(m: tuple) -> np.ndarray:
    """Return the unit quaternion (x, y, z, w) of a rotation matrix (nested rows).

    Computed from the largest of the trace and the diagonal (Shepperd's method, the choice scipy's
    ``Rotation.from_matrix`` makes, so the sign of the result is the same).
    """
    tr = m[0][0] + m[1][1] + m[2][2]
    choice = max(range(4), key=lambda c: (m[c][c] if c < 3 else tr, -c))
    q = [0.0, 0.0, 0.0, 0.0]
    if choice == 3:
        q = [m[2][1] - m[1][2], m[0][2] - m[2][0], m[1][0] - m[0][1], 1.0 + tr]
    else:
        i = choice
        k1, k2 = (i + 1) % 3, (i + 2) % 3
        q[i] = 1.0 - tr + 2.0 * m[i][i]
        q[k1] = m[k1][i] + m[i][k1]
        q[k2] = m[k2][i] + m[i][k2]
        q[3] = m[k2][k1] - m[k1][k2]
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return np.array([q[0] / n, q[1] / n, q[2] / n, q[3] / n])
