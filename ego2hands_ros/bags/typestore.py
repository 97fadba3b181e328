# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""A rosbags typestore with ROS 2 Jazzy's types plus ego2hands_msgs, read from the .msg files."""

from __future__ import annotations

import functools
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from ..core.errors import BagError

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

_REPO_MSGS = Path(__file__).resolve().parents[2] / "msg_defs" / "msg"


def msg_dirs() -> list[Path]:
    """Directories that may hold ego2hands_msgs/*.msg: the source tree, then installed share/."""
    dirs = [_REPO_MSGS]
    prefixes = [sys.prefix, *os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)]
    dirs += [Path(p) / "share" / "ego2hands_msgs" / "msg" for p in prefixes if p]
    return [d for d in dirs if d.is_dir()]


@functools.lru_cache(maxsize=1)
def get_typestore() -> Typestore:
    """Return the Jazzy typestore with every ego2hands_msgs type registered (cached)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore as _get

    store = _get(Stores.ROS2_JAZZY)
    dirs = msg_dirs()
    if not dirs:
        raise BagError("ego2hands_msgs .msg files not found: reinstall with `make setup`")
    types: dict = {}
    for path in sorted(dirs[0].glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"ego2hands_msgs/msg/{path.stem}"))
    store.register(types)
    return store


def known_type(msgtype: str) -> bool:
    return msgtype in get_typestore().fielddefs
