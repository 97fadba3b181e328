# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Approximate hand masks drawn from 21 landmarks.

Shared by stage 1's MediaPipe backend, stage 2's other-hand channel and its training.

:func:`landmark_mask`: MediaPipe has no segmentation output, so the mask is the filled convex hull
of the palm points plus capsules along the finger bones, with widths proportional to the hand's
size, then dilated. It follows the visible silhouette only roughly (finger widths are a fixed
fraction, the wrist ends at the wrist landmark, no occlusion reasoning) and is meant for the
other-hand channel and for visualisation, not as a segmentation metric.
"""

from __future__ import annotations

import numpy as np

from ..joints import BONES

PALM = (0, 1, 2, 5, 9, 13, 17)


def hand_scale(keypoints: np.ndarray) -> float:
    """Return a size of the hand in pixels: the larger of two spans of the palm.

    max(wrist -> middle MCP, index MCP -> pinky MCP * 1.3).
    """
    k = np.asarray(keypoints, float)
    return float(max(np.linalg.norm(k[9] - k[0]), 1.3 * np.linalg.norm(k[17] - k[5]), 1.0))


def landmark_mask(
    keypoints: np.ndarray,
    height: int,
    width: int,
    finger_width: float = 0.22,
    dilate: float = 0.06,
) -> tuple[np.ndarray, np.ndarray]:
    """Approximate hand mask from 21 landmarks (see the module docstring).

    Parameters
    ----------
    keypoints
        (21, 2) pixels in the image.
    height, width
        image size in pixels.
    finger_width
        capsule diameter as a fraction of :func:`hand_scale`.
    dilate
        dilation radius as a fraction of :func:`hand_scale`.

    Returns
    -------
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
