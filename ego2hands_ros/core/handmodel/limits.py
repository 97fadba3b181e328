# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Joint limits and the pose regulariser of the paper (Eq. beta_clipped and L_reg).

The 45 articulation values are 15 joints x 3 axis-angle components in MANO's native joint order
(index MCP/PIP/DIP, middle, pinky, ring, thumb CMC/MCP/IP) and in each joint's local axes
(x = twist along the bone, y = side/abduction, z = flexion for the four fingers; the thumb flexes
about y, see :mod:`.open_model`). Values are offsets from the model's ``hands_mean`` (MANO's
``flat_hand_mean=False`` convention, as in the authors' public fitter).

Figures (radians) are those of the authors' public code (AlextheEngineer/3DHandsForAll,
``params.py``, ``rot_min_list`` / ``rot_max_list``, ``pose_reg_list``), as summarised in
``../shared/notes/reference-facts.md``:

========================  ===================  ================  ====================
joint (MANO native id)    x (twist)            y (side)          z (flexion)
========================  ===================  ================  ====================
index MCP (1)             [-0.25, 0.25]        [-0.5, 0.5]       [-1.0, 1.5]
index PIP (2)             0                    0                 [-1.0, 1.5]
index DIP (3)             0                    0                 [-0.3, 1.5]
middle MCP (4)            [-0.25, 0.25]        [-0.5, 0.5]       [-1.0, 1.5]
middle PIP (5)            0                    0                 [-1.0, 1.5]
middle DIP (6)            0                    0                 [-0.2, 1.5]
pinky MCP (7)             [-0.25, 0.25]        [-0.5, 0.5]       [-1.25, 1.5]
pinky PIP (8)             [-1.0, 1.0]          0                 [-0.75, 1.5]
pinky DIP (9)             0                    0                 [-0.75, 1.5]
ring MCP (10)             [-0.25, 0.25]        [-0.5, 0.5]       [-1.0, 1.5]
ring PIP (11)             0                    0                 [-1.0, 1.5]
ring DIP (12)             0                    0                 [-0.5, 1.5]
thumb CMC (13)            -0.5 (fixed)         [-1.0, 0.5]       [-1.0, 1.5]
thumb MCP (14)            0                    [-1.0, 0.5]       0
thumb IP (15)             0                    [-1.5, 1.0]       -0.5 (fixed)
========================  ===================  ================  ====================

For the thumb, y is the flexion axis (negative = flexion) and z the palmar abduction axis.

Regulariser weights ``POSE_REG_WEIGHTS`` (the omega of Eq. L_reg, for which the paper gives no
values; these are the public code's ``pose_reg_list``): 1e4 on the twist axis of all three joints
of each finger and on the side axis of the 2nd and 3rd joints; 0 on the MCP side axis and on every
flexion axis. For the thumb (whose flexion is y) the weights are 1e4 on x and z, 0 on y. The mean
of Eq. L_reg is ``POSE_MEAN`` = (min + max) / 2 (the supervised fit, as the paper defines it); the
unsupervised fit of the paper uses a mean from its real-world pose distribution B, which is not
published as such: the public code's figures for it are in ``POSE_MEAN_REALWORLD`` (only the axes
with non-zero weight matter).
"""

from __future__ import annotations

import numpy as np
import torch

#: (lower, upper) per MANO native joint 1..15, per axis x, y, z.
_LIMITS: tuple[tuple[tuple[float, float], tuple[float, float], tuple[float, float]], ...] = (
    ((-0.25, 0.25), (-0.5, 0.5), (-1.0, 1.5)),  # 1 index MCP
    ((0.0, 0.0), (0.0, 0.0), (-1.0, 1.5)),  # 2 index PIP
    ((0.0, 0.0), (0.0, 0.0), (-0.3, 1.5)),  # 3 index DIP
    ((-0.25, 0.25), (-0.5, 0.5), (-1.0, 1.5)),  # 4 middle MCP
    ((0.0, 0.0), (0.0, 0.0), (-1.0, 1.5)),  # 5 middle PIP
    ((0.0, 0.0), (0.0, 0.0), (-0.2, 1.5)),  # 6 middle DIP
    ((-0.25, 0.25), (-0.5, 0.5), (-1.25, 1.5)),  # 7 pinky MCP
    ((-1.0, 1.0), (0.0, 0.0), (-0.75, 1.5)),  # 8 pinky PIP
    ((0.0, 0.0), (0.0, 0.0), (-0.75, 1.5)),  # 9 pinky DIP
    ((-0.25, 0.25), (-0.5, 0.5), (-1.0, 1.5)),  # 10 ring MCP
    ((0.0, 0.0), (0.0, 0.0), (-1.0, 1.5)),  # 11 ring PIP
    ((0.0, 0.0), (0.0, 0.0), (-0.5, 1.5)),  # 12 ring DIP
    ((-0.5, -0.5), (-1.0, 0.5), (-1.0, 1.5)),  # 13 thumb CMC
    ((0.0, 0.0), (-1.0, 0.5), (0.0, 0.0)),  # 14 thumb MCP
    ((0.0, 0.0), (-1.5, 1.0), (-0.5, -0.5)),  # 15 thumb IP
)

JOINT_NAMES: tuple[str, ...] = (
    "index_mcp",
    "index_pip",
    "index_dip",
    "middle_mcp",
    "middle_pip",
    "middle_dip",
    "pinky_mcp",
    "pinky_pip",
    "pinky_dip",
    "ring_mcp",
    "ring_pip",
    "ring_dip",
    "thumb_cmc",
    "thumb_mcp",
    "thumb_ip",
)

_lower = np.array([[ax[0] for ax in j] for j in _LIMITS], dtype=np.float64).reshape(45)
_upper = np.array([[ax[1] for ax in j] for j in _LIMITS], dtype=np.float64).reshape(45)

#: (45,) lower / upper limits in radians (offsets from hands_mean), MANO native joint order.
POSE_LOWER: torch.Tensor = torch.tensor(_lower, dtype=torch.float32)
POSE_UPPER: torch.Tensor = torch.tensor(_upper, dtype=torch.float32)
POSE_LOWER_NP: np.ndarray = _lower
POSE_UPPER_NP: np.ndarray = _upper

#: (45,) bool: axes with a non-empty range (the ones a fitter may move).
FREE_AXES_NP: np.ndarray = _upper > _lower

#: (45,) the regulariser's mean pose of the paper's Eq. (beta_min + beta_max) / 2.
POSE_MEAN_NP: np.ndarray = 0.5 * (_lower + _upper)
POSE_MEAN: torch.Tensor = torch.tensor(POSE_MEAN_NP, dtype=torch.float32)

_W = 1.0e4
_finger_w = [_W, 0.0, 0.0, _W, _W, 0.0, _W, _W, 0.0]  # MCP, PIP, DIP x/y/z
_thumb_w = [_W, 0.0, _W, _W, 0.0, _W, _W, 0.0, _W]  # thumb: flexion is y
#: (45,) element-wise weights omega of Eq. L_reg.
POSE_REG_WEIGHTS_NP: np.ndarray = np.array(_finger_w * 4 + _thumb_w, dtype=np.float64)
POSE_REG_WEIGHTS: torch.Tensor = torch.tensor(POSE_REG_WEIGHTS_NP, dtype=torch.float32)

# The public code's mean pose (its ``pose_mean_list``), used as the unsupervised fit's mean.
_mean_rw = np.array(POSE_MEAN_NP)
_mean_rw[[0, 9, 18, 21, 27, 38]] = [0.01299, -0.01900, -0.02622, 0.08579, -0.02465, 0.26408]
POSE_MEAN_REALWORLD_NP: np.ndarray = _mean_rw
POSE_MEAN_REALWORLD: torch.Tensor = torch.tensor(_mean_rw, dtype=torch.float32)


def clamp_pose(pose: torch.Tensor) -> torch.Tensor:
    """Eq. beta_clipped: ``min(max(pose, POSE_LOWER), POSE_UPPER)``. pose: (..., 45) -> (..., 45).

    Gradients pass where the value is inside its range and stop outside (torch.clamp semantics).
    """
    lo = POSE_LOWER.to(pose.device, pose.dtype)
    hi = POSE_UPPER.to(pose.device, pose.dtype)
    return torch.minimum(torch.maximum(pose, lo), hi)


def clamp_pose_np(pose: np.ndarray) -> np.ndarray:
    """Clamp like :func:`clamp_pose`, in numpy; pose: (..., 45)."""
    return np.minimum(np.maximum(pose, POSE_LOWER_NP), POSE_UPPER_NP)


def pose_regularizer(
    pose: torch.Tensor,
    mean: torch.Tensor | None = None,
    weights: torch.Tensor | None = None,
    clamp: bool = True,
) -> torch.Tensor:
    """Eq. L_reg: ``sum(omega * (clamp(pose) - mean)^2)`` per hand.

    Parameters
    ----------
    pose
        (B, 45) articulation (offsets from hands_mean).
    mean
        (45,) mean pose; default :data:`POSE_MEAN` ((min + max) / 2).
    weights
        (45,) omega; default :data:`POSE_REG_WEIGHTS`.
    clamp
        clip the pose to the limits first (as the paper does).

    Returns
    -------
        (B,) regularisation loss.

    """
    p = clamp_pose(pose) if clamp else pose
    m = (POSE_MEAN if mean is None else mean).to(p.device, p.dtype)
    w = (POSE_REG_WEIGHTS if weights is None else weights).to(p.device, p.dtype)
    return ((p - m) ** 2 * w).sum(-1)
