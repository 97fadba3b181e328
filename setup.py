# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Install ego2hands_ros (ament_python layout) and build its ego2hands_msgs interfaces.

On a pip install (``make setup`` runs ``pip install --no-build-isolation -e .``) the ``build_py``
step also builds ``msg_defs/`` -- a normal ament_cmake interface package -- with CMake and installs
the generated Python package into site-packages and its libraries and share/ files into the
environment's lib/ and share/, where the ROS wheels' bootstrapper finds them at run time (no
environment variables needed). The step is skipped when EGO2HANDS_SKIP_MSGS=1 is set or when
another prefix on AMENT_PREFIX_PATH already provides ego2hands_msgs (a colcon workspace, which
builds msg_defs/ as a package of its own), and it refuses to run outside a virtual environment (it
would write into a system Python's /usr).

colcon: the repository root is not a colcon package (``colcon.pkg`` gives it a type and no name, so
colcon's crawl looks further down); ``ros/ego2hands_ros/`` is the ament_python package, a view of
this root through symlinks (this file, setup.cfg, package.xml, resource/, config/, launch/,
ego2hands_ros/), and ``msg_defs/`` is ego2hands_msgs. See docs/ros.md.
"""

from __future__ import annotations

import glob
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path
from typing import Callable

from setuptools import find_packages, setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent
PACKAGE = "ego2hands_ros"


STAMP = ".ego2hands_src_stamp"  # in share/<package>/ of what setup.py built


def _msgs_up_to_date(prefix: Path, src: Path, name: str = "ego2hands_msgs") -> bool:
    stamp = prefix / "share" / name / STAMP
    if not stamp.exists():
        return False
    newest = max(p.stat().st_mtime for p in src.rglob("*") if p.is_file())
    return stamp.stat().st_mtime >= newest and (prefix / "share" / name / "package.xml").exists()


def build_messages(
    prefix: Path,
    log: Callable[[str], object] = print,
    src: Path = HERE / "msg_defs",
    name: str = "ego2hands_msgs",
) -> None:
    """Configure, build and install an interface package (default msg_defs/) into ``prefix``."""
    if _msgs_up_to_date(prefix, src, name):
        log(f"{name}: up to date")
        return
    cmake = shutil.which(
        "cmake", path=str(Path(sys.executable).parent) + os.pathsep + os.environ.get("PATH", "")
    )
    if cmake is None:
        raise RuntimeError(
            "cmake not found: install it (pip install cmake) before building ego2hands_msgs"
        )
    import numpy

    py_inc = sysconfig.get_paths()["include"]
    inc_dirs = f"{py_inc};{numpy.get_include()}"
    env = dict(os.environ)
    for var in ("AMENT_PREFIX_PATH", "CMAKE_PREFIX_PATH"):
        env[var] = os.pathsep.join(p for p in (str(prefix), env.get(var, "")) if p)
    jobs = str(max(1, min(4, os.cpu_count() or 1)))
    with tempfile.TemporaryDirectory(prefix=f"{name}_build_") as build:
        steps = [
            [
                cmake,
                "-S",
                str(src),
                "-B",
                build,
                f"-DCMAKE_INSTALL_PREFIX={prefix}",
                f"-DPython3_EXECUTABLE={sys.executable}",
                f"-DE2H_PYTHON_INCLUDE_DIRS={inc_dirs}",
                "-DBUILD_TESTING=OFF",
                "-DCMAKE_BUILD_TYPE=Release",
            ],
            [cmake, "--build", build, "-j", jobs],
            [cmake, "--install", build],
        ]
        for cmd in steps:
            log(f"{name}: " + " ".join(cmd[:3]))
            proc = subprocess.run(
                cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
            )
            if proc.returncode != 0:
                sys.stderr.write(proc.stdout[-8000:])
                raise RuntimeError(f"building {name} failed at: {' '.join(cmd)}")
    (prefix / "share" / name / STAMP).touch()


def _msgs_from_workspace() -> bool:
    """Tell whether another prefix on AMENT_PREFIX_PATH already provides ego2hands_msgs.

    A colcon workspace builds msg_defs/ as its own package before this one: then this build must
    not build it again.
    """
    here = Path(sys.prefix).resolve()
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if (
            prefix
            and Path(prefix).resolve() != here
            and (Path(prefix) / "share" / "ego2hands_msgs" / "package.xml").is_file()
        ):
            return True
    return False


def tf2_msgs_needed(prefix: Path) -> bool:
    """Tell whether to build tf2_msgs: none is importable (no pip wheel) or the one there is ours.

    A tf2_msgs from anywhere else (a ROS install, a workspace) is never shadowed.
    """
    import importlib.util

    if (prefix / "share" / "tf2_msgs" / STAMP).exists():
        return True  # built by this setup.py before: keep it up to date
    try:
        found = importlib.util.find_spec("tf2_msgs") is not None
    except (ImportError, ValueError):
        found = False
    others = [
        p
        for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)
        if p and (Path(p) / "share" / "tf2_msgs" / "package.xml").is_file()
    ]
    return not found and not others


def _in_virtualenv() -> bool:
    return sys.prefix != getattr(sys, "base_prefix", sys.prefix)


class BuildPyWithMessages(build_py):
    def run(self) -> None:
        if not os.environ.get("EGO2HANDS_SKIP_MSGS") and not _msgs_from_workspace():
            if not _in_virtualenv():
                # Never write interface libraries into a system Python's prefix (/usr).
                raise RuntimeError(
                    f"ego2hands_msgs is not installed and {sys.executable} is not a virtual "
                    "environment: "
                    f"refusing to build the messages into {sys.prefix}. In a colcon workspace "
                    "build both "
                    "packages (`colcon build` finds msg_defs/ as ego2hands_msgs); for pip, use a "
                    "venv "
                    "(`make setup`); or set EGO2HANDS_SKIP_MSGS=1 if ego2hands_msgs comes from "
                    "elsewhere."
                )
            log = lambda m: self.announce(m, level=2)  # noqa: E731
            build_messages(Path(sys.prefix), log=log)
            if tf2_msgs_needed(Path(sys.prefix)):
                # /tf for pip installs (TFMessage, upstream's definition: same type hash)
                build_messages(
                    Path(sys.prefix),
                    log=log,
                    src=HERE / "third_party" / "tf2_msgs",
                    name="tf2_msgs",
                )
        super().run()


def _data_files() -> list[tuple[str, list[str]]]:
    share = f"share/{PACKAGE}"
    return [
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (share, ["package.xml"]),
        (
            f"{share}/config",
            sorted(
                glob.glob("config/*.yaml") + glob.glob("config/*.xml") + glob.glob("config/*.json")
            ),
        ),
        (f"{share}/launch", sorted(glob.glob("launch/*.py"))),
    ]


NODES = ["segmentation_node", "pose2d_node", "canonical3d_node", "manofit_node"]

setup(
    name=PACKAGE,
    version="0.1.0",
    description="Two-hand 3D global pose tracking from one RGB camera as ROS 2 nodes "
    "(Ego2HandsPose pipeline)",
    license="Apache-2.0",
    python_requires=">=3.10",
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*"]),
    package_data={PACKAGE: ["weights/*.pt", "weights/*.json", "data/*", "annotate/static/*"]},
    data_files=_data_files(),
    zip_safe=False,
    cmdclass={"build_py": BuildPyWithMessages},
    entry_points={
        "console_scripts": [
            "ego2hands = ego2hands_ros.cli.main:main",
            *[f"{n} = ego2hands_ros.nodes.{n}:main" for n in NODES],
        ],
    },
)
