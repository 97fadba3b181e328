# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands eval bag``: score recorded (or offline-run) predictions against bags' ground truth.

Several bags (or a folder of bags) are evaluated as one task per bag through the distributed engine
(:mod:`ego2hands_ros.distributed`, Ray: local cores or ``--address``), the same one that
``ego2hands convert`` uses; the paper-shaped table then covers all of them.
"""

from __future__ import annotations

import argparse
import json
import sys

HELP = (
    "evaluate predictions against a bag's ground truth (2D/3D/root spherical PCK AUC, global EPE, "
    "per sequence)"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "bags",
        nargs="+",
        metavar="IN",
        help="bag(s) with ground truth (/hands/gt/*), one sequence each, or folders " "of bags",
    )
    parser.add_argument(
        "--pred",
        nargs="+",
        default=None,
        metavar="OUT",
        help="bag(s) with recorded predictions, one per IN (default: IN itself if it holds "
        "/hands/* predictions, else run the pipeline offline on IN's images)",
    )
    parser.add_argument(
        "--isolated",
        action="store_true",
        help="run the pipeline offline, feeding each stage the ground truth of the earlier ones",
    )
    parser.add_argument(
        "--offline",
        action="store_true",
        help="run the pipeline offline even if IN holds recorded predictions",
    )
    parser.add_argument(
        "--depth",
        action="store_true",
        help="offline/isolated runs: give ManoFit the bag's aligned depth "
        "(/camera/depth/image_raw)",
    )
    parser.add_argument(
        "--out", metavar="DIR", default=None, help="write report.md, report.json and PCK PNGs here"
    )
    parser.add_argument(
        "--json", action="store_true", help="print one JSON object instead of the table"
    )
    parser.add_argument(
        "--max-frames",
        type=int,
        default=None,
        help="offline runs: at most this many frames per bag",
    )
    g = parser.add_argument_group("offline pipeline")
    g.add_argument(
        "--seg-backend", default="mediapipe", choices=("mediapipe", "ego2hands", "icnet")
    )
    g.add_argument("--seg-weights", default=None)
    g.add_argument("--pose-backend", default="mediapipe", choices=("mediapipe", "hrnet"))
    g.add_argument("--pose-weights", default=None)
    g.add_argument(
        "--canonical-weights",
        default=None,
        help="3D canonical weights (default: the committed 'ego')",
    )
    g.add_argument(
        "--view", default="ego", choices=("ego", "third"), help="3D canonical model view"
    )
    g.add_argument(
        "--canonical-source",
        default=None,
        choices=("network", "mediapipe", "fused"),
        help="stage-3 source (default: Canonical3DConfig's)",
    )
    g.add_argument("--threads", type=int, default=2, help="torch CPU threads")
    t = parser.add_argument_group("thresholds (PCK ranges)")
    t.add_argument("--pck2d-max", type=float, default=20.0, help="2D PCK range 0..this px")
    t.add_argument(
        "--pck3d-max", type=float, default=1.0, help="3D canonical PCK range 0..this key bones"
    )
    t.add_argument(
        "--angle-max", type=float, default=10.0, help="root direction PCK range 0..this degrees"
    )
    t.add_argument(
        "--radius-max", type=float, default=10.0, help="root distance PCK range 0..this cm"
    )
    parser.add_argument("--no-progress", action="store_true", help="no tqdm bar")
    e = parser.add_argument_group("several bags (one task per bag, through Ray)")
    e.add_argument(
        "--workers",
        type=int,
        default=None,
        help="parallel bags (default: one bag in this process; several: every local "
        "core); 0 = all in this process",
    )
    e.add_argument("--address", help="Ray cluster ('auto' or ray://HOST:PORT); default: local")


def _pipeline_configs(args: argparse.Namespace):
    from ..core.canonical3d import Canonical3DConfig
    from ..core.pose2d import Pose2DConfig
    from ..core.segmentation import SegmentationConfig

    return (
        SegmentationConfig(
            backend=args.seg_backend, weights=args.seg_weights, num_threads=args.threads
        ),
        Pose2DConfig(
            backend=args.pose_backend, weights=args.pose_weights, num_threads=args.threads
        ),
        Canonical3DConfig(
            weights=args.canonical_weights,
            view=args.view,
            num_threads=args.threads,
            **({"source": args.canonical_source} if args.canonical_source else {}),
        ),
    )


def expand_bags(paths: list[str]) -> list[str]:
    """Bags as given, with each folder that is not a bag itself replaced by the bags inside it."""
    from pathlib import Path

    from ..core.errors import InputError

    out = []
    for p in paths:
        d = Path(p)
        if d.is_dir() and not (d / "metadata.yaml").exists() and not any(d.glob("*.mcap")):
            kids = sorted(
                str(c)
                for c in d.iterdir()
                if c.suffix == ".mcap" or (c.is_dir() and (c / "metadata.yaml").exists())
            )
            if not kids:
                raise InputError(f"{p}: neither a bag nor a folder of bags")
            out.extend(kids)
        else:
            out.append(str(p))
    return out


class BagTask:
    """Evaluates one bag (GT and predictions, or the pipeline run offline): one engine task."""

    def __init__(self, args: argparse.Namespace, progress: bool = False) -> None:
        self.args = args
        self.progress = progress
        self.configs = None

    def __call__(self, item: tuple[str, str | None]) -> dict:
        from ..core.errors import BagError
        from ..evaluation.bag_eval import (
            GT_TOPICS,
            PRED_TOPICS,
            has_any,
            match_sequence,
            open_bag,
            read_sequence,
            require_ground_truth,
        )

        args = self.args
        bag, pred_bag = item
        reader = open_bag(bag)
        require_ground_truth(reader, bag)
        gt = read_sequence(bag, GT_TOPICS, reader=reader, with_masks=args.isolated)
        timing = None
        if pred_bag is not None:
            pr = open_bag(pred_bag)
            if not has_any(pr, PRED_TOPICS):
                raise BagError(
                    f"prediction bag {pred_bag} holds none of " f"{', '.join(PRED_TOPICS.names())}"
                )
            pred, mode = read_sequence(pred_bag, PRED_TOPICS, name=gt.name, reader=pr), "recorded"
        elif has_any(reader, PRED_TOPICS) and not (args.isolated or args.offline or args.depth):
            pred, mode = read_sequence(bag, PRED_TOPICS, name=gt.name, reader=reader), "recorded"
        else:
            from ..evaluation.offline import run_pipeline_on_bag

            if self.configs is None:
                self.configs = _pipeline_configs(args)
            res = run_pipeline_on_bag(
                bag,
                *self.configs,
                None,
                isolated=args.isolated,
                gt=gt,
                max_frames=args.max_frames,
                progress=self.progress,
                name=gt.name,
                depth=args.depth,
            )
            pred, timing = res.predictions, res.median_ms()
            mode = ("isolated" if args.isolated else "offline") + ("+depth" if args.depth else "")
        return {
            "errors": match_sequence(gt, pred),
            "mode": mode,
            "name": gt.name,
            "timing": timing,
        }


def bag_task(args: argparse.Namespace, progress: bool = False) -> BagTask:
    """Picklable factory of :class:`BagTask` for the engine."""
    return BagTask(args, progress)


def evaluate_bags(
    args: argparse.Namespace, bags: list[str], preds: list[str] | None
) -> list[dict]:
    """Run one task per bag through the engine; results in the order of ``bags``.

    A single bag or ``--workers 0`` runs in this process.
    """
    import functools

    from tqdm import tqdm

    from ..distributed import EngineConfig, map_unordered

    items = [(b, preds[i] if preds else None) for i, b in enumerate(bags)]
    workers = args.workers if args.workers is not None else (0 if len(items) == 1 else None)
    out: list = [None] * len(items)
    bar = tqdm(
        total=len(items), desc="sequences", unit="bag", disable=args.no_progress or len(items) < 2
    )
    frames_bar = workers == 0 and len(items) == 1 and not args.no_progress
    for i, r in map_unordered(
        functools.partial(bag_task, args, frames_bar),
        items,
        EngineConfig(workers=workers, address=args.address),
    ):
        out[i] = r
        bar.update()
    bar.close()
    return out


def run(args: argparse.Namespace) -> int:
    from ..core.errors import InputError
    from ..core.metrics.pose_eval import EvalThresholds, average_row, pooled, sequence_metrics
    from ..evaluation.report import EvalReport, write_report

    for name, v in (
        ("--pck2d-max", args.pck2d_max),
        ("--pck3d-max", args.pck3d_max),
        ("--angle-max", args.angle_max),
        ("--radius-max", args.radius_max),
    ):
        if not v > 0:
            raise InputError(f"{name} must be positive, got {v}")
    if args.pred is not None and (args.isolated or args.offline):
        raise InputError(
            "--pred reads recorded predictions; it cannot be combined with --isolated/--offline"
        )
    if args.depth and args.pred is not None:
        raise InputError("--depth runs the pipeline on the bag; it cannot be combined with --pred")
    th = EvalThresholds(
        pck2d_px=(0.0, args.pck2d_max),
        pck3d_keybone=(0.0, args.pck3d_max),
        root_angle_deg=(0.0, args.angle_max),
        root_radius_cm=(0.0, args.radius_max),
    )

    bags = expand_bags(args.bags)
    preds = expand_bags(args.pred) if args.pred is not None else None
    if preds is not None and len(preds) != len(bags):
        raise InputError(f"--pred needs one bag per IN bag: got {len(preds)} for {len(bags)}")
    results = evaluate_bags(args, bags, preds)
    errors = [r["errors"] for r in results]
    modes = {r["mode"] for r in results}
    timings = {r["name"]: r["timing"] for r in results if r["timing"] is not None}
    notes: list[str] = []

    rows = [sequence_metrics(e, th) for e in errors]
    report = EvalReport(
        rows,
        average_row(rows, th),
        pooled(errors, th),
        th,
        "+".join(sorted(modes)),
        notes,
        timings,
    )
    files = write_report(report, args.out) if args.out else []
    if args.json:
        d = report.to_dict()
        if files:
            d["files"] = [str(p) for p in files]
        print(json.dumps(d))
        return 0
    from ..core.metrics.pose_eval import paper_table

    print(
        f"Pose evaluation ({report.mode}); AUC ranges: 2D 0-{th.pck2d_px[1]:g} px, 3D "
        f"0-{th.pck3d_keybone[1]:g} "
        f"key bones, angle 0-{th.root_angle_deg[1]:g} deg, radius 0-{th.root_radius_cm[1]:g} cm"
    )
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
