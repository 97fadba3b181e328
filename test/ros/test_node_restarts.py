# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Every stage node killed with SIGKILL mid-bag and restarted, in turn, in one running pipeline.

The other three keep running (same processes), tracking resumes after each restart, and the stages
upstream of the killed node keep publishing while it is down.

The sample bag's camera topics loop at half rate (a loaded 2-core machine); canonical3d uses the
committed weights. When Fast DDS itself left a shared-memory port unusable (its log line
SHM_WEDGE; docs/reliability.md, "Known limit"), the test applies the documented recovery, a restart
of the pipeline, and then requires tracking to resume.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("rclpy")
pytestmark = [pytest.mark.ros, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "bags" / "sample"
WEIGHTS = REPO / "ego2hands_ros" / "weights" / "canonical3d_ego.pt"
STAGE_TOPICS = {
    "segmentation_node": "/hands/segmentation",
    "pose2d_node": "/hands/poses2d",
    "canonical3d_node": "/hands/canonical3d",
    "manofit_node": "/hands/tracks",
}
#: what Fast DDS logs when a shared-memory port was left unusable (eProsima/Fast-DDS#5737)
SHM_WEDGE = "open_and_lock_file failed"


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "ego2hands_ros.cli.main", *args]


def _log_tails(log_dir: Path, n: int = 800) -> str:
    """Return the end of every node's log (a restarted node appends to its predecessor's)."""
    return "\n".join(
        f"--- {p.name}: ...{p.read_text(errors='replace')[-n:]}"
        for p in sorted(log_dir.glob("*.log"))
    )


def test_each_node_killed_and_restarted(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    if not SAMPLE.is_dir() or not WEIGHTS.is_file():
        pytest.skip("bags/sample or the committed canonical3d weights are absent")
    # A domain of its own (20-39; conftest picks 40-99): nothing left over from another test can
    # take part in this graph.
    monkeypatch.setenv("ROS_DOMAIN_ID", str(20 + os.getpid() % 20))
    from ego2hands_msgs.msg import HandPoses2D, HandPoses3DCanonical, HandSegmentation, HandTracks

    from ego2hands_ros.launcher import NODES, PipelineOptions, ProcessPipeline

    from .node_harness import TopicCollector

    types = {
        "/hands/segmentation": HandSegmentation,
        "/hands/poses2d": HandPoses2D,
        "/hands/canonical3d": HandPoses3DCanonical,
        "/hands/tracks": HandTracks,
    }
    pipe = ProcessPipeline(
        PipelineOptions(params={"canonical3d_node": {"weights": str(WEIGHTS)}}),
        log_dir=tmp_path / "logs",
    )
    col = TopicCollector(types)
    play = None
    try:
        pipe.start()
        play = subprocess.Popen(
            _cli(
                "bag",
                "play",
                str(SAMPLE),
                "--loop",
                "-r",
                "0.5",
                "--topics",
                "/camera/image_raw",
                "/camera/camera_info",
                "--wait-for-subscribers",
                "120",
                "--min-subscribers",
                "/camera/image_raw:=2",
                "/camera/camera_info:=2",
            ),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        alive = lambda: not pipe.failed() and play.poll() is None  # noqa: E731
        assert col.wait_since(
            "/hands/tracks", 0.0, 3, timeout=180, alive=alive
        ), f"no tracks before the first kill; exited: {pipe.failed()}, player rc {play.poll()}"
        gaps: dict = {}
        for node in NODES:
            others = {n: p.pid for n, p in pipe.procs.items() if n != node}
            old = pipe.procs[node]
            old.send_signal(signal.SIGKILL)
            old.wait(10)
            t_kill = time.monotonic()
            time.sleep(3.0)
            # the stages before the killed one go on publishing while it is down
            for up in NODES[: NODES.index(node)]:
                ok = col.wait_since(STAGE_TOPICS[up], t_kill + 1.5, 3, timeout=60)
                first = col.since(STAGE_TOPICS[up], t_kill + 1.5)
                gaps[(node, up)] = (time.monotonic() - t_kill) if not first else None
                print(
                    f"{node} down: {STAGE_TOPICS[up]} {'goes on' if ok else 'STOPPED'}; "
                    f"{len(col.since(STAGE_TOPICS[up], t_kill))} messages since the kill"
                )
                assert ok, f"{STAGE_TOPICS[up]} stopped while {node} was down"
            assert not col.since(
                STAGE_TOPICS[node], t_kill + 0.5
            ), f"{node} published after SIGKILL"
            # (what was in flight downstream may still come out just after the kill)
            assert not col.since(
                "/hands/tracks", t_kill + 1.5
            ), f"tracks kept coming without {node}"
            new = pipe.start_node(node)
            assert new.pid != old.pid
            t_restart = time.monotonic()
            resumed = col.wait_since(
                "/hands/tracks", t_restart, 3, timeout=120, alive=lambda: new.poll() is None
            )
            wedged = not resumed and SHM_WEDGE in _log_tails(tmp_path / "logs", 10**9)
            if wedged:
                # Fast DDS's own failure (docs/reliability.md, "Known limit"): a port of another
                # participant was left unusable by the kill. The documented recovery: restart the
                # pipeline. Tracking must then resume; the same-pids check is void for this node.
                print(f"{node}: Fast DDS SHM port wedged by the kill; restarting the pipeline")
                pipe.stop()
                pipe.start()
                t_restart = time.monotonic()
                resumed = col.wait_since(
                    "/hands/tracks", t_restart, 3, timeout=180, alive=lambda: not pipe.failed()
                )
            assert resumed, (
                f"tracking did not resume after restarting {node} (rc {new.poll()}; "
                f"player rc {play.poll()}; SHM wedge {wedged}); logs:\n"
                f"{_log_tails(tmp_path / 'logs')}"
            )
            print(f"{node}: tracks resumed {time.monotonic() - t_restart:.1f} s after the restart")
            if not wedged:
                assert {
                    n: p.pid for n, p in pipe.procs.items() if n != node
                } == others, "another node restarted"
            assert not pipe.failed(), f"a node exited: {pipe.failed()}"
            assert play.poll() is None, "the player stopped"
    finally:
        if play is not None and play.poll() is None:
            play.send_signal(signal.SIGINT)
            try:
                play.wait(10)
            except subprocess.TimeoutExpired:
                play.kill()
        pipe.stop()
        col.close()
