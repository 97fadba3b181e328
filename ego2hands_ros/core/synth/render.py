# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""A small CPU ray caster for synthetic two-hand images (numpy + OpenCV, no ROS, no GPU).

The open hand model has joints but no mesh, so the hand surface is built around the skeleton from
*round cones* (the convex hull of two spheres: a tapered capsule) along the bones, a flattened set
of round cones for the palm (wrist to each MCP, the knuckle bar, the thenar eminence and the thumb
web) and a forearm whose first centimetres are skin and the rest a sleeve. When a MANO file gives
mesh vertices, :func:`rasterize_mesh` draws the triangle mesh into the same buffers instead.

Every primitive is intersected exactly with the perspective ray of each pixel in its screen
bounding box (a quadratic for the cone's side, one per end sphere), and a z-buffer keeps the
nearest surface, so hands occlude each other and themselves correctly and the label mask comes
straight from the z-buffer.

Ray and cone algebra (derived here; ray ``P(Z) = o + Z d`` with ``d = ((u-cx)/fx, (v-cy)/fy, 1)``
so that ``Z`` is the camera-frame depth for ``o = 0``): for a round cone from ``A`` (radius ``ra``)
to ``B`` (radius ``rb``), axis ``u = (B-A)/L`` and ``k = (ra-rb)/L``, a point with axial coordinate
``x`` and distance ``rho`` from the axis lies on the side surface when
``k x + sqrt(1-k^2) rho = ra`` and ``k ra <= x <= L + k rb`` (the tangent line of both end circles
in the axial half plane); squaring gives ``(1-k^2)(|q|^2 - x^2) = (ra - k x)^2`` with
``q = P - A``, a quadratic in ``Z``. The side's normal is ``k u + sqrt(1-k^2) rho_hat``. Flattened
primitives (the palm) are solved in a space stretched along the palm normal by ``s``
(``P' = O + S (P - O)``, ``S = I + (s-1) n n^T``), where the ray stays a ray; normals map back with
``S`` (symmetric) and are renormalised.

Shading: Lambertian + ambient + Blinn-Phong specular under one directional light, a palm-side tint,
finger nails, small-scale skin noise, a slight camera blur and sensor noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import InputError
from ..joints import FINGERS
from ..types import CameraIntrinsics, HandSide

# Material ids in the material buffer.
MAT_NONE = 0
MAT_SKIN = 1
MAT_NAIL = 2
MAT_SLEEVE = 3

#: Label values of the mask (as in ego2hands_msgs/HandSegmentation): 0 background, 1 left, 2 right.
LABEL_OF_SIDE = {HandSide.LEFT: 1, HandSide.RIGHT: 2}

# Realistic skin base colours (sRGB), light to dark, from which a hand's tone is drawn and
# jittered.
SKIN_TONES = np.array(
    [
        (241, 204, 182),
        (232, 190, 165),
        (226, 176, 146),
        (214, 160, 126),
        (199, 142, 108),
        (178, 120, 88),
        (150, 98, 70),
        (118, 78, 56),
        (92, 60, 44),
    ],
    dtype=np.float64,
)


@dataclass(frozen=True)
class HandSurfaceConfig:
    """Radii (metres) of the surface built around the open model's skeleton.

    Finger radii are per joint of each chain (base, 2nd, 3rd, tip) thumb..pinky, about half the
    finger widths of an adult hand (index proximal phalanx about 19 mm wide).
    """

    finger_radii: tuple[tuple[float, float, float, float], ...] = (
        (0.0150, 0.0110, 0.0096, 0.0086),  # thumb CMC (thenar), MCP, IP, tip
        (0.0098, 0.0088, 0.0078, 0.0069),  # index
        (0.0101, 0.0091, 0.0080, 0.0071),  # middle
        (0.0095, 0.0085, 0.0075, 0.0067),  # ring
        (0.0085, 0.0075, 0.0067, 0.0060),  # pinky
    )
    # Scale of the palm primitives' space along the palm normal (> 1 thinner, < 1 thicker palm).
    # 0.9 gives a palm about 24 mm thick at the knuckles and 78 mm broad (adult hands: 25-30 mm,
    # 75-90 mm); the earlier 1.75 (17 mm, small knuckle balls sticking out) halved MediaPipe's
    # detections of third-person and dorsal views (docs/synth.md).
    palm_flatten: float = 0.9
    wrist_radius: float = 0.0170
    wrist_half_width: float = (
        0.0090  # lateral offset of the wrist-side ends of the palm's outer cones
    )
    forearm_radius: float = 0.0235
    forearm_skin: float = 0.030  # metres of bare skin on the forearm before the sleeve
    forearm_length: float = 0.32
    sleeve_radius: float = 0.033


@dataclass
class Primitive:
    """One round cone: endpoints (3,), radii, optional flattening (centre, normal, stretch)."""

    a: np.ndarray
    b: np.ndarray
    ra: float
    rb: float
    hand: int  # index of the hand in the frame, or -1
    material: int = MAT_SKIN
    flat_centre: "np.ndarray | None" = None
    flat_normal: "np.ndarray | None" = None
    flat_stretch: float = 1.0
    # A sleeve starts at this axial distance from ``a`` (metres); before it the primitive is skin.
    sleeve_from: float = np.inf
    nail_dir: "np.ndarray | None" = (
        None  # dorsal direction of a distal phalanx (nails drawn there)
    )


@dataclass
class RenderBuffers:
    """Per-pixel results of ray casting, (H, W) each unless noted."""

    depth: np.ndarray  # float32 metres, inf where nothing was hit
    hand: np.ndarray  # int16 hand index, -1 background
    material: np.ndarray  # uint8 MAT_*
    normal: np.ndarray  # (H, W, 3) float32 unit camera-frame normals (towards the camera: n_z < 0)

    @classmethod
    def empty(cls, height: int, width: int) -> RenderBuffers:
        return cls(
            depth=np.full((height, width), np.inf, np.float32),
            hand=np.full((height, width), -1, np.int16),
            material=np.zeros((height, width), np.uint8),
            normal=np.zeros((height, width, 3), np.float32),
        )


@dataclass
class HandAppearance:
    """How one hand looks: skin colour (sRGB 0-255), palm tint, nail colour, surface scale."""

    skin: np.ndarray  # (3,)
    palm: np.ndarray  # (3,) colour of the palm side
    nail: np.ndarray  # (3,)
    sleeve: np.ndarray  # (3,)
    thickness: float = 1.0  # radius multiplier

    @classmethod
    def random(cls, rng: np.random.Generator, tone: int | None = None) -> HandAppearance:
        i = int(rng.integers(len(SKIN_TONES))) if tone is None else int(tone) % len(SKIN_TONES)
        skin = SKIN_TONES[i] * rng.uniform(0.93, 1.05, 3)
        # Palms are lighter and pinker than the back of the hand, more so for darker skin.
        palm = skin + (np.array([236.0, 178.0, 160.0]) - skin) * rng.uniform(0.25, 0.5)
        nail = skin + (np.array([245.0, 205.0, 200.0]) - skin) * 0.55
        hsv = np.array(
            [[[rng.uniform(0, 180), rng.uniform(40, 220), rng.uniform(40, 220)]]], np.uint8
        )
        sleeve = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0, 0].astype(np.float64)
        return cls(
            skin=np.clip(skin, 0, 255),
            palm=np.clip(palm, 0, 255),
            nail=nail,
            sleeve=sleeve,
            thickness=float(rng.uniform(0.95, 1.1)),
        )


@dataclass(frozen=True)
class Light:
    """Directional light (unit vector surface -> light, camera frame) and its terms."""

    direction: tuple[float, float, float] = (0.3, -0.6, -0.75)
    ambient: float = 0.42
    diffuse: float = 0.68
    specular: float = 0.12
    shininess: float = 18.0

    @classmethod
    def random(cls, rng: np.random.Generator) -> Light:
        d = np.array([rng.uniform(-0.7, 0.7), rng.uniform(-0.9, 0.1), -rng.uniform(0.5, 1.0)])
        d /= np.linalg.norm(d)
        return cls(
            direction=tuple(d),
            ambient=float(rng.uniform(0.35, 0.5)),
            diffuse=float(rng.uniform(0.55, 0.75)),
            specular=float(rng.uniform(0.05, 0.18)),
            shininess=float(rng.uniform(10, 30)),
        )


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v)
    return v / n if n > 1e-12 else v


def palm_frame(joints: np.ndarray, side: HandSide) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return unit axes of the palm from (21, 3) joints.

    Along wrist->middle MCP, lateral pinky->index, and the palm normal.

    The palm normal points out of the palm (the palmar side) for both sides.
    """
    along = _unit(joints[9] - joints[0])
    lateral = joints[5] - joints[17]
    lateral = _unit(lateral - along * (lateral @ along))
    normal = np.cross(lateral, along)
    # Right hand (open model): fingers -x, thumb +z, palm faces -y: cross(z, -x) = -y. Mirrored for
    # left.
    if side == HandSide.LEFT:
        normal = -normal
    return along, lateral, normal


def forearm_direction(
    joints: np.ndarray,
    side: HandSide,
    shoulder: np.ndarray | None = None,
    max_bend_deg: float = 55.0,
) -> np.ndarray:
    """Return the unit direction wrist -> elbow.

    The back-extension of the palm, bent at the wrist towards the ``shoulder`` point (camera frame)
    by at most ``max_bend_deg`` (wrist flexion/deviation range).
    """
    along, _, normal = palm_frame(joints, side)
    base = _unit(-along + normal * 0.08)
    if shoulder is None:
        return base
    want = _unit(np.asarray(shoulder, dtype=np.float64) - joints[0])
    ang = float(np.arccos(np.clip(base @ want, -1.0, 1.0)))
    lim = np.radians(max_bend_deg)
    if ang <= lim or ang < 1e-6:
        return want
    perp = _unit(want - base * (base @ want))
    return np.cos(lim) * base + np.sin(lim) * perp


def hand_primitives(
    joints: np.ndarray,
    side: HandSide,
    hand: int,
    config: HandSurfaceConfig = HandSurfaceConfig(),
    thickness: float = 1.0,
    shoulder: np.ndarray | None = None,
) -> list[Primitive]:
    """Round cones of one hand's surface from its (21, 3) camera-frame joints (metres).

    The forearm points towards ``shoulder`` (camera frame) as far as the wrist allows, else
    straight back from the palm; it is the last primitive of the list.
    """
    j = np.asarray(joints, dtype=np.float64)
    if j.shape != (21, 3) or not np.all(np.isfinite(j)):
        raise InputError(f"hand joints must be a finite (21, 3) array, got {j.shape}")
    c = config
    t = float(thickness)
    along, lateral, normal = palm_frame(j, side)
    prims: list[Primitive] = []
    radii = [[r * t for r in rr] for rr in c.finger_radii]
    # Fingers (and thumb): three segments each; the tip sphere is pulled back so the skin ends at
    # the tip.
    for f, chain in enumerate(FINGERS):
        for s in range(1 if f == 0 else 0, 3):
            k0, k1 = chain[s], chain[s + 1]
            a, b = j[k0], j[k1]
            ra, rb = radii[f][s], radii[f][s + 1]
            nail = None
            if s == 2:
                d = _unit(b - a)
                b = b - d * rb * 0.9
                dorsal = -normal - d * ((-normal) @ d)
                # Flexion rotates the dorsal direction about the lateral axis: re-derive it per
                # bone.
                dorsal = (
                    _unit(np.cross(d, np.cross(-normal, d)))
                    if np.linalg.norm(dorsal) > 1e-6
                    else -normal
                )
                nail = dorsal
            prims.append(Primitive(a, b, ra, rb, hand, nail_dir=nail))
    # Palm: flattened cones sharing one stretch along the palm normal.
    w = j[0]
    centre = (j[0] + j[9]) * 0.5
    flat = {"flat_centre": centre, "flat_normal": normal, "flat_stretch": c.palm_flatten}
    wr = c.wrist_radius * t * c.palm_flatten**0.5
    hw = c.wrist_half_width * t
    mcp_r = [radii[f][0] * 1.15 * c.palm_flatten**0.5 for f in range(1, 5)]
    starts = [
        w + lateral * hw * 0.8,
        w + lateral * hw * 0.25,
        w - lateral * hw * 0.3,
        w - lateral * hw,
    ]
    for i, k in enumerate((5, 9, 13, 17)):
        prims.append(Primitive(starts[i], j[k], wr, mcp_r[i], hand, **flat))
    for k0, k1, i in ((5, 9, 0), (9, 13, 1), (13, 17, 2)):
        prims.append(Primitive(j[k0], j[k1], mcp_r[i], mcp_r[i + 1], hand, **flat))
    # Thenar eminence (wrist -> thumb MCP through the CMC) and the web between thumb and index.
    thumb_r = radii[0]
    prims.append(Primitive(w + lateral * hw * 0.5, j[1], wr, thumb_r[0] * 1.1, hand, **flat))
    prims.append(Primitive(j[1], j[2], thumb_r[0], thumb_r[1], hand))
    web_a = j[1] * 0.35 + j[2] * 0.65
    prims.append(Primitive(web_a, j[5], thumb_r[1] * 0.6, mcp_r[0] * 0.8, hand, **flat))
    prims.append(Primitive(j[1], j[5], thumb_r[0] * 0.9, mcp_r[0], hand, **flat))
    # Forearm: continues the wrist away from the fingers, bare skin then a sleeve.
    arm_dir = forearm_direction(j, side, shoulder)
    arm_end = w + arm_dir * c.forearm_length * t
    prims.append(
        Primitive(
            w - along * 0.004,
            arm_end,
            c.forearm_radius * t,
            c.sleeve_radius * t,
            hand,
            flat_centre=w,
            flat_normal=normal,
            flat_stretch=1.3,
            sleeve_from=c.forearm_skin * t,
        )
    )
    return prims


def pixel_rays(K: CameraIntrinsics, u0: int, v0: int, u1: int, v1: int) -> np.ndarray:
    """Return (h, w, 3) ray directions ((u-cx)/fx, (v-cy)/fy, 1) through pixel centres.

    The pixels are [u0, u1) x [v0, v1).

    Pixel coordinates as in ego2hands_msgs: origin at the top-left corner of the top-left pixel, so
    the centre of pixel column i is u = i + 0.5.
    """
    u = (np.arange(u0, u1, dtype=np.float64) + 0.5 - K.cx) / K.fx
    v = (np.arange(v0, v1, dtype=np.float64) + 0.5 - K.cy) / K.fy
    d = np.empty((v1 - v0, u1 - u0, 3))
    d[..., 0] = u[None, :]
    d[..., 1] = v[:, None]
    d[..., 2] = 1.0
    return d


def _screen_box(p: Primitive, K: CameraIntrinsics) -> tuple[int, int, int, int] | None:
    """Return a conservative pixel box of a primitive (both end spheres).

    None when behind the camera or outside the image.
    """
    r = max(p.ra, p.rb) * max(1.0, p.flat_stretch)
    pts = np.stack([p.a, p.b])
    z = pts[:, 2]
    if np.any(z - r <= 0.02):
        return None if np.all(z - r <= 0.02) else (0, 0, K.width, K.height)
    uv = K.project(pts)
    rad_px = r * max(K.fx, K.fy) / (z - r) + 2.0
    u0 = int(np.floor(np.min(uv[:, 0] - rad_px)))
    u1 = int(np.ceil(np.max(uv[:, 0] + rad_px))) + 1
    v0 = int(np.floor(np.min(uv[:, 1] - rad_px)))
    v1 = int(np.ceil(np.max(uv[:, 1] + rad_px))) + 1
    u0, v0, u1, v1 = max(u0, 0), max(v0, 0), min(u1, K.width), min(v1, K.height)
    if u1 <= u0 or v1 <= v0:
        return None
    return u0, v0, u1, v1


def _sphere_hit(
    o: np.ndarray, d: np.ndarray, dd: np.ndarray, c: np.ndarray, r: float
) -> np.ndarray:
    """Front hit parameter Z of rays o + Z d with a sphere (inf where missed). d: (..., 3)."""
    oc = o - c
    b = d @ oc  # half linear coefficient
    cc = oc @ oc - r * r
    disc = b * b - dd * cc
    z = np.full(dd.shape, np.inf)
    ok = disc >= 0
    z[ok] = (-b[ok] - np.sqrt(disc[ok])) / dd[ok]
    z[z <= 0] = np.inf
    return z


def intersect_round_cone(
    o: np.ndarray, d: np.ndarray, a: np.ndarray, b: np.ndarray, ra: float, rb: float
) -> tuple[np.ndarray, np.ndarray]:
    """Front intersection of rays ``o + Z d`` (d: (N, 3)) with a round cone.

    Returns
    -------
        Z (N,) hit parameters (inf where missed) and (N, 3) unit outward normals.

    """
    d = d.reshape(-1, 3)
    dd = np.einsum("ij,ij->i", d, d)
    ab = b - a
    length = float(np.linalg.norm(ab))
    za = _sphere_hit(o, d, dd, a, ra)
    zb = _sphere_hit(o, d, dd, b, rb)
    best = np.minimum(za, zb)
    which = np.where(za <= zb, 0, 1)  # 0 sphere a, 1 sphere b, 2 side
    if length > abs(ra - rb) + 1e-9:
        u = ab / length
        k = (ra - rb) / length
        kk = 1.0 - k * k
        q0 = o - a
        x0 = float(q0 @ u)
        du = d @ u
        q0d = d @ q0
        c2 = kk * dd - du * du
        c1 = 2.0 * (kk * (q0d - x0 * du) + k * du * (ra - k * x0))
        c0 = kk * (float(q0 @ q0) - x0 * x0) - (ra - k * x0) ** 2
        disc = c1 * c1 - 4.0 * c2 * c0
        ok = (disc >= 0) & (np.abs(c2) > 1e-12)
        zs = np.full(dd.shape, np.inf)
        sq = np.sqrt(np.where(ok, disc, 0.0))
        safe_c2 = np.where(ok, c2, 1.0)
        z1 = (-c1 - sq) / (2.0 * safe_c2)
        z2 = (-c1 + sq) / (2.0 * safe_c2)
        zlo = np.where(ok, np.minimum(z1, z2), np.inf)
        x = x0 + zlo * du
        valid = ok & (zlo > 0) & (ra - k * x >= 0) & (x >= k * ra) & (x <= length + k * rb)
        zs[valid] = zlo[valid]
        side = zs < best
        best = np.where(side, zs, best)
        which = np.where(side, 2, which)
    hit = np.isfinite(best)
    n = np.zeros((d.shape[0], 3))
    if np.any(hit):
        p = o + best[hit, None] * d[hit]
        w = which[hit]
        nn = np.empty_like(p)
        m0, m1, m2 = w == 0, w == 1, w == 2
        nn[m0] = (p[m0] - a) / ra
        nn[m1] = (p[m1] - b) / rb
        if np.any(m2):
            u = ab / length
            k = (ra - rb) / length
            q = p[m2] - a
            x = q @ u
            rho = q - x[:, None] * u
            rho /= np.maximum(np.linalg.norm(rho, axis=1, keepdims=True), 1e-12)
            nn[m2] = k * u + np.sqrt(1.0 - k * k) * rho
        n[hit] = nn
    return best, n


def _candidates(p: Primitive, K: CameraIntrinsics, box: tuple[int, int, int, int]) -> np.ndarray:
    """Flat pixel indices in ``box`` near the primitive's projected axis (a cheap 2D pre-test)."""
    u0, v0, u1, v1 = box
    za, zb = float(p.a[2]), float(p.b[2])
    r = max(p.ra, p.rb) * max(1.0, p.flat_stretch)
    if min(za, zb) - r <= 0.02:
        cols, rows = np.meshgrid(np.arange(u0, u1), np.arange(v0, v1))
        return (rows * K.width + cols).reshape(-1)
    uv = K.project(np.stack([p.a, p.b]))
    rad = r * max(K.fx, K.fy) / (min(za, zb) - r) + 1.5
    cu = np.arange(u0, u1, dtype=np.float32) + 0.5
    cv = np.arange(v0, v1, dtype=np.float32) + 0.5
    seg = (uv[1] - uv[0]).astype(np.float32)
    l2 = float(seg @ seg)
    du = cu[None, :] - np.float32(uv[0, 0])
    dv = cv[:, None] - np.float32(uv[0, 1])
    if l2 > 1e-9:
        t = np.clip((du * seg[0] + dv * seg[1]) / l2, 0.0, 1.0)
        ex = du - t * seg[0]
        ey = dv - t * seg[1]
    else:
        ex, ey = np.broadcast_to(du, (v1 - v0, u1 - u0)), np.broadcast_to(dv, (v1 - v0, u1 - u0))
    rows, cols = np.nonzero(ex * ex + ey * ey <= rad * rad)
    return (rows + v0) * K.width + (cols + u0)


def raycast(
    prims: list[Primitive], K: CameraIntrinsics, buffers: RenderBuffers | None = None
) -> RenderBuffers:
    """Z-buffered ray casting of primitives into (new or given) buffers."""
    buf = buffers or RenderBuffers.empty(K.height, K.width)
    depth = buf.depth.reshape(-1)
    hand = buf.hand.reshape(-1)
    material = buf.material.reshape(-1)
    normal = buf.normal.reshape(-1, 3)
    for p in prims:
        box = _screen_box(p, K)
        if box is None:
            continue
        idx = _candidates(p, K, box)
        if idx.size == 0:
            continue
        d = np.empty((idx.size, 3))
        d[:, 0] = (idx % K.width + 0.5 - K.cx) / K.fx
        d[:, 1] = (idx // K.width + 0.5 - K.cy) / K.fy
        d[:, 2] = 1.0
        a, b = p.a, p.b
        stretch = p.flat_stretch if p.flat_normal is not None else 1.0
        if stretch != 1.0:
            nrm = p.flat_normal
            S = np.eye(3) + (stretch - 1.0) * np.outer(nrm, nrm)
            c = p.flat_centre
            z, n = intersect_round_cone(
                c - S @ c, d @ S, c + S @ (a - c), c + S @ (b - c), p.ra, p.rb
            )
            n = n @ S
            n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        else:
            z, n = intersect_round_cone(np.zeros(3), d, a, b, p.ra, p.rb)
        closer = z < depth[idx]
        if not np.any(closer):
            continue
        sel = idx[closer]
        zc = z[closer]
        depth[sel] = zc
        hand[sel] = p.hand
        m = np.full(sel.size, p.material, np.uint8)
        if np.isfinite(p.sleeve_from) or p.nail_dir is not None:
            pts = d[closer] * zc[:, None]  # camera-frame hit points
            axis = _unit(p.b - p.a)
            if np.isfinite(p.sleeve_from):
                m[(pts - p.a) @ axis > p.sleeve_from] = MAT_SLEEVE
            if p.nail_dir is not None:
                rel = pts - p.b
                nails = (rel @ p.nail_dir > 0.45 * p.rb) & (rel @ axis > -1.7 * p.rb)
                m[nails] = MAT_NAIL
        material[sel] = m
        normal[sel] = n[closer]
    return buf


def rasterize_mesh(
    vertices: np.ndarray,
    faces: np.ndarray,
    K: CameraIntrinsics,
    hand: int,
    buffers: RenderBuffers | None = None,
) -> RenderBuffers:
    """Z-buffered rasterisation of a triangle mesh (a MANO hand) with interpolated vertex normals.

    Parameters
    ----------
    vertices
        (V, 3) camera-frame metres, in front of the camera.
    faces
        (F, 3) vertex indices, counter-clockwise seen from outside (MANO's order).
    K
        the camera.
    hand
        the hand's index, written into the buffers' ``hand`` channel.
    buffers
        buffers to draw into (z-tested against what they hold); default new empty ones.

    Returns
    -------
        the buffers.

    """
    buf = buffers or RenderBuffers.empty(K.height, K.width)
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3 or f.size == 0:
        raise InputError(f"mesh needs (V, 3) vertices and (F, 3) faces, got {v.shape} {f.shape}")
    if np.any(v[:, 2] <= 1e-3):
        raise InputError("mesh vertices must lie in front of the camera (z > 0)")
    tri = v[f]  # (F, 3, 3)
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    vn = np.zeros_like(v)
    for i in range(3):
        np.add.at(vn, f[:, i], fn)
    vn /= np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-12)
    uv = K.project(v) - 0.5  # so that integer positions are pixel centres
    t2 = uv[f]  # (F, 3, 2)
    lo = np.floor(t2.min(axis=1)).astype(np.int64)
    hi = np.ceil(t2.max(axis=1)).astype(np.int64)
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, [K.width - 1, K.height - 1])
    keep = np.all(hi >= lo, axis=1)
    # Group faces by box size so that each group is one vectorised pass.
    size = np.where(keep[:, None], hi - lo + 1, 0)
    span = np.maximum(size[:, 0], size[:, 1])
    for s in np.unique(span[keep]):
        idx = np.nonzero(keep & (span == s))[0]
        gy, gx = np.mgrid[0:s, 0:s]
        px = lo[idx, 0, None] + gx.reshape(1, -1)
        py = lo[idx, 1, None] + gy.reshape(1, -1)
        p0, p1, p2 = t2[idx, 0], t2[idx, 1], t2[idx, 2]
        den = (p1[:, 1] - p2[:, 1]) * (p0[:, 0] - p2[:, 0]) + (p2[:, 0] - p1[:, 0]) * (
            p0[:, 1] - p2[:, 1]
        )
        good = np.abs(den) > 1e-12
        den = np.where(good, den, 1.0)
        w0 = (
            (p1[:, 1, None] - p2[:, 1, None]) * (px - p2[:, 0, None])
            + (p2[:, 0, None] - p1[:, 0, None]) * (py - p2[:, 1, None])
        ) / den[:, None]
        w1 = (
            (p2[:, 1, None] - p0[:, 1, None]) * (px - p2[:, 0, None])
            + (p0[:, 0, None] - p2[:, 0, None]) * (py - p2[:, 1, None])
        ) / den[:, None]
        w2 = 1.0 - w0 - w1
        inside = (
            (w0 >= 0)
            & (w1 >= 0)
            & (w2 >= 0)
            & good[:, None]
            & (px <= hi[idx, 0, None])
            & (py <= hi[idx, 1, None])
            & (px < K.width)
            & (py < K.height)
        )
        if not np.any(inside):
            continue
        fi, pi = np.nonzero(inside)
        # Perspective-correct depth: interpolate 1/z.
        iz = (
            w0[fi, pi] / tri[idx[fi], 0, 2]
            + w1[fi, pi] / tri[idx[fi], 1, 2]
            + w2[fi, pi] / tri[idx[fi], 2, 2]
        )
        z = 1.0 / iz
        xs, ys = px[fi, pi], py[fi, pi]
        order = np.lexsort((z, ys * K.width + xs))
        lin = (ys * K.width + xs)[order]
        first = np.ones(lin.size, bool)
        first[1:] = lin[1:] != lin[:-1]
        sel = order[first]
        xs, ys, z = xs[sel], ys[sel], z[sel]
        closer = z < buf.depth[ys, xs]
        if not np.any(closer):
            continue
        sel, xs, ys, z = sel[closer], xs[closer], ys[closer], z[closer]
        ff = idx[fi[sel]]
        a0, a1, a2 = w0[fi[sel], pi[sel]], w1[fi[sel], pi[sel]], w2[fi[sel], pi[sel]]
        nrm = a0[:, None] * vn[f[ff, 0]] + a1[:, None] * vn[f[ff, 1]] + a2[:, None] * vn[f[ff, 2]]
        nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
        # Seen from the camera the visible side faces it: flip normals of back faces.
        ray = K.rays(np.stack([xs + 0.5, ys + 0.5], axis=1))  # through the pixel centres
        flip = np.einsum("ij,ij->i", nrm, ray) > 0
        nrm[flip] *= -1
        buf.depth[ys, xs] = z
        buf.hand[ys, xs] = hand
        buf.material[ys, xs] = MAT_SKIN
        buf.normal[ys, xs] = nrm
    return buf


def shade(
    buf: RenderBuffers,
    background: np.ndarray,
    appearances: list[HandAppearance],
    palm_normals: list[np.ndarray],
    light: Light,
    rng: np.random.Generator,
    K: CameraIntrinsics,
    blur_sigma: float = 0.6,
    noise: float | np.ndarray = 2.0,
    skin_texture: float = 0.025,
    sleeve_levels: int = 0,
    occlusion: float = 0.0,
    occlusion_radius_m: float = 0.012,
    wrap: float = 0.0,
    sky: float = 0.0,
) -> np.ndarray:
    """Shade the hit pixels over an (H, W, 3) uint8 background; returns (H, W, 3) uint8 RGB.

    ``noise`` is the std of Gaussian sensor noise (grey levels), or an (H, W, 3) float32 array to
    add (sequences pass crops of one precomputed noise field, which is much cheaper than drawing
    it); ``skin_texture`` is the relative std of a per-pixel brightness variation of the skin;
    ``sleeve_levels`` > 0 posterises the sleeves' shading to that many levels (compresses better);
    ``occlusion`` (0..1) darkens creases and contact regions by screen-space ambient occlusion of
    the depth buffer (neighbours up to ``occlusion_radius_m`` away that lie in front of a pixel
    occlude it); ``wrap`` > 0 wraps the diffuse term round the terminator (light scattered under
    the skin); ``sky`` > 0 makes the ambient term brighter for normals facing up (light from above,
    a darker floor).
    """
    img = background.astype(np.float32).copy()
    hit = buf.hand >= 0
    if np.any(hit):
        ys, xs = np.nonzero(hit)
        n = buf.normal[ys, xs].astype(np.float64)
        hands = buf.hand[ys, xs]
        mats = buf.material[ys, xs]
        base = np.zeros((ys.size, 3))
        for h, app in enumerate(appearances):
            sel = hands == h
            if not np.any(sel):
                continue
            palmness = np.clip(n[sel] @ palm_normals[h], 0.0, 1.0)[:, None]
            col = app.skin[None, :] * (1.0 - palmness) + app.palm[None, :] * palmness
            m = mats[sel]
            col[m == MAT_NAIL] = app.nail
            col[m == MAT_SLEEVE] = app.sleeve
            base[sel] = col
        ldir = np.asarray(light.direction, dtype=np.float64)
        ndl = np.clip((n @ ldir + wrap) / (1.0 + wrap), 0.0, 1.0)
        view = -K.rays(np.stack([xs + 0.5, ys + 0.5], axis=1))
        view /= np.linalg.norm(view, axis=1, keepdims=True)
        half = view + ldir
        half /= np.maximum(np.linalg.norm(half, axis=1, keepdims=True), 1e-12)
        spec = np.clip(np.einsum("ij,ij->i", n, half), 0.0, 1.0) ** light.shininess
        spec_w = np.where(mats == MAT_NAIL, 2.5, np.where(mats == MAT_SLEEVE, 0.3, 1.0))
        # Skin scatters light: shadows keep a reddish tint (cheap subsurface look).
        amb = light.ambient * (1.0 + sky * (-n[:, 1])) if sky > 0 else light.ambient
        ao = ambient_occlusion(buf.depth, K, occlusion_radius_m)[ys, xs] if occlusion > 0 else None
        lit = amb + light.diffuse * ndl
        if ao is not None:
            lit = lit * (1.0 - occlusion * ao)
        if sleeve_levels > 0:
            sl = mats == MAT_SLEEVE
            lit[sl] = np.round(lit[sl] * sleeve_levels) / sleeve_levels
            spec_w[sl] = 0.0
        tint = (
            np.array([1.0, 0.93, 0.9]) + np.array([0.0, 0.07, 0.1]) * np.clip(lit, 0, 1)[:, None]
        )
        if ao is not None:
            spec = spec * (1.0 - ao)
        col = base * lit[:, None] * tint + 255.0 * light.specular * (spec * spec_w)[:, None]
        # Small-scale skin texture.
        if skin_texture > 0:
            col *= rng.normal(1.0, skin_texture, (col.shape[0], 1))
        img[ys, xs] = col
    if blur_sigma > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur_sigma)
    if isinstance(noise, np.ndarray):
        img += noise
    elif noise > 0:
        img += rng.standard_normal(img.shape, dtype=np.float32) * np.float32(noise)
    return np.clip(img + 0.5, 0, 255).astype(np.uint8)


#: Screen-space sample directions of :func:`ambient_occlusion` (unit vectors, 8 around the circle).
_AO_DIRS = np.stack(
    [np.cos(np.arange(8) * np.pi / 4 + 0.3), np.sin(np.arange(8) * np.pi / 4 + 0.3)], axis=1
)


def ambient_occlusion(
    depth: np.ndarray,
    K: CameraIntrinsics,
    radius_m: float = 0.012,
    steps: tuple[float, ...] = (0.35, 0.7, 1.0),
) -> np.ndarray:
    """Return (H, W) float32 occlusion in [0, 1] of a depth buffer (inf: background).

    0 where nothing was hit.

    Screen-space ambient occlusion: a pixel at depth ``z`` is sampled along 8 directions at
    distances ``steps * radius_m`` (converted to pixels at the median depth of the hit pixels); a
    sample that lies in front of it by ``dz`` in (0, 3 radius) occludes it by
    ``min(dz / radius, 1)``, fading out beyond. That darkens the gaps between fingers, the palm
    under curled fingers and a hand behind another one.
    """
    hit = np.isfinite(depth)
    occ = np.zeros(depth.shape, np.float32)
    if not np.any(hit):
        return occ
    ys, xs = np.nonzero(hit)
    pad = int(np.ceil(radius_m * max(K.fx, K.fy) / max(float(np.min(depth[hit])), 0.05))) + 2
    y0, y1 = max(int(ys.min()) - pad, 0), min(int(ys.max()) + pad + 1, depth.shape[0])
    x0, x1 = max(int(xs.min()) - pad, 0), min(int(xs.max()) + pad + 1, depth.shape[1])
    d = depth[y0:y1, x0:x1].astype(np.float32)
    d = np.where(np.isfinite(d), d, np.float32(1e3))
    z_ref = float(np.median(depth[hit]))
    r_px = radius_m * max(K.fx, K.fy) / max(z_ref, 0.05)
    big = np.pad(d, pad, mode="edge")
    acc = np.zeros_like(d)
    r = np.float32(radius_m)
    count = 0
    for s in steps:
        for dx, dy in _AO_DIRS:
            ox = int(round(dx * s * r_px))
            oy = int(round(dy * s * r_px))
            if ox == 0 and oy == 0:
                continue
            nb = big[pad + oy : pad + oy + d.shape[0], pad + ox : pad + ox + d.shape[1]]
            dz = d - nb
            acc += np.where(dz < 3.0 * r, np.minimum(np.maximum(dz, 0.0) / r, 1.0), 0.0)
            count += 1
    if count:
        occ[y0:y1, x0:x1] = acc / np.float32(count)
    occ[~hit] = 0.0
    return occ
