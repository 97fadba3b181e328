# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands train pose2d``: train the hrnet 2D pose backend on COCO-style hand keypoint sets."""

from __future__ import annotations

import argparse

HELP = "train the HRNet 2D pose network (224 crops, 56x56 maps, optional other-hand mask channel)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--data", required=True, help="a set folder with a COCO-style *.json, or a folder of them"
    )
    parser.add_argument("--out", required=True, help="checkpoint to write (.pth)")
    parser.add_argument(
        "--variant", default="hrnet_w32", help="timm HRNet (hrnet_w32; hrnet_w18_small is faster)"
    )
    parser.add_argument(
        "--no-mask", action="store_true", help="3 input channels (no other-hand mask)"
    )
    parser.add_argument(
        "--maps", type=int, default=22, choices=(21, 22), help="22 = background map first"
    )
    parser.add_argument("--steps", type=int, default=40000)
    parser.add_argument("--batch-size", type=int, default=16)
    parser.add_argument("--lr", type=float, default=1e-4)
    parser.add_argument("--input-size", type=int, default=224)
    parser.add_argument("--threads", type=int, default=2)


def run(args: argparse.Namespace) -> int:
    from ..core.pose2d.train import Pose2DTrainConfig, train_pose2d

    cfg = Pose2DTrainConfig(
        variant=args.variant,
        use_other_mask=not args.no_mask,
        num_maps=args.maps,
        input_size=args.input_size,
        batch_size=args.batch_size,
        steps=args.steps,
        lr=args.lr,
        num_threads=args.threads,
    )
    losses = train_pose2d(args.data, args.out, cfg)
    print(f"wrote {args.out} (loss {losses[0]:.5f} -> {losses[-1]:.5f})")
    return 0
