# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Drawing hands on images: the skeletons of the annotated image topic and of reports."""

from __future__ import annotations

import numpy as np

from .joints import BONES
from .types import HandSide

#: RGB colours per side.
SIDE_COLOURS = {HandSide.LEFT: (255, 140, 0), HandSide.RIGHT: (0, 170, 255)}


def draw_skeleton(
    img: np.ndarray,
    uv: np.ndarray,
    side: HandSide,
    valid: np.ndarray | None = None,
    thickness: int = 2,
    label: str | None = None,
) -> None:
    """Draw a 21-point skeleton (image pixels) in place on an (H, W, 3) RGB uint8 image."""
    import cv2

    colour = SIDE_COLOURS[HandSide(side)]
    uv = np.asarray(uv, float)
    ok = (
        np.all(np.isfinite(uv), axis=1)
        if valid is None
        else (np.asarray(valid, bool) & np.all(np.isfinite(uv), 1))
    )
    lim = 4 * max(img.shape[:2])
    ok &= np.all(np.abs(uv) < lim, axis=1)
    pts = np.round(np.where(ok[:, None], uv, 0)).astype(int)
    for a, b in BONES:
        if ok[a] and ok[b]:
            cv2.line(img, tuple(pts[a]), tuple(pts[b]), colour, thickness, cv2.LINE_AA)
    for i in np.flatnonzero(ok):
        cv2.circle(img, tuple(pts[i]), thickness + 1, (255, 255, 255), -1, cv2.LINE_AA)
    if label and ok[0]:
        cv2.putText(
            img,
            label,
            (int(pts[0][0]) + 5, int(pts[0][1]) + 15),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.5,
            colour,
            1,
            cv2.LINE_AA,
        )
