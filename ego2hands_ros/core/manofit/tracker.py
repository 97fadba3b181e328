# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Two-hand tracking via ManoFit (paper: "Hand tracking via ManoFit"): identity, side, smoothing.

Fitting: on each hand's appearance the full unsupervised fit runs, with the translation set by the
projection algorithm; while a hand is tracked, the previous frame's parameters and the solver's
state (LM damping for ``fast``, Adam moments for ``adam``) are kept and only the tracking schedule
runs; a drifted fit (2D RMS above ``reinit_rms_px`` and above ``reinit_relative`` times the
track's running RMS) is re-fitted from scratch and the better one kept. Both hands of a frame are
solved in one batch.

Identity: tracks are not keyed by side. Each track predicts its parameters at the new stamp
(constant velocity of orientation and translation, in 3D); observations are assigned to tracks by
the mean distance of their 2D keypoints to the prediction's projection, in hand sizes (Hungarian
assignment, gate ``associate_gate``, widened per missed frame; with every track slot taken, a
coasting track takes the remaining observation). A re-fit keeps the id; a hand the detector misses
is published as 'predicted' for up to ``max_missed_frames`` frames and re-associated when it
returns. A fit whose 2D residual is above ``lost_rms_px`` (or above ``lost_rms_rel`` of the
hand's size if that is larger) is not published: the prediction is. Such a rejected fit still shows
the track's hand when its residual is below ``keep_rms_rel`` of the hand's size (an occluded or
crossing hand whose keypoints the model explains only roughly): the track is kept and its state
moves to that fit, without counting a miss; above it (keypoints no hand explains) it counts as a
miss. A track coasting after a miss or a rejected fit is fitted from its prediction (and from
scratch when that fit drifts; the better one kept). Stamps going back or jumping by more than
``max_gap_s`` restart all tracks.

Side: every track accumulates evidence (log-odds, > 0 = right, decayed by ``side_decay`` per
frame): the detector's handedness label (logit of its score, capped), and the egocentric priors
(the wrist's image side, the direction of the fingers from the wrist). The side changes only when
the evidence for the other side exceeds ``side_hysteresis``; with two tracks the two possible side
assignments are compared as a whole, so two tracks never carry the same side. An observation whose
label disagrees with its track's side is fitted as the track's side (without its canonical 3D pose,
which stage 3 computed for the other chirality).

Smoothing: the published parameters go through a One Euro filter per track (:mod:`.smoothing`) and
the published joints are the hand model's joints of the smoothed parameters.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..handmodel import HandModel, default_hand_model
from ..handmodel.limits import POSE_MEAN_REALWORLD_NP
from ..types import CameraIntrinsics, HandSide
from . import fast
from .config import HandFitResult, HandObservation, ManoFitConfig
from .init import ROOT, resize_bones
from .prepare import Prepared, check_intrinsics, prepare, resized_targets
from .shape import ShapeBasis
from .size import HandScaleEstimate
from .smoothing import ParamSmoother

if TYPE_CHECKING:
    from .adam import AdamSolver

# caps of the prediction rates: orientation (rad/s) and translation (m/s)
_MAX_SPEED = np.r_[np.full(3, 10.0), np.full(3, 3.0)]


class Solver:
    """Shared machinery of the tracker and the one-shot fits: the model, its skeleton, targets."""

    def __init__(self, model: HandModel | None, config: ManoFitConfig) -> None:
        from .offsets import apply_joint_offsets

        # a joints-only model (the open one) is moved to the keypoints' convention
        # (joint_offsets; 'none' keeps it); MANO's joints come from its mesh: kept
        base = default_hand_model() if model is None else model
        self.model = apply_joint_offsets(base, config.joint_offsets)
        self.config = config
        self.shape = np.zeros(10)
        self.kin = self.model.kinematics_np(self.shape)
        self.kb = self.model.key_bone_length(self.shape)
        rest = self.model.rest_joints_np(self.shape)
        self.rest_rel_kb = (rest - rest[ROOT]) / self.kb
        self.reg_mean = POSE_MEAN_REALWORLD_NP
        self.pinky = self.model.pinky_coupling
        self._adam = None
        self._basis: "ShapeBasis | None" = None

    @property
    def shape_basis(self) -> ShapeBasis:
        """Return the model's shape space (built on first use)."""
        if self._basis is None:
            self._basis = ShapeBasis(self.model)
        return self._basis

    @property
    def adam(self) -> AdamSolver:
        if self._adam is None:
            from .adam import AdamSolver

            self._adam = AdamSolver(self.model, self.config, self.kb, self.reg_mean)
        return self._adam

    def targets(self, prep: Prepared) -> np.ndarray:
        return resized_targets(prep, self.rest_rel_kb)

    def initialise(
        self,
        prep: Prepared,
        idx: np.ndarray,
        intr: CameraIntrinsics,
        targets: np.ndarray,
        schedule: str,
        states: list[dict] | None = None,
        measure_size: np.ndarray | None = None,
    ) -> fast.FastOutput:
        """Fit hands ``idx`` from scratch with the configured solver; returns a FastOutput.

        The projection initialiser runs first, then the stages; ``schedule`` picks the adam
        iteration counts ('track' or 'convert').

        ``states``: one empty dict per hand, filled with the Adam optimiser state (kept by the
        tracker for the warm start of the next frame); ignored by the fast solver.
        ``measure_size`` (len(idx),) bool: the hands whose size the fast solver measures
        (``fast_iters_size``; None: none).
        """
        if self.config.solver == "fast":
            return fast.fast_init(
                self.kin,
                self.kb,
                prep,
                idx,
                intr,
                self.config,
                targets,
                self.reg_mean,
                self.pinky,
                measure_size,
            )
        states = [{} for _ in idx] if states is None else states
        return self.adam.run(
            prep,
            idx,
            intr,
            targets,
            np.zeros((len(idx), 51)),
            states,
            new=np.ones(len(idx), bool),
            schedule=schedule,
        )

    def result(
        self,
        prep: Prepared,
        i: int,
        x: np.ndarray,
        joints_right: np.ndarray,
        track_id: int,
        state: str,
        iterations: int,
        time_ms: float,
        targets: np.ndarray,
        intr: CameraIntrinsics,
        shape: "np.ndarray | None" = None,
        residual_2d: "float | None" = None,
    ) -> HandFitResult:
        """Build the user-facing result: unmirrored joints and residuals.

        ``shape`` (10,) is the hand's fitted shape (None: the solver's skeleton); the 3D residual
        is then measured against the canonical target resized to that shape's bones.
        ``residual_2d``: the 2D RMS of these joints when the caller has it already (``_rms``).
        """
        side = prep.sides[i]
        if residual_2d is not None and np.isfinite(residual_2d):
            res2d = float(residual_2d)
        else:
            res2d = _rms(joints_right, prep, i, intr, float("nan"))
        res3d = float("nan")
        kb, target = self.kb, targets[i] if prep.has3d[i] else None
        if shape is not None:
            kb = self.shape_basis.key_bone(shape)
            if target is not None:
                target = resize_bones(prep.canonical[i : i + 1], self.shape_basis.rel_kb(shape))[0]
        if target is not None:
            rel = (joints_right - joints_right[ROOT]) / (kb * prep.scale[i])
            res3d = float(np.sqrt(np.mean(np.sum((rel - target) ** 2, -1))))
        joints = joints_right.copy()
        if side == HandSide.LEFT:
            joints[:, 0] *= -1.0
        behind = bool(np.any(joints_right[:, 2] <= 0))
        ok = np.isfinite(res2d) and not behind
        msg = prep.messages[i]
        if behind:
            msg = "fit places joints behind the camera"
        return HandFitResult(
            side=side,
            track_id=track_id,
            state=state if ok else "failed",
            ok=ok,
            message=msg,
            shape=(self.shape if shape is None else np.asarray(shape, float)).copy(),
            pose=x[3:48].copy(),
            global_orient=x[0:3].copy(),
            transl=x[48:51].copy(),
            joints=joints,
            residual_2d_px=res2d,
            residual_3d=res3d,
            iterations=int(iterations),
            time_ms=time_ms,
            hand_scale=float(prep.scale[i]),
        )


def failed_result(side: HandSide, message: str, track_id: int = -1) -> HandFitResult:
    return HandFitResult(side=side, track_id=track_id, state="failed", ok=False, message=message)


@dataclass
class _Track:
    track_id: int  # -1 until the first fit succeeds
    side: HandSide
    evidence: float  # accumulated side log-odds (> 0: right)
    x: np.ndarray  # (51,) last accepted parameters, in the side's geometry
    lam: float
    last_stamp: int  # stamp of ``x``
    refit: bool = True  # fit from scratch at the next measurement
    missed: int = 0
    adam_state: dict = field(default_factory=dict)
    velocity: "np.ndarray | None" = None  # (51,) parameter change of the last frame (fast_predict)
    rate: np.ndarray = field(default_factory=lambda: np.zeros(6))  # orient., transl. per second
    smoother: "ParamSmoother | None" = None
    hand_scale: float = 1.0
    side_confidence: float = 0.5
    rms_ref: float = 0.0  # running mean of the accepted fits' 2D RMS (px): the track's noise floor
    size: HandScaleEstimate | None = None  # per-track size from depth (metricdepth's hook)


class HandTracker:
    """Tracks up to ``max_hands`` hands across frames (see the module docstring for the rules).

    ``update`` never raises for bad observations or intrinsics: such hands come back with
    ``ok=False``, ``state='failed'`` and a message.
    """

    def __init__(
        self, model: HandModel | None = None, config: ManoFitConfig = ManoFitConfig()
    ) -> None:
        self.config = config
        self.solver = Solver(model, config)
        self.model = self.solver.model
        self._tracks: list[_Track] = []
        self._next_id = 0
        self._last_stamp: "int | None" = None

    def reset(self) -> None:
        """Forget all tracks (the next update re-initialises every hand)."""
        self._tracks.clear()
        self._last_stamp = None

    @property
    def tracks(self) -> dict[HandSide, int]:
        """Return the current track id per side (tracks whose first fit succeeded)."""
        return {t.side: t.track_id for t in self._tracks if t.track_id >= 0}

    def _new_id(self) -> int:
        self._next_id += 1
        return self._next_id

    def update(
        self, observations: list[HandObservation], intrinsics: CameraIntrinsics, stamp_ns: int
    ) -> list[HandFitResult]:
        """Track the hands of one frame.

        Returns one result per observation, in order, then one 'predicted' result per track that no
        observation updated this frame (a hand the detector missed, within ``max_missed_frames``).
        """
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
        if self._last_stamp is not None and (
            stamp < self._last_stamp or stamp - self._last_stamp > cfg.max_gap_s * 1e9
        ):
            self._tracks.clear()
        self._last_stamp = stamp
        check = prepare(observations, intrinsics, cfg)
        self._drop_duplicates(observations, check)
        results: list["HandFitResult | None"] = [None] * len(observations)
        for i in np.flatnonzero(~check.ok):
            results[i] = failed_result(check.sides[i], check.messages[i])
        owner = self._associate(observations, check, intrinsics, stamp)
        for i in np.flatnonzero(check.ok):
            if i not in owner:
                results[i] = failed_result(
                    check.sides[i], f"more than max_hands={cfg.max_hands} hands"
                )
        for i, tr in owner.items():
            self._add_evidence(tr, observations[i], check, i, intrinsics)
        flipped = self._decide_sides()
        for tr in flipped:
            tr.refit, tr.velocity, tr.rate = True, None, np.zeros(6)
            if tr.smoother is not None:
                tr.smoother.reset()
        prep = self._fit_inputs(observations, check, owner, intrinsics)
        seen: dict[int, np.ndarray] = {}  # rejected fits that still show their track's hand
        for i in list(owner):
            if not prep.ok[i]:  # cannot happen for a checked observation; kept as a guard
                results[i] = failed_result(prep.sides[i], prep.messages[i] or "not fitted")
                del owner[i]
        try:
            self._fit(prep, owner, intrinsics, stamp, results, t0, seen)
        except Exception as err:  # numerical trouble must not escape into a ROS callback
            for i, tr in owner.items():
                if results[i] is None:
                    results[i] = failed_result(tr.side, f"fit failed: {type(err).__name__}: {err}")
                    tr.refit = True
        extra = []
        for tr in list(self._tracks):
            if any(t is tr for t in owner.values()):
                continue
            tr.missed += 1
            if tr.missed > cfg.max_missed_frames or tr.track_id < 0:
                self._tracks.remove(tr)
                continue
            extra.append(self._predicted(tr, intrinsics, stamp, "not detected this frame"))
        for i, tr in owner.items():  # hands whose fit was rejected: predicted, or dropped
            r = results[i]
            if r is not None and (r.ok or tr not in self._tracks):
                continue
            why = r.message if r is not None else "not fitted"
            if i in seen:
                # the hand is in view, its fit too rough to publish: the prediction is published,
                # then the track moves to the fit (its next prediction and fit start there)
                tr.missed = 0
                results[i] = self._predicted(
                    tr, intrinsics, stamp, f"fit rejected ({why}; below keep_rms_rel: track kept)"
                )
                tr.x, tr.last_stamp, tr.velocity = seen[i], stamp, None
                continue
            # the next measurement is fitted from the prediction (and from scratch if that drifts)
            tr.missed += 1
            if tr.missed > cfg.max_missed_frames or tr.track_id < 0:
                if tr in self._tracks:
                    self._tracks.remove(tr)
                continue
            results[i] = self._predicted(tr, intrinsics, stamp, f"fit rejected ({why})")
        out = [
            r if r is not None else failed_result(_side_of(o), "not fitted")
            for r, o in zip(results, observations)
        ]
        return out + extra

    def _fit_inputs(
        self,
        observations: list,
        check: Prepared,
        owner: dict[int, _Track],
        intrinsics: CameraIntrinsics,
        reuse: bool = True,
    ) -> Prepared:
        """Return the batch the solvers fit (each owned observation as its track's side).

        Where the side differs the observation's canonical pose is left out (stage 3 computed it
        for the other chirality). With ``reuse`` and no side changed this is the checked batch
        itself: a second check would give the same arrays.
        """
        if reuse and all(check.sides[i] == tr.side for i, tr in owner.items()):
            # every hand is fitted as the side it was observed as: the checked batch is the input
            return replace(check, scale=check.scale.copy())
        fit_obs = list(observations)
        for i, tr in owner.items():
            o = observations[i]
            same = check.sides[i] == tr.side
            fit_obs[i] = HandObservation(
                tr.side,
                o.keypoints_2d,
                o.confidence,
                o.canonical_3d if same else None,
                getattr(o, "side_score", None),
                depth_samples=getattr(o, "depth_samples", None),
            )
        return prepare(fit_obs, intrinsics, self.config)

    def _drop_duplicates(self, observations: list, check: Prepared) -> None:
        """Two observations on top of each other are one hand seen twice: keep the stronger."""
        idx = [int(i) for i in np.flatnonzero(check.ok)]
        for a, b in itertools.combinations(idx, 2):
            if not (check.ok[a] and check.ok[b]):
                continue
            both = (check.w2d[a] > 0) & (check.w2d[b] > 0)
            if both.sum() < 3:
                continue
            ka, kb = _image_keypoints(observations[a]), _image_keypoints(observations[b])
            d = float(np.linalg.norm(ka[both] - kb[both], axis=-1).mean())
            if d < self.config.duplicate_overlap * _hand_px(ka[check.w2d[a] > 0]):
                weaker = a if check.w2d[a].sum() < check.w2d[b].sum() else b
                check.ok[weaker] = False
                check.messages[weaker] = (
                    "duplicate hand in one frame (on top of another observation)"
                )

    def _predict_x(self, tr: _Track, stamp: int) -> np.ndarray:
        dt = max((stamp - tr.last_stamp) * 1e-9, 0.0)
        x = tr.x.copy()
        x[0:3] += tr.rate[0:3] * dt
        x[48:51] += tr.rate[3:6] * dt
        return x

    def _real_joints(self, x: np.ndarray, side: HandSide, scale: float = 1.0) -> np.ndarray:
        return self._real_joints_many(x[None], [side], [scale])[0]

    def _real_joints_many(self, x: np.ndarray, sides: list, scales: list) -> np.ndarray:
        """Return the (n, 21, 3) joints of (n, 51) parameters on their sides, in one batch."""
        j, _ = self.solver.kin.forward(x, False, np.asarray(scales, np.float64))
        left = np.array([s == HandSide.LEFT for s in sides])
        j[left, :, 0] *= -1.0
        return j

    def _associate(
        self, observations: list, check: Prepared, intr: CameraIntrinsics, stamp: int
    ) -> dict[int, _Track]:
        """Observation index -> track (new tracks created here, not yet fitted)."""
        cfg = self.config
        obs_idx = [int(i) for i in np.flatnonzero(check.ok)]
        tracks = list(self._tracks)
        cost = np.full((len(tracks), len(obs_idx)), np.inf)
        if tracks:
            pred = self._real_joints_many(
                np.stack([self._predict_x(tr, stamp) for tr in tracks]),
                [tr.side for tr in tracks],
                [tr.hand_scale for tr in tracks],
            )
            seen = [check.w2d[i] > 0 for i in obs_idx]
            kps = [_image_keypoints(observations[i])[w] for i, w in zip(obs_idx, seen)]
        for a, tr in enumerate(tracks):
            j = pred[a]
            if np.any(j[:, 2] <= 1e-3):
                continue
            uv = intr.project(j)
            size = _hand_px(uv)
            for b, (w, kp) in enumerate(zip(seen, kps)):
                d = np.linalg.norm(kp - uv[w], axis=-1).mean()
                cost[a, b] = float(d) / size
        owner: dict[int, _Track] = {}
        free_t, free_o = set(range(len(tracks))), set(range(len(obs_idx)))
        if cost.size:
            rows, cols = linear_sum_assignment(np.where(np.isfinite(cost), cost, 1e9))
            for a, b in zip(rows, cols):
                if cost[a, b] <= cfg.associate_gate * (1 + tracks[a].missed):
                    owner[obs_idx[b]] = tracks[a]
                    free_t.discard(a)
                    free_o.discard(b)
        for b in sorted(free_o, key=lambda b: -check.w2d[obs_idx[b]].sum()):
            i = obs_idx[b]
            if len(self._tracks) < cfg.max_hands:
                tr = _Track(-1, check.sides[i], 0.0, np.zeros(51), cfg.fast_lambda0, stamp)
                self._tracks.append(tr)
                owner[i] = tr
            elif free_t:  # every slot taken: the nearest unmatched track takes the hand
                a = min(free_t, key=lambda a: cost[a, b])
                free_t.discard(a)
                owner[i] = tracks[a]
        return owner

    def _add_evidence(
        self, tr: _Track, o: HandObservation, check: Prepared, i: int, intr: CameraIntrinsics
    ) -> None:
        cfg = self.config
        score = getattr(o, "side_score", None)
        score = cfg.side_default_score if score is None or not np.isfinite(score) else float(score)
        score = min(max(score, 1e-6), 1.0 - 1e-6)
        label = min(max(math.log(score / (1.0 - score)), 0.0), cfg.side_label_max)
        e = label if check.sides[i] == HandSide.RIGHT else -label
        kp, w = _image_keypoints(o), check.w2d[i] > 0
        if w[0]:
            v = float((kp[0, 0] - intr.cx) / (0.5 * intr.width))
            e += cfg.side_position_weight * (-1.0 if v < -1.0 else (1.0 if v > 1.0 else v))
            if w[9]:
                d = kp[9] - kp[0]
                n = math.sqrt(float(d @ d))  # np.linalg.norm(d)'s arithmetic
                if n > 1e-6:
                    e -= cfg.side_arm_weight * float(d[0]) / n
        tr.evidence = cfg.side_decay * tr.evidence + e

    def _decide_sides(self) -> list[_Track]:
        """Decide every track's side from its evidence, with hysteresis.

        Returns the established tracks that changed side (a track created this frame takes its side
        without counting as a change).
        """
        h = self.config.side_hysteresis
        before = [(t, t.side) for t in self._tracks if t.track_id >= 0]
        if len(self._tracks) == 1:
            t = self._tracks[0]
            signed = t.evidence if t.side == HandSide.RIGHT else -t.evidence
            if (t.track_id < 0 and signed < 0) or signed < -h:
                t.side = HandSide(1 - t.side)
                signed = -signed
            t.side_confidence = _sigmoid(signed)
        elif len(self._tracks) >= 2:
            # two tracks: of the two assignments with different sides, keep the current one
            # unless the other is better by the hysteresis margin
            a, b = self._tracks[0], self._tracks[1]
            margin = a.evidence - b.evidence  # > 0: a right, b left
            if a.track_id >= 0 and (b.track_id < 0 or a.side != b.side):
                current = 1.0 if a.side == HandSide.RIGHT else -1.0
            elif b.track_id >= 0:
                current = -1.0 if b.side == HandSide.RIGHT else 1.0
            else:
                current = 1.0 if margin > 0 or (margin == 0 and a.side == HandSide.RIGHT) else -1.0
            if margin * current < -h:
                current = -current
            a.side = HandSide.RIGHT if current > 0 else HandSide.LEFT
            b.side = HandSide(1 - a.side)
            a.side_confidence = b.side_confidence = _sigmoid(0.5 * margin * current)
            for t in self._tracks[2:]:
                t.side_confidence = _sigmoid(abs(t.evidence))
        return [t for t, side in before if t.side != side]

    def _predicted(
        self, tr: _Track, intr: CameraIntrinsics, stamp: int, why: str
    ) -> HandFitResult:
        x = self._predict_x(tr, stamp)
        counted = f" ({tr.missed} of max_missed_frames={self.config.max_missed_frames})"
        r = HandFitResult(
            side=tr.side,
            track_id=tr.track_id,
            state="predicted",
            ok=True,
            message=f"{why}: predicted" + (counted if tr.missed else ""),
            shape=self.solver.shape.copy(),
            pose=x[3:48].copy(),
            global_orient=x[0:3].copy(),
            transl=x[48:51].copy(),
            joints=self._real_joints(x, tr.side, tr.hand_scale),
            hand_scale=tr.hand_scale,
            side_confidence=tr.side_confidence,
        )
        if np.any(r.joints[:, 2] <= 0):
            r.ok, r.state, r.message = False, "lost", "prediction places joints behind the camera"
            return r
        return self._smooth(tr, r, stamp)

    def _smooth(self, tr: _Track, r: HandFitResult, stamp: int) -> HandFitResult:
        return self._smooth_many([(tr, r)], stamp)[0]

    def _smooth_many(self, items: list, stamp: int) -> list[HandFitResult]:
        """Return the published results of (track, result) pairs.

        The parameters go through each track's One Euro filter; the joints are those of the
        smoothed parameters (one forward-kinematics batch).
        """
        cfg = self.config
        if not cfg.smoothing or not items:
            return [r for _, r in items]
        xs = []
        for tr, r in items:
            if tr.smoother is None:
                tr.smoother = ParamSmoother(
                    cfg.smooth_min_cutoff_hz,
                    cfg.smooth_beta_angle,
                    cfg.smooth_beta_transl,
                    cfg.smooth_d_cutoff_hz,
                )
            x_r = np.concatenate([r.global_orient, r.pose, r.transl])
            xs.append(tr.smoother(x_r, stamp * 1e-9))
        x = np.stack(xs)
        joints = self._real_joints_many(
            x, [tr.side for tr, _ in items], [tr.hand_scale for tr, _ in items]
        )
        out = []
        for (tr, r), xn, j in zip(items, x, joints):
            if np.any(j[:, 2] <= 0):
                out.append(r)
                continue
            # r is this frame's fresh result (nobody else holds it): set the smoothed values
            r.global_orient, r.pose, r.transl, r.joints = xn[0:3], xn[3:48], xn[48:51], j
            out.append(r)
        return out

    def _fit(
        self,
        prep: Prepared,
        owner: dict[int, _Track],
        intr: CameraIntrinsics,
        stamp: int,
        results: list,
        t0: float,
        seen: dict[int, np.ndarray],
    ) -> None:
        """Fit the owned hands; set ``results[i]`` (accepted or rejected) per fitted hand.

        ``seen`` receives the parameters of the rejected fits of established tracks whose
        residual is below ``keep_rms_rel`` of the hand's size (the hand is still in view).
        """
        cfg = self.config
        sv = self.solver
        if not owner:
            return
        targets = sv.targets(prep)
        self._apply_sizes(prep, owner)
        track = np.array(sorted(i for i, t in owner.items() if not t.refit), int)
        new = np.array(sorted(i for i, t in owner.items() if t.refit), int)
        out_x, out_j, out_state, out_its = {}, {}, {}, {}
        out_rms: dict[int, float] = {}  # 2D RMS of out_j[i], where computed
        refitted: set[int] = set()
        if len(track):
            # a hand back after misses starts from its prediction
            x_prev = np.stack(
                [
                    self._predict_x(owner[i], stamp) if owner[i].missed else owner[i].x
                    for i in track
                ]
            )
            if cfg.solver == "fast" and cfg.fast_predict > 0:
                # constant-velocity warm start (orientation and translation only)
                for n, i in enumerate(track):
                    v = owner[i].velocity
                    if v is not None and owner[i].missed == 0:
                        x_prev[n, 0:3] += cfg.fast_predict * v[0:3]
                        x_prev[n, 48:51] += cfg.fast_predict * v[48:51]
            if cfg.solver == "fast":
                lam = np.array([owner[i].lam for i in track])
                o = fast.fast_track(
                    sv.kin,
                    sv.kb,
                    prep,
                    track,
                    intr,
                    cfg,
                    targets,
                    sv.reg_mean,
                    x_prev,
                    lam,
                    sv.pinky,
                )
            else:
                states = [owner[i].adam_state for i in track]
                o = sv.adam.run(
                    prep,
                    track,
                    intr,
                    targets,
                    x_prev,
                    states,
                    new=np.zeros(len(track), bool),
                    schedule="track",
                )
            for n, i in enumerate(track):
                out_x[i], out_j[i], out_its[i], out_state[i] = (
                    o.x[n],
                    o.joints[n],
                    o.iterations[n],
                    "tracking",
                )
                owner[i].lam = float(o.lam[n])
            self._measure_sizes(owner, track, o)
            # drifted tracks are re-fitted from scratch; the better fit is kept (and the id)
            rms = np.array([_rms(out_j[i], prep, i, intr) for i in track])
            out_rms.update(zip(track.tolist(), rms.tolist()))
            ref = np.array([owner[i].rms_ref for i in track])
            drift = (rms > cfg.reinit_rms_px) & (rms > cfg.reinit_relative * ref)
            new = np.concatenate([new, track[drift]]).astype(int)
        if len(new):
            states = [{} for _ in new]
            # a hand's size is measured when it appears (fast_iters_size), never on re-fits (they
            # start where the tracked fit drifted: the hard frames)
            measure = np.array([owner[i].track_id < 0 for i in new])
            o = sv.initialise(
                prep, new, intr, targets, schedule="track", states=states, measure_size=measure
            )
            self._measure_sizes(owner, new, o)
            for n, i in enumerate(new):
                tr = owner[i]
                if not o.ok[n]:
                    if i not in out_x:
                        results[i] = failed_result(
                            tr.side, o.messages[n] or "initialisation failed", tr.track_id
                        )
                    continue
                if i in out_x:
                    rms_new = _rms(o.joints[n], prep, i, intr)
                    if out_rms[i] <= rms_new:
                        out_its[i] += o.iterations[n]
                        continue
                    out_rms[i] = rms_new
                its_before = out_its.get(i, 0)
                out_x[i], out_j[i], out_its[i] = o.x[n], o.joints[n], o.iterations[n] + its_before
                out_state[i] = "new" if tr.track_id < 0 else "tracking"
                refitted.add(i)
                tr.lam = float(o.lam[n])
                if cfg.solver == "adam":
                    tr.adam_state = states[n]
        elapsed = (time.perf_counter() - t0) * 1e3
        publish = []  # (observation index, track, result) to smooth, in one batch
        for i in list(out_x):
            tr = owner[i]
            r = sv.result(
                prep,
                i,
                out_x[i],
                out_j[i],
                tr.track_id,
                out_state[i],
                out_its[i],
                elapsed / max(len(out_x), 1),
                targets,
                intr,
                residual_2d=out_rms.get(i),
            )
            size = _hand_px(prep.obs[i][prep.w2d[i] > 0])
            lost_px = max(cfg.lost_rms_px, cfg.lost_rms_rel * size)
            if r.ok and r.residual_2d_px > lost_px:
                r.ok, r.state = False, "lost"
                r.message = (
                    f"2D residual {r.residual_2d_px:.1f} px above {lost_px:.1f} px "
                    f"(lost_rms_px={cfg.lost_rms_px}, lost_rms_rel={cfg.lost_rms_rel})"
                )
                if tr.track_id >= 0 and r.residual_2d_px <= cfg.keep_rms_rel * size:
                    seen[i] = out_x[i].copy()
            if not r.ok:
                results[i] = r  # the caller turns it into a prediction (or drops the track)
                continue
            refit = i in refitted
            if tr.track_id < 0:
                tr.track_id = self._new_id()
                r.track_id = tr.track_id
            dt = (stamp - tr.last_stamp) * 1e-9
            if not refit and dt > 0:
                d_x = out_x[i] - tr.x
                step = np.concatenate([d_x[0:3], d_x[48:51]]) / dt
                tr.rate = np.clip(0.5 * tr.rate + 0.5 * step, -_MAX_SPEED, _MAX_SPEED)
            elif refit:
                tr.rate = np.zeros(6)
            tr.velocity = (out_x[i] - tr.x) if out_state[i] == "tracking" and not refit else None
            tr.x, tr.last_stamp, tr.missed, tr.refit = out_x[i].copy(), stamp, 0, False
            a = 1.0 if tr.rms_ref <= 0 else 0.1
            tr.rms_ref = (1 - a) * tr.rms_ref + a * r.residual_2d_px
            if refit and r.state == "tracking":
                r.message = (
                    r.message + "; " if r.message else ""
                ) + "re-fitted from scratch (track kept)"
            tr.hand_scale = float(prep.scale[i])  # the size this fit used
            r.hand_scale, r.side_confidence = tr.hand_scale, tr.side_confidence
            publish.append((i, tr, r))
        smoothed = self._smooth_many([(t, r) for _, t, r in publish], stamp)
        for (i, _, _), r in zip(publish, smoothed):
            results[i] = r

    # --- per-track hand size (hand_scale): a robust estimate from per-frame depth measurements
    def _apply_sizes(self, prep: Prepared, owner: dict[int, _Track]) -> None:
        """Give each observation its track's size estimate (the configured default without one)."""
        for i, tr in owner.items():
            if tr.size is not None and tr.size.value is not None:
                prep.scale[i] = tr.size.value

    def _measure_sizes(self, owner: dict[int, _Track], idx: np.ndarray, out) -> None:
        """Add this frame's size measurements (``out.scale_meas``, NaN = none) to the tracks."""
        if getattr(out, "scale_meas", None) is None:
            return
        for n, i in enumerate(idx):
            tr = owner[i]
            if tr.size is None:
                tr.size = HandScaleEstimate(self.config.size_window)
            tr.size.update(out.scale_meas[n])


def _sigmoid(v: float) -> float:
    return 1.0 / (1.0 + math.exp(-max(min(v, 50.0), -50.0)))


def _image_keypoints(o: HandObservation) -> np.ndarray:
    """(21, 2) image keypoints with non-finite entries zeroed (their weight is 0 after prepare)."""
    q = np.asarray(o.keypoints_2d, dtype=np.float64).reshape(21, 2)
    return np.where(np.isfinite(q), q, 0.0)


def _hand_px(uv: np.ndarray) -> float:
    """Return a hand's size in pixels: the diagonal of its keypoints' box (at least 10 px)."""
    if len(uv) < 2:
        return 10.0
    d = uv.max(0) - uv.min(0)
    return max(math.sqrt(float(d @ d)), 10.0)  # np.linalg.norm(d)'s arithmetic


def _rms(
    joints: np.ndarray,
    prep: Prepared,
    i: int,
    intr: CameraIntrinsics,
    empty: float = float("inf"),
) -> float:
    """Return the RMS pixel distance of projected ``joints`` to observation ``i`` (or ``empty``).

    The arithmetic of projecting with ``intr.project`` and averaging the squared distances, in
    fewer steps.
    """
    w = prep.w2d[i] > 0
    if not w.any():
        return empty
    z = np.maximum(joints[:, 2], 1e-9)
    q = prep.obs[i]
    du = intr.fx * joints[:, 0] / z + intr.cx - q[:, 0]
    dv = intr.fy * joints[:, 1] / z + intr.cy - q[:, 1]
    return float(np.sqrt(np.mean((du * du + dv * dv)[w])))


def _side_of(o: object) -> HandSide:
    try:
        return HandSide.parse(getattr(o, "side", HandSide.RIGHT))
    except (ValueError, TypeError):
        return HandSide.RIGHT
