"""Tiny ROS messages and logs for tests: LaserScan, Range, MultiEchoRange, TF, Odometry, PoseStamped.

Messages are instances of the ROS 2 classes of :func:`fencesctl.io.schemas.typestore`, so
they can be written to every format by :func:`fencesctl.io.logwriter.open_log_writer`.
Stamps are int nanoseconds; angles radians; lengths metres.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import ArrayLike
from rosbags.typesys import get_types_from_msg

from fencesctl.io.logwriter import open_log_writer
from fencesctl.io.schemas import MULTI_ECHO_MSGTYPE, ros1_typestore, typestore

__all__ = [
    "LASER_SCAN",
    "ODOMETRY",
    "POSE_STAMPED",
    "RANGE",
    "TF_MESSAGE",
    "flip_summary_bit",
    "header",
    "inflate_ros2_count",
    "laser_scan",
    "multi_echo_range",
    "odometry",
    "pose_stamped",
    "range_msg",
    "tf_message",
    "write_log",
]

LASER_SCAN = "sensor_msgs/msg/LaserScan"
RANGE = "sensor_msgs/msg/Range"
ODOMETRY = "nav_msgs/msg/Odometry"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"

Entry = tuple[str, str, int, Any]
"""``(topic, msgtype, log_time_ns, message)``."""


def _t(name: str) -> Any:
    return typestore().types[name]


def header(stamp_ns: int, frame_id: str) -> Any:
    """A ``std_msgs/Header`` with ``stamp_ns`` split into sec/nanosec."""
    sec, nanosec = divmod(int(stamp_ns), 10**9)
    return _t("std_msgs/msg/Header")(
        stamp=_t("builtin_interfaces/msg/Time")(sec=sec, nanosec=nanosec), frame_id=frame_id
    )


def laser_scan(
    stamp_ns: int,
    ranges_m: ArrayLike,
    *,
    frame_id: str = "laser",
    angle_min_rad: float = -math.pi / 2,
    angle_increment_rad: float | None = None,
    angle_max_rad: float | None = None,
    range_min_m: float = 0.1,
    range_max_m: float = 30.0,
) -> Any:
    """A ``sensor_msgs/LaserScan``; by default the beams span 180 deg."""
    r = np.asarray(ranges_m, dtype=np.float32).reshape(-1)
    n = r.size
    if angle_increment_rad is None:
        angle_increment_rad = math.pi / max(n - 1, 1)
    if angle_max_rad is None:
        angle_max_rad = angle_min_rad + angle_increment_rad * (n - 1)
    return _t(LASER_SCAN)(
        header=header(stamp_ns, frame_id),
        angle_min=angle_min_rad,
        angle_max=angle_max_rad,
        angle_increment=angle_increment_rad,
        time_increment=0.0,
        scan_time=0.0,
        range_min=range_min_m,
        range_max=range_max_m,
        ranges=r,
        intensities=np.zeros(0, dtype=np.float32),
    )


def range_msg(
    stamp_ns: int,
    range_m: float,
    *,
    frame_id: str = "us_front",
    radiation_type: int = 0,
    field_of_view_rad: float = 1.0,
    min_range_m: float = 0.2,
    max_range_m: float = 4.0,
) -> Any:
    """A ``sensor_msgs/Range`` (ULTRASOUND unless ``radiation_type`` says otherwise)."""
    return _t(RANGE)(
        header=header(stamp_ns, frame_id),
        radiation_type=radiation_type,
        field_of_view=field_of_view_rad,
        min_range=min_range_m,
        max_range=max_range_m,
        range=range_m,
    )


def multi_echo_range(
    stamp_ns: int,
    ranges_m: ArrayLike,
    *,
    frame_id: str = "us_rear",
    amplitudes: ArrayLike = (),
    radiation_type: int = 0,
    field_of_view_rad: float = 1.2,
    min_range_m: float = 0.15,
    max_range_m: float = 5.0,
) -> Any:
    """A ``fencesctl_msgs/MultiEchoRange``."""
    return _t(MULTI_ECHO_MSGTYPE)(
        header=header(stamp_ns, frame_id),
        radiation_type=radiation_type,
        field_of_view=field_of_view_rad,
        min_range=min_range_m,
        max_range=max_range_m,
        ranges=np.asarray(ranges_m, dtype=np.float32).reshape(-1),
        amplitudes=np.asarray(amplitudes, dtype=np.float32).reshape(-1),
        membrane_radius=0.01,
        frequency=40000.0,
    )


def _pose(x_m: float, y_m: float, yaw_rad: float) -> Any:
    return _t("geometry_msgs/msg/Pose")(
        position=_t("geometry_msgs/msg/Point")(x=x_m, y=y_m, z=0.0),
        orientation=_quaternion(yaw_rad),
    )


def _quaternion(yaw_rad: float) -> Any:
    return _t("geometry_msgs/msg/Quaternion")(x=0.0, y=0.0, z=math.sin(yaw_rad / 2), w=math.cos(yaw_rad / 2))


def tf_message(transforms: Iterable[tuple[int, str, str, float, float, float]]) -> Any:
    """A ``tf2_msgs/TFMessage`` from ``(stamp_ns, parent, child, x_m, y_m, yaw_rad)`` tuples."""
    items = []
    for stamp_ns, parent, child, x, y, yaw in transforms:
        tr = _t("geometry_msgs/msg/Transform")(
            translation=_t("geometry_msgs/msg/Vector3")(x=x, y=y, z=0.0), rotation=_quaternion(yaw)
        )
        items.append(
            _t("geometry_msgs/msg/TransformStamped")(
                header=header(stamp_ns, parent), child_frame_id=child, transform=tr
            )
        )
    return _t(TF_MESSAGE)(transforms=items)


def odometry(
    stamp_ns: int, x_m: float, y_m: float, yaw_rad: float, *, frame_id: str = "odom", child_frame_id: str = "base_link"
) -> Any:
    """A ``nav_msgs/Odometry`` with zero covariance and twist."""
    cov = np.zeros(36, dtype=np.float64)
    pose = _t("geometry_msgs/msg/PoseWithCovariance")(pose=_pose(x_m, y_m, yaw_rad), covariance=cov)
    zero = _t("geometry_msgs/msg/Vector3")(x=0.0, y=0.0, z=0.0)
    twist = _t("geometry_msgs/msg/TwistWithCovariance")(
        twist=_t("geometry_msgs/msg/Twist")(linear=zero, angular=zero), covariance=cov
    )
    return _t(ODOMETRY)(header=header(stamp_ns, frame_id), child_frame_id=child_frame_id, pose=pose, twist=twist)


def pose_stamped(stamp_ns: int, x_m: float, y_m: float, yaw_rad: float, *, frame_id: str = "map") -> Any:
    """A ``geometry_msgs/PoseStamped``."""
    return _t(POSE_STAMPED)(header=header(stamp_ns, frame_id), pose=_pose(x_m, y_m, yaw_rad))


def _ensure_ros1_tf() -> None:
    # The rosbags Noetic typestore has no tf2_msgs; the ROS 1 writer needs the type to write /tf.
    # Additive registration of the standard definition (reported to the owner of schemas.py).
    store1 = ros1_typestore()
    if TF_MESSAGE not in store1.fielddefs:
        store1.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", TF_MESSAGE))


def write_log(path: Path | str, fmt: str, entries: Sequence[Entry] | Iterable[Entry]) -> Path:
    """Write ``(topic, msgtype, log_time_ns, message)`` entries to a new log; return its path."""
    if fmt == "ros1":
        _ensure_ros1_tf()
    with open_log_writer(path, fmt) as writer:
        for topic, msgtype, stamp_ns, message in entries:
            writer.add_topic(topic, msgtype)
            writer.write(topic, stamp_ns, message)
    return Path(path)


_MCAP_TAIL = 8 + 29
"""Bytes after the summary section: the footer record (opcode, length, 2 offsets, CRC) and the magic."""


def _summary_records(data: bytes) -> list[tuple[int, int, int]]:
    """``(opcode, content offset, content length)`` of an MCAP file's summary section records (spec layout)."""
    pos = struct.unpack_from("<Q", data, len(data) - _MCAP_TAIL + 9)[0]
    out = []
    while pos < len(data) - _MCAP_TAIL:
        length = struct.unpack_from("<Q", data, pos + 1)[0]
        out.append((data[pos], pos + 9, length))
        pos += 9 + length
    return out


def flip_summary_bit(src: Path, dst: Path, where: str, topic: str) -> Path:
    """Copy the MCAP file ``src`` to ``dst`` with one bit flipped in its summary section.

    ``where``: ``"topic"`` (a character of ``topic``'s name in its Channel record), or a field of
    the Statistics record: ``"start_time"`` / ``"end_time"`` (+2^32 ns) or ``"channel_count"``
    (the first channel's message count, +2^32).
    """
    data = bytearray(Path(src).read_bytes())
    records = _summary_records(bytes(data))
    name = topic.encode()
    if where == "topic":
        _, start, _ = next(r for r in records if r[0] == 0x04 and name in data[r[1] : r[1] + r[2]])  # Channel
        at = data.index(name, start) + len(name) - 3
    else:
        _, start, _ = next(r for r in records if r[0] == 0x0B)  # Statistics
        # message_count u64, schema u16, channel u32, attachment u32, metadata u32, chunk u32,
        # message_start_time u64, message_end_time u64, channel_message_counts (u32 length, u16 id + u64 count)
        at = start + {"start_time": 26 + 4, "end_time": 34 + 4, "channel_count": 42 + 4 + 2 + 4}[where]
    data[at] ^= 0x01
    Path(dst).write_bytes(bytes(data))
    return Path(dst)


def inflate_ros2_count(bag: Path, topic: str, claim: int) -> None:
    """Make a ROS 2 bag's ``metadata.yaml`` claim ``claim`` messages on ``topic`` (the storage is untouched)."""
    meta = Path(bag) / "metadata.yaml"
    doc = yaml.safe_load(meta.read_text(encoding="utf-8"))
    info = doc["rosbag2_bagfile_information"]
    for entry in info["topics_with_message_count"]:
        if entry["topic_metadata"]["name"] == topic:
            info["message_count"] += claim - entry["message_count"]
            entry["message_count"] = claim
    meta.write_text(yaml.safe_dump(doc), encoding="utf-8")
