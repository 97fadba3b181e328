# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Synthetic two-hand sequences with ground truth from the hand model, for the benchmark and tests.

Egocentric set-up: both hands 35-60 cm in front of the camera, below its centre, backs of the hands
towards the camera, fingers pointing up and away; translation, orientation and articulation follow
sums of sinusoids (smooth motion in the camera frame), articulation within the joint limits.

:func:`two_hand_sequence` is the easy case: shape 0 (the solvers' own), Gaussian pixel noise on
every joint, canonical truth + Gaussian noise. :func:`realistic_sequence` is what ``bench manofit``
measures: one person's hand shape per sequence drawn from :class:`RealisticNoise` (the solvers do
not know it), 2D noise with occluded fingers (larger errors, lower confidence), dropped joints and
frames where a hand is not seen, and 3D canonical input with the error measured for the real stage
3 (a rotation error plus per-joint errors, each half persistent over the sequence and half fresh
every frame).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import torch

from ..handmodel import HandModel
from ..handmodel.limits import (
    FREE_AXES_NP,
    POSE_LOWER_NP,
    POSE_MEAN_REALWORLD_NP,
    POSE_REG_WEIGHTS_NP,
    POSE_UPPER_NP,
)
from ..handmodel.rotations import axis_angle_to_matrix_np, matrix_to_axis_angle_np
from ..joints import FINGERS, MIDDLE_MCP, WRIST
from ..types import CameraIntrinsics, HandSide
from .config import HandObservation

if TYPE_CHECKING:
    from .shape import ShapeBasis


@dataclass
class SyntheticFrame:
    stamp_ns: int
    observations: list[HandObservation]
    joints_gt: dict[HandSide, np.ndarray]  # (21, 3) metres, camera frame
    params_gt: dict[HandSide, np.ndarray]  # (51,) orient, pose, transl
    shape_gt: np.ndarray = field(default_factory=lambda: np.zeros(10))  # (10,) both hands


def _base_orientation() -> np.ndarray:
    f = np.array([0.0, -1.0, 1.0]) / np.sqrt(2.0)  # fingers: up in the image and away
    back = np.array([0.0, -1.0, -1.0]) / np.sqrt(2.0)  # back of the hand towards the camera
    r = np.stack([-f, back, np.cross(-f, back)], axis=1)
    return matrix_to_axis_angle_np(r)


def two_hand_sequence(
    model: HandModel,
    n_frames: int,
    intrinsics: CameraIntrinsics,
    seed: int = 0,
    sigma_px: float = 2.0,
    sigma_3d: float = 0.05,
    fps: float = 30.0,
    amplitude: float = 1.0,
) -> list[SyntheticFrame]:
    """``n_frames`` frames of a left and a right hand of shape 0. sigma_3d is in key-bone units."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_frames) / fps
    params = _motion(rng, t, amplitude)
    joints = _joints(model, params, np.zeros(10))
    frames: list[SyntheticFrame] = []
    for n in range(n_frames):
        obs = []
        jgt = {}
        for side in (HandSide.LEFT, HandSide.RIGHT):
            j = joints[side][n]
            jgt[side] = j
            uv = intrinsics.project(j) + rng.normal(0, sigma_px, (21, 2))
            can = _canonical(j) + rng.normal(0, sigma_3d, (21, 3))
            obs.append(
                HandObservation(
                    side=side, keypoints_2d=uv, confidence=np.ones(21), canonical_3d=can
                )
            )
        frames.append(
            SyntheticFrame(int(n * 1e9 / fps), obs, jgt, {s: params[s][n] for s in params})
        )
    return frames


def _motion(
    rng: np.random.Generator, t: np.ndarray, amplitude: float
) -> dict[HandSide, np.ndarray]:
    """(T, 51) parameters per side: smooth egocentric motion (see the module docstring)."""
    base_r = axis_angle_to_matrix_np(_base_orientation())
    params = {}
    for side in (HandSide.LEFT, HandSide.RIGHT):
        # left hands use mirrored parameters: a left hand at camera x < 0 has transl x > 0
        ph = rng.uniform(0, 2 * np.pi, size=(3, 3))
        fr = rng.uniform(0.15, 0.45, size=(3, 3))
        centre = np.array([0.12, 0.10, 0.45]) + rng.normal(0, 0.01, 3)
        wave = [np.sin(2 * np.pi * fr[0, k] * t + ph[0, k]) for k in range(3)]
        transl = centre + amplitude * 0.06 * np.stack(wave, -1) * np.array([1.0, 0.8, 1.5])
        turn = [np.sin(2 * np.pi * fr[1, k] * t + ph[1, k]) for k in range(3)]
        rot_aa = amplitude * 0.35 * np.stack(turn, -1)
        orient = matrix_to_axis_angle_np(axis_angle_to_matrix_np(rot_aa) @ base_r)
        # axes the regulariser pins to its mean (twists, thumb CMC z) move little, the others
        # widely
        half_range = (POSE_UPPER_NP - POSE_LOWER_NP) / 2.0
        amp = np.where(POSE_REG_WEIGHTS_NP > 0, 0.04, 0.45 * half_range) * amplitude
        pf = rng.uniform(0.1, 0.5, 45)
        pp = rng.uniform(0, 2 * np.pi, 45)
        pose = POSE_MEAN_REALWORLD_NP + amp * np.sin(2 * np.pi * pf * t[:, None] + pp)
        pose = np.where(FREE_AXES_NP, pose, POSE_MEAN_REALWORLD_NP)
        pose = np.clip(pose, POSE_LOWER_NP, POSE_UPPER_NP)
        params[side] = np.concatenate([orient, pose, transl], -1)
    return params


def _joints(
    model: HandModel, params: dict[HandSide, np.ndarray], shape: np.ndarray
) -> dict[HandSide, np.ndarray]:
    joints = {}
    with torch.no_grad():
        for side, p in params.items():
            pt = torch.tensor(p, dtype=torch.float32)
            sh = torch.tensor(np.broadcast_to(shape, (len(p), 10)), dtype=torch.float32)
            out = model(sh, pt[:, 3:48], pt[:, 0:3], pt[:, 48:51], is_left=side == HandSide.LEFT)
            joints[side] = out.joints.double().numpy()
    return joints


def _canonical(j: np.ndarray) -> np.ndarray:
    """Middle-MCP centred, key bone = 1 (the stage-3 convention)."""
    return (j - j[MIDDLE_MCP]) / np.linalg.norm(j[WRIST] - j[MIDDLE_MCP])


#: 3D input error (per-joint sigma in key bones, rotation sigma in degrees per axis) that
#: reproduces the real stage 3 on ../shared/realdata3d/ge2019_dev (290 hands, MediaPipe 2D input),
#: per stage-3 source: mean joint error / after the best rotation / rotation median: 'network' (the
#: paper's network, ego weights) 0.306 / 0.248 key bones / 15.6 deg; 'mediapipe' (MediaPipe's world
#: landmarks) 0.267 / 0.249 / 8.5 deg. (ge2019's skeleton differs a little from MANO's wrist and
#: thumb base; that is in the figures.)
STAGE3_ERROR: dict[str, tuple[float, float]] = {"network": (0.105, 9.2), "mediapipe": (0.103, 3.2)}


@dataclass(frozen=True)
class RealisticNoise:
    """The input errors of :func:`realistic_sequence`.

    For the defaults' sources see docs/manofit.md.

    Shape: N(0, ``shape_std``) per component, clipped to +-``shape_clip`` (as the MANO3DHands
    sampler draws it; 5 % per unit in the open model, so the key bone varies by about 7 % (1 SD),
    close to adult hand-length spread). 2D: Gaussian ``sigma_px`` per axis on every seen joint;
    with probability ``occlude_prob`` per hand and frame one finger is occluded: its 4 joints get
    ``occluded_scale`` x the noise and ``occluded_confidence``; each joint is dropped (confidence
    0) with ``drop_prob``; a hand is not observed at all in a frame with ``hand_miss_prob``. 3D
    canonical: the truth rotated about the middle MCP (axis-angle N(0, ``rot_deg``) per axis) plus
    per-joint N(0, ``sigma_3d``) per axis, each split into a part fixed for the sequence and a part
    drawn every frame (``persistent`` = the fixed share of the variance), then re-centred and
    re-scaled to a unit key bone as stage 3 outputs it.
    """

    sigma_px: float = 4.0
    occlude_prob: float = 0.3
    occluded_scale: float = 3.0
    occluded_confidence: float = 0.3
    drop_prob: float = 0.05
    hand_miss_prob: float = 0.02
    sigma_3d: float = STAGE3_ERROR["network"][0]
    rot_deg: float = STAGE3_ERROR["network"][1]
    persistent: float = 0.5
    shape_std: float = 1.0
    shape_clip: float = 2.0


def draw_shape(rng: np.random.Generator, noise: RealisticNoise) -> np.ndarray:
    """(10,) one person's hand shape."""
    return np.clip(rng.normal(0.0, noise.shape_std, 10), -noise.shape_clip, noise.shape_clip)


def size_blind_factors(basis: ShapeBasis, shapes: np.ndarray, std: float) -> np.ndarray:
    """Return per shape the size (x the true hand's) that the best size-blind estimate gives.

    A hand whose rest joints are ``f`` times another's projects exactly like it from ``f`` times
    farther (scaling about the camera centre keeps every pixel), and stage 3's canonical pose is
    key-bone normalised: from one camera only the hand's *proportions* are observable. Shapes with
    the proportions of ``beta`` are ``f * (beta + d) - d`` (``d``:
    :meth:`~.shape.ShapeBasis.template_shape`; joints linear in the shape). Under the shape prior
    N(0, ``std``) per component (clipping ignored) the posterior over ``f`` is that prior on the
    line times ``f ** (r - 1)`` (polar volume of the ``r``-dimensional space the directions span);
    this returns its mean, so ``abs(factor - 1)`` is the relative size error that an estimate
    told the exact proportions still makes. ``shapes``: (n, 10); returns (n,).
    """
    a = basis.dirs.reshape(-1, 10)
    _, sv, vt = np.linalg.svd(a, full_matrices=False)
    rows = vt[: int(np.sum(sv > 1e-9 * sv[0]))]
    d = basis.template_shape()
    c = rows @ d
    f = np.linspace(0.5, 1.5, 4001)
    volume = (len(rows) - 1) * np.log(f)
    out = []
    for shape in np.asarray(shapes, np.float64).reshape(-1, 10):
        g = rows @ (shape + d)
        logp = -0.5 * np.sum((f[:, None] * g - c) ** 2, axis=1) / std**2 + volume
        w = np.exp(logp - logp.max())
        out.append(np.sum(w * f) / np.sum(w))
    return np.asarray(out, np.float64)


def expected_size_blind_error(
    basis: ShapeBasis, noise: RealisticNoise, n: int = 1000, seed: int = 12345
) -> float:
    """Return E|size_blind_factors - 1| over ``n`` shapes drawn as ``noise`` draws them."""
    if noise.shape_std <= 0:
        return 0.0
    rng = np.random.default_rng(seed)
    shapes = np.array([draw_shape(rng, noise) for _ in range(n)])
    return float(np.mean(np.abs(size_blind_factors(basis, shapes, noise.shape_std) - 1.0)))


def realistic_sequence(
    model: HandModel,
    n_frames: int,
    intrinsics: CameraIntrinsics,
    seed: int = 0,
    noise: RealisticNoise = RealisticNoise(),
    fps: float = 30.0,
    amplitude: float = 1.0,
) -> list[SyntheticFrame]:
    """Make ``n_frames`` frames of one person's two hands with realistic input errors.

    The hand shape comes from ``noise``.

    The motion is that of :func:`two_hand_sequence` with the same seed; the errors come from a
    second random stream, so sequences of one seed at several noise levels show the same hands and
    motion.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(n_frames) / fps
    params = _motion(rng, t, amplitude)
    err = np.random.default_rng([seed, 12])
    shape = draw_shape(err, noise)
    joints = _joints(model, params, shape)
    sides = (HandSide.LEFT, HandSide.RIGHT)
    f_rot = np.sqrt(noise.persistent)
    f_now = np.sqrt(1.0 - noise.persistent)
    rot_fixed = {s: err.normal(0, np.radians(noise.rot_deg) * f_rot, 3) for s in sides}
    off_fixed = {s: err.normal(0, noise.sigma_3d * f_rot, (21, 3)) for s in sides}
    frames: list[SyntheticFrame] = []
    for n in range(n_frames):
        obs = []
        jgt = {}
        for side in sides:
            j = joints[side][n]
            jgt[side] = j
            # draw everything every frame (a missed hand too), so the streams do not depend on the
            # rates
            seen = err.random() >= noise.hand_miss_prob
            sigma = np.full(21, noise.sigma_px, dtype=np.float64)  # an int sigma_px too
            conf = np.ones(21)
            if err.random() < noise.occlude_prob:
                finger = list(FINGERS[err.integers(len(FINGERS))])
                sigma[finger] *= noise.occluded_scale
                conf[finger] = noise.occluded_confidence
            conf[err.random(21) < noise.drop_prob] = 0.0
            uv = intrinsics.project(j) + err.normal(0, 1, (21, 2)) * sigma[:, None]
            rot_now = err.normal(0, np.radians(noise.rot_deg) * f_now, 3)
            rot = axis_angle_to_matrix_np(rot_fixed[side] + rot_now)
            can = (
                _canonical(j) @ rot.T
                + off_fixed[side]
                + err.normal(0, noise.sigma_3d * f_now, (21, 3))
            )
            if seen:
                obs.append(
                    HandObservation(
                        side=side, keypoints_2d=uv, confidence=conf, canonical_3d=_canonical(can)
                    )
                )
        frames.append(
            SyntheticFrame(
                int(n * 1e9 / fps), obs, jgt, {s: params[s][n] for s in params}, shape.copy()
            )
        )
    return frames


def model_with_shape(model: HandModel, shape: np.ndarray) -> HandModel:
    """Return a copy of ``model`` whose shape 0 is ``shape`` (to fit with a known hand shape)."""
    from ..handmodel import HandModel as _HandModel

    if model.has_mesh:
        raise ValueError("model_with_shape supports joint-only models")
    return _HandModel(
        model.rest_joints_np(shape),
        model.joint_shapedirs.numpy(),
        model.rest_frames.numpy(),
        model.hands_mean.numpy(),
        name=model.name,
        pinky_coupling=model.pinky_coupling,
    )
