# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Square crops around hand boxes, as 2x3 affines, with optional horizontal mirroring.

Left hands are processed as mirrored right hands: the crop affine then includes the flip, so
decoding keypoints through :meth:`CropTransform.crop_to_image` returns unmirrored image pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..types import HandSide
from .heatmaps import HEATMAP_SIZE


@dataclass(frozen=True)
class CropTransform:
    """Affine map between full-image pixels and a ``size`` x ``size`` crop.

    ``image_to_crop`` is (2, 3): crop_xy = A @ [x, y, 1]. ``mirrored`` tells whether the crop is
    flipped.
    """

    image_to_crop: np.ndarray
    size: int
    mirrored: bool = False

    @property
    def crop_to_image(self) -> np.ndarray:
        """(2, 3) inverse affine: image_xy = A @ [u, v, 1]."""
        m = np.vstack([self.image_to_crop, [0.0, 0.0, 1.0]])
        return np.linalg.inv(m)[:2]

    def to_crop(self, pts: np.ndarray) -> np.ndarray:
        """(..., 2) image pixels -> crop pixels."""
        p = np.asarray(pts, float)
        return p @ self.image_to_crop[:, :2].T + self.image_to_crop[:, 2]

    def to_image(self, pts: np.ndarray) -> np.ndarray:
        """(..., 2) crop pixels -> image pixels."""
        a = self.crop_to_image
        return np.asarray(pts, float) @ a[:, :2].T + a[:, 2]

    def rescaled(self, new_size: int) -> CropTransform:
        """Return the same crop sampled at another resolution (e.g. 224 input -> 56 heatmaps)."""
        s = new_size / self.size
        return CropTransform(self.image_to_crop * s, new_size, self.mirrored)

    def warp(self, image: np.ndarray, border_value: int = 0) -> np.ndarray:
        """Sample the crop from ``image`` (H, W[, C]) with bilinear interpolation (OpenCV)."""
        import cv2

        return cv2.warpAffine(
            image,
            self.image_to_crop.astype(np.float64),
            (self.size, self.size),
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=border_value,
        )


def square_crop_transform(
    box: np.ndarray,
    size: int,
    scale: float = 1.5,
    mirror: bool = False,
    shift: tuple[float, float] = (0.0, 0.0),
) -> CropTransform:
    """Make a square crop centred on ``box`` (x0, y0, x1, y1), ``size`` x ``size`` pixels.

    The crop's side is ``scale`` * max(box side).

    ``shift`` moves the centre by a fraction of the side (crop jitter). The crop may extend past
    the image: out-of-image pixels are filled by :meth:`CropTransform.warp`.
    """
    b = np.asarray(box, float).reshape(-1)
    if b.size != 4 or not np.all(np.isfinite(b)):
        raise InputError(f"box must be 4 finite numbers (x0, y0, x1, y1), got {b.tolist()}")
    if b[2] <= b[0] or b[3] <= b[1]:
        raise InputError(f"box must have positive width and height, got {b.tolist()}")
    if size <= 0 or scale <= 0:
        raise InputError(f"crop size and scale must be positive, got size={size} scale={scale}")
    side = scale * max(b[2] - b[0], b[3] - b[1])
    cx = 0.5 * (b[0] + b[2]) + shift[0] * side
    cy = 0.5 * (b[1] + b[3]) + shift[1] * side
    s = size / side
    if mirror:
        a = np.array([[-s, 0.0, s * cx + size / 2.0], [0.0, s, -s * cy + size / 2.0]])
    else:
        a = np.array([[s, 0.0, -s * cx + size / 2.0], [0.0, s, -s * cy + size / 2.0]])
    return CropTransform(a, int(size), bool(mirror))


def heatmap_crop(box: np.ndarray, side: HandSide, scale: float) -> CropTransform:
    """Return a hand box's 56x56 heatmap crop (mirrored for left hands), as stage 2 makes it."""
    return square_crop_transform(box, HEATMAP_SIZE, scale=scale, mirror=side == HandSide.LEFT)


def crop_centres(crop_to_image: np.ndarray, size: int = HEATMAP_SIZE) -> np.ndarray:
    """(B, 2, 3) crop-to-image affines -> (B, 2) image pixels of the crop centres (size / 2)."""
    a = np.asarray(crop_to_image, float).reshape(-1, 2, 3)
    return a[:, :, :2] @ np.array([size / 2.0, size / 2.0]) + a[:, :, 2]
