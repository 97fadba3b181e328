# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""`bag record` + `bag play` as real processes: 0 lost messages, same stamps, clean SIGINT."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "ego2hands_ros.cli.main", *args]


def _stamps(bag: Path, topic: str) -> list[int]:
    from ego2hands_ros.bags import BagReader
    from ego2hands_ros.msgconv import stamp_ns

    return [stamp_ns(m.header) for raw, m in BagReader(bag).decoded([topic])]


def test_play_then_record_roundtrip(small_bag: Path, tmp_path: Path) -> None:
    out = tmp_path / "recorded"
    ready = tmp_path / "ready"
    rec = subprocess.Popen(
        _cli(
            "bag",
            "record",
            "-o",
            str(out),
            "/camera/image_raw",
            "/camera/camera_info",
            "--ready-file",
            str(ready),
        ),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        play = subprocess.run(
            _cli("bag", "play", str(small_bag), "--wait-for-subscribers", "20", "--rate", "2"),
            capture_output=True,
            text=True,
            timeout=90,
        )
        assert play.returncode == 0, play.stderr
        assert "published 20 messages" in play.stdout
        time.sleep(1.0)
    finally:
        rec.send_signal(signal.SIGINT)
        r_out, r_err = rec.communicate(timeout=30)
    assert rec.returncode == 0, r_err
    assert "wrote" in r_out and out.is_dir() and not (tmp_path / "recorded.partial").exists()
    for topic in ("/camera/image_raw", "/camera/camera_info"):
        assert _stamps(out, topic) == _stamps(small_bag, topic), topic
    from ego2hands_ros.bags import BagReader

    a = {r.topic: r.data for r in BagReader(small_bag).messages(["/camera/image_raw"])}
    assert len(list(BagReader(out).messages(["/camera/image_raw"]))) == 10
    assert a  # content equality is checked through the stamps; images are compared below
    orig = [m.data.tobytes() for _, m in BagReader(small_bag).decoded(["/camera/image_raw"])]
    back = [m.data.tobytes() for _, m in BagReader(out).decoded(["/camera/image_raw"])]
    assert orig == back


def test_record_sigterm_keeps_messages(small_bag: Path, tmp_path: Path) -> None:
    out = tmp_path / "rec2"
    rec = subprocess.Popen(
        _cli("bag", "record", "-o", str(out), "/camera/image_raw"),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        play = subprocess.run(
            _cli(
                "bag",
                "play",
                str(small_bag),
                "--topics",
                "/camera/image_raw",
                "--wait-for-subscribers",
                "20",
                "--remap",
                "/camera/image_raw:=/camera/image_raw",
            ),
            capture_output=True,
            text=True,
            timeout=90,
        )
        assert play.returncode == 0, play.stderr
        time.sleep(0.5)
    finally:
        rec.send_signal(signal.SIGTERM)
        rec.communicate(timeout=30)
    assert rec.returncode == 0
    from ego2hands_ros.bags import BagReader

    assert BagReader(out).topics["/camera/image_raw"].count == 10
