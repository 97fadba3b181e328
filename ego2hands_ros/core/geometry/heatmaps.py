# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Gaussian keypoint heatmaps and the heatmap contract shared by stages 2 and 3.

Rendering in numpy and torch (batched) and sub-pixel decoding.

Pixel convention: a keypoint at heatmap coordinate (u, v) peaks at column u, row v (pixel centres
at integer coordinates), so decoding returns the same (u, v) for an unclipped Gaussian.

Crop convention (:func:`~ego2hands_ros.core.geometry.crop.square_crop_transform`, and the synthetic
training crops): the crop centre maps to (size / 2, size / 2) = (28, 28), and a left hand is the
mirror image about that centre, so mirroring a keypoint is ``u -> size - u`` (:func:`mirror_u`).
Flipping a map *array* (``maps[..., ::-1]``) is a different map, ``u -> size - 1 - u``: mirror
keypoints, not arrays.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError
from ..joints import NUM_KEYPOINTS

if TYPE_CHECKING:
    import torch

#: Side of the square heatmaps of stages 2 and 3 (the one definition).
HEATMAP_SIZE = 56
#: Gaussian sigma (heatmap pixels) of stage 3's input maps, re-rendered from 2D keypoints as the
# public
#: code does.
CANONICAL_SIGMA = 4.0


def mirror_u(
    u: float | np.ndarray | torch.Tensor, size: int = HEATMAP_SIZE
) -> float | np.ndarray | torch.Tensor:
    """Mirror heatmap u coordinates about the crop centre (``size / 2``): ``size - u``.

    Turns a left hand's keypoints in an unmirrored crop into the right-hand view of the same crop
    (and back). Works on numpy arrays, torch tensors and floats.
    """
    return size - u


def render_heatmaps(
    uv: np.ndarray, size: int = HEATMAP_SIZE, sigma: float = 2.0, visible: np.ndarray | None = None
) -> np.ndarray:
    """Render one Gaussian map per keypoint.

    Parameters
    ----------
    uv
        (..., K, 2) keypoints in heatmap pixels.
    size
        map side in pixels.
    sigma
        Gaussian std in heatmap pixels.
    visible
        optional (..., K) bool; hidden or non-finite keypoints give all-zero maps.

    Returns
    -------
        (..., K, size, size) float32 maps with peak 1.

    """
    uv = np.asarray(uv, np.float32)
    if uv.shape[-1] != 2:
        raise InputError(f"keypoints must have shape (..., K, 2), got {uv.shape}")
    ok = np.all(np.isfinite(uv), axis=-1)
    if visible is not None:
        ok &= np.asarray(visible, bool)
    uvs = np.where(ok[..., None], uv, 0.0)
    grid = np.arange(size, dtype=np.float32)
    gx = np.exp(-((grid - uvs[..., 0:1]) ** 2) / (2 * sigma**2))  # (..., K, size)
    gy = np.exp(-((grid - uvs[..., 1:2]) ** 2) / (2 * sigma**2)) * ok[..., None]
    # one pass over the maps: the hidden keypoints' rows are already zero
    return (gy[..., :, None] * gx[..., None, :]).astype(np.float32, copy=False)


def render_heatmaps_torch(
    uv: torch.Tensor,
    size: int = HEATMAP_SIZE,
    sigma: float = 2.0,
    visible: torch.Tensor | None = None,
) -> torch.Tensor:
    """Render heatmaps in torch for training: uv (B, K, 2) -> (B, K, size, size).

    The torch version of :func:`render_heatmaps`.
    """
    import torch

    ok = torch.isfinite(uv).all(-1)
    if visible is not None:
        ok = ok & visible.bool()
    uvs = torch.where(ok[..., None], uv, torch.zeros_like(uv))
    grid = torch.arange(size, dtype=uv.dtype, device=uv.device)
    gx = torch.exp(-((grid - uvs[..., 0:1]) ** 2) / (2 * sigma**2))
    gy = torch.exp(-((grid - uvs[..., 1:2]) ** 2) / (2 * sigma**2))
    return gy[..., :, None] * gx[..., None, :] * ok[..., None, None].to(uv.dtype)


def decode_heatmaps(maps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Argmax with sub-pixel refinement (a parabola through the log-values around the peak).

    Parameters
    ----------
    maps
        (..., K, H, W) heatmaps.

    Returns
    -------
        uv: (..., K, 2) float64 peak coordinates in heatmap pixels.
        score: (..., K) peak values.

    """
    m = np.asarray(maps, np.float64)
    if m.ndim < 3:
        raise InputError(f"heatmaps must have shape (..., K, H, W), got {m.shape}")
    h, w = m.shape[-2:]
    flat = m.reshape(*m.shape[:-2], h * w)
    idx = np.argmax(flat, axis=-1)
    score = np.take_along_axis(flat, idx[..., None], -1)[..., 0]
    y, x = np.divmod(idx, w)

    # Quadratic fit on the log of the map: exact for a Gaussian peak.
    logf = np.log(np.maximum(flat, 1e-10))

    def at(yy, xx):
        yy = np.clip(yy, 0, h - 1)
        xx = np.clip(xx, 0, w - 1)
        return np.take_along_axis(logf, (yy * w + xx)[..., None], -1)[..., 0]

    c = at(y, x)
    dx = np.zeros_like(c)
    dy = np.zeros_like(c)
    l, r = at(y, x - 1), at(y, x + 1)
    u, d = at(y - 1, x), at(y + 1, x)
    den_x = l - 2 * c + r
    den_y = u - 2 * c + d
    inx = (x > 0) & (x < w - 1) & (den_x < 0)
    iny = (y > 0) & (y < h - 1) & (den_y < 0)
    dx[inx] = (0.5 * (l - r) / den_x)[inx]
    dy[iny] = (0.5 * (u - d) / den_y)[iny]
    uv = np.stack([x + np.clip(dx, -0.5, 0.5), y + np.clip(dy, -0.5, 0.5)], axis=-1)
    return uv, score


def heatmaps_from_keypoints(
    uv: np.ndarray | torch.Tensor,
    confidence: np.ndarray | torch.Tensor | None = None,
    size: int = HEATMAP_SIZE,
    sigma: float = CANONICAL_SIGMA,
    min_confidence: float = 0.0,
) -> torch.Tensor:
    """Stage 3's network input maps from 2D keypoints already in heatmap pixels.

    Parameters
    ----------
    uv
        (B, 21, 2) keypoints in ``size`` x ``size`` heatmap pixels (numpy or torch).
    confidence
        optional (B, 21); joints with confidence <= ``min_confidence`` or non-finite
        coordinates get all-zero maps (treated as dropped).
    size
        map side in pixels.
    sigma
        Gaussian std in heatmap pixels.
    min_confidence
        the confidence at or below which a joint counts as dropped.

    Returns
    -------
        (B, 21, size, size) float32 torch tensor.

    """
    import torch

    t = torch.as_tensor(np.asarray(uv, np.float32) if not torch.is_tensor(uv) else uv).float()
    if t.ndim != 3 or t.shape[1:] != (NUM_KEYPOINTS, 2):
        raise InputError(f"keypoints must have shape (B, 21, 2), got {tuple(t.shape)}")
    visible = None
    if confidence is not None:
        c = torch.as_tensor(
            np.asarray(confidence, np.float32) if not torch.is_tensor(confidence) else confidence
        )
        if c.shape != t.shape[:2]:
            raise InputError(
                f"confidence must have shape {tuple(t.shape[:2])}, got {tuple(c.shape)}"
            )
        visible = c.float() > min_confidence
    return render_heatmaps_torch(t, size=size, sigma=sigma, visible=visible).float()
