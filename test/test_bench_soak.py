# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""bench soak: the trend arithmetic, and a half-minute run of the real pipeline."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from ego2hands_ros.bench.soak import SoakConfig, summarise, trend


def test_trend_of_a_flat_and_a_growing_series() -> None:
    t = [60.0 * k for k in range(11)]  # 10 minutes
    slope, pct = trend(t, [200.0] * 11)
    assert slope == pytest.approx(0.0, abs=1e-9) and pct == pytest.approx(0.0, abs=1e-9)
    slope, pct = trend(t, [200.0 + 2.0 * k for k in range(11)])  # +2 MB per minute
    assert slope == pytest.approx(2.0) and pct == pytest.approx(10.0)
    assert trend([0.0, 1.0], [1.0, 2.0]) is None  # too few points


def test_summary_flags_growth_beyond_the_target() -> None:
    samples = [
        {
            "t_s": 10.0 * k,
            "sent": 300,
            "drops": 3,
            "latency_p50_ms": 50.0,
            "rss_mb": {"a": 100.0, "b": 100.0 + 1.0 * k},
        }
        for k in range(20)
    ]
    s = summarise(samples, ("a", "b"), SoakConfig(warmup_s=0.0))
    assert s["nodes"]["a"]["change_pct"] == pytest.approx(0.0, abs=1e-6)
    assert s["nodes"]["b"]["change_pct"] == pytest.approx(19.0)
    assert s["memory_flat"] is False
    assert s["drop_pct"] == pytest.approx(1.0) and s["latency_p50_ms"] == 50.0
    assert np.isclose(s["drops_per_window_slope_per_min"], 0.0)


@pytest.mark.slow
@pytest.mark.ros
def test_short_soak_run() -> None:
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "ego2hands_ros.cli.main",
            "bench",
            "soak",
            "--minutes",
            "0.5",
            "--sample-s",
            "5",
            "--warmup-s",
            "0",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    res = json.loads(r.stdout)
    assert len(res["samples"]) >= 4
    for node, d in res["nodes"].items():
        assert d["rss_first_mb"] > 50, (node, d)  # a python process with rclpy + torch / MediaPipe
        assert d["change_pct"] is not None
    assert res["sent"] > 0 and 0 <= res["drops"] < res["sent"], res
    assert res["latency_p50_ms"] is not None and res["latency_p50_ms"] > 0
