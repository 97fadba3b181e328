# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""The fast solver: batched projected Levenberg-Marquardt on the ManoFit losses.

Cost per hand (squared pixels as the common unit, like the paper's L_fit):

    E = sum_k c_k ||Pi(p_k) - q_k||^2                         (L_2d, real K, any image size)
      + w3d * kb_px^2 * sum_k ||(p_k - p_9)/kb - t_k||^2        (3D canonical term, optional)
      + sum_i omega_i (theta_i - mean_i)^2                       (L_reg, the paper's weights)
      + w_depth (z_9 - z_measured)^2                             (root depth, RGB-D, optional)
      + prior * sum ||(x - x_init) / scale||^2                   (supervised fit only)

with c_k the joint confidences, kb the model's key bone (m), kb_px its current length in pixels and
t the bone-resized canonical target. Parameters are x = [global_orient 3, pose 45, transl 3]; only
axes with a non-empty range move. A step solves (J^T J + lambda diag(J^T J)) d = -J^T r with the
analytic Jacobian of :class:`~ego2hands_ros.core.handmodel.kinematics.KinematicsNP`, is projected
onto the joint limits (and the depth range), and is accepted per hand when the cost drops
(lambda / 3), else lambda * 10. Everything is batched over hands with numpy.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..handmodel.kinematics import KinematicsNP
from ..handmodel.limits import FREE_AXES_NP, POSE_LOWER_NP, POSE_UPPER_NP, POSE_REG_WEIGHTS_NP
from ..handmodel.rotations import wrap_axis_angle_np

ORIENT = slice(0, 3)
POSE = slice(3, 48)
TRANSL = slice(48, 51)
#: masks over the 51 parameters
MASK_ORIENT = np.zeros(51, bool)
MASK_ORIENT[ORIENT] = True
MASK_TRANSL = np.zeros(51, bool)
MASK_TRANSL[TRANSL] = True
MASK_POSE = np.zeros(51, bool)
MASK_POSE[POSE] = FREE_AXES_NP
_PRIOR_SCALE = np.concatenate([np.full(48, 0.2), np.full(3, 0.02)])


@dataclass
class Problem:
    """One batch of hands (right-hand geometry). Shapes: B hands.

    obs: (B, 21, 2) pixels; w2d: (B, 21) per-joint weights (confidence, 0 = missing);
    target: (B, 21, 3) resized canonical target or None; w3d: (B,) weight of the 3D term (already
    multiplied by kb_px^2); reg_mean: (45,); prior_x: (B, 51) or None with prior weight ``prior``.
    """

    kin: KinematicsNP
    fx: float
    fy: float
    cx: float
    cy: float
    kb: float
    obs: np.ndarray
    w2d: np.ndarray
    target: "np.ndarray | None"
    w3d: np.ndarray
    reg_mean: np.ndarray
    use_2d: bool = True
    use_reg: bool = True
    prior_x: "np.ndarray | None" = None
    prior: float = 0.0
    min_depth: float = 0.05
    max_depth: float = 10.0
    pinky_coupling: bool = False
    scale: np.ndarray | None = None  # (B,) hand size relative to the skeleton (None = 1)
    robust_px: float = 0.0  # Huber threshold of each joint's 2D residual (0: squares)
    depth_target: np.ndarray | None = None  # (B,) measured root depth in metres, NaN = none
    w_depth: float = 0.0  # weight of (z_root - depth_target)^2, per m^2
    align_target: bool = False  # rotate the 3D target onto the fit first (articulation only)


def residuals(
    pb: Problem,
    x: np.ndarray,
    jacobian: bool = True,
    cols: np.ndarray | None = None,
    reg_jac: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """Return stacked residuals r (B, M), Jacobian (B, M, C) and the joints (B, 21, 3).

    The Jacobian covers the parameter columns ``cols`` (default all 51; None if not asked).
    ``reg_jac``: the (constant) Jacobian block of L_reg over ``cols`` (:func:`reg_jacobian`), when
    the caller evaluates the same columns many times.
    """
    cols = _ALL_COLS if cols is None else cols
    nc = len(cols)
    # translation only (the projection stage): those Jacobian columns are the identity
    transl_only = jacobian and bool(np.all(cols >= 48))
    joints, jac = pb.kin.forward(x, jacobian and not transl_only, pb.scale)
    if transl_only:
        jac = np.zeros((x.shape[0], 21, 3, nc))
        jac[:, :, cols - 48, np.arange(nc)] = 1.0
    elif jacobian:
        if pb.pinky_coupling:
            jac[..., 3 + 23] -= jac[..., 3 + 21]  # a fresh array from forward()
        jac = jac[..., cols]
    rs, js = [], []
    b = x.shape[0]
    if pb.use_2d:
        z = np.maximum(joints[..., 2], 1e-4)
        iz = 1.0 / z
        xz, yz = joints[..., 0] * iz, joints[..., 1] * iz
        sw = np.sqrt(pb.w2d)
        seen = sw > 0
        du = np.where(seen, pb.fx * xz + pb.cx - pb.obs[..., 0], 0.0)
        dv = np.where(seen, pb.fy * yz + pb.cy - pb.obs[..., 1], 0.0)
        if pb.robust_px > 0:
            sw = sw * huber_factor(np.hypot(du, dv), pb.robust_px)
        r2 = np.empty((b, 21, 2))
        r2[..., 0] = sw * du
        r2[..., 1] = sw * dv
        rs.append(r2.reshape(b, 42))
        if jacobian:
            j2 = np.empty((b, 21, 2, nc))
            jz = jac[:, :, 2]
            j2[:, :, 0] = (sw * pb.fx * iz)[..., None] * (jac[:, :, 0] - xz[..., None] * jz)
            j2[:, :, 1] = (sw * pb.fy * iz)[..., None] * (jac[:, :, 1] - yz[..., None] * jz)
            js.append(j2.reshape(b, 42, nc))
    if pb.target is not None:
        s = np.sqrt(pb.w3d)[:, None, None]
        kb = pb.kb if pb.scale is None else pb.kb * np.asarray(pb.scale, np.float64)[:, None, None]
        f = s / kb
        target = pb.target
        if pb.align_target:
            target = aligned_target(target, (joints - joints[:, 9:10]) / kb)
        rs.append((f * (joints - joints[:, 9:10]) - s * target).reshape(b, 63))
        if jacobian:
            js.append((f[..., None] * (jac - jac[:, 9:10])).reshape(b, 63, nc))
    if pb.depth_target is not None and pb.w_depth > 0:
        has = np.isfinite(pb.depth_target)
        sd = np.where(has, np.sqrt(pb.w_depth), 0.0)
        rs.append((sd * (joints[:, 9, 2] - np.where(has, pb.depth_target, 0.0)))[:, None])
        if jacobian:
            js.append(sd[:, None, None] * jac[:, 9:10, 2, :])
    if pb.use_reg:
        rs.append(_REG_SW * (x[:, 3 + _REG_IDX] - pb.reg_mean[_REG_IDX]))
        if jacobian:
            jr = reg_jacobian(cols) if reg_jac is None else reg_jac
            js.append(np.broadcast_to(jr, (b,) + jr.shape))
    if pb.prior_x is not None and pb.prior > 0:
        sp = np.sqrt(pb.prior) / _PRIOR_SCALE
        rs.append(sp * (x - pb.prior_x))
        if jacobian:
            js.append(np.broadcast_to(np.diag(sp)[:, cols], (b, 51, nc)))
    r = np.concatenate(rs, 1) if len(rs) > 1 else rs[0]
    jm = (np.concatenate(js, 1) if len(js) > 1 else np.array(js[0])) if jacobian else None
    return r, jm, joints


def aligned_target(target: np.ndarray, rel: np.ndarray) -> np.ndarray:
    """Return the (B, 21, 3) 3D target rotated onto ``rel`` (B, 21, 3), both about joint 9.

    The rotation is the least-squares one (Kabsch, uncentred): the 3D term then measures
    articulation only and leaves the global orientation to the 2D term. At the optimal rotation
    the cost's gradient does not involve the rotation's own derivative, so the Jacobian keeps it
    fixed.
    """
    u, _, vt = np.linalg.svd(np.swapaxes(target, 1, 2) @ rel)
    v, ut = np.swapaxes(vt, 1, 2), np.swapaxes(u, 1, 2)
    fix = np.ones((len(target), 3))
    fix[:, 2] = np.where(np.linalg.det(v @ ut) < 0, -1.0, 1.0)
    return np.einsum("bij,bkj->bki", v @ (fix[:, :, None] * ut), target)


def huber_factor(err: np.ndarray, delta: float) -> np.ndarray:
    """Return the factor on a residual of norm ``err`` that turns its square into Huber's loss.

    Huber's loss is err^2 below ``delta`` and 2 delta err - delta^2 above; the weight is held fixed
    in the Jacobian.
    """
    e = np.maximum(err, 1e-12)
    return np.where(err > delta, np.sqrt(np.maximum(2.0 * delta * e - delta**2, 0.0)) / e, 1.0)


_ALL_COLS = np.arange(51)
_REG_IDX = np.flatnonzero((POSE_REG_WEIGHTS_NP > 0) & FREE_AXES_NP)
_REG_SW = np.sqrt(POSE_REG_WEIGHTS_NP[_REG_IDX])
_REG_JAC = np.zeros((len(_REG_IDX), 51))
_REG_JAC[np.arange(len(_REG_IDX)), 3 + _REG_IDX] = _REG_SW


def reg_jacobian(cols: np.ndarray) -> np.ndarray:
    """(n_reg, len(cols)) Jacobian of the L_reg residuals over the parameter columns ``cols``."""
    return _REG_JAC[:, cols]


@functools.lru_cache(maxsize=16)
def _bounds_for(min_depth: float, max_depth: float) -> tuple[np.ndarray, np.ndarray]:
    lo = np.full(51, -np.inf)
    hi = np.full(51, np.inf)
    lo[POSE], hi[POSE] = POSE_LOWER_NP, POSE_UPPER_NP
    lo[50], hi[50] = min_depth, max_depth
    lo.flags.writeable = hi.flags.writeable = False
    return lo, hi


def _bounds(pb: Problem) -> tuple[np.ndarray, np.ndarray]:
    return _bounds_for(float(pb.min_depth), float(pb.max_depth))


def project(pb: Problem, x: np.ndarray) -> np.ndarray:
    """Clip to the limits, wrap the orientation, apply the pinky coupling."""
    lo, hi = _bounds(pb)
    x = np.clip(x, lo, hi)
    x[:, ORIENT] = wrap_axis_angle_np(x[:, ORIENT])
    if pb.pinky_coupling:
        x[:, 3 + 21] = -x[:, 3 + 23]
    return x


def solve(
    pb: Problem,
    x0: np.ndarray,
    free: np.ndarray,
    iters: int,
    lam: np.ndarray | None = None,
    stop_rel: float = 1e-4,
    active: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Run up to ``iters`` LM iterations.

    Parameters
    ----------
    pb
        the problem (targets, weights, model).
    x0
        (B, 51) start.
    free
        (51,) bool mask of the parameters to move.
    iters
        the most iterations.
    lam
        (B,) damping (warm start); default 1e-3.
    stop_rel
        a hand stops when an accepted step lowers its cost by less than this fraction.
    active
        (B,) bool, hands that take part (others are left as they are).

    Returns
    -------
        x (B, 51), cost (B,), lam (B,), iterations (B,) int, joints (B, 21, 3).

    """
    free = free.copy()
    if pb.pinky_coupling:
        free[3 + 21] = False
    cols = np.flatnonzero(free)
    b = x0.shape[0]
    x = project(pb, np.array(x0, np.float64))
    lam = np.full(b, 1e-3) if lam is None else np.array(lam, np.float64)
    done = np.zeros(b, bool) if active is None else ~np.asarray(active, bool)
    its = np.zeros(b, int)
    reg_jac = reg_jacobian(cols)
    r, jm, joints = residuals(pb, x, cols=cols, reg_jac=reg_jac)
    cost = np.einsum("bm,bm->b", r, r)
    diag_idx = np.arange(len(cols))
    for it in range(iters):
        if done.all():
            break
        last = it == iters - 1  # the last candidate's Jacobian would never be used
        jt = np.swapaxes(jm, 1, 2)
        a = jt @ jm
        g = (jt @ r[..., None])[..., 0]
        diag = a[:, diag_idx, diag_idx]
        damped = a.copy()
        damped[:, diag_idx, diag_idx] += lam[:, None] * (diag + 1e-6)
        try:
            step = np.linalg.solve(damped, -g[..., None])[..., 0]
        except np.linalg.LinAlgError:
            step = -g / (np.maximum(diag, 1e-9) * (1 + lam[:, None]))
        xn = x.copy()
        xn[:, cols] += np.where(done[:, None], 0.0, step)
        xn = project(pb, xn)
        rn, jn, jointsn = residuals(pb, xn, jacobian=not last, cols=cols, reg_jac=reg_jac)
        cn = np.einsum("bm,bm->b", rn, rn)
        better = (cn < cost) & ~done & np.isfinite(cn)
        its += ~done
        rel = (cost - cn) / np.maximum(cost, 1e-12)
        converged = better & (rel < stop_rel)
        if better.all():
            x, r, jm, joints, cost = xn, rn, jn, jointsn, cn
        elif better.any():
            x = np.where(better[:, None], xn, x)
            r = np.where(better[:, None], rn, r)
            if not last:
                jm = np.where(better[:, None, None], jn, jm)
            joints = np.where(better[:, None, None], jointsn, joints)
            cost = np.where(better, cn, cost)
        lam = np.where(better, np.maximum(lam / 3.0, 1e-7), np.minimum(lam * 10.0, 1e7))
        done |= converged | (~better & (lam >= 1e7))
    return x, cost, lam, its, joints
