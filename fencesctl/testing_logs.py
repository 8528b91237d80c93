"""Tiny ROS messages and logs for tests: LaserScan, Range, MultiEchoRange, TF, Odometry, PoseStamped.

Messages are instances of the ROS 2 classes of :func:`fencesctl.io.schemas.typestore`, so
they can be written to every format by :func:`fencesctl.io.logwriter.open_log_writer`.
Stamps are int nanoseconds; angles radians; lengths metres.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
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
    "header",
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
