# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Rendered synthetic two-hand sequences with per-frame ground truth (MANO3DHands images).

A sequence is a smooth motion of one left and one right hand: keyframes drawn from the MANO3DHands
pose sampler (:func:`~ego2hands_ros.core.synth.sampler.sample_hand_poses`, ego or third-person
view) every 0.7-1.5 s, placed so that each hand is 110-230 px tall and inside the image, and
interpolated in between (articulation linearly, global orientation by slerp, the middle-MCP path by
Catmull-Rom, all with a smooth-step easing). Every frame is rendered by :mod:`.render` over a
background of :mod:`.backgrounds` that pans slowly (a moving head), and carries the ground truth:
label mask from the z-buffer, boxes from the mask, 2D keypoints with visibility, camera-frame 3D
joints, canonical joints, the model parameters and the camera intrinsics.

Usage::

    from ego2hands_ros.core.synth.sequence import render_sequence
    for frame in render_sequence(60, width=640, height=480, seed=3, view="ego"):
        frame.image, frame.mask, frame.hands[0].keypoints_2d, frame.intrinsics
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Iterator

import numpy as np
import torch

from ..errors import InputError
from ..joints import FINGERS, KEY_BONE, MIDDLE_MCP
from ..types import CameraIntrinsics, HandSide
from .backgrounds import PROCEDURAL_KINDS, PhotoSource, random_background
from .render import (
    LABEL_OF_SIDE,
    MAT_SLEEVE,
    HandAppearance,
    HandSurfaceConfig,
    Light,
    RenderBuffers,
    hand_primitives,
    palm_frame,
    rasterize_mesh,
    raycast,
    shade,
)

if TYPE_CHECKING:
    from ..handmodel import HandModel

VIEWS = ("ego", "third")
KEY_CHUNK = 8  # keyframes drawn per random stream


@dataclass(frozen=True)
class SequenceConfig:
    """Defaults of :func:`render_sequence` (one place)."""

    hfov_deg: float = 60.0  # horizontal field of view of the estimated K (when none is given)
    fps: float = 30.0
    keyframe_s: tuple[float, float] = (0.7, 1.5)  # seconds between pose keyframes
    hand_px: tuple[float, float] = (100.0, 200.0)  # longer side of a hand's projected joint box
    margin_px: float = 6.0  # keep keyframe joint boxes this far inside the image
    min_hand_gap_m: float = (
        0.10  # middle MCPs of the two hands at least this far apart at keyframes
    )
    centre_pull: float = (
        0.7  # keyframe hand directions (x/z, y/z) scaled by this: fewer cut-off hands
    )
    backgrounds: tuple[str, ...] = PROCEDURAL_KINDS
    photo_prob: float = 0.5  # when photos are given
    background_pan_px: float = 30.0  # slow pan of the background over the sequence (0: static)
    blur_sigma: float = 0.6  # camera blur (also anti-aliases the hand outline)
    noise_std: float = 2.0  # sensor noise (grey levels)
    skin_texture: float = 0.025  # relative per-pixel brightness variation of the skin
    sleeve_levels: int = 0  # > 0: posterised sleeve shading (smaller compressed bags)
    occlusion: float = 0.0  # screen-space ambient occlusion strength (creases, contact shadows)
    wrap: float = 0.0  # wrapped diffuse lighting (light under the skin)
    sky: float = 0.0  # ambient brighter from above
    start_ns: int = 0
    archetypes: "tuple[str, ...] | None" = (
        None  # pose archetypes of the sampler (None: the full prior)
    )
    surface: HandSurfaceConfig = field(default_factory=HandSurfaceConfig)


DEFAULT_SEQUENCE = SequenceConfig()


@dataclass
class HandGT:
    """Ground truth of one hand in one frame (pixels: origin at the image's top-left corner)."""

    side: HandSide
    label: int  # value in the mask (1 left, 2 right)
    box: (
        np.ndarray
    )  # (4,) float [u_min, v_min, u_max, v_max] of the mask pixels; zeros when not visible
    area_px: int  # mask pixels
    keypoints_2d: np.ndarray  # (21, 2) float pixels (projection of joints_3d)
    visible: (
        np.ndarray
    )  # (21,) bool: in the image and not occluded (front surface belongs to the joint)
    joints_3d: np.ndarray  # (21, 3) metres, camera optical frame
    canonical: np.ndarray  # (21, 3) middle-MCP centred, key bone = 1, camera axes, unmirrored
    shape: np.ndarray  # (10,)
    pose: np.ndarray  # (45,)
    global_orient: np.ndarray  # (3,)
    transl: np.ndarray  # (3,) metres, as the hand model takes it


@dataclass
class SynthFrame:
    """One rendered frame."""

    index: int
    stamp_ns: int
    image: np.ndarray  # (H, W, 3) uint8 RGB
    mask: np.ndarray  # (H, W) uint8 labels 0 background / 1 left / 2 right
    depth: np.ndarray  # (H, W) float32 metres (inf: background)
    hands: list[HandGT]  # left first, then right
    intrinsics: CameraIntrinsics
    model: str  # "open" or "mano"


def canonical_joints(joints: np.ndarray) -> np.ndarray:
    """(..., 21, 3) -> middle-MCP centred joints divided by the key-bone length."""
    j = np.asarray(joints, dtype=np.float64)
    root = j[..., MIDDLE_MCP : MIDDLE_MCP + 1, :]
    key = np.linalg.norm(j[..., KEY_BONE[1], :] - j[..., KEY_BONE[0], :], axis=-1)[..., None, None]
    return (j - root) / np.maximum(key, 1e-9)


def _smoothstep(t: np.ndarray | float) -> np.ndarray | float:
    return t * t * (3.0 - 2.0 * t)


def _catmull_rom(p0, p1, p2, p3, t: float) -> np.ndarray:
    t2, t3 = t * t, t * t * t
    return 0.5 * (
        (2 * p1)
        + (-p0 + p2) * t
        + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t2
        + (-p0 + 3 * p1 - 3 * p2 + p3) * t3
    )


class _Poser:
    """Runs the hand model for (left, right) pairs and places the middle MCP at given points."""

    def __init__(self, model) -> None:
        self.model = model
        self.mirror = np.array(
            [[-1.0, 1.0, 1.0], [1.0, 1.0, 1.0]]
        )  # left, right: transl -> joints offset

    def __call__(
        self, shape: np.ndarray, pose: np.ndarray, orient: np.ndarray, mcp: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, "np.ndarray | None"]:
        """Place both hands: (2, ...) parameters, (2, 3) middle-MCP targets -> transl, joints.

        Vertices too.

        transl is (2, 3), joints (2, 21, 3).
        """
        t = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32)  # noqa: E731
        with torch.no_grad():
            out = self.model(
                t(shape),
                t(pose),
                t(orient),
                torch.zeros(2, 3),
                is_left=torch.tensor([True, False]),
            )
        j0 = out.joints.double().numpy()
        # model(transl) = model(0) + mirror * transl (a left hand mirrors its translation too).
        transl = (mcp - j0[:, MIDDLE_MCP]) * self.mirror
        off = transl * self.mirror
        verts = None if out.vertices is None else out.vertices.double().numpy() + off[:, None]
        return transl, j0 + off[:, None], verts


def _joint_box(K: CameraIntrinsics, joints: np.ndarray) -> np.ndarray:
    uv = K.project(joints)
    return np.array([uv[:, 0].min(), uv[:, 1].min(), uv[:, 0].max(), uv[:, 1].max()])


def _place(
    K: CameraIntrinsics,
    joints: np.ndarray,
    mcp: np.ndarray,
    rng: np.random.Generator,
    cfg: SequenceConfig,
) -> np.ndarray:
    """Return a new middle-MCP position: depth scaled for the target size, fit in the image."""
    rel = joints - mcp
    box = _joint_box(K, joints)
    size = max(box[2] - box[0], box[3] - box[1], 1.0)
    target = rng.uniform(*cfg.hand_px)
    z = float(np.clip(mcp[2] * size / target, 0.15, 2.0))
    p = np.array([mcp[0] / mcp[2] * cfg.centre_pull, mcp[1] / mcp[2] * cfg.centre_pull, 1.0]) * z
    for _ in range(3):
        b = _joint_box(K, rel + p)
        m = cfg.margin_px
        du = max(m - b[0], 0.0) - max(b[2] - (K.width - m), 0.0)
        dv = max(m - b[1], 0.0) - max(b[3] - (K.height - m), 0.0)
        if du == 0 and dv == 0:
            break
        p = p + np.array([du * p[2] / K.fx, dv * p[2] / K.fy, 0.0])
    return p


def _keyframes(
    n_key: int, view: str, rng: np.random.Generator, archetypes: tuple[str, ...] | None = None
):
    from .sampler import SamplerConfig, sample_hand_poses

    left = sample_hand_poses(
        n_key, view, rng, cfg=SamplerConfig(left_prob=1.0, archetypes=archetypes)
    )
    right = sample_hand_poses(
        n_key, view, rng, cfg=SamplerConfig(left_prob=0.0, archetypes=archetypes)
    )
    return left, right


def render_sequence(
    n_frames: int,
    width: int = 640,
    height: int = 480,
    K: CameraIntrinsics | None = None,
    seed: int = 0,
    view: str = "ego",
    model: HandModel | None = None,
    photos: PhotoSource | None = None,
    config: SequenceConfig = DEFAULT_SEQUENCE,
) -> Iterator[SynthFrame]:
    """Render ``n_frames`` of a smooth two-hand motion (a generator; frames are made on demand).

    Parameters
    ----------
    n_frames
        number of frames (>= 1).
    width, height
        image size in pixels (ignored when ``K`` is given: K's size is used).
    K
        camera intrinsics; default
        ``CameraIntrinsics.estimate(width, height, config.hfov_deg)``.
    seed
        everything (poses, placement, appearance, light, background, noise) follows from it.
    view
        "ego" (head-mounted camera) or "third" (any orientation).
    model
        a :class:`~ego2hands_ros.core.handmodel.HandModel`; default the open model. A MANO
        model (with vertices) is drawn as its mesh.
    photos
        optional background photos (procedural backgrounds otherwise).
    config
        the sequence settings (motion, placement, fps, start stamp).

    Yields
    ------
        :class:`SynthFrame`, stamps ``config.start_ns + round(i * 1e9 / fps)``.

    """
    from scipy.spatial.transform import Rotation, Slerp

    if int(n_frames) < 1:
        raise InputError(f"n_frames must be >= 1, got {n_frames}")
    if view not in VIEWS:
        raise InputError(f"unknown view {view!r}: expected 'ego' or 'third'")
    if config.fps <= 0:
        raise InputError(f"fps must be > 0, got {config.fps}")
    if K is None:
        if int(width) < 16 or int(height) < 16:
            raise InputError(f"image size must be at least 16x16, got {width}x{height}")
        K = CameraIntrinsics.estimate(int(width), int(height), config.hfov_deg)
    if model is None:
        from ..handmodel import default_hand_model

        model = default_hand_model()
    # Independent random streams, so that a longer sequence of the same seed starts like a shorter
    # one: keyframes come in chunks of KEY_CHUNK, each from its own stream; the look from another.
    rng = np.random.default_rng([int(seed), 0])
    poser = _Poser(model)
    duration = n_frames / config.fps
    lo, hi = config.keyframe_s
    n_key = int(np.ceil(duration / lo)) + 4
    n_chunks = -(-n_key // KEY_CHUNK)
    n_key = n_chunks * KEY_CHUNK
    gaps, lefts, rights, key_rngs = [], [], [], []
    for c in range(n_chunks):
        g = np.random.default_rng([int(seed), 1, c])
        gaps.append(g.uniform(lo, hi, KEY_CHUNK))
        lft, rgt = _keyframes(KEY_CHUNK, view, g, config.archetypes)
        lefts.append(lft)
        rights.append(rgt)
        key_rngs.extend([g] * KEY_CHUNK)
    gaps = np.concatenate(gaps)
    times = np.concatenate([[-gaps[0] * 0.5], gaps[1:]]).cumsum()
    shape = np.stack([lefts[0].shape[0], rights[0].shape[0]])
    pose = np.stack(
        [np.concatenate([x.pose for x in lefts]), np.concatenate([x.pose for x in rights])], 1
    )
    orient = np.stack(
        [
            np.concatenate([x.global_orient for x in lefts]),
            np.concatenate([x.global_orient for x in rights]),
        ],
        1,
    )
    mcp = np.stack(
        [
            np.concatenate([x.joints[:, MIDDLE_MCP] for x in lefts]),
            np.concatenate([x.joints[:, MIDDLE_MCP] for x in rights]),
        ],
        1,
    )
    for k in range(n_key):
        _, joints, _ = poser(shape, pose[k], orient[k], mcp[k])
        for h in range(2):
            mcp[k, h] = _place(
                K, joints[h] - joints[h, MIDDLE_MCP] + mcp[k, h], mcp[k, h], key_rngs[k], config
            )
        gap = mcp[k, 1] - mcp[k, 0]
        dist = float(np.linalg.norm(gap))
        if dist < config.min_hand_gap_m:  # push the hands apart sideways (right hand to the right)
            push = np.array([1.0, 0.0, 0.0]) * (config.min_hand_gap_m - dist) * 0.5
            mcp[k, 0] -= push
            mcp[k, 1] += push
    slerps = [
        [Slerp([0.0, 1.0], Rotation.from_rotvec(orient[k : k + 2, h])) for h in range(2)]
        for k in range(n_key - 1)
    ]

    tone = int(rng.integers(len(_tones())))
    apps = [HandAppearance.random(rng, tone) for _ in range(2)]
    light = Light.random(rng)
    pan = config.background_pan_px
    pad = int(np.ceil(pan)) + 1
    bg_big = random_background(
        rng, K.height + 2 * pad, K.width + 2 * pad, config.backgrounds, photos, config.photo_prob
    )
    pan_phase = rng.uniform(0, 2 * np.pi, 2)
    pan_speed = rng.uniform(0.2, 0.6, 2)
    noise_pad = 16
    noise_field = (
        (
            rng.standard_normal((K.height + noise_pad, K.width + noise_pad, 3), dtype=np.float32)
            * np.float32(config.noise_std)
        )
        if config.noise_std > 0
        else None
    )
    sides = (HandSide.LEFT, HandSide.RIGHT)
    # Ego: the arms come from shoulders below and slightly behind the camera.
    shoulders = (
        [np.array([-0.2, 0.35, -0.1]), np.array([0.2, 0.35, -0.1])]
        if view == "ego"
        else [None, None]
    )
    mesh = bool(getattr(model, "has_mesh", False))
    faces = (
        [model.faces_for(True).cpu().numpy(), model.faces_for(False).cpu().numpy()]
        if mesh
        else None
    )

    for i in range(int(n_frames)):
        t = i / config.fps
        k = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, n_key - 2))
        a = float(np.clip((t - times[k]) / (times[k + 1] - times[k]), 0.0, 1.0))
        e = float(_smoothstep(a))
        p_i = (1 - e) * pose[k] + e * pose[k + 1]
        o_i = np.stack([slerps[k][h]([e]).as_rotvec()[0] for h in range(2)])
        idx = [max(k - 1, 0), k, k + 1, min(k + 2, n_key - 1)]
        m_i = _catmull_rom(*(mcp[j] for j in idx), e)
        transl, joints, verts = poser(shape, p_i, o_i, m_i)

        buf = RenderBuffers.empty(K.height, K.width)
        palm_normals = []
        for h, side in enumerate(sides):
            prims = hand_primitives(
                joints[h], side, h, config.surface, apps[h].thickness, shoulders[h]
            )
            if mesh:
                prims = prims[-1:]  # the forearm only; the hand itself is the mesh
                rasterize_mesh(verts[h], faces[h], K, h, buf)
            raycast(prims, K, buf)
            palm_normals.append(palm_frame(joints[h], side)[2])
        ox = int(np.clip(round(pad + pan * np.sin(pan_phase[0] + pan_speed[0] * t)), 0, 2 * pad))
        oy = int(
            np.clip(round(pad + 0.5 * pan * np.sin(pan_phase[1] + pan_speed[1] * t)), 0, 2 * pad)
        )
        bg = bg_big[oy : oy + K.height, ox : ox + K.width]
        noise = 0.0
        if noise_field is not None:
            ny, nx = (int(v) for v in rng.integers(0, noise_pad, 2))
            noise = noise_field[ny : ny + K.height, nx : nx + K.width]
        image = shade(
            buf,
            bg,
            apps,
            palm_normals,
            light,
            rng,
            K,
            config.blur_sigma,
            noise,
            config.skin_texture,
            config.sleeve_levels,
            occlusion=config.occlusion,
            wrap=config.wrap,
            sky=config.sky,
        )
        mask = np.zeros((K.height, K.width), np.uint8)
        skin = (buf.hand >= 0) & (buf.material != MAT_SLEEVE)
        hands = []
        for h, side in enumerate(sides):
            label = LABEL_OF_SIDE[side]
            mh = skin & (buf.hand == h)
            mask[mh] = label
            hands.append(
                _hand_gt(
                    side,
                    label,
                    mh,
                    buf,
                    h,
                    K,
                    joints[h],
                    shape[h],
                    p_i[h],
                    o_i[h],
                    transl[h],
                    config.surface,
                    apps[h].thickness,
                )
            )
        yield SynthFrame(
            index=i,
            stamp_ns=int(config.start_ns + round(i * 1e9 / config.fps)),
            image=image,
            mask=mask,
            depth=buf.depth,
            hands=hands,
            intrinsics=K,
            model=str(model.name),
        )


def _tones():
    from .render import SKIN_TONES

    return SKIN_TONES


def joint_radii(surface: HandSurfaceConfig, thickness: float = 1.0) -> np.ndarray:
    """(21,) surface radius around each joint (metres) of the round-cone hand."""
    r = np.zeros(21)
    r[0] = surface.wrist_radius
    for f, chain in enumerate(FINGERS):
        for s, k in enumerate(chain):
            r[k] = surface.finger_radii[f][s]
    return r * thickness


def _hand_gt(
    side: HandSide,
    label: int,
    mh: np.ndarray,
    buf: RenderBuffers,
    h: int,
    K: CameraIntrinsics,
    joints: np.ndarray,
    shape,
    pose,
    orient,
    transl,
    surface: HandSurfaceConfig,
    thickness: float,
) -> HandGT:
    ys, xs = np.nonzero(mh)
    if xs.size:
        box = np.array([xs.min(), ys.min(), xs.max() + 1.0, ys.max() + 1.0])
    else:
        box = np.zeros(4)
    uv = K.project(joints)
    col = np.floor(uv[:, 0]).astype(int)
    row = np.floor(uv[:, 1]).astype(int)
    inside = (col >= 0) & (col < K.width) & (row >= 0) & (row < K.height) & (joints[:, 2] > 0)
    vis = np.zeros(21, bool)
    cc, rr = np.clip(col, 0, K.width - 1), np.clip(row, 0, K.height - 1)
    own = buf.hand[rr, cc] == h
    # The joint is seen when the front surface at its pixel is this hand's and not much nearer than
    # the joint's own skin (another finger of the same hand in front is nearer than that).
    front_ok = buf.depth[rr, cc] >= joints[:, 2] - joint_radii(surface, thickness) - 0.012
    vis = inside & own & front_ok & mh[rr, cc]
    return HandGT(
        side=side,
        label=label,
        box=box,
        area_px=int(xs.size),
        keypoints_2d=uv,
        visible=vis,
        joints_3d=joints.copy(),
        canonical=canonical_joints(joints),
        shape=np.asarray(shape, float),
        pose=np.asarray(pose, float),
        global_orient=np.asarray(orient, float),
        transl=np.asarray(transl, float),
    )
