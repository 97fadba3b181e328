"""From network outputs or landmarks to per-hand masks, energies and boxes.

- :func:`energy_to_box`: the paper's detection step: threshold the hand energy at ``tau`` (0.5), a
  morphological close (dilate then erode; the public Ego2Hands code used an open instead: ``op='open'``)
  with a ``kernel`` x ``kernel`` square (3), then the bounding box of the largest connected component.
- :func:`landmark_mask`: an *approximate* hand mask drawn from 21 landmarks (MediaPipe has no
  segmentation output): the filled convex hull of the palm points plus capsules along the finger bones,
  with widths proportional to the hand's size, then dilated. It follows the visible silhouette only
  roughly (finger widths are a fixed fraction, the wrist ends at the wrist landmark, no occlusion
  reasoning) and is meant for the other-hand channel and for visualisation, not as a segmentation metric.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..joints import BONES

PALM = (0, 1, 2, 5, 9, 13, 17)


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


def energy_to_box(energy: np.ndarray, tau: float = 0.5, kernel: int = 3, op: str = "close",
                  min_area: int = 4) -> "tuple[np.ndarray, np.ndarray] | None":
    """Box of the largest blob of ``energy > tau`` after the morphological step.

    Args:
        energy: (H, W) float hand energy in [0, 1].
    Returns:
        (box (4,) float x0, y0, x1, y1 with x1/y1 exclusive, blob (H, W) bool), or None when no blob
        has ``min_area`` pixels.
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


def hand_scale(keypoints: np.ndarray) -> float:
    """A size of the hand in pixels: max(wrist -> middle MCP, index MCP -> pinky MCP * 1.3)."""
    k = np.asarray(keypoints, float)
    return float(max(np.linalg.norm(k[9] - k[0]), 1.3 * np.linalg.norm(k[17] - k[5]), 1.0))


def keypoint_box(keypoints: np.ndarray, width: int, height: int, margin: float = 0.15) -> np.ndarray:
    """Box around the keypoints, grown by ``margin`` x its longer side, clipped to the image. (4,) float."""
    k = np.asarray(keypoints, float)
    lo, hi = k.min(0), k.max(0)
    pad = margin * max(hi[0] - lo[0], hi[1] - lo[1], 1.0)
    return np.array([max(lo[0] - pad, 0.0), max(lo[1] - pad, 0.0),
                     min(hi[0] + pad, float(width)), min(hi[1] + pad, float(height))])


def landmark_mask(keypoints: np.ndarray, height: int, width: int, finger_width: float = 0.22,
                  dilate: float = 0.06) -> "tuple[np.ndarray, np.ndarray]":
    """Approximate hand mask from 21 landmarks (see the module docstring).

    Args:
        keypoints: (21, 2) pixels in the image.
        finger_width: capsule diameter as a fraction of :func:`hand_scale`.
        dilate: dilation radius as a fraction of :func:`hand_scale`.
    Returns:
        mask (H, W) uint8 0/255 and energy (H, W) float32 in [0, 1] (distance to the mask border,
        normalised, so it peaks on the palm: a stand-in for the Ego2Hands energy).
    """
    import cv2

    k = np.asarray(keypoints, float)
    mask = np.zeros((height, width), np.uint8)
    energy = np.zeros((height, width), np.float32)
    if k.shape != (21, 2) or not np.all(np.isfinite(k)):
        return mask, energy
    s = hand_scale(k)
    pad = int(np.ceil(s * (finger_width + dilate) + 2))
    x0 = max(int(np.floor(k[:, 0].min())) - pad, 0)
    y0 = max(int(np.floor(k[:, 1].min())) - pad, 0)
    x1 = min(int(np.ceil(k[:, 0].max())) + pad + 1, width)
    y1 = min(int(np.ceil(k[:, 1].max())) + pad + 1, height)
    if x1 <= x0 or y1 <= y0:
        return mask, energy
    roi = np.zeros((y1 - y0, x1 - x0), np.uint8)
    shift = 4  # sub-pixel drawing
    pts = np.round((k - [x0, y0]) * (1 << shift)).astype(np.int32)
    cv2.fillConvexPoly(roi, cv2.convexHull(pts[list(PALM)]), 255, cv2.LINE_8, shift)
    thick = max(int(round(finger_width * s)), 1)
    for a, b in BONES:
        cv2.line(roi, tuple(pts[a]), tuple(pts[b]), 255, thick, cv2.LINE_8, shift)
    r = int(round(dilate * s))
    if r > 0:
        roi = cv2.dilate(roi, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))
    mask[y0:y1, x0:x1] = roi
    dist = cv2.distanceTransform(roi, cv2.DIST_L2, 3)
    m = float(dist.max())
    if m > 0:
        energy[y0:y1, x0:x1] = dist / m
    return mask, energy
