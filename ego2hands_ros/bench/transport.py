# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands bench transport``: cross-process latency and loss of the pipeline's big messages.

For every case (payload x Fast DDS profile on/off x QoS) one publisher and one subscriber process
are started (real rclpy, ``python -m ego2hands_ros.bench.transport pub|sub ...``). The publisher
waits for the subscriber to match, lets discovery settle, sends a few warm-up frames and then
``--frames`` frames at ``--rate`` Hz. Each frame's header carries ``time.time_ns()`` as stamp and
its sequence number as frame_id; the subscriber's latency is its receive wall time minus the stamp
(same host, same clock; it includes rclpy's conversion to Python objects, i.e. what a Python node
sees). Loss counts measured frames that never arrived.

The machine may be shared: compare cases of the same run, and prefer the medians.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from typing import Sequence

import numpy as np

from ..core.errors import Ego2HandsError, InputError

HELP = "cross-process latency/loss of images and heatmaps with and without the Fast DDS profile"

#: payload name -> description; sizes are the serialized data sizes.
PAYLOADS = {
    "image_640x480": "sensor_msgs/Image 640x480 rgb8 (0.92 MB)",
    "image_800x448": "sensor_msgs/Image 800x448 rgb8 (1.08 MB)",
    "heatmaps_2hands": "ego2hands_msgs/HandPoses2D, 2 hands x 21x56x56 float32 heatmaps (0.53 MB)",
}
QOS_NAMES = (
    "reliable",
    "sensor",
)  # reliable depth 10 / qos_profile_sensor_data (best effort, depth 5)
PROFILE_NAMES = {True: "profile", False: "noprofile"}


@dataclass(frozen=True)
class TransportBenchConfig:
    """Defaults of one run."""

    frames: int = 300
    quick_frames: int = 100
    rate_hz: float = 30.0
    warmup: int = 5  # frames sent (and discarded) before the measured ones
    settle_s: float = 0.5  # wait after the writer matched the reader, before the warm-up
    linger_s: float = 1.5  # publisher stays up this long after the last frame (reliable repairs)
    match_timeout_s: float = 30.0  # processes start slowly on a loaded machine


DEFAULTS = TransportBenchConfig()


@dataclass
class CaseResult:
    """One measured case. Latencies in ms over the frames that arrived."""

    payload: str
    profile: bool
    qos: str
    sent: int = 0
    received: int = 0
    loss: float | None = None
    p50_ms: float | None = None
    p95_ms: float | None = None
    max_ms: float | None = None
    send_rate_hz: float | None = None
    recv_rate_hz: float | None = None
    publish_p50_ms: float | None = None  # time inside publish() (serialisation + synchronous send)
    error: str | None = None
    dds_errors: list[str] = field(
        default_factory=list
    )  # Fast DDS "Error" log lines of the children

    @property
    def key(self) -> str:
        return f"{self.payload}_{PROFILE_NAMES[self.profile]}_{self.qos}"


# ================================================================================== child
# processes
def _build_message(payload: str, rng: np.random.Generator):
    from .. import msgconv
    from ..core.types import HandPose2D, HandSide

    f = msgconv.RclpyFactory()
    hdr = msgconv.header(f, 0, "0")
    if payload.startswith("image_"):
        w, h = (int(v) for v in payload[len("image_") :].split("x"))
        return msgconv.image_msg(f, rng.integers(0, 256, (h, w, 3), dtype=np.uint8), hdr, "rgb8")
    if payload == "heatmaps_2hands":
        poses = [
            HandPose2D(
                side,
                rng.uniform(0, 640, (21, 2)),
                rng.uniform(0, 1, 21),
                rng.uniform(0, 1, (21, 56, 56)).astype(np.float32),
                rng.normal(size=(2, 3)),
                0.9,
            )
            for side in (HandSide.LEFT, HandSide.RIGHT)
        ]
        return msgconv.poses2d_msg(f, hdr, poses, 640, 480)
    raise InputError(f"unknown payload {payload!r}; choose from {', '.join(PAYLOADS)}")


def _qos(name: str):
    from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

    if name == "reliable":
        return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    if name == "sensor":
        return qos_profile_sensor_data
    raise InputError(f"unknown QoS {name!r}; choose from {', '.join(QOS_NAMES)}")


class _Stop:
    """SIGINT/SIGTERM or a vanished parent end the child's loop (rclpy's own handlers are off)."""

    def __init__(self) -> None:
        self.flag = False
        self.parent = os.getppid()
        signal.signal(signal.SIGINT, self._set)
        signal.signal(signal.SIGTERM, self._set)

    def _set(self, *_: object) -> None:
        self.flag = True

    def __bool__(self) -> bool:
        return self.flag or os.getppid() != self.parent


def _emit(obj: dict) -> None:
    sys.stdout.write("RESULT " + json.dumps(obj) + "\n")
    sys.stdout.flush()


def _child_pub(a: argparse.Namespace) -> int:
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    stop = _Stop()
    msg = _build_message(a.payload, np.random.default_rng(0))
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(f"e2h_bench_pub_{os.getpid()}")
    try:
        pub = node.create_publisher(type(msg), a.topic, _qos(a.qos))
        deadline = time.monotonic() + a.match_timeout
        while pub.get_subscription_count() < 1:
            if stop or time.monotonic() > deadline:
                _emit({"error": f"no subscriber matched {a.topic} within {a.match_timeout:.0f} s"})
                return 1
            time.sleep(0.02)
        time.sleep(a.settle)
        total = a.warmup + a.frames
        period = 1.0 / a.rate
        publish_ms, sent_at = [], []
        t0 = time.monotonic()
        for i in range(total):
            if stop:
                break
            delay = t0 + i * period - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            now = time.time_ns()
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now, 1_000_000_000)
            msg.header.frame_id = str(i)
            tp = time.perf_counter()
            pub.publish(msg)
            if i >= a.warmup:
                publish_ms.append((time.perf_counter() - tp) * 1e3)
                sent_at.append(time.monotonic())
        end = time.monotonic() + a.linger
        while time.monotonic() < end and not stop:
            time.sleep(0.05)
        rate = (len(sent_at) - 1) / (sent_at[-1] - sent_at[0]) if len(sent_at) > 1 else None
        _emit(
            {
                "sent": len(sent_at),
                "send_rate_hz": rate,
                "publish_p50_ms": float(np.median(publish_ms)) if publish_ms else None,
            }
        )
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _child_sub(a: argparse.Namespace) -> int:
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from .. import msgconv

    stop = _Stop()
    cls = type(_build_message(a.payload, np.random.default_rng(0)))
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(f"e2h_bench_sub_{os.getpid()}")
    lat_ns: dict[int, int] = {}
    recv_at: list[float] = []
    last = a.warmup + a.frames - 1

    def on_msg(m) -> None:
        now = time.time_ns()
        seq = int(m.header.frame_id)
        if seq >= a.warmup and seq not in lat_ns:
            lat_ns[seq] = now - msgconv.stamp_ns(m.header)
            recv_at.append(time.monotonic())

    try:
        node.create_subscription(cls, a.topic, on_msg, _qos(a.qos))
        print("READY", flush=True)
        while not stop and last not in lat_ns and len(lat_ns) < a.frames:
            rclpy.spin_once(node, timeout_sec=0.05)
        # the last frame arrived (or we were told to stop): collect stragglers of a reliable stream
        # briefly
        end = time.monotonic() + (0.2 if not stop else 0.0)
        while time.monotonic() < end and len(lat_ns) < a.frames:
            rclpy.spin_once(node, timeout_sec=0.02)
        lat = np.array(list(lat_ns.values()), np.float64) / 1e6
        rate = (len(recv_at) - 1) / (recv_at[-1] - recv_at[0]) if len(recv_at) > 1 else None
        _emit(
            {
                "received": len(lat_ns),
                "recv_rate_hz": rate,
                "p50_ms": float(np.median(lat)) if lat.size else None,
                "p95_ms": float(np.percentile(lat, 95)) if lat.size else None,
                "max_ms": float(lat.max()) if lat.size else None,
            }
        )
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _child_main(argv: Sequence[str]) -> int:
    p = argparse.ArgumentParser(prog="python -m ego2hands_ros.bench.transport")
    p.add_argument("role", choices=("pub", "sub"))
    p.add_argument("--payload", required=True, choices=tuple(PAYLOADS))
    p.add_argument("--qos", required=True, choices=QOS_NAMES)
    p.add_argument("--topic", required=True)
    p.add_argument("--frames", type=int, required=True)
    p.add_argument("--warmup", type=int, default=DEFAULTS.warmup)
    p.add_argument("--rate", type=float, default=DEFAULTS.rate_hz)
    p.add_argument("--settle", type=float, default=DEFAULTS.settle_s)
    p.add_argument("--linger", type=float, default=DEFAULTS.linger_s)
    p.add_argument("--match-timeout", type=float, default=DEFAULTS.match_timeout_s)
    a = p.parse_args(argv)
    return _child_pub(a) if a.role == "pub" else _child_sub(a)


# ================================================================================== parent
def _result_line(out: str) -> dict:
    for line in reversed(out.splitlines()):
        if line.startswith("RESULT "):
            return json.loads(line[len("RESULT ") :])
    return {}


_ANSI = re.compile(r"\x1b\[[0-9;]*m")


def _stop_process(p: subprocess.Popen, grace_s: float = 3.0) -> tuple[str, str]:
    """SIGINT, then SIGKILL after ``grace_s``; returns (stdout, stderr)."""
    if p.poll() is None:
        p.send_signal(signal.SIGINT)
    try:
        return p.communicate(timeout=grace_s)
    except subprocess.TimeoutExpired:
        p.kill()
        return p.communicate()


def run_case(
    payload: str,
    profile: bool,
    qos: str,
    frames: int,
    rate_hz: float,
    cfg: TransportBenchConfig = DEFAULTS,
    domain_id: int | None = None,
    timeout_s: float | None = None,
) -> CaseResult:
    """Measure one case with a fresh publisher and subscriber process.

    Never raises for a failed case: the result then has ``error`` set (and loss 1.0 if nothing
    arrived).
    """
    from ..transport import ros_env

    if payload not in PAYLOADS or qos not in QOS_NAMES:
        raise InputError(
            f"unknown case {payload}/{qos}; payloads: {', '.join(PAYLOADS)}; QoS: "
            f"{', '.join(QOS_NAMES)}"
        )
    if frames < 1 or rate_hz <= 0:
        raise InputError(f"need frames >= 1 and rate > 0, got frames={frames}, rate={rate_hz}")
    env = ros_env(use_profile=profile, domain_id=domain_id, force=True)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    stamp = time.monotonic_ns() % 10**6
    topic = f"/ego2hands_bench/transport_{os.getpid()}_{payload}_{int(profile)}_{qos}_{stamp}"
    common = [
        "--payload",
        payload,
        "--qos",
        qos,
        "--topic",
        topic,
        "--frames",
        str(frames),
        "--warmup",
        str(cfg.warmup),
        "--rate",
        str(rate_hz),
        "--settle",
        str(cfg.settle_s),
        "--linger",
        str(cfg.linger_s),
        "--match-timeout",
        str(cfg.match_timeout_s),
    ]
    cmd = [sys.executable, "-m", "ego2hands_ros.bench.transport"]
    res = CaseResult(payload, profile, qos)
    send_s = (cfg.warmup + frames) / rate_hz
    timeout_s = (
        timeout_s
        if timeout_s is not None
        else cfg.match_timeout_s + cfg.settle_s + send_s + cfg.linger_s + 15
    )
    procs: list[subprocess.Popen] = []
    try:
        kw = {"env": env, "stdout": subprocess.PIPE, "stderr": subprocess.PIPE, "text": True}
        sub = subprocess.Popen(cmd + ["sub"] + common, **kw)
        procs.append(sub)
        pub = subprocess.Popen(cmd + ["pub"] + common, **kw)
        procs.append(pub)
        try:
            pout, perr = pub.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            pout, perr = _stop_process(pub)
            res.error = f"publisher did not finish within {timeout_s:.0f} s"
        # the subscriber ends by itself once the last frame arrived; a lost last frame needs a
        # nudge
        try:
            sout, serr = sub.communicate(timeout=1.0)
        except subprocess.TimeoutExpired:
            sout, serr = _stop_process(sub)
        pr, sr = _result_line(pout), _result_line(sout)
        # Fast DDS logs to stdout
        res.dds_errors = [
            ln
            for ln in (_ANSI.sub("", t).strip() for t in (pout + serr + sout + perr).splitlines())
            if " Error]" in ln
        ]
        if "error" in pr:
            res.error = pr["error"]
        elif not pr or not sr:
            tail = (perr if not pr else serr).strip().splitlines()[-3:]
            res.error = res.error or (
                "child failed: " + " | ".join(tail) if tail else "child gave no result"
            )
        res.sent = int(pr.get("sent", 0))
        res.received = int(sr.get("received", 0))
        for k in ("send_rate_hz", "publish_p50_ms"):
            setattr(res, k, pr.get(k))
        for k in ("recv_rate_hz", "p50_ms", "p95_ms", "max_ms"):
            setattr(res, k, sr.get(k))
        if res.sent:
            res.loss = max(0.0, 1.0 - res.received / res.sent)
        return res
    finally:
        for p in procs:
            if p.poll() is None:
                _stop_process(p, grace_s=2.0)


def cases(
    payloads: Sequence[str], profiles: Sequence[bool], qoses: Sequence[str]
) -> list[tuple[str, bool, str]]:
    return [(p, pr, q) for p in payloads for pr in profiles for q in qoses]


def summary(results: Sequence[CaseResult], frames: int, rate_hz: float) -> dict:
    """Build the --json object: every case, plus headline keys for the default setup.

    The default setup is the profile on, reliable QoS.
    """
    out: dict = {"frames": frames, "rate_hz": rate_hz}
    for r in results:
        for k in ("p50_ms", "p95_ms", "loss", "recv_rate_hz"):
            out[f"{r.key}_{k}"] = getattr(r, k)
        if r.profile and r.qos == "reliable":
            out[f"{r.payload}_p50_ms"] = r.p50_ms
            out[f"{r.payload}_p95_ms"] = r.p95_ms
            out[f"{r.payload}_loss"] = r.loss
    out["cases"] = [dict(asdict(r), key=r.key) for r in results]
    return out


def format_table(results: Sequence[CaseResult]) -> str:
    def f(v: float | None, fmt: str) -> str:
        return "-" if v is None else format(v, fmt)

    head = (
        f"{'payload':<16} {'profile':<9} {'qos':<9} {'sent':>5} {'recv':>5} {'loss':>6} "
        f"{'p50 ms':>7} {'p95 ms':>7} {'max ms':>7} {'rx Hz':>6} {'pub ms':>6}"
    )
    rows = [head, "-" * len(head)]
    for r in results:
        rows.append(
            f"{r.payload:<16} {'on' if r.profile else 'off':<9} {r.qos:<9} {r.sent:>5} "
            f"{r.received:>5} "
            f"{f(None if r.loss is None else 100 * r.loss, '.1f') + '%':>6} "
            f"{f(r.p50_ms, '.2f'):>7} "
            f"{f(r.p95_ms, '.2f'):>7} {f(r.max_ms, '.1f'):>7} {f(r.recv_rate_hz, '.1f'):>6} "
            f"{f(r.publish_p50_ms, '.2f'):>6}"
            + (f"  ERROR: {r.error}" if r.error else "")
            + (
                f"  ({len(r.dds_errors)} Fast DDS errors: {r.dds_errors[0]})"
                if r.dds_errors
                else ""
            )
        )
    return "\n".join(rows)


# ================================================================================== CLI
def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--quick", action="store_true", help=f"{DEFAULTS.quick_frames} frames per case"
    )
    parser.add_argument(
        "--frames",
        type=int,
        default=None,
        help=f"measured frames per case (default {DEFAULTS.frames})",
    )
    parser.add_argument(
        "--rate", type=float, default=DEFAULTS.rate_hz, help="publish rate in Hz (default 30)"
    )
    parser.add_argument(
        "--payload",
        action="append",
        choices=tuple(PAYLOADS),
        default=None,
        help="only this payload (repeatable; default all)",
    )
    parser.add_argument(
        "--qos",
        action="append",
        choices=QOS_NAMES,
        default=None,
        help="only this QoS (repeatable; default reliable and sensor)",
    )
    parser.add_argument(
        "--profile",
        choices=("both", "on", "off"),
        default="both",
        help="with the project's Fast DDS profile, without it, or both (default)",
    )
    parser.add_argument(
        "--domain-id",
        type=int,
        default=None,
        help="ROS_DOMAIN_ID for the children (default: inherited)",
    )
    parser.add_argument(
        "--json", action="store_true", help="print one JSON object instead of the table"
    )


def run(args: argparse.Namespace) -> int:
    frames = (
        args.frames
        if args.frames is not None
        else (DEFAULTS.quick_frames if args.quick else DEFAULTS.frames)
    )
    if frames < 1:
        raise InputError(f"--frames must be >= 1, got {frames}")
    if not args.rate > 0:
        raise InputError(f"--rate must be > 0, got {args.rate}")
    try:
        import rclpy  # noqa: F401
        import ego2hands_msgs.msg  # noqa: F401
    except ImportError as err:
        raise Ego2HandsError(
            f"bench transport needs rclpy and ego2hands_msgs ({err}); install with make setup"
        ) from err
    profiles = {"both": (True, False), "on": (True,), "off": (False,)}[args.profile]
    todo = cases(args.payload or tuple(PAYLOADS), profiles, args.qos or QOS_NAMES)
    results: list[CaseResult] = []

    def on_term(*_: object) -> None:
        # SIGTERM: the same clean-up as Ctrl-C (run_case stops its children)
        raise KeyboardInterrupt

    old_term = signal.signal(signal.SIGTERM, on_term)
    try:
        for payload, profile, qos in todo:
            if not args.json:
                print(
                    f"... {payload} profile={'on' if profile else 'off'} qos={qos}",
                    file=sys.stderr,
                    flush=True,
                )
            results.append(
                run_case(payload, profile, qos, frames, args.rate, domain_id=args.domain_id)
            )
    except KeyboardInterrupt:
        print("interrupted; children stopped", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, old_term)
    if args.json:
        print(json.dumps(summary(results, frames, args.rate), indent=1))
    else:
        print(
            f"{frames} frames per case at {args.rate:g} Hz, latency = receive wall time - header "
            "stamp"
        )
        print(format_table(results))
    return 1 if any(r.error for r in results) else 0


if __name__ == "__main__":
    sys.exit(_child_main(sys.argv[1:]))
