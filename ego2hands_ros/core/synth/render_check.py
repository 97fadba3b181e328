# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""How often MediaPipe's HandLandmarker finds the rendered hands (a realism check of the renderer).

A detection matches a ground-truth hand when the median distance between its 21 landmarks and the
true 2D keypoints is below ``match_frac`` (0.2) of the hand's size (the longer side of its true
keypoint box); matching is greedy by that distance, one detection per hand. A hand counts as found
when some detection matches it; ``side_correct`` also needs MediaPipe's handedness to agree.

Rates are given over all frames and over the frames where both hands are fully in view (all 21
keypoints inside the image and at least ``min_area_px`` mask pixels), the fairer figure.

    from ego2hands_ros.core.synth.render_check import mediapipe_detection_rate
    rate = mediapipe_detection_rate(render_sequence(200, view="ego", seed=1))
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Iterable

import numpy as np

from ..types import HandSide

if TYPE_CHECKING:
    from ..mediapipe_hands import MediaPipeHands


@dataclass
class DetectionRate:
    """Counts of the MediaPipe check; rates are properties."""

    frames: int = 0
    both_found: int = 0
    hands: int = 0
    hands_found: int = 0
    side_correct: int = 0
    full_frames: int = 0  # frames with both hands fully in view
    full_both_found: int = 0
    per_side: dict = field(default_factory=lambda: {HandSide.LEFT: [0, 0], HandSide.RIGHT: [0, 0]})
    median_err_frac: list = field(default_factory=list)  # per matched hand

    @property
    def both_rate(self) -> float:
        return self.both_found / max(self.frames, 1)

    @property
    def hand_rate(self) -> float:
        return self.hands_found / max(self.hands, 1)

    @property
    def full_both_rate(self) -> float:
        return self.full_both_found / max(self.full_frames, 1)

    def summary(self) -> str:
        ls, rs = self.per_side[HandSide.LEFT], self.per_side[HandSide.RIGHT]
        err = float(np.median(self.median_err_frac)) if self.median_err_frac else float("nan")
        return (
            f"MediaPipe HandLandmarker (IMAGE mode, 2 hands) on {self.frames} frames: both hands "
            "found in "
            f"{100 * self.both_rate:.1f} % of frames ({100 * self.full_both_rate:.1f} % of the "
            f"{self.full_frames} frames with both hands fully in view); hands found "
            f"{100 * self.hand_rate:.1f} % "
            f"(left {100 * ls[0] / max(ls[1], 1):.1f} %, right {100 * rs[0] / max(rs[1], 1):.1f} "
            "%), "
            f"handedness correct for {100 * self.side_correct / max(self.hands_found, 1):.1f} % "
            "of found hands, "
            f"median landmark error {100 * err:.1f} % of the hand size"
        )


def match_detections(
    gt_keypoints: list[np.ndarray], det_keypoints: list[np.ndarray], match_frac: float = 0.2
) -> list[tuple[int, int, float]]:
    """Greedy matching: (gt index, detection index, median error / hand size) pairs."""
    cand = []
    for g, kp in enumerate(gt_keypoints):
        size = max(float(np.ptp(kp[:, 0])), float(np.ptp(kp[:, 1])), 1.0)
        for d, dk in enumerate(det_keypoints):
            err = float(np.median(np.linalg.norm(dk - kp, axis=1))) / size
            if err < match_frac:
                cand.append((err, g, d))
    cand.sort()
    used_g, used_d, out = set(), set(), []
    for err, g, d in cand:
        if g in used_g or d in used_d:
            continue
        used_g.add(g)
        used_d.add(d)
        out.append((g, d, err))
    return out


def mediapipe_detection_rate(
    frames: Iterable,
    detector: MediaPipeHands | None = None,
    match_frac: float = 0.2,
    min_area_px: int = 400,
    progress: bool = False,
) -> DetectionRate:
    """Run MediaPipe (IMAGE mode, 2 hands) on synthetic frames.

    The frames are :class:`~ego2hands_ros.core.synth.sequence.SynthFrame` s.
    """
    from ..mediapipe_hands import MediaPipeHands

    own = detector is None
    det = detector or MediaPipeHands()
    rate = DetectionRate()
    it = frames
    if progress:
        from tqdm import tqdm

        it = tqdm(frames, desc="mediapipe", unit="frame")
    try:
        for fr in it:
            found = det.detect(fr.image)
            gts = list(fr.hands)
            matches = match_detections(
                [h.keypoints_2d for h in gts], [f.keypoints for f in found], match_frac
            )
            hit = {g: (d, e) for g, d, e in matches}
            rate.frames += 1
            rate.hands += len(gts)
            rate.hands_found += len(hit)
            rate.both_found += int(len(hit) == len(gts))
            w, h = fr.intrinsics.width, fr.intrinsics.height
            full = all(
                np.all((g.keypoints_2d >= 0) & (g.keypoints_2d < [w, h]))
                and g.area_px >= min_area_px
                for g in gts
            )
            if full:
                rate.full_frames += 1
                rate.full_both_found += int(len(hit) == len(gts))
            for gi, g in enumerate(gts):
                rate.per_side[g.side][1] += 1
                if gi in hit:
                    d, e = hit[gi]
                    rate.per_side[g.side][0] += 1
                    rate.side_correct += int(found[d].side == g.side)
                    rate.median_err_frac.append(e)
    finally:
        if own:
            det.close()
    return rate
