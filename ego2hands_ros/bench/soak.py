# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands bench soak``: the four nodes at 30 Hz for minutes; memory, drops, latency over time.

The four stage nodes run as separate processes (as ``ego2hands run`` starts them, Fast DDS profile
and CPU pinning included). Frames of a bag (default ``bags/sample``, played forwards then backwards
so the loop is smooth) are published from this process at ``--rate`` with fresh header stamps
(``time.time_ns()`` at publish: a looping bag's own stamps would jump back at every loop and make
the nodes reset), and ``hands/tracks`` is subscribed. Every ``--sample-s`` seconds one sample is
taken: the resident memory (VmRSS from /proc) of each node process, and for the frames sent in that
window how many tracks came back (drops = sent - received) and their latency (receive time - stamp,
same host and clock).

Trend: a least-squares line through the samples after ``--warmup-s`` (allocator pools, caches and
MediaPipe's graph settle in the first seconds): per node, the memory change that line predicts over
the measured span, in % of its start value ("flat" when within 5 %); for drops per window and the
latency p50, the slope per minute. What it idealises: one source of frames on the same host, the
same few hundred frames over and over (no new image content), no subscribers to the viewer topics.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..core.errors import InputError

HELP = "the four nodes at 30 Hz for --minutes: memory per node, drops and latency over time, trend"


@dataclass(frozen=True)
class SoakConfig:
    """Defaults of one soak run."""

    minutes: float = 10.0
    rate_hz: float = 30.0
    sample_s: float = 10.0
    warmup_s: float = 60.0  # samples before this are shown but not used for the trend
    start_timeout_s: float = 180.0
    flat_pct: float = 5.0  # the target: memory change over the run within this


DEFAULTS = SoakConfig()


def rss_mb(pid: int) -> float | None:
    """Resident memory of a process in MB (VmRSS), None when it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except (OSError, ValueError, IndexError):
        return None
    return None


def trend(t_s: list[float], values: list[float]) -> tuple[float, float] | None:
    """(slope per minute, change over the span in % of the fitted start) of a least-squares fit."""
    t = np.asarray(t_s, float)
    v = np.asarray(values, float)
    ok = np.isfinite(v)
    if ok.sum() < 3 or np.ptp(t[ok]) <= 0:
        return None
    slope, icpt = np.polyfit(t[ok] / 60.0, v[ok], 1)
    start = slope * t[ok][0] / 60.0 + icpt
    span_min = np.ptp(t[ok]) / 60.0
    pct = float(100.0 * slope * span_min / start) if start else float("nan")
    return float(slope), pct


def _window(bench, sent: list[int]) -> dict:
    with bench.lock:
        arrivals = {s: bench.arrivals.pop(s) for s in sent if s in bench.arrivals}
    lat = [(arrivals[s] - s) / 1e6 for s in arrivals]
    return {
        "sent": len(sent),
        "received": len(arrivals),
        "drops": len(sent) - len(arrivals),
        "latency_p50_ms": float(np.median(lat)) if lat else None,
        "latency_p95_ms": float(np.percentile(lat, 95)) if lat else None,
    }


def soak(cfg: SoakConfig, bag: Path | None = None, log: Callable[[str], object] = print) -> dict:
    from ..launcher import NODES, PipelineOptions, ProcessPipeline, child_env
    from .pipeline import _Bench, canonical3d_weights, load_frames, sample_bag_path

    if cfg.minutes <= 0 or cfg.rate_hz <= 0 or cfg.sample_s <= 0:
        raise InputError("--minutes, --rate and --sample-s must be positive")
    frames, K, source = load_frames(bag or sample_bag_path())
    res: dict = {
        "source": source,
        "minutes": cfg.minutes,
        "rate_hz": cfg.rate_hz,
        "sample_s": cfg.sample_s,
        "warmup_s": cfg.warmup_s,
        "samples": [],
        "load_avg_start": list(os.getloadavg()),
        "cpus": os.cpu_count(),
    }
    stop = {"flag": False}
    old = signal.signal(signal.SIGINT, lambda *_: stop.update(flag=True))
    with tempfile.TemporaryDirectory(prefix="ego2hands_soak_") as tmp:
        weights, random_w = canonical3d_weights(Path(tmp))
        res["canonical3d_weights"] = "random init" if random_w else weights
        pipe = ProcessPipeline(
            PipelineOptions(params={"canonical3d_node": {"weights": weights}}),
            log_dir=Path(tmp) / "logs",
        )
        # this process publishes the images: the nodes' Fast DDS profile (large shared-memory
        # segment) for it too, or 640x480 frames fragment over UDP and most are lost (best effort)
        os.environ.update(child_env(PipelineOptions()))
        bench = _Bench(frames, K)
        try:
            pipe.start()
            period = 1.0 / cfg.rate_hz
            i, t0 = 0, time.monotonic()
            while not bench.arrivals:  # start-up: publish until the first tracks come back
                if pipe.failed() or time.monotonic() - t0 > cfg.start_timeout_s or stop["flag"]:
                    raise InputError(f"the pipeline did not start (exited: {pipe.failed()})")
                bench.publish(i)
                i += 1
                time.sleep(period)
            res["startup_s"] = round(time.monotonic() - t0, 1)
            bench.reset()
            log(
                f"pipeline up after {res['startup_s']} s; soaking {cfg.minutes:g} min at "
                f"{cfg.rate_hz:g} Hz"
            )
            t_start = time.monotonic()
            end = t_start + cfg.minutes * 60.0
            next_sample = t_start + cfg.sample_s
            sent: list[tuple[int, float]] = []  # (stamp, monotonic send time)
            n = 0
            while time.monotonic() < end and not stop["flag"]:
                target = t_start + n * period
                delay = target - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                sent.append((bench.publish(i), time.monotonic()))
                i += 1
                n += 1
                now = time.monotonic()
                if now >= next_sample:
                    # frames sent in the last second may still be in flight: the next window's
                    done = [st for st, ts in sent if ts <= now - 1.0]
                    sent = [(st, ts) for st, ts in sent if ts > now - 1.0]
                    s = {
                        "t_s": round(now - t_start, 1),
                        **_window(bench, done),
                        "rss_mb": {nd: rss_mb(p.pid) for nd, p in pipe.procs.items()},
                        "load_avg": round(os.getloadavg()[0], 2),
                    }
                    res["samples"].append(s)
                    log(
                        f"t={s['t_s']:7.1f} s  rss "
                        + " ".join(
                            f"{k.split('_')[0]} {v:.0f}" for k, v in s["rss_mb"].items() if v
                        )
                        + f" MB  drops {s['drops']}/{s['sent']}  p50 "
                        f"{s['latency_p50_ms'] or 0:.0f} ms"
                    )
                    next_sample = now + cfg.sample_s
                if pipe.failed():
                    res["error"] = f"a node exited: {pipe.failed()}"
                    break
            res["stages"] = {k: dict(v) for k, v in bench.diag.items()}
        finally:
            signal.signal(signal.SIGINT, old)
            bench.close()
            pipe.stop()
    res["load_avg_end"] = list(os.getloadavg())
    res.update(summarise(res["samples"], NODES, cfg))
    return res


def summarise(samples: list[dict], nodes: Sequence[str], cfg: SoakConfig) -> dict:
    used = [s for s in samples if s["t_s"] >= cfg.warmup_s] or samples
    t = [s["t_s"] for s in used]
    out_nodes = {}
    for nd in nodes:
        v = [s["rss_mb"].get(nd) or float("nan") for s in used]
        tr = trend(t, v)
        out_nodes[nd] = {
            "rss_first_mb": v[0] if v else None,
            "rss_last_mb": v[-1] if v else None,
            "rss_max_mb": float(np.nanmax(v)) if v else None,
            "slope_mb_per_min": tr[0] if tr else None,
            "change_pct": tr[1] if tr else None,
        }
    drops = [float(s["drops"]) for s in used]
    p50 = [s["latency_p50_ms"] if s["latency_p50_ms"] is not None else float("nan") for s in used]
    sent = sum(s["sent"] for s in samples)
    lost = sum(s["drops"] for s in samples)
    dtr, ltr = trend(t, drops), trend(t, p50)
    changes = [d["change_pct"] for d in out_nodes.values() if d["change_pct"] is not None]
    return {
        "nodes": out_nodes,
        "sent": sent,
        "drops": lost,
        "drop_pct": round(100.0 * lost / sent, 2) if sent else None,
        "drops_per_window_slope_per_min": dtr[0] if dtr else None,
        "latency_p50_ms": float(np.nanmedian(p50)) if used else None,
        "latency_p50_slope_ms_per_min": ltr[0] if ltr else None,
        "memory_flat": bool(changes) and all(abs(c) <= cfg.flat_pct for c in changes),
        "samples_in_trend": len(used),
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--minutes", type=float, default=DEFAULTS.minutes, help="soak duration")
    parser.add_argument("--rate", type=float, default=DEFAULTS.rate_hz, help="frames per second")
    parser.add_argument(
        "--sample-s", type=float, default=DEFAULTS.sample_s, help="seconds per sample"
    )
    parser.add_argument(
        "--warmup-s",
        type=float,
        default=DEFAULTS.warmup_s,
        help="samples before this are not used for the trend",
    )
    parser.add_argument(
        "--bag", type=Path, default=None, help="frames from this bag (default bags/sample)"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    cfg = SoakConfig(
        minutes=args.minutes, rate_hz=args.rate, sample_s=args.sample_s, warmup_s=args.warmup_s
    )
    res = soak(cfg, args.bag, log=lambda m: print(m, file=sys.stderr, flush=True))
    if args.json:
        print(json.dumps(res))
        return 0 if "error" not in res else 1
    print(
        f"soak {cfg.minutes:g} min at {cfg.rate_hz:g} Hz on {res['source']} "
        f"(load average {res['load_avg_start'][0]:.1f} -> {res['load_avg_end'][0]:.1f}, "
        f"{res['cpus']} CPUs)"
    )
    print(
        f"{'node':<18}{'RSS first MB':>13}{'last MB':>9}{'max MB':>8}{'MB/min':>8}{'change %':>10}"
    )
    for nd, d in res["nodes"].items():
        f = lambda v, s=".1f": "-" if v is None else format(v, s)  # noqa: E731
        print(
            f"{nd:<18}{f(d['rss_first_mb']):>13}{f(d['rss_last_mb']):>9}{f(d['rss_max_mb']):>8}"
            f"{f(d['slope_mb_per_min'], '.2f'):>8}{f(d['change_pct'], '.2f'):>10}"
        )
    print(
        f"frames {res['sent']}, drops {res['drops']} ({res['drop_pct']} %), drops per window "
        "slope "
        f"{res['drops_per_window_slope_per_min']} /min; latency p50 {res['latency_p50_ms']} ms, "
        f"slope {res['latency_p50_slope_ms_per_min']} ms/min; memory flat within "
        f"{cfg.flat_pct:g} %: {res['memory_flat']}"
    )
    if "error" in res:
        print(f"error: {res['error']}", file=sys.stderr)
        return 1
    return 0
