# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Arguments shared between CLI commands.

``bag from-video`` / ``bag from-images`` (:func:`add_pack_arguments`) and ``convert`` /
``eval conversion`` (:func:`add_conversion_args`, :func:`conversion_config_from_args`).
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..bags.video import PackOptions, PackResult
    from ..evaluation.conversion import ConversionConfig


def add_pack_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("-o", "--output", required=True, help="output bag directory (must not exist)")
    p.add_argument("--overwrite", action="store_true", help="replace OUT if it exists")
    p.add_argument(
        "--fps", type=float, help="frame rate of the stamps (default: the video's own; images: 30)"
    )
    p.add_argument(
        "--start-time",
        type=float,
        metavar="SEC",
        help="stamp of the first frame, seconds since epoch (default now)",
    )
    p.add_argument("--size", metavar="WxH", help="resize frames to W x H pixels")
    p.add_argument("--max-frames", type=int, help="stop after N frames")
    p.add_argument(
        "--topic", default="/camera/image_raw", help="image topic (default /camera/image_raw)"
    )
    p.add_argument("--info-topic", default="/camera/camera_info", help="CameraInfo topic")
    p.add_argument("--frame-id", default="camera_optical_frame", help="header frame_id")
    p.add_argument(
        "--fx",
        type=float,
        help="focal length in pixels (of the output size); without it K is estimated",
    )
    p.add_argument("--fy", type=float, help="default: fx")
    p.add_argument("--cx", type=float, help="default: width / 2")
    p.add_argument("--cy", type=float, help="default: height / 2")
    p.add_argument(
        "--hfov",
        type=float,
        default=60.0,
        help="horizontal field of view in degrees for the estimate",
    )
    p.add_argument(
        "--compressed",
        nargs="?",
        const="jpeg",
        choices=("jpeg", "png"),
        help="write sensor_msgs/CompressedImage on TOPIC/compressed (image_transport convention; "
        "default format jpeg)",
    )
    p.add_argument(
        "--quality", type=int, default=90, help="JPEG quality 0-100 with --compressed (default 90)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def options_from_args(args: argparse.Namespace) -> PackOptions:
    from ..bags.video import PackOptions
    from ..core.errors import InputError

    w = h = None
    if args.size:
        try:
            w, h = (int(v) for v in args.size.lower().split("x"))
        except ValueError as err:
            raise InputError(f"--size must be WxH, e.g. 640x480, got {args.size!r}") from err
        if w <= 0 or h <= 0:
            raise InputError(f"--size must be positive, got {args.size!r}")
    return PackOptions(
        image_topic=args.topic,
        info_topic=args.info_topic,
        frame_id=args.frame_id,
        fps=args.fps,
        start_time_s=args.start_time,
        width=w,
        height=h,
        max_frames=args.max_frames,
        fx=args.fx,
        fy=args.fy,
        cx=args.cx,
        cy=args.cy,
        hfov_deg=args.hfov,
        compressed=args.compressed,
        quality=args.quality,
    )


def report(res: PackResult) -> None:
    k = res.intrinsics
    how = (
        f"estimated from a {k.width}x{k.height} image and the assumed horizontal FoV"
        if res.estimated_intrinsics
        else "as given"
    )
    print(f"wrote {res.path}: {res.frames} frames at {res.fps:.3f} fps")
    print(f"CameraInfo K: fx={k.fx:.2f} fy={k.fy:.2f} cx={k.cx:.2f} cy={k.cy:.2f} ({how})")
    for note in res.notes:
        print(f"warning: {note}", file=sys.stderr)


def add_conversion_args(p: argparse.ArgumentParser, defaults: ConversionConfig) -> None:
    """Add the options ``convert`` and ``eval conversion`` share, defaults from ``defaults``.

    The 3D canonical weights and solver, the shape stage, the 2D alignment of the canonical pose,
    MediaPipe's depth blend, the acceptance thresholds, ``--limit`` (apply it with
    :func:`first_n`), the chunk size and the Ray cluster address.
    """
    p.add_argument(
        "--view",
        choices=("ego", "third"),
        default=defaults.view,
        help="3D canonical (stage-3) weights (paper: third)",
    )
    p.add_argument("--solver", choices=("fast", "adam"), default=defaults.solver)
    p.add_argument(
        "--no-shape",
        action="store_true",
        help="keep the hand model's default shape (the paper's fit) instead of fitting each "
        "hand's bone proportions",
    )
    p.add_argument(
        "--dataset-prior",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="convert twice: the mean shape fitted to pass 1's accepted instances becomes the "
        f"shape prior of pass 2, which refits every instance (default: {defaults.dataset_prior}, "
        "off with --no-shape)",
    )
    p.add_argument(
        "--offset-rounds",
        type=int,
        default=defaults.dataset_offset_rounds,
        metavar="N",
        help="with the dataset prior: rounds of the dataset's joint-offset calibration (where "
        "its annotators put the wrist and each finger's base joint, from all hands' 2D "
        f"residuals; each round one more refit of every hand; default "
        f"{defaults.dataset_offset_rounds}, 0 = off; skipped with --mano)",
    )
    p.add_argument(
        "--no-align-2d",
        action="store_true",
        help="fit the 3D canonical pose as it is, instead of turning its bones to the 2D "
        "keypoints' in-image directions (keeping their elevation)",
    )
    p.add_argument(
        "--mediapipe-depth",
        type=float,
        default=defaults.mediapipe_depth,
        metavar="W",
        help="with --canonical mediapipe/fused: weight of MediaPipe's image-landmark depth in "
        f"the canonical pose's joint depths, the world landmarks' 1 - W (default "
        f"{defaults.mediapipe_depth}; 0 = the world landmarks alone)",
    )
    p.add_argument(
        "--max-residual-2d",
        type=float,
        default=defaults.max_residual_2d,
        help="accept: RMS 2D residual / key bone length (px/px) at most this",
    )
    p.add_argument(
        "--max-residual-3d",
        type=float,
        default=defaults.max_residual_3d,
        help="accept: RMS disagreement with the canonical input (key bones) at most this",
    )
    p.add_argument("--limit", type=int, help="only the first N instances (N >= 1)")
    p.add_argument("--chunk", type=int, default=defaults.chunk_size, help="instances per task")
    p.add_argument(
        "--address",
        help="Ray cluster to use ('auto' or ray://HOST:PORT); default: a local Ray instance",
    )


def dataset_prior_from_args(args: argparse.Namespace, defaults: ConversionConfig) -> bool:
    """Return whether the dataset prior runs: the default follows the shape stage it belongs to.

    The prior is a prior of the shape stage, so ``--no-shape`` turns it off too (it was silently
    ignored before); asking for both is an InputError rather than a run without the prior.
    """
    from ..core.errors import InputError

    if args.dataset_prior is None:
        return defaults.dataset_prior and not args.no_shape
    if args.dataset_prior and args.no_shape:
        raise InputError("--dataset-prior needs the shape stage: drop --no-shape or the prior")
    return bool(args.dataset_prior)


def conversion_config_from_args(args: argparse.Namespace, **own: object) -> ConversionConfig:
    """Build the ConversionConfig of the options :func:`add_conversion_args` added.

    ``own`` holds the fields only one command sets (``canonical``, ``weights``, ...), so a new
    shared option is read in one place for both commands.
    """
    from ..evaluation.conversion import ConversionConfig

    return ConversionConfig(
        view=args.view,
        solver=args.solver,
        shape=not args.no_shape,
        dataset_prior=dataset_prior_from_args(args, ConversionConfig()),
        align_2d=not args.no_align_2d,
        mediapipe_depth=args.mediapipe_depth,
        dataset_offset_rounds=args.offset_rounds,
        max_residual_2d=args.max_residual_2d,
        max_residual_3d=args.max_residual_3d,
        chunk_size=args.chunk,
        **own,
    )


def first_n(items: list, limit: int | None) -> list:
    """Return the first ``limit`` items (all for None); a ``--limit`` below 1 is an InputError."""
    from ..core.errors import InputError

    if limit is None:
        return items
    if limit < 1:
        raise InputError(f"--limit must be >= 1, got {limit}")
    return items[:limit]
