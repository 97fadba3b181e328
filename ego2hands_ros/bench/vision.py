# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands bench vision``: ms per 640x480 frame for each vision stage and backend on this CPU.

Frame: ../shared/footage/tfjs_hands/hands.jpg (two real hands) letterboxed to 640x480 when present,
else a synthetic frame (said in the output). Timed: MediaPipe segmentation in IMAGE and VIDEO
(tracking) mode, the mediapipe pose2d stage on those detections (heatmap rendering only: no second
inference), the ego2hands (CSM) and icnet networks with random weights at 288x512, and hrnet pose2d
with random weights on the frame's hands. Random weights time the same arithmetic as trained ones
(the networks' detections are then whatever random weights give; the timing of the box step varies
a little with them).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

HELP = "time each vision stage/backend per 640x480 frame (median, p95) on this CPU"
FOOTAGE = (
    Path(__file__).resolve().parents[2].parent / "shared" / "footage" / "tfjs_hands" / "hands.jpg"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--frames", type=int, default=30, help="timed frames per case (after 3 warm-up)"
    )
    parser.add_argument("--threads", type=int, default=2, help="torch threads for the networks")
    parser.add_argument("--skip-networks", action="store_true", help="MediaPipe only")
    parser.add_argument("--hrnet-variant", default="hrnet_w32")
    parser.add_argument("--json", action="store_true")


def bench_frame() -> tuple[np.ndarray, str]:
    """(480, 640, 3) uint8 RGB and a description of where it came from."""
    import cv2

    if FOOTAGE.is_file():
        img = cv2.cvtColor(cv2.imread(str(FOOTAGE)), cv2.COLOR_BGR2RGB)
        s = min(640 / img.shape[1], 480 / img.shape[0])
        small = cv2.resize(
            img, (int(img.shape[1] * s), int(img.shape[0] * s)), interpolation=cv2.INTER_AREA
        )
        out = np.full((480, 640, 3), 255, np.uint8)
        y, x = (480 - small.shape[0]) // 2, (640 - small.shape[1]) // 2
        out[y : y + small.shape[0], x : x + small.shape[1]] = small
        return out, f"{FOOTAGE.name} (two real hands) letterboxed to 640x480"
    rng = np.random.default_rng(0)
    out = rng.integers(0, 255, (480, 640, 3), np.uint8)
    return out, "synthetic random frame (../shared footage absent): MediaPipe finds no hands in it"


def _time(fn, frames: int) -> dict:
    for i in range(3):
        fn(i)
    ts = []
    for i in range(frames):
        t = time.perf_counter()
        fn(3 + i)
        ts.append((time.perf_counter() - t) * 1e3)
    return {
        "median_ms": float(np.median(ts)),
        "p95_ms": float(np.percentile(ts, 95)),
        "frames": frames,
    }


def run(args: argparse.Namespace) -> int:
    import torch

    from ..core.pose2d import Pose2DConfig, create_pose_estimator
    from ..core.segmentation import SegmentationConfig, create_segmenter

    torch.set_num_threads(args.threads)
    frame, source = bench_frame()
    n = max(1, args.frames)
    res: dict = {"frame": source, "size": "640x480", "torch_threads": args.threads, "cases": {}}
    cases = res["cases"]
    seg = create_segmenter(SegmentationConfig())
    period = 33_333_333
    raw = seg.hands  # the bare HandLandmarker, the reference for the wrapper's overhead
    cases["mediapipe HandLandmarker alone VIDEO"] = _time(
        lambda i: raw.detect(frame, 10**8 + i * period), n
    )
    # the default: refine_passes and the test-time variants (tta_flip, tta_angle)
    cases["seg mediapipe IMAGE"] = _time(lambda i: seg(frame), n)
    one = create_segmenter(SegmentationConfig(tta_flip=False, tta_angle=0.0))
    cases["seg mediapipe IMAGE without TTA"] = _time(lambda i: one(frame), n)
    one.close()
    plain = create_segmenter(SegmentationConfig(refine_passes=0, tta_flip=False, tta_angle=0.0))
    cases["seg mediapipe IMAGE refine_passes=0"] = _time(lambda i: plain(frame), n)
    plain.close()
    cases["seg mediapipe VIDEO"] = _time(lambda i: seg(frame, stamp_ns=10**9 + i * period), n)
    dets = seg(frame, stamp_ns=10**9 + (n + 10) * period)
    res["hands_in_frame"] = len(dets)
    pose = create_pose_estimator(Pose2DConfig())
    cases["pose2d mediapipe (landmarks from seg)"] = _time(lambda i: pose(frame, dets), n)
    base = 10**9 + (2 * n + 20) * period
    cases["seg+pose2d mediapipe VIDEO"] = _time(
        lambda i: pose(frame, seg(frame, stamp_ns=base + i * period)), n
    )
    seg.close()
    if not args.skip_networks:
        for b in ("ego2hands", "icnet"):
            net = create_segmenter(SegmentationConfig(backend=b, allow_random_weights=True))
            cases[f"seg {b} (random weights, 288x512)"] = _time(
                lambda i: net(frame), max(3, n // 3)
            )
        hr = create_pose_estimator(
            Pose2DConfig(backend="hrnet", variant=args.hrnet_variant, allow_random_weights=True)
        )
        cases[f"pose2d hrnet {args.hrnet_variant} (random weights, {len(dets)} hands)"] = _time(
            lambda i: hr(frame, dets), max(3, n // 3)
        )
    if args.json:
        print(json.dumps(res))
        return 0
    print(
        f"vision benchmark, {source}; {res['hands_in_frame']} hands; torch threads {args.threads}"
    )
    print(f"{'case':<58}{'median ms':>10}{'p95 ms':>9}{'fps':>7}")
    for k, v in cases.items():
        print(f"{k:<58}{v['median_ms']:>10.1f}{v['p95_ms']:>9.1f}{1000 / v['median_ms']:>7.1f}")
    return 0
