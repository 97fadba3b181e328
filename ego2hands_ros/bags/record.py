# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands bag record``: write subscribed topics' raw CDR messages to a rosbag2 MCAP directory.

Messages are written in the subscription callback, so everything received before SIGINT/SIGTERM is
in the bag; the signal only ends the spin loop, after which the file is finalised and moved into
place. The pending chunk is flushed to the file every ``flush_s`` (1 s), so a recorder killed with
SIGKILL leaves ``OUT.partial/`` holding everything up to the last flush (``ego2hands bag recover``
rebuilds it). A full disk stops the recording with a clear error and the bag written so far
finalised (see :class:`~ego2hands_ros.bags.writer.BagWriter`); any other failure also finalises
what was received.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from ..core.errors import BagError
from .rosutil import message_class, signal_safe_node
from .typestore import get_typestore
from .writer import BagWriter

IGNORED_TOPICS = ("/rosout", "/parameter_events")


@dataclass(frozen=True)
class RecordOptions:
    topics: tuple[str, ...] = ()
    all_topics: bool = False
    duration_s: float | None = None
    max_messages: int | None = None  # stop after this many messages in total
    qos_depth: int = 1000
    overwrite: bool = False
    node_name: str = "ego2hands_bag_recorder"
    ready_file: str | None = (
        None  # touched once the ready_topics (default: all requested) are subscribed and matched
    )
    ready_topics: tuple[str, ...] | None = None
    flush_s: float = 1.0  # write the pending chunk to the file at least this often
    reserve_bytes: int = 1 << 20  # kept free for finalising the bag when the disk fills


@dataclass
class RecordStats:
    path: Path
    counts: dict[str, int]
    wall_s: float


def record(
    out: str | Path, opts: RecordOptions, log: Callable[[str], object] = print
) -> RecordStats:
    if not opts.topics and not opts.all_topics:
        raise BagError("give the topics to record (or --all)")
    from rclpy.executors import SingleThreadedExecutor

    store = get_typestore()
    if opts.flush_s <= 0:
        raise BagError(f"flush interval must be positive, got {opts.flush_s}")
    writer = BagWriter(out, overwrite=opts.overwrite, reserve_bytes=opts.reserve_bytes)
    subs = {}
    total = {"n": 0, "failure": None}
    warned: set[str] = set()
    t_begin = time.monotonic()
    try:
        with signal_safe_node(opts.node_name) as (context, node, stop):
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(node)
            try:
                _record_loop(
                    opts, node, executor, writer, store, subs, total, warned, stop, t_begin, log
                )
            finally:
                for sub in subs.values():
                    node.destroy_subscription(sub)
                executor.shutdown()
    finally:
        _finish(writer, total["failure"], log)
    if total["failure"] is not None:
        raise total["failure"]
    return RecordStats(Path(out), dict(writer.counts), time.monotonic() - t_begin)


def _finish(writer: BagWriter, failure: BagError | None, log) -> None:
    """Finalise what was received, whatever stopped the recording.

    A writer that failed on a write either finalised itself (disk full) or leaves OUT.partial/ for
    ``bag recover``.
    """
    if writer.closed or failure is not None:
        return
    try:
        writer.close()
    except (OSError, BagError) as err:
        log(
            f"error: finalising {writer.path} failed ({err}); what reached the file is in "
            f"{writer.tmp}: `ego2hands bag recover {writer.tmp}` rebuilds it"
        )
        raise


def _record_loop(
    opts: RecordOptions,
    node,
    executor,
    writer: BagWriter,
    store,
    subs: dict,
    total: dict,
    warned: set,
    stop,
    t_begin: float,
    log,
) -> None:
    """Subscribe to the wanted topics as they appear and spin until stopped.

    Messages are written in the callbacks, so everything received is in the bag.
    """
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    def subscribe_new() -> None:
        for name, types in node.get_topic_names_and_types():
            if name in subs or name in IGNORED_TOPICS:
                continue
            if not opts.all_topics and name not in opts.topics:
                continue
            msgtype = types[0]
            if msgtype not in store.fielddefs:
                if name not in warned:
                    log(f"warning: {name}: unknown message type {msgtype}, not recorded")
                    warned.add(name)
                continue
            try:
                cls = message_class(msgtype)
            except BagError as err:
                if name not in warned:
                    log(f"warning: {name}: {err}")
                    warned.add(name)
                continue
            infos = node.get_publishers_info_by_topic(name)
            best_effort = any(
                i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for i in infos
            )
            qos = QoSProfile(
                depth=opts.qos_depth,
                history=HistoryPolicy.KEEP_LAST,
                reliability=(
                    ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE
                ),
            )
            writer.add_topic(name, msgtype)

            def callback(data: bytes, topic=name) -> None:
                if total["failure"] is not None:
                    return
                # Stamp with the receive time, as ros2 bag record does.
                try:
                    writer.write(topic, time.time_ns(), data)
                except BagError as err:  # disk full (bag finalised) or a failed write: stop
                    total["failure"] = err
                    stop.trigger()
                    return
                total["n"] += 1
                if opts.max_messages is not None and total["n"] >= opts.max_messages:
                    stop.trigger()

            subs[name] = node.create_subscription(cls, name, callback, qos, raw=True)
            log(f"recording {name} [{msgtype}]")
        wanted = set(opts.ready_topics if opts.ready_topics is not None else opts.topics)
        # ready = every wanted topic subscribed, and matched to its publishers where the graph
        # shows any (a subscription only created, discovery still going on, slower across hosts,
        # loses the first messages); a topic nobody publishes yet (the player's) needs no match
        if (
            opts.ready_file
            and wanted
            and wanted <= set(subs)
            and all(
                subs[t].get_publisher_count() > 0 or node.count_publishers(t) == 0 for t in wanted
            )
            and not Path(opts.ready_file).exists()
        ):
            Path(opts.ready_file).touch()

    next_scan = 0.0
    next_flush = time.monotonic() + opts.flush_s
    while not stop.is_set:
        now = time.monotonic()
        if now >= next_scan:
            subscribe_new()
            next_scan = now + 0.2
        if now >= next_flush:
            next_flush = now + opts.flush_s
            try:
                writer.flush()
            except BagError as err:
                total["failure"] = err
                break
        if opts.duration_s is not None and now - t_begin >= opts.duration_s:
            break
        executor.spin_once(timeout_sec=0.05)
    # Drain what has already arrived, then finalise.
    end = time.monotonic() + 0.3
    while time.monotonic() < end and total["failure"] is None:
        executor.spin_once(timeout_sec=0.02)
