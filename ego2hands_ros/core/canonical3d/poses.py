# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Stage 3 on stage-2 output: HandPose2D list (+ intrinsics) -> HandPose3DCanonical list.

The one place that maps image keypoints into each hand's 56x56 heatmap frame (with stage 2's
mirroring of left hands), computes the crop-centre viewing rays from K, and calls the estimator
with the configured input (``Canonical3DConfig.input``: the keypoints by default, or the published
heatmaps). The node and the offline evaluation both use it.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..errors import InputError
from ..geometry.crop import crop_centres, heatmap_crop
from ..types import CameraIntrinsics, HandPose2D, HandPose3DCanonical, HandSide
from .backend import Canonical3DEstimator
from .world import SOURCES, blend_image_depth, canonical_from_world, fuse, world_is_usable

#: Crop scale used when a HandPose2D has no crop transform (same as stage 2's default).
FALLBACK_CROP_SCALE = 1.25


def heatmap_frame(
    pose: HandPose2D, crop_scale: float = FALLBACK_CROP_SCALE
) -> tuple[np.ndarray, np.ndarray]:
    """(21, 2) heatmap-frame keypoints and the (2, 3) crop-to-image affine of one hand.

    Uses stage 2's ``crop_to_image`` when present (left hands mirrored), else the stage-2 heatmap
    crop of the keypoints' box. InputError when neither is usable.
    """
    kp = np.asarray(pose.keypoints, float)
    if pose.crop_to_image is not None:
        a = np.vstack([np.asarray(pose.crop_to_image, float).reshape(2, 3), [0.0, 0.0, 1.0]])
        if abs(np.linalg.det(a)) < 1e-12:
            raise InputError("crop_to_image is singular")
        if (np.linalg.det(a[:2, :2]) < 0) != (HandSide(pose.side) == HandSide.LEFT):
            raise InputError("crop_to_image must mirror left hands (and only them)")
        inv = np.linalg.inv(a)[:2]
        return kp @ inv[:, :2].T + inv[:, 2], a[:2]
    valid = np.asarray(pose.confidence) > 0
    if valid.sum() < 2:
        raise InputError("fewer than 2 valid keypoints and no crop transform")
    pts = kp[valid]
    box = np.array([pts[:, 0].min(), pts[:, 1].min(), pts[:, 0].max() + 1, pts[:, 1].max() + 1])
    crop = heatmap_crop(box, pose.side, crop_scale)
    return crop.to_crop(kp), crop.crop_to_image


def _with_image_depth(
    mp: np.ndarray, pose: HandPose2D, intrinsics: CameraIntrinsics | None, weight: float
) -> np.ndarray:
    """(1, 21, 3) MediaPipe pose with the image landmarks' depth blended in, when it can be.

    Without K, without a landmark depth, or with one that cannot be lifted (a joint at or behind
    the camera) the world landmarks' pose comes back as it is: the depth is a second measurement,
    and dropping it leaves the hand's first.
    """
    if weight <= 0 or intrinsics is None or pose.landmark_depth is None:
        return mp
    try:
        return blend_image_depth(mp[0], pose.keypoints, pose.landmark_depth, intrinsics.K, weight)[
            None
        ]
    except InputError:
        return mp


def predict_canonical(
    estimator: Canonical3DEstimator,
    poses: Sequence[HandPose2D],
    intrinsics: CameraIntrinsics | None = None,
    source: str | None = None,
) -> list[HandPose3DCanonical]:
    """Predict the canonical 3D joints of every hand.

    Without intrinsics the crops count as centred on the optical axis.

    ``source`` (default: the estimator's ``config.source``) picks what gives the joints; a hand
    without usable MediaPipe world landmarks gets the network's joints under every source, and each
    result's ``source`` says which one it got.
    """
    src = source or estimator.config.source
    return predict_canonical_sources(estimator, poses, intrinsics, (src,))[src]


def predict_canonical_sources(
    estimator: Canonical3DEstimator,
    poses: Sequence[HandPose2D],
    intrinsics: CameraIntrinsics | None,
    sources: Sequence[str] = SOURCES,
) -> dict[str, list[HandPose3DCanonical]]:
    """Run :func:`predict_canonical` for several sources at once (the network runs once).

    Returns {source: hands}.
    """
    bad = [s for s in sources if s not in SOURCES]
    if bad:
        raise InputError(f"unknown source {bad[0]!r}: expected one of {SOURCES}")
    if not poses:
        return {s: [] for s in sources}
    has_world = [world_is_usable(p.world_landmarks) for p in poses]
    frames = [heatmap_frame(p) for p in poses]
    ray = None
    if intrinsics is not None:
        ray = intrinsics.rays(crop_centres(np.stack([f[1] for f in frames])))
    net = None
    if any(s != "mediapipe" for s in sources) or not all(has_world):
        conf = np.stack([np.asarray(p.confidence, float) for p in poses])
        is_left = np.array([HandSide(p.side) == HandSide.LEFT for p in poses])
        if estimator.config.input == "heatmaps":
            if any(p.heatmaps is None for p in poses):
                raise InputError(
                    "stage 3 input is 'heatmaps' but a hand has none: publish them "
                    "(pose2d_node publish_heatmaps:=true) or use input 'keypoints'"
                )
            net = estimator.predict_from_heatmaps(
                np.stack([p.heatmaps for p in poses]), is_left, mirrored=True, ray=ray
            )
        else:
            uv = np.stack([f[0] for f in frames])
            net = estimator.predict_from_keypoints(uv, conf, is_left, mirrored=True, ray=ray)
    out: dict[str, list[HandPose3DCanonical]] = {}
    for s in sources:
        hands = []
        for i, p in enumerate(poses):
            conf_i = np.asarray(p.confidence, float)
            if s == "network" or not has_world[i]:
                hands.append(HandPose3DCanonical(p.side, net[i], conf_i, source="network"))
                continue
            use_ray = ray is not None and estimator.config.world_ray
            mp = canonical_from_world(p.world_landmarks, ray[i : i + 1] if use_ray else None)
            mp = _with_image_depth(mp, p, intrinsics, estimator.config.image_depth_weight)
            j = mp[0] if s == "mediapipe" else fuse(net[i : i + 1], mp)[0]
            hands.append(HandPose3DCanonical(p.side, j, conf_i, source=s))
        out[s] = hands
    return out
