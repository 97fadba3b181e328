# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""A dataset's joint offsets: where its annotators put the wrist and each finger's base joint.

A hand model has one rest skeleton; a dataset's annotation convention (where on the hand its
labellers click "wrist" or "index MCP") places some joints a few millimetres elsewhere, the same
way on every hand of the dataset. The shape space cannot absorb that (its directions scale
groups of bones; they do not move the index MCP towards the thumb), so a fit to exactly labelled
2D keeps a residual at those joints, or bends the fingers to hide it. Over a whole dataset the
residuals average out everything but the convention: each hand sees the offsets from another
orientation, so their 3D values follow from the 2D residuals by linear least squares.

Model: each of six joint groups (the five finger chains thumb..little, each from its base joint to
its tip, and the wrist) is translated rigidly in the rest template by ``offsets[g]`` (metres, hand
frame of a right hand, :meth:`~ego2hands_ros.core.handmodel.HandModel.with_joint_offsets`).
Translating a whole chain keeps its bones and joint axes, so the pose parameters mean the same.
The middle chain is the gauge (offset 0): moving all groups together is a translation of the hand.

Estimation (:func:`estimate_joint_offsets`): from fitted hands (camera joints, global orientation,
side) and their labelled 2D keypoints, the first-order change of each joint's projection with its
group's offset (``d proj / d X`` at the fitted joint, times the hand's rotation and mirror) is
stacked over all hands and joints, each row divided by the hand's 2D key bone (so small and large
hands count alike, as the acceptance residual does), and solved for the 15 free values. The fit
then absorbs part of the residual by its pose, so the estimate is one step of a fixed-point
iteration: refit with the offsets, estimate again from the new residuals, add
(:class:`~ego2hands_ros.evaluation.conversion.ConversionConfig` ``dataset_offset_rounds``).
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError
from ..handmodel.model import NUM_OFFSET_GROUPS, check_joint_offsets, joint_offset_groups
from ..handmodel.rotations import axis_angle_to_matrix_np
from ..joints import KEY_BONE, NUM_KEYPOINTS

if TYPE_CHECKING:
    from ..handmodel import HandModel

#: The group held at 0 (the middle finger: the key bone's far end).
GAUGE_GROUP = 2
#: Fewer usable hands than this: no estimate (the offsets stay 0). 15 unknowns need many views.
MIN_OFFSET_HANDS = 10
#: An offset group moved by more than this (metres) is clipped: larger is not a convention.
MAX_OFFSET_M = 0.02
#: Ridge, relative to the largest eigenvalue of the normal matrix. Directions that the hands'
#: views leave weakly determined (offsets along the palm normal, which a fit can trade for a
#: finger's flexion) are damped: estimated from a run of similar frames alone (the first half of
#: ge2019_dev, a normal matrix 5x worse conditioned than the whole set's) the undamped offsets took
#: up the 3D input's own pose errors and made the conversion worse out of sample (+0.031 cm), at
#: 0.03 -0.002; on the whole set it costs 0.003 cm (docs/conversion.md).
RIDGE_REL = 0.03


def estimate_joint_offsets(
    joints: np.ndarray,
    K: np.ndarray,
    keypoints: np.ndarray,
    labelled: np.ndarray,
    global_orient: np.ndarray,
    is_left: np.ndarray,
) -> np.ndarray | None:
    """Least-squares offsets (6, 3) metres that remove the fits' mean 2D residual pattern.

    Parameters
    ----------
    joints
        (N, 21, 3) fitted joints, metres, camera frame (in front of the camera).
    K
        (N, 3, 3) intrinsics.
    keypoints
        (N, 21, 2) labelled 2D keypoints, pixels.
    labelled
        (N, 21) bool, which keypoints are labelled.
    global_orient
        (N, 3) the fits' axis-angle hand frame -> camera.
    is_left
        (N,) bool: left hands are the mirrored model (x -> -x after the rotation).

    Returns
    -------
        the update to add to the offsets the fits were made with (the gauge group 0; see
        :func:`clip_offsets`), or None with fewer than :data:`MIN_OFFSET_HANDS` hands that have
        a labelled key bone and joints in front of the camera.

    """
    joints = np.asarray(joints, np.float64)
    K = np.asarray(K, np.float64)
    kp = np.asarray(keypoints, np.float64)
    lab = np.asarray(labelled, bool)
    n = len(joints)
    if not (
        joints.shape == (n, NUM_KEYPOINTS, 3)
        and K.shape == (n, 3, 3)
        and kp.shape == (n, NUM_KEYPOINTS, 2)
        and lab.shape == (n, NUM_KEYPOINTS)
        and np.shape(global_orient) == (n, 3)
        and np.shape(is_left) == (n,)
    ):
        raise InputError("estimate_joint_offsets: inconsistent array shapes")
    groups = joint_offset_groups()
    free = [g for g in range(NUM_OFFSET_GROUPS) if g != GAUGE_GROUP]
    cols = np.concatenate([np.arange(3 * g, 3 * g + 3) for g in free])
    normal = np.zeros((len(cols), len(cols)))
    rhs = np.zeros(len(cols))
    used = 0
    for i in range(n):
        X, ok = joints[i], lab[i].copy()
        kb = float(np.linalg.norm(kp[i, KEY_BONE[0]] - kp[i, KEY_BONE[1]]))
        if not (lab[i, list(KEY_BONE)].all() and np.isfinite(kb) and kb > 1e-6):
            continue
        ok &= np.isfinite(X).all(axis=1) & (X[:, 2] > 1e-6) & np.isfinite(kp[i]).all(axis=1)
        if ok.sum() < 6:
            continue
        rot = axis_angle_to_matrix_np(np.asarray(global_orient[i], np.float64))
        if is_left[i]:
            rot = np.diag([-1.0, 1.0, 1.0]) @ rot
        fx, fy, cx, cy = K[i, 0, 0], K[i, 1, 1], K[i, 0, 2], K[i, 1, 2]
        z = X[:, 2]
        proj = np.stack([fx * X[:, 0] / z + cx, fy * X[:, 1] / z + cy], axis=1)
        jac = np.zeros((NUM_KEYPOINTS, 2, 3))
        jac[:, 0, 0], jac[:, 0, 2] = fx / z, -fx * X[:, 0] / z**2
        jac[:, 1, 1], jac[:, 1, 2] = fy / z, -fy * X[:, 1] / z**2
        a = np.zeros((NUM_KEYPOINTS, 2, 3 * NUM_OFFSET_GROUPS))
        for j in np.flatnonzero(ok):
            g = groups[j]
            a[j, :, 3 * g : 3 * g + 3] = jac[j] @ rot
        a = a[ok][:, :, cols].reshape(-1, len(cols)) / kb
        r = (kp[i] - proj)[ok].reshape(-1) / kb
        normal += a.T @ a
        rhs += a.T @ r
        used += 1
    if used < MIN_OFFSET_HANDS:
        return None
    ridge = RIDGE_REL * float(np.linalg.eigvalsh(normal)[-1])
    sol = np.linalg.solve(normal + ridge * np.eye(len(cols)), rhs)
    out = np.zeros((NUM_OFFSET_GROUPS, 3))
    out.reshape(-1)[cols] = sol
    return out


def clip_offsets(offsets: np.ndarray) -> np.ndarray:
    """Shorten each group's offset to at most :data:`MAX_OFFSET_M` (larger is not a convention)."""
    off = check_joint_offsets(offsets)
    norm = np.linalg.norm(off, axis=1, keepdims=True)
    return off * np.minimum(1.0, MAX_OFFSET_M / np.maximum(norm, 1e-12))


# ----------------------------------------------------------------------------- calibrated offsets
#: The open model's skeleton calibrated to MediaPipe's keypoints (stage 2's default backend),
#: made by ``ego2hands calibrate offsets`` on permissive real footage (see the file's
#: ``sources`` and docs/real3d.md).
MEDIAPIPE_OFFSETS_FILE = (
    Path(__file__).resolve().parents[2] / "data" / "mediapipe_joint_offsets.json"
)


@functools.lru_cache(maxsize=16)
def _read_offsets(path: str, mtime_ns: int) -> tuple[tuple[float, ...], ...]:
    import json

    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise InputError(f"joint offsets file {path}: not readable JSON ({err})") from err
    if not isinstance(doc, dict) or "offsets_m" not in doc:
        raise InputError(
            f"joint offsets file {path}: no 'offsets_m' (6 x 3 metres; written by `ego2hands "
            f"calibrate offsets`, or a conversion's dataset_prior.json)"
        )
    off = check_joint_offsets(doc["offsets_m"])
    return tuple(tuple(float(v) for v in row) for row in off)


def resolve_joint_offsets(value: str) -> np.ndarray | None:
    """Return the (6, 3) offsets that ``ManoFitConfig.joint_offsets`` names, or None for 'none'.

    'mediapipe': the packaged calibration (:data:`MEDIAPIPE_OFFSETS_FILE`); anything else is the
    path of a JSON file with ``offsets_m`` (``ego2hands calibrate offsets``' output, or a
    conversion's ``dataset_prior.json``). Raises InputError for a missing or malformed file.
    """
    if value == "none":
        return None
    path = MEDIAPIPE_OFFSETS_FILE if value == "mediapipe" else Path(str(value)).expanduser()
    try:
        mtime = path.stat().st_mtime_ns
    except OSError as err:
        raise InputError(
            f"joint offsets {value!r}: {path} cannot be read ({err.strerror}); give 'none', "
            f"'mediapipe' or the path of an `ego2hands calibrate offsets` JSON file"
        ) from err
    return np.array(_read_offsets(str(path), mtime))


def apply_joint_offsets(model: "HandModel", value: str) -> "HandModel":
    """Return ``model`` with the offsets ``value`` names (unchanged for 'none' or a MANO model).

    MANO's joints come from its mesh, so its skeleton is left as it is.
    """
    off = resolve_joint_offsets(value)
    if off is None or model.has_mesh:
        return model
    return model.with_joint_offsets(off)
