# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Observation checks and conversion to the solvers' right-hand geometry (left hands mirrored)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..types import CameraIntrinsics, HandSide
from .config import HandObservation, ManoFitConfig
from .init import ROOT, resize_bones


@dataclass
class Prepared:
    """A batch of checked observations in right-hand geometry. B = number of observations."""

    ok: np.ndarray  # (B,) bool: usable
    messages: list[str]  # why not usable ('' when ok), or notes
    sides: list[HandSide]
    obs: np.ndarray  # (B, 21, 2) pixels, mirrored (u -> 2 cx - u) for left hands
    w2d: np.ndarray  # (B, 21) weights (confidence), 0 = missing
    canonical: np.ndarray  # (B, 21, 3) raw canonical (mirrored for left), zeros where absent
    has3d: np.ndarray  # (B,) bool
    kb_px: np.ndarray = field(
        default_factory=lambda: np.zeros(0)
    )  # (B,) key-bone length estimate in px
    scale: np.ndarray = field(default_factory=lambda: np.ones(0))  # (B,) size (x the model's)
    depth: np.ndarray = field(default_factory=lambda: np.zeros((0, 21)))  # (B, 21) m, NaN = none


def check_intrinsics(intrinsics: object) -> str | None:
    """Why ``intrinsics`` cannot be used (None if it can)."""
    if not isinstance(intrinsics, CameraIntrinsics):
        return (
            "intrinsics must be a CameraIntrinsics (built with CameraIntrinsics.from_K), got "
            f"{type(intrinsics).__name__}"
        )
    vals = np.array([intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy], float)
    if not np.all(np.isfinite(vals)) or intrinsics.fx <= 0 or intrinsics.fy <= 0:
        return f"singular or non-finite intrinsics fx={intrinsics.fx} fy={intrinsics.fy}"
    return None


def prepare(
    observations: list[HandObservation],
    intrinsics: CameraIntrinsics,
    cfg: ManoFitConfig,
    min_joints: int | None = None,
) -> Prepared:
    """Check every observation (never raises for bad values; marks them not ok with a message)."""
    n = len(observations)
    min_joints = cfg.min_joints if min_joints is None else min_joints
    ok = np.ones(n, bool)
    msgs = [""] * n
    sides: list[HandSide] = []
    obs = np.zeros((n, 21, 2))
    w2d = np.zeros((n, 21))
    can = np.zeros((n, 21, 3))
    has3d = np.zeros(n, bool)
    kb_px = np.zeros(n)
    depth = np.full((n, 21), np.nan)
    for i, o in enumerate(observations):
        try:
            side = HandSide.parse(getattr(o, "side", HandSide.RIGHT))
        except (ValueError, TypeError) as err:
            side = HandSide.RIGHT
            ok[i], msgs[i] = False, f"bad side: {err}"
        sides.append(side)
        if not ok[i]:
            continue
        try:
            q = np.asarray(o.keypoints_2d, dtype=np.float64)
        except (TypeError, ValueError):
            q = np.zeros(0)
        if q.shape != (21, 2):
            ok[i], msgs[i] = False, f"keypoints_2d must have shape (21, 2), got {q.shape}"
            continue
        if o.confidence is None:
            c = np.ones(21)
        else:
            try:
                c = np.asarray(o.confidence, dtype=np.float64).reshape(-1)
            except (TypeError, ValueError):
                c = np.zeros(0)
            if c.shape != (21,):
                ok[i], msgs[i] = False, f"confidence must have shape (21,), got {c.shape}"
                continue
        c = np.where(np.isfinite(c), np.clip(c, 0.0, 1.0), 0.0)
        finite = np.all(np.isfinite(q), -1)
        c = np.where(finite & (c >= cfg.min_confidence), c, 0.0)
        nvalid = int((c > 0).sum())
        if nvalid < min_joints:
            bad = int((~finite).sum())
            ok[i] = False
            msgs[i] = f"only {nvalid} valid 2D joints (need {min_joints})" + (
                f"; {bad} keypoints are NaN/inf" if bad else ""
            )
            continue
        q = np.where(finite[:, None], q, 0.0)
        if side == HandSide.LEFT:
            q = np.stack([2.0 * intrinsics.cx - q[:, 0], q[:, 1]], -1)
        obs[i], w2d[i] = q, c
        if o.canonical_3d is not None:
            try:
                p = np.asarray(o.canonical_3d, dtype=np.float64)
            except (TypeError, ValueError):
                p = np.zeros(0)
            key = _norm(p[0] - p[ROOT]) if p.shape == (21, 3) and np.isfinite(p).all() else 0.0
            if key > 1e-6:
                p = (p - p[ROOT]) / key
                if side == HandSide.LEFT:
                    p = p * np.array([-1.0, 1.0, 1.0])
                can[i], has3d[i] = p, True
            else:
                msgs[i] = (
                    "canonical_3d ignored (not a finite (21, 3) array with a non-zero key bone)"
                )
        depth[i], note = _depth_samples(getattr(o, "depth_samples", None), c > 0, cfg)
        if note:
            msgs[i] = "; ".join(m for m in (msgs[i], note) if m)
        # key-bone length in pixels: foreshortening only shrinks image distances, so take the
        # largest ratio over the palm's image distances to the root
        ref = can[i] if has3d[i] else None
        kb_px[i] = _kb_px_estimate(q, c, ref)
    scale = np.full(n, float(cfg.hand_scale))
    return Prepared(ok, msgs, sides, obs, w2d, can, has3d, kb_px, scale, depth)


def _depth_samples(
    samples: object, valid2d: np.ndarray, cfg: ManoFitConfig
) -> tuple[np.ndarray, str]:
    """(21,) usable depth samples (NaN elsewhere), and a note when the observation's are not."""
    none = np.full(21, np.nan)
    if samples is None:
        return none, ""
    try:
        d = np.asarray(samples, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        d = np.zeros(0)
    if d.shape != (21,):
        return none, f"depth_samples ignored (need shape (21,), got {d.shape})"
    with np.errstate(invalid="ignore"):
        good = np.isfinite(d) & (d >= cfg.min_depth_m) & (d <= cfg.max_depth_m) & valid2d
    d = np.where(good, d, np.nan)
    if good.sum() < cfg.depth_min_joints:
        return none, (
            f"no depth measurement ({int(good.sum())} usable depth samples, need "
            f"{cfg.depth_min_joints})"
        )
    return d, ""


# rest-pose palm distances to the root in key-bone units (open model, used when no canonical
# exists)
_PALM_REL = {0: 1.0, 5: 0.28, 13: 0.24, 17: 0.49}


def _norm(v: np.ndarray) -> float:
    """Return the length of the 1-D vector ``v`` (``np.linalg.norm``'s arithmetic: sqrt(v . v))."""
    return math.sqrt(float(v @ v))


def _kb_px_estimate(q: np.ndarray, c: np.ndarray, canonical: np.ndarray | None) -> float:
    vals = []
    for k, d in _PALM_REL.items():
        if c[k] > 0 and c[ROOT] > 0:
            ref = d if canonical is None else _norm(canonical[k])
            if ref > 0.2:
                vals.append(_norm(q[k] - q[ROOT]) / ref)
    if not vals:
        pts = q[c > 0]
        return float(np.linalg.norm(pts.max(0) - pts.min(0))) / 2.0 if len(pts) > 1 else 50.0
    return max(max(vals), 1.0)


def resized_targets(prep: Prepared, model_rel_kb: np.ndarray) -> np.ndarray:
    """(B, 21, 3) canonical targets with the model's bone lengths (zeros where none)."""
    t = resize_bones(prep.canonical, model_rel_kb)
    return np.where(prep.has3d[:, None, None], t, 0.0)
