# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Real processes: Fast DDS reads the profile without errors, 800x448 images cross losslessly."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy")
pytest.importorskip("ego2hands_msgs.msg")

from ego2hands_ros.bench.transport import run_case, summary  # noqa: E402
from ego2hands_ros.transport import ros_env  # noqa: E402

pytestmark = pytest.mark.ros

_NODE = (
    "import rclpy; rclpy.init(); n = rclpy.create_node('e2h_profile_check'); n.destroy_node(); "
    "rclpy.shutdown()"
)


def _node_log(env: dict) -> str:
    """Capture stdout + stderr of a process that creates one node (Fast DDS logs to stdout)."""
    p = subprocess.run(
        [sys.executable, "-c", _NODE], env=env, capture_output=True, text=True, timeout=60
    )
    assert p.returncode == 0, p.stderr[-2000:]
    return p.stdout + p.stderr


def test_fastdds_reads_the_profile_variable(tmp_path: Path) -> None:
    # the variable ros_env sets is the one this Fast DDS reads: a broken file makes it complain ...
    bad = tmp_path / "bad.xml"
    bad.write_text(
        '<dds><profiles><participant profile_name="p" is_default_profile="true"><rtps>'
        "<no_such_element/></rtps></participant></profiles></dds>"
    )
    env = ros_env(base={**ros_env(), "FASTRTPS_DEFAULT_PROFILES_FILE": str(bad)})
    assert "XMLPARSER" in _node_log(env)
    # ... and the shipped profile parses cleanly
    assert "Error" not in _node_log(ros_env(force=True))


def test_800x448_images_cross_processes_without_loss() -> None:
    # Loss that the profile causes (large samples not reassembled) is in every run. Reliable
    # depth 10 at 30 Hz also loses a frame when the subscriber process is starved for a third of
    # a second (the writer's history overwrites it): on a loaded 2-core machine that happens, so a
    # run with loss is repeated, up to 3 runs, and one lossless run is required.
    for _ in range(3):
        r = run_case("image_800x448", profile=True, qos="reliable", frames=30, rate_hz=30.0)
        assert r.error is None, r.error
        assert r.dds_errors == []
        if r.received == 30:
            break
    assert r.sent == 30 and r.received == 30 and r.loss == 0.0
    s = summary([r], 30, 30.0)
    assert s["image_800x448_loss"] == 0.0 and s["image_800x448_p50_ms"] is not None


_PUBLISHER = """
import sys, time, rclpy
from sensor_msgs.msg import Image
rclpy.init()
n = rclpy.create_node('e2h_zombie')
pub = n.create_publisher(Image, 'e2h_zombie_image', 10)
sub = n.create_subscription(Image, 'e2h_zombie_image', lambda m: None, 10)
msg = Image(height=448, width=800, encoding='rgb8', step=2400, data=bytes(800 * 448 * 3))
for _ in range(5):
    pub.publish(msg)
    rclpy.spin_once(n, timeout_sec=0.1)
print('published', flush=True)
time.sleep(60)
"""


def _own_segments(pid: int) -> set[Path]:
    """Return the Fast DDS segments a process has mapped (its own, not other processes' files)."""
    maps = Path(f"/proc/{pid}/maps").read_text().splitlines()
    paths = {Path(ln.split(maxsplit=5)[5]) for ln in maps if len(ln.split(maxsplit=5)) == 6}
    return {f for f in paths if re.fullmatch(r"/dev/shm/fastrtps_[0-9a-f]{16}", str(f))}


@pytest.mark.skipif(not Path("/proc/self/maps").is_file(), reason="needs Linux /proc and /dev/shm")
def test_clean_shm_zombies_removes_what_a_killed_node_left() -> None:
    from ego2hands_ros.transport import clean_shm_zombies

    p = subprocess.Popen(
        [sys.executable, "-c", _PUBLISHER],
        env=ros_env(force=True, domain_id=20 + os.getpid() % 20),
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        assert p.stdout.readline().strip() == "published"
        own = _own_segments(p.pid)
        assert own, "the publisher mapped no Fast DDS segment"
        # a live participant's files are in use: left alone
        clean_shm_zombies()
        assert all(f.exists() for f in own), "a live participant's shared memory was removed"
    finally:
        p.kill()
        p.wait(10)
    assert all(f.exists() for f in own), "SIGKILL cannot have removed them: nothing to test"
    assert clean_shm_zombies() >= 1
    assert not any(f.exists() for f in own), "the killed node's segments survived the clean"
