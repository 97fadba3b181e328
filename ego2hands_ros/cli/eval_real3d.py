# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands eval real3d``: the pipeline on real images with 3D ground truth.

The work is in :mod:`ego2hands_ros.evaluation.real3d`.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

HELP = (
    "evaluate the pipeline's 3D (stage 3 and ManoFit, root-relative and camera-space) on real "
    "images with 3D ground truth, against MediaPipe's world landmarks"
)


def _default_sets() -> list[Path]:
    shared = Path(
        os.environ.get("EGO2HANDS_SHARED", Path(__file__).resolve().parents[3] / "shared")
    )
    sets = [shared / "realdata3d" / "ge2019_dev", shared / "realdata" / "rhd"]
    return [s for s in sets if s.is_dir()]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--data",
        nargs="+",
        type=Path,
        default=None,
        metavar="DIR",
        help="set folders (annotations.json layout, or COCO json with joint_cam); default: "
        "ge2019_dev and rhd of ../shared ($EGO2HANDS_SHARED) when present",
    )
    parser.add_argument(
        "--source",
        default=None,
        choices=("network", "mediapipe", "fused"),
        help="stage-3 source of the headline figures (default: Canonical3DConfig's)",
    )
    parser.add_argument(
        "--view", default=None, choices=("ego", "third"), help="stage-3 committed weights"
    )
    parser.add_argument("--weights", type=Path, default=None, help="stage-3 network weights (.pt)")
    parser.add_argument(
        "--refine-passes",
        type=int,
        default=None,
        metavar="N",
        help="stage-1 MediaPipe landmark refinement passes per image (default: "
        "SegmentationConfig's; 0 = MediaPipe's IMAGE mode as it is)",
    )
    parser.add_argument(
        "--tta-flip",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="stage 1 also on the mirrored image, landmarks averaged (default: "
        "SegmentationConfig's)",
    )
    parser.add_argument(
        "--tta-angle",
        type=float,
        default=None,
        metavar="DEG",
        help="stage 1 also on the image turned by -DEG and +DEG, landmarks averaged (0 = no "
        "turns; default: SegmentationConfig's)",
    )
    parser.add_argument(
        "--image-depth-weight",
        type=float,
        default=None,
        metavar="W",
        help="stage 3: weight of MediaPipe's image-landmark depth blended into its world "
        "landmarks' depth, 0 .. 1 (0 = world landmarks alone; default: Canonical3DConfig's)",
    )
    parser.add_argument(
        "--joint-offsets",
        default=None,
        metavar="NAME_OR_FILE",
        help="ManoFit's skeleton: 'none', 'mediapipe' (the packaged calibration to MediaPipe's "
        "keypoints) or an `ego2hands calibrate offsets` file (default: ManoFitConfig's)",
    )
    parser.add_argument("--every", type=int, default=1, help="use every N-th image (quick runs)")
    parser.add_argument("--limit", type=int, default=None, help="at most this many images per set")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--plots", type=Path, default=None, metavar="OUT", help="write PCK plots (PNG) here"
    )
    parser.add_argument(
        "--records",
        type=Path,
        default=None,
        metavar="FILE",
        help="also save every hand's predictions and GT (.npz) for further analysis",
    )


def _fmt(v, spec: str = "{:.1f}") -> str:
    return "-" if v is None else spec.format(v)


def _print_set(name: str, res: dict) -> None:
    print(
        f"\n== {name}: {res['gt_hands']} GT hands on {res['images']} images"
        + (f", dropped {res['dropped']}" if res["dropped"] else "")
    )
    print(
        f"detection {_fmt(res['detection_rate'], '{:.3f}')} (MediaPipe alone "
        f"{_fmt(res['mediapipe_detection_rate'], '{:.3f}')}), side accuracy "
        f"{_fmt(res['side_accuracy'], '{:.3f}')} of {res['side_known']}, 2D error "
        f"{_fmt(res['error_2d_px'])} px (median {_fmt(res['error_2d_px_median'])}), "
        f"2D size error {_fmt(res['size_2d_pct_std'])} % std (mean "
        f"{_fmt(res['size_2d_pct'], '{:+.1f}')} %), "
        f"ManoFit failures {res['fit_failed']}"
    )
    cols = (
        "n",
        "mpjpe_mm",
        "pa_mpjpe_mm",
        "auc_3d",
        "cs_mpjpe_mm",
        "cs_mpjpe_mm_median",
        "root_mm",
        "root_angle_deg",
        "root_radius_mm",
        "cs_mpjpe_mm_best_scale",
    )
    head = (
        "method",
        "n",
        "MPJPE",
        "PA",
        "AUC3D",
        "csMPJPE",
        "cs med",
        "root",
        "angle",
        "radius",
        "cs@size",
    )
    print("".join(f"{h:>10}" if i else f"{h:<22}" for i, h in enumerate(head)))
    for m, r in res["methods"].items():
        cells = [f"{m:<22}"]
        for c in cols:
            v = r.get(c)
            cells.append(
                f"{_fmt(v, '{:d}' if c == 'n' else '{:.3f}' if c == 'auc_3d' else '{:.1f}'):>10}"
            )
        print("".join(cells))


def _save_records(path: Path, runs) -> None:
    import numpy as np

    out: dict[str, np.ndarray] = {}
    for run in runs:
        for i, r in enumerate(run.records):
            key = f"{run.name}/{i:05d}"
            out[f"{key}/gt"] = r.gt.joints
            out[f"{key}/K"] = r.gt.intrinsics.K
            if r.keypoints is not None:
                out[f"{key}/kp2d"] = r.keypoints
            for name in ("confidence", "world", "depth", "crop_ray"):
                if getattr(r, name) is not None:
                    out[f"{key}/{name}"] = getattr(r, name)
            if r.mp_world is not None:
                out[f"{key}/mp_world"] = r.mp_world
            for s, c in r.stage3.items():
                out[f"{key}/stage3_{s}"] = c
            for k, j in r.fits.items():
                if j is not None:
                    out[f"{key}/fit_{k}"] = j
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".partial.npz")
    np.savez_compressed(tmp, **out)
    tmp.replace(path)


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from ..core.canonical3d import Canonical3DConfig
    from ..core.errors import InputError
    from ..core.manofit import ManoFitConfig
    from ..core.mediapipe_hands import MAX_TTA_ANGLE
    from ..core.segmentation import SegmentationConfig
    from ..evaluation.real3d import Real3DPipeline, plot_pck, run_set, summarise
    from ..evaluation.real3d_data import load_real3d_set

    sets = args.data or _default_sets()
    if not sets:
        raise InputError(
            "no --data given and no ../shared/realdata3d/ge2019_dev or ../shared/realdata/rhd"
        )
    if args.every < 1 or (args.limit is not None and args.limit < 1):
        raise InputError("--every and --limit must be at least 1")
    if args.refine_passes is not None and args.refine_passes < 0:
        raise InputError("--refine-passes must be at least 0")
    if args.tta_angle is not None and not 0.0 <= args.tta_angle <= MAX_TTA_ANGLE:
        raise InputError(f"--tta-angle must be in 0 .. {MAX_TTA_ANGLE:g} degrees")
    loaded = [load_real3d_set(s) for s in sets]  # every set checked before the slow part
    seg_cfg = SegmentationConfig()
    if args.refine_passes is not None:
        seg_cfg = replace(seg_cfg, refine_passes=args.refine_passes)
    if args.tta_flip is not None:
        seg_cfg = replace(seg_cfg, tta_flip=args.tta_flip)
    if args.tta_angle is not None:
        seg_cfg = replace(seg_cfg, tta_angle=args.tta_angle)
    cfg = Canonical3DConfig()
    if args.source:
        cfg = replace(cfg, source=args.source)
    if args.view:
        cfg = replace(cfg, view=args.view)
    if args.weights:
        cfg = replace(cfg, weights=str(args.weights))
    if args.image_depth_weight is not None:
        cfg = replace(cfg, image_depth_weight=args.image_depth_weight)  # outside 0..1: InputError
    fit_cfg = ManoFitConfig()
    if args.joint_offsets is not None:
        fit_cfg = replace(fit_cfg, joint_offsets=args.joint_offsets)  # a bad file: InputError
    runs = []
    with Real3DPipeline(cfg, fit_config=fit_cfg, seg_config=seg_cfg) as pipe:
        for s in loaded:

            def progress(i: int, n: int, name: str = s.name) -> None:
                if not args.json and sys.stderr.isatty():
                    print(f"\r{name}: {i + 1}/{n}", end="", file=sys.stderr, flush=True)

            runs.append(run_set(s, pipe, every=args.every, limit=args.limit, progress=progress))
    per_set = {r.name: summarise(r.records, cfg.source, r.dropped, r.images) for r in runs}
    if len(runs) == 1:
        res = dict(per_set[runs[0].name])
    else:
        from collections import Counter

        dropped = sum((r.dropped for r in runs), Counter())
        res = summarise(
            [x for r in runs for x in r.records], cfg.source, dropped, sum(r.images for r in runs)
        )
    res["sets"] = per_set
    res["config"] = {
        "source": cfg.source,
        "view": cfg.view,
        "weights": cfg.weights,
        "refine_passes": seg_cfg.refine_passes,
        "tta_flip": seg_cfg.tta_flip,
        "tta_angle": seg_cfg.tta_angle,
        "image_depth_weight": cfg.image_depth_weight,
        "joint_offsets": fit_cfg.joint_offsets,
        "every": args.every,
        "limit": args.limit,
    }
    res["notes"] = [n for r in runs for n in r.notes]
    if args.plots:
        res["plots"] = [
            str(
                plot_pck(
                    r.records,
                    cfg.source,
                    args.plots,
                    f"{r.name} (default source " f"{cfg.source})",
                )
            )
            for r in runs
        ]
    if args.records:
        _save_records(args.records, runs)
        res["records"] = str(args.records)
    if args.json:
        print(json.dumps(res))
        return 0
    print(
        f"real-image 3D evaluation; headline = manofit/{cfg.source} (stage-3 source "
        f"{cfg.source}); mm, root-relative = middle-MCP centred; AUC3D over 0-1 key bone; "
        f"cs@size = camera-space MPJPE with the best hand scale (oracle)"
    )
    for name, r in per_set.items():
        _print_set(name, r)
    for n in res["notes"][:10]:
        print(f"note: {n}")
    for p in res.get("plots", []):
        print(f"plot: {p}")
    return 0
