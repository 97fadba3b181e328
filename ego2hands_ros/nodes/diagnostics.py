# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""A stage node's diagnostics over a sliding window of its own clock (no rclpy: unit-testable).

Every event (an input handed to the worker, an output, a drop with its reason) and every timing
sample is kept with its time on the node's clock (ROS time: the wall clock, or /clock with
use_sim_time), so rates, drops and latencies describe the last ``window_s`` seconds and an old drop
does not keep a node at WARN for good. Levels: STALE while no input came for ``stale_s`` (or none
yet), WARN while the window holds drops other than ``dropped_stale`` (the newest-frame policy's
expected skips), else OK.

Latency is the node's clock at publishing minus the source image's header stamp: the real
end-to-end figure for a live camera, and for a bag played with ``--clock`` into nodes with
``use_sim_time``. Where the stamps are plainly on another clock (a bag played without ``--clock``:
stamps from the recording day) the sample is not used and the status says why; ``in_node_ms``
(input received -> output published, monotonic) is meaningful either way.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass, field

import numpy as np

OK, WARN, ERROR, STALE = 0, 1, 2, 3  # diagnostic_msgs/DiagnosticStatus levels

#: header-stamp latencies outside this range (ms) mean the stamps are not on the node's clock
PLAUSIBLE_LATENCY_MS = (-1000.0, 60_000.0)
CLOCK_MISMATCH = (
    "n/a: header stamps are not on this node's clock (play bags with --clock and "
    "run the nodes with use_sim_time)"
)


@dataclass
class Status:
    level: int
    message: str
    values: dict[str, str] = field(default_factory=dict)


class WindowStats:
    """Events and timing samples over the last ``window_s`` seconds of a node's clock (ns)."""

    def __init__(self, window_s: float = 10.0, stale_s: float = 3.0) -> None:
        self.window_s = float(window_s)
        self.stale_s = float(stale_s)
        self.totals: collections.Counter = collections.Counter()
        self._events: collections.deque = collections.deque()  # (t_ns, kind)
        self._samples: dict[str, collections.deque] = collections.defaultdict(collections.deque)
        self._last_input_ns: "int | None" = None
        self._mismatch = 0

    def event(self, kind: str, t_ns: int) -> None:
        """Count ``kind`` ('received', 'published', 'dropped_<reason>') at node time ``t_ns``."""
        self.totals[kind] += 1
        self._events.append((t_ns, kind))
        if kind == "received":
            self._last_input_ns = t_ns

    def sample(self, name: str, t_ns: int, value_ms: float) -> None:
        """Record one timing value in ms (process, in-node or latency) at node time ``t_ns``."""
        lo, hi = PLAUSIBLE_LATENCY_MS
        if name == "latency_ms" and not lo <= value_ms <= hi:
            self._mismatch += 1
            return
        self._samples[name].append((t_ns, value_ms))

    def _trim(self, now_ns: int) -> None:
        lo = now_ns - int(self.window_s * 1e9)
        queues = [self._events, *self._samples.values()]
        for q in queues:
            while q and q[0][0] < lo:
                q.popleft()
            # the clock went back (a looping bag with --clock): what lies in the future is not in
            # the window
            while q and q[-1][0] > now_ns:
                q.pop()
        if self._last_input_ns is not None and self._last_input_ns > now_ns:
            self._last_input_ns = None

    def _rate(self, kind: str, now_ns: int) -> float:
        times = [t for t, k in self._events if k == kind]
        if len(times) < 2 or now_ns - times[-1] > self.stale_s * 1e9:
            return 0.0
        return (len(times) - 1) / max((times[-1] - times[0]) / 1e9, 1e-6)

    def status(self, now_ns: int) -> Status:
        self._trim(now_ns)
        window = collections.Counter(k for _, k in self._events)
        values = {
            "rate_hz": f"{self._rate('published', now_ns):.2f}",
            "input_rate_hz": f"{self._rate('received', now_ns):.2f}",
            "window_s": f"{self.window_s:g}",
        }
        for name, q in sorted(self._samples.items()):
            if q:
                v = np.array([x for _, x in q])
                values[f"{name}_p50"] = f"{np.median(v):.2f}"
                values[f"{name}_p95"] = f"{np.percentile(v, 95):.2f}"
        if "latency_ms_p50" not in values and self._mismatch:
            values["latency_ms"] = CLOCK_MISMATCH
        values.update({k: str(v) for k, v in sorted(self.totals.items())})
        drops = {k: n for k, n in sorted(window.items()) if k.startswith("dropped_")}
        values.update({f"window_{k}": str(n) for k, n in drops.items()})
        bad = {k[len("dropped_") :]: n for k, n in drops.items() if k != "dropped_stale"}
        if self._last_input_ns is None:
            return Status(STALE, "waiting for input", values)
        idle_s = (now_ns - self._last_input_ns) / 1e9
        if idle_s > self.stale_s:
            return Status(STALE, f"no input for {idle_s:.1f} s", values)
        if bad:
            what = ", ".join(f"{k} {n}" for k, n in bad.items())
            text = f"{sum(bad.values())} dropped in the last {self.window_s:g} s ({what})"
            return Status(WARN, text, values)
        return Status(OK, f"{values['rate_hz']} Hz", values)
