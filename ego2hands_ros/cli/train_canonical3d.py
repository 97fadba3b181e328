# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands train canonical3d``: the 3D canonical network on online MANO3DHands data (CPU)."""

from __future__ import annotations

import argparse
import shlex
from dataclasses import replace
import sys
import time
from pathlib import Path

HELP = "train the 3D canonical pose network on online-generated MANO3DHands poses (CPU, resumable)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..core.synth.train_canonical3d import TrainConfig

    d = TrainConfig()
    parser.add_argument(
        "--view", choices=("ego", "third"), default="ego", help="viewpoint of the pose sampler"
    )
    parser.add_argument(
        "--steps", type=int, default=d.steps, help=f"optimiser steps (default {d.steps})"
    )
    parser.add_argument("--batch-size", type=int, default=d.batch_size)
    parser.add_argument("--lr", type=float, default=d.lr)
    parser.add_argument("--seed", type=int, default=d.seed)
    parser.add_argument(
        "--widths",
        type=str,
        default=",".join(map(str, d.net.widths)),
        help="ResNet stage widths, e.g. 32,64,128,256 (the paper: 64,128,256,512)",
    )
    parser.add_argument("--fc-width", type=int, default=d.net.fc_width)
    parser.add_argument(
        "--workdir",
        type=Path,
        default=None,
        help="checkpoint folder (default runs/canonical3d_<view>)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="weights to write at the end (default ego2hands_ros/weights/canonical3d_<view>.pt)",
    )
    parser.add_argument(
        "--no-resume", action="store_true", help="start over even if a checkpoint exists"
    )
    parser.add_argument(
        "--init",
        type=Path,
        default=None,
        help="start from these weights (fine-tuning; same network shape)",
    )
    parser.add_argument(
        "--warmup", type=int, default=d.warmup, help=f"warm-up steps (default {d.warmup})"
    )
    parser.add_argument(
        "--noise-px",
        type=float,
        default=d.aug.noise_px,
        help=f"2D keypoint noise std, 56x56 map pixels (default {d.aug.noise_px})",
    )
    parser.add_argument(
        "--outlier-prob",
        type=float,
        default=d.aug.outlier_prob,
        help="per-joint chance of an extra large 2D error (default 0)",
    )
    parser.add_argument(
        "--outlier-px",
        type=float,
        default=d.aug.outlier_px,
        help="std of that extra error, map pixels (default 0)",
    )
    parser.add_argument("--threads", type=int, default=2, help="torch threads (default 2)")
    parser.add_argument(
        "--eval-n",
        type=int,
        default=5000,
        help="held-out poses scored at the end and stored in the weights' metadata (0: skip)",
    )


def run(args: argparse.Namespace) -> int:
    import torch

    from ..core.canonical3d.model import Canonical3DNetConfig
    from ..core.synth.train_canonical3d import TrainConfig, export_weights, train
    from ..core.canonical3d.weights import default_weights_path
    from ..core.errors import InputError

    try:
        widths = tuple(int(w) for w in args.widths.split(","))
    except ValueError as err:
        raise InputError(
            f"--widths must be 4 comma-separated integers, got {args.widths!r}"
        ) from err
    if len(widths) != 4 or min(widths) <= 0:
        raise InputError(f"--widths must be 4 positive integers, got {args.widths!r}")
    for name, v in (("--noise-px", args.noise_px), ("--outlier-px", args.outlier_px)):
        if not v >= 0:
            raise InputError(f"{name} must be >= 0, got {v}")
    if not 0 <= args.outlier_prob <= 1:
        raise InputError(f"--outlier-prob must be in [0, 1], got {args.outlier_prob}")
    if args.init is not None and not args.init.is_file():
        raise InputError(f"--init {args.init} does not exist")
    torch.set_num_threads(max(1, args.threads))
    net = Canonical3DNetConfig(widths=widths, fc_width=args.fc_width)
    aug = replace(
        TrainConfig().aug,
        noise_px=args.noise_px,
        outlier_prob=args.outlier_prob,
        outlier_px=args.outlier_px,
    )
    cfg = TrainConfig(
        view=args.view,
        steps=args.steps,
        batch_size=args.batch_size,
        lr=args.lr,
        seed=args.seed,
        warmup=args.warmup,
        net=net,
        aug=aug,
        init=str(args.init) if args.init else None,
    )
    workdir = args.workdir or Path("runs") / f"canonical3d_{args.view}"
    out = args.out or default_weights_path(args.view)
    command = "ego2hands " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    print(
        f"training canonical3d view={cfg.view} steps={cfg.steps} batch={cfg.batch_size} net={net} "
        f"threads={torch.get_num_threads()} workdir={workdir}",
        flush=True,
    )
    res = train(cfg, workdir, resume=not args.no_resume, log=lambda m: print(m, flush=True))
    extra = {
        "command": command,
        "threads": torch.get_num_threads(),
        "finished": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    if args.eval_n > 0:
        from ..core.canonical3d.backend import Canonical3DConfig, Canonical3DEstimator
        from ..core.synth.eval_canonical3d import make_test_set, predict_test_set, score
        from ..core.synth.heatmaps import HeatmapAugConfig

        est = Canonical3DEstimator(Canonical3DConfig(view=cfg.view), net=res.net)
        joints, left = make_test_set(cfg.view, args.eval_n)
        pred, gt = predict_test_set(est, joints, left, HeatmapAugConfig())
        extra["eval_own_view"] = score(pred, gt).to_dict()
        print(f"held-out {cfg.view} ({args.eval_n} poses): {extra['eval_own_view']}", flush=True)
    path = export_weights(res, cfg, out, extra)
    print(
        f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB) after {res.total_wall_s / 60:.1f} min "
        "of training; "
        f"final loss {res.losses[-1]:.4f}",
        flush=True,
    )
    return 0
