# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""MANO3DHands pose sampler: realistic articulations and global poses for two viewpoints.

The paper draws articulations and ego wrist poses from LeapMotion captures that are not published.
This sampler replaces them with a documented prior (see docs/canonical3d.md):

Articulation (45 MANO axis-angle values, offsets from ``hands_mean``, MANO native joint order):

* A **mixture of grasp and gesture archetypes** (:data:`ARCHETYPES`: open, spread, relaxed, fist,
  point, pinch, OK, cylinder and sphere grasps, V, thumbs-up, horns, three, call, claw, tabletop,
  key pinch, tripod) plus a "free" component with independent uniform finger curls for coverage.
  Each archetype gives per-finger **synergy parameters**: curl ``c`` (0 straight, 1 fully flexed),
  hook ``h`` (moves flexion from the MCP to the PIP/DIP joints: claw > 0, tabletop < 0), a
  hand-wide spread, and four thumb parameters (CMC flexion, palmar abduction, MCP and IP flexion,
  0..1).
* **Inter-joint coupling**: MCP flexion = 1.45 (c - h/2), PIP flexion = 1.5 (c + h/2); DIP = 2/3
  PIP (the tendon coupling of the distal joints, e.g. Rijpkema & Girard 1991; Kamper et al. 2003);
  abduction shrinks as the MCP flexes (collateral ligaments tighten in flexion) and is distributed
  as index +, ring -, little -- about the middle finger; neighbouring fingers' curls are correlated
  (a shared hand curl noise plus a per-finger one, the enslaving effect of the flexor tendons).
* **Anatomical ranges** (reference-facts.md, degrees): MCP flexion <= 90, hyperextension <= 30
  (-0.5 rad here), PIP flexion 100-120 (hyperextension <= ~6), DIP 80-90 (hyperextension <= ~10),
  abduction about 20-25 per side; thumb MCP flexion 50-55, IP 80 / hyperextension 15-20. Then the
  public code's joint limits are enforced with
  :func:`~ego2hands_ros.core.handmodel.limits.clamp_pose`.
* **Self-intersection rejection**: every phalanx is a capsule (radius 7-10 mm by finger, scaled
  with the hand); a pose is rejected and redrawn when two segments of different fingers come closer
  than ``penetration`` (0.7) times the sum of their radii (contact is allowed, interpenetration is
  not).

Global pose (camera optical frame: x right, y down, z forward):

* **ego** (head-mounted camera): finger direction mostly forward and up with the right hand
  pointing a little to the left (azimuth N(-20, 35) deg, elevation N(+15, 30) deg), palm mostly
  down / facing away and somewhat medial (roll N(+25, 45) deg about the finger direction, 0 = palm
  down), with 20 % of hands rolled uniformly (palms shown to the camera, turned hands); the middle
  MCP at a depth of 20-60 cm in the lower / central field of view (x/z N(+0.12, 0.18), y/z N(+0.20,
  0.15)). Left hands are the mirror images (x -> -x) of right-hand draws (the hand model mirrors a
  left hand's output, translation included).
* **third**: orientation uniform over SO(3), depth 30-100 cm, anywhere in a +-0.35 x/z, y/z field.

Shape: N(0, 1) per component, clipped to +-2. ``is_left``: fair coin. Everything is driven by one
``numpy.random.Generator`` (or an int seed), so a seed reproduces the sample exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from functools import lru_cache

import numpy as np
import torch

from ..errors import InputError
from ..joints import FINGERS

VIEWS = ("ego", "third")

# ------------------------------------------------------------------------------------------
# archetypes
#: name -> (curls index/middle/ring/pinky, hook, spread, thumb (cmc_flex, abduction, mcp_flex,
# ip_flex))
ARCHETYPES: dict[
    str, tuple[tuple[float, float, float, float], float, float, tuple[float, float, float, float]]
] = {
    "open": ((0.0, 0.0, 0.0, 0.0), 0.0, 0.3, (0.1, 0.2, 0.1, 0.1)),
    "spread": ((-0.1, -0.1, -0.1, -0.1), 0.0, 1.0, (0.0, 0.0, 0.0, 0.0)),
    "relaxed": ((0.25, 0.3, 0.35, 0.4), 0.1, 0.3, (0.3, 0.4, 0.3, 0.3)),
    "fist": ((1.0, 1.0, 1.0, 1.0), 0.0, 0.0, (0.7, 0.5, 0.6, 0.5)),
    "point": ((0.0, 1.0, 1.0, 1.0), 0.0, 0.2, (0.6, 0.5, 0.5, 0.5)),
    "pinch": ((0.5, 0.35, 0.35, 0.4), 0.1, 0.2, (0.5, 0.8, 0.4, 0.3)),
    "ok": ((0.55, 0.05, 0.05, 0.05), 0.1, 0.5, (0.5, 0.8, 0.4, 0.3)),
    "cylinder": ((0.6, 0.6, 0.6, 0.6), 0.0, 0.0, (0.4, 0.9, 0.3, 0.3)),
    "sphere": ((0.4, 0.45, 0.45, 0.5), 0.0, 0.7, (0.3, 0.9, 0.2, 0.2)),
    "v_sign": ((0.0, 0.0, 1.0, 1.0), 0.0, 0.9, (0.6, 0.5, 0.5, 0.5)),
    "thumbs_up": ((1.0, 1.0, 1.0, 1.0), 0.0, 0.0, (0.0, 0.1, 0.0, 0.0)),
    "horns": ((0.0, 1.0, 1.0, 0.0), 0.0, 0.5, (0.6, 0.5, 0.5, 0.5)),
    "three": ((0.0, 0.0, 0.0, 1.0), 0.0, 0.5, (0.6, 0.5, 0.5, 0.5)),
    "call": ((1.0, 1.0, 1.0, 0.0), 0.0, 0.6, (0.0, 0.0, 0.0, 0.0)),
    "claw": ((0.5, 0.5, 0.5, 0.5), 0.8, 0.6, (0.3, 0.6, 0.4, 0.5)),
    "tabletop": ((0.45, 0.45, 0.45, 0.45), -0.8, 0.1, (0.1, 0.3, 0.1, 0.1)),
    "key_pinch": ((0.75, 0.8, 0.85, 0.9), 0.0, 0.0, (0.4, 0.2, 0.3, 0.3)),
    "tripod": ((0.5, 0.5, 0.7, 0.75), 0.1, 0.1, (0.5, 0.8, 0.3, 0.3)),
}
ARCHETYPE_NAMES: tuple[str, ...] = tuple(ARCHETYPES) + ("free",)
FREE = len(ARCHETYPES)  # index of the "free" component (independent uniform curls)


@dataclass(frozen=True)
class SamplerConfig:
    """Knobs of the prior (defaults documented in the module docstring)."""

    free_weight: float = 0.25  # probability of the "free" component; the archetypes share the rest
    curl_noise_hand: float = 0.10  # std of a curl offset shared by the four fingers
    curl_noise_finger: float = 0.10  # std of each finger's own curl offset
    hook_noise: float = 0.15
    spread_noise: float = 0.15
    thumb_noise: float = 0.15
    joint_noise: float = 0.06  # std (rad) of independent per-axis noise on the free axes
    penetration: float = 0.7  # reject when segment distance < penetration * (r1 + r2)
    shape_std: float = 1.0
    shape_clip: float = 2.0
    left_prob: float = 0.5
    # Restrict the mixture to these ARCHETYPE_NAMES (equal weights; "free" keeps free_weight);
    # None: all.
    archetypes: "tuple[str, ...] | None" = None


#: A mix of the open and gesture archetypes used for hand interaction (XR, pointing, pinch
# selection).
INTERACTION_ARCHETYPES: tuple[str, ...] = (
    "open",
    "spread",
    "relaxed",
    "point",
    "pinch",
    "ok",
    "v_sign",
    "three",
    "horns",
)

DEFAULT_SAMPLER = SamplerConfig()

# Capsule radii per finger (thumb..little), metres for the 9 cm key bone of the default model.
_RADII_M = np.array([0.0100, 0.0085, 0.0085, 0.0080, 0.0070])
_KEY_REF_M = 0.09

# Native joint index (0-based over the 15 articulated joints) of the MCP of each finger in
# anatomical order index, middle, ring, little (MANO's native order is index, middle, pinky, ring,
# thumb).
_FINGER_NATIVE = {0: 0, 1: 3, 2: 9, 3: 6}
_THUMB_NATIVE = 12
_SPREAD_SIDE = np.array(
    [0.30, 0.05, -0.20, -0.40]
)  # MCP side (rad per unit spread), + towards the thumb


@dataclass
class HandPoseSample:
    """n sampled hands. Arrays are float64 except ``is_left`` (bool) and ``archetype`` (int)."""

    pose: np.ndarray  # (n, 45) articulation, offsets from hands_mean, clipped to the limits
    shape: np.ndarray  # (n, 10)
    global_orient: np.ndarray  # (n, 3) axis-angle, camera frame
    transl: np.ndarray  # (n, 3) metres (the wrist position of the hand model)
    is_left: np.ndarray  # (n,) bool
    joints: np.ndarray  # (n, 21, 3) metres, camera frame, 21-point order
    archetype: np.ndarray  # (n,) index into ARCHETYPE_NAMES
    view: str = "ego"

    def __len__(self) -> int:
        return int(self.pose.shape[0])

    def take(self, idx: np.ndarray | slice) -> HandPoseSample:
        """Subset by index array / mask / slice."""
        kw = {f.name: getattr(self, f.name) for f in fields(self)}
        return HandPoseSample(
            **{k: (v[idx] if isinstance(v, np.ndarray) else v) for k, v in kw.items()}
        )


def _rng(rng: np.random.Generator | int | None) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    return np.random.default_rng(rng)


# ----------------------------------------------------------------------------------------
# articulation
def synergy_to_pose(
    curl: np.ndarray, hook: np.ndarray, spread: np.ndarray, thumb: np.ndarray
) -> np.ndarray:
    """Synergy parameters -> (n, 45) pose (before noise and clamping).

    Parameters
    ----------
    curl
        (n, 4) index, middle, ring, little curls.
    hook
        (n, 4) per-finger hook.
    spread
        (n,) hand spread.
    thumb
        (n, 4) thumb CMC flexion, palmar abduction, MCP flexion, IP flexion in 0..1.

    """
    n = curl.shape[0]
    pose = np.zeros((n, 15, 3))
    mcp = np.clip(1.45 * (curl - 0.5 * hook), -0.5, 1.45)
    pip = np.clip(1.5 * (curl + 0.5 * hook), -0.1, 1.5)
    dip = np.clip(pip * (2.0 / 3.0), -0.17, 1.2)
    side = spread[:, None] * _SPREAD_SIDE[None] * (1.0 - 0.7 * np.clip(curl, 0.0, 1.0))
    for f, j in _FINGER_NATIVE.items():  # j: native joint index of the finger's MCP
        pose[:, j, 2] = mcp[:, f]
        pose[:, j, 1] = side[:, f]
        pose[:, j + 1, 2] = pip[:, f]
        pose[:, j + 2, 2] = dip[:, f]
    t = np.clip(thumb, -0.2, 1.2)
    # thumb: y = flexion (negative flexes across the palm), z = palmar abduction (CMC only)
    pose[:, _THUMB_NATIVE, 1] = 0.3 - 1.1 * t[:, 0]
    pose[:, _THUMB_NATIVE, 2] = -0.4 + 1.4 * t[:, 1]
    pose[:, _THUMB_NATIVE + 1, 1] = 0.3 - 1.2 * t[:, 2]  # MCP: 50-55 deg of flexion at 1
    pose[:, _THUMB_NATIVE + 2, 1] = 0.3 - 1.7 * t[:, 3]  # IP: 15-20 deg hyperextension .. 80 deg
    return pose.reshape(n, 45)


def sample_articulation(
    n: int, rng: np.random.Generator, cfg: SamplerConfig = DEFAULT_SAMPLER
) -> tuple[np.ndarray, np.ndarray]:
    """Draw (n, 45) clipped poses and (n,) archetype ids.

    No intersection test; see :func:`sample_hand_poses`.
    """
    from ..handmodel.limits import clamp_pose_np, FREE_AXES_NP

    k = len(ARCHETYPES)
    probs = np.full(k + 1, (1.0 - cfg.free_weight) / k)
    probs[FREE] = cfg.free_weight
    if cfg.archetypes is not None:
        unknown = sorted(set(cfg.archetypes) - set(ARCHETYPE_NAMES))
        if unknown or not cfg.archetypes:
            raise InputError(
                f"unknown archetypes {unknown or '(none given)'}: choose from "
                f"{', '.join(ARCHETYPE_NAMES)}"
            )
        chosen = [ARCHETYPE_NAMES.index(a) for a in cfg.archetypes if a != "free"]
        probs = np.zeros(k + 1)
        free_w = cfg.free_weight if "free" in cfg.archetypes else 0.0
        if chosen:
            probs[chosen] = (1.0 - free_w) / len(chosen)
        probs[FREE] = free_w if chosen else 1.0
    arch = rng.choice(k + 1, size=n, p=probs)
    table = list(ARCHETYPES.values())
    curl = np.zeros((n, 4))
    hook = np.zeros((n, 4))
    spread = np.zeros(n)
    thumb = np.zeros((n, 4))
    for a in range(k):
        m = arch == a
        c, h, s, t = table[a]
        curl[m], hook[m], spread[m], thumb[m] = c, h, s, t
    free = arch == FREE
    nf = int(free.sum())
    curl[free] = rng.uniform(-0.15, 1.05, (nf, 4))
    hook[free] = rng.uniform(-0.5, 0.5, (nf, 4))
    spread[free] = rng.uniform(-0.1, 1.0, nf)
    thumb[free] = rng.uniform(0.0, 1.0, (nf, 4))
    curl = (
        curl
        + rng.normal(0, cfg.curl_noise_hand, (n, 1))
        + rng.normal(0, cfg.curl_noise_finger, (n, 4))
    )
    hook = hook + rng.normal(0, cfg.hook_noise, (n, 4))
    spread = spread + rng.normal(0, cfg.spread_noise, n)
    thumb = thumb + rng.normal(0, cfg.thumb_noise, (n, 4))
    pose = synergy_to_pose(curl, hook, spread, thumb)
    pose = pose + rng.normal(0, cfg.joint_noise, pose.shape) * FREE_AXES_NP
    return clamp_pose_np(pose), arch


# -------------------------------------------------------------------------------------
# intersections
_SEGMENTS = [(ch[s], ch[s + 1], f) for f, ch in enumerate(FINGERS) for s in range(3)]
_PAIRS = np.array(
    [(a, b) for a in range(15) for b in range(a + 1, 15) if _SEGMENTS[a][2] != _SEGMENTS[b][2]]
)


def segment_distances(
    p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray
) -> np.ndarray:
    """Return the closest distance between segments p0-p1 and q0-q1, (..., 3) -> (...,).

    Clamped parametric solution.
    """
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a = np.einsum("...i,...i", d1, d1)
    e = np.einsum("...i,...i", d2, d2)
    f = np.einsum("...i,...i", d2, r)
    c = np.einsum("...i,...i", d1, r)
    b = np.einsum("...i,...i", d1, d2)
    den = a * e - b * b
    s = np.where(den > 1e-12, np.clip((b * f - c * e) / np.maximum(den, 1e-12), 0, 1), 0.0)
    t = (b * s + f) / np.maximum(e, 1e-12)
    # re-clamp t and recompute s where t left [0, 1]
    t_c = np.clip(t, 0, 1)
    s = np.where(t != t_c, np.clip((b * t_c - c) / np.maximum(a, 1e-12), 0, 1), s)
    cp = p0 + d1 * s[..., None]
    cq = q0 + d2 * t_c[..., None]
    return np.linalg.norm(cp - cq, axis=-1)


def self_intersecting(
    joints: np.ndarray, penetration: float = DEFAULT_SAMPLER.penetration
) -> np.ndarray:
    """Map (n, 21, 3) joints to (n,) bool: phalanx capsules of two fingers interpenetrate."""
    j = np.asarray(joints, float)
    key = np.linalg.norm(j[:, 9] - j[:, 0], axis=-1)  # radii scale with the hand
    seg = np.array([(s[0], s[1]) for s in _SEGMENTS])
    a, b = _PAIRS[:, 0], _PAIRS[:, 1]
    d = segment_distances(
        j[:, seg[a, 0]], j[:, seg[a, 1]], j[:, seg[b, 0]], j[:, seg[b, 1]]
    )  # (n, P)
    fa = np.array([_SEGMENTS[i][2] for i in a])
    fb = np.array([_SEGMENTS[i][2] for i in b])
    limit = penetration * (_RADII_M[fa] + _RADII_M[fb])[None] * (key / _KEY_REF_M)[:, None]
    return np.any(d < limit, axis=1)


# ---------------------------------------------------------------------------------------- global
# pose
def _rot_from_frames(d: np.ndarray, n: np.ndarray) -> np.ndarray:
    """(m, 3) finger direction and palm normal -> (m, 3, 3) rotation with columns d, n', d x n'."""
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    n = n - d * np.einsum("mi,mi->m", n, d)[:, None]
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    return np.stack([d, n, np.cross(d, n)], axis=-1)


@lru_cache(maxsize=2)
def _rest_frame(is_left: bool) -> np.ndarray:
    """Return (3, 3) the model's (finger direction, palm normal, d x n) frame at zero pose."""
    from ..handmodel import default_hand_model

    model = default_hand_model()
    z = torch.zeros
    with torch.no_grad():
        j0 = (
            model(z(1, 10), z(1, 45), z(1, 3), z(1, 3), is_left=is_left).joints[0].double().numpy()
        )
        flex = z(1, 45)
        flex[0, 3 * 3 + 2] = 1.0  # middle MCP flexion: the tip moves towards the palm
        flex[0, 3 * 4 + 2] = 1.0
        j1 = model(z(1, 10), flex, z(1, 3), z(1, 3), is_left=is_left).joints[0].double().numpy()
    d = j0[9] - j0[0]
    n = np.cross(j0[5] - j0[0], j0[17] - j0[0])
    if np.dot(j1[12] - j0[12], n) < 0:
        n = -n
    return _rot_from_frames(d[None], n[None])[0]


def _matrix_to_axis_angle(r: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(r).as_rotvec()


def _ego_frames(m: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Right-hand finger directions and palm normals (camera frame) of a head-mounted view."""
    wide = rng.random(m) < 0.15
    az = np.radians(rng.normal(-20.0, 35.0, m) * np.where(wide, 2.0, 1.0))
    el = np.radians(np.clip(rng.normal(15.0, 30.0, m) * np.where(wide, 1.6, 1.0), -80, 80))
    d = np.stack([np.sin(az) * np.cos(el), -np.sin(el), np.cos(az) * np.cos(el)], -1)
    down = np.array([0.0, 1.0, 0.0])
    n0 = down - d * (d @ down)[:, None]
    n0 /= np.linalg.norm(n0, axis=-1, keepdims=True)
    roll = np.radians(rng.normal(25.0, 45.0, m))
    anyroll = rng.random(m) < 0.2
    roll[anyroll] = rng.uniform(-np.pi, np.pi, int(anyroll.sum()))
    n = np.cos(roll)[:, None] * n0 + np.sin(roll)[:, None] * np.cross(d, n0)
    return d, n


def sample_global(n: int, view: str, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Draw right-hand global poses: (n, 3, 3) orientations and (n, 3) middle-MCP positions.

    The orientations map the hand-model frame to the camera. The hand model makes a left hand the
    mirror image (x -> -x) of the right hand with the same parameters, so using these for a left
    hand gives the mirrored (left-side) distribution.
    """
    if view == "ego":
        d, nrm = _ego_frames(n, rng)
        depth = rng.uniform(0.2, 0.6, n)
        xz = np.clip(rng.normal(0.12, 0.18, n), -0.5, 0.6)
        yz = np.clip(rng.normal(0.20, 0.15, n), -0.3, 0.5)
        rot = _rot_from_frames(d, nrm) @ _rest_frame(False).T
    elif view == "third":
        from scipy.spatial.transform import Rotation

        rot = Rotation.random(n, random_state=rng).as_matrix()
        depth = rng.uniform(0.3, 1.0, n)
        xz = rng.uniform(-0.35, 0.35, n)
        yz = rng.uniform(-0.35, 0.35, n)
    else:
        raise InputError(f"unknown view {view!r}: expected one of {VIEWS}")
    pos = np.stack([xz * depth, yz * depth, depth], -1)
    return rot, pos


# ---------------------------------------------------------------------------------------------
# public
def hand_joints(
    pose: np.ndarray,
    shape: np.ndarray,
    global_orient: np.ndarray,
    transl: np.ndarray,
    is_left: np.ndarray,
) -> np.ndarray:
    """Joints (n, 21, 3) metres of the default hand model for the given parameters (both sides)."""
    from ..handmodel import default_hand_model

    model = default_hand_model()
    out = np.zeros((pose.shape[0], 21, 3))
    t = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32)  # noqa: E731
    with torch.no_grad():
        for side in (False, True):
            m = np.asarray(is_left, bool) == side
            if m.any():
                out[m] = (
                    model(t(shape[m]), t(pose[m]), t(global_orient[m]), t(transl[m]), is_left=side)
                    .joints.double()
                    .numpy()
                )
    return out


def sample_hand_poses(
    n: int,
    view: str = "ego",
    rng: np.random.Generator | int | None = None,
    cfg: SamplerConfig = DEFAULT_SAMPLER,
    max_rounds: int = 20,
) -> HandPoseSample:
    """Draw ``n`` hands of ``view`` ('ego' or 'third'); seeded by ``rng`` (Generator or int).

    Self-intersecting articulations are redrawn (up to ``max_rounds`` rounds; what still intersects
    after that, which has not been seen in practice, is kept).
    """
    if view not in VIEWS:
        raise InputError(f"unknown view {view!r}: expected one of {VIEWS}")
    if n < 0:
        raise InputError(f"n must be >= 0, got {n}")
    g = _rng(rng)
    is_left = g.random(n) < cfg.left_prob
    shape = np.clip(g.normal(0, cfg.shape_std, (n, 10)), -cfg.shape_clip, cfg.shape_clip)
    pose, arch = sample_articulation(n, g, cfg)
    zeros = np.zeros((n, 3))
    local = hand_joints(pose, shape, zeros, zeros, is_left)
    for _ in range(max_rounds):
        bad = self_intersecting(local, cfg.penetration)
        if not bad.any():
            break
        nb = int(bad.sum())
        pose[bad], arch[bad] = sample_articulation(nb, g, cfg)
        local[bad] = hand_joints(pose[bad], shape[bad], zeros[:nb], zeros[:nb], is_left[bad])
    rot, pos = sample_global(n, view, g)
    orient = _matrix_to_axis_angle(rot)
    transl, joints = _place(pose, shape, orient, pos, is_left)
    return HandPoseSample(pose, shape, orient, transl, is_left, joints, arch.astype(int), view)


def _place(
    pose: np.ndarray,
    shape: np.ndarray,
    orient: np.ndarray,
    pos_right: np.ndarray,
    is_left: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Return the transl putting the right-hand middle MCP at ``pos_right``, and the joints.

    A left hand then lands at its mirror image; the joints are (n, 21, 3).
    """
    zeros = np.zeros_like(orient)
    right = hand_joints(pose, shape, orient, zeros, np.zeros(len(pose), bool))
    transl = pos_right - right[:, 9]
    return transl, hand_joints(pose, shape, orient, transl, is_left)


def interpolate_samples(a: HandPoseSample, b: HandPoseSample, t: float) -> HandPoseSample:
    """Blend two samples of equal length and sides (for smooth synthetic sequences).

    Articulation and translation linearly, orientation by slerp, shape and side from ``a``; joints
    recomputed.
    """
    from scipy.spatial.transform import Rotation, Slerp

    if len(a) != len(b) or np.any(a.is_left != b.is_left):
        raise InputError("interpolate_samples needs samples of the same length and the same sides")
    pose = (1 - t) * a.pose + t * b.pose
    mirror = np.where(a.is_left, -1.0, 1.0)[:, None] * np.array([1.0, 0.0, 0.0]) + np.array(
        [0.0, 1.0, 1.0]
    )
    pos_mid = ((1 - t) * a.joints[:, 9] + t * b.joints[:, 9]) * mirror  # right-hand geometry
    orient = np.zeros_like(a.global_orient)
    for i in range(len(a)):
        rots = Rotation.from_rotvec(np.stack([a.global_orient[i], b.global_orient[i]]))
        orient[i] = Slerp([0.0, 1.0], rots)([t]).as_rotvec()[0]
    transl, joints = _place(pose, a.shape, orient, pos_mid, a.is_left)
    return HandPoseSample(
        pose, a.shape.copy(), orient, transl, a.is_left.copy(), joints, a.archetype.copy(), a.view
    )
