# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands eval pose2d``: PCK/AUC, detection rate and handedness on labelled 2D hand sets."""

from __future__ import annotations

import argparse
import json

HELP = (
    "evaluate stages 1+2 (PCK, AUC px / box-normalised, detection rate, handedness) on COCO-style "
    "hand sets"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--data",
        required=True,
        help="one set folder (holding its *.json) or a folder of sets "
        "(e.g. ../shared/realdata)",
    )
    parser.add_argument(
        "--backend", default="mediapipe", choices=("mediapipe", "hrnet"), help="2D pose backend"
    )
    parser.add_argument("--weights", default=None, help="2D pose weights (hrnet)")
    parser.add_argument("--variant", default="hrnet_w32", help="timm HRNet variant (hrnet)")
    parser.add_argument(
        "--seg-backend", default="mediapipe", choices=("mediapipe", "ego2hands", "icnet")
    )
    parser.add_argument(
        "--seg-weights", default=None, help="segmentation weights (ego2hands/icnet)"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--plots", default=None, metavar="DIR", help="write PCK curve PNGs here")


def run(args: argparse.Namespace) -> int:
    from ..core.pose2d import Pose2DConfig, create_pose_estimator
    from ..core.pose2d.evaluate import NORM_MAX, PX_MAX, evaluate, plot_curves
    from ..core.segmentation import SegmentationConfig, create_segmenter

    seg = create_segmenter(SegmentationConfig(backend=args.seg_backend, weights=args.seg_weights))
    pose = create_pose_estimator(
        Pose2DConfig(backend=args.backend, weights=args.weights, variant=args.variant)
    )
    try:
        res = evaluate(args.data, seg, pose)
    finally:
        seg.close()
        pose.close()
    res = {"backend": args.backend, "seg_backend": args.seg_backend, **res}
    if args.plots:
        res["plots"] = [
            str(p) for p in plot_curves(res, args.plots, f"{args.seg_backend}+{args.backend}")
        ]
    if args.json:
        print(json.dumps(res))
        return 0

    def f(v, fmt="{:.3f}"):
        return "-" if v is None else fmt.format(v)

    print(
        f"2D pose evaluation, backend {args.backend} (segmentation {args.seg_backend}); AUC over "
        f"0-{PX_MAX:g} px "
        f"and 0-{NORM_MAX:g} x GT hand size"
    )
    print(
        f"{'set':<12}{'hands':>6}{'det.rate':>9}{'handed.':>9}{'AUC px':>8}{'AUC nrm':>8}"
        f"{'EPE med':>8}"
        f"  | GT box: {'found':>6}{'AUC px':>8}{'AUC nrm':>8}"
    )
    for name, r in [*res["sets"].items(), ("ALL", res)]:
        g = r["gt_box"]
        print(
            f"{name:<12}{r['hands']:>6}{f(r['detection_rate']):>9}{f(r['handedness_accuracy']):>9}"
            f"{f(r['auc_px']):>8}{f(r['auc_norm']):>8}{f(r['epe_px_median'], '{:.1f}'):>8}"
            f"  |         {f(g['found_rate']):>6}{f(g['auc_px']):>8}{f(g['auc_norm']):>8}"
        )
    for p in res.get("plots", []):
        print(f"plot: {p}")
    return 0
