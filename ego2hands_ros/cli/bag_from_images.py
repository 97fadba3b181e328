# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands bag from-images DIR -o OUT``: pack a directory of images into a bag.

The arguments and the printed report are shared with ``bag from-video`` (:mod:`._pack_args`); the
packing is :func:`ego2hands_ros.bags.video.pack_images`.
"""

from __future__ import annotations

import argparse

from ._pack_args import add_pack_arguments, options_from_args, report

HELP = "pack a directory of images (sorted by name) into sensor_msgs/Image + CameraInfo"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("directory", help="directory of .png/.jpg/... images")
    add_pack_arguments(p)


def run(args: argparse.Namespace) -> int:
    from ..bags.video import pack_images

    report(
        pack_images(
            args.directory,
            args.output,
            options_from_args(args),
            overwrite=args.overwrite,
            progress=not args.quiet,
        )
    )
    return 0
