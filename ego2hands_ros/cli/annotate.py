# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands annotate DIR_OR_BAG``: the annotation tool as a local web page.

Opens a folder of images, a bag (``/camera/image_raw``), or an ``ego2hands convert`` output folder
(its fits and verdicts for the manual pass), serves the page on http://127.0.0.1:PORT/ and saves
one JSON file per image into ``--out``. Ctrl-C stops the server (saved files are complete: every
save is atomic). See docs/annotate.md.
"""

from __future__ import annotations

import argparse
import sys

HELP = (
    "the annotation tool: a local web page to place 2D joints, pose and fit both hands, and save"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "source",
        metavar="DIR_OR_BAG",
        help="folder of images, rosbag2 folder / .mcap, or an 'ego2hands convert' output folder",
    )
    parser.add_argument(
        "--port", type=int, default=8765, help="port (default 8765; 0 = any free port)"
    )
    parser.add_argument(
        "--host", default="127.0.0.1", help="address to listen on (default: this machine only)"
    )
    parser.add_argument(
        "--out",
        help="folder for the per-image JSON files (default: SOURCE/annotations, "
        "SOURCE/manual for a conversion, BAG_annotations beside a bag)",
    )
    parser.add_argument(
        "--hfov", type=float, default=60.0, help="horizontal FoV (deg) for images without K"
    )
    parser.add_argument(
        "--every", type=int, default=10, help="bags: every N-th frame (default 10)"
    )
    parser.add_argument(
        "--max-frames", type=int, default=500, help="bags: at most this many frames"
    )
    parser.add_argument("--mano", help="MANO_RIGHT.pkl (or folder); default: the open hand model")


def run(args: argparse.Namespace) -> int:
    from ..annotate.app import serve
    from ..annotate.session import open_session
    from ..core.errors import InputError

    if not 0 <= args.port <= 65535:
        raise InputError(f"--port must be in 0..65535, got {args.port}")
    session = open_session(
        args.source, args.out, args.hfov, args.every, args.max_frames, args.mano
    )

    def ready(url: str, _server) -> None:
        print(
            f"annotating {len(session.items)} images from {args.source}; "
            f"saving into {session.out_dir}",
            file=sys.stderr,
        )
        print(f"open {url} (Ctrl-C stops)", file=sys.stderr, flush=True)

    try:
        serve(session, args.host, args.port, ready)
    except KeyboardInterrupt:
        print("stopped", file=sys.stderr)
    return 0
