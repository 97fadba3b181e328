# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Calibrate the hand model's skeleton to a keypoint source: ``ego2hands calibrate offsets``.

ManoFit fits the open model's skeleton to stage 2's keypoints. MediaPipe (stage 2's default)
places the wrist and the finger base joints by its own convention, a few millimetres from the
model's joints, the same way on every hand; a fit then bends the hand to hide the difference
(:mod:`ego2hands_ros.core.manofit.offsets`). This runs the pipeline's stages 1-3 on real frames
without ground truth (each frame as a still image, K from a field of view), fits every hand with a
fresh tracker, and estimates the joint offsets from the fits' 2D residuals over all hands; each
round refits with the offsets found so far and adds the next estimate. The result is the file
that ``ManoFitConfig.joint_offsets`` reads; the packaged ``data/mediapipe_joint_offsets.json`` was
made this way (its ``command`` and ``sources`` say how).
"""

from __future__ import annotations

import datetime
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..core.errors import InputError

if TYPE_CHECKING:
    from ..core.handmodel import HandModel
    from ..core.manofit import HandFitResult


@dataclass
class CalibrationHand:
    """One hand of a calibration frame: stage 2's keypoints and stage 3's pose, with its camera."""

    source: str
    frame: int
    side_left: bool
    keypoints: np.ndarray  # (21, 2) px
    confidence: np.ndarray  # (21,)
    canonical: np.ndarray  # (21, 3) stage 3's default source
    K: np.ndarray  # (3, 3)
    width: int
    height: int


def collect_hands(
    sources: Sequence[str | Path],
    every: int = 2,
    hfov_deg: float = 60.0,
    max_frames: int | None = None,
    progress: Callable[[str, int], None] | None = None,
) -> tuple[list[CalibrationHand], dict[str, int]]:
    """Run stages 1-3 (default backends) on every ``every``-th frame of each source.

    A source is whatever ``ego2hands eval video`` reads (video, GIF, image file or folder, bag).
    Each frame is a still image (stage 1 searches it from scratch, as on photos); K comes from the
    bag's CameraInfo, else from ``hfov_deg``. Returns the hands and the frames used per source.
    """
    from ..core.canonical3d import Canonical3DConfig, Canonical3DEstimator
    from ..core.canonical3d.poses import predict_canonical_sources
    from ..core.pose2d import Pose2DConfig, create_pose_estimator
    from ..core.segmentation import SegmentationConfig, create_segmenter
    from ..core.types import CameraIntrinsics, HandSide
    from .video import open_frames

    if every < 1:
        raise InputError(f"every must be >= 1, got {every}")
    if not 1.0 <= hfov_deg <= 179.0:
        raise InputError(f"hfov must be in 1..179 degrees, got {hfov_deg}")
    opened = [open_frames(s, max_frames) for s in sources]  # every source checked before work
    seg = create_segmenter(SegmentationConfig())
    pose = create_pose_estimator(Pose2DConfig())
    canon_cfg = Canonical3DConfig()
    canon = Canonical3DEstimator(canon_cfg)
    hands: list[CalibrationHand] = []
    used: dict[str, int] = {}
    try:
        for src in opened:
            used[src.name] = 0
            for n, (_, img) in enumerate(src.frames):
                if n % every:
                    continue
                used[src.name] += 1
                if progress:
                    progress(src.name, n)
                h, w = img.shape[:2]
                intr = src.intrinsics or CameraIntrinsics.estimate(w, h, hfov_deg)
                dets = seg(img)
                poses = pose(img, dets) if dets else []
                if not poses:
                    continue
                can = predict_canonical_sources(canon, poses, intr, [canon_cfg.source])
                for p, c in zip(poses, can[canon_cfg.source]):
                    hands.append(
                        CalibrationHand(
                            src.name,
                            n,
                            HandSide(p.side) == HandSide.LEFT,
                            np.asarray(p.keypoints, float),
                            np.asarray(p.confidence, float),
                            np.asarray(c.joints, float),
                            intr.K,
                            w,
                            h,
                        )
                    )
    finally:
        seg.close()
        pose.close()
    return hands, used


def fit_hands(model: HandModel, hands: Sequence[CalibrationHand]) -> list[HandFitResult]:
    """Fit each hand alone (a fresh track: a (re)appearance fit) with ``model`` as it is."""
    from ..core.manofit import HandObservation, HandTracker, ManoFitConfig
    from ..core.types import CameraIntrinsics, HandSide

    tracker = HandTracker(model, ManoFitConfig(joint_offsets="none"))
    out = []
    for h in hands:
        tracker.reset()
        intr = CameraIntrinsics.from_K(h.K, h.width, h.height)
        side = HandSide.LEFT if h.side_left else HandSide.RIGHT
        obs = HandObservation(side, h.keypoints, h.confidence, h.canonical)
        out.append(tracker.update([obs], intr, 0)[0])
    return out


def calibrate(
    hands: Sequence[CalibrationHand],
    rounds: int = 3,
    model: HandModel | None = None,
    progress: Callable[[int], None] | None = None,
) -> dict:
    """Estimate the joint offsets (``rounds`` refits); returns the calibration's JSON object.

    Raises InputError with fewer fitted hands than the estimate needs.
    """
    from ..core.handmodel import default_hand_model
    from ..core.manofit.offsets import MIN_OFFSET_HANDS, clip_offsets, estimate_joint_offsets

    if not 1 <= rounds <= 10:
        raise InputError(f"rounds must be in 1..10, got {rounds}")
    base = model or default_hand_model()
    offsets = np.zeros((6, 3))
    history = []
    fits = fit_hands(base, hands)
    for k in range(rounds):
        ok = [i for i, f in enumerate(fits) if f.ok]
        update = None
        if ok:
            update = estimate_joint_offsets(
                np.stack([fits[i].joints for i in ok]),
                np.stack([hands[i].K for i in ok]),
                np.stack([hands[i].keypoints for i in ok]),
                np.stack([hands[i].confidence > 0 for i in ok]),
                np.stack([fits[i].global_orient for i in ok]),
                np.array([hands[i].side_left for i in ok]),
            )
        if update is None:
            raise InputError(
                f"{len(ok)} hands fitted: the offsets need at least {MIN_OFFSET_HANDS} (give more "
                f"frames, or frames where the hands are visible)"
            )
        offsets = clip_offsets(offsets + update)
        rms = float(np.sqrt(np.mean([f.residual_2d_px**2 for f in fits if f.ok])))
        history.append(
            {
                "round": k + 1,
                "hands_fitted": len(ok),
                "rms_2d_px_before": round(rms, 3),
                "update_mm": round(1e3 * float(np.abs(update).max()), 3),
            }
        )
        if progress:
            progress(k + 1)
        fits = fit_hands(base.with_joint_offsets(offsets), hands)
    ok = [f for f in fits if f.ok]
    rms = float(np.sqrt(np.mean([f.residual_2d_px**2 for f in ok]))) if ok else None
    return {
        "offsets_m": [[round(float(v), 9) for v in row] for row in offsets],
        "groups": ["thumb", "index", "middle (gauge)", "ring", "little", "wrist"],
        "frame": "hand frame of a right hand, metres (left hands mirror it)",
        "hands": len(hands),
        "rounds": history,
        "rms_2d_px_after": None if rms is None else round(rms, 3),
        "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }


def with_sources(result: dict, used: dict[str, int], every: int, hfov_deg: float) -> dict:
    """Record where the hands came from (frames used per source, the frame step, the FOV)."""
    return dict(result, sources=used, every=every, hfov_deg=hfov_deg)
