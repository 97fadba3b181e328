# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""ego2hands bench manofit: bad arguments are one clear error; a tiny real run prints the JSON."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _cli(*args: str, timeout: float) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.run(
        [sys.executable, "-m", "ego2hands_ros.cli.main", "bench", "manofit", *args],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.mark.parametrize(
    "args, what",
    [
        (("--frames", "0"), "--frames must be >= 1"),
        (("--sequences", "-2"), "--sequences must be >= 1"),
        (("--sigma-px", "-1"), "--sigma-px must be finite"),
        (("--sigma-px", "nan"), "--sigma-px must be finite"),
        (("--sigma-3d", "inf"), "--sigma-3d must be finite"),  # the CLI's own check, for all
        (("--sigma-3d", "-1"), "--sigma-3d and --rot-3d-deg"),
        (("--threads", "0"), "--threads must be >= 1"),
        (("--adam-frames", "-1"), "--adam-frames must be >= 0"),
    ],
)
def test_bad_arguments_are_one_error_line(args: tuple, what: str) -> None:
    r = _cli(*args, timeout=120)
    assert r.returncode == 1, r.stdout
    assert r.stderr.strip().splitlines()[-1].startswith("error: ") and what in r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.slow
def test_tiny_run_json() -> None:
    r = _cli(
        "--json",
        "--frames",
        "4",
        "--sequences",
        "1",
        "--adam-frames",
        "2",
        "--sigma-px",
        "4",
        "--conversion-frames",
        "1",
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    for key in (
        "fast_ms_per_frame",
        "fast_epe_cm",
        "adam_converged_ms_per_frame",
        "adam_converged_epe_cm",
        "fast_hand_fits_per_s",
        "fast_true_shape_epe_cm",
        "fast_true_proportions_epe_cm",
        "speedup_vs_converged",
        "adam_public_epe_cm",
        "size_floor_epe_cm",
        "size_floor_expected_epe_cm",
        "fast_true_shape_size_blind_epe_cm",
        "fast_true_shape_size_blind_ratio",
    ):
        assert isinstance(out[key], float) and math.isfinite(out[key]), key
    lv = out["levels"]["4"]
    assert lv["fast"]["frames"] == 4 and lv["fast"]["excluded_from_timing"] == 0
    assert lv["adam_converged"]["frames"] == 2 and lv["fast_on_adam_frames"]["frames"] == 2
    # the converged reference costs far more than the tracker it is compared with
    assert out["speedup_vs_converged"] > 10
    # the floor is 1-3 cm at 35-60 cm (a 2-6 % size error over the prior)
    assert 1.0 < out["size_floor_expected_epe_cm"] < 3.0
    assert 2.0 < lv["size_floor"]["expected_size_error_abs_pct"] < 6.0
    assert set(out["targets"]) >= {">= 200x faster than converged adam", ">= 500 hand-fits/s"}
