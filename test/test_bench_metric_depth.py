# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands bench metric-depth`` on two real hands of ge2019_dev (skipped without ../shared)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest


def test_metric_depth_rows(shared_dir: Path, tmp_path: Path) -> None:
    data = shared_dir / "realdata3d" / "ge2019_dev"
    if not (data / "annotations.json").is_file():
        pytest.skip(f"{data} is absent")
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "ego2hands_ros.cli.main",
            "bench",
            "metric-depth",
            "--data",
            str(data),
            "--every",
            "145",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    d = json.loads(out.stdout.strip().splitlines()[-1])
    assert d["hands"] == 2 and d["found"] >= 1
    rows = {(r["input"], r["oracle"]): r for r in d["rows"]}
    assert len(rows) == 16 and all(r["fitted"] == d["found"] for r in rows.values())
    # every figure is a real, plausible error: millimetres to centimetres, not 0, not metres
    for r in rows.values():
        assert 1.0 < r["rel_mpjpe_mm"] < 60.0 and 1.0 < r["cs_mpjpe_mm"] < 200.0, r
    # the ground-truth 3D input beats none, and every oracle on top of it helps the joints
    none, gt = rows[("none", "-")]["rel_mpjpe_mm"], rows[("gt", "-")]["rel_mpjpe_mm"]
    assert gt < none and rows[("gt", "2D + skeleton")]["rel_mpjpe_mm"] < gt


def test_metric_depth_bad_folder(tmp_path: Path) -> None:
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "ego2hands_ros.cli.main",
            "bench",
            "metric-depth",
            "--data",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 1 and out.stderr.strip().splitlines()[-1].startswith("error: ")
