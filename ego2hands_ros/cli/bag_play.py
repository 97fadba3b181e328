# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands bag play PATH``: the command line of :func:`ego2hands_ros.bags.play.play`."""

from __future__ import annotations

import argparse

HELP = "publish a bag at recorded timing (raw CDR, no per-message conversion)"


def _remap(text: str) -> tuple[str, str]:
    import argparse

    if ":=" not in text:
        raise argparse.ArgumentTypeError(f"remap must be FROM:=TO, got {text!r}")
    a, b = text.split(":=", 1)
    return a, b


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("path", help="rosbag2 MCAP directory or .mcap file")
    p.add_argument(
        "-r", "--rate", type=float, default=1.0, help="playback rate factor (default 1.0)"
    )
    p.add_argument("-l", "--loop", action="store_true", help="loop until interrupted")
    p.add_argument(
        "--start-offset", type=float, default=0.0, metavar="SEC", help="skip the first SEC seconds"
    )
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="play only these topics")
    p.add_argument(
        "--remap", nargs="+", type=_remap, default=[], metavar="FROM:=TO", help="rename topics"
    )
    p.add_argument("--clock", action="store_true", help="publish /clock with the bag's time")
    p.add_argument(
        "--wait-for-subscribers",
        type=float,
        default=0.0,
        metavar="SEC",
        help="before playing, wait up to SEC seconds until every topic has a subscriber",
    )
    p.add_argument(
        "--min-subscribers",
        nargs="+",
        type=_remap,
        default=[],
        metavar="TOPIC:=N",
        help="with --wait-for-subscribers: wait for N subscribers on TOPIC (default 1)",
    )
    p.add_argument(
        "--qos-depth", type=int, default=1000, help="publisher history depth (reliable QoS)"
    )


def run(args: argparse.Namespace) -> int:
    from ..bags.play import PlayOptions, play

    opts = PlayOptions(
        rate=args.rate,
        loop=args.loop,
        start_offset_s=args.start_offset,
        topics=tuple(args.topics) if args.topics else None,
        remaps=dict(args.remap),
        clock=args.clock,
        wait_for_subscribers_s=args.wait_for_subscribers,
        min_subscribers={t: int(n) for t, n in args.min_subscribers},
        qos_depth=args.qos_depth,
    )
    stats = play(args.path, opts)
    total = sum(stats.published.values())
    print(f"published {total} messages in {stats.wall_s:.2f} s ({stats.loops} loop(s))")
    for t, n in sorted(stats.published.items()):
        print(f"  {t}: {n}")
    return 0
