# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands bag play``: publish a bag's raw CDR messages at recorded timing (rclpy)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from ..core.errors import BagError
from .reader import BagReader
from .rosutil import message_class, signal_safe_node


@dataclass(frozen=True)
class PlayOptions:
    rate: float = 1.0
    loop: bool = False
    start_offset_s: float = 0.0
    topics: tuple[str, ...] | None = None
    remaps: dict[str, str] = field(default_factory=dict)
    clock: bool = False
    qos_depth: int = 1000
    wait_for_subscribers_s: float = (
        0.0  # wait (up to this long) until every topic has a subscriber
    )
    min_subscribers: dict[str, int] = field(
        default_factory=dict
    )  # topic -> subscribers to wait for
    delay_s: float = 0.3  # pause after creating publishers, so discovery can match them
    node_name: str = "ego2hands_bag_player"


@dataclass
class PlayStats:
    published: dict[str, int]
    wall_s: float
    loops: int


def play(
    path: str | Path,
    opts: PlayOptions = PlayOptions(),
    reader: BagReader | None = None,
    log: Callable[[str], object] = print,
) -> PlayStats:
    if opts.rate <= 0:
        raise BagError(f"--rate must be positive, got {opts.rate}")
    reader = reader or BagReader(path)
    topics = [t for t in reader.topics if opts.topics is None or t in opts.topics]
    if opts.topics:
        missing = sorted(set(opts.topics) - set(reader.topics))
        if missing:
            raise BagError(f"topics not in the bag: {', '.join(missing)}")
    if not topics:
        raise BagError(f"{path}: no topics to play")
    classes = {t: message_class(reader.topics[t].msgtype) for t in topics}

    import rclpy
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    with signal_safe_node(opts.node_name) as (_context, node, stop):
        qos = QoSProfile(
            depth=opts.qos_depth,
            history=HistoryPolicy.KEEP_LAST,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.VOLATILE,
        )
        pubs = {t: node.create_publisher(classes[t], opts.remaps.get(t, t), qos) for t in topics}
        clock_pub = None
        if opts.clock:
            from rosgraph_msgs.msg import Clock

            clock_pub = node.create_publisher(Clock, "/clock", 10)
        time.sleep(opts.delay_s)
        if opts.wait_for_subscribers_s > 0:
            deadline = time.monotonic() + opts.wait_for_subscribers_s
            while time.monotonic() < deadline and not stop.is_set:
                if all(
                    p.get_subscription_count() >= opts.min_subscribers.get(t, 1)
                    for t, p in pubs.items()
                ):
                    break
                time.sleep(0.05)
            else:
                waiting = [
                    t
                    for t, p in pubs.items()
                    if p.get_subscription_count() < opts.min_subscribers.get(t, 1)
                ]
                if waiting:
                    log(
                        f"warning: no subscriber after {opts.wait_for_subscribers_s:.1f} s on: "
                        f"{', '.join(waiting)}"
                    )
            time.sleep(opts.delay_s)
        counts = dict.fromkeys(topics, 0)
        start_ns = (reader.start_ns or 0) + int(opts.start_offset_s * 1e9)
        loops = 0
        t_begin = time.monotonic()
        while not stop.is_set:
            t0 = time.monotonic()
            for raw in reader.messages(topics, start_ns=start_ns):
                if stop.is_set:
                    break
                target = t0 + (raw.log_time_ns - start_ns) / 1e9 / opts.rate
                delay = target - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                if clock_pub is not None:
                    from rosgraph_msgs.msg import Clock
                    from builtin_interfaces.msg import Time

                    clock_pub.publish(
                        Clock(
                            clock=Time(
                                sec=raw.log_time_ns // 10**9, nanosec=raw.log_time_ns % 10**9
                            )
                        )
                    )
                # raw CDR bytes, converted only for a topic recorded with an older definition
                pubs[raw.topic].publish(reader.current_cdr(raw))
                counts[raw.topic] += 1
            loops += 1
            if not opts.loop:
                break
        # Give reliable transport a moment to deliver the tail before tearing down.
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline:
            if all(
                p.wait_for_all_acked(rclpy.duration.Duration(seconds=0.1)) for p in pubs.values()
            ):
                break
        return PlayStats(counts, time.monotonic() - t_begin, loops)
