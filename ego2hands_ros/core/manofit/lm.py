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
from dataclasses import dataclass, field

import numpy as np

from ..geometry.align import rotate_onto
from ..handmodel.kinematics import KinematicsNP, PosedState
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
    # per-problem constants of the residuals (filled on first use: the fields above must not be
    # changed after it)
    _consts: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def consts(self) -> dict:
        """Return the residuals' terms that do not depend on x (computed once per problem)."""
        c = self._consts
        if c:
            return c
        if self.use_2d:
            c["sw"] = np.sqrt(self.w2d)
            c["seen"] = c["sw"] > 0
            c["u"], c["v"] = self.obs[..., 0], self.obs[..., 1]
        if self.target is not None:
            s = np.sqrt(self.w3d)[:, None, None]
            kb = (
                self.kb
                if self.scale is None
                else self.kb * np.asarray(self.scale, np.float64)[:, None, None]
            )
            c["s3d"], c["kb3d"] = s, kb
            c["f3d"], c["t3d"] = s / kb, s * self.target
        c["reg_mean"] = self.reg_mean[_REG_IDX]
        return c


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
    the caller evaluates the same columns many times. Rows: 2D (42), 3D (63, with a target),
    root depth (1, with a depth target), L_reg, prior (51, supervised).
    """
    cols = _ALL_COLS if cols is None else cols
    r, joints, ev = evaluate(pb, x)
    jm = residual_jacobian(pb, x, ev, cols, reg_jac) if jacobian else None
    return r, jm, joints


@dataclass
class Evaluation:
    """The intermediate values of :func:`evaluate` that :func:`residual_jacobian` reuses."""

    posed: PosedState
    iz: np.ndarray | None = None  # (B, 21) inverse depths (2D term)
    xz: np.ndarray | None = None  # (B, 21) x / z
    yz: np.ndarray | None = None  # (B, 21) y / z
    sw: np.ndarray | None = None  # (B, 21) per-joint 2D weights (Huber factor included)
    f3d: np.ndarray | None = None  # (B, 1, 1) sqrt(w3d) / key bone (3D term)
    sd: np.ndarray | None = None  # (B,) depth term weight
    rows: int = 0  # residual rows


def evaluate(pb: Problem, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, Evaluation]:
    """Return the residuals r (B, M) and joints (B, 21, 3) at ``x``, without the Jacobian.

    The third value lets :func:`residual_jacobian` add the Jacobian at the same ``x`` later (a
    solver needs it only for the steps it accepts); ``residuals`` is the two together.
    """
    joints, posed = pb.kin.pose(x, pb.scale)
    ev = Evaluation(posed)
    rs = []
    b = x.shape[0]
    c = pb.consts()
    if pb.use_2d:
        z = np.maximum(joints[..., 2], 1e-4)
        iz = 1.0 / z
        xz, yz = joints[..., 0] * iz, joints[..., 1] * iz
        sw, seen = c["sw"], c["seen"]
        du = np.where(seen, pb.fx * xz + pb.cx - c["u"], 0.0)
        dv = np.where(seen, pb.fy * yz + pb.cy - c["v"], 0.0)
        if pb.robust_px > 0:
            sw = sw * huber_factor(np.hypot(du, dv), pb.robust_px)
        r2 = np.empty((b, 21, 2))
        r2[..., 0] = sw * du
        r2[..., 1] = sw * dv
        rs.append(r2.reshape(b, 42))
        ev.iz, ev.xz, ev.yz, ev.sw = iz, xz, yz, sw
    if pb.target is not None:
        f = c["f3d"]
        rel = joints - joints[:, 9:10]
        if pb.align_target:
            target = c["s3d"] * aligned_target(pb.target, rel / c["kb3d"])
        else:
            target = c["t3d"]
        rs.append((f * rel - target).reshape(b, 63))
        ev.f3d = f
    if pb.depth_target is not None and pb.w_depth > 0:
        has = np.isfinite(pb.depth_target)
        sd = np.where(has, np.sqrt(pb.w_depth), 0.0)
        rs.append((sd * (joints[:, 9, 2] - np.where(has, pb.depth_target, 0.0)))[:, None])
        ev.sd = sd
    if pb.use_reg:
        rs.append(_REG_SW * (x[:, _REG_COLS] - c["reg_mean"]))
    if pb.prior_x is not None and pb.prior > 0:
        sp = np.sqrt(pb.prior) / _PRIOR_SCALE
        rs.append(sp * (x - pb.prior_x))
    r = np.concatenate(rs, 1) if len(rs) > 1 else rs[0]
    ev.rows = r.shape[1]
    return r, joints, ev


def residual_jacobian(
    pb: Problem,
    x: np.ndarray,
    ev: Evaluation,
    cols: np.ndarray,
    reg_jac: np.ndarray | None = None,
) -> np.ndarray:
    """Return the (B, M, len(cols)) Jacobian of the residuals :func:`evaluate` gave at ``x``."""
    nc = len(cols)
    b = x.shape[0]
    if bool(np.all(cols >= 48)):
        # translation only (the projection stage): those Jacobian columns are the identity
        jac = np.zeros((b, 21, 3, nc))
        jac[:, :, cols - 48, np.arange(nc)] = 1.0
    elif pb.pinky_coupling:
        jac = pb.kin.jacobian(ev.posed)
        jac[..., 3 + 23] -= jac[..., 3 + 21]  # a fresh array from jacobian()
        jac = jac[..., cols]
    else:
        jac = pb.kin.jacobian(ev.posed, cols)
    if pb.use_2d:
        jm = np.empty((b, ev.rows, nc))
    else:  # the 3D block's layout (rows contiguous per column), as it comes from jac[..., cols]
        jm = np.empty((b, nc, ev.rows)).transpose(0, 2, 1)
    row = 0
    if pb.use_2d:
        jz = jac[:, :, 2]
        jm[:, 0:42:2] = (ev.sw * pb.fx * ev.iz)[..., None] * (jac[:, :, 0] - ev.xz[..., None] * jz)
        jm[:, 1:42:2] = (ev.sw * pb.fy * ev.iz)[..., None] * (jac[:, :, 1] - ev.yz[..., None] * jz)
        row = 42
    if pb.target is not None:
        jm[:, row : row + 63] = (ev.f3d[..., None] * (jac - jac[:, 9:10])).reshape(b, 63, nc)
        row += 63
    if ev.sd is not None:
        jm[:, row] = ev.sd[:, None] * jac[:, 9, 2, :]
        row += 1
    if pb.use_reg:
        jr = reg_jacobian(cols) if reg_jac is None else reg_jac
        jm[:, row : row + len(jr)] = jr
        row += len(jr)
    if pb.prior_x is not None and pb.prior > 0:
        jm[:, row : row + 51] = np.diag(np.sqrt(pb.prior) / _PRIOR_SCALE)[:, cols]
    return jm


def aligned_target(target: np.ndarray, rel: np.ndarray) -> np.ndarray:
    """Return the (B, 21, 3) 3D target rotated onto ``rel`` (B, 21, 3), both about joint 9.

    The rotation is the least-squares one (Kabsch, uncentred): the 3D term then measures
    articulation only and leaves the global orientation to the 2D term. At the optimal rotation
    the cost's gradient does not involve the rotation's own derivative, so the Jacobian keeps it
    fixed.
    """
    return rotate_onto(target, rel)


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
_REG_COLS = 3 + _REG_IDX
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
    moved = True  # x changed since the normal equations were last formed
    for it in range(iters):
        if done.all():
            break
        last = it == iters - 1  # the last candidate's Jacobian would never be used
        if moved:  # after a step no hand took, J^T J and J^T r are those of the last iteration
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
        xn[:, cols] += np.where(done[:, None], 0.0, step) if done.any() else step
        xn = project(pb, xn)
        rn, jointsn, ev = evaluate(pb, xn)
        cn = np.einsum("bm,bm->b", rn, rn)
        # cn < cost is False for a NaN or infinite cn (a cost is >= 0): no finiteness test needed
        not_done = ~done
        better = (cn < cost) & not_done
        its += not_done
        rel = (cost - cn) / np.maximum(cost, 1e-12)
        converged = better & (rel < stop_rel)
        moved = bool(better.any())
        # the candidate's Jacobian only where a hand takes the step (and another step follows)
        jn = residual_jacobian(pb, xn, ev, cols, reg_jac) if moved and not last else None
        if better.all():
            x, r, jm, joints, cost = xn, rn, jn, jointsn, cn
        elif moved:
            x = np.where(better[:, None], xn, x)
            r = np.where(better[:, None], rn, r)
            if not last:
                jm = np.where(better[:, None, None], jn, jm)
            joints = np.where(better[:, None, None], jointsn, joints)
            cost = np.where(better, cn, cost)
        lam = np.where(better, np.maximum(lam / 3.0, 1e-7), np.minimum(lam * 10.0, 1e7))
        done |= converged | (~better & (lam >= 1e7))
    return x, cost, lam, its, joints
