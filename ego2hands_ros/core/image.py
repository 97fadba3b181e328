# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Image input checks shared by the vision stages (segmentation and 2D pose).

Accepted: (H, W, 3) uint8 RGB. Converted: (H, W) or (H, W, 1) grayscale -> RGB by repeating the
channel, (H, W, 4) RGBA -> RGB by dropping alpha. Rejected with :class:`InputError`: anything that
is not a numpy array, other channel counts, non-uint8 dtypes (convert with
``np.clip(img, 0, 255).astype(np.uint8)``), empty images. Images smaller than :data:`MIN_SIDE` in
either side are valid but hold no findable hand: callers return an empty result for them.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError

#: Below this many pixels in height or width no hand is searched for (an empty result, not an
# error).
MIN_SIDE = 16


def as_rgb_uint8(image: np.ndarray) -> np.ndarray:
    """Check and normalise an image to (H, W, 3) uint8 RGB (rules: see the module docstring)."""
    if not isinstance(image, np.ndarray):
        raise InputError(
            f"image must be a numpy array (H, W, 3) uint8 RGB, got {type(image).__name__}"
        )
    if image.dtype != np.uint8:
        raise InputError(
            f"image must be uint8, got {image.dtype}: convert with "
            f"np.clip(img, 0, 255).astype(np.uint8) (scale floats in [0, 1] by 255 first)"
        )
    if image.ndim == 2:
        image = image[:, :, None]
    if image.ndim != 3:
        raise InputError(f"image must have shape (H, W, 3), got {image.shape}")
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise InputError(f"image is empty: shape {image.shape}")
    c = image.shape[2]
    if c == 3:
        return image
    if c == 1:
        return np.repeat(image, 3, axis=2)
    if c == 4:
        return image[:, :, :3]
    raise InputError(
        f"image must have 1 (gray), 3 (RGB) or 4 (RGBA) channels, got {c} (shape {image.shape})"
    )


def too_small(image: np.ndarray) -> bool:
    """Return True when the image is below :data:`MIN_SIDE` in either side (no hands)."""
    return min(image.shape[0], image.shape[1]) < MIN_SIDE


def box_is_usable(box: np.ndarray, width: int, height: int, min_side: float = 2.0) -> bool:
    """Return True for a finite box (x0, y0, x1, y1) of positive size overlapping the image."""
    b = np.asarray(box, dtype=float).reshape(-1)
    if b.size != 4 or not np.all(np.isfinite(b)):
        return False
    if b[2] - b[0] < min_side or b[3] - b[1] < min_side:
        return False
    return b[2] > 0 and b[3] > 0 and b[0] < width and b[1] < height
