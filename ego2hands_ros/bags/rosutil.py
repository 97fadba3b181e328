# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Small rclpy helpers shared by play, record and the nodes (imports rclpy: not for the core)."""

from __future__ import annotations

import contextlib
import importlib
import signal
from typing import Iterator

from ..core.errors import BagError


def message_class(msgtype: str) -> type:
    """Import the rclpy message class ``pkg/msg/Name`` (or ``pkg/Name``); BagError if missing."""
    parts = msgtype.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise BagError(f"malformed message type {msgtype!r} (expected pkg/msg/Name)")
    pkg, kind, name = parts
    try:
        return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    except (ImportError, AttributeError) as err:
        raise BagError(
            f"unknown message type {msgtype!r}: no Python module {pkg}.{kind}.{name} "
            "is installed in this environment"
        ) from err


class StopFlag:
    """Set by SIGINT/SIGTERM inside :func:`signal_safe_node`; loops poll ``stop.is_set``."""

    def __init__(self) -> None:
        self.is_set = False

    def trigger(self, *_args: object) -> None:
        """Set the flag (a signal handler: the signal number and frame are ignored)."""
        self.is_set = True


@contextlib.contextmanager
def signal_safe_node(name: str) -> Iterator[tuple[object, object, StopFlag]]:
    """(context, node, stop) on a private rclpy context whose SIGINT/SIGTERM only set ``stop``.

    rclpy's own handler would shut the context down mid-write; tools that must finish cleanly
    (record finalises its bag, play lets the tail be delivered) take the signals themselves.
    Everything is torn down and the previous handlers restored on exit.
    """
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    stop = StopFlag()
    old = {s: signal.signal(s, stop.trigger) for s in (signal.SIGINT, signal.SIGTERM)}
    context = rclpy.Context()
    node = None
    try:
        rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node(name, context=context)
        yield context, node, stop
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
        for s, h in old.items():
            signal.signal(s, h)
