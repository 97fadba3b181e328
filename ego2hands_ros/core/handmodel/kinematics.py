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

from dataclasses import dataclass

import numpy as np
import torch

from ..joints import FINGERS, MANO_TO_OPENPOSE
from .rotations import (
    axis_angle_to_matrix,
    axis_angle_to_matrix_np,
    neg_skew_np,
    rotation_series_np,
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
        self._plans: dict[tuple[int, ...], _ColumnPlan] = {}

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
        joints, posed = self.pose(x, scale)
        return joints, (self.jacobian(posed) if jacobian else None)

    def pose(
        self, x: np.ndarray, scale: np.ndarray | None = None
    ) -> tuple[np.ndarray, PosedState]:
        """Return the joints of :meth:`forward` and the state :meth:`jacobian` needs for theirs.

        Splitting the two lets a solver skip the Jacobian of a step it rejects: ``forward(x, True,
        s)`` is ``pose(x, s)`` followed by ``jacobian()`` of its state (the same arithmetic).
        """
        x = np.asarray(x, np.float64)
        b = x.shape[0]
        aa = np.empty((b, 16, 3))
        aa[:, 0] = x[:, 0:3]
        aa[:, 1:] = (x[:, 3:48] + self.hands_mean).reshape(b, 15, 3)
        a, bc, c, k, k2 = rotation_series_np(aa)
        rot = np.eye(3) + a[..., None, None] * k + bc[..., None, None] * k2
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
        joints = np.zeros((b, 21, 3))
        joints[:, self._out_order] = pos
        if scale is not None:
            joints *= np.asarray(scale, np.float64).reshape(b, 1, 1)
        return joints + x[:, None, 48:51], PosedState(rg, world[:, 5:], joints, bc, c, k, k2)

    def jacobian(self, posed: PosedState, cols: np.ndarray | None = None) -> np.ndarray:
        """Return the Jacobian d joints / d x at the pose :meth:`pose` returned.

        It is (B, 21, 3, 51), or (B, 21, 3, len(cols)) over the parameter columns ``cols`` (sorted
        indices into x; the same values as the full Jacobian's ``[..., cols]``, built directly).
        """
        p = posed
        joints = p.joints
        b = joints.shape[0]
        jr = np.eye(3) - p.b[..., None, None] * p.k + p.c[..., None, None] * p.k2
        # global orientation: rotation about the wrist (origin of the relative positions)
        orient = neg_skew_np(joints) @ (p.rg @ jr[:, 0])[:, None]  # (B, 21, 3, 3)
        # articulation: world axes of each joint's local frame, crossed with the lever arms
        axes = p.world @ self._frames @ jr[:, self._art_rot]  # (B, 15, 3, 3)
        lever = joints[:, self._pj] - joints[:, self._piv]  # (B, 30, 3), scaled already
        blk = neg_skew_np(lever) @ axes[:, self._pa]  # (B, 30, 3, 3)
        if cols is None:
            jac = np.zeros((b, 21, 3, 51))
            jac[..., 0:3] = orient
            jac[..., 3:48].reshape(b, 21, 3, 15, 3)[:, self._pj, :, self._pcol, :] = np.moveaxis(
                blk, 1, 0
            )
            jac[..., 48:51] = np.eye(3)
            return jac
        plan = self._column_plan(tuple(int(c) for c in cols))
        jac = np.zeros((b, 21, 3, len(plan.cols)))
        if len(plan.orient_at):
            jac[..., plan.orient_at] = orient[..., plan.orient_of]
        jac.reshape(b, -1)[:, plan.pose_to] = blk.reshape(b, -1)[:, plan.pose_from]
        jac[:, :, plan.transl_row, plan.transl_at] = 1.0
        return jac

    def _column_plan(self, cols: tuple[int, ...]) -> _ColumnPlan:
        """Return (cached) where each Jacobian block lands among the columns ``cols``."""
        plan = self._plans.get(cols)
        if plan is not None:
            return plan
        at = {c: n for n, c in enumerate(cols)}
        nc = len(cols)
        orient_at = [at[c] for c in range(3) if c in at]
        orient_of = [c for c in range(3) if c in at]
        pose_to, pose_from = [], []
        for q in range(len(self._pj)):  # block q: joint _pj[q], native joint _pcol[q]
            for r in range(3):
                for a in range(3):
                    c = 3 + 3 * int(self._pcol[q]) + a
                    if c in at:
                        pose_to.append((int(self._pj[q]) * 3 + r) * nc + at[c])
                        pose_from.append(q * 9 + r * 3 + a)
        transl = [(c - 48, at[c]) for c in range(48, 51) if c in at]
        plan = _ColumnPlan(
            np.array(cols),
            np.array(orient_at, int),
            np.array(orient_of, int),
            np.array(pose_to, int),
            np.array(pose_from, int),
            np.array([t[0] for t in transl], int),
            np.array([t[1] for t in transl], int),
        )
        self._plans[cols] = plan
        return plan


@dataclass(frozen=True)
class _ColumnPlan:
    """Destinations of the Jacobian's blocks among a set of parameter columns (flat indices)."""

    cols: np.ndarray
    orient_at: np.ndarray  # output columns of the orientation parameters present
    orient_of: np.ndarray  # ... and which of the 3 each is
    pose_to: np.ndarray  # flat (21 * 3 * n_cols) index of each kept articulation entry
    pose_from: np.ndarray  # its flat (30 * 3 * 3) index in the stacked blocks
    transl_row: np.ndarray  # xyz row of each translation column present
    transl_at: np.ndarray  # ... and its output column


@dataclass
class PosedState:
    """What :meth:`KinematicsNP.jacobian` needs from :meth:`KinematicsNP.pose` (B hands).

    rg (B, 3, 3) global rotation; world (B, 15, 3, 3) world frames of the articulated joints
    (level order); joints (B, 21, 3) scaled offsets from the wrist; b, c (B, 16) and k, k2 (B, 16,
    3, 3) the Rodrigues series of the 16 rotations (for their right Jacobians).
    """

    rg: np.ndarray
    world: np.ndarray
    joints: np.ndarray
    b: np.ndarray
    c: np.ndarray
    k: np.ndarray
    k2: np.ndarray
