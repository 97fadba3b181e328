"""Declaring ROS parameters from a stage's frozen config dataclass (the one place defaults live).

Descriptions come from the trailing ``# comment`` of each field in the dataclass source. Optional fields
map to ROS types as: ``str | None`` -> string ('' = None), ``int | None`` -> integer (-1 = None),
``float | None`` -> double (NaN = None), ``bool | None`` -> string 'auto' | 'true' | 'false'.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import re
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor


def _comments(cls) -> dict[str, str]:
    out: dict[str, str] = {}
    try:
        src = inspect.getsource(cls)
    except (OSError, TypeError):
        return out
    for m in re.finditer(r"^\s+(\w+)\s*:\s*[^=\n]+=[^#\n]*#\s*(.+)$", src, re.M):
        out[m.group(1)] = m.group(2).strip()
    return out


def _kind(f: dataclasses.Field) -> tuple[str, bool]:
    t = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
    t = t.replace('"', "").replace("'", "").replace(" ", "")
    optional = "None" in t
    base = t.replace("|None", "").replace("None|", "").replace("Optional[", "").rstrip("]")
    return base, optional


def _ros_default(f: dataclasses.Field) -> Any:
    base, optional = _kind(f)
    v = f.default
    if base == "bool" and optional:
        return "auto" if v is None else ("true" if v else "false")
    if v is None:
        return {"str": "", "int": -1, "float": math.nan}.get(base, "")
    if base == "float":
        return float(v)
    return v


def declare_config(node, cls, prefix: str = "", overrides: "dict[str, Any] | None" = None,
                   skip: tuple[str, ...] = ()) -> Any:
    """Declare one parameter per field of ``cls`` and return an instance built from their values."""
    notes = _comments(cls)
    values = {}
    for f in dataclasses.fields(cls):
        if f.name in skip or f.default is dataclasses.MISSING:
            continue
        default = _ros_default(f)
        if overrides and f.name in overrides:
            default = overrides[f.name]
        name = prefix + f.name
        node.declare_parameter(name, default, ParameterDescriptor(description=notes.get(f.name, f.name)))
        values[f.name] = _from_ros(f, node.get_parameter(name).value)
    return cls(**values)


def _from_ros(f: dataclasses.Field, v: Any) -> Any:
    base, optional = _kind(f)
    if base == "bool" and optional:
        s = str(v).lower()
        return None if s in ("auto", "") else s in ("true", "1", "yes")
    if optional:
        if base == "str" and v == "":
            return None
        if base == "int" and isinstance(v, int) and v < 0:
            return None
        if base == "float" and isinstance(v, float) and math.isnan(v):
            return None
    if base == "float" and isinstance(v, int):
        return float(v)
    return v
