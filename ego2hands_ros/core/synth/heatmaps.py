# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Network inputs for the 3D canonical stage from 3D joints.

Projection, crop, jitter, noise, dropped joints.

The 3D canonical network never sees pixels, only 21 Gaussian maps (sigma 4 in a 56x56 crop, as the
public code re-renders them from decoded 2D keypoints). Training data is therefore made directly
from 3D joints:

1. left hands are mirrored to right hands in 3D (x -> -x in the camera frame, which is a horizontal
   flip of the image about the principal point), so the network only ever sees right hands;
2. joints are projected with a pinhole camera (the focal length cancels out in the crop, so
   normalised coordinates x/z, y/z are used);
3. a square crop is placed around the keypoints' bounding box, side = ``scale`` x its longer side
   (``scale`` uniform in ``crop_scale``), its centre shifted by up to ``crop_shift`` of the side
   (the detector's box jitter); keypoints are mapped to 56x56 heatmap pixels as in
   :func:`~ego2hands_ros.core.geometry.crop.square_crop_transform` (crop centre at pixel 28);
4. Gaussian keypoint noise (``noise_px`` std in heatmap pixels, standing in for stage-2 errors),
   optional per-joint outliers (``outlier_prob``, ``outlier_px``: the heavy tail of real 2D errors)
   and dropped (occluded / undetected) joints, whose maps are all zero;
5. Gaussians rendered with :func:`~ego2hands_ros.core.geometry.heatmaps.render_heatmaps_torch`.

The target is the canonical pose of the (mirrored) 3D joints: middle-MCP centred, key bone = 1, in
camera-aligned axes (``canonical``). A crop does not show where it lies in the image, yet a hand
seen off the optical axis looks rotated by the ray angle (up to ~20 deg in the ego view), so the
network regresses the pose in the crop's *viewing frame* (``canonical_ray``: camera axes rotated by
:func:`ray_rotation` so that z is the ray through the crop centre); the estimator rotates its
output back to camera axes with the crop centre's ray (known at run time from the box and K), or
leaves it as is when no ray is given.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ..camera import ray_rotation
from ..errors import InputError
from ..geometry.heatmaps import CANONICAL_SIGMA, HEATMAP_SIZE, mirror_u, render_heatmaps_torch
from ..joints import NUM_KEYPOINTS


@dataclass(frozen=True)
class HeatmapAugConfig:
    """Augmentation of synthetic network inputs (all in 56x56 heatmap pixels unless stated)."""

    size: int = HEATMAP_SIZE
    sigma: float = CANONICAL_SIGMA
    crop_scale: tuple[float, float] = (1.2, 1.9)  # crop side / keypoint-bbox longer side
    crop_shift: float = 0.08  # max centre shift, fraction of the crop side, uniform per axis
    noise_px: float = 0.8  # keypoint noise std (pixels of the 56x56 map)
    noise_prob: float = 1.0  # fraction of samples that get keypoint noise
    drop_prob: float = 0.3  # fraction of samples with dropped joints
    max_drop: int = 3  # a sample with drops loses 1..max_drop random joints (never joint 0 or 9)
    outlier_prob: float = 0.0  # per joint: chance of an extra large error (real 2D errors' tail)
    outlier_px: float = 0.0  # std of that extra error (pixels of the 56x56 map)


#: The clean setting: crop at 1.5x the keypoint box, no jitter, noise or drops.
CLEAN = HeatmapAugConfig(
    crop_scale=(1.5, 1.5), crop_shift=0.0, noise_px=0.0, noise_prob=0.0, drop_prob=0.0
)


@dataclass
class HeatmapBatch:
    """One batch of network inputs and targets."""

    heatmaps: torch.Tensor  # (B, 21, size, size) float32, right-hand view
    uv: torch.Tensor  # (B, 21, 2) keypoints in heatmap pixels (after noise), right-hand view
    visible: torch.Tensor  # (B, 21) bool, False for dropped joints
    canonical: (
        torch.Tensor
    )  # (B, 21, 3) float32 camera-aligned canonical joints (mirrored for left hands)
    ray: torch.Tensor  # (B, 3) crop-centre viewing ray (x/z, y/z, 1) in the right-hand view
    canonical_ray: (
        torch.Tensor
    )  # (B, 21, 3) the training target: canonical in the crop's viewing frame


def mirror_joints(joints: torch.Tensor, is_left: torch.Tensor) -> torch.Tensor:
    """Negate x of the left hands: joints (B, 21, 3), is_left (B,) bool -> (B, 21, 3)."""
    sign = torch.where(is_left.bool(), -1.0, 1.0).to(joints.dtype)
    out = joints.clone()
    out[..., 0] = out[..., 0] * sign[:, None]
    return out


def crop_keypoints(
    uv: torch.Tensor,
    size: int,
    scale: torch.Tensor,
    shift: torch.Tensor,
    return_centre: bool = False,
) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
    """Map keypoints to a square crop around their bounding box.

    Parameters
    ----------
    uv
        (B, K, 2) keypoints in any image units (pixels or normalised x/z, y/z).
    size
        crop side in output pixels.
    scale
        (B,) crop side / longer side of the keypoint box.
    shift
        (B, 2) crop-centre shift as a fraction of the crop side.
    return_centre
        also return the crop centres.

    Returns
    -------
        (B, K, 2) keypoints in crop pixels (crop centre at size / 2), and with ``return_centre``
        also the (B, 2) crop centre in the input units.

    """
    lo = uv.min(dim=1).values
    hi = uv.max(dim=1).values
    side = (hi - lo).max(dim=-1).values.clamp_min(1e-9) * scale  # (B,)
    centre = 0.5 * (lo + hi) + shift * side[:, None]
    out = (uv - centre[:, None]) * (size / side)[:, None, None] + size / 2.0
    return (out, centre) if return_centre else out


def canonicalise(joints: torch.Tensor) -> torch.Tensor:
    """(B, 21, 3) joints (any unit) -> canonical (middle-MCP centred, key bone 1)."""
    from ..canonical3d.model import normalise_canonical

    return normalise_canonical(joints)


def make_heatmap_batch(
    joints_cam: torch.Tensor,
    is_left: torch.Tensor,
    generator: torch.Generator,
    cfg: HeatmapAugConfig = HeatmapAugConfig(),
) -> HeatmapBatch:
    """Synthetic network inputs from 3D joints in the camera frame.

    Parameters
    ----------
    joints_cam
        (B, 21, 3) joints in the camera optical frame (z > 0), any unit.
    is_left
        (B,) bool.
    generator
        torch.Generator that drives all randomness (reproducible batches).
    cfg
        augmentation settings.

    Returns
    -------
        :class:`HeatmapBatch`.

    """
    if joints_cam.ndim != 3 or joints_cam.shape[1:] != (NUM_KEYPOINTS, 3):
        raise InputError(f"joints must have shape (B, 21, 3), got {tuple(joints_cam.shape)}")
    if not bool((joints_cam[..., 2] > 0).all()):
        raise InputError("all joints must lie in front of the camera (z > 0)")
    j = mirror_joints(joints_cam.float(), is_left)
    b = j.shape[0]
    g = generator
    uvn = j[..., :2] / j[..., 2:3]
    lo, hi = cfg.crop_scale
    scale = lo + (hi - lo) * torch.rand(b, generator=g)
    shift = (torch.rand(b, 2, generator=g) * 2 - 1) * cfg.crop_shift
    uv, centre = crop_keypoints(uvn, cfg.size, scale, shift, return_centre=True)
    ray = torch.cat([centre, torch.ones(b, 1)], dim=-1)
    if cfg.noise_px > 0 and cfg.noise_prob > 0:
        noisy = (torch.rand(b, generator=g) < cfg.noise_prob).float()[:, None, None]
        uv = uv + torch.randn(b, NUM_KEYPOINTS, 2, generator=g) * cfg.noise_px * noisy
    # drawn only when set, so that older runs keep their batches
    if cfg.outlier_prob > 0 and cfg.outlier_px > 0:
        hit = (torch.rand(b, NUM_KEYPOINTS, generator=g) < cfg.outlier_prob).float()[..., None]
        uv = uv + torch.randn(b, NUM_KEYPOINTS, 2, generator=g) * cfg.outlier_px * hit
    visible = torch.ones(b, NUM_KEYPOINTS, dtype=torch.bool)
    if cfg.drop_prob > 0 and cfg.max_drop > 0:
        has = torch.rand(b, generator=g) < cfg.drop_prob
        count = torch.randint(1, cfg.max_drop + 1, (b,), generator=g) * has
        # random ranks per joint; the wrist and middle MCP (which fix scale) are never dropped
        ranks = torch.rand(b, NUM_KEYPOINTS, generator=g)
        ranks[:, [0, 9]] = 2.0
        order = ranks.argsort(dim=1).argsort(dim=1)
        visible = order >= count[:, None]
    maps = render_heatmaps_torch(uv, size=cfg.size, sigma=cfg.sigma, visible=visible)
    canon = canonicalise(j)
    canon_ray = canon @ ray_rotation(ray)  # v_view = R^T v  <=>  row-vector v @ R
    return HeatmapBatch(maps.float(), uv, visible, canon, ray, canon_ray)


def crop_image_keypoints(
    uv_px: np.ndarray,
    scale: float = 1.5,
    size: int = HEATMAP_SIZE,
    mirror: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Map image-pixel keypoints (B, 21, 2) to the heatmap pixels of a square crop.

    The crop is ``scale`` x the keypoints' box.

    ``mirror`` (B,) bool mirrors the crop about its centre (u -> size - u, as
    :func:`~ego2hands_ros.core.geometry.heatmaps.mirror_u` and the stage-2 crops), for left hands.
    Used for real data that comes with 2D keypoints (e.g. RHD). Returns (uv56 (B, 21, 2), crop
    centres (B, 2) in image pixels, unmirrored).
    """
    t = torch.as_tensor(np.asarray(uv_px, np.float64))
    b = t.shape[0]
    out, centre = crop_keypoints(
        t,
        size,
        torch.full((b,), float(scale), dtype=t.dtype),
        torch.zeros(b, 2, dtype=t.dtype),
        return_centre=True,
    )
    out = out.numpy()
    if mirror is not None:
        m = np.asarray(mirror, bool)
        out[m, :, 0] = mirror_u(out[m, :, 0], size)
    return out, centre.numpy()
