"""Two-hand tracking via ManoFit (paper section "Hand tracking via ManoFit").

On each hand's (re)appearance the full unsupervised fit runs, with the translation set by the
projection algorithm; while a hand is tracked, the previous frame's parameters and the solver's state
(LM damping for ``fast``, Adam moments for ``adam``) are kept and only the tracking schedule runs.
A track is lost when its 2D residual stays above ``lost_rms_px``, when the hand is missing for more
than ``max_missed_frames`` frames, or when the stamps jump (gap > ``max_gap_s`` or backwards).
Both hands of a frame are solved in one batch.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..handmodel import HandModel, default_hand_model
from ..handmodel.limits import POSE_MEAN_REALWORLD_NP
from ..types import CameraIntrinsics, HandSide
from . import fast
from .config import HandFitResult, HandObservation, ManoFitConfig
from .init import ROOT
from .prepare import Prepared, check_intrinsics, prepare, resized_targets


@dataclass
class _Track:
    track_id: int
    x: np.ndarray
    lam: float
    last_stamp: int
    missed: int = 0
    adam_state: dict = field(default_factory=dict)
    velocity: "np.ndarray | None" = None   # (51,) parameter change of the last frame (fast solver)


class Solver:
    """Shared machinery of the tracker and the one-shot fits: the model, its numpy skeleton, targets."""

    def __init__(self, model: "HandModel | None", config: ManoFitConfig) -> None:
        self.model = default_hand_model() if model is None else model
        self.config = config
        self.shape = np.zeros(10)
        self.kin = self.model.kinematics_np(self.shape)
        self.kb = self.model.key_bone_length(self.shape)
        rest = self.model.rest_joints_np(self.shape)
        self.rest_rel_kb = (rest - rest[ROOT]) / self.kb
        self.reg_mean = POSE_MEAN_REALWORLD_NP
        self.pinky = self.model.pinky_coupling
        self._adam = None

    @property
    def adam(self):
        if self._adam is None:
            from .adam import AdamSolver

            self._adam = AdamSolver(self.model, self.config, self.kb, self.reg_mean)
        return self._adam

    def targets(self, prep: Prepared) -> np.ndarray:
        return resized_targets(prep, self.rest_rel_kb)

    def initialise(self, prep: Prepared, idx: np.ndarray, intr: CameraIntrinsics, targets: np.ndarray,
                   schedule: str, states: "list[dict] | None" = None):
        """Fit hands ``idx`` from scratch with the configured solver (the projection initialiser, then the
        stages); ``schedule`` picks the adam iteration counts ('track' or 'convert'). Returns a FastOutput.

        ``states``: one empty dict per hand, filled with the Adam optimiser state (kept by the tracker for
        the warm start of the next frame); ignored by the fast solver.
        """
        if self.config.solver == "fast":
            return fast.fast_init(self.kin, self.kb, prep, idx, intr, self.config, targets, self.reg_mean,
                                  self.pinky)
        states = [dict() for _ in idx] if states is None else states
        return self.adam.run(prep, idx, intr, targets, np.zeros((len(idx), 51)), states,
                             new=np.ones(len(idx), bool), schedule=schedule)

    def result(self, prep: Prepared, i: int, x: np.ndarray, joints_right: np.ndarray, track_id: int,
               state: str, iterations: int, time_ms: float, targets: np.ndarray,
               intr: CameraIntrinsics) -> HandFitResult:
        """Build the user-facing result (unmirrored joints, residuals)."""
        side = prep.sides[i]
        w = prep.w2d[i] > 0
        z = np.maximum(joints_right[:, 2], 1e-9)
        uv = np.stack([intr.fx * joints_right[:, 0] / z + intr.cx, intr.fy * joints_right[:, 1] / z + intr.cy], -1)
        res2d = float(np.sqrt(np.mean(np.sum((uv[w] - prep.obs[i][w]) ** 2, -1)))) if w.any() else float("nan")
        res3d = float("nan")
        if prep.has3d[i]:
            rel = (joints_right - joints_right[ROOT]) / self.kb
            res3d = float(np.sqrt(np.mean(np.sum((rel - targets[i]) ** 2, -1))))
        joints = joints_right.copy()
        if side == HandSide.LEFT:
            joints[:, 0] *= -1.0
        behind = bool(np.any(joints_right[:, 2] <= 0))
        ok = np.isfinite(res2d) and not behind
        msg = prep.messages[i]
        if behind:
            msg = "fit places joints behind the camera"
        return HandFitResult(side=side, track_id=track_id, state=state if ok else "failed", ok=ok, message=msg,
                             shape=self.shape.copy(), pose=x[3:48].copy(), global_orient=x[0:3].copy(),
                             transl=x[48:51].copy(), joints=joints, residual_2d_px=res2d, residual_3d=res3d,
                             iterations=int(iterations), time_ms=time_ms)


def failed_result(side: HandSide, message: str, track_id: int = -1) -> HandFitResult:
    return HandFitResult(side=side, track_id=track_id, state="failed", ok=False, message=message)


class HandTracker:
    """Tracks up to one left and one right hand across frames.

    ``update`` never raises for bad observations or intrinsics: such hands come back with
    ``ok=False``, ``state='failed'`` and a message.
    """

    def __init__(self, model: "HandModel | None" = None, config: ManoFitConfig = ManoFitConfig()) -> None:
        self.config = config
        self.solver = Solver(model, config)
        self.model = self.solver.model
        self._tracks: dict[HandSide, _Track] = {}
        self._next_id = 0
        self._last_stamp: "int | None" = None

    def reset(self) -> None:
        """Forget all tracks (the next update re-initialises every hand)."""
        self._tracks.clear()
        self._last_stamp = None

    @property
    def tracks(self) -> dict[HandSide, int]:
        """Current track ids per side."""
        return {s: t.track_id for s, t in self._tracks.items()}

    def _new_id(self) -> int:
        self._next_id += 1
        return self._next_id

    def update(self, observations: list[HandObservation], intrinsics: CameraIntrinsics,
               stamp_ns: int) -> list[HandFitResult]:
        """Fit all observed hands of one frame; returns one result per observation, in order."""
        t0 = time.perf_counter()
        cfg = self.config
        observations = list(observations or [])
        why = check_intrinsics(intrinsics)
        if why is not None:
            return [failed_result(_side_of(o), why) for o in observations]
        try:
            stamp = int(stamp_ns)
        except (TypeError, ValueError):
            stamp = self._last_stamp or 0
        if self._last_stamp is not None and (stamp < self._last_stamp or stamp - self._last_stamp > cfg.max_gap_s * 1e9):
            self._tracks.clear()
        self._last_stamp = stamp
        prep = prepare(observations, intrinsics, cfg)
        # one hand per side: keep the most confident
        for side in (HandSide.LEFT, HandSide.RIGHT):
            same = [i for i in range(len(observations)) if prep.ok[i] and prep.sides[i] == side]
            if len(same) > 1:
                best = max(same, key=lambda i: prep.w2d[i].sum())
                for i in same:
                    if i != best:
                        prep.ok[i], prep.messages[i] = False, f"duplicate {side.name.lower()} hand in one frame"
        seen = {prep.sides[i] for i in range(len(observations)) if prep.ok[i]}
        for side in list(self._tracks):
            if side not in seen:
                self._tracks[side].missed += 1
                if self._tracks[side].missed > cfg.max_missed_frames:
                    del self._tracks[side]
        results: list["HandFitResult | None"] = [None] * len(observations)
        for i in range(len(observations)):
            if not prep.ok[i]:
                tid = self._tracks[prep.sides[i]].track_id if prep.sides[i] in self._tracks else -1
                results[i] = failed_result(prep.sides[i], prep.messages[i], tid)
        try:
            self._fit(prep, intrinsics, stamp, results, t0)
        except Exception as err:  # numerical trouble must not escape into a ROS callback
            for i in range(len(observations)):
                if results[i] is None:
                    results[i] = failed_result(prep.sides[i], f"fit failed: {type(err).__name__}: {err}")
                    self._tracks.pop(prep.sides[i], None)
        return [r if r is not None else failed_result(_side_of(o), "not fitted") for r, o in zip(results, observations)]

    def _fit(self, prep: Prepared, intr: CameraIntrinsics, stamp: int, results: list, t0: float) -> None:
        cfg = self.config
        sv = self.solver
        idx_all = np.flatnonzero(prep.ok)
        if len(idx_all) == 0:
            return
        targets = sv.targets(prep)
        track = np.array([i for i in idx_all if prep.sides[i] in self._tracks], int)
        new = np.array([i for i in idx_all if prep.sides[i] not in self._tracks], int)
        out_x = {}
        out_j = {}
        out_state = {}
        out_its = {}
        if len(track):
            x_prev = np.stack([self._tracks[prep.sides[i]].x for i in track])
            if cfg.solver == "fast" and cfg.fast_predict > 0:
                # constant-velocity prediction of the start point (orientation and translation only)
                for n, i in enumerate(track):
                    v = self._tracks[prep.sides[i]].velocity
                    if v is not None and self._tracks[prep.sides[i]].missed == 0:
                        x_prev[n, 0:3] += cfg.fast_predict * v[0:3]
                        x_prev[n, 48:51] += cfg.fast_predict * v[48:51]
            if cfg.solver == "fast":
                lam = np.array([self._tracks[prep.sides[i]].lam for i in track])
                o = fast.fast_track(sv.kin, sv.kb, prep, track, intr, cfg, targets, sv.reg_mean, x_prev, lam, sv.pinky)
            else:
                states = [self._tracks[prep.sides[i]].adam_state for i in track]
                o = sv.adam.run(prep, track, intr, targets, x_prev, states, new=np.zeros(len(track), bool),
                                schedule="track")
            for n, i in enumerate(track):
                out_x[i], out_j[i], out_its[i], out_state[i] = o.x[n], o.joints[n], o.iterations[n], "tracking"
                self._tracks[prep.sides[i]].lam = float(o.lam[n])
            # drifted tracks are re-fitted from scratch; the better fit is kept
            rms = np.array([_rms(out_j[i], prep, i, intr) for i in track])
            redo = track[rms > cfg.reinit_rms_px]
            new = np.concatenate([new, redo]).astype(int)
        if len(new):
            states = [dict() for _ in new]
            o = sv.initialise(prep, new, intr, targets, schedule="track", states=states)
            for n, i in enumerate(new):
                if not o.ok[n]:
                    if i not in out_x:
                        side = prep.sides[i]
                        results[i] = failed_result(side, o.messages[n] or "initialisation failed")
                        self._tracks.pop(side, None)
                    continue
                if i in out_x and _rms(out_j[i], prep, i, intr) <= _rms(o.joints[n], prep, i, intr):
                    out_its[i] += o.iterations[n]
                    continue
                its_before = out_its.get(i, 0)
                out_x[i], out_j[i], out_its[i] = o.x[n], o.joints[n], o.iterations[n] + its_before
                out_state[i] = "new"
                side = prep.sides[i]
                self._tracks[side] = _Track(self._new_id(), o.x[n].copy(), float(o.lam[n]), stamp,
                                            adam_state=states[n] if cfg.solver == "adam" else {})
        elapsed = (time.perf_counter() - t0) * 1e3
        for i in out_x:
            side = prep.sides[i]
            tr = self._tracks.get(side)
            if tr is None:
                continue
            tr.velocity = (out_x[i] - tr.x) if out_state.get(i) == "tracking" else None
            tr.x, tr.last_stamp, tr.missed = out_x[i].copy(), stamp, 0
            r = sv.result(prep, i, out_x[i], out_j[i], tr.track_id, out_state[i], out_its[i],
                          elapsed / max(len(out_x), 1), targets, intr)
            if r.ok and r.residual_2d_px > cfg.lost_rms_px:
                r.ok, r.state = False, "lost"
                r.message = f"2D residual {r.residual_2d_px:.1f} px above lost_rms_px={cfg.lost_rms_px}"
                del self._tracks[side]
            elif not r.ok:
                del self._tracks[side]
            results[i] = r


def _rms(joints: np.ndarray, prep: Prepared, i: int, intr: CameraIntrinsics) -> float:
    w = prep.w2d[i] > 0
    z = np.maximum(joints[:, 2], 1e-9)
    uv = np.stack([intr.fx * joints[:, 0] / z + intr.cx, intr.fy * joints[:, 1] / z + intr.cy], -1)
    return float(np.sqrt(np.mean(np.sum((uv[w] - prep.obs[i][w]) ** 2, -1)))) if w.any() else float("inf")


def _side_of(o: object) -> HandSide:
    try:
        return HandSide.parse(getattr(o, "side", HandSide.RIGHT))
    except (ValueError, TypeError):
        return HandSide.RIGHT
