# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Entry point of the ``ego2hands`` command.

Subcommands live in their own modules and are imported only when used, so that ``ego2hands bag
info`` does not pay for importing torch. Each command module exposes::

    HELP: str                                # one line for --help
    def add_arguments(parser) -> None        # fill an argparse parser
    def run(args) -> int                     # do the work, return the exit code

Errors derived from :class:`~ego2hands_ros.core.errors.Ego2HandsError` (and OSError) are printed as
one ``error: ...`` line with exit code 1; argument errors exit with 2 (argparse's convention).
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import sys
from typing import Sequence

# (group, command) -> module. A command of None is a group-less top-level command.
COMMANDS: dict[str, dict[str | None, str]] = {
    "bag": {
        "info": "ego2hands_ros.cli.bag_info",
        "play": "ego2hands_ros.cli.bag_play",
        "record": "ego2hands_ros.cli.bag_record",
        "recover": "ego2hands_ros.cli.bag_recover",
        "from-video": "ego2hands_ros.cli.bag_from_video",
        "from-images": "ego2hands_ros.cli.bag_from_images",
    },
    "bench": {
        "transport": "ego2hands_ros.bench.transport",
        "manofit": "ego2hands_ros.bench.manofit",
        "metric-depth": "ego2hands_ros.bench.metric_depth",
        "vision": "ego2hands_ros.bench.vision",
        "pipeline": "ego2hands_ros.bench.pipeline",
        "fuzz": "ego2hands_ros.bench.fuzz",
        "soak": "ego2hands_ros.bench.soak",
    },
    "fit": {None: "ego2hands_ros.cli.fit"},
    "calibrate": {"offsets": "ego2hands_ros.cli.calibrate_offsets"},
    "convert": {None: "ego2hands_ros.cli.convert"},
    "annotate": {None: "ego2hands_ros.cli.annotate"},
    "synth": {
        "bag": "ego2hands_ros.cli.synth_bag",
    },
    "train": {
        "canonical3d": "ego2hands_ros.cli.train_canonical3d",
        "segmentation": "ego2hands_ros.cli.train_segmentation",
        "pose2d": "ego2hands_ros.cli.train_pose2d",
    },
    "eval": {
        "canonical3d": "ego2hands_ros.cli.eval_canonical3d",
        "pose2d": "ego2hands_ros.cli.eval_pose2d",
        "bag": "ego2hands_ros.cli.eval_bag",
        "conversion": "ego2hands_ros.cli.eval_conversion",
        "stage3-input": "ego2hands_ros.cli.eval_stage3_input",
        "video": "ego2hands_ros.cli.eval_video",
        "real3d": "ego2hands_ros.cli.eval_real3d",
    },
    "run": {None: "ego2hands_ros.cli.run_pipeline"},
    "demo": {None: "ego2hands_ros.cli.demo"},
}

GROUP_HELP = {
    "bag": "inspect, play, record and create MCAP bags",
    "bench": "benchmarks (medians; compare ratios from the same run)",
    "fit": "fit the hand model to 2D (+ optional 3D canonical) keypoints",
    "calibrate": "calibrate the hand model to a keypoint source from real frames",
    "convert": (
        "2D->3D conversion of a COCO keypoint file with acceptance and a review sheet (Ray)"
    ),
    "annotate": "the annotation tool: a local web page to place joints, pose and fit hands, and "
    "save",
    "synth": "synthetic MANO3DHands data",
    "train": "train networks",
    "eval": "evaluate stages and bags against ground truth, and tracking stability on any clip",
    "run": "start the four pipeline nodes",
    "demo": "the main job: sample bag -> four nodes -> recorded outputs, summary and evaluation "
    "report",
}


def _module_available(path: str) -> bool:
    return importlib.util.find_spec(path) is not None


def _load(path: str):
    return importlib.import_module(path)


def build_parser(
    commands: dict[str, dict[str | None, str]] | None = None,
) -> argparse.ArgumentParser:
    """Build the full parser; only the modules of the chosen subcommand get imported later."""
    commands = COMMANDS if commands is None else commands
    from .. import __version__

    parser = argparse.ArgumentParser(
        prog="ego2hands", description="ego2hands_ros: two-hand 3D pose tracking"
    )
    parser.add_argument("--version", action="version", version=f"ego2hands_ros {__version__}")
    groups = parser.add_subparsers(dest="group", metavar="COMMAND")
    argv = sys.argv[1:]
    for group, entries in commands.items():
        if None in entries:
            mod_path = entries[None]
            if not _module_available(mod_path):
                continue
            sub = groups.add_parser(
                group, help=GROUP_HELP.get(group, ""), description=GROUP_HELP.get(group)
            )
            # Only import the module (and fill the parser) when this command is the one being run.
            if argv[:1] == [group]:
                _load(mod_path).add_arguments(sub)
            sub.set_defaults(_module=mod_path)
            continue
        available = {name: p for name, p in entries.items() if _module_available(p)}
        if not available:
            continue
        gparser = groups.add_parser(
            group, help=GROUP_HELP.get(group, ""), description=GROUP_HELP.get(group)
        )
        cmds = gparser.add_subparsers(dest="command", metavar="SUBCOMMAND")
        cmds.required = True
        for name, mod_path in available.items():
            if argv[:2] == [group, name]:
                mod = _load(mod_path)
                sub = cmds.add_parser(
                    name, help=getattr(mod, "HELP", ""), description=getattr(mod, "HELP", None)
                )
                mod.add_arguments(sub)
            else:
                sub = cmds.add_parser(name, help="")
            sub.set_defaults(_module=mod_path)
    return parser


def _non_finite_option(args: argparse.Namespace) -> str | None:
    """Name the first option given as NaN or infinity, if any.

    argparse's ``type=float`` accepts ``nan`` and ``inf``, and a NaN passes every ``x <= 0`` check
    the commands make (``--rate nan`` played a bag at no rate at all). No option of this CLI has a
    meaning for a non-finite number, so they are refused here, once for every command.
    """
    for name, value in vars(args).items():
        values = value if isinstance(value, (list, tuple)) else [value]
        if any(isinstance(v, float) and not math.isfinite(v) for v in values):
            return "--" + name.replace("_", "-")
    return None


def main(argv: Sequence[str] | None = None) -> int:
    from ..core.errors import Ego2HandsError

    if argv is not None:
        sys.argv = [sys.argv[0], *argv]
    parser = build_parser()
    args = parser.parse_args(sys.argv[1:])
    if not getattr(args, "_module", None):
        parser.print_help()
        return 2
    bad = _non_finite_option(args)
    if bad:
        print(f"error: {bad} must be finite (not NaN or infinity)", file=sys.stderr)
        return 1
    try:
        return int(_load(args._module).run(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except (Ego2HandsError, OSError) as err:
        msg = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        print(f"error: {msg}", file=sys.stderr)
        if os.environ.get("EGO2HANDS_DEBUG"):
            raise
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
