# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands bag recover PATH``: the command line of :mod:`ego2hands_ros.bags.recover`."""

from __future__ import annotations

import argparse

HELP = "rebuild a bag from an killed recording (OUT.partial/) or a damaged one; says what is lost"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("path", help="OUT.partial directory (or OUT), a damaged bag or a .mcap file")
    p.add_argument(
        "-o", "--output", help="recovered bag (default: OUT for OUT.partial, else PATH_recovered)"
    )
    p.add_argument("--overwrite", action="store_true", help="replace the output if it exists")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    import json

    from ..bags.recover import recover

    rep = recover(args.path, args.output, overwrite=args.overwrite)
    if args.json:
        print(
            json.dumps(
                {
                    "output": str(rep.output),
                    "messages": rep.messages,
                    "counts": rep.counts,
                    "file_bytes": rep.file_bytes,
                    "lost_bytes": rep.lost_bytes,
                    "damaged_chunks": rep.damaged_chunks,
                    "first_ns": rep.first_ns,
                    "last_ns": rep.last_ns,
                    "tail_error": rep.tail_error,
                    "skipped_topics": rep.skipped_topics,
                }
            )
        )
        return 0
    print("\n".join(rep.lines()))
    return 0
