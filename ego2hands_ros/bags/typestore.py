# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""A rosbags typestore with ROS 2 Jazzy's types plus ego2hands_msgs, read from the .msg files.

Bags recorded before a message gained a field carry their own (older) definition in the MCAP
schema: :func:`store_for_schema` decodes them with it and :func:`upgrade` turns what it decoded
into today's type, the new fields at their defaults (an empty array for an optional sequence).
"""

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


def _project_types() -> dict:
    """Today's ego2hands_msgs definitions, parsed from the first of :func:`msg_dirs`."""
    from rosbags.typesys import get_types_from_msg

    dirs = msg_dirs()
    if not dirs:
        raise BagError("ego2hands_msgs .msg files not found: reinstall with `make setup`")
    types: dict = {}
    for path in sorted(dirs[0].glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"ego2hands_msgs/msg/{path.stem}"))
    return types


@functools.lru_cache(maxsize=1)
def get_typestore() -> Typestore:
    """Return the Jazzy typestore with every ego2hands_msgs type registered (cached)."""
    from rosbags.typesys import Stores, get_typestore as _get

    store = _get(Stores.ROS2_JAZZY)
    store.register(_project_types())
    return store


@functools.lru_cache(maxsize=32)
def store_for_schema(msgtype: str, msgdef: str) -> Typestore:
    """Return the typestore that decodes ``msgtype`` as a bag's schema text ``msgdef`` defines it.

    That is :func:`get_typestore` itself when the definitions agree (or the bag has none), else a
    fresh Jazzy store with the bag's definitions registered. BagError when the schema text does
    not parse.
    """
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore as _get

    store = get_typestore()
    if not msgdef.strip() or msgtype not in store.fielddefs:
        return store  # no definition to compare, or a type the project does not know
    try:
        types = get_types_from_msg(msgdef, msgtype)
    except Exception as err:  # noqa: BLE001 - rosbags raises its own parse errors
        raise BagError(f"the bag's definition of {msgtype} does not parse: {err}") from err
    if all(store.fielddefs.get(name, defs) == defs for name, defs in types.items()):
        return store
    old = _get(Stores.ROS2_JAZZY)
    old.register({**_project_types(), **types})  # the bag's definitions win
    return old


def upgrade(msg: object, msgtype: str, store: Typestore) -> object:
    """Return ``msg`` (decoded with another definition of ``msgtype``) as today's ``msgtype``.

    Fields both definitions have are taken over (nested messages upgraded the same way); fields
    only today's has get their defaults: 0, '', False, empty sequences, zeroed fixed arrays.
    ``store`` is today's (:func:`get_typestore`).
    """
    _, fields = store.fielddefs[msgtype]
    values = {}
    for name, desc in fields:
        values[name] = (
            _convert(getattr(msg, name), desc, store)
            if hasattr(msg, name)
            else _default(desc, store)
        )
    return store.types[msgtype](**values)


def _convert(value: object, desc: tuple, store: Typestore) -> object:
    from rosbags.interfaces import Nodetype

    kind, args = desc
    if kind == Nodetype.NAME:
        return upgrade(value, args, store)
    if kind in (Nodetype.ARRAY, Nodetype.SEQUENCE) and args[0][0] == Nodetype.NAME:
        return [upgrade(v, args[0][1], store) for v in value]  # type: ignore[attr-defined]
    return value


_NUMPY_TYPES = {
    "bool": "bool",
    "byte": "uint8",
    "char": "uint8",
    "int8": "int8",
    "uint8": "uint8",
    "int16": "int16",
    "uint16": "uint16",
    "int32": "int32",
    "uint32": "uint32",
    "int64": "int64",
    "uint64": "uint64",
    "float32": "float32",
    "float64": "float64",
}


def _default(desc: tuple, store: Typestore) -> object:
    import numpy as np
    from rosbags.interfaces import Nodetype

    kind, args = desc
    if kind == Nodetype.NAME:
        _, fields = store.fielddefs[args]
        return store.types[args](**{n: _default(d, store) for n, d in fields})
    if kind == Nodetype.BASE:
        base = args[0]
        return "" if base == "string" else False if base == "bool" else 0
    sub, size = args
    if sub[0] == Nodetype.BASE and sub[1][0] in _NUMPY_TYPES:
        n = size if kind == Nodetype.ARRAY else 0
        return np.zeros(n, _NUMPY_TYPES[sub[1][0]])
    if kind == Nodetype.ARRAY:
        return [_default(sub, store) for _ in range(size)]
    return []


def known_type(msgtype: str) -> bool:
    return msgtype in get_typestore().fielddefs
