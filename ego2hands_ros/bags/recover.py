# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands bag recover``: rebuild a readable bag from an interrupted or damaged one.

A recording killed hard (SIGKILL, power loss) leaves ``<out>.partial/<name>.mcap`` with every chunk
flushed before the kill, then at most a partly written record, and no summary, footer or
metadata.yaml. Recovery walks the file record by record (MCAP framing: opcode, length, body), keeps
the schemas, channels and messages of every chunk that decompresses and parses, skips a chunk whose
body is damaged (its time range is reported), and stops at the first record whose framing is broken
(the cut-off tail). The messages found are written, in file order, to a new, finalised bag.

What is reported as lost: damaged chunks (with their time ranges) and the bytes of the tail
after the last whole record. Messages that never reached the file (the recorder's unflushed chunk,
at most its flush interval, 1 s for ``bag record``) leave no trace in it, so their count cannot be
known; the report gives the time of the last message recovered instead.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..core.errors import BagError
from .typestore import get_typestore
from .writer import BagWriter


@dataclass
class RecoverReport:
    source: Path
    output: Path
    counts: dict[str, int] = field(default_factory=dict)  # topic -> messages recovered
    file_bytes: int = 0
    good_bytes: int = 0  # bytes up to the end of the last whole record
    damaged_chunks: list[tuple[int, int]] = field(default_factory=list)  # (start_ns, end_ns) each
    first_ns: int | None = None
    last_ns: int | None = None
    tail_error: str = ""
    skipped_topics: dict[str, str] = field(default_factory=dict)  # topic -> why it was not kept

    @property
    def messages(self) -> int:
        return sum(self.counts.values())

    @property
    def lost_bytes(self) -> int:
        return self.file_bytes - self.good_bytes

    def lines(self) -> list[str]:
        out = [f"recovered {self.messages} messages into {self.output}"]
        for t, n in sorted(self.counts.items()):
            out.append(f"  {t}: {n}")
        if self.first_ns is not None:
            out.append(f"time range: {self.first_ns / 1e9:.3f} .. {self.last_ns / 1e9:.3f} s")
        if self.lost_bytes:
            last_s = (self.last_ns or 0) / 1e9
            out.append(
                f"lost: the last {self.lost_bytes} of {self.file_bytes} bytes (a record "
                f"cut off: {self.tail_error}); messages logged after {last_s:.3f} s that "
                "were not yet flushed are not in the file and cannot be counted"
            )
        else:
            out.append(
                "lost: no byte of the file; messages received after its last flush (at "
                "most the recorder's flush interval, 1 s by default) never reached it and "
                "cannot be counted"
            )
        for a, b in self.damaged_chunks:
            out.append(
                f"lost: a damaged chunk with the messages of {a / 1e9:.3f} .. " f"{b / 1e9:.3f} s"
            )
        for t, why in self.skipped_topics.items():
            out.append(f"not kept: {t} ({why})")
        out.append(f"the original is left untouched in {self.source}")
        return out


def find_mcap(path: Path) -> Path:
    """Return the .mcap of a bag directory (``X.partial/`` or ``X/``), or ``path`` itself."""
    if path.is_file():
        return path
    if not path.exists():
        partial = path.with_name(path.name + ".partial")
        if partial.is_dir():
            return find_mcap(partial)
        raise BagError(f"{path} does not exist")
    files = sorted(path.glob("*.mcap"))
    if len(files) != 1:
        raise BagError(f"{path}: expected one .mcap file, found {len(files)}")
    return files[0]


def default_output(path: Path) -> Path:
    if path.is_file():
        path = path.parent if path.parent.name.endswith(".partial") else path.with_suffix("")
    if path.name.endswith(".partial"):
        return path.with_name(path.name[: -len(".partial")])
    if not path.exists() and path.with_name(path.name + ".partial").is_dir():
        return path
    return path.with_name(path.name + "_recovered")


def recover(
    path: str | Path, out: str | Path | None = None, overwrite: bool = False
) -> RecoverReport:
    """Rebuild ``path`` (a bag directory, its ``.partial`` directory or a .mcap) into ``out``.

    Streams: each message is written as it is read (memory stays flat for large recordings).
    """
    from mcap.stream_reader import StreamReader

    src = Path(path)
    mcap = find_mcap(src)
    dest = Path(out) if out is not None else default_output(src)
    if dest.resolve() == mcap.parent.resolve():
        raise BagError(f"{dest} is the bag being recovered: give another output with -o")
    rep = RecoverReport(src, dest, file_bytes=mcap.stat().st_size)
    # not OUT.partial: that may be the recording being recovered
    sink = _Sink(rep, lambda: BagWriter(dest, overwrite=overwrite, tmp_suffix=".recovering"))
    try:
        with mcap.open("rb") as f:
            reader = StreamReader(f, emit_chunks=True, record_size_limit=rep.file_bytes)
            try:
                for rec in reader.records:
                    sink.take(rec)
                    rep.good_bytes = f.tell()
            except Exception as err:  # noqa: BLE001 - the cut-off or damaged tail
                rep.tail_error = f"{type(err).__name__}: {err}"[:200]
                if rep.good_bytes == 0:
                    raise BagError(
                        f"{mcap}: not an MCAP file, nothing to recover " f"({rep.tail_error})"
                    ) from err
        if sink.writer is None:
            raise BagError(
                f"{rep.source}: no message could be recovered "
                f"({rep.tail_error or 'the file holds no complete chunk'})"
            )
        sink.writer.close()
    except BaseException:
        if sink.writer is not None:
            sink.writer.abort()
        raise
    return rep


class _Sink:
    """Schemas, channels and messages as they are read; the output opens at the first message."""

    def __init__(self, rep: RecoverReport, open_writer):
        self.rep = rep
        self.open_writer = open_writer
        self.writer: BagWriter | None = None
        self.schemas: dict = {}
        self.channels: dict = {}
        self.topic_of: dict[int, str] = {}
        self.store = get_typestore()

    def take(self, rec) -> None:
        from mcap.records import Channel, Chunk, Message, Schema
        from mcap.stream_reader import breakup_chunk

        if isinstance(rec, Chunk):
            try:
                inner = breakup_chunk(rec)
            except Exception:  # noqa: BLE001 - any damage inside one chunk loses that chunk
                self.rep.damaged_chunks.append((rec.message_start_time, rec.message_end_time))
                return
            for r in inner:
                self.take(r)
        elif isinstance(rec, Schema):
            self.schemas.setdefault(rec.id, rec)
        elif isinstance(rec, Channel):
            self.channels.setdefault(rec.id, rec)
        elif isinstance(rec, Message):
            self._message(rec)

    def _topic(self, cid: int) -> str | None:
        if cid in self.topic_of:
            return self.topic_of[cid]
        ch = self.channels.get(cid)
        if ch is None or ch.topic in self.rep.skipped_topics:
            return None
        sch = self.schemas.get(ch.schema_id)
        why = (
            "no schema"
            if sch is None
            else (
                f"encoding {ch.message_encoding}"
                if ch.message_encoding != "cdr"
                else (
                    f"unknown type {sch.name} without a definition"
                    if sch.name not in self.store.fielddefs and not sch.data
                    else ""
                )
            )
        )
        if why:
            self.rep.skipped_topics[ch.topic] = why
            return None
        if self.writer is None:
            self.writer = self.open_writer()
        self.writer.add_topic(ch.topic, sch.name, sch.data.decode(errors="replace"))
        self.topic_of[cid] = ch.topic
        return ch.topic

    def _message(self, m) -> None:
        topic = self._topic(m.channel_id)
        if topic is None:
            return
        self.writer.write(topic, m.log_time, m.data)
        rep = self.rep
        rep.counts[topic] = rep.counts.get(topic, 0) + 1
        rep.first_ns = m.log_time if rep.first_ns is None else min(rep.first_ns, m.log_time)
        rep.last_ns = m.log_time if rep.last_ns is None else max(rep.last_ns, m.log_time)
