# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Forward kinematics of MANO's tree in the project's 21 order, in torch and numpy.

The torch version is differentiable; the numpy one has the analytic Jacobian used by the fast
ManoFit solver.

Tree: the wrist (root, rotated by the global orientation) carries five base joints (thumb CMC,
finger MCPs), each finger is a chain base -> 2nd -> 3rd joint -> tip. Joint k's local rotation is
``R0_k Exp(theta_k + hands_mean_k) R0_k^T`` (R0_k: its rest frame, identity for MANO itself) and
moves every joint after it in its finger (MANO's LBS skeleton, Romero et al. 2017, Eq. 4).

Positions are relative to the wrist, which sits at ``transl``.
"""

from __future__ import annotations

import numpy as np
import torch

from ..joints import FINGERS, MANO_TO_OPENPOSE
from .rotations import (
    axis_angle_to_matrix,
    axis_angle_to_matrix_np,
    rotation_and_right_jacobian_np,
    skew_np,
)

#: 21-order indices per tree level: bases, 2nd joints, 3rd joints, tips (each thumb..pinky).
LEVELS: tuple[tuple[int, ...], ...] = tuple(tuple(ch[s] for ch in FINGERS) for s in range(4))
# MANO_TO_OPENPOSE[op] is the native index of 21-order joint op (native 16..20 being the tips).
_OP_TO_NATIVE = dict(enumerate(MANO_TO_OPENPOSE))
#: MANO native joint id (1..15) of each articulated 21-order joint, per level (thumb..pinky).
LEVEL_NATIVE: tuple[tuple[int, ...], ...] = tuple(
    tuple(_OP_TO_NATIVE[k] for k in lv) for lv in LEVELS[:3]
)
#: (15,) 21-order index of MANO native joints 1..15.
NATIVE_TO_OP: tuple[int, ...] = tuple(MANO_TO_OPENPOSE.index(n) for n in range(1, 16))


def local_rotations(
    pose: torch.Tensor, hands_mean: torch.Tensor, rest_frames: torch.Tensor
) -> torch.Tensor:
    """Per-joint local rotation matrices.

    Parameters
    ----------
    pose
        (B, 45) axis-angle offsets, MANO native order.
    hands_mean
        (45,).
    rest_frames
        (21, 3, 3) rest frames in the 21 order.

    Returns
    -------
        (B, 15, 3, 3) local rotations, MANO native order (joint 1..15).

    """
    aa = (pose + hands_mean).reshape(-1, 15, 3)
    r = axis_angle_to_matrix(aa)
    f = rest_frames[list(NATIVE_TO_OP)]  # (15, 3, 3)
    return f @ r @ f.transpose(-1, -2)


def forward_kinematics(
    joints_rest: torch.Tensor, local_rot: torch.Tensor, global_rot: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Posed joints relative to the wrist.

    Parameters
    ----------
    joints_rest
        (B, 21, 3) rest joints (21 order; tips included).
    local_rot
        (B, 15, 3, 3) local rotations, MANO native order.
    global_rot
        (B, 3, 3) global orientation.

    Returns
    -------
        positions (B, 21, 3) relative to the wrist, and world rotations (B, 16, 3, 3) in MANO
        native order (0 = wrist), the latter for skinning.

    """
    b = joints_rest.shape[0]
    pos: list[torch.Tensor] = [
        torch.zeros(b, 5, 3, dtype=joints_rest.dtype, device=joints_rest.device)
    ]
    world = [global_rot[:, None].expand(b, 5, 3, 3)]
    parent_idx = [0] * 5
    prev_pos = pos[0]
    for s in range(4):
        idx = list(LEVELS[s])
        rel = joints_rest[:, idx] - joints_rest[:, parent_idx]
        p = prev_pos + (world[-1] @ rel[..., None])[..., 0]
        pos.append(p)
        if s < 3:
            loc = local_rot[:, [n - 1 for n in LEVEL_NATIVE[s]]]
            world.append(world[-1] @ loc)
        prev_pos = p
        parent_idx = idx
    out = torch.zeros(b, 21, 3, dtype=joints_rest.dtype, device=joints_rest.device)
    for s in range(4):
        out[:, list(LEVELS[s])] = pos[s + 1]
    w16 = torch.zeros(b, 16, 3, 3, dtype=joints_rest.dtype, device=joints_rest.device)
    w16[:, 0] = global_rot
    for s in range(3):
        w16[:, list(LEVEL_NATIVE[s])] = world[s + 1]
    return out, w16


class KinematicsNP:
    """numpy forward kinematics + analytic Jacobian for a fixed shape (the fast solver's model).

    Parameters per hand: x = [global_orient (3), pose (45), transl (3)] (51 values).

    The tree is evaluated level by level for all five fingers at once and the Jacobian's 30
    (joint, articulated ancestor) blocks are computed in one batch and scattered with precomputed
    indices: a few dozen numpy calls per evaluation whatever the batch size.
    """

    N_PARAMS = 51

    def __init__(
        self, joints_rest: np.ndarray, rest_frames: np.ndarray, hands_mean: np.ndarray
    ) -> None:
        """Build the skeleton from rest joints, rest frames and the pose mean.

        joints_rest: (21, 3) rest joints for the hand's shape; rest_frames (21, 3, 3); hands_mean
        (45,).
        """
        self.joints_rest = np.asarray(joints_rest, np.float64)
        self.rest_frames = np.asarray(rest_frames, np.float64)
        self.hands_mean = np.asarray(hands_mean, np.float64)
        parents = [[0] * 5, list(LEVELS[0]), list(LEVELS[1]), list(LEVELS[2])]
        # (20, 3, 1) rest offsets of each level's joints from their parents, level order
        self._rel = np.concatenate(
            [self.joints_rest[list(LEVELS[s])] - self.joints_rest[parents[s]] for s in range(4)]
        )[..., None]
        # articulated joints in level order (level 0 thumb..pinky, level 1, level 2):
        # their 21-order index, their index in the rotation stack (1 + native - 1)
        art = [k for s in range(3) for k in LEVELS[s]]
        self._art_rot = np.array([n for s in range(3) for n in LEVEL_NATIVE[s]])
        frames = self.rest_frames[art]  # (15, 3, 3)
        self._frames = frames
        self._frames_t = np.swapaxes(frames, -1, -2).copy()
        self._out_order = np.array([k for s in range(4) for k in LEVELS[s]])  # (20,)
        # Jacobian blocks: joint j moved by articulated joint a (level order) about a's position
        pj, pa, pcol = [], [], []
        for s in range(3):
            for t in range(s + 1, 4):
                for f in range(5):
                    pj.append(LEVELS[t][f])
                    pa.append(5 * s + f)
                    pcol.append(LEVEL_NATIVE[s][f] - 1)
        self._pj = np.array(pj)
        self._pa = np.array(pa)
        self._piv = np.array(art)[self._pa]  # 21-order index of each block's pivot joint
        self._pcol = np.array(pcol)  # native joint (0..14) = 3-column group of the pose block

    def base_joint(self, x: np.ndarray, k: int, scale: "np.ndarray | None" = None) -> np.ndarray:
        """Return the (B, 3) position of base joint ``k`` (a finger's first joint).

        Only the global orientation moves a base joint (e.g. the middle MCP), so this is
        ``forward(x, False, scale)[0][:, k]`` for much less work.
        """
        x = np.asarray(x, np.float64)
        if k not in LEVELS[0]:
            raise ValueError(f"joint {k} is not a base joint {LEVELS[0]}")
        p = axis_angle_to_matrix_np(x[:, 0:3]) @ (self.joints_rest[k] - self.joints_rest[0])
        if scale is not None:
            p = p * np.asarray(scale, np.float64).reshape(-1, 1)
        return p + x[:, 48:51]

    def forward(
        self, x: np.ndarray, jacobian: bool = True, scale: np.ndarray | None = None
    ) -> tuple[np.ndarray, "np.ndarray | None"]:
        """Map x (B, 51) to joints (B, 21, 3) in the camera frame and, if asked, their Jacobian.

        The joints have right-hand geometry; the Jacobian d joints / d x is (B, 21, 3, 51).

        ``scale`` (B,): hand size per hand relative to this skeleton (the joints' offsets from the
        wrist are multiplied by it; None = 1).
        """
        x = np.asarray(x, np.float64)
        b = x.shape[0]
        aa = np.empty((b, 16, 3))
        aa[:, 0] = x[:, 0:3]
        aa[:, 1:] = (x[:, 3:48] + self.hands_mean).reshape(b, 15, 3)
        if jacobian:
            rot, jr = rotation_and_right_jacobian_np(aa)  # (B, 16, 3, 3) each
        else:
            rot, jr = axis_angle_to_matrix_np(aa), None
        rg = rot[:, 0]
        # local rotations of the articulated joints, level order: F R F^T
        loc = self._frames @ rot[:, self._art_rot] @ self._frames_t  # (B, 15, 3, 3)
        # world rotation of each level's parent frames: the wrist's, then each articulated level's
        world = np.empty((b, 20, 3, 3))
        world[:, 0:5] = rg[:, None]
        for s in range(3):
            lv = slice(5 * s, 5 * s + 5)
            world[:, 5 * s + 5 : 5 * s + 10] = world[:, lv] @ loc[:, lv]
        # positions: the sum along each finger of the bones rotated by their parents' frames
        pos = np.cumsum((world @ self._rel)[..., 0].reshape(b, 4, 5, 3), 1).reshape(b, 20, 3)
        world = world[:, 5:]
        joints = np.zeros((b, 21, 3))
        joints[:, self._out_order] = pos
        s = None
        if scale is not None:
            s = np.asarray(scale, np.float64).reshape(b, 1, 1)
            joints *= s
        if not jacobian:
            return joints + x[:, None, 48:51], None
        jac = np.zeros((b, 21, 3, 51))
        # global orientation: rotation about the wrist (origin of the relative positions)
        jac[..., 0:3] = -skew_np(joints) @ (rg @ jr[:, 0])[:, None]
        # articulation: world axes of each joint's local frame, crossed with the lever arms
        axes = world @ self._frames @ jr[:, self._art_rot]  # (B, 15, 3, 3)
        lever = joints[:, self._pj] - joints[:, self._piv]  # (B, 30, 3), scaled already
        blk = -skew_np(lever) @ axes[:, self._pa]  # (B, 30, 3, 3)
        jac[..., 3:48].reshape(b, 21, 3, 15, 3)[:, self._pj, :, self._pcol, :] = np.moveaxis(
            blk, 1, 0
        )
        jac[..., 48:51] = np.eye(3)
        return joints + x[:, None, 48:51], jac
