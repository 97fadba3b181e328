# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands eval video``: tracking stability on a clip or bag without ground truth."""

from __future__ import annotations

import argparse
import json

HELP = (
    "tracking stability on a video, GIF, image folder or bag without ground truth (hands per "
    "frame, side swaps, track ids, wrist jitter; MediaPipe alone as the baseline)"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "clips",
        nargs="+",
        metavar="CLIP_OR_BAG",
        help="video/GIF file, image file or folder, rosbag2 folder or .mcap",
    )
    parser.add_argument(
        "--json", action="store_true", help="print JSON (one object, or a list for several clips)"
    )
    parser.add_argument(
        "--hfov",
        type=float,
        default=60.0,
        help="horizontal field of view (degrees) for the estimated intrinsics "
        "when the input has no CameraInfo",
    )
    parser.add_argument("--max-frames", type=int, default=None, help="at most this many frames")
    parser.add_argument(
        "--max-missed-frames",
        type=int,
        default=None,
        help="ManoFitConfig.max_missed_frames (frames a missed hand is predicted)",
    )
    parser.add_argument(
        "--joint-offsets",
        default=None,
        metavar="NAME_OR_FILE",
        help="ManoFit's skeleton: 'none', 'mediapipe' or an `ego2hands calibrate offsets` file "
        "(default: ManoFitConfig's)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no tqdm bar")


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from ..core.errors import InputError
    from ..core.manofit import ManoFitConfig
    from ..evaluation.video import format_report, run_video

    if not 1.0 <= args.hfov <= 179.0:
        raise InputError(f"--hfov must be in 1..179 degrees, got {args.hfov}")
    if args.max_frames is not None and args.max_frames < 1:
        raise InputError(f"--max-frames must be >= 1, got {args.max_frames}")
    cfg = ManoFitConfig()
    if args.max_missed_frames is not None:
        cfg = replace(cfg, max_missed_frames=args.max_missed_frames)
    if args.joint_offsets is not None:
        cfg = replace(cfg, joint_offsets=args.joint_offsets)  # a bad file: InputError
    reports = [
        run_video(
            c, cfg, hfov_deg=args.hfov, max_frames=args.max_frames, progress=not args.no_progress
        )
        for c in args.clips
    ]
    if args.json:
        out = [r.to_dict() for r in reports]
        print(json.dumps(out[0] if len(out) == 1 else out, indent=1))
    else:
        print("\n".join(format_report(r) for r in reports))
    return 0
