"""Gaussian keypoint heatmaps: rendering (numpy and torch, batched) and sub-pixel decoding.

Pixel convention: a keypoint at heatmap coordinate (u, v) peaks at column u, row v (pixel centres at
integer coordinates), so decoding returns the same (u, v) for an unclipped Gaussian.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError


def render_heatmaps(uv: np.ndarray, size: int = 56, sigma: float = 2.0,
                    visible: "np.ndarray | None" = None) -> np.ndarray:
    """Render one Gaussian map per keypoint.

    Args:
        uv: (..., K, 2) keypoints in heatmap pixels.
        size: map side in pixels.
        sigma: Gaussian std in heatmap pixels.
        visible: optional (..., K) bool; hidden or non-finite keypoints give all-zero maps.
    Returns:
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
    gy = np.exp(-((grid - uvs[..., 1:2]) ** 2) / (2 * sigma**2))
    maps = gy[..., :, None] * gx[..., None, :]
    return (maps * ok[..., None, None]).astype(np.float32)


def render_heatmaps_torch(uv, size: int = 56, sigma: float = 2.0, visible=None):
    """Torch version of :func:`render_heatmaps` for training: uv (B, K, 2) -> (B, K, size, size)."""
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

    Args:
        maps: (..., K, H, W) heatmaps.
    Returns:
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
