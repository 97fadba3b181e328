# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Coordinate frames attached to a hand's 21 joints (the wrist frame published per track)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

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
    x = j[MIDDLE_MCP] - j[WRIST]
    a, b = j[_INDEX_MCP] - j[WRIST], j[_PINKY_MCP] - j[WRIST]
    z = np.cross(a, b) if HandSide(side) == HandSide.RIGHT else np.cross(b, a)
    nx = np.linalg.norm(x)
    if not (np.all(np.isfinite(j)) and nx > 1e-9):
        return pos, np.array([0.0, 0.0, 0.0, 1.0])
    x = x / nx
    z = z - np.dot(z, x) * x
    nz = np.linalg.norm(z)
    if nz < 1e-9:
        return pos, np.array([0.0, 0.0, 0.0, 1.0])
    z = z / nz
    y = np.cross(z, x)
    return pos, Rotation.from_matrix(np.stack([x, y, z], axis=1)).as_quat()
