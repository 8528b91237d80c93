"""Ground truth <-> ``fencesctl_msgs/msg/GroundTruth`` messages, and reading it back from a log.

The message layout is documented in ``schemas/fencesctl_msgs/msg/GroundTruth.msg``. The core
:class:`~fencesctl.core.truth.GroundTruth` keeps per-obstacle names in its
:class:`~fencesctl.core.truth.PolygonSet`; the per-obstacle material and flags, which have
typed fields in the message, travel in ``GroundTruth.extra`` as comma-separated lists with
one entry per obstacle polygon: ``materials``, ``lidar_returns`` and ``low`` (``1``/``0``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fencesctl.core.errors import LogReadError, SchemaError
from fencesctl.core.truth import GroundTruth, PolygonSet
from fencesctl.io.reader import open_log
from fencesctl.io.schemas import GROUND_TRUTH_MSGTYPE, typestore

TRUTH_TOPIC = "/ground_truth"
"""Topic on which ``fencesctl simulate`` writes the ground truth."""

_FLAG_KEYS = ("materials", "lidar_returns", "low")


@dataclass(frozen=True, eq=False)
class TrueTrajectory:
    """The true base_link poses of a simulated drive in the truth's frame.

    Args:
        stamp_ns: ``(M,)`` stamps, int nanoseconds.
        x_m: ``(M,)`` x, metres.
        y_m: ``(M,)`` y, metres.
        yaw_rad: ``(M,)`` heading, radians.
    """

    stamp_ns: NDArray[np.int64]
    x_m: NDArray[np.float64]
    y_m: NDArray[np.float64]
    yaw_rad: NDArray[np.float64]


def stamp_msg(stamp_ns: int) -> Any:
    """A ``builtin_interfaces/msg/Time`` for ``stamp_ns``."""
    time_cls = typestore().types["builtin_interfaces/msg/Time"]
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return time_cls(sec=sec, nanosec=nanosec)


def _split_list(value: str, n: int, default: str) -> list[str]:
    items = value.split(",") if value else []
    return items if len(items) == n else [default] * n


def ground_truth_to_message(truth: GroundTruth, trajectory: TrueTrajectory | None = None) -> Any:
    """Build the ``fencesctl_msgs/msg/GroundTruth`` message of ``truth`` (and the true trajectory)."""
    types = typestore().types
    header = types["std_msgs/msg/Header"](stamp=stamp_msg(truth.stamp_ns), frame_id=truth.frame_id)
    obs, vis = truth.obstacles, truth.observable
    p = obs.n_polygons
    extra = {k: v for k, v in truth.extra.items() if k not in _FLAG_KEYS}
    materials = _split_list(truth.extra.get("materials", ""), p, "")
    returns = _split_list(truth.extra.get("lidar_returns", ""), p, "1")
    low = _split_list(truth.extra.get("low", ""), p, "0")
    names = list(obs.names) if obs.names else [""] * p
    traj = trajectory or TrueTrajectory(np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0), np.zeros(0))
    return types[GROUND_TRUTH_MSGTYPE](
        header=header,
        world=truth.world,
        obstacle_x_m=np.ascontiguousarray(obs.coords[:, 0]),
        obstacle_y_m=np.ascontiguousarray(obs.coords[:, 1]),
        obstacle_ring_offsets=obs.offsets.copy(),
        obstacle_ring_polygon=obs.ring_polygon.copy(),
        obstacle_ring_is_hole=obs.ring_is_hole.copy(),
        obstacle_names=names,
        obstacle_materials=materials,
        obstacle_lidar_returns=np.array([r == "1" for r in returns], dtype=bool),
        obstacle_low=np.array([v == "1" for v in low], dtype=bool),
        observable_x_m=np.ascontiguousarray(vis.coords[:, 0]),
        observable_y_m=np.ascontiguousarray(vis.coords[:, 1]),
        observable_ring_offsets=vis.offsets.copy(),
        observable_ring_polygon=vis.ring_polygon.copy(),
        observable_ring_is_hole=vis.ring_is_hole.copy(),
        trajectory_stamp_ns=np.asarray(traj.stamp_ns, dtype=np.int64),
        trajectory_x_m=np.asarray(traj.x_m, dtype=np.float64),
        trajectory_y_m=np.asarray(traj.y_m, dtype=np.float64),
        trajectory_yaw_rad=np.asarray(traj.yaw_rad, dtype=np.float64),
        extra_keys=list(extra.keys()),
        extra_values=list(extra.values()),
    )


def _polygons(msg: Any, prefix: str, names: list[str] | None) -> PolygonSet:
    coords = np.column_stack([getattr(msg, f"{prefix}_x_m"), getattr(msg, f"{prefix}_y_m")])
    return PolygonSet(
        coords=coords,
        offsets=getattr(msg, f"{prefix}_ring_offsets"),
        ring_polygon=getattr(msg, f"{prefix}_ring_polygon"),
        ring_is_hole=getattr(msg, f"{prefix}_ring_is_hole"),
        names=tuple(names or ()),
    )


def ground_truth_from_message(msg: Any) -> GroundTruth:
    """The :class:`GroundTruth` carried by a ``fencesctl_msgs/msg/GroundTruth`` message.

    Raises:
        SchemaError: if the message's arrays are inconsistent.
    """
    try:
        obstacles = _polygons(msg, "obstacle", list(msg.obstacle_names))
        observable = _polygons(msg, "observable", None)
    except Exception as err:  # FencesValidationError or shape errors from numpy
        text = f"{GROUND_TRUTH_MSGTYPE}: inconsistent polygon arrays: {err}"
        raise SchemaError(text) from err
    extra = dict(zip(msg.extra_keys, msg.extra_values, strict=False))
    extra["materials"] = ",".join(msg.obstacle_materials)
    extra["lidar_returns"] = ",".join("1" if v else "0" for v in msg.obstacle_lidar_returns)
    extra["low"] = ",".join("1" if v else "0" for v in msg.obstacle_low)
    stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
    return GroundTruth(
        frame_id=msg.header.frame_id,
        obstacles=obstacles,
        observable=observable,
        world=msg.world,
        stamp_ns=stamp,
        extra=extra,
    )


def trajectory_from_message(msg: Any) -> TrueTrajectory:
    """The true trajectory carried by a ``fencesctl_msgs/msg/GroundTruth`` message."""
    return TrueTrajectory(
        np.asarray(msg.trajectory_stamp_ns, dtype=np.int64),
        np.asarray(msg.trajectory_x_m, dtype=np.float64),
        np.asarray(msg.trajectory_y_m, dtype=np.float64),
        np.asarray(msg.trajectory_yaw_rad, dtype=np.float64),
    )


def _last_truth_message(log_path: Path | str, topic: str) -> Any:
    last = None
    with open_log(log_path) as log:
        if topic not in {t.name for t in log.topics}:
            msg = f"{log_path}: no ground truth: topic {topic!r} not in the log"
            raise LogReadError(msg)
        for m in log.messages([topic]):
            if m.msgtype != GROUND_TRUTH_MSGTYPE:
                msg = f"{log_path}: topic {topic!r} message {m.index} is {m.msgtype}, expected {GROUND_TRUTH_MSGTYPE}"
                raise LogReadError(msg)
            last = m.msg
    if last is None:
        msg = f"{log_path}: topic {topic!r} holds no message"
        raise LogReadError(msg)
    return last


def read_ground_truth(log_path: Path | str, *, topic: str = TRUTH_TOPIC) -> GroundTruth:
    """The ground truth of a log (the last message on ``topic``), streaming the log.

    Raises:
        LogReadError: if the log cannot be read or carries no ground truth.
    """
    return ground_truth_from_message(_last_truth_message(log_path, topic))


def read_true_trajectory(log_path: Path | str, *, topic: str = TRUTH_TOPIC) -> TrueTrajectory:
    """The true trajectory stored with the ground truth of a log.

    Raises:
        LogReadError: if the log cannot be read or carries no ground truth.
    """
    return trajectory_from_message(_last_truth_message(log_path, topic))
