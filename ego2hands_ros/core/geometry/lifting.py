# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Bone directions of a 3D canonical pose made consistent with the hand's 2D keypoints.

A 3D canonical estimate (stage 3: the network, MediaPipe's world landmarks, a fused pose) errs in
two ways per bone: in its direction *within* the image plane and in its *elevation* (the angle
out of the image plane, i.e. its depth). Where the 2D keypoints are trusted (a conversion of
annotated 2D, whose keypoints are the input to fit), the first is known exactly from the 2D:
the image of a bone from its parent joint to its child lies on the line from the parent's
keypoint to the child's. Only the elevation is information the 3D estimate adds.

:func:`align_bones_to_keypoints` keeps each bone's length and elevation from the canonical pose
and takes its in-image direction from the keypoints, under full perspective: the depth axis of
a bone is the viewing ray through its parent's keypoint, and its in-image direction is the
direction, perpendicular to that ray, from the parent's ray to the child's. A pose whose bones
already project onto the keypoints' directions comes back unchanged (up to rounding).

:func:`lift_relative_depth` builds a 3D pose from keypoints and per-joint *relative* depths in
pixels (MediaPipe's image landmarks carry such a depth, in the scale of their x coordinate,
besides its separate world landmarks), under the same perspective camera.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..joints import KEY_BONE, MIDDLE_MCP, NUM_KEYPOINTS, PARENTS

#: bones (child, parent) with the parent before the child, so the chain is rebuilt in order
_BONES = [(k, PARENTS[k]) for k in range(1, NUM_KEYPOINTS)]


def align_bones_to_keypoints(
    canonical: np.ndarray,
    keypoints: np.ndarray,
    K: np.ndarray,
    valid: "np.ndarray | None" = None,
) -> np.ndarray:
    """Return ``canonical`` with each bone's in-image direction taken from the 2D keypoints.

    Parameters
    ----------
    canonical
        (21, 3) 3D canonical pose in camera-aligned axes (any unit and centring).
    keypoints
        (21, 2) pixel keypoints of the same hand in the image of ``K``.
    K
        (3, 3) camera matrix of that image.
    valid
        (21,) bool, the keypoints to trust (default: the finite ones). A bone whose parent or
        child keypoint is not valid, or that points along its viewing ray, keeps the canonical
        pose's direction.

    Returns
    -------
        (21, 3) float64: the bones' lengths and elevations of ``canonical``, their in-image
        directions of ``keypoints``; middle MCP at 0, key bone (wrist -> middle MCP) 1.

    Raises
    ------
    InputError
        wrong shapes, a non-finite canonical pose or K, a singular K, or a zero key bone.

    """
    c = np.asarray(canonical, np.float64)
    uv = np.asarray(keypoints, np.float64)
    k_mat = np.asarray(K, np.float64)
    if c.shape != (NUM_KEYPOINTS, 3) or uv.shape != (NUM_KEYPOINTS, 2) or k_mat.shape != (3, 3):
        raise InputError(
            "canonical (21, 3), keypoints (21, 2) and K (3, 3) expected, got "
            f"{c.shape}, {uv.shape}, {k_mat.shape}"
        )
    if not (np.all(np.isfinite(c)) and np.all(np.isfinite(k_mat))):
        raise InputError("canonical pose and K must be finite")
    if abs(np.linalg.det(k_mat)) < 1e-12:
        raise InputError("K is singular")
    ok = np.all(np.isfinite(uv), axis=1)
    if valid is not None:
        ok &= np.asarray(valid, bool).reshape(NUM_KEYPOINTS)
    rays = np.c_[np.where(ok[:, None], uv, 0.0), np.ones(NUM_KEYPOINTS)] @ np.linalg.inv(k_mat).T
    out = np.zeros((NUM_KEYPOINTS, 3))
    for child, parent in _BONES:
        bone = c[child] - c[parent]
        length = float(np.linalg.norm(bone))
        direction = bone / length if length > 0 else bone
        if ok[child] and ok[parent] and length > 0:
            axis = rays[parent] / np.linalg.norm(rays[parent])
            across = rays[child] / (rays[child] @ axis) - axis  # on the plane 1 along the axis
            n = float(np.linalg.norm(across))
            if rays[child] @ axis > 0 and n > 1e-9:
                sin_el = float(np.clip(direction @ axis, -1.0, 1.0))
                direction = np.sqrt(1.0 - sin_el**2) * across / n + sin_el * axis
        out[child] = out[parent] + length * direction
    key = float(np.linalg.norm(out[KEY_BONE[1]] - out[KEY_BONE[0]]))
    if not key > 1e-12:
        raise InputError("the canonical pose has a zero wrist -> middle-MCP bone")
    return (out - out[MIDDLE_MCP]) / key


def lift_relative_depth(keypoints: np.ndarray, depth_px: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Back-project keypoints with relative depths in pixels to a 3D pose (camera axes).

    A depth offset of ``d`` pixels is as far as an in-image offset of ``d`` pixels at the hand's
    distance ``Z0``, i.e. ``d * Z0 / fx`` metres, so joint k lies at ``Z_k = Z0 (1 + d_k / fx)``
    on its keypoint's viewing ray; ``Z0`` (unknown) cancels in the normalisation.

    Parameters
    ----------
    keypoints
        (21, 2) pixels.
    depth_px
        (21,) relative depths in pixels (any origin; larger = farther from the camera).
    K
        (3, 3) camera matrix.

    Returns
    -------
        (21, 3) float64 pose, middle MCP at 0, key bone (wrist -> middle MCP) 1.

    Raises
    ------
    InputError
        wrong shapes, non-finite values, a singular K, a joint at or behind the camera's
        centre (1 + d / fx <= 0), or a zero key bone.

    """
    uv = np.asarray(keypoints, np.float64)
    d = np.asarray(depth_px, np.float64)
    k_mat = np.asarray(K, np.float64)
    if uv.shape != (NUM_KEYPOINTS, 2) or d.shape != (NUM_KEYPOINTS,) or k_mat.shape != (3, 3):
        raise InputError(
            "keypoints (21, 2), depth_px (21,) and K (3, 3) expected, got "
            f"{uv.shape}, {d.shape}, {k_mat.shape}"
        )
    if not (np.all(np.isfinite(uv)) and np.all(np.isfinite(d)) and np.all(np.isfinite(k_mat))):
        raise InputError("keypoints, depths and K must be finite")
    if abs(np.linalg.det(k_mat)) < 1e-12:
        raise InputError("K is singular")
    z = 1.0 + (d - d[MIDDLE_MCP]) / k_mat[0, 0]
    if not np.all(z > 0):
        raise InputError("a relative depth puts a joint at or behind the camera centre")
    pose = (np.c_[uv, np.ones(NUM_KEYPOINTS)] @ np.linalg.inv(k_mat).T) * z[:, None]
    key = float(np.linalg.norm(pose[KEY_BONE[1]] - pose[KEY_BONE[0]]))
    if not key > 1e-12:
        raise InputError("the lifted pose has a zero wrist -> middle-MCP bone")
    return (pose - pose[MIDDLE_MCP]) / key


__all__ = ["align_bones_to_keypoints", "lift_relative_depth"]
