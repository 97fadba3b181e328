# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Fast solver pipelines (initialisation in 4 stages, warm-started tracking, supervised refit)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import FitError
from ..handmodel.kinematics import KinematicsNP
from ..handmodel.rotations import axis_angle_to_matrix_np, matrix_to_axis_angle_np
from ..types import CameraIntrinsics
from . import lm
from .config import SCALE_RANGE, ManoFitConfig
from .depth import root_depth
from .init import PALM, ROOT, init_translation, kabsch
from .prepare import Prepared


@dataclass
class FastOutput:
    x: np.ndarray  # (n, 51)
    lam: np.ndarray  # (n,)
    iterations: np.ndarray  # (n,) int
    joints: np.ndarray  # (n, 21, 3) right-hand geometry
    ok: np.ndarray  # (n,) bool
    messages: list[str]
    scale_meas: np.ndarray | None = None  # (n,) size measured from depth this frame, NaN = none


def _problem(
    kin: KinematicsNP,
    kb: float,
    prep: Prepared,
    idx: np.ndarray,
    intr: CameraIntrinsics,
    cfg: ManoFitConfig,
    targets: np.ndarray,
    reg_mean: np.ndarray,
    w3d: float,
    kb_px: np.ndarray,
    use_2d: bool = True,
    pinky: bool = False,
    depth: np.ndarray | None = None,
    align: bool = False,
) -> lm.Problem:
    has = prep.has3d[idx]
    return lm.Problem(
        kin=kin,
        fx=intr.fx,
        fy=intr.fy,
        cx=intr.cx,
        cy=intr.cy,
        kb=kb,
        obs=prep.obs[idx],
        w2d=prep.w2d[idx],
        target=targets[idx] if has.any() and w3d > 0 else None,
        w3d=np.where(has, w3d * kb_px**2, 0.0),
        reg_mean=reg_mean,
        use_2d=use_2d,
        min_depth=cfg.min_depth_m,
        max_depth=cfg.max_depth_m,
        pinky_coupling=pinky,
        scale=prep.scale[idx],
        robust_px=cfg.fast_robust_px,
        depth_target=depth,
        w_depth=cfg.fast_w_depth * 1e4,
        align_target=align,
    )


def depth_targets(
    kin: KinematicsNP, x: np.ndarray, prep: Prepared, idx: np.ndarray, cfg: ManoFitConfig
) -> np.ndarray:
    """Return the (n,) root depth measured from each hand's depth samples (NaN: none usable).

    The relative joint depths come from the pose ``x`` (n, 51).
    """
    out = np.full(len(idx), np.nan)
    d = np.isfinite(prep.depth[idx]).sum(1) >= cfg.depth_min_joints
    if not d.any():
        return out
    j, _ = kin.forward(x, False, prep.scale[idx])
    for n in np.flatnonzero(d):
        m = root_depth(
            prep.depth[idx[n]],
            j[n, :, 2] - j[n, ROOT, 2],
            cfg.depth_surface_offset_m,
            cfg.depth_min_joints,
        )
        if m is not None:
            out[n] = m.z
    return out


def scale_from_depth(
    kin: KinematicsNP,
    x: np.ndarray,
    prep: Prepared,
    idx: np.ndarray,
    intr: CameraIntrinsics,
    z_root: np.ndarray,
) -> np.ndarray:
    """Return the (n,) hand size that explains the 2D keypoints at the measured root depth.

    ``x`` (n, 51) is the pose and ``z_root`` the measured depth (NaN where none). The size is the
    current size times the measured over the 2D-only root depth (the 2D alone fixes only size /
    depth).
    """
    out = np.full(len(idx), np.nan)
    j, _ = kin.forward(x, False, prep.scale[idx])
    for n in np.flatnonzero(np.isfinite(z_root)):
        i = idx[n]
        try:
            root = init_translation(
                prep.obs[i], j[n] - j[n, ROOT], intr, valid=prep.w2d[i] > 0, method="linear"
            )
        except FitError:
            continue
        out[n] = prep.scale[i] * z_root[n] / root[2]
    return out


def _kb_px_from_x(
    kin: KinematicsNP, x: np.ndarray, kb: float, fx: float, scale: np.ndarray
) -> np.ndarray:
    z = kin.base_joint(x, ROOT, scale)[:, 2]
    return fx * kb * scale / np.maximum(z, 1e-3)


def _place(
    kin: KinematicsNP,
    x: np.ndarray,
    prep: Prepared,
    idx: np.ndarray,
    intr: CameraIntrinsics,
    method: str,
) -> tuple[np.ndarray, list[str]]:
    """Set the translation of each hand with the projection algorithm (or linear LS)."""
    j, _ = kin.forward(x, False, prep.scale[idx])
    msgs = []
    ok = np.ones(len(idx), bool)
    for n, i in enumerate(idx):
        try:
            root = init_translation(
                prep.obs[i], j[n] - x[n, 48:51], intr, valid=prep.w2d[i] > 0, method=method
            )
            x[n, 48:51] = root - (j[n, ROOT] - x[n, 48:51])
            msgs.append("")
        except FitError as err:
            ok[n] = False
            msgs.append(str(err))
    return ok, msgs


def initial_orientation(
    kin: KinematicsNP, x: np.ndarray, targets: np.ndarray, kb: float
) -> np.ndarray:
    """Run stage 1 in closed form: (n, 3) orientations aligning the model's palm with the targets'.

    The model's palm is taken at pose x (n, 51), the canonical targets' palm from targets (n, 21,
    3); the alignment is Kabsch.
    """
    j0, _ = kin.forward(x, False)
    rel = (j0 - j0[:, ROOT : ROOT + 1]) / kb
    return matrix_to_axis_angle_np(kabsch(rel[:, list(PALM)], targets[:, list(PALM)]))


def _orientation_candidates(n: int) -> np.ndarray:
    """Return (n*12, 3) orientations to try when no canonical pose is given.

    Palm towards / away from the camera, 6 in-plane rotations each.
    """
    cands = []
    for flip in (0.0, np.pi):
        for k in range(6):
            r = (
                axis_angle_to_matrix_np(np.array([0.0, 0.0, k * np.pi / 3]))
                @ axis_angle_to_matrix_np(np.array([flip, 0.0, 0.0]))
                @ axis_angle_to_matrix_np(np.array([np.pi / 2, 0.0, 0.0]))
            )
            cands.append(matrix_to_axis_angle_np(r))
    return np.tile(np.array(cands), (n, 1))


def fast_init(
    kin: KinematicsNP,
    kb: float,
    prep: Prepared,
    idx: np.ndarray,
    intr: CameraIntrinsics,
    cfg: ManoFitConfig,
    targets: np.ndarray,
    reg_mean: np.ndarray,
    pinky: bool = False,
    measure_size: np.ndarray | None = None,
) -> FastOutput:
    """Run the 4-stage unsupervised fit for hands ``idx``.

    The stages: orientation, articulation, translation, full. ``measure_size`` (len(idx),) bool:
    the hands that also get the size stage (:func:`_size_stage`, ``fast_iters_size`` > 0);
    None: none.
    """
    n = len(idx)
    x = np.zeros((n, 51))
    x[:, 3:48] = reg_mean
    x = lm.project(
        lm.Problem(kin, 1, 1, 0, 0, kb, prep.obs[idx], prep.w2d[idx], None, np.zeros(n), reg_mean),
        x,
    )
    its = np.zeros(n, int)
    has = prep.has3d[idx]
    kb_px = prep.kb_px[idx].copy()
    ok = np.ones(n, bool)
    msgs = [""] * n
    # --- stage 1: orientation (closed form) and stage 2: articulation, on the 3D canonical target
    if has.any():
        h = np.flatnonzero(has)
        x[h, 0:3] = initial_orientation(kin, x[h], targets[idx[h]], kb)
        pb = _problem(
            kin,
            kb,
            prep,
            idx[h],
            intr,
            cfg,
            targets,
            reg_mean,
            max(cfg.fast_w3d, 1e-3),
            kb_px[h],
            use_2d=False,
            pinky=pinky,
        )
        free = lm.MASK_ORIENT | lm.MASK_POSE
        x[h], _, _, it, _ = lm.solve(
            pb, x[h], free, cfg.fast_iters_articulation, stop_rel=cfg.fast_stop_rel
        )
        its[h] += it
    # --- stage 3: translation (projection algorithm, then LM on the 2D loss)
    if has.any():
        h = np.flatnonzero(has)
        x_h = x[h]
        ok[h], m = _place(kin, x_h, prep, idx[h], intr, cfg.translation_init)
        x[h] = x_h
        for a, b in zip(h, m):
            msgs[a] = b
    no3d = np.flatnonzero(~has)
    if len(no3d):
        x[no3d], okn, mn, itn = _search_orientation(
            kin, kb, prep, idx[no3d], intr, cfg, targets, reg_mean, pinky
        )
        ok[no3d], its[no3d] = okn, its[no3d] + itn
        for a, b in zip(no3d, mn):
            msgs[a] = b
    good = np.flatnonzero(ok)
    if len(good):
        pb = _problem(
            kin, kb, prep, idx[good], intr, cfg, targets, reg_mean, 0.0, kb_px[good], pinky=pinky
        )
        x[good], _, _, it, _ = lm.solve(
            pb, x[good], lm.MASK_TRANSL, cfg.fast_iters_translation, stop_rel=cfg.fast_stop_rel
        )
        its[good] += it
        # --- stage 4: everything on 2D + L_reg (+ the 3D canonical term)
        kb_px[good] = _kb_px_from_x(kin, x[good], kb, intr.fx, prep.scale[idx[good]])
        pb = _problem(
            kin,
            kb,
            prep,
            idx[good],
            intr,
            cfg,
            targets,
            reg_mean,
            cfg.fast_w3d,
            kb_px[good],
            pinky=pinky,
        )
        free = lm.MASK_ORIENT | lm.MASK_POSE | lm.MASK_TRANSL
        x[good], _, lam, it, _ = lm.solve(
            pb,
            x[good],
            free,
            cfg.fast_iters_full,
            lam=np.full(len(good), cfg.fast_lambda0),
            stop_rel=cfg.fast_stop_rel,
        )
        its[good] += it
    lam_all = np.full(n, cfg.fast_lambda0)
    if len(good):
        lam_all[good] = lam
    scale_meas = np.full(n, np.nan)
    sized = good if measure_size is None else good[np.asarray(measure_size, bool)[good]]
    if measure_size is not None and len(sized) and cfg.fast_iters_size > 0:
        its[sized] += _size_stage(
            kin, kb, prep, idx, sized, x, lam_all, scale_meas, intr, cfg, targets, reg_mean, pinky
        )
    if len(good):
        its[good] += _depth_stage(
            kin,
            kb,
            prep,
            idx,
            good,
            x,
            lam_all,
            scale_meas,
            intr,
            cfg,
            targets,
            reg_mean,
            kb_px,
            pinky,
        )
    joints, _ = kin.forward(x, False, prep.scale[idx])
    return FastOutput(x, lam_all, its, joints, ok, msgs, scale_meas)


def _size_stage(
    kin: KinematicsNP,
    kb: float,
    prep: Prepared,
    idx: np.ndarray,
    good: np.ndarray,
    x: np.ndarray,
    lam: np.ndarray,
    scale_meas: np.ndarray,
    intr: CameraIntrinsics,
    cfg: ManoFitConfig,
    targets: np.ndarray,
    reg_mean: np.ndarray,
    pinky: bool,
) -> np.ndarray:
    """Measure a new hand's size from a rotation-free fit; scale the fit to it, in place.

    From the fit ``x`` (stages 1-4), a copy is refitted with the 3D term rotated onto the fit
    (:func:`.lm.aligned_target`: the 3D input then shapes the articulation only and the 2D alone
    sets the orientation). Its root depth over the fit's root depth, times the current size, is
    the size measurement (``scale_meas``; the tracker keeps a track's median): the fit is scaled
    about the camera centre to it (its projection is unchanged), and keeps its own pose.
    Returns the iterations (len(good),). Hands without a 3D input are left as they are.
    """
    its = np.zeros(len(good), int)
    h = good[prep.has3d[idx[good]]]
    if not len(h):
        return its
    kb_px = _kb_px_from_x(kin, x[h], kb, intr.fx, prep.scale[idx[h]])
    pb = _problem(
        kin,
        kb,
        prep,
        idx[h],
        intr,
        cfg,
        targets,
        reg_mean,
        cfg.fast_w3d_size,
        kb_px,
        pinky=pinky,
        align=True,
    )
    free = lm.MASK_ORIENT | lm.MASK_POSE | lm.MASK_TRANSL
    _, _, _, it, j_free = lm.solve(
        pb, x[h], free, cfg.fast_iters_size, lam=lam[h], stop_rel=cfg.fast_stop_rel
    )
    # a copy that does not explain the 2D (RMS above size_max_rms_rel of the hand's size) is no
    # evidence of the orientation, nor of the size
    keep = _rms_rel(j_free, prep, idx[h], intr) <= cfg.size_max_rms_rel
    h, it, j_free = h[keep], it[keep], j_free[keep]
    if not len(h):
        return its
    z_fit = kin.base_joint(x[h], ROOT, prep.scale[idx[h]])[:, 2]
    s_old = prep.scale[idx[h]]
    s_new = np.clip(s_old * j_free[:, ROOT, 2] / np.maximum(z_fit, 1e-9), *SCALE_RANGE)
    x[h, 48:51] *= (s_new / s_old)[:, None]
    prep.scale[idx[h]] = s_new
    scale_meas[h] = s_new
    its[np.searchsorted(good, h)] = it
    return its


def _rms_rel(
    joints: np.ndarray, prep: Prepared, idx: np.ndarray, intr: CameraIntrinsics
) -> np.ndarray:
    """Return the (n,) 2D RMS of ``joints`` (n, 21, 3) over the hands' box diagonals (in px)."""
    z = np.maximum(joints[..., 2], 1e-9)
    uv = np.stack(
        [intr.fx * joints[..., 0] / z + intr.cx, intr.fy * joints[..., 1] / z + intr.cy], -1
    )
    seen = prep.w2d[idx] > 0
    obs = prep.obs[idx]
    sq = np.where(seen, np.sum((uv - obs) ** 2, -1), 0.0)
    rms = np.sqrt(sq.sum(1) / np.maximum(seen.sum(1), 1))
    lo = np.where(seen[..., None], obs, np.inf).min(1)
    hi = np.where(seen[..., None], obs, -np.inf).max(1)
    return rms / np.maximum(np.linalg.norm(hi - lo, axis=-1), 10.0)


def _depth_stage(
    kin, kb, prep, idx, good, x, lam, scale_meas, intr, cfg, targets, reg_mean, kb_px, pinky
):
    """Run stage 5 (RGB-D) of a new hand, in place on x / lam / scale_meas / prep.scale.

    Measure the root depth and the size; with ``depth_fit_scale`` scale the hand about the camera
    centre to the measured depth (the same image); then refit everything with the root-depth term.
    Returns the iterations (len(good),).
    """
    its = np.zeros(len(good), int)
    zt = depth_targets(kin, x[good], prep, idx[good], cfg)
    d = np.flatnonzero(np.isfinite(zt))
    if not len(d) or cfg.fast_w_depth <= 0:
        return its
    g = good[d]
    scale_meas[g] = scale_from_depth(kin, x[g], prep, idx[g], intr, zt[d])
    if cfg.depth_fit_scale:
        s_old = prep.scale[idx[g]]
        s_new = np.where(np.isfinite(scale_meas[g]), np.clip(scale_meas[g], *SCALE_RANGE), s_old)
        x[g, 48:51] *= (s_new / s_old)[:, None]
        prep.scale[idx[g]] = s_new
        zt[d] = depth_targets(kin, x[g], prep, idx[g], cfg)
    keep = np.isfinite(zt[d])
    g, zg = g[keep], zt[d][keep]
    if not len(g):
        return its
    pb = _problem(
        kin,
        kb,
        prep,
        idx[g],
        intr,
        cfg,
        targets,
        reg_mean,
        cfg.fast_w3d,
        kb_px[g],
        pinky=pinky,
        depth=zg,
    )
    free = lm.MASK_ORIENT | lm.MASK_POSE | lm.MASK_TRANSL
    x[g], _, lam[g], it, _ = lm.solve(
        pb, x[g], free, cfg.fast_iters_full, lam=lam[g], stop_rel=cfg.fast_stop_rel
    )
    its[np.searchsorted(good, g)] = it
    return its


def _search_orientation(kin, kb, prep, idx, intr, cfg, targets, reg_mean, pinky):
    """Search the orientation when there is no canonical pose: 12 tries per hand, keep the best.

    Each try solves the translation by least squares and runs a short 2D fit.
    """
    n = len(idx)
    cand = _orientation_candidates(n)
    m = len(cand) // n
    rep = np.repeat(idx, m)
    x = np.zeros((len(cand), 51))
    x[:, 0:3] = cand
    x[:, 3:48] = reg_mean
    okc, _ = _place(kin, x, prep, rep, intr, "linear")
    pb = _problem(
        kin, kb, prep, rep, intr, cfg, targets, reg_mean, 0.0, prep.kb_px[rep], pinky=pinky
    )
    free = lm.MASK_ORIENT | lm.MASK_TRANSL | lm.MASK_POSE
    x, cost, _, it, _ = lm.solve(pb, x, free, 8, stop_rel=cfg.fast_stop_rel, active=okc)
    cost = np.where(okc, cost, np.inf).reshape(n, m)
    best = np.argmin(cost, 1)
    sel = np.arange(n) * m + best
    ok = np.isfinite(cost[np.arange(n), best])
    msgs = ["" if o else "could not place the hand in front of the camera" for o in ok]
    return x[sel], ok, msgs, it.reshape(n, m).sum(1)


def fast_track(
    kin: KinematicsNP,
    kb: float,
    prep: Prepared,
    idx: np.ndarray,
    intr: CameraIntrinsics,
    cfg: ManoFitConfig,
    targets: np.ndarray,
    reg_mean: np.ndarray,
    x_prev: np.ndarray,
    lam_prev: np.ndarray,
    pinky: bool = False,
) -> FastOutput:
    """Fit everything warm-started (2D + L_reg + 3D term) from the previous frame's state.

    The previous frame gives the parameters and the damping.
    """
    kb_px = _kb_px_from_x(kin, x_prev, kb, intr.fx, prep.scale[idx])
    zt = np.full(len(idx), np.nan)
    if cfg.fast_w_depth > 0:
        zt = depth_targets(kin, x_prev, prep, idx, cfg)
    has_d = np.isfinite(zt).any()
    pb = _problem(
        kin,
        kb,
        prep,
        idx,
        intr,
        cfg,
        targets,
        reg_mean,
        cfg.fast_w3d_track,
        kb_px,
        pinky=pinky,
        depth=zt if has_d else None,
    )
    free = lm.MASK_ORIENT | lm.MASK_POSE | lm.MASK_TRANSL
    x, _, lam, it, joints = lm.solve(
        pb,
        x_prev,
        free,
        cfg.fast_iters_track,
        lam=np.maximum(lam_prev, 1e-5),
        stop_rel=cfg.fast_stop_rel_track,
    )
    meas = scale_from_depth(kin, x, prep, idx, intr, zt) if has_d else np.full(len(idx), np.nan)
    return FastOutput(x, lam, it, joints, np.ones(len(idx), bool), [""] * len(idx), meas)


def fast_supervised(
    kin: KinematicsNP,
    kb: float,
    prep: Prepared,
    idx: np.ndarray,
    intr: CameraIntrinsics,
    cfg: ManoFitConfig,
    x_init: np.ndarray,
    reg_mean: np.ndarray,
    iters: int = 50,
    pinky: bool = False,
) -> FastOutput:
    """Supervised fit: 2D loss on the given joints + L_reg + a prior to the user's initial pose."""
    pb = lm.Problem(
        kin=kin,
        fx=intr.fx,
        fy=intr.fy,
        cx=intr.cx,
        cy=intr.cy,
        kb=kb,
        obs=prep.obs[idx],
        w2d=prep.w2d[idx],
        target=None,
        w3d=np.zeros(len(idx)),
        reg_mean=reg_mean,
        prior_x=np.array(x_init, np.float64),
        prior=cfg.supervised_prior,
        min_depth=cfg.min_depth_m,
        max_depth=cfg.max_depth_m,
        pinky_coupling=pinky,
        scale=prep.scale[idx],
    )
    free = lm.MASK_ORIENT | lm.MASK_POSE | lm.MASK_TRANSL
    x, _, lam, it, joints = lm.solve(pb, x_init, free, iters, stop_rel=cfg.fast_stop_rel * 0.1)
    return FastOutput(x, lam, it, joints, np.ones(len(idx), bool), [""] * len(idx))
