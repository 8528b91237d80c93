"""Writing ROS logs (MCAP file, ROS 1 bag, ROS 2 bag folder) from ROS 2 message objects.

Used by ``fencesctl simulate`` and by tests that need tiny logs. Messages are instances of
the classes of :func:`fencesctl.io.schemas.typestore` (ROS 2 Humble plus fencesctl's own
types). For ROS 1 bags the CDR bytes are converted to ROS 1 wire format by rosbags. The log
is written to a temporary path and renamed into place when closed without error.
"""

from __future__ import annotations

import contextlib
import enum
import io
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from mcap.writer import Writer as McapFileWriter
from rosbags.convert.converter import generate_message_converter
from rosbags.rosbag1 import Writer as Rosbag1Writer
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Rosbag2Writer

from fencesctl.core.errors import OutputError
from fencesctl.io.atomic import atomic_named_path, atomic_path
from fencesctl.io.schemas import ros1_typestore, typestore


class LogFormat(enum.StrEnum):
    """Container formats fencesctl can write."""

    MCAP = "mcap"
    """A single ROS 2 MCAP file (``ros2`` profile, ``ros2msg`` schemas, CDR)."""
    ROS1 = "ros1"
    """A ROS 1 ``.bag`` file (format 2.0)."""
    ROS2 = "ros2"
    """A ROS 2 bag folder with sqlite3 storage."""
    ROS2_MCAP = "ros2-mcap"
    """A ROS 2 bag folder with mcap storage."""


class LogWriter:
    """Append messages to a new log; use as a context manager."""

    def __init__(self, path: Path, fmt: LogFormat, tmp: Path) -> None:
        self.path = path
        self.format = fmt
        self._tmp = tmp
        self._store = typestore()
        self._ids: dict[str, Any] = {}
        self._to_ros1: dict[str, Any] = {}
        self._types: dict[str, str] = {}
        self._mcap: McapFileWriter | None = None
        self._stream: Any = None
        self._bag: Any = None
        if fmt is LogFormat.MCAP:
            self._stream = tmp.open("wb")
            self._mcap = McapFileWriter(self._stream)
            self._mcap.start(profile="ros2", library="fencesctl")
        elif fmt is LogFormat.ROS1:
            self._bag = Rosbag1Writer(tmp)
            self._bag.open()
        else:
            plugin = StoragePlugin.MCAP if fmt is LogFormat.ROS2_MCAP else StoragePlugin.SQLITE3
            self._bag = Rosbag2Writer(tmp, version=8, storage_plugin=plugin)
            self._bag.open()

    def add_topic(self, topic: str, msgtype: str) -> None:
        """Declare ``topic`` carrying ``msgtype`` (e.g. ``sensor_msgs/msg/LaserScan``)."""
        if topic in self._ids:
            return
        self._types[topic] = msgtype
        if self._mcap is not None:
            msgdef, _ = self._store.generate_msgdef(msgtype, ros_version=2)
            schema_id = self._mcap.register_schema(name=msgtype, encoding="ros2msg", data=msgdef.encode())
            self._ids[topic] = self._mcap.register_channel(topic=topic, message_encoding="cdr", schema_id=schema_id)
        elif self.format is LogFormat.ROS1:
            # ROS 1 types differ on the wire (Header.seq): migrate through rosbags' converter
            store1 = ros1_typestore()
            self._ids[topic] = self._bag.add_connection(topic, msgtype, typestore=store1)
            with contextlib.redirect_stdout(io.StringIO()):  # the converter announces migrations
                self._to_ros1[topic] = generate_message_converter(
                    self._store, store1, msgtype, msgtype, {}, src_is2=True, dst_is2=False
                )
        else:
            self._ids[topic] = self._bag.add_connection(topic, msgtype, typestore=self._store)

    def write(self, topic: str, stamp_ns: int, message: object) -> None:
        """Write one message with log time ``stamp_ns`` on a declared topic."""
        msgtype = self._types[topic]
        data = self._store.serialize_cdr(message, msgtype)
        if self._mcap is not None:
            self._mcap.add_message(
                channel_id=self._ids[topic], log_time=stamp_ns, publish_time=stamp_ns, data=bytes(data)
            )
        elif self.format is LogFormat.ROS1:
            self._bag.write(self._ids[topic], stamp_ns, self._to_ros1[topic](data))
        else:
            self._bag.write(self._ids[topic], stamp_ns, data)

    def _close(self) -> None:
        if self._mcap is not None:
            self._mcap.finish()  # type: ignore[no-untyped-call]
            self._stream.close()
        else:
            self._bag.close()


@contextlib.contextmanager
def open_log_writer(path: Path | str, fmt: LogFormat | str) -> Iterator[LogWriter]:
    """Create a log at ``path``; it appears only once the block finishes without error.

    Raises:
        OutputError: for an unknown format.
    """
    try:
        fmt = LogFormat(fmt)
    except ValueError as err:
        msg = f"unknown log format {fmt!r}; expected one of {[f.value for f in LogFormat]}"
        raise OutputError(msg) from err
    staging = atomic_named_path if fmt in (LogFormat.ROS2, LogFormat.ROS2_MCAP) else atomic_path
    with staging(Path(path)) as tmp:
        writer = LogWriter(Path(path), fmt, tmp)
        try:
            yield writer
        finally:
            writer._close()
