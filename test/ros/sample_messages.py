# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Deterministic, fully populated instances of every ego2hands_msgs type (rclpy classes)."""

from __future__ import annotations

import numpy as np


def build_all() -> dict[str, object]:
    from ego2hands_ros import msgconv
    from ego2hands_ros.core.manofit import HandFitResult
    from ego2hands_ros.core.types import HandDetection, HandPose2D, HandPose3DCanonical, HandSide

    f = msgconv.RclpyFactory()
    rng = np.random.default_rng(42)
    hdr = msgconv.header(f, 1_700_000_000_123_456_789, "camera_optical_frame")
    mask = np.zeros((48, 64), np.uint8)
    mask[10:20, 5:30] = 255
    mask2 = np.zeros((48, 64), np.uint8)
    mask2[25:40, 35:60] = 255
    dets = [
        HandDetection(
            HandSide.LEFT,
            np.array([5, 10, 30, 20.0]),
            0.9,
            mask,
            rng.uniform(0, 1, (48, 64)),
            rng.uniform(0, 64, (21, 2)),
            rng.uniform(0, 1, 21),
        ),
        HandDetection(HandSide.RIGHT, np.array([35, 25, 60, 40.0]), 0.8, mask2),
    ]
    seg = msgconv.segmentation_msg(f, hdr, dets, 64, 48)
    poses = [
        HandPose2D(
            HandSide.LEFT,
            rng.uniform(0, 64, (21, 2)),
            rng.uniform(0, 1, 21),
            rng.uniform(0, 1, (21, 56, 56)).astype(np.float32),
            rng.normal(size=(2, 3)),
            0.7,
        )
    ]
    p2d = msgconv.poses2d_msg(f, hdr, poses, 64, 48)
    can = msgconv.canonical_msg(
        f,
        hdr,
        [HandPose3DCanonical(HandSide.RIGHT, rng.normal(size=(21, 3)), rng.uniform(0, 1, 21))],
    )
    tr = HandFitResult(
        HandSide.RIGHT,
        7,
        "tracking",
        True,
        "",
        rng.normal(size=10),
        rng.normal(size=45),
        rng.normal(size=3),
        rng.normal(size=3),
        rng.normal(size=(21, 3)),
        1.5,
        0.02,
        12,
        0.8,
        hand_scale=1.1,
        side_confidence=0.9,
    )
    tracks = msgconv.tracks_msg(f, hdr, [tr], model="open")
    out = {
        "/t/segmentation": seg,
        "/t/detection": seg.hands[0],
        "/t/poses2d": p2d,
        "/t/kp2d": p2d.hands[0],
        "/t/canonical": can,
        "/t/kp3d": can.hands[0],
        "/t/tracks": tracks,
        "/t/track": tracks.hands[0],
    }
    return out
