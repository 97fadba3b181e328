# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Starting the four stage nodes: as separate processes (pip installs) or composed in one process.

``ego2hands run`` uses this; so do ``make demo`` and ``ego2hands bench pipeline``. The same
parameter files (config/<node>.yaml) and remaps are passed either way. :data:`LAUNCH_ARGUMENTS` is
the one list of launch arguments (names, defaults, descriptions, choices) that both
``ego2hands run`` and ``launch/ego2hands.launch.py`` offer, and
:func:`options_from_launch_arguments` checks their values for both (a malformed one is an
InputError that names it).
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable

from .core.errors import InputError
from .transport import clean_shm_zombies, profile_for, ros_env

if TYPE_CHECKING:
    import threading

NODES = ("segmentation_node", "pose2d_node", "canonical3d_node", "manofit_node")
#: the nodes that subscribe the camera images (and so take the ``image_transport`` parameter)
IMAGE_NODES = ("segmentation_node", "pose2d_node", "manofit_node")


def config_dir() -> Path:
    """Return config/ of the source tree, else share/ego2hands_ros/config of the installation.

    The installation's is the ament index's share directory in a colcon install space,
    ``sys.prefix``'s for pip.
    """
    here = Path(__file__).resolve().parents[1] / "config"
    if here.is_dir():
        return here
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            return Path(get_package_share_directory("ego2hands_ros")) / "config"
        except PackageNotFoundError:
            pass
    except ImportError:
        pass
    return Path(sys.prefix) / "share" / "ego2hands_ros" / "config"


@dataclass(frozen=True)
class LaunchArgument:
    name: str
    default: str
    description: str
    choices: tuple[str, ...] = ()


_BOOL = ("true", "false")
#: The launch arguments of ``ego2hands run`` (as --kebab-case options) and of the launch file.
LAUNCH_ARGUMENTS: tuple[LaunchArgument, ...] = (
    LaunchArgument(
        "namespace", "", "namespace of the four nodes and their relative topics ('' = none)"
    ),
    LaunchArgument(
        "params_file",
        "",
        "a YAML parameter file applied after config/<node>.yaml "
        "('/**/manofit_node: ros__parameters: ...'; '' = none)",
    ),
    LaunchArgument("use_sim_time", "false", "nodes use /clock (play bags with --clock)", _BOOL),
    LaunchArgument(
        "log_level",
        "info",
        "ROS log level of the nodes",
        ("debug", "info", "warn", "error", "fatal"),
    ),
    LaunchArgument("composed", "false", "all four nodes in one process (one executor)", _BOOL),
    LaunchArgument(
        "dds_profile",
        "auto",
        "Fast DDS profile: local (shared memory + loopback UDP: this host "
        "only), lan (shared memory + UDP on every interface), none, or auto "
        "(local when ROS_AUTOMATIC_DISCOVERY_RANGE is LOCALHOST/OFF, else lan); "
        "a FASTRTPS_DEFAULT_PROFILES_FILE of your own always wins",
        ("auto", "local", "lan", "none"),
    ),
    LaunchArgument(
        "image_topic",
        "/camera/image_raw",
        "camera image topic (with image_transport compressed: "
        "its /compressed subtopic is read)",
    ),
    LaunchArgument("camera_info_topic", "/camera/camera_info", "CameraInfo topic of the camera"),
    LaunchArgument(
        "image_transport",
        "raw",
        "raw (sensor_msgs/Image) or compressed (CompressedImage)",
        ("raw", "compressed"),
    ),
)

_NAME_TOKEN = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def check_ros_name(value: str, what: str, allow_empty: bool = False) -> str:
    """Check a topic or namespace name as rcl accepts it; InputError names ``what`` otherwise.

    '/a/b' or 'a/b'; tokens of letters, digits and '_', not starting with a digit; no '//', no
    trailing '/'.
    """
    if value == "" and allow_empty:
        return value
    body = value[1:] if value.startswith("/") else value
    if body.startswith("~/"):
        body = body[2:]
    tokens = body.split("/")
    if not body or not all(_NAME_TOKEN.match(t) for t in tokens):
        raise InputError(
            f"{what}: {value!r} is not a valid ROS name (letters, digits, '_' and '/', each part "
            "starting with a letter or '_', no '//' or trailing '/')"
        )
    return value


def options_from_launch_arguments(
    values: dict[str, str],
    params: dict[str, dict[str, str]] | None = None,
    cpu_affinity: str = "auto",
) -> PipelineOptions:
    """Build PipelineOptions from launch argument strings (missing ones take their defaults).

    A malformed value raises InputError naming the argument and what it accepts.
    """
    known = {a.name: a for a in LAUNCH_ARGUMENTS}
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise InputError(
            f"unknown launch argument(s) {', '.join(unknown)} (arguments: {', '.join(known)})"
        )
    v = {name: str(values.get(name, a.default)).strip() for name, a in known.items()}
    for name, a in known.items():
        if a.choices and v[name].lower() not in a.choices:
            raise InputError(
                f"launch argument {name}: {v[name]!r} is not one of {', '.join(a.choices)}"
            )
        if a.choices:
            v[name] = v[name].lower()
    ns = check_ros_name(v["namespace"], "launch argument namespace", allow_empty=True)
    if ns and not ns.startswith("/"):
        ns = "/" + ns
    check_ros_name(v["image_topic"], "launch argument image_topic")
    check_ros_name(v["camera_info_topic"], "launch argument camera_info_topic")
    params_file = None
    if v["params_file"]:
        params_file = Path(v["params_file"]).expanduser()
        _check_params_file(params_file)
    return PipelineOptions(
        image_topic=v["image_topic"],
        camera_info_topic=v["camera_info_topic"],
        namespace=ns,
        params=dict(params or {}),
        dds_profile=v["dds_profile"],
        log_level=v["log_level"],
        cpu_affinity=cpu_affinity,
        image_transport=v["image_transport"],
        params_file=params_file,
        use_sim_time=v["use_sim_time"] == "true",
        composed=v["composed"] == "true",
    )


def _check_params_file(path: Path) -> None:
    """Check a YAML file of ``<node>: {ros__parameters: {...}}`` mappings (InputError).

    The file must exist.
    """
    import yaml

    if not path.is_file():
        raise InputError(f"launch argument params_file: {path} does not exist")
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as err:
        raise InputError(f"launch argument params_file: {path} is not valid YAML: {err}") from err
    if not isinstance(data, dict) or not all(
        isinstance(n, dict) and isinstance(n.get("ros__parameters"), dict) for n in data.values()
    ):
        raise InputError(
            f"launch argument params_file: {path} must map node names to "
            "{ros__parameters: {name: value}} (e.g. '/**/manofit_node:')"
        )


@dataclass
class PipelineOptions:
    image_topic: str = "/camera/image_raw"
    camera_info_topic: str = "/camera/camera_info"
    namespace: str = ""
    params: dict[str, dict[str, str]] = field(default_factory=dict)  # node -> {name: value}
    dds_profile: str = "auto"  # 'auto' | 'local' | 'lan' | 'none' (transport.PROFILE_MODES)
    log_level: str = "info"
    cpu_affinity: str = (
        "auto"  # 'auto': segmentation_node gets a CPU of its own; 'none': no pinning
    )
    image_transport: str = "raw"  # 'compressed': CompressedImage on <image_topic>/compressed
    params_file: "Path | None" = None  # the user's YAML, applied after config/<node>.yaml
    use_sim_time: bool = False
    composed: bool = (
        False  # informational for callers; ProcessPipeline takes it as its own argument
    )

    def node_params(self, node: str) -> dict[str, str]:
        """Return one node's ``-p`` overrides: image_transport (image nodes), then the user's."""
        out = (
            {"image_transport": self.image_transport}
            if node in IMAGE_NODES and self.image_transport != "raw"
            else {}
        )
        if self.use_sim_time:
            out["use_sim_time"] = "true"
        out.update(self.params.get(node, {}))
        return out


def cpu_plan(mode: str = "auto", cpus: set[int] | None = None) -> dict[str, set[int]]:
    """Which CPUs each node process may use.

    MediaPipe in the segmentation node is the pipeline's serial bottleneck and runs on about one
    core; giving it a core of its own keeps the light stages (and their DDS threads) from
    preempting it. On a 2-core machine this raised throughput from ~28 to ~30 fps at 30 Hz input
    (see README, Figures). With fewer than 2 usable CPUs, or mode 'none', nothing is pinned.
    """
    if mode not in ("auto", "none"):
        raise ValueError(f"cpu_affinity must be 'auto' or 'none', got {mode!r}")
    cpus = set(os.sched_getaffinity(0)) if cpus is None else set(cpus)
    if mode == "none" or len(cpus) < 2:
        return {}
    first = min(cpus)
    rest = cpus - {first}
    return {node: ({first} if node == "segmentation_node" else rest) for node in NODES}


def ros_args(node: str, opts: PipelineOptions) -> list[str]:
    args = ["--ros-args", "--log-level", opts.log_level]
    yaml = config_dir() / f"{node}.yaml"
    if yaml.is_file():
        args += ["--params-file", str(yaml)]
    if opts.params_file is not None:
        args += ["--params-file", str(opts.params_file)]
    args += [
        "-r",
        f"camera/image_raw:={opts.image_topic}",
        "-r",
        f"camera/camera_info:={opts.camera_info_topic}",
    ]
    if opts.namespace:
        args += ["-r", f"__ns:={opts.namespace}"]
    for k, v in opts.node_params(node).items():
        args += ["-p", f"{k}:={v}"]
    return args


def child_env(opts: PipelineOptions) -> dict[str, str]:
    profile = profile_for(opts.dds_profile, os.environ)
    env = ros_env(use_profile=profile is not None, profile=profile or "local")
    env.setdefault("PYTHONUNBUFFERED", "1")
    # Four processes share the CPU: one BLAS/OpenMP thread each, so idle pools do not spin on cores
    # that another stage needs (a user's own setting wins).
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env.setdefault(var, "1")
    return env


class ProcessPipeline:
    """The four nodes as separate processes, or (``composed``) one ``ego2hands run --composed``.

    ``stop()`` sends SIGINT, then kills stragglers. ``procs`` maps node names (or 'composed') to
    processes.
    """

    def __init__(
        self,
        opts: PipelineOptions = PipelineOptions(),
        log_dir: Path | None = None,
        nodes: tuple[str, ...] = NODES,
        composed: bool = False,
    ):
        self.opts = opts
        self.procs: dict[str, subprocess.Popen] = {}
        self.log_dir = log_dir
        self.nodes = nodes
        self.composed = composed
        self._logs = []
        self.affinity = cpu_plan(opts.cpu_affinity)

    def start(self) -> ProcessPipeline:
        env = child_env(self.opts)
        if self.composed:
            self.start_composed(env)
        else:
            for node in self.nodes:
                self.start_node(node, env)
        return self

    def start_node(self, node: str, env: dict | None = None) -> subprocess.Popen:
        """Start (or restart) one node; a restart first removes the dead one's Fast DDS files."""
        old = self.procs.get(node)
        if old is not None and old.poll() is not None:
            clean_shm_zombies()
        cmd = [sys.executable, "-m", f"ego2hands_ros.nodes.{node}", *ros_args(node, self.opts)]
        return self._spawn(node, cmd, env, self.affinity.get(node))

    def start_composed(self, env: dict | None = None) -> subprocess.Popen:
        """Start all four nodes in one process, with the same parameters, remaps and transport."""
        o = self.opts
        cmd = [
            sys.executable,
            "-m",
            "ego2hands_ros.cli.main",
            "run",
            "--composed",
            "--log-level",
            o.log_level,
            "--image-topic",
            o.image_topic,
            "--camera-info-topic",
            o.camera_info_topic,
            "--dds-profile",
            o.dds_profile,
        ]
        if o.namespace:
            cmd += ["--namespace", o.namespace]
        if o.params_file is not None:
            cmd += ["--params-file", str(o.params_file)]
        for node in NODES:
            cmd += [
                arg for k, v in o.node_params(node).items() for arg in ("-p", f"{node}:{k}:={v}")
            ]
        return self._spawn("composed", cmd, env, None)

    def _spawn(
        self, name: str, cmd: list[str], env: dict | None, cpus: set[int] | None
    ) -> subprocess.Popen:
        env = env or child_env(self.opts)
        # Set in the child before exec, so every thread it ever starts inherits it.
        pre = (lambda: os.sched_setaffinity(0, cpus)) if cpus else None
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            out = open(self.log_dir / f"{name}.log", "ab")
            self._logs.append(out)
            p = subprocess.Popen(
                cmd, env=env, stdout=out, stderr=subprocess.STDOUT, preexec_fn=pre
            )
        else:
            p = subprocess.Popen(cmd, env=env, preexec_fn=pre)
        self.procs[name] = p
        return p

    def stop_node(self, node: str, timeout: float = 10.0) -> None:
        p = self.procs.get(node)
        if p is None or p.poll() is not None:
            return
        p.send_signal(signal.SIGINT)
        try:
            p.wait(timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(5)

    def failed(self) -> dict[str, int]:
        return {n: p.returncode for n, p in self.procs.items() if p.poll() is not None}

    def stop(self) -> None:
        for n in self.procs:
            p = self.procs[n]
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        deadline = time.monotonic() + 10
        for p in self.procs.values():
            try:
                p.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(5)
        for f in self._logs:
            f.close()
        if any(p.returncode is not None and p.returncode < 0 for p in self.procs.values()):
            clean_shm_zombies()  # a node died by a signal: its shared memory is left behind

    def __enter__(self) -> ProcessPipeline:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def run_composed(
    opts: PipelineOptions,
    args: list[str] | None = None,
    ready: Callable[[], None] | None = None,
    stop_event: threading.Event | None = None,
    executor: str = "single",
) -> None:
    """All four nodes in this process on one executor (same parameters and remaps).

    Each node's inference runs on its own worker thread either way. ``executor='multi'`` uses
    rclpy's MultiThreadedExecutor for the callbacks too; on the 2-core bench it was 3-15 fps
    against ~28 fps for the default 'single', because its spin loop busy-waits in Python and
    starves the workers of the GIL.

    Parameter files and remaps are applied through a shared ``--ros-args`` list; per-node ``-p``
    overrides use the ``node:param:=value`` form of ROS 2 parameter arguments.
    """
    import rclpy
    from rclpy.executors import (
        ExternalShutdownException,
        MultiThreadedExecutor,
        SingleThreadedExecutor,
    )

    from .nodes.canonical3d_node import Canonical3DNode
    from .nodes.manofit_node import ManoFitNode
    from .nodes.pose2d_node import Pose2DNode
    from .nodes.segmentation_node import SegmentationNode

    classes = {
        "segmentation_node": SegmentationNode,
        "pose2d_node": Pose2DNode,
        "canonical3d_node": Canonical3DNode,
        "manofit_node": ManoFitNode,
    }
    cli = ["--ros-args", "--log-level", opts.log_level]
    for node in NODES:
        yaml = config_dir() / f"{node}.yaml"
        if yaml.is_file():
            cli += ["--params-file", str(yaml)]
    if opts.params_file is not None:
        cli += ["--params-file", str(opts.params_file)]
    for node in NODES:
        for k, v in opts.node_params(node).items():
            cli += ["-p", f"{node}:{k}:={v}"]
    cli += [
        "-r",
        f"camera/image_raw:={opts.image_topic}",
        "-r",
        f"camera/camera_info:={opts.camera_info_topic}",
    ]
    if opts.namespace:
        cli += ["-r", f"__ns:={opts.namespace}"]
    context = rclpy.Context()
    rclpy.init(args=[sys.argv[0], *cli, *(args or [])], context=context)
    nodes = []
    try:
        nodes = [classes[n](context=context) for n in NODES]
        # Callbacks only queue work for each node's worker thread, so one executor thread serves
        # all four nodes; rclpy's MultiThreadedExecutor spin loop busy-waits in Python (profiled:
        # half the process's samples) and starves the workers of the GIL.
        if executor not in ("single", "multi"):
            raise ValueError(f"executor must be 'single' or 'multi', got {executor!r}")
        ex = (
            SingleThreadedExecutor(context=context)
            if executor == "single"
            else MultiThreadedExecutor(num_threads=4, context=context)
        )
        for n in nodes:
            ex.add_node(n)
        if ready is not None:
            ready()
        while context.ok() and not (stop_event is not None and stop_event.is_set()):
            ex.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=context)
