"""Writing rosbag2 MCAP directories (metadata.yaml + .mcap) atomically.

The bag is written into ``<out>.partial/`` and renamed to ``<out>`` only when it is complete, so an
interrupted or failed write never leaves a half-written bag under the requested name. The output is
the rosbag2 format version 9 that ``ros2 bag play`` of a full ROS install reads.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from ..core.errors import BagError
from .typestore import get_typestore


class BagWriter:
    """Usage::

        with BagWriter("out_bag") as w:
            w.add_topic("/camera/image_raw", "sensor_msgs/msg/Image")
            w.write("/camera/image_raw", stamp_ns, msg_or_cdr_bytes)
    """

    def __init__(self, path: str | Path, overwrite: bool = False, typestore=None, compress: bool = True):
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

        self.path = Path(path)
        if self.path.suffix == ".mcap":
            raise BagError(f"{self.path}: give a directory name for the rosbag2 bag, not a .mcap file name")
        if self.path.exists() and not overwrite:
            raise BagError(f"{self.path} exists already (use --overwrite to replace it)")
        if not self.path.parent.is_dir():
            raise BagError(f"{self.path.parent} does not exist")
        self.tmp = self.path.with_name(self.path.name + ".partial")
        if self.tmp.exists():
            shutil.rmtree(self.tmp)
        self.store = typestore or get_typestore()
        self._writer = Writer(self.tmp, version=9, storage_plugin=StoragePlugin.MCAP)
        if compress:
            # zstd chunk compression inside the MCAP file (not whole-file or per-message compression):
            # every MCAP reader decompresses it transparently and raw CDR bytes are kept.
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._writer.open()
        self._conns: dict[str, object] = {}
        self.counts: dict[str, int] = {}
        self.overwrite = overwrite
        self.closed = False

    def add_topic(self, topic: str, msgtype: str, msgdef: "str | None" = None) -> None:
        """Register a topic; ``msgdef`` (ros2msg text) is needed only for types the typestore lacks."""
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

    def write(self, topic: str, stamp_ns: int, msg: "bytes | object", msgtype: "str | None" = None) -> None:
        """Write one message: raw CDR bytes, or a typestore message object (serialised here)."""
        if topic not in self._conns:
            if msgtype is None:
                raise BagError(f"topic {topic} was not added")
            self.add_topic(topic, msgtype)
        conn = self._conns[topic]
        data = msg if isinstance(msg, (bytes, bytearray, memoryview)) else \
            self.store.serialize_cdr(msg, conn.msgtype)
        self._writer.write(conn, int(stamp_ns), bytes(data))
        self.counts[topic] += 1

    def close(self) -> Path:
        """Finalise the bag and move it into place. Returns the bag path."""
        if self.closed:
            return self.path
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

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
