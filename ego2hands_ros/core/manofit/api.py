# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""One-shot fits: supervised (from a user-given pose) and unsupervised (2D->3D conversion)."""

from __future__ import annotations

import time

import numpy as np

from ..errors import InputError
from ..handmodel import HandModel
from ..types import CameraIntrinsics
from . import fast
from .config import HandFitResult, HandObservation, ManoFitConfig
from .prepare import check_intrinsics, prepare
from .shape import fit_shape
from .tracker import Solver, failed_result


def fit_supervised(
    observation: HandObservation,
    intrinsics: CameraIntrinsics,
    pose: np.ndarray,
    global_orient: np.ndarray,
    transl: np.ndarray,
    model: HandModel | None = None,
    config: ManoFitConfig = ManoFitConfig(),
    iterations: int = 50,
    shape: "np.ndarray | None" = None,
) -> HandFitResult:
    """Refine a user-given pose on any subset (1..21) of 2D joints (paper: "Supervised ManoFit").

    Minimises L_2d (real K) + L_reg (mean (min+max)/2) from the initial parameters (pose (45,),
    global_orient (3,), transl (3,) metres, as the model defines them for the observation's side).
    The ``fast`` solver adds a weak prior to the initial parameters so that fits on very few joints
    stay near the user's pose; ``adam`` runs the paper's stage 4 (lr 0.01, stop when the loss has
    not improved for 10 iterations). ``shape`` (10,): the hand's shape, kept fixed (e.g. from a
    conversion's shape stage; None = the default shape 0, the paper's).
    """
    from ..handmodel.limits import POSE_MEAN_NP

    t0 = time.perf_counter()
    why = check_intrinsics(intrinsics)
    if why is not None:
        raise InputError(why)
    sv = Solver(model, config)
    prep = prepare([observation], intrinsics, config, min_joints=1)
    if not prep.ok[0]:
        return failed_result(prep.sides[0], prep.messages[0])
    try:
        x0 = np.concatenate(
            [
                np.asarray(global_orient, float).reshape(3),
                np.asarray(pose, float).reshape(45),
                np.asarray(transl, float).reshape(3),
            ]
        )[None]
    except ValueError as err:
        raise InputError(
            f"initial parameters need pose (45,), global_orient (3,), transl (3,): {err}"
        ) from err
    if not np.all(np.isfinite(x0)):
        raise InputError("initial parameters must be finite")
    try:
        sh = np.zeros(10) if shape is None else np.asarray(shape, float).reshape(10)
    except ValueError as err:
        raise InputError(f"shape must have 10 values: {err}") from err
    if not np.all(np.isfinite(sh)):
        raise InputError("shape must be finite")
    kin, kb = sv.kin, sv.kb
    if np.any(sh != 0):
        kin, kb = sv.shape_basis.kinematics(sh), sv.shape_basis.key_bone(sh)
    idx = np.array([0])
    if config.solver == "fast":
        o = fast.fast_supervised(
            kin, kb, prep, idx, intrinsics, config, x0, POSE_MEAN_NP, iterations, sv.pinky
        )
    else:
        o = _adam_supervised(sv, prep, intrinsics, x0, iterations, sh)
    targets = np.zeros((1, 21, 3))
    return sv.result(
        prep,
        0,
        o.x[0],
        o.joints[0],
        0,
        "new",
        int(o.iterations[0]),
        (time.perf_counter() - t0) * 1e3,
        targets,
        intrinsics,
        shape=sh if np.any(sh != 0) else None,
    )


def _adam_supervised(sv: Solver, prep, intr, x0, iterations, shape):
    import torch

    from ..handmodel.limits import POSE_MEAN, POSE_REG_WEIGHTS, clamp_pose
    from .fast import FastOutput

    cfg = sv.config
    params = torch.tensor(
        np.concatenate([x0[:, :48], x0[:, 48:] * 100.0], 1),
        dtype=torch.float32,
        requires_grad=True,
    )
    opt = torch.optim.Adam([params], lr=cfg.adam_lr[3], betas=cfg.adam_betas)
    beta = torch.tensor(np.asarray(shape, float)[None], dtype=torch.float32)
    obs = torch.tensor(prep.obs, dtype=torch.float32)
    valid = torch.tensor(prep.w2d > 0)
    scale = cfg.canvas_px / max(intr.width, intr.height)
    best, since, its = float("inf"), 0, 0
    for its in range(1, max(iterations, 1) * 6 + 1):
        opt.zero_grad()
        pc = clamp_pose(params[:, 3:48])
        j = sv.model(beta, pc, params[:, :3], params[:, 48:] / 100.0).joints
        uv = intr.project(j, min_z=1e-4)
        loss = ((((uv - obs) * scale) ** 2).sum(-1) * valid).sum() + (
            ((pc - POSE_MEAN) ** 2) * POSE_REG_WEIGHTS
        ).sum()
        if loss.item() < best - 1e-6:
            best, since = loss.item(), 0
        else:
            since += 1
            if since >= 10:  # the paper: stop when the loss ceases to improve for 10 iterations
                break
        loss.backward()
        opt.step()
    with torch.no_grad():
        pc = clamp_pose(params[:, 3:48])
        j = sv.model(beta, pc, params[:, :3], params[:, 48:] / 100.0).joints
        x = torch.cat([params[:, :3], pc, params[:, 48:] / 100.0], 1).double().numpy()
    return FastOutput(x, np.zeros(1), np.array([its]), j.double().numpy(), np.ones(1, bool), [""])


def fit_unsupervised(
    observations: list[HandObservation],
    intrinsics: CameraIntrinsics,
    model: HandModel | None = None,
    config: ManoFitConfig = ManoFitConfig(),
    shape_prior: "np.ndarray | None" = None,
) -> list[HandFitResult]:
    """Fit full 2D keypoints + 3D canonical poses in 4 stages (paper: "Unsupervised ManoFit").

    This is the 2D->3D dataset conversion. All observations are independent instances, solved in
    one batch. With ``config.shape_fit`` a fifth stage (this project's, :mod:`.shape`) fits each
    hand's shape with its pose; the results carry the shape. Bad instances come back with
    ``ok=False``; never raises for bad keypoints. ``shape_prior`` (10,): the shape stage's prior
    mean and start (default 0, the model's default shape; e.g. a dataset's mean shape,
    :mod:`~ego2hands_ros.evaluation.conversion`'s second pass).
    """
    t0 = time.perf_counter()
    why = check_intrinsics(intrinsics)
    if why is not None:
        return [failed_result(getattr(o, "side", 1), why) for o in observations]
    sv = Solver(model, config)
    prep = prepare(list(observations), intrinsics, config)
    targets = sv.targets(prep)
    results: list[HandFitResult] = [
        failed_result(prep.sides[i], prep.messages[i]) for i in range(len(observations))
    ]
    idx = np.flatnonzero(prep.ok)
    if len(idx) == 0:
        return results
    o = sv.initialise(prep, idx, intrinsics, targets, schedule="convert")
    shapes = None
    if config.shape_fit:
        good = np.flatnonzero(o.ok)
        shapes = np.zeros((len(idx), 10))
        if len(good):
            f = fit_shape(
                sv.model,
                prep,
                idx[good],
                intrinsics,
                config,
                o.x[good],
                sv.reg_mean,
                shape0=None if shape_prior is None else np.tile(shape_prior, (len(good), 1)),
                prior_mean=shape_prior,
                pinky=sv.pinky,
                basis=sv.shape_basis,
            )
            o.x[good], o.joints[good], shapes[good] = f.x, f.joints, f.shape
            o.iterations[good] += f.iterations
    per = (time.perf_counter() - t0) * 1e3 / len(idx)
    for n, i in enumerate(idx):
        if not o.ok[n]:
            results[i] = failed_result(prep.sides[i], o.messages[n] or "initialisation failed")
            continue
        results[i] = sv.result(
            prep,
            i,
            o.x[n],
            o.joints[n],
            int(i),
            "new",
            int(o.iterations[n]),
            per,
            targets,
            intrinsics,
            shape=None if shapes is None else shapes[n],
        )
    return results
