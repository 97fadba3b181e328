# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands bag info PATH``: topics, types, message counts and duration of a bag."""

from __future__ import annotations

import argparse
import json

HELP = "topics, types, message counts and duration of a bag (rosbag2 MCAP directory or bare .mcap)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("path", help="rosbag2 directory (with metadata.yaml) or .mcap file")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    from ..bags.reader import BagReader

    r = BagReader(args.path)
    if args.json:
        print(
            json.dumps(
                {
                    "path": str(r.path),
                    "files": [str(f) for f in r.files],
                    "messages": r.message_count,
                    "duration_s": r.duration_s,
                    "start_ns": r.start_ns,
                    "end_ns": r.end_ns,
                    "topics": [
                        {"topic": t.topic, "type": t.msgtype, "count": t.count}
                        for t in r.topics.values()
                    ],
                }
            )
        )
        return 0
    size = sum(f.stat().st_size for f in r.files)
    print(f"bag:       {r.path}")
    print(f"files:     {', '.join(f.name for f in r.files)} ({size / 1e6:.2f} MB)")
    print(f"messages:  {r.message_count}")
    print(f"duration:  {r.duration_s:.3f} s")
    if r.start_ns is not None:
        print(f"start/end: {r.start_ns / 1e9:.3f} / {r.end_ns / 1e9:.3f} s")
    print("topics:")
    width = max((len(t) for t in r.topics), default=10)
    for t in sorted(r.topics.values(), key=lambda t: t.topic):
        print(f"  {t.topic:<{width}}  {t.count:>7}  {t.msgtype}")
    return 0
