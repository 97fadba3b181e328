"""Small rclpy helpers shared by play, record and the nodes (imports rclpy: not for the core)."""

from __future__ import annotations

import importlib

from ..core.errors import BagError


def message_class(msgtype: str):
    """The rclpy message class of ``pkg/msg/Name`` (or ``pkg/Name``); BagError when not importable."""
    parts = msgtype.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise BagError(f"malformed message type {msgtype!r} (expected pkg/msg/Name)")
    pkg, kind, name = parts
    try:
        return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    except (ImportError, AttributeError) as err:
        raise BagError(f"unknown message type {msgtype!r}: no Python module {pkg}.{kind}.{name} "
                       "is installed in this environment") from err
