# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Killed writers, damaged files and a full disk: what survives, and what `bag recover` rebuilds.

Also what it says was lost.
"""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
from pathlib import Path
from typing import Callable

import pytest

from ego2hands_ros.bags import BagReader, BagWriter
from ego2hands_ros.bags.recover import recover
from ego2hands_ros.core.errors import BagError

from .conftest import run_cli

TOPIC = "/chatter"
TYPE = "std_msgs/msg/String"

#: a child that writes FLUSHED messages, flushes, writes UNFLUSHED more, says so, waits for a kill
CHILD = """
import sys, time
from ego2hands_ros.bags import BagWriter
from ego2hands_ros.bags.typestore import get_typestore
String = get_typestore().types["std_msgs/msg/String"]
w = BagWriter(sys.argv[1])
w.add_topic("/chatter", "std_msgs/msg/String")
for i in range(int(sys.argv[2])):
    w.write("/chatter", 1_000_000_000 + i, String(data="x" * 200 + str(i)))
    if i % 7 == 6:
        w.flush()
w.flush()
for i in range(int(sys.argv[3])):
    w.write("/chatter", 2_000_000_000 + i, String(data="unflushed"))
print("ready", flush=True)
time.sleep(60)
"""


def _killed_writer(out: Path, flushed: int, unflushed: int) -> Path:
    p = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(out), str(flushed), str(unflushed)],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert p.stdout.readline().strip() == "ready"
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait(10)
    partial = out.with_name(out.name + ".partial")
    assert partial.is_dir() and not out.exists()
    return partial


def test_sigkilled_writer_loses_only_the_unflushed_chunk(tmp_path: Path) -> None:
    partial = _killed_writer(tmp_path / "rec", flushed=30, unflushed=5)
    info = run_cli("bag", "info", str(partial))
    assert info.returncode == 1 and "bag recover" in info.stderr and "Traceback" not in info.stderr
    res = run_cli("bag", "recover", str(partial))
    assert res.returncode == 0, res.stderr
    assert "recovered 30 messages" in res.stdout and "lost: no byte of the file" in res.stdout
    r = BagReader(tmp_path / "rec")
    assert r.message_count == 30 and r.topics[TOPIC].count == 30
    datas = [m.data for m in r.messages()]
    assert len(set(datas)) == 30  # every flushed message once, none of the unflushed ones
    assert r.end_ns == 1_000_000_000 + 29


def test_recover_a_file_cut_inside_a_chunk(tmp_path: Path) -> None:
    partial = _killed_writer(tmp_path / "rec", flushed=30, unflushed=0)
    mcap = next(partial.glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[:-40])  # the last flushed chunk's index records cut
    rep = recover(partial, tmp_path / "out")
    assert rep.lost_bytes > 0 and rep.tail_error
    assert 23 <= rep.messages <= 30, rep.lines()  # at most the chunk being written is gone
    assert any(line.startswith("lost: the last") for line in rep.lines())
    assert BagReader(tmp_path / "out").message_count == rep.messages


def test_recover_skips_a_damaged_chunk(tmp_path: Path) -> None:
    """5 chunks, one zeroed in its compressed body: the other 4 are kept, the gap reported."""
    out = tmp_path / "bag"
    from ego2hands_ros.bags.typestore import get_typestore

    String = get_typestore().types[TYPE]
    with BagWriter(out) as w:
        w.add_topic(TOPIC, TYPE)
        for i in range(50):
            w.write(TOPIC, 10**9 * (i + 1), String(data=f"message {i} " * 50))
            if i % 10 == 9:
                w.flush()
    mcap = next(out.glob("*.mcap"))
    from mcap.reader import make_reader

    with mcap.open("rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    assert len(chunks) == 5
    c = chunks[2]
    data = bytearray(mcap.read_bytes())
    body = c.chunk_start_offset + c.chunk_length - c.compressed_size
    data[body : body + c.compressed_size] = bytes(c.compressed_size)
    mcap.write_bytes(bytes(data))
    res = run_cli("bag", "recover", str(out), "--json")
    assert res.returncode == 0, res.stderr
    import json

    d = json.loads(res.stdout)
    assert d["messages"] == 40
    assert d["damaged_chunks"] == [[21 * 10**9, 30 * 10**9]]
    assert Path(d["output"]) == tmp_path / "bag_recovered"
    assert BagReader(tmp_path / "bag_recovered").message_count == 40


@pytest.mark.parametrize("make", ["missing", "not_mcap", "empty_dir", "magic_only"])
def test_recover_bad_input(tmp_path: Path, make: str) -> None:
    p = tmp_path / "x"
    if make == "not_mcap":
        p = tmp_path / "x.mcap"
        p.write_bytes(b"hello world, not an mcap file at all")
    elif make == "empty_dir":
        p.mkdir()
    elif make == "magic_only":
        p = tmp_path / "x.mcap"
        p.write_bytes(b"\x89MCAP0\r\n")
    res = run_cli("bag", "recover", str(p))
    assert res.returncode == 1 and "Traceback" not in res.stderr, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr


def test_writer_keeps_an_interrupted_recording(tmp_path: Path, small_bag: Path) -> None:
    """A new bag of the same name must not silently delete OUT.partial (a killed recording)."""
    partial = tmp_path / "rec.partial"
    shutil.copytree(small_bag, partial)
    with pytest.raises(BagError, match="bag recover"):
        BagWriter(tmp_path / "rec")
    assert partial.is_dir()
    BagWriter(tmp_path / "rec", overwrite=True).abort()


# -------------------------------------------------------------------------------------- full disk
def test_full_disk_finalises_what_was_written(small_tmpfs: Callable[[str], Path]) -> None:
    from ego2hands_ros.bags.typestore import get_typestore
    from ego2hands_ros.bags.writer import DiskFullError

    small_disk = small_tmpfs("3m")
    String = get_typestore().types[TYPE]
    w = BagWriter(small_disk / "bag", compress=False, reserve_bytes=1 << 20)
    w.add_topic(TOPIC, TYPE)
    with pytest.raises(DiskFullError, match="disk full") as exc:
        for i in range(10_000):
            w.write(TOPIC, 10**9 + i * 10**6, String(data=f"{i:08d}" + "y" * 100_000))
            if i % 3 == 2:
                w.flush()
    err = exc.value
    assert err.saved > 0 and err.lost >= 1
    assert str(err.saved) in str(err) and str(err.lost) in str(err)
    assert w.closed and not (small_disk / "bag.partial").exists()
    r = BagReader(small_disk / "bag")
    assert r.message_count == err.saved
    datas = [m.data for m in r.messages()]
    assert len(datas) == err.saved
    # the messages kept are the first ones, in order, with nothing missing in between
    store = get_typestore()
    nums = [int(store.deserialize_cdr(d, TYPE).data[:8]) for d in datas]
    assert nums == list(range(err.saved))
    assert not (small_disk / "bag" / ".ego2hands_reserve").exists()
