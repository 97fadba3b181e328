# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""ManoFit configuration and the observation / result dataclasses."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..types import HandPose2D, HandPose3DCanonical, HandSide

#: the range of hand sizes (relative to the model's default) a fit may use
SCALE_RANGE = (0.5, 2.0)


@dataclass(frozen=True)
class ManoFitConfig:
    """All thresholds, iteration counts and learning rates of both solvers (the defaults).

    ``solver='adam'`` follows the paper (stages 1-4: orientation on the 3D loss, orientation +
    articulation on 3D + L_reg, translation on the 2D loss, everything on 2D + L_reg) with its
    learning rates and iteration counts; early-stop thresholds are the public code's.
    ``solver='fast'`` is a batched projected Levenberg-Marquardt of this project (see
    docs/manofit.md).
    """

    solver: str = "fast"
    # --- input checks (both solvers)
    min_confidence: float = 0.05  # joints below this confidence count as missing
    min_joints: int = 6  # fewer valid 2D joints -> result flagged failed (tracking / unsupervised)
    min_depth_m: float = 0.05  # the wrist may not come closer to the camera than this
    max_depth_m: float = 10.0
    # --- tracking
    lost_rms_px: float = 15.0  # 2D RMS residual above this after fitting -> track lost
    lost_rms_rel: float = (
        0.08  # ... or above this fraction of the hand's size (box diagonal), if larger
    )
    keep_rms_rel: float = 0.13  # a rejected fit below this 2D RMS / hand size keeps its track
    # (the hand is in view, roughly explained: the track coasts and moves to that fit; measured:
    # fits of real hands <= 0.10, keypoints no hand explains >= 0.16); above it a missed frame
    reinit_rms_px: float = (
        6.0  # above this a tracked hand is also re-fitted from scratch, best kept
    )
    reinit_relative: float = 1.5  # ... when also above this times the track's running 2D RMS
    max_missed_frames: int = 3  # a hand unseen for more frames than this loses its track; up to
    # this many it is published as 'predicted' (constant velocity)
    max_gap_s: float = 1.0  # a longer gap between stamps (or a stamp going back) restarts tracks
    hand_scale: float = 1.0  # hand size relative to the model's (depth scales with it)
    # the open model's skeleton moved to the keypoints' convention (offsets.py): 'mediapipe' (the
    # packaged calibration to MediaPipe's keypoints, stage 2's default backend; the default since
    # keep_rms_rel holds HoloAssist's crossings: ge2019_dev rr 13.21 -> 12.74, cs 19.94 -> 16.50
    # mm; docs/real3d.md), 'none' (the model as it is: for keypoints in the model's own
    # convention, e.g. synthetic or ground-truth projections, or another 2D backend), or a JSON
    # file with 'offsets_m' (`ego2hands calibrate offsets`). It moves any joints-only model (the
    # open one, also one passed in); MANO's joints come from its mesh, so a MANO model is fitted
    # as it is
    joint_offsets: str = "mediapipe"
    translation_init: str = (
        "projection"  # 'projection' (paper, Lin et al. 2019) or 'linear' (least squares)
    )
    # --- track identity and side (tracker.py); side evidence is in log-odds units (> 0: right)
    max_hands: int = 2  # at most this many tracks (two hands of one person)
    associate_gate: float = (
        1.0  # an observation joins a track if its mean 2D keypoint distance to the
    )
    # track's prediction is below this many hand sizes (+ this per missed
    # frame); with no free track slot the nearest coasting track takes it
    duplicate_overlap: float = (
        0.25  # two observations closer than this many hand sizes are one hand
    )
    side_decay: float = 0.95  # per-frame memory of the accumulated side evidence
    side_label_max: float = 3.0  # evidence of one frame's handedness label: logit(score), capped
    side_default_score: float = 0.9  # handedness score assumed when an observation carries none
    side_position_weight: float = (
        0.5  # egocentric prior: image side of the wrist (+-1 at the edges)
    )
    side_arm_weight: float = 0.5  # egocentric prior: fingers of a right hand point left of the arm
    side_hysteresis: float = 6.0  # evidence margin needed to change a decided side
    # --- smoothing of the published parameters and joints (One Euro filter, smoothing.py)
    smoothing: bool = True
    smooth_min_cutoff_hz: float = (
        1.5  # cutoff at rest (1.5 Hz: 106 ms lag for a hand that barely moves)
    )
    smooth_beta_angle: float = 5.0  # cutoff rise per rad/s of orientation / articulation speed
    smooth_beta_transl: float = (
        20.0  # cutoff rise per m/s of translation speed (0.2 m/s -> 5.5 Hz, 29 ms)
    )
    smooth_d_cutoff_hz: float = 1.0  # cutoff of the speed estimate
    # --- fast solver (LM); weights are relative to squared pixels
    # 3D canonical term: weight * (key bone in px)^2 per key-bone unit^2. 0.75 would lower
    # ge2019_dev's rr 13.21 -> 12.85 mm with stage 3's blended depth, but makes tracks on real
    # video jitter more (HoloAssist rashult 6.1 -> 10.9 mm, even on new hands only;
    # docs/real3d.md), so it stays 0.25
    fast_w3d: float = 0.25
    fast_w3d_track: float = (
        0.25  # the same while tracking (0 = pure 2D + L_reg as the paper's stage 4)
    )
    fast_iters_size: int = 15  # size stage of a new hand: LM iterations of a fit whose 3D term
    # is rotation-free (orientation from the 2D); its depth sets the hand's size (0: off)
    fast_w3d_size: float = 0.1  # the 3D term's weight in that fit (as fast_w3d)
    size_max_rms_rel: float = 0.04  # ... used only when that fit's 2D RMS is below this fraction
    # of the hand's size (diagonal of its keypoints' box): else the hand keeps its size
    fast_iters_articulation: int = 12
    fast_iters_translation: int = 6
    fast_iters_full: int = 15
    fast_iters_track: int = 4
    fast_stop_rel: float = 1e-4  # stop when the cost decreases by less than this fraction
    fast_stop_rel_track: float = 2e-3  # the same while tracking
    fast_lambda0: float = 1e-3
    fast_robust_px: float = 0.0  # Huber threshold of a joint's 2D error, px (0: squares)
    # --- depth input (RGB-D; HandObservation.depth_samples, see depth.py)
    fast_w_depth: float = 100.0  # root-depth term: weight in px^2 per cm^2 of depth error
    depth_surface_offset_m: float = 0.01  # joint centres lie this far behind the skin seen
    depth_window_px: int = 5  # side of the window sampled around each keypoint, px
    depth_min_joints: int = 4  # fewer keypoints with usable depth: no depth measurement
    size_window: int = 30  # a track's size: median of its last this many measurements
    depth_fit_scale: bool = True  # with a depth measurement, a new hand's size comes from it
    fast_predict: float = 0.0  # constant-velocity warm start (0 = start from the last frame)
    # --- shape (bone proportions) estimation (shape.py; the paper keeps shape 0)
    shape_fit: bool = False  # one-shot fits (fit_unsupervised): fit the shape with the pose
    shape_sigma_rel: float = 0.02  # prior: one shape unit costs a 2D error of this x key bone
    shape_iters: int = 20  # LM iterations of the joint shape + pose fit
    shape_max_abs: float = 6.0  # shape values are kept within +- this
    supervised_prior: float = (
        1.0  # supervised fit: weight of (x - x_init)^2 (keeps 1-joint fits posed)
    )
    # --- adam reference (paper: lr 1.0, 0.01, 1.0, 0.01 for stages 1-4; cm for translation)
    adam_lr: tuple[float, float, float, float] = (1.0, 0.01, 1.0, 0.01)
    adam_iters_convert: tuple[int, int, int, int] = (100, 100, 100, 300)
    adam_iters_track: tuple[int, int, int, int] = (50, 50, 50, 10)
    adam_stop_3d: float = 2.0e4  # stages 1-2 stop when the 3D loss is below this (tracking)
    adam_stop_2d: float = 1000.0  # stages 3-4 stop when the 2D loss is below this (tracking)
    adam_betas: tuple[float, float] = (0.9, 0.999)
    # tracking schedule of the adam solver: 'public' (the authors' public code) or 'converged'
    # (paper)
    adam_schedule: str = (
        "public"  # 'public': iters/lrs/stops below; 'converged': convert iters+lrs, no stop
    )
    adam_lr_public: tuple[float, float, float, float] = (
        1.0,
        0.1,
        1.0,
        0.05,
    )  # public code, stages 1-4
    adam_lr_public_transl4: float = 0.5  # public code: translation learning rate of stage 4 (cm)
    adam_public_transl_joints: tuple[int, ...] = (
        0,
        1,
        5,
        9,
        13,
        17,
    )  # stage-3 2D loss joints (public code)
    adam_init_depth_cm: float = 50.0  # translation z before the projection initialiser runs
    # --- loss scales shared by both solvers (paper / public code)
    w3d_paper: float = 1.0e5  # lambda_gamma1 of the 3D loss
    canvas_px: float = 400.0  # 2D losses of the adam solver are measured as on a 400 px canvas

    def __post_init__(self) -> None:
        from ..errors import InputError

        if self.solver not in ("fast", "adam"):
            raise InputError(f"solver must be 'fast' or 'adam', got {self.solver!r}")
        if self.translation_init not in ("projection", "linear"):
            raise InputError(
                f"translation_init must be 'projection' or 'linear', got {self.translation_init!r}"
            )
        if self.adam_schedule not in ("public", "converged"):
            raise InputError(
                f"adam_schedule must be 'public' or 'converged', got {self.adam_schedule!r}"
            )
        if not 1 <= self.min_joints <= 21:
            raise InputError(f"min_joints must be in 1..21, got {self.min_joints}")
        if not isinstance(self.joint_offsets, str) or not self.joint_offsets:
            raise InputError(
                f"joint_offsets must be 'none', 'mediapipe' or a file path, got "
                f"{self.joint_offsets!r}"
            )
        if self.joint_offsets not in ("none", "mediapipe"):  # the packaged file: when fitting
            from .offsets import resolve_joint_offsets

            resolve_joint_offsets(self.joint_offsets)  # a missing or malformed file: InputError
        if not 1 <= self.max_hands <= 8:
            raise InputError(f"max_hands must be in 1..8, got {self.max_hands}")
        if not (np.isfinite(self.keep_rms_rel) and self.keep_rms_rel >= 0):
            raise InputError(f"keep_rms_rel must be >= 0, got {self.keep_rms_rel}")
        if self.max_missed_frames < 0:
            raise InputError(f"max_missed_frames must be >= 0, got {self.max_missed_frames}")
        if not 0.0 < self.side_decay <= 1.0:
            raise InputError(f"side_decay must be in (0, 1], got {self.side_decay}")
        if self.smooth_min_cutoff_hz <= 0 or self.smooth_d_cutoff_hz <= 0:
            raise InputError(
                "smooth_min_cutoff_hz and smooth_d_cutoff_hz must be > 0, got "
                f"{self.smooth_min_cutoff_hz} and {self.smooth_d_cutoff_hz}"
            )
        lo, hi = SCALE_RANGE
        if not (np.isfinite(self.hand_scale) and lo <= self.hand_scale <= hi):
            raise InputError(
                f"hand_scale must be in {list(SCALE_RANGE)} (relative to the model), "
                f"got {self.hand_scale}"
            )
        if not (np.isfinite(self.fast_w_depth) and self.fast_w_depth >= 0):
            raise InputError(f"fast_w_depth must be >= 0, got {self.fast_w_depth}")
        if not 1 <= self.size_window <= 10000:
            raise InputError(f"size_window must be in 1..10000, got {self.size_window}")
        if not 1 <= self.depth_window_px <= 51:
            raise InputError(f"depth_window_px must be in 1..51, got {self.depth_window_px}")
        if not 1 <= self.depth_min_joints <= 21:
            raise InputError(f"depth_min_joints must be in 1..21, got {self.depth_min_joints}")
        if not 0 <= self.fast_iters_size <= 1000:
            raise InputError(f"fast_iters_size must be in 0..1000, got {self.fast_iters_size}")
        if not (np.isfinite(self.fast_w3d_size) and self.fast_w3d_size >= 0):
            raise InputError(f"fast_w3d_size must be >= 0, got {self.fast_w3d_size}")
        if not (np.isfinite(self.size_max_rms_rel) and self.size_max_rms_rel > 0):
            raise InputError(f"size_max_rms_rel must be > 0, got {self.size_max_rms_rel}")
        if not (np.isfinite(self.fast_robust_px) and self.fast_robust_px >= 0):
            raise InputError(
                f"fast_robust_px must be >= 0 (0 = least squares), " f"got {self.fast_robust_px}"
            )


@dataclass
class HandObservation:
    """One hand's input to ManoFit.

    keypoints_2d: (21, 2) pixels in the full image; confidence: (21,) in [0, 1] (0 = missing
    joint); canonical_3d: (21, 3) middle-MCP centred, key bone = 1, camera-aligned axes, real
    (unmirrored) geometry of the hand's side, or None. depth_samples: (21,) surface depth in metres
    at each keypoint from an aligned depth image
    (:func:`~ego2hands_ros.core.manofit.depth.sample_depth`), NaN where there is none, or None.
    """

    side: HandSide
    keypoints_2d: np.ndarray
    confidence: np.ndarray | None = None
    canonical_3d: np.ndarray | None = None
    side_score: float | None = (
        None  # the detector's handedness score for ``side`` in [0, 1], or None
    )
    depth_samples: np.ndarray | None = None  # (21,) metres at each keypoint, NaN = none

    @classmethod
    def from_pose2d(
        cls,
        pose: HandPose2D,
        canonical: HandPose3DCanonical | np.ndarray | None = None,
        depth_samples: np.ndarray | None = None,
    ) -> HandObservation:
        """Build the observation of a stage-2 hand.

        Optionally with its stage-3 pose or (21, 3) joints, and its depth samples.
        """
        can = getattr(canonical, "joints", canonical)
        return cls(
            side=HandSide(pose.side),
            keypoints_2d=np.asarray(pose.keypoints, float),
            confidence=np.asarray(pose.confidence, float),
            canonical_3d=None if can is None else np.asarray(can, float),
            side_score=float(pose.score),
            depth_samples=depth_samples,
        )


@dataclass
class HandFitResult:
    """One hand's fit: numpy float64 arrays; joints (21, 3) metres in the camera frame (real side).

    ``transl`` is the model parameter: for a left hand it is the mirrored wrist position (x
    negated), as the model defines left hands as mirror images of right hands with the same
    parameters.
    """

    side: HandSide
    track_id: int
    state: str  # 'new' | 'tracking' | 'predicted' | 'lost' | 'failed'
    ok: bool
    message: str = ""
    shape: np.ndarray = field(default_factory=lambda: np.zeros(10))
    pose: np.ndarray = field(default_factory=lambda: np.zeros(45))
    global_orient: np.ndarray = field(default_factory=lambda: np.zeros(3))
    transl: np.ndarray = field(default_factory=lambda: np.zeros(3))
    joints: np.ndarray = field(default_factory=lambda: np.full((21, 3), np.nan))
    residual_2d_px: float = float("nan")
    residual_3d: float = float("nan")
    iterations: int = 0
    time_ms: float = 0.0
    hand_scale: float = 1.0  # hand size relative to the model's default (key bone scale)
    side_confidence: float = 1.0  # in [0, 1]: how sure the tracker is of ``side``

    def to_dict(self) -> dict:
        """JSON-ready dict (lists instead of arrays, side as 'left'/'right')."""
        return {
            "side": self.side.name.lower(),
            "track_id": self.track_id,
            "state": self.state,
            "ok": self.ok,
            "message": self.message,
            "shape": self.shape.tolist(),
            "pose": self.pose.tolist(),
            "global_orient": self.global_orient.tolist(),
            "transl": self.transl.tolist(),
            "joints": self.joints.tolist(),
            "residual_2d_px": _num(self.residual_2d_px),
            "residual_3d": _num(self.residual_3d),
            "iterations": self.iterations,
            "time_ms": round(self.time_ms, 3),
            "hand_scale": _num(self.hand_scale),
            "side_confidence": _num(self.side_confidence),
        }


def _num(v: float) -> float | None:
    return None if not np.isfinite(v) else float(v)
