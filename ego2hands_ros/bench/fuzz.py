# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands bench fuzz``: mutated copies of a bag through every bag consumer.

Each case copies the base bag (``bags/sample`` plus its ground truth copied onto the prediction
topics, so ``eval bag`` scores recorded predictions without running the networks; once with zstd
chunks, once uncompressed), applies one mutation (bit flips, a truncation, a zeroed range, a
spliced range, a bad ``metadata.yaml``, a wrong schema, damaged CDR payloads) and runs it through
``bag info``, a short ``bag play`` (rate 50, private ROS domain, loopback only),
``eval bag`` and the reader API (:class:`~ego2hands_ros.bags.BagReader`, every message decoded).

An outcome is ``ok`` (a result), ``error`` (exit 1 with exactly one ``error: ...`` line, or a
:class:`~ego2hands_ros.core.errors.Ego2HandsError` from the API), ``crash`` (an exception escaping
the CLI's ``main()`` or the API, any other exit code, or the worker process dying) or ``hang`` (no
answer within the case timeout; the worker is killed and replaced).

The CLI runs in long-lived worker processes that call the same ``main()`` the console script calls,
so that 1,000 cases do not pay 4,000 interpreter starts; every case gets a fresh copy of the bag.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import queue
import random
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

HELP = "mutated bags through bag info/play, eval bag and the reader: results or clean errors only"

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "bags" / "sample"
MUTATIONS = ("bitflip", "truncate", "zero", "splice", "metadata", "schema", "cdr")
TARGETS = ("info", "play", "eval", "reader")
GT_PREFIX, PRED_PREFIX = "/hands/gt/", "/hands/"


@dataclass(frozen=True)
class FuzzConfig:
    """Defaults of one fuzz run."""

    n: int = 100
    seed: int = 0
    jobs: int = 1  # worker processes (the machine may have 2 shared cores)
    timeout_s: float = 60.0  # per target and case; past it the case is a hang
    play_rate: float = 50.0
    domain_id: int = 77  # private ROS domain for play (with loopback-only discovery)


DEFAULTS = FuzzConfig()


@dataclass
class CaseResult:
    index: int
    mutation: str
    detail: str
    outcomes: dict[str, str] = field(default_factory=dict)  # target -> ok | error | crash | hang
    messages: dict[str, str] = field(default_factory=dict)  # target -> error line or crash text

    @property
    def crashed(self) -> bool:
        return "crash" in self.outcomes.values()

    @property
    def hung(self) -> bool:
        return "hang" in self.outcomes.values()


# ------------------------------------------------------------------------------------- base bag
def make_base(src: Path, out: Path, compress: bool = True) -> Path:
    """``src`` with every /hands/gt/* topic also written as its /hands/* prediction topic."""
    from ..bags import BagReader, BagWriter

    r = BagReader(src)
    with BagWriter(out, compress=compress) as w:
        for t, info in r.topics.items():
            w.add_topic(t, info.msgtype)
            if t.startswith(GT_PREFIX):
                w.add_topic(PRED_PREFIX + t[len(GT_PREFIX) :], info.msgtype)
        for m in r.messages():
            w.write(m.topic, m.log_time_ns, m.data)
            if m.topic.startswith(GT_PREFIX):
                w.write(PRED_PREFIX + m.topic[len(GT_PREFIX) :], m.log_time_ns, m.data)
    return out


# ------------------------------------------------------------------------------------ mutations
def _mcap_of(bag: Path) -> Path:
    return next(bag.glob("*.mcap"))


def _rand_range(rng: random.Random, size: int, max_len: int) -> tuple[int, int]:
    n = rng.randint(1, max(1, min(max_len, size)))
    a = rng.randrange(0, max(1, size - n))
    return a, n


def _bitflip(bag: Path, rng: random.Random) -> str:
    f = _mcap_of(bag)
    data = bytearray(f.read_bytes())
    k = rng.choice((1, 1, 2, 4, 16, 64))
    for _ in range(k):
        i = rng.randrange(len(data))
        data[i] ^= 1 << rng.randrange(8)
    f.write_bytes(bytes(data))
    return f"{k} bit(s) flipped"


def _truncate(bag: Path, rng: random.Random) -> str:
    f = _mcap_of(bag)
    data = f.read_bytes()
    cut = rng.choice(
        (rng.randrange(len(data)), len(data) - rng.randint(1, 512), rng.randint(0, 64))
    )
    f.write_bytes(data[: max(0, cut)])
    return f"truncated to {max(0, cut)} of {len(data)} bytes"


def _zero(bag: Path, rng: random.Random) -> str:
    f = _mcap_of(bag)
    data = bytearray(f.read_bytes())
    a, n = _rand_range(rng, len(data), rng.choice((8, 256, 4096, 65536)))
    data[a : a + n] = bytes(n)
    f.write_bytes(bytes(data))
    return f"{n} bytes zeroed at {a}"


def _splice(bag: Path, rng: random.Random) -> str:
    f = _mcap_of(bag)
    data = f.read_bytes()
    a, n = _rand_range(rng, len(data), rng.choice((16, 1024, 65536)))
    b = rng.randrange(len(data))
    if rng.random() < 0.5:  # overwrite at b with the bytes from a
        out = data[:b] + data[a : a + n] + data[b + n :]
        how = "copied over"
    else:  # insert (the file grows)
        out = data[:b] + data[a : a + n] + data[b:]
        how = "inserted"
    f.write_bytes(out[: len(data) + n])
    return f"{n} bytes from {a} {how} at {b}"


_BAD_METADATA = (
    "",
    "\x00\x01\x02garbage",
    "[]",
    "42",
    "rosbag2_bagfile_information: 5",
    "rosbag2_bagfile_information: {}",
    "rosbag2_bagfile_information: {storage_identifier: sqlite3, relative_file_paths: [S]}",
    "rosbag2_bagfile_information: {storage_identifier: mcap, relative_file_paths: 7}",
    "rosbag2_bagfile_information: {storage_identifier: mcap, relative_file_paths: [7, null]}",
    "rosbag2_bagfile_information: {storage_identifier: mcap, relative_file_paths: [../../S]}",
    "rosbag2_bagfile_information: {storage_identifier: mcap, relative_file_paths: [/etc/passwd]}",
    "rosbag2_bagfile_information: {storage_identifier: mcap, relative_file_paths: [.]}",
    "rosbag2_bagfile_information: {storage_identifier: mcap, relative_file_paths: [missing.mcap]}",
    "rosbag2_bagfile_information: {storage_identifier: [mcap], relative_file_paths: [S]}",
    "!!python/object/apply:os.system ['true']",
    "a: [unclosed",
    "rosbag2_bagfile_information: &a [*a]",
)


def _metadata(bag: Path, rng: random.Random) -> str:
    meta = bag / "metadata.yaml"
    text = meta.read_text()
    mcap_name = _mcap_of(bag).name
    choice = rng.randrange(len(_BAD_METADATA) + 3)
    if choice < len(_BAD_METADATA):
        meta.write_text(
            _BAD_METADATA[choice]
            .replace("[S]", f"[{mcap_name}]")
            .replace("../../S", "../../etc/passwd")
        )
        return f"metadata.yaml replaced by {_BAD_METADATA[choice][:60]!r}"
    if choice == len(_BAD_METADATA):
        meta.unlink()
        return "metadata.yaml deleted"
    data = bytearray(text.encode())
    for _ in range(rng.randint(1, 8)):
        data[rng.randrange(len(data))] = rng.randrange(256)
    meta.write_bytes(bytes(data))
    return "metadata.yaml bytes replaced"


def _read_mcap(f: Path) -> tuple[dict, dict, list]:
    """(schemas, channels, [(channel_id, log_time, publish_time, data)]) of an intact .mcap."""
    from mcap.reader import make_reader

    with f.open("rb") as s:
        rd = make_reader(s)
        summary = rd.get_summary()
        messages = [
            (m.channel_id, m.log_time, m.publish_time, bytes(m.data))
            for _, _, m in rd.iter_messages(log_time_order=False)
        ]
    return dict(summary.schemas), dict(summary.channels), messages


def _write_mcap(f: Path, schemas: dict, channels: dict, messages: list, channel_fn=None) -> None:
    """Write a well-formed .mcap, with a channel's schema changed where ``channel_fn`` says so.

    ``channel_fn(cid, channel, writer, sid_map)`` returns ``(schema_id, encoding)`` (None:
    unchanged).
    """
    from mcap.writer import Writer

    out = f.with_suffix(".tmp")
    with out.open("wb") as s:
        w = Writer(s)
        w.start(profile="ros2", library="ego2hands fuzz")
        sid_map = {
            sid: w.register_schema(sch.name, sch.encoding, sch.data)
            for sid, sch in schemas.items()
        }
        cid_map = {}
        for cid, c in channels.items():
            sid, enc = channel_fn(cid, c, w, sid_map) if channel_fn else (None, None)
            sid = sid_map.get(c.schema_id, 0) if sid is None else sid
            cid_map[cid] = w.register_channel(
                c.topic, enc or c.message_encoding, sid, dict(c.metadata)
            )
        for cid, log, pub, data in messages:
            w.add_message(cid_map[cid], log_time=log, publish_time=pub, data=data)
        w.finish()
    out.replace(f)


def _schema(bag: Path, rng: random.Random) -> str:
    """Make one channel's schema wrong.

    Another type, an unknown type, junk text, none, or another message encoding.
    """
    f = _mcap_of(bag)
    schemas, channels, messages = _read_mcap(f)
    victim = rng.choice(sorted(channels))
    ch = channels[victim]
    others = [s for sid, s in schemas.items() if sid != ch.schema_id]
    kind = rng.choice(("other_type", "unknown_type", "junk_text", "no_schema", "encoding"))

    def channel_fn(cid, c, w, sid_map):
        if cid != victim:
            return None, None
        if kind == "other_type" and others:
            o = rng.choice(others)
            return w.register_schema(o.name, o.encoding, o.data), None
        if kind == "unknown_type":
            return w.register_schema("nope_msgs/msg/Nothing", "ros2msg", b"int32 x"), None
        if kind == "junk_text":
            junk = b"flt64[ x\n\x00\xff"
            return w.register_schema(schemas[c.schema_id].name, "ros2msg", junk), None
        if kind == "no_schema":
            return 0, None
        return None, "json"

    _write_mcap(f, schemas, channels, messages, channel_fn)
    return f"schema of {ch.topic}: {kind}"


def _cdr(bag: Path, rng: random.Random) -> str:
    """Damage a few messages' CDR payloads (bits flipped, cut, zeroed, grown) in a sound file."""
    f = _mcap_of(bag)
    schemas, channels, messages = _read_mcap(f)
    k = rng.choice((1, 1, 3, 10))
    how = []
    for _ in range(k):
        i = rng.randrange(len(messages))
        cid, log, pub, data = messages[i]
        d = bytearray(data)
        kind = rng.choice(("flip", "cut", "zero", "grow", "header"))
        if kind == "flip" and d:
            for _ in range(rng.randint(1, 8)):
                j = rng.randrange(len(d))
                d[j] ^= 1 << rng.randrange(8)
        elif kind == "cut":
            d = d[: rng.randrange(len(d) + 1)]
        elif kind == "zero" and d:
            a, n = _rand_range(rng, len(d), 64)
            d[a : a + n] = bytes(n)
        elif kind == "grow":
            d += bytes(rng.randrange(256) for _ in range(rng.randint(1, 64)))
        elif d:  # the 4-byte encapsulation header and the first length/count fields
            for j in range(min(len(d), 16)):
                if rng.random() < 0.3:
                    d[j] = rng.randrange(256)
        messages[i] = (cid, log, pub, bytes(d))
        how.append(f"{channels[cid].topic}:{kind}")
    _write_mcap(f, schemas, channels, messages)
    return f"{k} message(s) damaged ({', '.join(how)})"


MUTATORS = {
    "bitflip": _bitflip,
    "truncate": _truncate,
    "zero": _zero,
    "splice": _splice,
    "metadata": _metadata,
    "schema": _schema,
    "cdr": _cdr,
}


def mutate(base: Path, out: Path, mutation: str, rng: random.Random) -> str:
    """Write a copy of ``base`` at ``out`` with one mutation applied; return what was done."""
    shutil.copytree(base, out)
    return MUTATORS[mutation](out, rng)


# ---------------------------------------------------------------------------------- worker side
def _cli_case(argv: list[str]) -> tuple[str, str]:
    """Run the CLI's main() as the console script would; classify its exit."""
    from ..cli.main import main

    err, out = io.StringIO(), io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            rc = main(argv)
    except SystemExit as ex:  # argparse errors exit 2
        rc = ex.code if isinstance(ex.code, int) else 1
    except BaseException:  # noqa: BLE001 - that is exactly what we are looking for
        return "crash", traceback.format_exc()[-2000:]
    text = err.getvalue()
    errors = [ln for ln in text.splitlines() if ln.startswith("error:")]
    if rc == 0 and "Traceback" not in text:
        return "ok", ""
    if rc == 1 and len(errors) == 1 and "Traceback" not in text:
        return "error", errors[0]
    return "crash", f"rc {rc}; stderr: {text[-2000:]}"


def _reader_case(bag: str) -> tuple[str, str]:
    from ..bags import BagReader
    from ..core.errors import Ego2HandsError

    try:
        r = BagReader(bag)
        n = sum(1 for _ in r.decoded())
        return "ok", f"{n} messages"
    except Ego2HandsError as err:
        return "error", f"{type(err).__name__}: {err}"
    except BaseException:  # noqa: BLE001
        return "crash", traceback.format_exc()[-2000:]


def run_target(target: str, bag: str, play_rate: float) -> tuple[str, str]:
    if target == "info":
        return _cli_case(["bag", "info", bag])
    if target == "play":
        return _cli_case(["bag", "play", bag, "-r", str(play_rate)])
    if target == "eval":
        # --pred the bag itself: recorded predictions only (never the minutes-long offline run)
        return _cli_case(["eval", "bag", bag, "--pred", bag, "--json", "--no-progress"])
    if target == "reader":
        return _reader_case(bag)
    raise ValueError(target)


def worker_main() -> int:
    """One JSON answer per request line on the original stdout (the CLI's prints are captured)."""
    proto = os.fdopen(os.dup(1), "w", buffering=1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)  # C-level prints (rclpy logging) must not mix with the protocol
    for line in sys.stdin:
        req = json.loads(line)
        status, msg = run_target(req["target"], req["bag"], req["play_rate"])
        proto.write(json.dumps({"status": status, "message": msg}) + "\n")
    return 0


# ---------------------------------------------------------------------------------- parent side
class Worker:
    """One worker process; ``ask`` returns (status, message), or ('hang', ...) after killing it."""

    def __init__(self, cfg: FuzzConfig, log_path: Path) -> None:
        env = dict(
            os.environ,
            ROS_DOMAIN_ID=str(cfg.domain_id),
            ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
            OMP_NUM_THREADS="1",
            PYTHONUNBUFFERED="1",
        )
        env.setdefault("PYTHONPATH", str(REPO))
        self.log = log_path.open("ab")
        cmd = [sys.executable, "-m", "ego2hands_ros.bench.fuzz", "--worker"]
        self.proc = subprocess.Popen(
            cmd,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self.log,
            env=env,
            start_new_session=True,
        )

    def ask(self, target: str, bag: str, cfg: FuzzConfig) -> tuple[str, str]:
        req = json.dumps({"target": target, "bag": bag, "play_rate": cfg.play_rate}) + "\n"
        try:
            self.proc.stdin.write(req.encode())
            self.proc.stdin.flush()
        except BrokenPipeError:
            return "crash", f"worker exited with {self.proc.poll()}"
        ready, _, _ = select.select([self.proc.stdout], [], [], cfg.timeout_s)
        if not ready:
            self.kill()
            return "hang", f"no answer within {cfg.timeout_s:.0f} s"
        line = self.proc.stdout.readline()
        if not line:
            rc = self.proc.wait(10)
            return "crash", f"worker died (exit {rc})"
        d = json.loads(line)
        return d["status"], d["message"]

    def alive(self) -> bool:
        return self.proc.poll() is None

    def kill(self) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(10)

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.stdin.close()
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.kill()
        self.log.close()


BASES = ("zstd", "plain")  # chunk compression of the base copy a case mutates


def plan(cfg: FuzzConfig) -> list[tuple[int, str, str, int]]:
    """(index, mutation, base, seed) of every case: mutations in turn, on both bases in turn."""
    rng = random.Random(cfg.seed)
    m = len(MUTATIONS)
    return [(i, MUTATIONS[i % m], BASES[(i // m) % 2], rng.randrange(2**31)) for i in range(cfg.n)]


def run_fuzz(
    cfg: FuzzConfig,
    base_src: Path = SAMPLE,
    progress: Callable[[CaseResult, int], None] | None = None,
) -> dict:
    """Run ``cfg.n`` cases; returns the summary dict (what ``--json`` prints)."""
    from ..core.errors import BagError

    if cfg.n < 1:
        raise BagError(f"--n must be at least 1, got {cfg.n}")
    if cfg.jobs < 1:
        raise BagError(f"--jobs must be at least 1, got {cfg.jobs}")
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="ego2hands_fuzz_") as tmp:
        tmp = Path(tmp)
        for b in BASES:
            (tmp / b).mkdir()
        bases = {b: make_base(base_src, tmp / b / "sample", compress=(b == "zstd")) for b in BASES}
        cases: queue.Queue[tuple[int, str, str, int]] = queue.Queue()
        for c in plan(cfg):
            cases.put(c)
        results: list[CaseResult] = []
        lock = threading.Lock()
        stop = threading.Event()  # Ctrl-C / SIGTERM: finish the cases in hand, report what ran

        def loop(slot: int) -> None:
            worker = Worker(cfg, tmp / f"worker{slot}.log")
            try:
                while not stop.is_set():
                    try:
                        i, mutation, base, seed = cases.get_nowait()
                    except queue.Empty:
                        return
                    bag = tmp / f"case{i}" / "sample"
                    bag.parent.mkdir()
                    detail = mutate(bases[base], bag, mutation, random.Random(seed))
                    res = CaseResult(i, mutation, f"{base} base: {detail}")
                    for target in TARGETS:
                        if not worker.alive():
                            worker.close()
                            worker = Worker(cfg, tmp / f"worker{slot}.log")
                        status, msg = worker.ask(target, str(bag), cfg)
                        res.outcomes[target] = status
                        res.messages[target] = msg
                    shutil.rmtree(bag.parent, ignore_errors=True)
                    with lock:
                        results.append(res)
                        if progress is not None:
                            progress(res, len(results))
            finally:
                worker.kill()
                worker.close()

        threads = [threading.Thread(target=loop, args=(k,), daemon=True) for k in range(cfg.jobs)]
        old = signal.signal(signal.SIGTERM, lambda *_: stop.set())
        try:
            for t in threads:
                t.start()
            while any(t.is_alive() for t in threads):
                try:
                    for t in threads:
                        t.join(0.5)
                except KeyboardInterrupt:
                    stop.set()
        finally:
            signal.signal(signal.SIGTERM, old)
    out = summarise(sorted(results, key=lambda r: r.index), cfg, time.monotonic() - t0)
    out["interrupted"] = stop.is_set()
    return out


def summarise(results: list[CaseResult], cfg: FuzzConfig, wall_s: float) -> dict:
    by_target = {t: dict.fromkeys(("ok", "error", "crash", "hang"), 0) for t in TARGETS}
    by_mutation: dict[str, dict[str, int]] = {}
    for r in results:
        for t, s in r.outcomes.items():
            by_target[t][s] += 1
        m = by_mutation.setdefault(r.mutation, {"cases": 0, "crashes": 0, "hangs": 0})
        m["cases"] += 1
        m["crashes"] += r.crashed
        m["hangs"] += r.hung
    bad = [asdict(r) for r in results if r.crashed or r.hung]
    return {
        "cases": len(results),
        "crashes": sum(r.crashed for r in results),
        "hangs": sum(r.hung for r in results),
        "seed": cfg.seed,
        "jobs": cfg.jobs,
        "timeout_s": cfg.timeout_s,
        "wall_s": round(wall_s, 1),
        "by_target": by_target,
        "by_mutation": by_mutation,
        "failures": bad[:50],
    }


# ------------------------------------------------------------------------------------------ CLI
def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--n", type=int, default=DEFAULTS.n, help=f"cases (default {DEFAULTS.n})")
    parser.add_argument("--seed", type=int, default=DEFAULTS.seed, help="seed of the mutations")
    parser.add_argument("--jobs", type=int, default=DEFAULTS.jobs, help="worker processes at once")
    parser.add_argument(
        "--timeout",
        type=float,
        default=DEFAULTS.timeout_s,
        metavar="SEC",
        help="per target and case: past it the case counts as a hang",
    )
    parser.add_argument("--bag", type=Path, default=SAMPLE, help="base bag (default bags/sample)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    cfg = FuzzConfig(n=args.n, seed=args.seed, jobs=args.jobs, timeout_s=args.timeout)

    def progress(res: CaseResult, done: int) -> None:
        if res.crashed or res.hung:
            print(f"case {res.index} ({res.detail}): {res.outcomes}", file=sys.stderr)
        if done % 50 == 0:
            print(f"{done}/{cfg.n} cases", file=sys.stderr)

    s = run_fuzz(cfg, args.bag, progress)
    if args.json:
        print(json.dumps(s))
    else:
        if s["interrupted"]:
            print(f"interrupted: {s['cases']} of {cfg.n} cases ran")
        print(
            f"{s['cases']} cases, {s['crashes']} crashes, {s['hangs']} hangs in "
            f"{s['wall_s']:.0f} s (seed {s['seed']}, {s['jobs']} worker(s))"
        )
        for t, c in s["by_target"].items():
            print(f"  {t:<7} " + "  ".join(f"{k} {v}" for k, v in c.items()))
        for m, c in s["by_mutation"].items():
            print(f"  {m:<9} cases {c['cases']}, crashes {c['crashes']}, hangs {c['hangs']}")
        for f in s["failures"][:10]:
            print(f"  case {f['index']} {f['mutation']} ({f['detail']}): {f['outcomes']}")
    return 0 if s["crashes"] == 0 and s["hangs"] == 0 else 1


if __name__ == "__main__":
    if sys.argv[1:] == ["--worker"]:
        sys.exit(worker_main())
