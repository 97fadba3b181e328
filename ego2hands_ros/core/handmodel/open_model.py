# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""The open, licence-free default hand model: MANO's kinematic tree with anatomical bone lengths.

Frame ("hand frame", the frame of MANO's parameters, right hand): origin at the wrist, fingers
point along -x, the palm faces -y, the thumb lies on the +z side. With a zero global orientation
the hand frame equals the camera frame. All figures are metres.

Rest pose (the flat hand, pose = 0 after the hands_mean offset):

* Phalanx lengths (joint centre to joint centre; the last segment runs to the skin at the fingertip
  and is therefore a few millimetres longer than the distal phalanx bone) follow the adult means of
  Buryanov & Kotiuk, "Proportions of Hand Segments", Int. J. Morphol. 28(3):755-758, 2010 (rounded,
  mm): index 40/23/20, middle 45/27/21, ring 42/26/21, little 33/18/19, thumb 44
  (metacarpal)/31/27.
* Wrist -> MCP distances (metacarpal length plus the carpal row) are set so that the key bone
  wrist -> middle MCP is 9.0 cm, close to the adult mean middle metacarpal (about 6.5-6.8 cm,
  Buryanov & Kotiuk 2010) plus the capitate (about 2.3 cm, Gray's Anatomy 41st ed., ch. 49); the
  public ManoFit code rescales MANO to 10 cm, which the shape parameter beta_0 can reproduce
  (+2.2).
* MCP spread and the transverse palmar arch (the ring/little MCPs lie a few mm towards the palm),
  finger splay (index +6 deg, ring -6 deg, little -13 deg about the palm normal) and the thumb's
  rest direction (about 45 deg from the index ray in the palm plane, 15-20 deg towards the palm)
  are the common figures for a relaxed flat hand (e.g. Kapandji, *The Physiology of the Joints*,
  vol. 1).

Local joint axes follow MANO's convention as the public joint limits assume: for the four
fingers x = twist (along the bone, pointing back towards the wrist), y = side (abduction, positive
towards the thumb), z = flexion (positive flexes towards the palm). For the thumb, x = twist along
the bone, y = flexion (negative flexes across the palm, as the limits [-1.5, 1.0] of the IP joint
imply) and z = palmar abduction (positive moves the thumb away from the palm plane towards the
palm side).

``hands_mean`` cancels the two fixed thumb values of the public limits (CMC twist -0.5, IP z -0.5),
so a pose clipped to the limits has the thumb in its rest geometry at those axes.

Shape (10, MANO's shape vector length) acts linearly on the joint positions, 5 % per unit: 0 global
scale, 1 palm width (MCP/CMC lateral offsets), 2 length of the four fingers, 3-7 length of thumb,
index, middle, ring, little finger, 8 palm length (wrist -> MCP distances), 9 thumb base offset
(CMC position). The MANO fitting in the paper keeps shape at 0.
"""

from __future__ import annotations

import numpy as np

from ..joints import FINGERS

MM = 1e-3

# Base joint (MCP, or CMC for the thumb) positions relative to the wrist, hand frame, mm.
_BASES_MM = {
    0: (-22.0, -12.0, 24.0),  # thumb CMC
    1: (-84.0, -3.0, 23.0),  # index MCP
    2: (-90.0, 0.0, 0.0),  # middle MCP (key bone 90 mm)
    3: (-84.0, -3.0, -19.0),  # ring MCP
    4: (-76.0, -7.0, -36.0),  # little MCP
}
_SEGMENTS_MM = {
    0: (44.0, 31.0, 27.0),
    1: (40.0, 23.0, 20.0),
    2: (45.0, 27.0, 21.0),
    3: (42.0, 26.0, 21.0),
    4: (33.0, 18.0, 19.0),
}
_SPLAY_DEG = {1: 6.0, 2: 0.0, 3: -6.0, 4: -13.0}
# Thumb segment directions (CMC->MCP, MCP->IP, IP->tip), hand frame, before normalisation.
_THUMB_DIRS = ((-0.62, -0.30, 0.72), (-0.72, -0.27, 0.64), (-0.80, -0.24, 0.55))
# Direction in which thumb flexion moves the bones (towards the palm and the little finger).
_THUMB_FLEX_MOTION = (0.0, -0.45, -1.0)

SHAPE_STEP = 0.05


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def _finger_dir(f: int) -> np.ndarray:
    a = np.radians(_SPLAY_DEG[f])
    return np.array([-np.cos(a), 0.0, np.sin(a)])


def rest_joints() -> np.ndarray:
    """(21, 3) rest (flat) joint positions in the project's 21 order, metres, hand frame."""
    j = np.zeros((21, 3))
    for f, chain in enumerate(FINGERS):
        base = np.array(_BASES_MM[f]) * MM
        j[chain[0]] = base
        pos = base
        for s, length in enumerate(_SEGMENTS_MM[f]):
            d = _unit(_THUMB_DIRS[s]) if f == 0 else _finger_dir(f)
            pos = pos + d * length * MM
            j[chain[s + 1]] = pos
    return j


def rest_frames(joints: np.ndarray) -> np.ndarray:
    """Return (21, 3, 3) rest frames (columns = local x, y, z in the hand frame).

    Non-articulated joints get the identity.

    Fingers: x = -bone, z = bone x palm-ward motion (so +z flexes), y = z x x.
    Thumb: x = -bone, y = m x bone with m the flexion motion (so -y flexes), z = x x y.
    """
    frames = np.tile(np.eye(3), (21, 1, 1))
    palm_motion = np.array([0.0, -1.0, 0.0])
    for f, chain in enumerate(FINGERS):
        for s in range(3):
            k, child = chain[s], chain[s + 1]
            d = _unit(joints[child] - joints[k])
            if f == 0:
                m = np.asarray(_THUMB_FLEX_MOTION, dtype=np.float64)
                m = _unit(m - d * (m @ d))
                x = -d
                y = _unit(np.cross(m, d))
                z = np.cross(x, y)
            else:
                m = _unit(palm_motion - d * (palm_motion @ d))
                z = _unit(np.cross(d, m))
                x = -d
                y = np.cross(z, x)
            frames[k] = np.stack([x, y, z], axis=1)
    return frames


def shape_dirs(joints: np.ndarray) -> np.ndarray:
    """(21, 3, 10) linear shape directions (metres per unit of shape), see the module docstring."""
    d = np.zeros((21, 3, 10))
    d[:, :, 0] = joints * SHAPE_STEP
    for f, chain in enumerate(FINGERS):
        base = joints[chain[0]]
        lateral = np.array([0.0, 0.0, base[2]])
        along = np.array([base[0], base[1], 0.0])
        for k in chain:
            d[k, :, 1] += lateral * SHAPE_STEP
            d[k, :, 8] += along * SHAPE_STEP
            if f == 0:
                d[k, :, 9] += base * SHAPE_STEP
        for k in chain[1:]:
            rel = joints[k] - base
            if f > 0:
                d[k, :, 2] += rel * SHAPE_STEP
            d[k, :, 3 + f] += rel * SHAPE_STEP
    return d


def hands_mean() -> np.ndarray:
    """(45,) offset added to the pose parameters (cancels the fixed thumb values of the limits)."""
    m = np.zeros(45)
    m[12 * 3 + 0] = 0.5  # thumb CMC twist, fixed at -0.5 by the limits
    m[14 * 3 + 2] = 0.5  # thumb IP z, fixed at -0.5 by the limits
    return m


def open_model_arrays() -> dict[str, np.ndarray]:
    """Return all arrays of the open model.

    joint_template (21,3), joint_shapedirs (21,3,10), rest_frames (21,3,3), hands_mean (45,).
    """
    j = rest_joints()
    return {
        "joint_template": j,
        "joint_shapedirs": shape_dirs(j),
        "rest_frames": rest_frames(j),
        "hands_mean": hands_mean(),
    }
