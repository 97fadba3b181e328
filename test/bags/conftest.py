# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

from __future__ import annotations

import subprocess
import sys


def run_cli(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    """Run the ego2hands command in a subprocess (as a user would)."""
    return subprocess.run(
        [sys.executable, "-m", "ego2hands_ros.cli.main", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )
