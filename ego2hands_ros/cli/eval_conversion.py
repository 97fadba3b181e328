# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands eval conversion``: the 2D->3D conversion scored against ground-truth 3D.

Reads a folder with ``annotations.json`` (``hands[]`` with ``K`` and ``joints_3d_m``, e.g.
../shared/realdata3d/ge2019_dev, read in place), converts each hand from its projected
ground-truth 2D (``K @ joints_3d_m``) exactly as ``ego2hands convert`` does, and reports the EPE
under the paper's FreiHAND protocol (key bone scaled, root aligned) and in camera space, the
acceptance rate, and the throughput with each requested worker count (Ray; the same engine as
``convert``).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile

import numpy as np

from ._pack_args import add_conversion_args, conversion_config_from_args, first_n

HELP = "2D->3D conversion vs ground-truth 3D: EPE (paper protocol, camera), acceptance, throughput"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..evaluation.conversion import ConversionConfig

    d = ConversionConfig()
    parser.add_argument(
        "--data", required=True, help="folder with annotations.json (hands[] with K, joints_3d_m)"
    )
    parser.add_argument(
        "--workers",
        type=int,
        nargs="+",
        default=[1, 2],
        help="worker counts to time (default 1 2); the first run's fits are scored",
    )
    parser.add_argument(
        "--canonical",
        choices=("network", "mediapipe", "fused", "none", "truth"),
        default=d.canonical,
        help="3D canonical input (default mediapipe, as `convert`; network: the paper's stage-3 "
        "network; 'truth' = the ground truth's own canonical pose, an upper bound that isolates "
        "the hand model's fit)",
    )
    add_conversion_args(parser, d)
    parser.add_argument("--out", help="keep the conversion output (records, review sheets) here")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--no-progress", action="store_true")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..core.errors import InputError
    from ..distributed import EngineConfig
    from ..evaluation.conversion import (
        convert,
        ground_truth_errors,
        load_ground_truth_3d,
        read_records,
    )

    if any(w < 0 for w in args.workers):
        raise InputError("--workers must be >= 0")
    cfg = conversion_config_from_args(
        args, canonical="given" if args.canonical == "truth" else args.canonical
    )
    loaded = load_ground_truth_3d(args.data)
    loaded.instances = first_n(loaded.instances, args.limit)
    if not loaded.instances:
        raise InputError(f"{args.data}: no usable hands")
    if args.canonical == "truth":
        for inst in loaded.instances:
            c = inst.joints_gt - inst.joints_gt[9]
            inst.canonical = c / np.linalg.norm(c[0])
    runs = []
    scored = pass1 = None
    with tempfile.TemporaryDirectory(prefix="e2h-conv-") as tmp:
        for n, w in enumerate(args.workers):
            out = Path(args.out) / f"workers{w}" if args.out else Path(tmp) / f"w{w}"
            olds = [out / "instances.jsonl", out / "pass1" / "instances.jsonl"]
            olds += sorted(out.glob("offset_rounds/round*/instances.jsonl"))
            for old in olds:
                if args.out and old.exists():
                    old.unlink()  # a timing run converts everything again
            s = convert(
                loaded,
                out,
                cfg,
                EngineConfig(workers=w, address=args.address),
                progress=not args.no_progress,
                review=(n == 0),
            )
            runs.append(
                {
                    "workers": w,
                    "instances": s["converted_now"],
                    "elapsed_s": s["elapsed_s"],
                    "instances_per_s": s["instances_per_s"],
                    "steady_instances_per_s": s["steady_instances_per_s"],
                    "instances_per_cpu_s": s["instances_per_cpu_s"],
                }
            )
            if scored is None:
                recs = list(read_records(out).values())
                scored = (s, ground_truth_errors(recs, loaded.instances))
                if "dataset_prior" in s:
                    recs1 = list(read_records(out / "pass1").values())
                    pass1 = ground_truth_errors(recs1, loaded.instances)["accepted"]
    summary, errs = scored
    acc = errs["accepted"]
    result = {
        "data": str(args.data),
        "hands": len(loaded.instances) + len(loaded.rejected),
        "epe_cm": acc["epe_cm"],
        "epe_median_cm": acc["epe_median_cm"],
        "camera_epe_cm": acc["camera_epe_cm"],
        "camera_epe_median_cm": acc["camera_epe_median_cm"],
        "accepted_fraction": summary["accepted_fraction"],
        "accepted": summary["accepted"],
        "all_fitted": errs["fitted"],
        "instances_per_s": runs[0]["instances_per_s"],
        "throughput": runs,
        "median_residual_2d_px": summary["median_residual_2d_px"],
        "median_residual_3d": summary["median_residual_3d"],
        "rejection_reasons": summary["rejection_reasons"],
        "config": summary["config"],
    }
    if pass1 is not None:
        result["dataset_prior"] = summary["dataset_prior"]
        result["pass1"] = pass1  # pass 1: no dataset prior, a weak shape prior
    if len(runs) > 1 and runs[0]["steady_instances_per_s"] and runs[-1]["steady_instances_per_s"]:
        result["scaling"] = runs[-1]["steady_instances_per_s"] / runs[0]["steady_instances_per_s"]
    if args.json:
        json.dump(result, sys.stdout, indent=1)
        print()
        return 0

    def f(v, fmt="{:.2f}"):
        return "-" if v is None else fmt.format(v)

    print(
        f"{result['hands']} hands from {args.data} (2D = projected ground truth, 3D canonical: "
        f"{args.canonical}{' ' + cfg.view if cfg.canonical == 'network' else ''}"
        f"{', aligned to the 2D' if cfg.align_2d and args.canonical != 'none' else ''}, "
        f"solver {cfg.solver}, shape {'fitted' if cfg.shape else 'default'}"
        f"{' with the dataset prior' if pass1 is not None else ''})"
    )
    if pass1 is not None:
        print(
            f"pass 1 (no dataset prior, weak shape prior): EPE paper protocol "
            f"{f(pass1['epe_cm'])} cm, camera space {f(pass1['camera_epe_cm'])} cm"
        )
    print(
        f"accepted {summary['accepted']}/{summary['instances']} "
        f"({f(summary['accepted_fraction'], '{:.1%}')}); "
        f"reasons: {summary['rejection_reasons'] or '-'}"
    )
    print(
        f"EPE, paper protocol (key bone scaled, root aligned): accepted {f(acc['epe_cm'])} cm "
        f"(median {f(acc['epe_median_cm'])}), all fitted {f(errs['fitted']['epe_cm'])} cm"
    )
    print(
        f"EPE, camera space: accepted {f(acc['camera_epe_cm'])} cm "
        f"(median {f(acc['camera_epe_median_cm'])}), "
        f"all fitted {f(errs['fitted']['camera_epe_cm'])} cm"
    )
    for r in runs:
        print(
            f"workers {r['workers']}: {r['instances']} hands in {r['elapsed_s']:.1f} s = "
            f"{f(r['instances_per_s'], '{:.1f}')} hands/s "
            f"(steady {f(r['steady_instances_per_s'], '{:.1f}')}; "
            f"{f(r['instances_per_cpu_s'], '{:.1f}')} per worker CPU-second)"
        )
    if "scaling" in result:
        print(
            f"throughput scaling {args.workers[0]} -> {args.workers[-1]} workers: "
            f"{result['scaling']:.2f}x"
        )
    return 0
