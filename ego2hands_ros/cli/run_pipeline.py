# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands run [--composed]``: start the four pipeline nodes from a pip install (no launch).

The launch arguments are :data:`ego2hands_ros.launcher.LAUNCH_ARGUMENTS` (the same as
launch/ego2hands.launch.py); ``--foxglove`` adds the live view server.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..launcher import PipelineOptions

HELP = "start the four pipeline nodes (separate processes, or --composed in one process)"


def _param(text: str) -> tuple[str, str, str]:
    import argparse

    try:
        node, rest = text.split(":", 1)
        name, value = rest.split(":=", 1)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"expected NODE:NAME:=VALUE, got {text!r}") from err
    return node, name, value


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..launcher import LAUNCH_ARGUMENTS

    for a in LAUNCH_ARGUMENTS:  # the launch file's arguments, as --kebab-case options
        flag = "--" + a.name.replace("_", "-")
        if a.choices == ("true", "false"):
            p.add_argument(flag, action="store_true", help=a.description)
        else:
            p.add_argument(flag, default=a.default, choices=a.choices or None, help=a.description)
    p.add_argument(
        "-p",
        "--param",
        type=_param,
        action="append",
        default=[],
        metavar="NODE:NAME:=VALUE",
        help="override a parameter, e.g. manofit_node:solver:=adam",
    )
    p.add_argument("--no-dds-profile", action="store_true", help="the same as --dds-profile none")
    p.add_argument(
        "--executor",
        choices=("single", "multi"),
        default="single",
        help="--composed: executor for the callbacks (inference always runs on per-node worker "
        "threads); 'multi' = rclpy's MultiThreadedExecutor, measured much slower",
    )
    p.add_argument(
        "--cpu-affinity",
        choices=("auto", "none"),
        default="auto",
        help="auto (default): segmentation_node gets a CPU of its own (processes mode only)",
    )
    p.add_argument(
        "--foxglove",
        action="store_true",
        help="serve the annotated image, the 3D hands and the tracks to the Foxglove app "
        "(foxglove-sdk WebSocket server; layout: config/foxglove_layout.json)",
    )
    p.add_argument(
        "--foxglove-host",
        default="127.0.0.1",
        help="address the Foxglove server listens on " "(0.0.0.0: every interface)",
    )
    p.add_argument(
        "--foxglove-port", type=int, default=8765, help="Foxglove WebSocket port (default 8765)"
    )


def options(args: argparse.Namespace) -> PipelineOptions:
    from ..core.errors import InputError
    from ..launcher import LAUNCH_ARGUMENTS, NODES, options_from_launch_arguments

    params: dict[str, dict[str, str]] = {}
    for node, name, value in args.param:
        if node not in NODES:
            raise InputError(f"unknown node {node!r} in --param (nodes: {', '.join(NODES)})")
        params.setdefault(node, {})[name] = value
    values = {}
    for a in LAUNCH_ARGUMENTS:
        v = getattr(args, a.name)
        values[a.name] = ("true" if v else "false") if isinstance(v, bool) else v
    if args.no_dds_profile:
        values["dds_profile"] = "none"
    return options_from_launch_arguments(values, params, cpu_affinity=args.cpu_affinity)


def run(args: argparse.Namespace) -> int:
    opts = options(args)
    bridge = _start_foxglove(args, opts) if args.foxglove else None
    try:
        return _run(args, opts)
    finally:
        if bridge is not None:
            bridge.close()
            bridge.view.close()


def _start_foxglove(args, opts):
    """Start the Foxglove server + the rclpy node feeding it (in this process, its own context)."""
    import os

    from ..foxglove_view import FoxgloveBridge, FoxgloveView
    from ..launcher import child_env

    os.environ.update(child_env(opts))  # the same DDS profile as the nodes
    view = FoxgloveView(args.foxglove_host, args.foxglove_port)
    print(
        f"Foxglove: connect the app to ws://{args.foxglove_host}:{view.port} "
        "(layout: config/foxglove_layout.json)",
        flush=True,
    )
    return FoxgloveBridge(view, namespace=opts.namespace)


def _run(args, opts) -> int:
    import os
    import signal
    import time

    from ..launcher import ProcessPipeline, child_env, run_composed

    if opts.composed:
        os.environ.update(child_env(opts))
        run_composed(opts, executor=args.executor)
        return 0
    pipe = ProcessPipeline(opts).start()
    stop = {"flag": False}
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stop.update(flag=True))
    try:
        while not stop["flag"]:
            dead = pipe.failed()
            if dead:
                print(f"error: node(s) exited: {dead}")
                return 1
            time.sleep(0.2)
    finally:
        pipe.stop()
    return 0
