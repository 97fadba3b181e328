# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Reading rosbag2 MCAP directories and bare .mcap files as raw CDR messages.

We read with the ``mcap`` library directly (rosbags' reader needs metadata.yaml; bare .mcap files
from other tools have none) and never decode unless asked, so ``play`` forwards bytes untouched.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Iterator

import yaml

from ..core.errors import BagError

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore


@dataclass
class TopicInfo:
    topic: str
    msgtype: str
    count: int = 0
    msgdef: str = ""
    encoding: str = "ros2msg"
    channel_ids: list[int] = field(default_factory=list)


@dataclass(frozen=True)
class RawMessage:
    topic: str
    msgtype: str
    log_time_ns: int
    data: bytes


def _mcap_files(path: Path) -> list[Path]:
    if not path.exists():
        raise BagError(f"{path} does not exist")
    if path.is_file():
        if path.suffix != ".mcap":
            raise BagError(f"{path} is not an .mcap file or a rosbag2 directory")
        return [path]
    meta = path / "metadata.yaml"
    if not meta.is_file():
        if path.name.endswith(".partial"):
            raise BagError(
                f"{path} is an unfinished recording (no metadata.yaml): rebuild it "
                f"with `ego2hands bag recover {path}`"
            )
        raise BagError(
            f"{path} has no metadata.yaml: not a rosbag2 directory "
            "(pass the .mcap file itself to read it without metadata)"
        )
    try:
        doc = yaml.safe_load(meta.read_text())
    except Exception as err:  # noqa: BLE001 - any parse/decode problem is the same user error
        raise BagError(f"could not read metadata at {meta}: {err}") from err
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise BagError(
            f"could not read metadata at {meta}: " "no 'rosbag2_bagfile_information' mapping"
        )
    storage = info.get("storage_identifier", "")
    if storage != "mcap":
        raise BagError(f"{path} uses storage {storage!r}; only mcap bags are supported")
    rels = info.get("relative_file_paths", [])
    if not isinstance(rels, list) or not all(isinstance(r, str) and r for r in rels):
        raise BagError(
            f"{meta}: relative_file_paths must be a list of file names, " f"got {repr(rels)[:100]}"
        )
    root = path.resolve()
    files = [path / rel for rel in rels]
    outside = [str(f) for f in files if root not in f.resolve().parents]
    if outside:
        raise BagError(f"{meta}: relative_file_paths point outside the bag directory: {outside}")
    missing = [f for f in files if not f.is_file()]
    if missing or not files:
        raise BagError(
            f"{path}: metadata lists files that are missing: "
            f"{[str(m) for m in missing] or 'none listed'}"
        )
    return files


class BagReader:
    """Raw access to the messages of a bag.

    Opening validates every file (header, summary or a full scan), so a truncated file is reported
    before anything is played or converted.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.files = _mcap_files(self.path)
        self.topics: dict[str, TopicInfo] = {}
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self.message_count = 0
        for f in self.files:
            self._scan(f)

    def _scan(self, f: Path) -> None:
        from mcap.exceptions import McapError
        from mcap.reader import make_reader

        try:
            with f.open("rb") as stream:
                reader = make_reader(stream)
                summary = reader.get_summary()
                if summary is not None and summary.statistics is not None and summary.channels:
                    st = summary.statistics
                    for cid, ch in summary.channels.items():
                        sch = summary.schemas.get(ch.schema_id)
                        self._add_channel(
                            ch.topic, sch, cid, st.channel_message_counts.get(cid, 0)
                        )
                    if st.message_count:
                        self._update_time(st.message_start_time, st.message_end_time)
                    self.message_count += st.message_count
                    return
            # No usable summary (e.g. recording killed hard): scan all messages; raises if
            # truncated.
            with f.open("rb") as stream:
                for sch, ch, msg in make_reader(stream).iter_messages(log_time_order=False):
                    self._add_channel(ch.topic, sch, ch.id, 1)
                    self._update_time(msg.log_time, msg.log_time)
                    self.message_count += 1
        except Exception as err:  # noqa: BLE001 - mcap raises assorted errors on corrupt input
            plain = isinstance(err, (McapError, EOFError, ValueError, KeyError, OSError))
            why = str(err) if plain and str(err) else repr(err)
            raise BagError(
                f"{f} is not a readable MCAP file (truncated or corrupt?): {why}; "
                f"`ego2hands bag recover` rebuilds what is readable"
            ) from err

    def _add_channel(self, topic: str, schema, cid: int, count: int) -> None:
        msgtype = schema.name if schema is not None else ""
        info = self.topics.get(topic)
        if info is None:
            info = self.topics[topic] = TopicInfo(
                topic,
                msgtype,
                0,
                schema.data.decode(errors="replace") if schema is not None else "",
                schema.encoding if schema is not None else "",
            )
        if cid not in info.channel_ids:
            info.channel_ids.append(cid)
        info.count += count

    def _update_time(self, start: int, end: int) -> None:
        self.start_ns = start if self.start_ns is None else min(self.start_ns, start)
        self.end_ns = end if self.end_ns is None else max(self.end_ns, end)

    @property
    def duration_s(self) -> float:
        if self.start_ns is None or self.end_ns is None:
            return 0.0
        return (self.end_ns - self.start_ns) / 1e9

    def messages(
        self, topics: list[str] | None = None, start_ns: int | None = None
    ) -> Iterator[RawMessage]:
        """Yield raw messages in log-time order (per file), optionally by topic and start time."""
        from mcap.reader import make_reader

        wanted = set(topics) if topics else None
        for f in self.files:
            try:
                with f.open("rb") as stream:
                    for sch, ch, msg in make_reader(stream).iter_messages(
                        topics=list(wanted) if wanted else None,
                        start_time=start_ns,
                        log_time_order=True,
                    ):
                        yield RawMessage(
                            ch.topic, sch.name if sch else "", msg.log_time, bytes(msg.data)
                        )
            except BagError:
                raise
            except Exception as err:  # noqa: BLE001
                raise BagError(f"{f}: read failed (truncated or corrupt?): {err!r}") from err

    def decoded(self, topics: list[str] | None = None) -> Iterator[tuple[RawMessage, object]]:
        """Messages decoded as the project's types (rosbags objects).

        A topic recorded with an older definition of its type (the bag's schema differs) is
        decoded with that definition and upgraded: the fields added since are at their defaults.
        """
        from .typestore import get_typestore

        store = get_typestore()
        for raw in self.messages(topics):
            if raw.msgtype not in store.fielddefs:
                raise BagError(f"unknown message type {raw.msgtype!r} on {raw.topic}")
            try:
                msg = self._as_today(raw, store)
            except Exception as err:  # noqa: BLE001 - SerdeError, struct.error, ... on bad CDR
                where = f"{self.path}: message on {raw.topic} at {raw.log_time_ns} ns"
                raise BagError(
                    f"{where} is not a valid {raw.msgtype} (corrupt bag or wrong "
                    f"schema?): {err}"
                ) from err
            yield raw, msg

    def store_for(self, topic: str) -> Typestore:
        """Return the typestore that decodes ``topic`` as recorded (its own schema when older)."""
        from .typestore import get_typestore, store_for_schema

        info = self.topics.get(topic)
        if info is None or info.encoding not in ("ros2msg", ""):
            return get_typestore()
        return store_for_schema(info.msgtype, info.msgdef)

    def _as_today(self, raw: RawMessage, store: Typestore) -> object:
        """``raw`` decoded with its topic's definition, as today's type (``store``'s)."""
        from .typestore import upgrade

        own = self.store_for(raw.topic)
        msg = own.deserialize_cdr(raw.data, raw.msgtype)
        return msg if own is store else upgrade(msg, raw.msgtype, store)

    def current_cdr(self, raw: RawMessage) -> bytes:
        """``raw``'s bytes as today's definition of its type encodes them.

        The bytes themselves for topics recorded with today's definitions; for an older one,
        decoded with the bag's definition, upgraded and encoded again (so ``play`` publishes what
        today's subscribers can read).
        """
        from .typestore import get_typestore

        store = get_typestore()
        if self.store_for(raw.topic) is store:
            return raw.data
        try:
            msg = self._as_today(raw, store)
        except Exception as err:  # noqa: BLE001 - SerdeError, struct.error, ... on bad CDR
            raise BagError(
                f"{self.path}: message on {raw.topic} at {raw.log_time_ns} ns is not a valid "
                f"{raw.msgtype} as the bag defines it: {err}"
            ) from err
        return bytes(store.serialize_cdr(msg, raw.msgtype))
