"""ego2hands bench pipeline: a bad --bag is one clear error; a tiny real run prints the documented JSON."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _cli(*args: str, timeout: float) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.run([sys.executable, "-m", "ego2hands_ros.cli.main", "bench", "pipeline", *args], cwd=REPO,
                          env=env, capture_output=True, text=True, timeout=timeout)


def test_missing_bag_is_one_error_line(tmp_path: Path) -> None:
    r = _cli("--bag", str(tmp_path / "nope"), "--quick", timeout=60)
    assert r.returncode == 1
    assert r.stderr.strip().splitlines()[-1].startswith("error: bag ")
    assert "Traceback" not in r.stderr


def test_bad_rate_rejected() -> None:
    r = _cli("--rate", "0", timeout=60)
    assert r.returncode == 1 and "--rate must be > 0" in r.stderr


@pytest.mark.slow
@pytest.mark.ros
def test_tiny_run_json(request) -> None:
    from ego2hands_ros.bench.pipeline import sample_bag_path

    if not sample_bag_path().is_dir():
        request.getfixturevalue("footage")  # the fallback input hands.jpg; skips without ../shared
    r = _cli("--quick", "--seconds", "2", "--frames", "5", "--no-composed", "--no-mediapipe", "--json", timeout=240)
    assert r.returncode == 0, r.stderr[-2000:]
    res = json.loads(r.stdout[r.stdout.index("{"):])
    for key in ("fps", "latency_p50_ms", "latency_p95_ms", "composed_fps", "mediapipe_fps", "drops", "stages_ms",
                "input", "load_average", "ratio_fps_mediapipe"):
        assert key in res
    assert res["composed_fps"] is None and res["mediapipe_fps"] is None  # skipped modes
    assert res["sent"] > 0 and 0 <= res["drops"] <= res["sent"]
    assert res["fps"] > 0  # tracks came back through all four processes
    assert 0 < res["latency_p50_ms"] <= res["latency_p95_ms"]
    assert set(res["stages_ms"]) >= {"segmentation_node", "manofit_node"}
