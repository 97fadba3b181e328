# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""ROS parameters from a stage's frozen config dataclass (where defaults live), and their checks.

One parameter per field. Its description is the field's trailing ``# comment`` in the dataclass
source; its range, choices and whether it is read-only come from :data:`RULES` (what ROS needs to
know about a field that the core does not). Types:

=====================  =================  ========================================================
field type             ROS type           unset (None) is written as
=====================  =================  ========================================================
``str``/``int``/...    string/integer/..  -
``str | None``         string             ``''``
``int | None``         integer            ``-1``
``float | None``       double             ``.nan``
``bool | None``        bool or string     ``auto`` (``true``/``false`` are YAML/``-p`` booleans)
``tuple[float, ...]``  double array       -
=====================  =================  ========================================================

Read-only fields are those a running node cannot change without rebuilding what they build at start
(models, weights, devices, publishers); every other field is applied at run time by the node's
``apply`` function with a config rebuilt by :func:`dataclasses.replace` (so the dataclass's own
``__post_init__`` checks run too). A refused change names the parameter, the value and the reason.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Sequence

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType

from ..core.errors import Ego2HandsError, InputError

if TYPE_CHECKING:
    from rclpy.node import Node
    from rclpy.parameter import Parameter


@dataclass(frozen=True)
class Rule:
    """What ROS enforces for one field: ``choices``, an inclusive ``range``, ``read_only``."""

    choices: tuple[str, ...] = ()
    range: "tuple[float, float] | None" = None  # noqa: A003 - the descriptors' word
    read_only: bool = False


RO = Rule(read_only=True)
UNIT = Rule(range=(0.0, 1.0))
THREADS = Rule(range=(-1, 256), read_only=True)  # -1 = leave torch's setting

#: Per config class (by name): the fields ROS must range-check, restrict to choices, or keep
#: read-only.
RULES: dict[str, dict[str, Rule]] = {
    "SegmentationConfig": {
        "backend": Rule(choices=("mediapipe", "ego2hands", "icnet"), read_only=True),
        "refine_passes": Rule(range=(0, 8)),
        "tta_angle": Rule(range=(0.0, 45.0)),
        "weights": RO,
        "device": RO,
        "input_edge": RO,
        "allow_random_weights": RO,
        "num_threads": THREADS,
        "input_height": Rule(range=(32, 4096), read_only=True),
        "input_width": Rule(range=(32, 4096), read_only=True),
        "energy_threshold": UNIT,
        "morph_kernel": Rule(range=(1, 31)),
        "morph_op": Rule(choices=("close", "open")),
        "min_hand_pixels": Rule(range=(0, 1_000_000)),
        "num_hands": Rule(range=(1, 2)),
        "min_detection_confidence": UNIT,
        "min_tracking_confidence": UNIT,
        "box_margin": Rule(range=(0.0, 2.0)),
        "mask_finger_width": Rule(range=(0.01, 1.0)),
        "mask_dilate": Rule(range=(0.0, 1.0)),
        "duplicate_side": Rule(choices=("reassign", "drop")),
    },
    "Pose2DConfig": {
        "backend": Rule(choices=("mediapipe", "hrnet"), read_only=True),
        "weights": RO,
        "device": RO,
        "variant": RO,
        "use_other_mask": RO,
        "allow_random_weights": RO,
        "num_maps": Rule(range=(21, 22), read_only=True),
        "num_threads": THREADS,
        "crop_scale": Rule(range=(1.0, 4.0)),
        "heatmap_sigma": Rule(range=(0.5, 10.0)),
        "fallback_crop_scale": Rule(range=(1.0, 6.0)),
        "fallback_crop_size": Rule(range=(32, 1024)),
        "min_detection_confidence": UNIT,
    },
    "Canonical3DConfig": {
        "weights": RO,
        "view": Rule(choices=("ego", "third"), read_only=True),
        "device": RO,
        "fuse": RO,
        "num_threads": THREADS,
        "min_confidence": UNIT,
        "input": Rule(choices=("keypoints", "heatmaps")),
        "source": Rule(choices=("network", "mediapipe", "fused")),
        "image_depth_weight": UNIT,
    },
    "ManoFitConfig": {
        "solver": Rule(choices=("fast", "adam")),
        "translation_init": Rule(choices=("projection", "linear")),
        "min_confidence": UNIT,
        "min_joints": Rule(range=(1, 21)),
        "min_depth_m": Rule(range=(0.001, 10.0)),
        "max_depth_m": Rule(range=(0.01, 100.0)),
        "lost_rms_px": Rule(range=(0.0, 1000.0)),
        "reinit_rms_px": Rule(range=(0.0, 1000.0)),
        "max_missed_frames": Rule(range=(0, 1000)),
        "max_gap_s": Rule(range=(0.0, 60.0)),
        "fast_w3d": Rule(range=(0.0, 1000.0)),
        "fast_w3d_track": Rule(range=(0.0, 1000.0)),
        "fast_iters_articulation": Rule(range=(0, 1000)),
        "fast_iters_translation": Rule(range=(0, 1000)),
        "fast_iters_full": Rule(range=(0, 1000)),
        "fast_iters_track": Rule(range=(0, 1000)),
        "fast_iters_size": Rule(range=(0, 1000)),
        "fast_w3d_size": Rule(range=(0.0, 1000.0)),
        "size_max_rms_rel": Rule(range=(0.0, 10.0)),
        "fast_stop_rel": Rule(range=(0.0, 1.0)),
        "fast_stop_rel_track": Rule(range=(0.0, 1.0)),
        "fast_lambda0": Rule(range=(0.0, 1e6)),
        "fast_predict": Rule(range=(0.0, 1.0)),
        "supervised_prior": Rule(range=(0.0, 1e6)),
        "adam_init_depth_cm": Rule(range=(1.0, 1000.0)),
        "reinit_relative": Rule(range=(0.0, 100.0)),
        "lost_rms_rel": Rule(range=(0.0, 10.0)),
        "keep_rms_rel": Rule(range=(0.0, 10.0)),
        "max_hands": Rule(range=(1, 8)),
        "associate_gate": Rule(range=(0.0, 100.0)),
        "duplicate_overlap": Rule(range=(0.0, 10.0)),
        "side_decay": Rule(range=(0.001, 1.0)),
        "side_label_max": Rule(range=(0.0, 20.0)),
        "side_default_score": UNIT,
        "side_position_weight": Rule(range=(0.0, 20.0)),
        "side_arm_weight": Rule(range=(0.0, 20.0)),
        "side_hysteresis": Rule(range=(0.0, 1000.0)),
        "smooth_min_cutoff_hz": Rule(range=(0.01, 100.0)),
        "smooth_beta_angle": Rule(range=(0.0, 1e4)),
        "smooth_beta_transl": Rule(range=(0.0, 1e4)),
        "smooth_d_cutoff_hz": Rule(range=(0.01, 100.0)),
        "hand_scale": Rule(range=(0.5, 2.0)),
        "fast_robust_px": Rule(range=(0.0, 1000.0)),
        "fast_w_depth": Rule(range=(0.0, 1e6)),
        "depth_surface_offset_m": Rule(range=(0.0, 0.1)),
        "depth_window_px": Rule(range=(1, 51)),
        "depth_min_joints": Rule(range=(1, 21)),
        "size_window": Rule(range=(1, 10000)),
    },
}

_BOOL_WORDS = {
    "true": True,
    "yes": True,
    "on": True,
    "1": True,
    "false": False,
    "no": False,
    "off": False,
    "0": False,
    "auto": None,
    "": None,
}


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
    """('str' | 'int' | 'float' | 'bool' | 'tuple', optional) of a field's (string) annotation."""
    t = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
    t = t.replace('"', "").replace("'", "").replace(" ", "")
    optional = "None" in t
    base = t.replace("|None", "").replace("None|", "").replace("Optional[", "")
    if base.startswith("tuple"):
        return "tuple", optional
    return base.rstrip("]"), optional


@dataclass
class Spec:
    """One declared parameter: its field, ROS default and descriptor."""

    field: dataclasses.Field
    name: str
    default: Any
    descriptor: ParameterDescriptor

    def from_ros(self, v: Any) -> Any:
        """Convert a ROS value to the field's (None for the unset spellings; InputError if bad)."""
        base, optional = _kind(self.field)
        if base == "bool" and optional:
            if isinstance(v, bool):
                return v
            word = str(v).strip().lower()
            if word not in _BOOL_WORDS:
                raise InputError(f"{self.name} must be true, false or auto, got {v!r}")
            return _BOOL_WORDS[word]
        if base == "tuple":
            return tuple(v)
        if optional:
            if base == "str" and v == "":
                return None
            if base == "int" and v < 0:
                return None
            if base == "float" and math.isnan(v):
                return None
        if base == "float":
            return float(v)
        choices = self.descriptor.additional_constraints
        if base == "str" and choices.startswith("one of: ") and v not in choices[8:].split(", "):
            raise InputError(f"{self.name} must be {choices}, got {v!r}")
        return v


def _descriptor(f: dataclasses.Field, rule: Rule, note: str) -> ParameterDescriptor:
    base, optional = _kind(f)
    d = ParameterDescriptor(description=note or f.name, read_only=rule.read_only)
    if base == "bool" and optional:
        d.dynamic_typing = True  # a YAML/-p boolean, or the string 'auto'
        d.additional_constraints = "true, false or auto (auto = unset)"
        return d
    d.type = {
        "str": ParameterType.PARAMETER_STRING,
        "int": ParameterType.PARAMETER_INTEGER,
        "float": ParameterType.PARAMETER_DOUBLE,
        "bool": ParameterType.PARAMETER_BOOL,
        "tuple": ParameterType.PARAMETER_DOUBLE_ARRAY,
    }.get(base, ParameterType.PARAMETER_NOT_SET)
    if isinstance(f.default, tuple) and f.default and all(isinstance(x, int) for x in f.default):
        d.type = ParameterType.PARAMETER_INTEGER_ARRAY
    if rule.choices:
        d.additional_constraints = "one of: " + ", ".join(rule.choices)
    elif optional:
        unset = {"str": "'' = unset", "int": "-1 = unset", "float": "nan = unset"}
        d.additional_constraints = unset[base]
    if rule.range is not None:
        lo, hi = rule.range
        if base == "int":
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        elif base == "float":
            d.floating_point_range = [
                FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)
            ]
    return d


def _ros_default(f: dataclasses.Field) -> Any:
    base, optional = _kind(f)
    v = f.default
    if base == "bool" and optional:
        return "auto" if v is None else bool(v)
    if v is None:
        return {"str": "", "int": -1, "float": math.nan}.get(base, "")
    if base == "float":
        return float(v)
    if base == "tuple":
        return list(v)
    return v


def specs(cls: type, prefix: str = "", skip: tuple[str, ...] = ()) -> list[Spec]:
    """List the parameter specs of a config dataclass (not ``skip`` fields or required ones)."""
    notes = _comments(cls)
    rules = RULES.get(cls.__name__, {})
    return [
        Spec(
            f,
            prefix + f.name,
            _ros_default(f),
            _descriptor(f, rules.get(f.name, Rule()), notes.get(f.name, "")),
        )
        for f in dataclasses.fields(cls)
        if f.name not in skip and f.default is not dataclasses.MISSING
    ]


def _coerce_override(node, spec: Spec) -> None:
    """Take a YAML/-p integer for a double parameter (``energy_threshold: 1``) as that double."""
    overrides = getattr(node, "_parameter_overrides", None)
    if not isinstance(overrides, dict) or spec.name not in overrides:
        return
    p = overrides[spec.name]
    if (
        spec.descriptor.type == ParameterType.PARAMETER_DOUBLE
        and isinstance(p.value, int)
        and not isinstance(p.value, bool)
    ):
        from rclpy.parameter import Parameter

        overrides[spec.name] = Parameter(spec.name, value=float(p.value))


def declare_spec(node: Node, spec: Spec) -> Any:
    """Declare one parameter; a value of the wrong type or out of range raises InputError."""
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

    _coerce_override(node, spec)
    try:
        return node.declare_parameter(spec.name, spec.default, spec.descriptor).value
    except InvalidParameterTypeException as err:
        raise InputError(f"parameter {spec.name}: {err}") from err
    except InvalidParameterValueException as err:
        raise InputError(f"parameter {spec.name}: {err} ({_limits(spec.descriptor)})") from err


def _limits(d: ParameterDescriptor) -> str:
    if d.floating_point_range:
        r = d.floating_point_range[0]
        return f"allowed {r.from_value} .. {r.to_value}"
    if d.integer_range:
        r = d.integer_range[0]
        return f"allowed {r.from_value} .. {r.to_value}"
    return d.additional_constraints or "see its description"


@dataclass
class ConfigBinding:
    """A config dataclass declared as parameters.

    ``current`` is the live (frozen) config and ``apply`` is what the node does with a changed one.
    """

    cls: type
    specs: dict[str, Spec]  # by parameter name
    current: Any
    apply: "Callable[[Any], None] | None"

    def changed(self, params: Sequence[Parameter]) -> dict[str, Any]:
        """Return field values of this config's parameters in ``params`` (InputError when bad)."""
        out = {}
        for p in params:
            spec = self.specs.get(p.name)
            if spec is not None:
                out[spec.field.name] = spec.from_ros(p.value)
        return out

    def rebuilt(self, changes: dict[str, Any]) -> Any:
        """Return the current config with ``changes`` (its checks run; InputError on failure)."""
        try:
            return dataclasses.replace(self.current, **changes)
        except Ego2HandsError:
            raise
        except (TypeError, ValueError) as err:
            raise InputError(str(err)) from err


def declare_config(
    node: Node,
    cls: type,
    prefix: str = "",
    overrides: dict[str, Any] | None = None,
    skip: tuple[str, ...] = (),
    apply: Callable[[Any], None] | None = None,
) -> Any:
    """Declare one parameter per field of ``cls`` and return an instance built from their values.

    With ``apply`` (and a node that has ``bind_config``, i.e. a StageNode) later changes of the
    writable parameters rebuild the config and call ``apply(new_config)``.
    """
    declared = {}
    values = {}
    for spec in specs(cls, prefix, skip):
        if overrides and spec.field.name in overrides:
            spec.default = overrides[spec.field.name]
        declared[spec.name] = spec
        values[spec.field.name] = spec.from_ros(declare_spec(node, spec))
    try:
        cfg = cls(**values)
    except (TypeError, ValueError) as err:
        raise InputError(f"{cls.__name__}: {err}") from err
    if hasattr(node, "bind_config"):
        node.bind_config(ConfigBinding(cls, declared, cfg, apply))
    return cfg
