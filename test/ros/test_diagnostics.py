# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Node diagnostics: a window on the node's clock, STALE, stamps, status names, sim time.

A window on the node's clock (old drops age out), STALE when the input stops, latency from header
stamps only when they are on the node's clock, fully qualified status names, and use_sim_time (the
window and the latency follow /clock).
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from ego2hands_ros.nodes.diagnostics import CLOCK_MISMATCH, OK, STALE, WARN, WindowStats

S = 1_000_000_000


def test_window_drops_age_out_and_stale() -> None:
    st = WindowStats(window_s=5.0, stale_s=2.0)
    assert st.status(0).level == STALE and st.status(0).message == "waiting for input"
    t = 100 * S
    for i in range(30):  # 10 Hz for 3 s, one bad message at 1 s
        st.event("received", t + i * S // 10)
        st.event("published", t + i * S // 10)
        if i == 10:
            st.event("dropped_invalid", t + i * S // 10)
    now = t + 29 * S // 10
    s = st.status(now)
    assert s.level == WARN and "invalid 1" in s.message
    assert (
        abs(float(s.values["rate_hz"]) - 10.0) < 0.01 and s.values["window_dropped_invalid"] == "1"
    )
    for i in range(30, 70):  # 4 s more of good input: the drop leaves the 5 s window
        st.event("received", t + i * S // 10)
        st.event("published", t + i * S // 10)
    s = st.status(t + 69 * S // 10)
    assert s.level == OK, s
    assert (
        s.values["dropped_invalid"] == "1" and "window_dropped_invalid" not in s.values
    )  # total kept
    s = st.status(t + 69 * S // 10 + 3 * S)  # input stopped 3 s ago
    assert s.level == STALE and "no input for 3.0 s" in s.message and s.values["rate_hz"] == "0.00"


def test_stale_skips_do_not_warn() -> None:
    st = WindowStats()
    st.event("received", S)
    st.event("dropped_stale", S)
    assert st.status(S).level == OK


def test_latency_only_on_the_same_clock() -> None:
    st = WindowStats()
    st.event("received", 10 * S)
    for ms in (40.0, 50.0, 60.0):
        st.sample("latency_ms", 10 * S, ms)
    assert st.status(10 * S).values["latency_ms_p50"] == "50.00"
    bag = WindowStats()  # a 2023 bag played in 2026 without --clock: stamps years old
    bag.event("received", 10 * S)
    bag.sample("latency_ms", 10 * S, 3.0e10)
    v = bag.status(10 * S).values
    assert "latency_ms_p50" not in v and v["latency_ms"] == CLOCK_MISMATCH


def test_clock_going_back_empties_the_window() -> None:
    st = WindowStats()
    st.event("received", 50 * S)
    st.event("dropped_invalid", 50 * S)
    s = st.status(10 * S)  # a looping bag restarted /clock
    assert s.level == STALE and "window_dropped_invalid" not in s.values


# ---------------------------------------------------------------------------------------------- in
# a node
@pytest.mark.ros
def test_node_diagnostics_with_sim_time() -> None:
    """canonical3d_node with use_sim_time: /diagnostics follows /clock.

    /diagnostics is stamped with /clock, the name is the node's fully qualified name, latency is
    /clock minus the input's stamp, a bad message WARNs only while it is in the window, and the
    status goes STALE when the input stops.
    """
    pytest.importorskip("rclpy")
    from diagnostic_msgs.msg import DiagnosticArray
    from ego2hands_msgs.msg import HandPoses2D, HandPoses3DCanonical
    from rosgraph_msgs.msg import Clock

    from ego2hands_ros import msgconv
    from ego2hands_ros.core.types import HandPose2D, HandSide
    from ego2hands_ros.nodes.canonical3d_node import Canonical3DNode

    from .node_harness import NodeHarness
    from .test_nodes_bad_input import F, K

    rng = np.random.default_rng(0)
    kp = rng.uniform(200, 300, (21, 2))
    base = 1_700_000_000 * S
    with NodeHarness(
        Canonical3DNode,
        params={"use_sim_time": True, "diagnostics_window_s": 2.0, "diagnostics_stale_s": 1.5},
        outputs={"hands/canonical3d": HandPoses3DCanonical, "/diagnostics": DiagnosticArray},
        namespace="/diag_test",
    ) as h:
        clock = h.feeder.create_publisher(Clock, "/clock", 10)
        h.wait_connected({"hands/poses2d": HandPoses2D})
        state = {"t": base}

        def tick(n_frames: int, bad: bool = False) -> None:
            """Send n frames at 20 Hz of sim time (wall: as fast as the node keeps up)."""
            for _ in range(n_frames):
                state["t"] += S // 20
                clock.publish(Clock(clock=msgconv.header(F, state["t"], "").stamp))
                k = kp.copy()
                if bad:
                    k[3] = np.nan
                    bad = False
                # the frame was "captured" 30 ms before now on the sim clock
                msg = msgconv.poses2d_msg(
                    F,
                    msgconv.header(F, state["t"] - 30_000_000, "cam"),
                    [HandPose2D(HandSide.RIGHT, k, np.ones(21), None, None, 0.9)],
                    K.width,
                    K.height,
                )
                n = h.count("hands/canonical3d")
                h.publish("hands/poses2d", HandPoses2D, msg)
                if not np.isnan(k).any():
                    assert h.wait_for("hands/canonical3d", n + 1, timeout=10)
                else:
                    assert h.wait_counts("dropped_invalid", 1)
                time.sleep(0.01)

        def advance(seconds: float) -> None:
            """Sim time goes on without input (the 1 s diagnostics timer runs on /clock)."""
            for _ in range(int(round(seconds * 20))):
                state["t"] += S // 20
                clock.publish(Clock(clock=msgconv.header(F, state["t"], "").stamp))
                time.sleep(0.01)

        def last_status(after_ns: int, timeout: float = 10.0):
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                for arr in reversed(h.received["/diagnostics"]):
                    st = [
                        s for s in arr.status if s.name == "ego2hands/diag_test/canonical3d_node"
                    ]
                    if st and msgconv.stamp_ns(arr.header) >= after_ns:
                        return arr, st[0]
                time.sleep(0.05)
            names = {s.name for a in h.received["/diagnostics"] for s in a.status}
            raise AssertionError(f"no status after {after_ns}; names seen: {names}")

        tick(10, bad=True)
        t_last = state["t"]
        advance(1.05)
        arr, st = last_status(t_last)
        assert (
            msgconv.stamp_ns(arr.header) - state["t"] < 2 * S
        ), "diagnostics not stamped with /clock"
        values = {kv.key: kv.value for kv in st.values}
        assert st.level == bytes([WARN]) and "invalid 1" in st.message, (st.message, values)
        lat = float(values["latency_ms_p50"])
        assert (
            30.0 <= lat < 60.0
        ), values  # 30 ms on the sim clock + the sim time passing while processing
        tick(50)  # 2.5 s of sim time: the drop leaves the 2 s window
        t_last = state["t"]
        advance(1.05)
        arr, st = last_status(t_last)
        values = {kv.key: kv.value for kv in st.values}
        assert st.level == bytes([OK]), (st.message, values)
        assert (
            values["dropped_invalid"] == "1" and abs(float(values["rate_hz"]) - 20.0) < 2.0
        ), values
        # input stops; sim time goes on
        t_last = state["t"]
        advance(2.0)
        arr, st = last_status(t_last + int(1.6 * S))
        assert st.level == bytes([STALE]) and "no input" in st.message, st.message
