# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""From network outputs or landmarks to per-hand masks, energies and boxes.

- :func:`energy_to_box`: the paper's detection step: threshold the hand energy at ``tau`` (0.5), a
  morphological close (dilate then erode; the public Ego2Hands code used an open instead:
  ``op='open'``) with a ``kernel`` x ``kernel`` square (3), then the bounding box of the largest
  connected component.
- :func:`~ego2hands_ros.core.geometry.masks.landmark_mask` (shared layer, re-exported here): an
  approximate hand mask drawn from 21 landmarks.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..geometry.masks import hand_scale, landmark_mask

__all__ = ["energy_to_box", "keypoint_box", "landmark_mask", "hand_scale"]


def _morph(binary: np.ndarray, kernel: int, op: str) -> np.ndarray:
    import cv2

    if kernel <= 1:
        return binary
    k = np.ones((int(kernel), int(kernel)), np.uint8)
    if op == "close":
        return cv2.morphologyEx(binary, cv2.MORPH_CLOSE, k)
    if op == "open":
        return cv2.morphologyEx(binary, cv2.MORPH_OPEN, k)
    raise InputError(f"morphology op must be 'close' or 'open', got {op!r}")


def energy_to_box(
    energy: np.ndarray, tau: float = 0.5, kernel: int = 3, op: str = "close", min_area: int = 4
) -> tuple[np.ndarray, np.ndarray] | None:
    """Box of the largest blob of ``energy > tau`` after the morphological step.

    Parameters
    ----------
    energy
        (H, W) float hand energy in [0, 1].
    tau
        energy threshold.
    kernel, op
        the morphological step: kernel side in pixels, 'close' or 'open' (``kernel <= 1``: none).
    min_area
        the smallest blob, in pixels.

    Returns
    -------
        (box (4,) float x0, y0, x1, y1 with x1/y1 exclusive, blob (H, W) bool), or None when no
        blob has ``min_area`` pixels.

    """
    import cv2

    e = np.asarray(energy, dtype=np.float32)
    if e.ndim != 2:
        raise InputError(f"energy must be (H, W), got {e.shape}")
    binary = _morph((np.nan_to_num(e, nan=0.0) > tau).astype(np.uint8), kernel, op)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(binary, connectivity=8)
    if n <= 1:
        return None
    best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    if stats[best, cv2.CC_STAT_AREA] < min_area:
        return None
    x, y, w, h = (int(v) for v in stats[best, :4])
    return np.array([x, y, x + w, y + h], dtype=float), labels == best


def keypoint_box(
    keypoints: np.ndarray, width: int, height: int, margin: float = 0.15
) -> np.ndarray:
    """Return the keypoints' box, grown by ``margin`` x its longer side, clipped; (4,)."""
    k = np.asarray(keypoints, float)
    lo, hi = k.min(0), k.max(0)
    pad = margin * max(hi[0] - lo[0], hi[1] - lo[1], 1.0)
    return np.array(
        [
            max(lo[0] - pad, 0.0),
            max(lo[1] - pad, 0.0),
            min(hi[0] + pad, float(width)),
            min(hi[1] + pad, float(height)),
        ]
    )
