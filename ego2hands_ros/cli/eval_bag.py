"""``ego2hands eval bag``: score recorded (or offline-run) predictions against a bag's ground truth."""

from __future__ import annotations

import argparse
import json
import sys

HELP = "evaluate predictions against a bag's ground truth (2D/3D/root spherical PCK AUC, global EPE, per sequence)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bags", nargs="+", metavar="IN",
                        help="bag(s) with ground truth (/hands/gt/*), one sequence each")
    parser.add_argument("--pred", nargs="+", default=None, metavar="OUT",
                        help="bag(s) with recorded predictions, one per IN (default: IN itself if it holds "
                             "/hands/* predictions, else run the pipeline offline on IN's images)")
    parser.add_argument("--isolated", action="store_true",
                        help="run the pipeline offline, feeding each stage the ground truth of the earlier ones")
    parser.add_argument("--offline", action="store_true",
                        help="run the pipeline offline even if IN holds recorded predictions")
    parser.add_argument("--out", metavar="DIR", default=None, help="write report.md, report.json and PCK PNGs here")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    parser.add_argument("--max-frames", type=int, default=None, help="offline runs: at most this many frames per bag")
    g = parser.add_argument_group("offline pipeline")
    g.add_argument("--seg-backend", default="mediapipe", choices=("mediapipe", "ego2hands", "icnet"))
    g.add_argument("--seg-weights", default=None)
    g.add_argument("--pose-backend", default="mediapipe", choices=("mediapipe", "hrnet"))
    g.add_argument("--pose-weights", default=None)
    g.add_argument("--canonical-weights", default=None, help="3D canonical weights (default: the committed 'ego')")
    g.add_argument("--view", default="ego", choices=("ego", "third"), help="3D canonical model view")
    g.add_argument("--threads", type=int, default=2, help="torch CPU threads")
    t = parser.add_argument_group("thresholds (PCK ranges)")
    t.add_argument("--pck2d-max", type=float, default=20.0, help="2D PCK range 0..this px")
    t.add_argument("--pck3d-max", type=float, default=1.0, help="3D canonical PCK range 0..this key bones")
    t.add_argument("--angle-max", type=float, default=10.0, help="root direction PCK range 0..this degrees")
    t.add_argument("--radius-max", type=float, default=10.0, help="root distance PCK range 0..this cm")
    parser.add_argument("--no-progress", action="store_true", help="no tqdm bar")


def _pipeline_configs(args: argparse.Namespace):
    from ..core.canonical3d import Canonical3DConfig
    from ..core.pose2d import Pose2DConfig
    from ..core.segmentation import SegmentationConfig

    return (SegmentationConfig(backend=args.seg_backend, weights=args.seg_weights, num_threads=args.threads),
            Pose2DConfig(backend=args.pose_backend, weights=args.pose_weights, num_threads=args.threads),
            Canonical3DConfig(weights=args.canonical_weights, view=args.view, num_threads=args.threads))


def run(args: argparse.Namespace) -> int:
    from ..core.errors import BagError, InputError
    from ..core.metrics.pose_eval import EvalThresholds, average_row, pooled, sequence_metrics
    from ..evaluation.bag_eval import (GT_TOPICS, PRED_TOPICS, has_any, match_sequence, open_bag, read_sequence,
                                       require_ground_truth)
    from ..evaluation.report import EvalReport, write_report

    for name, v in (("--pck2d-max", args.pck2d_max), ("--pck3d-max", args.pck3d_max),
                    ("--angle-max", args.angle_max), ("--radius-max", args.radius_max)):
        if not v > 0:
            raise InputError(f"{name} must be positive, got {v}")
    if args.pred is not None and len(args.pred) != len(args.bags):
        raise InputError(f"--pred needs one bag per IN bag: got {len(args.pred)} for {len(args.bags)}")
    if args.pred is not None and (args.isolated or args.offline):
        raise InputError("--pred reads recorded predictions; it cannot be combined with --isolated/--offline")
    th = EvalThresholds(pck2d_px=(0.0, args.pck2d_max), pck3d_keybone=(0.0, args.pck3d_max),
                        root_angle_deg=(0.0, args.angle_max), root_radius_cm=(0.0, args.radius_max))

    errors, notes, modes, timings = [], [], set(), {}
    configs = None
    from tqdm import tqdm

    seq_bar = tqdm(args.bags, desc="sequences", unit="bag", disable=args.no_progress or len(args.bags) < 2)
    for i, bag in enumerate(seq_bar):
        reader = open_bag(bag)
        require_ground_truth(reader, bag)
        gt = read_sequence(bag, GT_TOPICS, reader=reader, with_masks=args.isolated)
        if args.pred is not None:
            pr = open_bag(args.pred[i])
            if not has_any(pr, PRED_TOPICS):
                raise BagError(f"prediction bag {args.pred[i]} holds none of {', '.join(PRED_TOPICS.all())}")
            pred = read_sequence(args.pred[i], PRED_TOPICS, name=gt.name, reader=pr)
            modes.add("recorded")
        elif has_any(reader, PRED_TOPICS) and not (args.isolated or args.offline):
            pred = read_sequence(bag, PRED_TOPICS, name=gt.name, reader=reader)
            modes.add("recorded")
        else:
            from ..evaluation.offline import run_pipeline_on_bag

            if configs is None:
                configs = _pipeline_configs(args)
            res = run_pipeline_on_bag(bag, *configs, None, isolated=args.isolated, gt=gt,
                                      max_frames=args.max_frames, progress=not args.no_progress, name=gt.name)
            pred = res.predictions
            modes.add("isolated" if args.isolated else "offline")
            timings[gt.name] = res.median_ms()
        errors.append(match_sequence(gt, pred))

    rows = [sequence_metrics(e, th) for e in errors]
    report = EvalReport(rows, average_row(rows, th), pooled(errors, th), th, "+".join(sorted(modes)), notes,
                        timings)
    files = write_report(report, args.out) if args.out else []
    if args.json:
        d = report.to_dict()
        if files:
            d["files"] = [str(p) for p in files]
        print(json.dumps(d))
        return 0
    from ..core.metrics.pose_eval import paper_table

    print(f"Pose evaluation ({report.mode}); AUC ranges: 2D 0-{th.pck2d_px[1]:g} px, 3D 0-{th.pck3d_keybone[1]:g} "
          f"key bones, angle 0-{th.root_angle_deg[1]:g} deg, radius 0-{th.root_radius_cm[1]:g} cm")
    print(paper_table(report.sequences, report.mean))
    shown = set()
    for s in report.sequences:
        for n in s.notes:
            if n not in shown:
                shown.add(n)
                print(f"note: {s.name}: {n}", file=sys.stderr)
    for p in files:
        print(f"wrote {p}")
    return 0
