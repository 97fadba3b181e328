# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""MediaPipe world landmarks as a stage-3 source, and their fusion with the network's poses.

MediaPipe's landmark model regresses, with every hand it finds, 21 "world" landmarks in metres
around the hand's centre. Their axes, checked against the 3D ground truth of ge2019_dev (290 real
left hands; see docs/canonical3d.md): camera-aligned (x right, y down, z forward; per-axis
correlation with the ground truth 0.97 / 0.98 / 0.82), the real (unmirrored) geometry of the hand's
side, so a left hand is not mirrored. :func:`canonical_from_world` centres them on the middle MCP
and divides by their key bone, which is the canonical frame of stage 3.

``fused`` combines the two sources joint by joint: ``normalise(w_j * mediapipe_j + (1 - w_j) *
R network_j)``, with the weights measured on real data (:data:`FUSED_WEIGHTS`) and R the rotation
that best turns the network's pose onto MediaPipe's (the network's global orientation is the worse
one on real images: 20 degrees median error on ge2019_dev against MediaPipe's 8; see
docs/canonical3d.md).

:func:`blend_image_depth` mixes MediaPipe's other depth, that of its image landmarks (a relative
z per keypoint), into the world landmarks' depth: their errors correlate only 0.22 on ge2019_dev,
so a blend of the two is the better depth (docs/real3d.md, "Two MediaPipe depths").
"""

from __future__ import annotations

import numpy as np

from ..camera import ray_rotation_np
from ..errors import InputError
from ..geometry.align import rotate_onto
from ..geometry.lifting import lift_relative_depth
from ..joints import KEY_BONE, MIDDLE_MCP, NUM_KEYPOINTS

SOURCES = ("network", "mediapipe", "fused")

#: Weight of MediaPipe's joint in the ``fused`` source, per joint (21 order): one value for all,
#: chosen on real data (per-joint weights did not generalise; see docs/canonical3d.md).
FUSED_WEIGHTS: tuple[float, ...] = (0.7,) * NUM_KEYPOINTS


def _normalise(j: np.ndarray) -> np.ndarray:
    centred = j - j[:, MIDDLE_MCP : MIDDLE_MCP + 1]
    key = np.linalg.norm(j[:, KEY_BONE[1]] - j[:, KEY_BONE[0]], axis=-1)
    return centred / np.maximum(key, 1e-9)[:, None, None]


def world_is_usable(world: np.ndarray | None) -> bool:
    """Return True for a finite (21, 3) array with a non-degenerate key bone."""
    if world is None:
        return False
    w = np.asarray(world, float)
    if w.shape != (NUM_KEYPOINTS, 3) or not np.all(np.isfinite(w)):
        return False
    return bool(np.linalg.norm(w[KEY_BONE[1]] - w[KEY_BONE[0]]) > 1e-6)


def canonical_from_world(world: np.ndarray, ray: np.ndarray | None = None) -> np.ndarray:
    """(B, 21, 3) or (21, 3) MediaPipe world landmarks (m) -> (B, 21, 3) float32 canonical joints.

    ``ray`` (B, 3): the viewing ray through the hand crop's centre (camera frame). MediaPipe's
    landmark model sees the hand in a crop, as the network does, so its pose is rotated from the
    crop's viewing frame to camera axes with it (measured on ge2019_dev: root-relative error 18.6
    -> 18.0 mm); None keeps the axes as they are.

    Raises
    ------
    InputError
        wrong shape, NaN/inf values or a zero key bone.

    """
    w = np.asarray(world, float)
    if w.ndim == 2:
        w = w[None]
    if w.ndim != 3 or w.shape[1:] != (NUM_KEYPOINTS, 3):
        raise InputError(f"world landmarks must be (B, 21, 3), got {np.asarray(world).shape}")
    if not all(world_is_usable(x) for x in w):
        raise InputError("world landmarks contain NaN/inf or have a zero wrist -> middle-MCP bone")
    out = _normalise(w)
    if ray is not None:
        r = np.asarray(ray, float).reshape(-1, 3)
        if r.shape[0] != out.shape[0] or not np.all(np.isfinite(r)) or np.any(r[:, 2] <= 0):
            raise InputError(
                f"ray must be (B, 3) finite with z > 0 for B={out.shape[0]}, got {np.shape(ray)}"
            )
        out = np.einsum("bij,bkj->bki", ray_rotation_np(r), out)
    return out.astype(np.float32)


def blend_image_depth(
    canonical: np.ndarray,
    keypoints: np.ndarray,
    depth_px: np.ndarray,
    K: np.ndarray,
    weight: float,
) -> np.ndarray:
    """Blend the image landmarks' depth into one (21, 3) canonical pose in camera axes.

    The keypoints are back-projected with their relative depths (``lift_relative_depth``: the
    same frame as ``canonical``, middle MCP at 0, key bone 1); each joint's z becomes
    ``(1 - weight) z_canonical + weight z_image`` (x and y stay the canonical pose's), and the pose
    is renormalised. Returns (21, 3) float32.

    Raises
    ------
    InputError
        from ``lift_relative_depth`` (wrong shapes, non-finite values, singular K, a joint at or
        behind the camera) or a weight outside [0, 1].

    """
    if not 0.0 <= float(weight) <= 1.0:
        raise InputError(f"image depth weight must be in [0, 1], got {weight}")
    image = lift_relative_depth(keypoints, depth_px, K)
    out = np.array(canonical, np.float64).reshape(NUM_KEYPOINTS, 3)
    out[:, 2] = (1.0 - weight) * out[:, 2] + weight * image[:, 2]
    return _normalise(out[None])[0].astype(np.float32)


def fuse(
    network: np.ndarray,
    mediapipe: np.ndarray,
    weights: tuple[float, ...] | np.ndarray = FUSED_WEIGHTS,
) -> np.ndarray:
    """Blend two (B, 21, 3) canonical poses per joint and renormalise them.

    The network's pose is first turned onto MediaPipe's (least-squares rotation about the middle
    MCP), so the blend takes MediaPipe's global orientation and averages the articulation.
    Renormalised: middle MCP at 0, key bone 1.
    """
    w = np.asarray(weights, float).reshape(1, -1, 1)
    if w.shape[1] != NUM_KEYPOINTS:
        raise InputError(f"fused weights must have 21 values, got {w.shape[1]}")
    mp = _normalise(np.asarray(mediapipe, float).reshape(-1, NUM_KEYPOINTS, 3))
    net = _normalise(np.asarray(network, float).reshape(-1, NUM_KEYPOINTS, 3))
    out = w * mp + (1.0 - w) * rotate_onto(net, mp)
    return _normalise(out).astype(np.float32)


__all__ = [
    "SOURCES",
    "FUSED_WEIGHTS",
    "world_is_usable",
    "canonical_from_world",
    "blend_image_depth",
    "fuse",
]
