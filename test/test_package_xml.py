# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""package.xml declares every ROS package the code imports; third-party imports are declared too.

Every third-party import has either a rosdep key in package.xml or a pinned line in the
requirements files.
"""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SOURCES = [
    *sorted((REPO / "ego2hands_ros").rglob("*.py")),
    *sorted((REPO / "launch").glob("*.py")),
]
ROS_MODULES = {"rclpy", "launch", "launch_ros", "ament_index_python"}
#: import name -> rosdep key (rosdistro rosdep/python.yaml)
ROSDEP = {
    "numpy": "python3-numpy",
    "cv2": "python3-opencv",
    "yaml": "python3-yaml",
    "scipy": "python3-scipy",
    "matplotlib": "python3-matplotlib",
    "tqdm": "python3-tqdm",
    "torch": "python3-torch",
}
#: import name -> PyPI distribution (no rosdep key): must be pinned in requirements*.txt
PYPI = {
    "timm": "timm",
    "mediapipe": "mediapipe",
    "mcap": "mcap",
    "mcap_ros2": "mcap-ros2-support",
    "rosbags": "rosbags",
    "torchvision": "torchvision",
    "foxglove": "foxglove-sdk",
    "flask": "flask",
    "werkzeug": "flask",
    "ray": "ray",
    "websocket": "websocket-client",
}


def _imports() -> dict[str, set[str]]:
    """Top-level module -> files that import it (absolute imports only)."""
    out: dict[str, set[str]] = {}
    for path in SOURCES:
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            for n in names:
                out.setdefault(n.split(".")[0], set()).add(str(path.relative_to(REPO)))
    return out


def _manifest():
    catkin_pkg = pytest.importorskip("catkin_pkg.package")
    pkg = catkin_pkg.parse_package(str(REPO / "package.xml"))
    pkg.validate()
    return pkg


def test_every_ros_import_is_a_dependency() -> None:
    pkg = _manifest()
    declared = {d.name for d in pkg.build_depends + pkg.exec_depends}
    ros = {m for m in _imports() if m in ROS_MODULES or m.endswith(("_msgs", "_interfaces"))}
    missing = {m: sorted(_imports()[m])[:3] for m in ros - declared}
    assert not missing, f"imported but not in package.xml: {missing}"


def test_every_third_party_import_is_declared() -> None:
    pkg = _manifest()
    declared = {d.name for d in pkg.exec_depends}
    pinned = set()
    for req in REPO.glob("requirements*.txt"):
        for line in req.read_text().splitlines():
            m = re.match(r"^([A-Za-z0-9_.\-]+)(\[[^\]]*\])?==", line.strip())
            if m:
                pinned.add(m.group(1).lower())
    stdlib = set(sys.stdlib_module_names) | {"ego2hands_ros", "ego2hands_msgs", "__future__"}
    ros = {m for m in _imports() if m in ROS_MODULES or m.endswith(("_msgs", "_interfaces"))}
    problems = {}
    for mod, files in _imports().items():
        if mod in stdlib or mod in ros:
            continue
        if mod in ROSDEP:
            if ROSDEP[mod] not in declared:
                problems[mod] = f"rosdep key {ROSDEP[mod]} missing from package.xml"
        elif mod in PYPI:
            if PYPI[mod].lower() not in pinned:
                problems[mod] = f"{PYPI[mod]} not pinned in requirements*.txt"
        else:
            problems[mod] = (
                f"unknown third-party import (in {sorted(files)[:2]}): add it to this test's "
                "tables"
            )
    assert not problems, problems
