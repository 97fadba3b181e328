# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands eval canonical3d``: 3D PCK AUC on seeded MANO3DHands test sets, speed, RHD.

With ``--cross`` also the cross-view table (committed ego / third weights x ego / third test sets).
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

HELP = (
    "evaluate the 3D canonical network: AUC of 3D PCK (key-bone units and mm), ms per hand, "
    "cross-view, RHD"
)


def _default_rhd() -> Path:
    shared = Path(
        os.environ.get("EGO2HANDS_SHARED", Path(__file__).resolve().parents[3] / "shared")
    )
    return shared / "realdata" / "rhd"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--view", choices=("ego", "third"), default="ego", help="test-set viewpoint"
    )
    parser.add_argument(
        "--weights",
        type=Path,
        default=None,
        help="weights (default: the committed ones of --view)",
    )
    parser.add_argument(
        "--n", type=int, default=50000, help="test poses (default 50,000 as in the paper)"
    )
    parser.add_argument(
        "--cross",
        action="store_true",
        help="also the cross-view table: committed ego / third weights x ego / third test sets",
    )
    parser.add_argument(
        "--rhd",
        type=Path,
        default=None,
        help="RHD sample folder (default ../shared/realdata/rhd when it exists)",
    )
    parser.add_argument("--threads", type=int, default=2, help="torch threads (default 2)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    import torch

    from ..core.canonical3d.backend import Canonical3DConfig, Canonical3DEstimator
    from ..core.synth.eval_canonical3d import (
        AUC_RANGE,
        AUC_RANGE_MM,
        CLEAN,
        benchmark_ms_per_hand,
        cross_view_table,
        evaluate_rhd,
        make_test_set,
        predict_test_set,
        score,
    )
    from ..core.errors import InputError
    from ..core.synth.heatmaps import HeatmapAugConfig

    if args.n <= 0:
        raise InputError(f"--n must be positive, got {args.n}")
    torch.set_num_threads(max(1, args.threads))
    say = (lambda m: None) if args.json else (lambda m: print(m, flush=True))
    est = Canonical3DEstimator(
        Canonical3DConfig(weights=str(args.weights) if args.weights else None, view=args.view)
    )
    joints, left = make_test_set(args.view, args.n)
    pred, gt = predict_test_set(est, joints, left, HeatmapAugConfig())
    res = score(pred, gt).to_dict()
    pred_c, gt_c = predict_test_set(est, joints, left, CLEAN)
    out = {
        "view": args.view,
        "weights": str(est.weights_path),
        **res,
        "clean": score(pred_c, gt_c).to_dict(),
        "auc_range_keybone": list(AUC_RANGE),
        "auc_range_mm": list(AUC_RANGE_MM),
        "ms_per_hand": round(benchmark_ms_per_hand(est, batch=1), 3),
        "ms_per_hand_batch2": round(benchmark_ms_per_hand(est, batch=2), 3),
        "threads": torch.get_num_threads(),
    }
    say(
        f"{args.view} test set ({args.n} poses, augmented inputs): AUC {res['auc']:.3f} (0..1 key "
        "bone), "
        f"{res['auc_mm']:.3f} (0..50 mm), EPE {res['epe_mm']:.1f} mm; clean inputs: AUC "
        f"{out['clean']['auc']:.3f}"
    )
    say(
        f"inference: {out['ms_per_hand']:.2f} ms per hand (batch 1), "
        f"{out['ms_per_hand_batch2']:.2f} (batch 2), "
        f"{out['threads']} threads"
    )
    rhd = args.rhd or _default_rhd()
    if rhd.is_dir():
        out["rhd"] = evaluate_rhd(est, rhd)
        say(
            f"RHD ({rhd}, {out['rhd']['n']} hands): AUC {out['rhd']['auc']:.3f}, EPE "
            f"{out['rhd']['epe_mm']:.1f} mm"
        )
    elif args.rhd:
        raise InputError(f"RHD folder {rhd} not found")
    if args.cross:
        ests = {v: Canonical3DEstimator(Canonical3DConfig(view=v)) for v in ("ego", "third")}
        out["cross_view"] = cross_view_table(ests, args.n, progress=say)
        say("AUC (0..1 key bone)   test ego   test third")
        for tv, row in out["cross_view"].items():
            say(f"train {tv:<5}           {row['ego']['auc']:.3f}      {row['third']['auc']:.3f}")
    if args.json:
        print(json.dumps(out))
    return 0
