"""Synthetic two-hand sequences with ground truth from the hand model (for the benchmark and tests).

Egocentric set-up: both hands 35-60 cm in front of the camera, below its centre, backs of the hands
towards the camera, fingers pointing up and away; translation, orientation and articulation follow
sums of sinusoids (smooth motion in the camera frame), articulation within the joint limits.
Inputs are the projected truth + Gaussian pixel noise and the canonical truth + Gaussian noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ..handmodel import HandModel
from ..handmodel.limits import FREE_AXES_NP, POSE_LOWER_NP, POSE_MEAN_REALWORLD_NP, POSE_REG_WEIGHTS_NP, POSE_UPPER_NP
from ..handmodel.rotations import axis_angle_to_matrix_np, matrix_to_axis_angle_np
from ..types import CameraIntrinsics, HandSide
from .config import HandObservation


@dataclass
class SyntheticFrame:
    stamp_ns: int
    observations: list[HandObservation]
    joints_gt: dict[HandSide, np.ndarray]      # (21, 3) metres, camera frame
    params_gt: dict[HandSide, np.ndarray]      # (51,) orient, pose, transl


def _base_orientation() -> np.ndarray:
    f = np.array([0.0, -1.0, 1.0]) / np.sqrt(2.0)     # fingers: up in the image and away
    back = np.array([0.0, -1.0, -1.0]) / np.sqrt(2.0)  # back of the hand towards the camera
    r = np.stack([-f, back, np.cross(-f, back)], axis=1)
    return matrix_to_axis_angle_np(r)


def two_hand_sequence(model: HandModel, n_frames: int, intrinsics: CameraIntrinsics, seed: int = 0,
                      sigma_px: float = 2.0, sigma_3d: float = 0.05, fps: float = 30.0,
                      amplitude: float = 1.0) -> list[SyntheticFrame]:
    """``n_frames`` frames of a left and a right hand. sigma_3d is in key-bone units."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_frames) / fps
    base_r = axis_angle_to_matrix_np(_base_orientation())
    frames: list[SyntheticFrame] = []
    params = {}
    for side in (HandSide.LEFT, HandSide.RIGHT):
        # left hands use mirrored parameters: a left hand at camera x < 0 has transl x > 0
        ph = rng.uniform(0, 2 * np.pi, size=(3, 3))
        fr = rng.uniform(0.15, 0.45, size=(3, 3))
        centre = np.array([0.12, 0.10, 0.45]) + rng.normal(0, 0.01, 3)
        transl = centre + amplitude * np.stack([
            0.06 * np.sin(2 * np.pi * fr[0, k] * t + ph[0, k]) for k in range(3)], -1) * np.array([1.0, 0.8, 1.5])
        rot_aa = amplitude * np.stack([0.35 * np.sin(2 * np.pi * fr[1, k] * t + ph[1, k]) for k in range(3)], -1)
        orient = matrix_to_axis_angle_np(axis_angle_to_matrix_np(rot_aa) @ base_r)
        # axes the regulariser pins to its mean (twists, thumb CMC z) move little, the others widely
        amp = np.where(POSE_REG_WEIGHTS_NP > 0, 0.04, 0.45 * (POSE_UPPER_NP - POSE_LOWER_NP) / 2.0) * amplitude
        pf = rng.uniform(0.1, 0.5, 45)
        pp = rng.uniform(0, 2 * np.pi, 45)
        pose = POSE_MEAN_REALWORLD_NP + amp * np.sin(2 * np.pi * pf * t[:, None] + pp)
        pose = np.where(FREE_AXES_NP, pose, POSE_MEAN_REALWORLD_NP)
        pose = np.clip(pose, POSE_LOWER_NP, POSE_UPPER_NP)
        params[side] = np.concatenate([orient, pose, transl], -1)
    joints = {}
    with torch.no_grad():
        for side, p in params.items():
            pt = torch.tensor(p, dtype=torch.float32)
            out = model(torch.zeros(n_frames, 10), pt[:, 3:48], pt[:, 0:3], pt[:, 48:51],
                        is_left=side == HandSide.LEFT)
            joints[side] = out.joints.double().numpy()
    for n in range(n_frames):
        obs = []
        jgt = {}
        for side in (HandSide.LEFT, HandSide.RIGHT):
            j = joints[side][n]
            jgt[side] = j
            uv = intrinsics.project(j) + rng.normal(0, sigma_px, (21, 2))
            kb = np.linalg.norm(j[0] - j[9])
            can = (j - j[9]) / kb + rng.normal(0, sigma_3d, (21, 3))
            obs.append(HandObservation(side=side, keypoints_2d=uv, confidence=np.ones(21), canonical_3d=can))
        frames.append(SyntheticFrame(int(n * 1e9 / fps), obs, jgt, {s: params[s][n] for s in params}))
    return frames
