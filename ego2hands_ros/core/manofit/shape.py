# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Hand shape (bone proportions) estimation: a joint fit of the shape parameters with the pose.

The paper keeps the default shape ("we use the default shape parameter alpha = 0 ...
shape-fitting requires multi-view data"). This module is this project's deviation: the shape
parameters (the open model's 10 linear directions, or MANO's betas with a MANO file) are fitted
together with orientation, articulation and translation, on the same costs as the fast solver's
last stage (L_2d + the 3D canonical term + L_reg), plus a Gaussian prior on the shape:

    E(x, s) = E_fast(x; skeleton(s)) + w_prior * sum_i ((s_i - mu_i) / sd)^2

``w_prior`` is a squared pixel figure: ``(shape_sigma_rel * key bone in px)^2``, i.e. the prior
counts as much as a 2D error of ``shape_sigma_rel`` key bones per unit of shape. The 3D
canonical target is rebuilt with the current shape's bone lengths at every step (so it
constrains bone *directions*, never lengths) and the key bone of the 3D term is the current
shape's.

What one camera can tell: the proportions (finger lengths relative to the palm, palm width,
thumb base) through the 2D keypoints, given the bone directions the 2D and the 3D canonical pose
fix together. It cannot tell absolute size: a hand s times larger and s times farther away
projects the same, and the canonical pose is key-bone normalised, so the direction that scales
the whole hand about the camera centre (with the depth) is left to the prior.

The step is Levenberg-Marquardt over the free pose axes, the translation and the 10 shape
values; the shape columns of the Jacobian are forward differences of the residual (the joints
are linear in the shape, the rebuilt target and key bone are not).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..handmodel import HandModel
from ..handmodel.kinematics import KinematicsNP
from ..joints import PARENTS
from ..types import CameraIntrinsics
from . import lm
from .config import ManoFitConfig
from .fast import _problem as fast_problem
from .init import ROOT, resize_bones
from .prepare import Prepared

NUM_SHAPE = 10
_EPS = 1e-4  # forward-difference step, shape units
_FREE = lm.MASK_ORIENT | lm.MASK_POSE | lm.MASK_TRANSL
_PARENTS = [PARENTS[k] for k in range(1, 21)]


class ShapeBasis:
    """The model's joint-level shape space: skeletons and bone proportions for any shape."""

    def __init__(self, model: HandModel) -> None:
        self.template = model.rest_joints_np(None)
        self.dirs = model.joint_shapedirs.detach().cpu().double().numpy()  # (21, 3, 10)
        self.frames = model.rest_frames.detach().cpu().double().numpy()
        self.hands_mean = model.hands_mean.detach().cpu().double().numpy()
        self._dir_kins = [
            KinematicsNP(self.dirs[:, :, k], self.frames, self.hands_mean) for k in range(10)
        ]

    def rest(self, shape: np.ndarray) -> np.ndarray:
        """(21, 3) rest joints of one shape (10,)."""
        return self.template + self.dirs @ np.asarray(shape, np.float64)

    def joint_jacobian(self, x: np.ndarray, scale: float = 1.0) -> np.ndarray:
        """Return d joints / d shape (21, 3, 10) at the parameters ``x`` (51,) and size ``scale``.

        It is the forward kinematics of the shape directions (the joints are linear in the shape).
        """
        x0 = np.array(x, np.float64)[None]
        x0[:, 48:51] = 0.0
        return scale * np.stack([k.forward(x0, False)[0][0] for k in self._dir_kins], -1)

    def kinematics(self, shape: np.ndarray) -> KinematicsNP:
        return KinematicsNP(self.rest(shape), self.frames, self.hands_mean)

    def key_bone(self, shape: np.ndarray) -> float:
        r = self.rest(shape)
        return float(np.linalg.norm(r[ROOT] - r[0]))

    def size(self, shape: np.ndarray) -> float:
        """Return the hand's size: the sum of its 20 bone lengths (metres)."""
        r = self.rest(shape)
        return float(np.linalg.norm(r[1:] - r[_PARENTS], axis=-1).sum())

    def template_shape(self) -> np.ndarray:
        """Return the minimum-norm shape d (10,) with dirs @ d = template.

        Shape ``beta`` has the rest joints ``dirs @ (beta + d)``, so ``f (beta + d) - d`` is the
        same hand ``f`` times larger.
        """
        return np.linalg.lstsq(self.dirs.reshape(63, -1), self.template.reshape(63), rcond=None)[0]

    def scale_direction(self) -> np.ndarray:
        """Return the unit shape direction (10,) that scales the whole rest skeleton.

        It is the minimum-norm solution of dirs @ d = template (:meth:`template_shape`): along it
        a hand grows uniformly, which one camera cannot tell from a change of distance.
        """
        d = self.template_shape()
        return d / np.linalg.norm(d)

    def proportion_space(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the proportion directions (m, 10) and an orthonormal basis of the rest (10, k).

        The proportion directions are orthonormal and orthogonal to :meth:`scale_direction` and
        to the directions that move no joint (the open model's 10 directions span 9).
        """
        u, sv, vt = np.linalg.svd(self.dirs.reshape(63, -1), full_matrices=True)
        null = vt[int(np.sum(sv > 1e-9 * sv[0])) :]
        fixed = np.linalg.qr(np.concatenate([self.scale_direction()[None], null]).T)[0]
        _, _, wt = np.linalg.svd(fixed.T, full_matrices=True)
        return wt[fixed.shape[1] :], fixed

    @staticmethod
    def with_scale_of(shape: np.ndarray, reference: np.ndarray, fixed: np.ndarray) -> np.ndarray:
        """Return ``shape`` with its components along ``fixed`` set to ``reference``'s.

        ``fixed`` (10, k) has orthonormal columns (from :meth:`proportion_space`).
        """
        s = np.asarray(shape, np.float64)
        return s + fixed @ (fixed.T @ (np.asarray(reference, np.float64) - s))

    def rel_kb(self, shape: np.ndarray) -> np.ndarray:
        """(21, 3) rest joints centred at the middle MCP, in key-bone units."""
        r = self.rest(shape)
        return (r - r[ROOT]) / float(np.linalg.norm(r[ROOT] - r[0]))


@dataclass
class ShapeFit:
    """Result of :func:`fit_shape` for a batch of n hands.

    x (n, 51), shape (n, 10), joints (n, 21, 3) right-hand geometry, iterations (n,), cost (n,).
    """

    x: np.ndarray
    shape: np.ndarray
    joints: np.ndarray
    iterations: np.ndarray
    cost: np.ndarray


def _problem(
    basis: ShapeBasis,
    shape: np.ndarray,
    prep: Prepared,
    i: int,
    intr: CameraIntrinsics,
    cfg: ManoFitConfig,
    reg_mean: np.ndarray,
    kb_px: float,
    w3d: float,
    pinky: bool,
) -> lm.Problem:
    # the tracker's own problem builder, so every ManoFitConfig term reaches the shape stage too;
    # only the 3D target differs: the canonical pose resized to this shape's bones
    targets = prep.canonical
    if prep.has3d[i] and w3d > 0:
        targets = prep.canonical.copy()
        targets[i] = resize_bones(prep.canonical[i : i + 1], basis.rel_kb(shape))[0]
    return fast_problem(
        basis.kinematics(shape),
        basis.key_bone(shape),
        prep,
        np.array([i]),
        intr,
        cfg,
        targets,
        reg_mean,
        w3d,
        np.array([kb_px]),
        pinky=pinky,
    )


def _residual(basis, shape, x, args, prior_w, mu, cols, jacobian):
    pb = _problem(basis, shape, *args)
    r, jm, joints = lm.residuals(pb, x[None], jacobian, cols)
    rp = np.sqrt(prior_w) * (shape - mu)
    return np.concatenate([r[0], rp]), (None if jm is None else jm[0]), joints[0], pb


def shape_columns(
    pb: lm.Problem,
    jx: np.ndarray,
    cols: np.ndarray,
    joints: np.ndarray,
    dp: np.ndarray,
    dtarget: "np.ndarray | None",
    dkb: np.ndarray,
    prior_w: float,
    space: np.ndarray,
) -> np.ndarray:
    """Return the Jacobian columns of the stacked residual along the shape directions.

    Rows: lm.residuals' rows, then the shape prior's; columns: ``space`` (nz, 10). Inputs: the
    derivatives of the joints ``dp`` (21, 3, nz), of the rebuilt 3D target ``dtarget``
    (21, 3, nz) and of the key bone ``dkb`` (nz,). The joints are linear in the shape; each 2D
    (and depth) row depends on one joint, whose derivative is the row's translation columns; a 3D
    row is (p_k - p_9) / kb - target_k.
    """
    t = np.searchsorted(cols, [48, 49, 50])
    rows = []
    if pb.use_2d:
        d2 = jx[:42, t].reshape(21, 2, 3)  # d residual / d joint k (its translation columns)
        rows.append(np.einsum("kac,kcz->kaz", d2, dp).reshape(42, -1))
    n = 42 if pb.use_2d else 0
    if pb.target is not None:
        kb = pb.kb * (1.0 if pb.scale is None else float(pb.scale[0]))
        rel = (joints - joints[9])[..., None] / kb
        d3 = (dp - dp[9]) / kb - rel * (dkb / pb.kb) - dtarget
        rows.append(np.sqrt(pb.w3d[0]) * d3.reshape(63, -1))
        n += 63
    if pb.depth_target is not None and pb.w_depth > 0:
        rows.append(jx[n : n + 1, t] @ dp[9])
        n += 1
    rows.append(np.zeros((len(jx) - n, dp.shape[-1])))  # L_reg (and a prior): no shape
    rows.append(np.sqrt(prior_w) * space.T)
    return np.concatenate(rows)


def _target_derivatives(
    basis: ShapeBasis,
    shape: np.ndarray,
    canonical: np.ndarray,
    space: np.ndarray,
    target: "np.ndarray | None",
) -> tuple["np.ndarray | None", np.ndarray]:
    """Return forward differences along ``space`` of the rebuilt 3D target and the key bone.

    Shapes (21, 3, nz) (None without a target) and (nz,).
    """
    kb0 = basis.key_bone(shape)
    dkb = np.array([basis.key_bone(shape + _EPS * d) - kb0 for d in space]) / _EPS
    if target is None:
        return None, dkb
    dt = [resize_bones(canonical[None], basis.rel_kb(shape + _EPS * d))[0] for d in space]
    return (np.stack(dt, -1) - target[0][..., None]) / _EPS, dkb


def fit_shape(
    model: HandModel,
    prep: Prepared,
    idx: np.ndarray,
    intr: CameraIntrinsics,
    cfg: ManoFitConfig,
    x0: np.ndarray,
    reg_mean: np.ndarray,
    shape0: "np.ndarray | None" = None,
    prior_mean: "np.ndarray | None" = None,
    iters: "int | None" = None,
    pinky: bool = False,
    basis: "ShapeBasis | None" = None,
) -> ShapeFit:
    """Fit shape + pose of hands ``idx`` (one at a time) from the fits ``x0`` (n, 51).

    ``shape0`` (n, 10) is the start (default 0), ``prior_mean`` (10,) or (n, 10) the prior's
    mean (default 0); the prior's strength is ``cfg.shape_sigma_rel`` (see the module
    docstring), the 3D term's weight ``cfg.fast_w3d``.
    """
    basis = ShapeBasis(model) if basis is None else basis
    n = len(idx)
    iters = cfg.shape_iters if iters is None else iters
    shapes = np.zeros((n, NUM_SHAPE)) if shape0 is None else np.array(shape0, np.float64)
    mus = np.broadcast_to(
        np.zeros(NUM_SHAPE) if prior_mean is None else np.asarray(prior_mean, np.float64),
        (n, NUM_SHAPE),
    )
    free = _FREE.copy()
    if pinky:
        free[3 + 21] = False
    cols = np.flatnonzero(free)
    xs = np.array(x0, np.float64)
    joints = np.zeros((n, 21, 3))
    its = np.zeros(n, int)
    costs = np.zeros(n)
    lim = cfg.shape_max_abs
    space, grad = basis.proportion_space()
    for n_, i in enumerate(idx):
        mu = mus[n_]

        def constrain(v: np.ndarray) -> np.ndarray:
            return basis.with_scale_of(np.clip(v, -lim, lim), mu, grad)

        x, s = xs[n_].copy(), constrain(shapes[n_])
        kb_px = float(prep.kb_px[i])
        prior_w = (cfg.shape_sigma_rel * kb_px) ** 2
        args = (prep, int(i), intr, cfg, reg_mean, kb_px, cfg.fast_w3d, pinky)
        r, jx, j, pb = _residual(basis, s, x, args, prior_w, mus[n_], cols, True)
        cost = float(r @ r)
        lam = cfg.fast_lambda0
        for _ in range(iters):
            dp = basis.joint_jacobian(x, float(prep.scale[i])) @ space.T
            dt, dkb = _target_derivatives(basis, s, prep.canonical[i], space, pb.target)
            js = shape_columns(pb, jx, cols, j, dp, dt, dkb, prior_w, space)
            jx_all = np.concatenate([jx, np.zeros((NUM_SHAPE, len(cols)))])
            jm = np.concatenate([jx_all, js], 1)
            a = jm.T @ jm
            g = jm.T @ r
            d = np.diag(a)
            step = np.linalg.solve(a + lam * np.diag(d) + 1e-9 * np.eye(len(d)), -g)
            xn = x.copy()
            xn[cols] += step[: len(cols)]
            sn = constrain(s + step[len(cols) :] @ space)
            xn = lm.project(_problem(basis, sn, *args), xn[None])[0]
            rn, jxn, jn, pbn = _residual(basis, sn, xn, args, prior_w, mus[n_], cols, True)
            cn = float(rn @ rn)
            its[n_] += 1
            if np.isfinite(cn) and cn < cost:
                rel = (cost - cn) / max(cost, 1e-12)
                x, s, r, jx, j, pb, cost = xn, sn, rn, jxn, jn, pbn, cn
                lam = max(lam / 3.0, 1e-7)
                if rel < cfg.fast_stop_rel:
                    break
            else:
                lam = lam * 10.0
                if lam > 1e7:
                    break
        xs[n_], shapes[n_], joints[n_], costs[n_] = x, s, j, cost
    return ShapeFit(xs, shapes, joints, its, costs)


__all__ = ["ShapeBasis", "ShapeFit", "fit_shape", "NUM_SHAPE"]
