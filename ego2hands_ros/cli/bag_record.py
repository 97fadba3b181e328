# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands bag record -o OUT TOPIC...``: the command line of the bag recorder.

The recording itself is :func:`ego2hands_ros.bags.record.record`.
"""

from __future__ import annotations

import argparse

HELP = "record topics to a rosbag2 MCAP directory; Ctrl-C (SIGINT) or SIGTERM finalises it"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("-o", "--output", required=True, help="output bag directory (must not exist)")
    p.add_argument("topics", nargs="*", help="topics to record")
    p.add_argument(
        "-a",
        "--all",
        action="store_true",
        help="record every topic (except /rosout, /parameter_events)",
    )
    p.add_argument("--duration", type=float, metavar="SEC", help="stop after SEC seconds")
    p.add_argument("--max-messages", type=int, metavar="N", help="stop after N messages")
    p.add_argument("--overwrite", action="store_true", help="replace OUT if it exists")
    p.add_argument(
        "--flush-interval",
        type=float,
        default=1.0,
        metavar="SEC",
        help="write buffered messages to the file at least every SEC seconds (a killed "
        "recorder loses at most that much; default 1)",
    )
    p.add_argument("--ready-file", help=argparse_suppress())
    p.add_argument("--ready-topics", nargs="+", help=argparse_suppress())


def argparse_suppress() -> str:
    import argparse

    return argparse.SUPPRESS


def run(args: argparse.Namespace) -> int:
    import sys

    from ..bags.record import RecordOptions, record

    opts = RecordOptions(
        topics=tuple(args.topics),
        all_topics=args.all,
        duration_s=args.duration,
        max_messages=args.max_messages,
        overwrite=args.overwrite,
        ready_file=args.ready_file,
        flush_s=args.flush_interval,
        ready_topics=tuple(args.ready_topics) if args.ready_topics else None,
    )
    stats = record(args.output, opts, log=lambda m: print(m, file=sys.stderr, flush=True))
    total = sum(stats.counts.values())
    print(f"wrote {stats.path}: {total} messages in {stats.wall_s:.2f} s")
    for t, n in sorted(stats.counts.items()):
        print(f"  {t}: {n}")
    return 0
