# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""`bag record` under faults, as real processes: SIGKILL mid-recording, and a disk that fills.

Killed with SIGKILL, the bag is rebuilt by `bag recover`, losing at most the last flush interval; a
disk that fills while recording gives a clear error, the bag so far finalised and readable.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

import pytest

pytest.importorskip("rclpy")
pytestmark = [pytest.mark.ros, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "bags" / "sample"
CAMERA = ("/camera/image_raw", "/camera/camera_info")


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "ego2hands_ros.cli.main", *args]


def _start_recorder(out: Path, ready: Path, *extra: str) -> subprocess.Popen:
    cmd = _cli("bag", "record", "-o", str(out), *CAMERA, "--ready-file", str(ready), *extra)
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_file(p: Path, proc: subprocess.Popen, timeout: float = 60) -> None:
    deadline = time.monotonic() + timeout
    while not p.exists():
        assert proc.poll() is None, proc.communicate()[1]
        assert time.monotonic() < deadline, f"{p} never appeared"
        time.sleep(0.05)


def _player(bag: Path) -> subprocess.Popen:
    return subprocess.Popen(
        _cli("bag", "play", str(bag), "--loop", "--topics", *CAMERA),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def _stop(p: subprocess.Popen | None) -> None:
    if p is not None and p.poll() is None:
        p.send_signal(signal.SIGINT)
        try:
            p.wait(15)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(5)


@pytest.fixture(scope="module")
def camera_bag() -> Path:
    if not SAMPLE.is_dir():
        pytest.skip("bags/sample is absent")
    return SAMPLE


def test_sigkilled_recorder_is_recovered(camera_bag: Path, tmp_path: Path) -> None:
    from ego2hands_ros.bags import BagReader

    out, ready = tmp_path / "rec", tmp_path / "ready"
    flush_s = 0.5
    play = _player(camera_bag)  # the recorder subscribes once the topics exist
    rec = _start_recorder(out, ready, "--flush-interval", str(flush_s))
    try:
        _wait_file(ready, rec)
        time.sleep(4.0)
        assert rec.poll() is None
        killed_ns = time.time_ns()
        rec.send_signal(signal.SIGKILL)
        rec.wait(10)
    finally:
        _stop(play)
        if rec.poll() is None:
            rec.kill()
    partial = tmp_path / "rec.partial"
    assert partial.is_dir() and not out.exists()
    info = subprocess.run(
        _cli("bag", "info", str(partial)), capture_output=True, text=True, timeout=60
    )
    assert info.returncode == 1 and "ego2hands bag recover" in info.stderr, info.stderr
    res = subprocess.run(
        _cli("bag", "recover", str(partial)), capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 0, res.stderr
    print(res.stdout)
    r = BagReader(out)
    assert set(r.topics) == set(CAMERA)
    n_img = r.topics["/camera/image_raw"].count
    assert n_img >= 30, f"only {n_img} images in ~4 s of a 30 Hz bag"
    # what was lost is at most the last flush interval (plus the loop's slack)
    lost_s = (killed_ns - r.end_ns) / 1e9
    assert lost_s < flush_s + 1.0, f"the recovered bag ends {lost_s:.2f} s before the kill"
    # every recovered message decodes (nothing half-written slipped through)
    assert sum(1 for _ in r.decoded()) == r.message_count


def test_full_disk_during_record(
    camera_bag: Path, tmp_path: Path, small_tmpfs: Callable[[str], Path]
) -> None:
    """A 4 MiB tmpfs fills within a second or two of 640x480 images: exit 1, one `error:` line.

    The line names the full disk; the bag so far is finalised under its name and each message
    reads.
    """
    from ego2hands_ros.bags import BagReader

    disk = small_tmpfs("4m")
    out, ready = disk / "rec", tmp_path / "ready"
    play = _player(camera_bag)
    rec = _start_recorder(out, ready)
    try:
        _, err = rec.communicate(timeout=120)
    finally:
        _stop(play)
        if rec.poll() is None:
            rec.kill()
    assert rec.returncode == 1, err
    assert "Traceback" not in err, err
    errors = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1 and "disk full" in errors[0], err
    print(errors[0])
    assert out.is_dir() and not (disk / "rec.partial").exists()
    r = BagReader(out)
    assert r.topics["/camera/image_raw"].count >= 1
    assert sum(1 for _ in r.decoded()) == r.message_count
    assert f"holds the {r.message_count} messages" in errors[0]
