# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Node parameters: descriptors, YAML and ``-p`` values, run-time changes, refusals with a reason.

Descriptors built from the config dataclasses (types, ranges, choices, read-only), YAML and ``-p``
values of every type, run-time changes that take effect, and refusals with a reason.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Iterator

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros

import rclpy  # noqa: E402
from rcl_interfaces.msg import ParameterType  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from ego2hands_ros import msgconv  # noqa: E402
from ego2hands_ros.core.canonical3d import Canonical3DConfig  # noqa: E402
from ego2hands_ros.core.manofit import ManoFitConfig  # noqa: E402
from ego2hands_ros.core.pose2d import Pose2DConfig  # noqa: E402
from ego2hands_ros.core.segmentation import SegmentationConfig  # noqa: E402
from ego2hands_ros.nodes import params  # noqa: E402


def _spec(cls, name: str) -> params.Spec:
    return next(s for s in params.specs(cls) if s.name == name)


def test_rules_name_real_fields() -> None:
    """Every rule names a field of its config (a renamed field must not quietly lose its range)."""
    classes = {
        c.__name__: c for c in (SegmentationConfig, Pose2DConfig, Canonical3DConfig, ManoFitConfig)
    }
    for cls_name, rules in params.RULES.items():
        fields = {f.name for f in dataclasses.fields(classes[cls_name])}
        assert set(rules) <= fields, f"{cls_name}: rules for unknown fields {set(rules) - fields}"


def test_descriptors() -> None:
    d = _spec(SegmentationConfig, "energy_threshold").descriptor
    assert d.type == ParameterType.PARAMETER_DOUBLE and not d.read_only
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == (0.0, 1.0)
    assert d.description.startswith("tau of the paper")
    d = _spec(SegmentationConfig, "backend").descriptor
    assert d.read_only and d.additional_constraints == "one of: mediapipe, ego2hands, icnet"
    d = _spec(ManoFitConfig, "min_joints").descriptor
    assert d.type == ParameterType.PARAMETER_INTEGER and d.integer_range[0].to_value == 21
    d = _spec(ManoFitConfig, "adam_lr").descriptor
    assert d.type == ParameterType.PARAMETER_DOUBLE_ARRAY
    d = _spec(ManoFitConfig, "adam_iters_track").descriptor
    assert d.type == ParameterType.PARAMETER_INTEGER_ARRAY
    s = _spec(Pose2DConfig, "use_other_mask")
    assert s.descriptor.dynamic_typing and s.default == "auto"
    assert [s.from_ros(v) for v in (True, False, "auto", "true", "False", "")] == [
        True,
        False,
        None,
        True,
        False,
        None,
    ]
    with pytest.raises(Exception, match="true, false or auto"):
        s.from_ros("maybe")
    n = _spec(Pose2DConfig, "num_threads")
    assert n.default == -1 and n.from_ros(-1) is None and n.from_ros(3) == 3
    assert _spec(Pose2DConfig, "weights").from_ros("") is None


@pytest.fixture()
def ctx_args(tmp_path: Path) -> Iterator[Callable[..., rclpy.Context]]:
    """Yield rclpy contexts initialised with global ``--ros-args`` (as a node process has them)."""
    made = []

    def make(*ros_args: str, yaml: str | None = None):
        args = ["test", "--ros-args", *ros_args]
        if yaml is not None:
            p = tmp_path / f"params{len(made)}.yaml"
            p.write_text(yaml)
            args += ["--params-file", str(p)]
        ctx = rclpy.Context()
        rclpy.init(args=args, context=ctx)
        made.append(ctx)
        return ctx

    yield make
    for c in made:
        rclpy.try_shutdown(context=c)


def test_yaml_and_cli_values_of_every_type(ctx_args: Callable[..., rclpy.Context]) -> None:
    """Loose YAML values: the node starts and the config holds the typed values.

    ``use_other_mask: true`` (a YAML bool for an optional bool), an integer for a double, -1 for an
    unset integer, a tuple as a list.
    """
    from ego2hands_ros.nodes.pose2d_node import Pose2DNode

    yaml = (
        "/**/pose2d_node:\n  ros__parameters:\n    use_other_mask: true\n    crop_scale: 2\n"
        "    num_threads: -1\n    weights: ''\n"
    )
    node = Pose2DNode(context=ctx_args("-p", "publish_heatmaps:=false", yaml=yaml))
    try:
        assert (
            node.cfg.use_other_mask is True
            and node.cfg.crop_scale == 2.0
            and node.cfg.num_threads is None
        )
        assert node.cfg.weights is None and node.publish_heatmaps is False
    finally:
        node.destroy_node()
    from ego2hands_ros.nodes.manofit_node import ManoFitNode

    node = ManoFitNode(
        context=ctx_args("-p", "adam_lr:=[0.5, 0.01, 1.0, 0.01]", "-p", "publish_annotated:=false")
    )
    try:
        assert node.cfg.adam_lr == (0.5, 0.01, 1.0, 0.01) and isinstance(node.cfg.adam_lr, tuple)
    finally:
        node.destroy_node()


def _set(node, **values):
    return node.set_parameters([Parameter(k, value=v) for k, v in values.items()])


def test_refusals_name_the_reason(ctx_args: Callable[..., rclpy.Context]) -> None:
    from ego2hands_ros.nodes.segmentation_node import SegmentationNode

    node = SegmentationNode(context=ctx_args())
    try:
        before = node.cfg
        cases = {
            "energy_threshold": (1.5, "out of range"),
            "morph_op": ("dilate", "one of: close, open"),
            "backend": ("icnet", "read-only"),
            "num_hands": ("two", "Wrong parameter type"),
            "morph_kernel": (0, "out of range"),
        }
        for name, (value, reason) in cases.items():
            (res,) = _set(node, **{name: value})
            assert not res.successful, name
            assert reason.lower() in res.reason.lower(), (name, res.reason)
            assert node.get_parameter(name).value == getattr(
                before, name
            ), f"{name} changed anyway"
        assert node.cfg is before
        # all or nothing: one bad value refuses the whole set
        res = node.set_parameters_atomically(
            [Parameter("energy_threshold", value=0.7), Parameter("morph_op", value="dilate")]
        )
        assert not res.successful and node.cfg.energy_threshold == 0.5
        (res,) = _set(node, energy_threshold=0.7)
        assert (
            res.successful
            and node.cfg.energy_threshold == 0.7
            and node.segmenter.config.energy_threshold == 0.7
        )
    finally:
        node.destroy_node()


def _start(node: str, param: str) -> tuple[int, str]:
    """Start ``ego2hands_ros.nodes.<node>`` with ``-p param``; return its exit code and output."""
    r = subprocess.run(
        [sys.executable, "-m", f"ego2hands_ros.nodes.{node}", "--ros-args", "-p", param],
        capture_output=True,
        text=True,
        timeout=180,
    )
    return r.returncode, r.stdout + r.stderr


def test_bad_start_value_is_a_clear_error() -> None:
    rc, out = _start("segmentation_node", "energy_threshold:=5.0")
    assert rc == 1, out
    assert "error: cannot start: parameter energy_threshold" in out and "0.0 .. 1.0" in out, out
    assert "Traceback" not in out, out
    rc, out = _start("manofit_node", "solver:=newton")
    assert rc == 1 and "solver must be one of: fast, adam" in out and "Traceback" not in out, out
    # the size stage's 2D limit (issue 9)
    rc, out = _start("manofit_node", "size_max_rms_rel:=-0.5")
    assert rc == 1, out
    assert "error: cannot start: parameter size_max_rms_rel" in out and "0.0 .. 10.0" in out, out
    assert "Traceback" not in out, out


def test_runtime_change_takes_effect_through_the_parameter_service() -> None:
    """``ros2 param set manofit_node min_confidence 0.9`` takes effect at run time.

    Here it is the SetParameters service from another node: joints at confidence 0.5 then count as
    missing and the next frame's hands fail to fit.
    """
    from ego2hands_msgs.msg import HandTracks
    from rclpy.parameter_client import AsyncParameterClient

    from ego2hands_ros.core.handmodel.model import default_hand_model
    from ego2hands_ros.core.manofit.synthetic import two_hand_sequence
    from ego2hands_ros.core.types import HandPose2D, HandPose3DCanonical
    from ego2hands_ros.nodes.manofit_node import ManoFitNode

    from .node_harness import NodeHarness
    from .test_nodes_bad_input import (
        K,
        MANOFIT_IN,
        _send_info,
        next_stamp,
        publish_fit_inputs,
    )

    frames = two_hand_sequence(default_hand_model(), 2, K, seed=3, sigma_px=0.0, sigma_3d=0.0)

    def send(h, fr):
        stamp = next_stamp()
        p2d = [
            HandPose2D(o.side, o.keypoints_2d, np.full(21, 0.5), None, None, 0.9)
            for o in fr.observations
        ]
        can = [HandPose3DCanonical(o.side, o.canonical_3d, np.ones(21)) for o in fr.observations]
        publish_fit_inputs(h, stamp, can, p2d)

    with NodeHarness(
        ManoFitNode,
        params={"publish_annotated": False},
        outputs={"hands/tracks": HandTracks},
        namespace="/param_test",
    ) as h:
        h.wait_connected(MANOFIT_IN)
        _send_info(h)
        while h.node.intrinsics is None:
            pass
        send(h, frames[0])
        assert h.wait_for("hands/tracks", 1, timeout=30)
        first = msgconv.tracks_from_msg(h.received["hands/tracks"][-1])
        assert first and all(t.ok for t in first), [t.message for t in first]

        client = AsyncParameterClient(h.feeder, "/param_test/manofit_node")
        assert client.wait_for_services(timeout_sec=10.0)
        fut = client.set_parameters([Parameter("min_confidence", value=0.9)])
        deadline = time.monotonic() + 10
        while not fut.done() and time.monotonic() < deadline:
            time.sleep(0.02)
        assert fut.done() and fut.result().results[0].successful
        assert h.node.cfg.min_confidence == 0.9 and h.node.tracker.config.min_confidence == 0.9
        fut = client.set_parameters([Parameter("min_confidence", value=2.0)])
        while not fut.done():
            time.sleep(0.02)
        res = fut.result().results[0]
        assert not res.successful and "out of range" in res.reason.lower()
        send(h, frames[1])
        assert h.wait_for("hands/tracks", 2, timeout=30)
        second = msgconv.tracks_from_msg(h.received["hands/tracks"][-1])
        assert second and not any(t.ok for t in second), [(t.state, t.message) for t in second]
        assert all(t.state == "failed" for t in second)
        # counted after the publish: "only 0 valid 2D joints (need 6)"
        assert h.wait_counts("dropped_fit_failed", len(second))


#: The size stage's parameters (issue 9), a good value and bad ones with the reason given.
SIZE_STAGE = {
    "fast_iters_size": (7, [(-1, "0 .. 1000"), (1001, "0 .. 1000"), (1.5, "type")]),
    "fast_w3d_size": (0.3, [(-0.1, "0.0 .. 1000.0"), (float("nan"), "0.0 .. 1000.0")]),
    "size_max_rms_rel": (0.06, [(-0.01, "0.0 .. 10.0"), (11.0, "0.0 .. 10.0"), ("x", "type")]),
}


@pytest.mark.parametrize("name", sorted(SIZE_STAGE))
def test_size_stage_parameters_reach_the_tracker(
    ctx_args: Callable[..., rclpy.Context], name: str
) -> None:
    """The size stage's parameters: a bad start value is refused, a good one reaches the tracker.

    At start-up (``-p``) a value out of range or of the wrong type stops the node's construction
    with an InputError naming the parameter and its range; a good one is in the tracker's config;
    a bad run-time change is refused with the config left as it was, a good one takes effect.
    """
    from ego2hands_ros.core.errors import InputError
    from ego2hands_ros.nodes.manofit_node import ManoFitNode

    good, bad = SIZE_STAGE[name]
    quiet = ("-p", "publish_annotated:=false")
    for value, reason in bad:
        text = repr(value) if isinstance(value, str) else str(value)
        with pytest.raises(InputError) as err:
            ManoFitNode(context=ctx_args("-p", f"{name}:={text}", *quiet))
        assert f"parameter {name}" in str(err.value), str(err.value)
        assert reason.lower() in str(err.value).lower(), str(err.value)
    default = getattr(ManoFitConfig(), name)
    assert good != default
    node = ManoFitNode(context=ctx_args("-p", f"{name}:={good}", *quiet))
    try:
        assert getattr(node.cfg, name) == good
        assert getattr(node.tracker.config, name) == good
        for value, _ in bad:
            (res,) = _set(node, **{name: value})
            assert not res.successful, (name, value)
            assert getattr(node.tracker.config, name) == good, f"{name} changed anyway"
        (res,) = _set(node, **{name: default})
        assert res.successful, res.reason
        assert getattr(node.tracker.config, name) == default
    finally:
        node.destroy_node()


def test_stage1_tta_parameters(ctx_args: Callable[..., rclpy.Context]) -> None:
    """``tta_angle`` out of range is refused at start-up; good TTA values reach MediaPipe's config.

    The node's frames are stamped (never augmented), but the parameters are the stage's config,
    so a run-time change rebuilds the segmenter with them.
    """
    from ego2hands_ros.core.errors import InputError
    from ego2hands_ros.nodes.segmentation_node import SegmentationNode

    for bad, reason in (("60.0", "0.0 .. 45.0"), ("-1.0", "0.0 .. 45.0"), ("'x'", "type")):
        with pytest.raises(InputError) as err:
            SegmentationNode(context=ctx_args("-p", f"tta_angle:={bad}"))
        assert "parameter tta_angle" in str(err.value) and reason in str(err.value), err.value
    node = SegmentationNode(context=ctx_args("-p", "tta_angle:=6.0", "-p", "tta_flip:=false"))
    try:
        hands = node.segmenter.hands.config
        assert (hands.tta_angle, hands.tta_flip) == (6.0, False)
        (res,) = _set(node, tta_angle=50.0)
        assert not res.successful and node.segmenter.hands.config.tta_angle == 6.0
        (res,) = _set(node, tta_angle=0.0)
        assert res.successful and node.segmenter.hands.config.tta_angle == 0.0
    finally:
        node.destroy_node()
