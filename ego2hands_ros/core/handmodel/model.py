# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""The hand model layer: a torch module mapping MANO parameters to 21 joints (and a mesh for MANO).

``HandModel`` holds only data (buffers) and is stateless; fitters own the parameters. Two sources
of data: :func:`default_hand_model` (the open skeleton of :mod:`.open_model`, no mesh) and
:func:`~ego2hands_ros.core.handmodel.mano_loader.load_mano_model` (the official MANO pkl, with mesh
and linear blend skinning).

Output convention: metres, camera optical frame (x right, y down, z forward), the project's 21
order, wrist at ``transl`` for a right hand. A left hand is the mirror image (x -> -x) of the right
hand with the same parameters:
``model(..., is_left=True).joints == mirror(model(..., is_left=False).joints)``, translation
included (a left hand at camera x = +0.1 m has ``transl[0] = -0.1``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from ..errors import InputError
from ..joints import FINGERS, KEY_BONE, MANO_TIP_VERTICES, NUM_KEYPOINTS, WRIST
from .kinematics import NATIVE_TO_OP, KinematicsNP, forward_kinematics, local_rotations
from .rotations import axis_angle_to_matrix

#: Joint-offset groups (:meth:`HandModel.with_joint_offsets`): 0..4 the finger chains
#: thumb..little, 5 the wrist.
NUM_OFFSET_GROUPS = 6
WRIST_GROUP = 5


def joint_offset_groups() -> np.ndarray:
    """(21,) int: the joint-offset group of each joint."""
    g = np.full(NUM_KEYPOINTS, WRIST_GROUP, dtype=np.int64)
    for f, chain in enumerate(FINGERS):
        g[list(chain)] = f
    g[WRIST] = WRIST_GROUP
    return g


def check_joint_offsets(offsets: object) -> np.ndarray:
    """Return ``offsets`` as a (6, 3) float64 array of finite numbers, or raise InputError."""
    try:
        off = np.asarray(offsets, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InputError(f"joint offsets must be 6 x 3 numbers: {err}") from err
    if off.shape != (NUM_OFFSET_GROUPS, 3) or not np.isfinite(off).all():
        raise InputError(
            f"joint offsets must be {NUM_OFFSET_GROUPS} x 3 finite numbers (metres), got shape "
            f"{off.shape}"
        )
    return off


@dataclass
class HandModelOutput:
    """joints (B, 21, 3) metres, camera frame; vertices (B, V, 3) or None (open model)."""

    joints: torch.Tensor
    vertices: "torch.Tensor | None" = None


class HandModel(nn.Module):
    """MANO-compatible hand model of shape, pose, global_orient and transl parameters.

    shape (B, 10), pose (B, 45), global_orient (B, 3), transl (B, 3).
    """

    NUM_SHAPE = 10
    NUM_POSE = 45
    NUM_JOINTS = 21

    def __init__(
        self,
        joint_template: np.ndarray,
        joint_shapedirs: np.ndarray,
        rest_frames: np.ndarray,
        hands_mean: np.ndarray,
        name: str = "open",
        pinky_coupling: bool = False,
        mesh: dict[str, np.ndarray] | None = None,
    ) -> None:
        """Build the model from its joint arrays (and, for MANO, its mesh data).

        Parameters
        ----------
        joint_template
            (21, 3) rest joints (shape 0), 21 order, metres.
        joint_shapedirs
            (21, 3, 10) joint displacement per unit of shape.
        rest_frames
            (21, 3, 3) local joint frames (columns = local x, y, z axes).
        hands_mean
            (45,) offset added to the pose vector.
        name
            "open" or "mano".
        pinky_coupling
            fitters tie pose[21] = -pose[23] (the public code's fix for MANO's pinky axes).
        mesh
            optional MANO data: v_template (V,3), shapedirs (V,3,10), posedirs (V,3,135),
            J_regressor (16,V), weights (V,16), faces (F,3).

        """
        super().__init__()
        self.name = name
        self.pinky_coupling = bool(pinky_coupling)
        f32 = {"dtype": torch.float32}
        self.register_buffer("joint_template", torch.tensor(joint_template, **f32))
        self.register_buffer("joint_shapedirs", torch.tensor(joint_shapedirs, **f32))
        self.register_buffer("rest_frames", torch.tensor(rest_frames, **f32))
        self.register_buffer("hands_mean", torch.tensor(hands_mean, **f32))
        self.has_mesh = mesh is not None
        if mesh is not None:
            self.register_buffer("v_template", torch.tensor(mesh["v_template"], **f32))
            self.register_buffer("shapedirs", torch.tensor(mesh["shapedirs"], **f32))
            self.register_buffer(
                "posedirs", torch.tensor(mesh["posedirs"], **f32).reshape(-1, 135).T.contiguous()
            )
            self.register_buffer("J_regressor", torch.tensor(mesh["J_regressor"], **f32))
            self.register_buffer("lbs_weights", torch.tensor(mesh["weights"], **f32))
            self.register_buffer("faces", torch.tensor(np.asarray(mesh["faces"], np.int64)))
        else:
            self.faces = None

    # ------------------------------------------------------------------ helpers
    def rest_joints(self, shape: torch.Tensor) -> torch.Tensor:
        """(B, 10) -> (B, 21, 3) rest joints for the given shapes (joint-level blend shapes)."""
        return self.joint_template + torch.einsum("jck,bk->bjc", self.joint_shapedirs, shape)

    def key_bone_length(self, shape: np.ndarray | None = None) -> float:
        """Wrist -> middle MCP length in metres for one shape (default 0)."""
        j = self.rest_joints_np(shape)
        return float(np.linalg.norm(j[KEY_BONE[1]] - j[KEY_BONE[0]]))

    def rest_joints_np(self, shape: np.ndarray | None = None) -> np.ndarray:
        """(21, 3) float64 rest joints for one shape (10,) (default 0)."""
        t = self.joint_template.detach().cpu().double().numpy()
        if shape is None:
            return t
        d = self.joint_shapedirs.detach().cpu().double().numpy()
        return t + np.einsum("jck,k->jc", d, np.asarray(shape, np.float64))

    def kinematics_np(self, shape: np.ndarray | None = None) -> KinematicsNP:
        """Return the numpy skeleton (joints + Jacobian) for one shape, used by the fast solver.

        For the MANO model the fingertips are rigidly attached to the distal joints (pose blend
        shapes and skinning-weight mixing ignored), which moves the tips by at most a few
        millimetres.
        """
        return KinematicsNP(
            self.rest_joints_np(shape),
            self.rest_frames.detach().cpu().double().numpy(),
            self.hands_mean.detach().cpu().double().numpy(),
        )

    def with_joint_offsets(self, offsets: np.ndarray) -> "HandModel":
        """Return a copy whose rest skeleton has each joint group translated (a convention).

        ``offsets`` (6, 3) metres, hand frame (of a right hand; a left hand mirrors them with the
        rest): the five finger chains thumb..little, each moved rigidly from its base joint to
        its tip, and the wrist (:mod:`ego2hands_ros.core.manofit.offsets`). Bones and joint axes
        stay, so a pose means the same. Shape 0 (the open model's uniform scale, joints x 5 % per
        unit) scales the moved skeleton, offsets included, so a larger hand keeps the same
        proportions (the shape stage holds the uniform scale along that direction); the other
        shape directions stay. Joints-only models only: MANO's joints come from its mesh.
        """
        from .open_model import SHAPE_STEP

        if self.has_mesh:
            raise InputError(
                "joint offsets need a joints-only hand model (the open model): MANO's joints "
                "come from its mesh"
            )
        moved = check_joint_offsets(offsets)[joint_offset_groups()]
        template = self.joint_template.detach().cpu().double().numpy() + moved
        dirs = self.joint_shapedirs.detach().cpu().double().numpy().copy()
        dirs[:, :, 0] += moved * SHAPE_STEP
        return HandModel(
            template,
            dirs,
            self.rest_frames.detach().cpu().double().numpy(),
            self.hands_mean.detach().cpu().double().numpy(),
            name=self.name,
            pinky_coupling=self.pinky_coupling,
        )

    @staticmethod
    def _check(name: str, t: torch.Tensor, width: int) -> torch.Tensor:
        if t.dim() == 1:
            t = t[None]
        if t.dim() != 2 or t.shape[1] != width:
            raise InputError(f"{name} must have shape (B, {width}), got {tuple(t.shape)}")
        return t

    # ------------------------------------------------------------------ forward
    def forward(
        self,
        shape: torch.Tensor,
        pose: torch.Tensor,
        global_orient: torch.Tensor,
        transl: torch.Tensor,
        is_left: bool | torch.Tensor = False,
    ) -> HandModelOutput:
        """Joints (and vertices for MANO) for a batch of hands.

        Parameters
        ----------
        shape
            (B, 10).
        pose
            (B, 45) axis-angle (offsets from hands_mean, MANO native order).
        global_orient
            (B, 3) axis-angle, hand frame -> camera.
        transl
            (B, 3) metres (wrist).
        is_left
            bool or (B,) bool tensor; left hands are mirrored (x -> -x).

        Returns
        -------
            HandModelOutput with joints (B, 21, 3) and vertices (B, V, 3) or None.

        """
        shape = self._check("shape", shape, self.NUM_SHAPE)
        pose = self._check("pose", pose, self.NUM_POSE)
        global_orient = self._check("global_orient", global_orient, 3)
        transl = self._check("transl", transl, 3)
        b = max(shape.shape[0], pose.shape[0], global_orient.shape[0], transl.shape[0])
        shape, pose = shape.expand(b, -1), pose.expand(b, -1)
        global_orient, transl = global_orient.expand(b, -1), transl.expand(b, -1)
        dtype = self.joint_template.dtype
        shape, pose, global_orient, transl = (
            t.to(dtype) for t in (shape, pose, global_orient, transl)
        )

        loc = local_rotations(pose, self.hands_mean, self.rest_frames)
        rg = axis_angle_to_matrix(global_orient)
        verts = None
        if self.has_mesh:
            joints, verts = self._lbs(shape, pose, loc, rg)
        else:
            joints, _ = forward_kinematics(self.rest_joints(shape), loc, rg)
        joints = joints + transl[:, None]
        if verts is not None:
            verts = verts + transl[:, None]
        left = torch.as_tensor(is_left, device=joints.device).to(torch.bool)
        if left.dim() == 0:
            left = left.expand(b)
        if left.any():
            sign = torch.ones(b, 1, 3, dtype=joints.dtype, device=joints.device)
            sign[left, :, 0] = -1.0
            joints = joints * sign
            if verts is not None:
                verts = verts * sign
        return HandModelOutput(joints=joints, vertices=verts)

    def _lbs(
        self, shape: torch.Tensor, pose: torch.Tensor, loc: torch.Tensor, rg: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Run MANO linear blend skinning (Romero et al. 2017, Eqs. 2-7).

        Returns joints and vertices relative to the wrist.
        """
        b = shape.shape[0]
        v_shaped = self.v_template + torch.einsum("vck,bk->bvc", self.shapedirs, shape)
        j16 = torch.einsum("jv,bvc->bjc", self.J_regressor, v_shaped)
        eye = torch.eye(3, dtype=loc.dtype, device=loc.device)
        feat = (loc - eye).reshape(b, 135)
        v_posed = v_shaped + (feat @ self.posedirs).reshape(b, -1, 3)
        rest21 = self.rest_joints(shape)
        rest21[:, list(NATIVE_TO_OP)] = j16[:, 1:]
        rest21[:, 0] = j16[:, 0]
        joints, w16 = forward_kinematics(rest21, loc, rg)
        # joint positions in native order (relative to the wrist)
        p16 = torch.cat([joints[:, :1], joints[:, list(NATIVE_TO_OP)]], 1)
        # vertex = sum_j w_j (W_j (v - J_j) + p_j)
        t = torch.einsum("vj,bjcd->bvcd", self.lbs_weights, w16)
        off = p16 - torch.einsum("bjcd,bjd->bjc", w16, j16)
        verts = torch.einsum("bvcd,bvd->bvc", t, v_posed) + torch.einsum(
            "vj,bjc->bvc", self.lbs_weights, off
        )
        tips = verts[:, list(MANO_TIP_VERTICES)]
        joints = joints.clone()
        joints[:, [4, 8, 12, 16, 20]] = tips
        return joints, verts

    def faces_for(self, is_left: bool) -> torch.Tensor | None:
        """(F, 3) faces with the winding flipped for mirrored (left) hands; None without a mesh."""
        if self.faces is None:
            return None
        return self.faces[:, [0, 2, 1]] if is_left else self.faces


def default_hand_model() -> HandModel:
    """Return the open, licence-free model (:mod:`.open_model`): joints only, no vertices."""
    from .open_model import open_model_arrays

    a = open_model_arrays()
    return HandModel(
        a["joint_template"], a["joint_shapedirs"], a["rest_frames"], a["hands_mean"], name="open"
    )
