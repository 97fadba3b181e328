# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""The ``adam`` reference solver: the paper's 4 stages with Adam on the torch model.

It runs in two schedules.

Stages (paper, section "Unsupervised ManoFit"): 1 orientation on L_3d; 2 orientation + articulation
on L_3d + L_reg; 3 translation on L_2d; 4 orientation + articulation + translation on L_2d + L_reg.
L_3d = 1e5 * mean((p/kb - L p*)^2) on middle-MCP-centred joints (the paper's lambda); L_2d is the
sum of squared pixel errors measured as on the public code's 400 px canvas (pixel errors times 400
/ max(width, height)), so the public thresholds keep their meaning for any image size.

Schedules (``schedule`` of :meth:`AdamSolver.run`, ``ManoFitConfig.adam_schedule`` while tracking):

* ``convert`` (one-shot fits) and tracking with ``adam_schedule='converged'``: the paper's
  iteration counts 100/100/100/300 and learning rates 1.0/0.01/1.0/0.01 (every parameter of a
  stage), no early stop. Run on every frame with the state kept, this is the accuracy reference of
  ``bench manofit``.
* tracking with ``adam_schedule='public'`` (default): as the authors' public code tracks (read from
  it, see ``../shared/notes/reference-facts.md``; the paper only says "a properly selected
  threshold value" stops each stage): 50/50/50/10 iterations; learning rates 1.0 (orientation), 0.1
  (articulation), 1.0 (translation, on the 2D loss of the palm joints 0, 1, 5, 9, 13, 17 only), and
  in the joint stage 0.05 for orientation and articulation, 0.5 for translation; a stage stops once
  its loss is below 2e4 (3D, stages 1-2) or 1000 (2D, stages 3-4; on the 400 px canvas that is an
  RMS of about 6.9 px).

Translation is optimised in cm, as in the authors' code. Adam moments are kept per hand and stage
across frames (the paper keeps the optimiser state while tracking). Batched over hands with a
hand-written Adam (the same update as torch.optim.Adam) so that every hand keeps its own state and
early stop.
"""

from __future__ import annotations

import numpy as np
import torch

from ..handmodel import HandModel
from ..handmodel.limits import POSE_REG_WEIGHTS, clamp_pose
from ..types import CameraIntrinsics
from .config import ManoFitConfig
from .fast import FastOutput, _place, initial_orientation
from .init import ROOT
from .prepare import Prepared

_STAGE_PARAMS = (("orient",), ("orient", "pose"), ("transl",), ("orient", "pose", "transl"))


class AdamSolver:
    def __init__(
        self, model: HandModel, cfg: ManoFitConfig, kb: float, reg_mean: np.ndarray
    ) -> None:
        self.model = model
        self.cfg = cfg
        self.kb = kb
        self.reg_mean = torch.tensor(reg_mean, dtype=torch.float32)
        self.kin = model.kinematics_np(np.zeros(10))

    def _losses(self, orient, pose, transl_cm, obs, w2d, target, has3d, scale2d, intr, size):
        b = orient.shape[0]
        pc = clamp_pose(pose)
        t = transl_cm[:, None] / 100.0
        j = self.model(torch.zeros(b, 10), pc, orient, transl_cm / 100.0).joints
        j = t + size[:, None, None] * (j - t)  # hand_scale: offsets from the wrist scale
        rel = (j - j[:, ROOT : ROOT + 1]) / (self.kb * size[:, None, None])
        l3d = self.cfg.w3d_paper * ((rel - target) ** 2).mean((1, 2)) * has3d
        uv = intr.project(j, min_z=1e-4)
        l2d = ((((uv - obs) * scale2d) ** 2).sum(-1) * (w2d > 0)).sum(-1)
        lreg = (((pc - self.reg_mean) ** 2) * POSE_REG_WEIGHTS).sum(-1)
        return l3d, l2d, lreg, j

    def run(
        self,
        prep: Prepared,
        idx: np.ndarray,
        intr: CameraIntrinsics,
        targets: np.ndarray,
        x0: np.ndarray,
        states: list[dict],
        new: np.ndarray,
        schedule: str = "track",
    ) -> FastOutput:
        cfg = self.cfg
        n = len(idx)
        x = np.array(x0, np.float64)
        ok = np.ones(n, bool)
        msgs = [""] * n
        if new.any():
            x[new, 3:48] = self.reg_mean.numpy()
            x[new, 50] = cfg.adam_init_depth_cm / 100.0
            # starting orientation: the closed-form palm alignment the fast solver uses (the paper
            # does not state its starting value; from 0 Adam often ends in a mirrored local
            # minimum)
            sel = np.flatnonzero(new & prep.has3d[idx])
            if len(sel):
                x[sel, 0:3] = initial_orientation(self.kin, x[sel], targets[idx[sel]], self.kb)
        public = schedule == "track" and cfg.adam_schedule == "public"
        iters = cfg.adam_iters_track if public else cfg.adam_iters_convert
        obs = torch.tensor(prep.obs[idx], dtype=torch.float32)
        w2d = torch.tensor(prep.w2d[idx], dtype=torch.float32)
        target = torch.tensor(targets[idx], dtype=torch.float32)
        has3d = torch.tensor(prep.has3d[idx], dtype=torch.float32)
        scale2d = cfg.canvas_px / max(intr.width, intr.height)
        size = torch.tensor(prep.scale[idx], dtype=torch.float32)
        params = {
            "orient": torch.tensor(x[:, 0:3], dtype=torch.float32),
            "pose": torch.tensor(x[:, 3:48], dtype=torch.float32),
            "transl": torch.tensor(x[:, 48:51] * 100.0, dtype=torch.float32),
        }
        its = np.zeros(n, int)
        b1, b2 = cfg.adam_betas
        for stage in range(4):
            names = _STAGE_PARAMS[stage]
            active = torch.ones(n, dtype=torch.bool)
            if stage < 2:
                active &= has3d > 0
            if stage == 2 and new.any():
                # the projection algorithm sets the translation on each hand's (re)appearance
                xt = np.concatenate(
                    [
                        params["orient"].numpy(),
                        params["pose"].numpy(),
                        params["transl"].numpy() / 100.0,
                    ],
                    1,
                ).astype(np.float64)
                sel = np.flatnonzero(new)
                xs = xt[sel]
                okp, mp = _place(self.kin, xs, prep, idx[sel], intr, cfg.translation_init)
                params["transl"][sel] = torch.tensor(xs[:, 48:51] * 100.0, dtype=torch.float32)
                for k, (o, m) in zip(sel, zip(okp, mp)):
                    ok[k] = ok[k] and o
                    msgs[k] = m
            lr = _learning_rates(cfg, stage, public)
            w2d_stage = w2d
            if public and stage == 2:
                palm = torch.zeros(21)
                palm[list(cfg.adam_public_transl_joints)] = 1.0
                w2d_stage = w2d * palm
            for name in names:
                for k in range(n):
                    st = states[k].setdefault((stage, name), None)
                    if st is None:
                        states[k][(stage, name)] = [
                            np.zeros(params[name].shape[1]),
                            np.zeros(params[name].shape[1]),
                            0,
                        ]
            for _ in range(iters[stage]):
                if not bool(active.any()):
                    break
                leaves = {k: v.clone().requires_grad_(k in names) for k, v in params.items()}
                l3d, l2d, lreg, _ = self._losses(
                    leaves["orient"],
                    leaves["pose"],
                    leaves["transl"],
                    obs,
                    w2d_stage,
                    target,
                    has3d,
                    scale2d,
                    intr,
                    size,
                )
                loss = (l3d, l3d + lreg, l2d, l2d + lreg)[stage]
                if public:
                    thr = cfg.adam_stop_3d if stage < 2 else cfg.adam_stop_2d
                    active &= loss.detach() >= thr
                    if not bool(active.any()):
                        break
                loss.sum().backward()
                its += active.numpy()
                for name in names:
                    g = leaves[name].grad.numpy().astype(np.float64)
                    upd = np.zeros_like(g)
                    for k in np.flatnonzero(active.numpy()):
                        m, v, t = states[k][(stage, name)]
                        t += 1
                        m = b1 * m + (1 - b1) * g[k]
                        v = b2 * v + (1 - b2) * g[k] ** 2
                        step = (m / (1 - b1**t)) / (np.sqrt(v / (1 - b2**t)) + 1e-8)
                        upd[k] = lr[name] * step
                        states[k][(stage, name)] = [m, v, t]
                    params[name] = params[name] - torch.tensor(upd, dtype=torch.float32)
                if self.model.pinky_coupling:
                    params["pose"][:, 21] = -params["pose"][:, 23]
        with torch.no_grad():
            pc = clamp_pose(params["pose"])
            _, _, _, j = self._losses(
                params["orient"],
                pc,
                params["transl"],
                obs,
                w2d,
                target,
                has3d,
                scale2d,
                intr,
                size,
            )
        xo = np.concatenate(
            [params["orient"].numpy(), pc.numpy(), params["transl"].numpy() / 100.0], 1
        )
        return FastOutput(xo.astype(np.float64), np.zeros(n), its, j.double().numpy(), ok, msgs)


def _learning_rates(cfg: ManoFitConfig, stage: int, public: bool) -> dict[str, float]:
    """Learning rate per parameter group of one stage (translation in cm)."""
    if not public:
        lr = cfg.adam_lr[stage]
        return {"orient": lr, "pose": lr, "transl": lr}
    lr = cfg.adam_lr_public[stage]
    return {"orient": lr, "pose": lr, "transl": cfg.adam_lr_public_transl4 if stage == 3 else lr}


def converged_config(base: ManoFitConfig | None = None) -> ManoFitConfig:
    """Return ``base`` (default: the defaults) with ``solver='adam'`` and the converged schedule.

    Re-initialisation on a large 2D residual is off too (the paper re-fits a hand only on its
    reappearance).
    """
    from dataclasses import replace

    return replace(
        base or ManoFitConfig(),
        solver="adam",
        adam_schedule="converged",
        reinit_rms_px=float("inf"),
    )


__all__ = ["AdamSolver", "converged_config"]
