# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Two hosts: the pipeline split across two network namespaces gives the same output as one host.

The namespaces are joined by a veth pair, over DDS with the LAN profile (config/fastdds_lan.xml).

Host A (namespace 1) plays the camera topics and runs segmentation_node + pose2d_node; host B
(namespace 2) runs canonical3d_node + manofit_node and records. hands/poses2d and the CameraInfo
cross the link. The reference run has everything in namespace 1. Frames are played slowly (rate
0.05) so that nodes rarely drop a frame; a frame's outputs are compared exactly where both runs
processed the same frames before it (MediaPipe's tracking mode and ManoFit's tracker depend on the
frames before); where the two runs lost different first frames (a node still starting, a loaded
machine), nothing is comparable and the pair of runs is repeated, up to ATTEMPTS times. The
namespaces, the veth pair and its link-local /30 exist only for the test; nothing else
is touched. Needs root and ip(8); skipped elsewhere.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Iterator

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytestmark = [pytest.mark.ros, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "bags" / "sample"
WEIGHTS = REPO / "ego2hands_ros" / "weights" / "canonical3d_ego.pt"
CAMERA = ("/camera/image_raw", "/camera/camera_info")
RECORDED = ("/hands/poses2d", "/hands/tracks")
FRAMES = 12
ATTEMPTS = 3
SETTLE_S = 5.0
SUBNET = ("169.254.77.1", "169.254.77.2")  # link-local /30, only on the test's veth pair


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


@pytest.fixture()
def two_hosts() -> Iterator[tuple[str, str, str]]:
    """(ns_a, ns_b, veth_a): two network namespaces with loopback up and a veth pair between."""
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("network namespaces need root and ip(8)")
    tag = f"{os.getpid() % 100000}"
    ns = (f"e2h_a{tag}", f"e2h_b{tag}")
    veth = (f"e2hA{tag}", f"e2hB{tag}")
    try:
        _ip("netns", "add", ns[0])
    except subprocess.CalledProcessError as err:
        pytest.skip(f"cannot create a network namespace here: {err.stderr.strip()}")
    try:
        _ip("netns", "add", ns[1])
        _ip("link", "add", veth[0], "type", "veth", "peer", "name", veth[1])
        for k in (0, 1):
            _ip("link", "set", veth[k], "netns", ns[k])
            _ip("-n", ns[k], "addr", "add", f"{SUBNET[k]}/30", "dev", veth[k])
            _ip("-n", ns[k], "link", "set", veth[k], "up")
            _ip("-n", ns[k], "link", "set", "lo", "up")
        yield ns[0], ns[1], veth[0]
    finally:
        for n in ns:
            subprocess.run(
                ["ip", "netns", "del", n], capture_output=True
            )  # the veth pair goes with it


def _veth_bytes(ns: str, dev: str) -> int:
    out = subprocess.run(
        ["ip", "-n", ns, "-s", "link", "show", dev], capture_output=True, text=True
    ).stdout
    lines = out.splitlines()
    rx = int(lines[lines.index(next(ln for ln in lines if "RX:" in ln)) + 1].split()[0])
    tx = int(lines[lines.index(next(ln for ln in lines if "TX:" in ln)) + 1].split()[0])
    return rx + tx


@pytest.fixture(scope="module")
def short_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if not SAMPLE.is_dir() or not WEIGHTS.is_file():
        pytest.skip("bags/sample or the committed canonical3d weights are absent")
    from ego2hands_ros.bags import BagReader, BagWriter

    out = tmp_path_factory.mktemp("bag") / "short"
    r = BagReader(SAMPLE)
    n = dict.fromkeys(CAMERA, 0)
    with BagWriter(out) as w:
        for t in CAMERA:
            w.add_topic(t, r.topics[t].msgtype)
        for m in r.messages(list(CAMERA)):
            if n[m.topic] < FRAMES:
                w.write(m.topic, m.log_time_ns, m.data)
                n[m.topic] += 1
    return out


class _Run:
    """Processes of one run, each inside a network namespace, with the LAN profile."""

    def __init__(self, tmp: Path, domain: int) -> None:
        from ego2hands_ros.launcher import PipelineOptions, child_env

        self.opts = PipelineOptions(
            dds_profile="lan",
            cpu_affinity="none",
            params={"canonical3d_node": {"weights": str(WEIGHTS)}},
        )
        self.env = child_env(self.opts)
        self.env.update(
            ROS_DOMAIN_ID=str(domain),
            ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET",
            PYTHONPATH=os.pathsep.join(p for p in (str(REPO), os.environ.get("PYTHONPATH")) if p),
        )
        self.tmp = tmp
        self.procs: list[subprocess.Popen] = []

    def spawn(
        self, ns: str, name: str, cmd: list[str], peer: str | None = None
    ) -> subprocess.Popen:
        env = dict(self.env)
        if peer:
            env["ROS_STATIC_PEERS"] = peer
        log = open(self.tmp / f"{name}.log", "wb")
        p = subprocess.Popen(
            ["ip", "netns", "exec", ns, *cmd], env=env, stdout=log, stderr=subprocess.STDOUT
        )
        self.procs.append(p)
        return p

    def node(self, ns: str, node: str, peer: str | None = None) -> subprocess.Popen:
        from ego2hands_ros.launcher import ros_args

        return self.spawn(
            ns,
            node,
            [sys.executable, "-m", f"ego2hands_ros.nodes.{node}", *ros_args(node, self.opts)],
            peer,
        )

    def close(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in self.procs:
            try:
                p.wait(15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(5)


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "ego2hands_ros.cli.main", *args]


def _pipeline(
    tmp: Path,
    bag: Path,
    ns_nodes: dict[str, str],
    ns_rec: str,
    ns_play: str,
    peers: dict[str, str],
    domain: int,
) -> Path:
    """Run the four nodes where ``ns_nodes`` says, record in ``ns_rec``, play in ``ns_play``."""
    tmp.mkdir()
    run = _Run(tmp, domain)
    out = tmp / "rec"
    try:
        for node, ns in ns_nodes.items():
            run.node(ns, node, peers.get(ns))
        ready = tmp / "ready"
        rec = run.spawn(
            ns_rec,
            "record",
            _cli("bag", "record", "-o", str(out), *RECORDED, "--ready-file", str(ready)),
            peers.get(ns_rec),
        )
        deadline = time.monotonic() + 240
        while not ready.exists():
            assert (
                rec.poll() is None and time.monotonic() < deadline
            ), f"the recorder never saw {RECORDED}: {(tmp / 'record.log').read_text()[-2000:]}"
            time.sleep(0.2)
        # the recorder saw the outputs' publishers; the links between the nodes (segmentation ->
        # pose2d -> ...) match in the same seconds: without this wait the first frame was often
        # lost between two nodes on the one-host run (3 of 7 runs)
        time.sleep(SETTLE_S)
        play = run.spawn(
            ns_play,
            "play",
            _cli(
                "bag",
                "play",
                str(bag),
                "-r",
                "0.05",
                "--wait-for-subscribers",
                "240",
                "--min-subscribers",
                "/camera/image_raw:=1",
                "/camera/camera_info:=2",
            ),
            peers.get(ns_play),
        )
        assert play.wait(400) == 0, (tmp / "play.log").read_text()[-2000:]
        time.sleep(5.0)  # the last frames through the four stages
        rec.send_signal(signal.SIGINT)
        assert rec.wait(60) == 0, (tmp / "record.log").read_text()[-2000:]
        exited = {i: p.returncode for i, p in enumerate(run.procs[:4]) if p.poll() is not None}
        assert not exited, f"a node exited: {exited}"
    finally:
        run.close()
    return out


def _by_stamp(bag: Path, topic: str) -> dict:
    from ego2hands_ros.bags import BagReader
    from ego2hands_ros.msgconv import stamp_ns

    return {stamp_ns(m.header): m for _, m in BagReader(bag).decoded([topic])}


def _same_history(a: dict, b: dict) -> list[int]:
    """Stamps both runs have, where both processed the same frames before (comparable frames)."""
    common = sorted(set(a) & set(b))
    return [s for s in common if {x for x in a if x < s} == {x for x in b if x < s}]


def test_split_over_two_hosts_gives_the_same_output(
    two_hosts: tuple[str, str, str], short_bag: Path, tmp_path: Path
) -> None:
    from ego2hands_ros import msgconv

    ns_a, ns_b, veth_a = two_hosts
    domain = 60 + os.getpid() % 30
    peers = {ns_a: SUBNET[1], ns_b: SUBNET[0]}
    split = {
        "segmentation_node": ns_a,
        "pose2d_node": ns_a,
        "canonical3d_node": ns_b,
        "manofit_node": ns_b,
    }
    every = dict.fromkeys(split, ns_a)
    # A run that loses its first frames (a node still starting, a stall on a loaded machine) has
    # a different history from the other, and nothing is comparable: that is a race of the set-up,
    # not an output difference, so the pair of runs is repeated (at most ATTEMPTS times); the
    # outputs are then compared exactly as before.
    for attempt in range(1, ATTEMPTS + 1):
        one = _pipeline(tmp_path / f"one_host{attempt}", short_bag, every, ns_a, ns_a, {}, domain)
        bytes0 = _veth_bytes(ns_a, veth_a)
        two = _pipeline(
            tmp_path / f"two_hosts{attempt}", short_bag, split, ns_b, ns_a, peers, domain
        )
        crossed = _veth_bytes(ns_a, veth_a) - bytes0
        print(f"{crossed / 1e6:.2f} MB crossed the veth pair")
        assert crossed > 100_000, "the two-host run's traffic did not cross the link"
        runs = {t: (_by_stamp(one, t), _by_stamp(two, t)) for t in RECORDED}
        comparable = {t: _same_history(a, b) for t, (a, b) in runs.items()}
        for t, (a, b) in runs.items():
            print(
                f"attempt {attempt}, {t}: one host {len(a)} frames, two hosts {len(b)} frames, "
                f"{len(comparable[t])} common frames with the same history"
            )
        if all(len(c) >= 3 for c in comparable.values()):
            break
    else:
        pytest.fail(f"in all {ATTEMPTS} attempts the runs dropped different frames from the start")
    for topic in RECORDED:
        a, b = runs[topic]
        assert len(set(a) & set(b)) >= FRAMES // 2, (len(a), len(b))
        same_history = comparable[topic]
        for s in same_history:
            if topic == "/hands/poses2d":
                pa, pb = msgconv.poses2d_from_msg(a[s]), msgconv.poses2d_from_msg(b[s])
                assert [p.side for p in pa] == [p.side for p in pb], s
                for x, y in zip(pa, pb):
                    assert np.allclose(x.keypoints, y.keypoints, atol=0.5), s
            else:
                ta, tb = msgconv.tracks_from_msg(a[s]), msgconv.tracks_from_msg(b[s])
                assert [(t.side, t.state) for t in ta] == [(t.side, t.state) for t in tb], s
                for x, y in zip(ta, tb):
                    assert np.allclose(x.joints, y.joints, atol=0.005), (
                        s,
                        np.abs(x.joints - y.joints).max(),
                    )
