# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands bag from-video VIDEO -o OUT``: pack a video's frames into a bag.

The arguments and the printed report are shared with ``bag from-images`` (:mod:`._pack_args`);
the packing is :func:`ego2hands_ros.bags.video.pack_video`.
"""

from __future__ import annotations

import argparse

from ._pack_args import add_pack_arguments, options_from_args, report

HELP = (
    "pack a video's frames into sensor_msgs/Image + CameraInfo, stamped at the video's frame rate"
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("video", help="video file readable by OpenCV (mp4, avi, mkv, ...)")
    add_pack_arguments(p)


def run(args: argparse.Namespace) -> int:
    from ..bags.video import pack_video

    report(
        pack_video(
            args.video,
            args.output,
            options_from_args(args),
            overwrite=args.overwrite,
            progress=not args.quiet,
        )
    )
    return 0
