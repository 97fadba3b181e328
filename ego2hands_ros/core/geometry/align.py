# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Rigid alignment of point sets that share their origin (batched, numpy)."""

from __future__ import annotations

import numpy as np


def rotation_onto(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Return the (B, 3, 3) rotations R minimising sum_k ||R src_k - dst_k||^2.

    ``src`` and ``dst`` are (B, N, 3) point sets about a common origin (no centring: e.g. two hand
    poses centred on the same joint). Kabsch's solution, proper rotations only (det +1).
    """
    s, d = np.asarray(src, np.float64), np.asarray(dst, np.float64)
    u, _, vt = np.linalg.svd(np.swapaxes(s, 1, 2) @ d)
    v, ut = np.swapaxes(vt, 1, 2), np.swapaxes(u, 1, 2)
    fix = np.ones((len(s), 3))
    fix[:, 2] = np.where(np.linalg.det(v @ ut) < 0, -1.0, 1.0)
    return v @ (fix[:, :, None] * ut)


def rotate_onto(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Return ``src`` (B, N, 3) turned by :func:`rotation_onto` onto ``dst``."""
    return np.einsum("bij,bkj->bki", rotation_onto(src, dst), np.asarray(src, np.float64))


__all__ = ["rotation_onto", "rotate_onto"]
