# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands train segmentation``: train the ego2hands (CSM) or icnet segmentation network.

The training data is in the Ego2Hands layout (``<name>.png`` RGBA + ``<name>_energy.png``).
"""

from __future__ import annotations

import argparse

HELP = (
    "train the two-hand segmentation + energy network (Ego2Hands layout, composited two-hand "
    "samples)"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--train-dir",
        required=True,
        help="Ego2Hands training folder (<name>.png RGBA + " "<name>_energy.png)",
    )
    parser.add_argument("--bg-dir", required=True, help="folder of background images")
    parser.add_argument("--out", required=True, help="checkpoint to write (.pth)")
    parser.add_argument("--arch", default="ego2hands", choices=("ego2hands", "icnet"))
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--batch-size", type=int, default=4)
    parser.add_argument("--lr", type=float, default=1e-4)
    parser.add_argument("--height", type=int, default=288)
    parser.add_argument("--width", type=int, default=512)
    parser.add_argument(
        "--no-edge", action="store_true", help="gray input only (no Canny edge channel)"
    )
    parser.add_argument("--threads", type=int, default=2)


def run(args: argparse.Namespace) -> int:
    from ..core.segmentation.train import SegTrainConfig, train_segmentation

    cfg = SegTrainConfig(
        arch=args.arch,
        height=args.height,
        width=args.width,
        edge=not args.no_edge,
        batch_size=args.batch_size,
        steps=args.steps,
        lr=args.lr,
        num_threads=args.threads,
    )
    losses = train_segmentation(args.train_dir, args.bg_dir, args.out, cfg)
    print(f"wrote {args.out} (loss {losses[0]:.4f} -> {losses[-1]:.4f})")
    return 0
