# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Depth input of ManoFit (RGB-D cameras): depth images, samples, the root-depth measurement.

Depth images, depth samples at the keypoints, and the robust root-depth measurement that enters the
fit. From one colour camera a hand's distance scales with its assumed size; an aligned depth image
(registered to the colour image: same size, same K) measures it. The chain:

1. :func:`depth_to_metres`: a 16UC1 (millimetres) or 32FC1 (metres) image -> float32 metres, NaN
   where there is no measurement (0, NaN, inf, negative).
2. :func:`sample_depth`: per keypoint, a low percentile of the valid depths in a small window
   around it (the skin facing the camera; the percentile keeps the hand, not the background behind
   a fingertip).
3. :func:`root_depth`: each sample, moved back by ``surface_offset`` (joint centres lie behind the
   skin) and by the joint's depth relative to the root in the current fit, is one estimate of the
   root (middle MCP) depth; the median of the estimates, then the mean of those within a MAD gate,
   is the measurement. Occluded keypoints (the other hand, a finger in front) and samples off the
   hand are the outliers this rejects. Fewer than ``min_joints`` inliers: no measurement.

The fast solver adds ``w * (z_root - measurement)^2`` to its cost; see :mod:`.fast`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError

#: Encodings of sensor_msgs/Image accepted as depth (REP 118).
DEPTH_ENCODINGS = ("16UC1", "32FC1")


def depth_to_metres(data: np.ndarray, encoding: str) -> np.ndarray:
    """Convert (H, W) depth pixels in ``encoding`` to (H, W) float32 metres, NaN where none.

    ``data`` is (H, W) uint16 millimetres for '16UC1' (0 = none) or float32 metres for '32FC1'
    (NaN, inf and values <= 0 = none); ``encoding`` is case-insensitive and 'mono16' is taken as
    16UC1. InputError for another encoding or an array that does not match it.
    """
    enc = str(encoding).upper()
    if enc == "MONO16":
        enc = "16UC1"
    a = np.asarray(data)
    if enc not in DEPTH_ENCODINGS:
        raise InputError(
            f"unsupported depth encoding {encoding!r}: expected 16UC1 (mm) or " "32FC1 (m)"
        )
    if a.ndim != 2 or a.size == 0:
        raise InputError(f"a depth image must be a non-empty (H, W) array, got {a.shape}")
    if enc == "16UC1":
        if a.dtype != np.uint16:
            raise InputError(f"16UC1 depth must be uint16 millimetres, got {a.dtype}")
        m = a.astype(np.float32) * np.float32(1e-3)
        m[a == 0] = np.nan
        return m
    if a.dtype != np.float32:
        raise InputError(f"32FC1 depth must be float32 metres, got {a.dtype}")
    m = a.astype(np.float32, copy=True)
    m[~np.isfinite(m) | (m <= 0)] = np.nan
    return m


def sample_depth(
    depth_m: np.ndarray,
    keypoints: np.ndarray,
    valid: np.ndarray | None = None,
    window_px: int = 5,
    percentile: float = 25.0,
) -> np.ndarray:
    """Sample the depth at each keypoint: (K,) metres, NaN outside the image, invalid or none.

    ``depth_m`` is (H, W) float32 metres with NaN holes (:func:`depth_to_metres`), registered to
    the image the (K, 2) pixel ``keypoints`` come from; ``valid`` (K,) bool (default: all finite).
    Each sample is the ``percentile`` of the valid depths in a ``window_px`` square around the
    keypoint (low: the nearest surface, the hand's skin).
    """
    d = np.asarray(depth_m)
    q = np.asarray(keypoints, np.float64)
    out = np.full(len(q), np.nan)
    if d.ndim != 2 or q.ndim != 2 or q.shape[1] != 2:
        return out
    h, w = d.shape
    ok = np.all(np.isfinite(q), 1)
    if valid is not None:
        ok &= np.asarray(valid, bool).reshape(-1)[: len(q)]
    r = max(int(window_px) // 2, 0)
    for k in np.flatnonzero(ok):
        u, v = int(round(q[k, 0])), int(round(q[k, 1]))
        if not (0 <= u < w and 0 <= v < h):
            continue
        patch = d[max(v - r, 0) : v + r + 1, max(u - r, 0) : u + r + 1]
        vals = patch[np.isfinite(patch) & (patch > 0)]
        if vals.size:
            out[k] = float(np.percentile(vals, percentile))
    return out


@dataclass(frozen=True)
class RootDepth:
    """A root (middle MCP) depth measurement: metres along the camera z axis, the inliers used."""

    z: float
    inliers: int
    spread: float  # robust spread (1.4826 MAD, metres) of the per-joint estimates


def root_depth(
    samples: np.ndarray,
    rel_z: np.ndarray,
    surface_offset: float = 0.01,
    min_joints: int = 4,
    gate_m: float = 0.015,
) -> RootDepth | None:
    """Estimate the root depth robustly from per-keypoint depth samples.

    ``samples`` (21,) is the surface depth at each keypoint in metres (NaN = none); ``rel_z`` (21,)
    each joint's camera z minus the root's in the current fit; ``surface_offset`` how far joint
    centres lie behind the visible skin; fewer than ``min_joints`` inliers give None (a dropped
    measurement); the inlier gate is max(``gate_m``, 2.5 robust sigma).
    """
    s = np.asarray(samples, np.float64).reshape(-1)
    rz = np.asarray(rel_z, np.float64).reshape(-1)
    if s.shape != rz.shape:
        return None
    est = s + surface_offset - rz
    est = est[np.isfinite(est) & (s > 0)]
    if len(est) < min_joints:
        return None
    med = float(np.median(est))
    sigma = 1.4826 * float(np.median(np.abs(est - med)))
    keep = np.abs(est - med) <= max(gate_m, 2.5 * sigma)
    if keep.sum() < min_joints:
        return None
    return RootDepth(float(est[keep].mean()), int(keep.sum()), sigma)


__all__ = ["DEPTH_ENCODINGS", "RootDepth", "depth_to_metres", "root_depth", "sample_depth"]
