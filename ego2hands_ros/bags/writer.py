# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Writing rosbag2 MCAP directories (metadata.yaml + .mcap) atomically, flushed chunk by chunk.

The bag is written into ``<out>.partial/`` and renamed to ``<out>`` only when it is complete, so an
interrupted or failed write never leaves a half-written bag under the requested name. The output is
the rosbag2 format version 9 that ``ros2 bag play`` of a full ROS install reads.

Durability: messages collect in an in-memory MCAP chunk that goes to the file when it reaches
1 MiB (rosbags' chunk size) or when :meth:`BagWriter.flush` is called (``bag record`` calls it
every second). After a flush the bytes are in the operating system's hands, so a killed process
(SIGKILL) loses at most the messages since the last flush; ``ego2hands bag recover`` rebuilds a bag
from what is in ``<out>.partial/`` (see :mod:`.recover`). The file is not fsync'ed: a power cut may
lose more.

A full disk (ENOSPC) while writing: with ``reserve_bytes`` > 0 (``bag record`` uses 1 MiB) a
reserve file is kept in the bag directory from the start; on the error the writer cuts the file
back to the last complete chunk, frees the reserve, writes the summary and metadata into the freed
space and moves the bag into place, then raises :class:`DiskFullError` saying how many messages it
holds and how many of the last chunk were lost.

Internals used: rosbags 0.11's MCAP storage writer (``storage.chunk``, ``close_chunk()``,
``chunks``, ``bio``, ``channel_stats``); the version is pinned in requirements.txt and
``test/bags/test_recover.py`` exercises each of them (kill, flush, full disk).
"""

from __future__ import annotations

import collections
import errno
import os
import shutil
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING

from ..core.errors import BagError
from .typestore import get_typestore

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

RESERVE_NAME = ".ego2hands_reserve"
FULL_DISK_ERRNOS = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)


class DiskFullError(BagError):
    """The disk filled while writing; the bag written so far was finalised (``saved`` messages)."""

    def __init__(self, message: str, saved: int = 0, lost: int = 0) -> None:
        super().__init__(message)
        self.saved = saved
        self.lost = lost


class BagWriter:
    """Write a rosbag2 MCAP directory atomically (``OUT.partial/`` until finalised).

    Usage::

    with BagWriter("out_bag") as w:
        w.add_topic("/camera/image_raw", "sensor_msgs/msg/Image")
        w.write("/camera/image_raw", stamp_ns, msg_or_cdr_bytes)
    """

    def __init__(
        self,
        path: str | Path,
        overwrite: bool = False,
        typestore: Typestore | None = None,
        compress: bool = True,
        reserve_bytes: int = 0,
        tmp_suffix: str = ".partial",
    ) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

        self.path = Path(path)
        if self.path.suffix == ".mcap":
            raise BagError(
                f"{self.path}: give a directory name for the rosbag2 bag, not a .mcap file name"
            )
        if self.path.exists() and not overwrite:
            raise BagError(f"{self.path} exists already (use --overwrite to replace it)")
        if not self.path.parent.is_dir():
            raise BagError(f"{self.path.parent} does not exist")
        self.tmp = self.path.with_name(self.path.name + tmp_suffix)
        if self.tmp.exists():
            if not overwrite:
                raise BagError(
                    f"{self.tmp} exists (an interrupted recording?): salvage it with "
                    f"`ego2hands bag recover {self.tmp}`, or remove it (or use "
                    "--overwrite)"
                )
            shutil.rmtree(self.tmp)
        self.store = typestore or get_typestore()
        self._writer = Writer(self.tmp, version=9, storage_plugin=StoragePlugin.MCAP)
        if compress:
            # zstd chunk compression inside the MCAP file (not whole-file or per-message
            # compression): every MCAP reader decompresses it transparently and raw CDR bytes are
            # kept.
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._writer.open()
        self._reserve = None
        if reserve_bytes > 0:
            self._reserve = self.tmp / RESERVE_NAME
            try:
                with self._reserve.open("wb") as f:
                    f.write(bytes(reserve_bytes))
            except OSError as err:
                self._writer.abort()
                shutil.rmtree(self.tmp, ignore_errors=True)
                raise BagError(
                    f"{self.path.parent}: not even {reserve_bytes} bytes free to start "
                    f"a bag: {err.strerror or err}"
                ) from err
        self._conns: dict[str, object] = {}
        self.counts: dict[str, int] = {}
        self._unflushed: collections.Counter = collections.Counter()  # topic -> not in the file
        storage = self._writer.storage
        self._good_offset = storage.bio.tell()
        self._good_chunks = 0
        self._good_end_ns = 0
        self.overwrite = overwrite
        self.closed = False

    def add_topic(self, topic: str, msgtype: str, msgdef: str | None = None) -> None:
        """Register a topic; ``msgdef`` (ros2msg text) only for types the typestore lacks."""
        if topic in self._conns:
            return
        if msgtype in self.store.fielddefs:
            conn = self._writer.add_connection(topic, msgtype, typestore=self.store)
        elif msgdef:
            conn = self._writer.add_connection(topic, msgtype, msgdef=msgdef, rihs01="")
        else:
            raise BagError(f"unknown message type {msgtype!r} for topic {topic}")
        self._conns[topic] = conn
        self.counts[topic] = 0

    def write(
        self, topic: str, stamp_ns: int, msg: bytes | object, msgtype: str | None = None
    ) -> None:
        """Write one message: raw CDR bytes, or a typestore message object (serialised here)."""
        if self.closed:
            raise BagError(f"{self.path}: the bag is closed")
        if topic not in self._conns:
            if msgtype is None:
                raise BagError(f"topic {topic} was not added")
            self.add_topic(topic, msgtype)
        conn = self._conns[topic]
        data = (
            msg
            if isinstance(msg, (bytes, bytearray, memoryview))
            else self.store.serialize_cdr(msg, conn.msgtype)
        )
        self.counts[topic] += 1
        self._unflushed[topic] += 1
        try:
            self._writer.write(conn, int(stamp_ns), bytes(data))
            if len(self._writer.storage.chunks) > self._good_chunks:  # rosbags closed a full chunk
                self._mark_durable()
        except OSError as err:
            self._on_write_error(err)

    def flush(self) -> None:
        """Write the pending chunk to the file now (a killed process keeps everything before)."""
        if self.closed or not self._unflushed:
            return
        try:
            self._writer.storage.close_chunk()
            self._mark_durable()
        except OSError as err:
            self._on_write_error(err)

    @property
    def unflushed(self) -> int:
        """Messages written since the last chunk reached the file."""
        return sum(self._unflushed.values())

    def _mark_durable(self) -> None:
        storage = self._writer.storage
        storage.bio.flush()
        self._good_offset = storage.bio.tell()
        self._good_chunks = len(storage.chunks)
        self._good_end_ns = storage.message_end_time
        self._unflushed.clear()

    def _on_write_error(self, err: OSError) -> None:
        """Disk full (with a reserve): keep what reached the file, finalise, DiskFullError."""
        if err.errno not in FULL_DISK_ERRNOS or self._reserve is None:
            raise BagError(
                f"writing {self.tmp} failed: {err.strerror or err}; what reached the "
                f"file may be salvaged with `ego2hands bag recover {self.tmp}`"
            ) from err
        from io import BytesIO

        from rosbags.rosbag2.storage_mcap import PendingChunk

        lost = dict(self._unflushed)
        storage = self._writer.storage
        try:
            storage.bio.close()  # its buffered tail fails again or lands past the cut below
        except OSError:
            pass
        self._reserve.unlink(missing_ok=True)
        os.truncate(storage.path, self._good_offset)
        storage.bio = storage.path.open("r+b")
        storage.bio.seek(self._good_offset)
        del storage.chunks[self._good_chunks :]
        storage.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), collections.defaultdict(list))
        for topic, n in lost.items():
            self.counts[topic] -= n
            cid = self._conns[topic].id
            storage.channel_stats[cid] = self.counts[topic]
            self._writer.counts[cid] = self.counts[topic]
        storage.message_end_time = self._writer.max_timestamp = max(self._good_end_ns, 0)
        self._unflushed.clear()
        saved, n_lost = sum(self.counts.values()), sum(lost.values())
        try:
            self.close()
        except (OSError, BagError) as err2:
            raise BagError(
                f"disk full writing {self.tmp} ({err.strerror}), and finalising failed "
                f"too ({err2}): salvage it with `ego2hands bag recover {self.tmp}`"
            ) from err
        raise DiskFullError(
            f"disk full writing {self.path} ({err.strerror}): stopped; the bag "
            f"holds the {saved} messages written before, {n_lost} of the last "
            "chunk were lost",
            saved,
            n_lost,
        ) from err

    def close(self) -> Path:
        """Finalise the bag and move it into place. Returns the bag path."""
        if self.closed:
            return self.path
        if self._reserve is not None:
            self._reserve.unlink(missing_ok=True)
        self._writer.close()
        if self.path.exists():
            shutil.rmtree(self.path)
        # rosbags names the file after the directory: keep the final name consistent.
        mcap = next(self.tmp.glob("*.mcap"))
        final_name = f"{self.path.name}.mcap"
        if mcap.name != final_name:
            mcap.rename(self.tmp / final_name)
            meta = self.tmp / "metadata.yaml"
            meta.write_text(meta.read_text().replace(mcap.name, final_name))
        self.tmp.rename(self.path)
        self.closed = True
        return self.path

    def abort(self) -> None:
        """Discard everything written (used on errors)."""
        if self.closed:
            return
        try:
            self._writer.close()
        except Exception:  # noqa: BLE001 - we are discarding the output anyway
            pass
        shutil.rmtree(self.tmp, ignore_errors=True)
        self.closed = True

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
