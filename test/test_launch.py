# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Launch arguments: one table for ``ego2hands run`` and the launch file, checked, and what starts.

One table for ``ego2hands run`` and launch/ego2hands.launch.py, checked values (a malformed one is
a clear error), the DDS profile choice, and the nodes they start.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import types
from pathlib import Path
from types import ModuleType

import pytest

from ego2hands_ros.core.errors import InputError
from ego2hands_ros.launcher import (
    LAUNCH_ARGUMENTS,
    NODES,
    PipelineOptions,
    child_env,
    options_from_launch_arguments,
    ros_args,
)
from ego2hands_ros.transport import PROFILE_ENV_VARS, fastdds_profile_path, profile_for

REPO = Path(__file__).resolve().parents[1]
LAUNCH_FILE = REPO / "launch" / "ego2hands.launch.py"
GOOD_YAML = "/**/canonical3d_node:\n  ros__parameters:\n    min_confidence: 0.2\n"


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "ego2hands_ros.cli.main", *args]


def test_every_argument_has_a_description() -> None:
    names = [a.name for a in LAUNCH_ARGUMENTS]
    assert set(names) >= {
        "namespace",
        "params_file",
        "use_sim_time",
        "log_level",
        "composed",
        "dds_profile",
        "image_topic",
        "camera_info_topic",
        "image_transport",
    }
    assert all(len(a.description) > 15 for a in LAUNCH_ARGUMENTS)
    assert all(not a.choices or a.default in a.choices for a in LAUNCH_ARGUMENTS)


def test_good_values(tmp_path: Path) -> None:
    pf = tmp_path / "p.yaml"
    pf.write_text(GOOD_YAML)
    o = options_from_launch_arguments(
        {
            "namespace": "robot1",
            "params_file": str(pf),
            "use_sim_time": "True",
            "dds_profile": "lan",
            "image_transport": "compressed",
            "image_topic": "/cam/image",
            "composed": "false",
        }
    )
    assert (
        o.namespace == "/robot1"
        and o.params_file == pf
        and o.use_sim_time
        and o.dds_profile == "lan"
    )
    args = ros_args("segmentation_node", o)
    assert args[args.index(str(pf)) - 1] == "--params-file"
    assert "use_sim_time:=true" in args and "image_transport:=compressed" in args
    assert "camera/image_raw:=/cam/image" in args and "__ns:=/robot1" in args
    assert "image_transport:=compressed" not in ros_args(
        "canonical3d_node", o
    )  # not an image node


@pytest.mark.parametrize(
    "values, match",
    [
        ({"use_sim_time": "maybe"}, "use_sim_time: 'maybe' is not one of true, false"),
        ({"dds_profile": "wan"}, "dds_profile: 'wan' is not one of auto, local, lan, none"),
        ({"log_level": "loud"}, "log_level"),
        ({"namespace": "bad//ns"}, "namespace: 'bad//ns' is not a valid ROS name"),
        ({"namespace": "robot 1"}, "not a valid ROS name"),
        ({"image_topic": "1cam/image"}, "image_topic: '1cam/image' is not a valid ROS name"),
        ({"camera_info_topic": ""}, "camera_info_topic"),
        (
            {"params_file": "/nonexistent/p.yaml"},
            "params_file: /nonexistent/p.yaml does not exist",
        ),
        ({"imagetopic": "/x"}, "unknown launch argument"),
    ],
)
def test_malformed_values_are_named(values: dict, match: str) -> None:
    with pytest.raises(InputError, match=match):
        options_from_launch_arguments(values)


@pytest.mark.parametrize(
    "text, match",
    [
        ("a: [unclosed", "not valid YAML"),
        ("just a string", "must map node names"),
        ("/**/x:\n  params: {}\n", "must map node names"),
    ],
)
def test_bad_params_files(tmp_path: Path, text: str, match: str) -> None:
    pf = tmp_path / "p.yaml"
    pf.write_text(text)
    with pytest.raises(InputError, match=match):
        options_from_launch_arguments({"params_file": str(pf)})


def test_cli_errors_are_one_line() -> None:
    r = subprocess.run(
        _cli("run", "--namespace", "bad//ns"), capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 1 and r.stderr.strip().splitlines() == [
        "error: launch argument namespace: 'bad//ns' is not a valid ROS name (letters, digits, "
        "'_' and '/', each "
        "part starting with a letter or '_', no '//' or trailing '/')"
    ], r.stderr
    r = subprocess.run(
        _cli("run", "--dds-profile", "wan"), capture_output=True, text=True, timeout=60
    )
    assert (
        r.returncode == 2 and "invalid choice: 'wan'" in r.stderr and "Traceback" not in r.stderr
    )


def test_dds_profile_choice() -> None:
    assert profile_for("auto", {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}) == "local"
    assert profile_for("auto", {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}) == "lan"
    assert (
        profile_for("auto", {}) == "lan"
    )  # Jazzy's default range is SUBNET: other hosts must see the nodes
    assert profile_for("none") is None
    base = {k: v for k, v in os.environ.items() if k not in PROFILE_ENV_VARS}
    old = dict(os.environ)
    try:
        os.environ.clear()
        os.environ.update({**base, "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"})
        env = child_env(PipelineOptions())
        assert all(env[v] == str(fastdds_profile_path("lan")) for v in PROFILE_ENV_VARS)
        env = child_env(PipelineOptions(dds_profile="local"))
        assert all(env[v] == str(fastdds_profile_path("local")) for v in PROFILE_ENV_VARS)
        assert not any(
            v in child_env(PipelineOptions(dds_profile="none")) for v in PROFILE_ENV_VARS
        )
        os.environ[PROFILE_ENV_VARS[0]] = "/home/u/mine.xml"  # a profile of the user's own wins
        assert (
            child_env(PipelineOptions(dds_profile="lan"))[PROFILE_ENV_VARS[1]]
            == "/home/u/mine.xml"
        )
    finally:
        os.environ.clear()
        os.environ.update(old)


def test_lan_profile_reaches_other_hosts() -> None:
    import xml.etree.ElementTree as ET

    ns = {"d": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    root = ET.parse(fastdds_profile_path("lan")).getroot()
    udp = [
        d
        for d in root.iterfind(".//d:transport_descriptor", ns)
        if d.findtext("d:type", namespaces=ns) == "UDPv4"
    ]
    shm = [
        d
        for d in root.iterfind(".//d:transport_descriptor", ns)
        if d.findtext("d:type", namespaces=ns) == "SHM"
    ]
    assert len(udp) == 1 and not udp[0].findall(
        "d:interfaceWhiteList", ns
    ), "UDP must not be loopback-only"
    assert len(shm) == 1 and int(shm[0].findtext("d:segment_size", namespaces=ns)) >= 16 * 2**20
    part = root.find(".//d:participant", ns)
    assert part.get("is_default_profile") == "true"
    assert part.find("d:rtps", ns).findtext("d:useBuiltinTransports", namespaces=ns) == "false"


# ----------------------------------------------------------------------------------------------
# the launch file
class _Recorder:
    """Stand-in for a launch action class: keeps its constructor arguments."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        self.args, self.kwargs = args, kwargs


@pytest.fixture()
def launch_module(monkeypatch: pytest.MonkeyPatch) -> ModuleType:
    """Import launch/ego2hands.launch.py against stand-ins of launch and launch_ros (pip has none).

    What it declares and builds is recorded, its own logic runs for real.
    """
    values: dict[str, str] = {}

    class LaunchConfiguration:
        def __init__(self, name):
            self.name = name

        def perform(self, context):
            return values.get(
                self.name, next(a.default for a in LAUNCH_ARGUMENTS if a.name == self.name)
            )

    launch = types.ModuleType("launch")
    launch.LaunchDescription = lambda actions: list(actions)
    actions = types.ModuleType("launch.actions")
    for n in (
        "DeclareLaunchArgument",
        "ExecuteProcess",
        "OpaqueFunction",
        "SetEnvironmentVariable",
    ):
        setattr(actions, n, type(n, (_Recorder,), {}))
    subst = types.ModuleType("launch.substitutions")
    subst.LaunchConfiguration = LaunchConfiguration
    launch_ros = types.ModuleType("launch_ros")
    ros_actions = types.ModuleType("launch_ros.actions")
    ros_actions.Node = type("Node", (_Recorder,), {})
    for name, mod in {
        "launch": launch,
        "launch.actions": actions,
        "launch.substitutions": subst,
        "launch_ros": launch_ros,
        "launch_ros.actions": ros_actions,
    }.items():
        monkeypatch.setitem(sys.modules, name, mod)
    import ament_index_python.packages as aip

    monkeypatch.setattr(
        aip, "get_package_prefix", lambda pkg: "/opt/ws/install/ego2hands_ros", raising=False
    )
    spec = importlib.util.spec_from_file_location("ego2hands_launch", LAUNCH_FILE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mod.values = values
    return mod


def test_launch_file_declares_the_arguments_and_builds_the_nodes(
    launch_module: ModuleType, tmp_path: Path
) -> None:
    desc = launch_module.generate_launch_description()
    declared = {a.args[0]: a.kwargs for a in desc if type(a).__name__ == "DeclareLaunchArgument"}
    assert list(declared) == [a.name for a in LAUNCH_ARGUMENTS]
    assert all(d["description"] for d in declared.values())
    assert declared["dds_profile"]["choices"] == ["auto", "local", "lan", "none"]
    pf = tmp_path / "p.yaml"
    pf.write_text(GOOD_YAML)
    launch_module.values.update(
        namespace="robot1",
        params_file=str(pf),
        use_sim_time="true",
        image_topic="/cam/image",
        image_transport="compressed",
        dds_profile="none",
    )
    acts = launch_module._actions(None)
    nodes = [a for a in acts if type(a).__name__ == "Node"]
    assert [n.kwargs["executable"] for n in nodes] == list(NODES)
    seg = nodes[0].kwargs
    assert (
        seg["namespace"] == "/robot1" and ("camera/image_raw", "/cam/image") in seg["remappings"]
    )
    assert seg["parameters"][1] == str(pf) and seg["parameters"][2] == {
        "image_transport": "compressed",
        "use_sim_time": True,
    }
    assert not [
        a for a in acts if type(a).__name__ == "SetEnvironmentVariable"
    ]  # dds_profile none
    launch_module.values.update(composed="true", dds_profile="local")
    acts = launch_module._actions(None)
    (proc,) = [a for a in acts if type(a).__name__ == "ExecuteProcess"]
    cmd = proc.kwargs["cmd"]
    assert cmd[:3] == [
        "/opt/ws/install/ego2hands_ros/lib/ego2hands_ros/ego2hands",
        "run",
        "--composed",
    ]
    assert "--use-sim-time" in cmd and cmd[cmd.index("--namespace") + 1] == "robot1"
    import argparse

    from ego2hands_ros.cli import run_pipeline

    parser = argparse.ArgumentParser()
    run_pipeline.add_arguments(parser)
    parsed = parser.parse_args(cmd[2:])  # the composed command line is one `ego2hands run` accepts
    assert run_pipeline.options(parsed).params_file == pf


def test_launch_file_malformed_argument(launch_module: ModuleType) -> None:
    launch_module.values.update(use_sim_time="yes please")
    with pytest.raises(InputError, match="launch argument use_sim_time"):
        launch_module._actions(None)


# ---------------------------------------------------------------------------------------------- a
# real node
@pytest.mark.ros
def test_run_options_reach_a_node(tmp_path: Path) -> None:
    """namespace, params_file and use_sim_time as a started node sees them (canonical3d_node)."""
    pytest.importorskip("rclpy")
    import time

    import rclpy
    from rclpy.parameter_client import AsyncParameterClient

    from ego2hands_ros.launcher import ProcessPipeline

    pf = tmp_path / "p.yaml"
    pf.write_text(GOOD_YAML)
    opts = options_from_launch_arguments(
        {"namespace": "launch_test", "params_file": str(pf), "use_sim_time": "true"}
    )
    pipe = ProcessPipeline(opts, log_dir=tmp_path / "logs", nodes=("canonical3d_node",))
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("launch_test_client", context=ctx)
    from rclpy.executors import SingleThreadedExecutor

    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        pipe.start()
        client = AsyncParameterClient(node, "/launch_test/canonical3d_node")
        assert client.wait_for_services(timeout_sec=60.0), (
            tmp_path / "logs" / "canonical3d_node.log"
        ).read_text()
        fut = client.get_parameters(["min_confidence", "use_sim_time"])
        deadline = time.monotonic() + 60  # a loaded machine can take long
        while not fut.done() and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.1)
        assert fut.done(), "no parameter reply within 60 s"
        vals = fut.result().values
        assert vals[0].double_value == 0.2 and vals[1].bool_value is True
    finally:
        pipe.stop()
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
