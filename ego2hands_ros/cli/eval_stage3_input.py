# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands eval stage3-input``: stage 3 fed keypoints vs the heatmaps stage 2 publishes."""

from __future__ import annotations

import argparse
import json

HELP = (
    "measure stage 3's accuracy with keypoints or stage-2 heatmaps as input (renders and real "
    "photos)"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--data",
        default=None,
        metavar="DIR",
        help="a ge2019_dev-layout set (annotations.json + images) for the real-data part",
    )
    parser.add_argument("--n", type=int, default=5000, help="rendered test poses (default 5000)")
    parser.add_argument(
        "--view", default="ego", choices=("ego", "third"), help="stage-3 weights / poses"
    )
    parser.add_argument("--limit", type=int, default=None, help="use only the first N real images")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    from ..core.canonical3d import Canonical3DConfig, Canonical3DEstimator
    from ..core.errors import InputError
    from ..evaluation import stage3_input as s3

    if args.n < 1:
        raise InputError(f"--n must be >= 1, got {args.n}")
    est = Canonical3DEstimator(Canonical3DConfig(view=args.view, num_threads=1))
    out = {
        "view": args.view,
        "rendered": s3.rendered(est, args.n, args.view).to_dict(),
        "message_bytes_per_hand": {
            "with_heatmaps": s3.message_bytes_per_hand(True),
            "without": s3.message_bytes_per_hand(False),
        },
    }
    if args.data:
        scores, found, total = s3.real_ge2019(est, args.data, args.limit)
        out["real"] = {**scores.to_dict(), "found": found, "total": total}
    if args.json:
        print(json.dumps(out))
        return 0
    print(
        f"stage 3 ({args.view} weights) by input; error in key-bone units, AUC over 0-1 key bone"
    )
    print(f"{'set':<10}{'hands':>7}" + "".join(f"{k:>26}" for k in s3.INPUTS))
    for name in ("rendered", "real"):
        if name in out:
            r = out[name]
            cells = "".join(
                f"{'EPE %.3f AUC %.3f' % (r['epe'][k], r['auc'][k]):>26}" for k in s3.INPUTS
            )
            print(f"{name:<10}{r['n']:>7}{cells}")
    b = out["message_bytes_per_hand"]
    print(
        f"HandKeypoints2D per hand: {b['with_heatmaps']} bytes with heatmaps, {b['without']} "
        "without"
    )
    return 0
