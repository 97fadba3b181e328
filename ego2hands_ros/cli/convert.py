# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands convert COCO_JSON -o OUT``: the paper's 2D->3D conversion of 2D hand keypoints.

Each instance: 3D canonical pose (MediaPipe's world landmarks by default, or the paper's
third-person network, ``--canonical``) turned to the 2D keypoints' bone directions, the four-stage
unsupervised ManoFit, then accepted or rejected by the residual thresholds; records stream into
``OUT/instances.jsonl`` (a rerun skips finished instances), then ``OUT/verdicts.json``, the review
sheets ``OUT/review/*.png`` and the summary ``OUT/conversion.json``. Runs on every local core
through Ray, or on a Ray cluster with ``--address``. See docs/conversion.md.
"""

from __future__ import annotations

import argparse
import sys

from ._pack_args import add_conversion_args, conversion_config_from_args, first_n

HELP = "2D->3D conversion of a COCO keypoint file (stage 3, ManoFit, acceptance, review sheet)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..evaluation.conversion import CANONICAL_SOURCES, ConversionConfig

    d = ConversionConfig()
    parser.add_argument(
        "input",
        metavar="COCO_JSON",
        help="COCO-style file (21-point 'keypoints' or WholeBody hands)",
    )
    parser.add_argument(
        "-o", "--out", required=True, metavar="OUT", help="output folder (resumable)"
    )
    parser.add_argument("--images", help="image folder (default: the JSON file's folder)")
    parser.add_argument(
        "--canonical",
        choices=CANONICAL_SOURCES,
        default=d.canonical,
        help="3D canonical input (default mediapipe: MediaPipe's world landmarks of the image, "
        "as stage 3's default; network: the paper's stage-3 network on the 2D keypoints)",
    )
    parser.add_argument(
        "--canonical-file", help="--canonical given: JSON {annotation key: 21 x 3}"
    )
    parser.add_argument("--weights", help="stage-3 checkpoint instead of the committed weights")
    add_conversion_args(parser, d)
    parser.add_argument("--mano", help="MANO_RIGHT.pkl (or folder); default: the open hand model")
    parser.add_argument(
        "--side",
        choices=("left", "right"),
        default="right",
        help="side of plain 'keypoints' annotations without hand_type (default right)",
    )
    parser.add_argument("--focal", type=float, help="focal length in px for images without K")
    parser.add_argument(
        "--hfov", type=float, default=60.0, help="horizontal FoV (deg) for images without K"
    )
    parser.add_argument(
        "--min-joints", type=int, default=d.min_joints, help="fewer labelled joints: rejected"
    )
    parser.add_argument(
        "--max-residual-2d-px",
        type=float,
        default=d.max_residual_2d_px,
        help="accept: RMS 2D residual at most this many image px (default: no limit)",
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        help="parallel workers (default: every local core, or the cluster's CPUs); 0 = in process",
    )
    parser.add_argument("--no-review", action="store_true", help="skip the review sheet PNGs")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from ..distributed import EngineConfig
    from ..evaluation.conversion import convert, load_coco

    cfg = conversion_config_from_args(
        args,
        canonical=args.canonical,
        weights=args.weights,
        min_joints=args.min_joints,
        max_residual_2d_px=args.max_residual_2d_px,
    )
    loaded = load_coco(
        args.input,
        args.images,
        args.focal,
        args.hfov,
        args.side,
        args.canonical_file,
        cfg.min_joints,
    )
    loaded.instances = first_n(loaded.instances, args.limit)
    s = convert(
        loaded,
        args.out,
        cfg,
        EngineConfig(workers=args.workers, address=args.address),
        args.mano,
        progress=not args.no_progress,
        review=not args.no_review,
    )
    frac = s["accepted_fraction"]
    rate = s["instances_per_s"]
    print(
        f"{s['instances']} instances: {s['accepted']} accepted "
        f"({'-' if frac is None else f'{frac:.1%}'}), "
        f"{s['instances'] - s['accepted']} rejected {s['rejection_reasons'] or ''}; converted now "
        f"{s['converted_now']}{'' if rate is None else f' at {rate:.1f}/s'} -> {args.out}",
        file=sys.stderr,
    )
    return 0
