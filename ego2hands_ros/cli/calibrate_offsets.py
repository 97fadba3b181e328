# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands calibrate offsets``: the hand model's joint offsets for a keypoint source."""

from __future__ import annotations

import argparse
import json

HELP = (
    "estimate the hand model's joint offsets (where the keypoint source puts the wrist and each "
    "finger's base joint) from real frames without ground truth; ManoFit's joint_offsets reads "
    "the file"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "sources",
        nargs="+",
        metavar="CLIP_OR_IMAGES",
        help="video/GIF file, image file or folder, rosbag2 folder or .mcap (several: pooled)",
    )
    parser.add_argument("-o", "--output", required=True, help="JSON file to write")
    parser.add_argument("--every", type=int, default=2, help="use every N-th frame (default 2)")
    parser.add_argument(
        "--rounds", type=int, default=3, help="estimate-and-refit rounds (1..10, default 3)"
    )
    parser.add_argument(
        "--hfov",
        type=float,
        default=60.0,
        help="horizontal field of view (degrees) for inputs without CameraInfo (default 60)",
    )
    parser.add_argument("--max-frames", type=int, default=None, help="at most N frames a source")
    parser.add_argument("--no-progress", action="store_true", help="no progress lines")


def run(args: argparse.Namespace) -> int:
    import sys
    from pathlib import Path

    from ..core.errors import InputError
    from ..evaluation.conversion import check_writable, write_json_atomic
    from ..evaluation.offsets_calibration import calibrate, collect_hands, with_sources

    if args.max_frames is not None and args.max_frames < 1:
        raise InputError(f"--max-frames must be >= 1, got {args.max_frames}")
    if not 1 <= args.rounds <= 10:
        raise InputError(f"--rounds must be in 1..10, got {args.rounds}")
    out = Path(args.output)
    check_writable(out.parent if str(out.parent) else Path("."))
    say = (lambda *a: None) if args.no_progress else (lambda *a: print(*a, file=sys.stderr))
    hands, used = collect_hands(
        args.sources,
        every=args.every,
        hfov_deg=args.hfov,
        max_frames=args.max_frames,
        progress=lambda name, n: n % 50 == 0 and say(f"{name}: frame {n}"),
    )
    say(f"{len(hands)} hands in {sum(used.values())} frames; fitting")
    result = calibrate(hands, args.rounds, progress=lambda k: say(f"round {k} done"))
    result = with_sources(result, used, args.every, args.hfov)
    result["command"] = "ego2hands calibrate offsets " + " ".join(
        [*map(str, args.sources), "-o", str(out), "--every", str(args.every), "--rounds",
         str(args.rounds), "--hfov", f"{args.hfov:g}"]
    )  # fmt: skip
    write_json_atomic(out, result)
    print(json.dumps({k: result[k] for k in ("offsets_m", "hands", "rounds")}, indent=1))
    return 0
