"""ego2hands run [--composed]."""

from __future__ import annotations

HELP = "start the four pipeline nodes (separate processes, or --composed in one process)"


def _param(text: str) -> tuple[str, str, str]:
    import argparse

    try:
        node, rest = text.split(":", 1)
        name, value = rest.split(":=", 1)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"expected NODE:NAME:=VALUE, got {text!r}") from err
    return node, name, value


def add_arguments(p) -> None:
    p.add_argument("--composed", action="store_true", help="run all nodes in one process (multithreaded executor)")
    p.add_argument("--image-topic", default="/camera/image_raw")
    p.add_argument("--camera-info-topic", default="/camera/camera_info")
    p.add_argument("--image-transport", choices=("raw", "compressed"), default="raw",
                   help="raw: sensor_msgs/Image on the image topic; compressed: sensor_msgs/CompressedImage on "
                        "IMAGE_TOPIC/compressed (image_transport's convention)")
    p.add_argument("--namespace", default="", help="namespace of the nodes and their relative topics")
    p.add_argument("-p", "--param", type=_param, action="append", default=[], metavar="NODE:NAME:=VALUE",
                   help="override a parameter, e.g. manofit_node:solver:=adam")
    p.add_argument("--no-dds-profile", action="store_true", help="do not use config/fastdds.xml")
    p.add_argument("--executor", choices=("single", "multi"), default="single",
                   help="--composed: executor for the callbacks (inference always runs on per-node worker "
                        "threads); 'multi' = rclpy's MultiThreadedExecutor, measured much slower")
    p.add_argument("--cpu-affinity", choices=("auto", "none"), default="auto",
                   help="auto (default): segmentation_node gets a CPU of its own (processes mode only)")
    p.add_argument("--log-level", default="info")


def options(args):
    from ..core.errors import InputError
    from ..launcher import NODES, PipelineOptions

    params: dict[str, dict[str, str]] = {}
    for node, name, value in args.param:
        if node not in NODES:
            raise InputError(f"unknown node {node!r} in --param (nodes: {', '.join(NODES)})")
        params.setdefault(node, {})[name] = value
    return PipelineOptions(image_topic=args.image_topic, camera_info_topic=args.camera_info_topic,
                           namespace=args.namespace, params=params, use_profile=not args.no_dds_profile,
                           log_level=args.log_level, cpu_affinity=args.cpu_affinity,
                           image_transport=args.image_transport)


def run(args) -> int:
    import os
    import signal
    import time

    from ..launcher import ProcessPipeline, child_env, run_composed

    opts = options(args)
    if args.composed:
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
