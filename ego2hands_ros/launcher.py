"""Starting the four stage nodes: as separate processes (pip installs) or composed in one process.

``ego2hands run`` uses this; so do ``make demo`` and ``ego2hands bench pipeline``. The same parameter
files (config/<node>.yaml) and remaps are passed either way.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

NODES = ("segmentation_node", "pose2d_node", "canonical3d_node", "manofit_node")
#: the nodes that subscribe the camera images (and so take the ``image_transport`` parameter)
IMAGE_NODES = ("segmentation_node", "pose2d_node", "manofit_node")


def config_dir() -> Path:
    """config/ of the source tree, or share/ego2hands_ros/config of the installation."""
    here = Path(__file__).resolve().parents[1] / "config"
    if here.is_dir():
        return here
    return Path(sys.prefix) / "share" / "ego2hands_ros" / "config"


@dataclass
class PipelineOptions:
    image_topic: str = "/camera/image_raw"
    camera_info_topic: str = "/camera/camera_info"
    namespace: str = ""
    params: dict[str, dict[str, str]] = field(default_factory=dict)  # node -> {name: value}
    use_profile: bool = True  # the Fast DDS profile in config/ (large images over shared memory)
    log_level: str = "info"
    cpu_affinity: str = "auto"  # 'auto': segmentation_node gets a CPU of its own; 'none': no pinning
    image_transport: str = "raw"  # 'compressed': CompressedImage on <image_topic>/compressed

    def node_params(self, node: str) -> dict[str, str]:
        """The ``-p`` overrides of one node: image_transport (image nodes), then the user's own."""
        out = {"image_transport": self.image_transport} if node in IMAGE_NODES and \
            self.image_transport != "raw" else {}
        out.update(self.params.get(node, {}))
        return out


def cpu_plan(mode: str = "auto", cpus: "set[int] | None" = None) -> dict[str, set[int]]:
    """Which CPUs each node process may use.

    MediaPipe in the segmentation node is the pipeline's serial bottleneck and runs on about one core;
    giving it a core of its own keeps the light stages (and their DDS threads) from preempting it. On a
    2-core machine this raised throughput from ~28 to ~30 fps at 30 Hz input (see README, Figures).
    With fewer than 2 usable CPUs, or mode 'none', nothing is pinned.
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
    args += ["-r", f"camera/image_raw:={opts.image_topic}", "-r", f"camera/camera_info:={opts.camera_info_topic}"]
    if opts.namespace:
        args += ["-r", f"__ns:={opts.namespace}"]
    for k, v in opts.node_params(node).items():
        args += ["-p", f"{k}:={v}"]
    return args


def child_env(opts: PipelineOptions) -> dict[str, str]:
    env = dict(os.environ)
    try:
        from .transport import ros_env

        env = ros_env(use_profile=opts.use_profile)
    except ImportError:  # pragma: no cover - transport.py ships with the package
        pass
    env.setdefault("PYTHONUNBUFFERED", "1")
    # Four processes share the CPU: one BLAS/OpenMP thread each, so idle pools do not spin on cores
    # that another stage needs (a user's own setting wins).
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env.setdefault(var, "1")
    return env


class ProcessPipeline:
    """The four nodes as separate processes, or (``composed``) one ``ego2hands run --composed`` process;
    ``stop()`` sends SIGINT, then kills stragglers. ``procs`` maps node names (or 'composed') to processes."""

    def __init__(self, opts: PipelineOptions = PipelineOptions(), log_dir: "Path | None" = None,
                 nodes: tuple[str, ...] = NODES, composed: bool = False):
        self.opts = opts
        self.procs: dict[str, subprocess.Popen] = {}
        self.log_dir = log_dir
        self.nodes = nodes
        self.composed = composed
        self._logs = []
        self.affinity = cpu_plan(opts.cpu_affinity)

    def start(self) -> "ProcessPipeline":
        env = child_env(self.opts)
        if self.composed:
            self.start_composed(env)
        else:
            for node in self.nodes:
                self.start_node(node, env)
        return self

    def start_node(self, node: str, env: "dict | None" = None) -> subprocess.Popen:
        cmd = [sys.executable, "-m", f"ego2hands_ros.nodes.{node}", *ros_args(node, self.opts)]
        return self._spawn(node, cmd, env, self.affinity.get(node))

    def start_composed(self, env: "dict | None" = None) -> subprocess.Popen:
        """All four nodes in one process, with the same parameters, remaps and transport settings."""
        o = self.opts
        cmd = [sys.executable, "-m", "ego2hands_ros.cli.main", "run", "--composed", "--log-level", o.log_level,
               "--image-topic", o.image_topic, "--camera-info-topic", o.camera_info_topic]
        if o.namespace:
            cmd += ["--namespace", o.namespace]
        if not o.use_profile:
            cmd.append("--no-dds-profile")
        for node in NODES:
            cmd += [arg for k, v in o.node_params(node).items() for arg in ("-p", f"{node}:{k}:={v}")]
        return self._spawn("composed", cmd, env, None)

    def _spawn(self, name: str, cmd: list[str], env: "dict | None", cpus: "set[int] | None") -> subprocess.Popen:
        env = env or child_env(self.opts)
        # Set in the child before exec, so every thread it ever starts inherits it.
        pre = (lambda: os.sched_setaffinity(0, cpus)) if cpus else None
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            out = open(self.log_dir / f"{name}.log", "ab")
            self._logs.append(out)
            p = subprocess.Popen(cmd, env=env, stdout=out, stderr=subprocess.STDOUT, preexec_fn=pre)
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

    def __enter__(self) -> "ProcessPipeline":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def run_composed(opts: PipelineOptions, args: "list[str] | None" = None, ready=None, stop_event=None,
                 executor: str = "single") -> None:
    """All four nodes in this process on one executor (same parameters and remaps).

    Each node's inference runs on its own worker thread either way. ``executor='multi'`` uses rclpy's
    MultiThreadedExecutor for the callbacks too; on the 2-core bench it was 3-15 fps against ~28 fps for
    the default 'single', because its spin loop busy-waits in Python and starves the workers of the GIL.

    Parameter files and remaps are applied through a shared ``--ros-args`` list; per-node ``-p``
    overrides use the ``node:param:=value`` form of ROS 2 parameter arguments.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor

    from .nodes.canonical3d_node import Canonical3DNode
    from .nodes.manofit_node import ManoFitNode
    from .nodes.pose2d_node import Pose2DNode
    from .nodes.segmentation_node import SegmentationNode

    classes = {"segmentation_node": SegmentationNode, "pose2d_node": Pose2DNode,
               "canonical3d_node": Canonical3DNode, "manofit_node": ManoFitNode}
    cli = ["--ros-args", "--log-level", opts.log_level]
    for node in NODES:
        yaml = config_dir() / f"{node}.yaml"
        if yaml.is_file():
            cli += ["--params-file", str(yaml)]
        for k, v in opts.node_params(node).items():
            cli += ["-p", f"{node}:{k}:={v}"]
    cli += ["-r", f"camera/image_raw:={opts.image_topic}", "-r", f"camera/camera_info:={opts.camera_info_topic}"]
    if opts.namespace:
        cli += ["-r", f"__ns:={opts.namespace}"]
    context = rclpy.Context()
    rclpy.init(args=[sys.argv[0], *cli, *(args or [])], context=context)
    nodes = []
    try:
        nodes = [classes[n](context=context) for n in NODES]
        # Callbacks only queue work for each node's worker thread, so one executor thread serves all four
        # nodes; rclpy's MultiThreadedExecutor spin loop busy-waits in Python (profiled: half the
        # process's samples) and starves the workers of the GIL.
        if executor not in ("single", "multi"):
            raise ValueError(f"executor must be 'single' or 'multi', got {executor!r}")
        ex = SingleThreadedExecutor(context=context) if executor == "single" else \
            MultiThreadedExecutor(num_threads=4, context=context)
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
