# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""The core library must not depend on ROS: no rclpy or generated-message imports under core/."""

from __future__ import annotations

import ast
from pathlib import Path

CORE = Path(__file__).resolve().parents[1] / "ego2hands_ros" / "core"
FORBIDDEN = (
    "rclpy",
    "ego2hands_msgs",
    "sensor_msgs",
    "std_msgs",
    "geometry_msgs",
    "visualization_msgs",
)


def test_core_imports_no_ros() -> None:
    offenders = []
    files = list(CORE.rglob("*.py"))
    assert files, "core package not found"
    for path in files:
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            offenders += [
                f"{path.relative_to(CORE)}: {n}" for n in names if n.split(".")[0] in FORBIDDEN
            ]
    assert not offenders, offenders
