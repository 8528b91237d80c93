"""Ground truth <-> ``fencesctl_msgs/msg/GroundTruth`` messages, and reading it back from a log.

The message layout is documented in ``schemas/fencesctl_msgs/msg/GroundTruth.msg``; every
field of the core :class:`~fencesctl.core.truth.GroundTruth` has a typed field there (the
per-obstacle materials and flags, the low-obstacle observable region, the parking gaps and the
corridor). MCAP files and ROS 1 bags written before the gaps, the corridor and the
low-obstacle region existed carry their own (older) definition, so their messages lack those
fields: reading fills the defaults (no gaps, no corridor, low-observable region not given).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fencesctl.core.errors import FencesValidationError, LogReadError, SchemaError
from fencesctl.core.truth import Corridor, GroundTruth, ParkingGaps, PolygonSet
from fencesctl.io.reader import open_log
from fencesctl.io.schemas import GROUND_TRUTH_MSGTYPE, typestore

TRUTH_TOPIC = "/ground_truth"
"""Topic on which ``fencesctl simulate`` writes the ground truth."""

_LEGACY_FLAG_KEYS = ("materials", "lidar_returns", "low")
"""``extra`` keys in which older simulators wrote the per-obstacle materials and flags."""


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


def _polygon_fields(prefix: str, polygons: PolygonSet) -> dict[str, Any]:
    return {
        f"{prefix}_x_m": np.ascontiguousarray(polygons.coords[:, 0]),
        f"{prefix}_y_m": np.ascontiguousarray(polygons.coords[:, 1]),
        f"{prefix}_ring_offsets": polygons.offsets.copy(),
        f"{prefix}_ring_polygon": polygons.ring_polygon.copy(),
        f"{prefix}_ring_is_hole": polygons.ring_is_hole.copy(),
    }


def _f64(values: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.ascontiguousarray(values, dtype=np.float64)


def ground_truth_to_message(truth: GroundTruth, trajectory: TrueTrajectory | None = None) -> Any:
    """Build the ``fencesctl_msgs/msg/GroundTruth`` message of ``truth`` (and the true trajectory)."""
    types = typestore().types
    header = types["std_msgs/msg/Header"](stamp=stamp_msg(truth.stamp_ns), frame_id=truth.frame_id)
    obs = truth.obstacles
    p = obs.n_polygons
    names = list(obs.names) if obs.names else [""] * p
    traj = trajectory or TrueTrajectory(np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0), np.zeros(0))
    low_region = truth.observable_low if truth.observable_low is not None else PolygonSet.from_rings([])
    gaps, corridor = truth.parking_gaps, truth.corridor
    return types[GROUND_TRUTH_MSGTYPE](
        header=header,
        world=truth.world,
        **_polygon_fields("obstacle", obs),
        obstacle_names=names,
        obstacle_materials=list(truth.materials) if truth.materials else [""] * p,
        obstacle_lidar_returns=truth.lidar_returns_mask(),
        obstacle_low=truth.low_mask(),
        **_polygon_fields("observable", truth.observable),
        trajectory_stamp_ns=np.asarray(traj.stamp_ns, dtype=np.int64),
        trajectory_x_m=_f64(traj.x_m),
        trajectory_y_m=_f64(traj.y_m),
        trajectory_yaw_rad=_f64(traj.yaw_rad),
        observable_low_given=truth.observable_low is not None,
        **_polygon_fields("observable_low", low_region),
        gap_names=list(gaps.names),
        gap_kinds=[k.value for k in gaps.kinds],
        gap_centre_x_m=_f64(gaps.centre_x_m),
        gap_centre_y_m=_f64(gaps.centre_y_m),
        gap_yaw_rad=_f64(gaps.yaw_rad),
        gap_length_m=_f64(gaps.length_m),
        gap_depth_m=_f64(gaps.depth_m),
        gap_start_object=list(gaps.start_object),
        gap_end_object=list(gaps.end_object),
        gap_back_object=list(gaps.back_object),
        gap_observed_fraction=_f64(gaps.observed_fraction),
        corridor_max_m=float(corridor.max_m),
        corridor_s_m=_f64(corridor.s_m),
        corridor_x_m=_f64(corridor.x_m),
        corridor_y_m=_f64(corridor.y_m),
        corridor_yaw_rad=_f64(corridor.yaw_rad),
        corridor_left_m=_f64(corridor.left_m),
        corridor_right_m=_f64(corridor.right_m),
        extra_keys=list(truth.extra.keys()),
        extra_values=list(truth.extra.values()),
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
    try:
        observable_low = _polygons(msg, "observable_low", None) if getattr(msg, "observable_low_given", False) else None
        gaps = _gaps(msg)
        corridor = _corridor(msg)
        extra = {k: v for k, v in zip(msg.extra_keys, msg.extra_values, strict=False) if k not in _LEGACY_FLAG_KEYS}
        stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        return GroundTruth(
            frame_id=msg.header.frame_id,
            obstacles=obstacles,
            observable=observable,
            world=msg.world,
            stamp_ns=stamp,
            extra=extra,
            materials=tuple(msg.obstacle_materials) if any(msg.obstacle_materials) else (),
            lidar_returns=np.asarray(msg.obstacle_lidar_returns, dtype=bool),
            low=np.asarray(msg.obstacle_low, dtype=bool),
            observable_low=observable_low,
            parking_gaps=gaps,
            corridor=corridor,
        )
    except FencesValidationError as err:
        text = f"{GROUND_TRUTH_MSGTYPE}: inconsistent fields: {err}"
        raise SchemaError(text) from err


def _gaps(msg: Any) -> ParkingGaps:
    names = list(getattr(msg, "gap_names", []))
    if not names:
        return ParkingGaps()
    return ParkingGaps(
        names=tuple(names),
        kinds=tuple(msg.gap_kinds),
        centre_x_m=msg.gap_centre_x_m,
        centre_y_m=msg.gap_centre_y_m,
        yaw_rad=msg.gap_yaw_rad,
        length_m=msg.gap_length_m,
        depth_m=msg.gap_depth_m,
        start_object=tuple(msg.gap_start_object),
        end_object=tuple(msg.gap_end_object),
        back_object=tuple(msg.gap_back_object),
        observed_fraction=msg.gap_observed_fraction,
    )


def _corridor(msg: Any) -> Corridor:
    if not np.size(getattr(msg, "corridor_s_m", ())):
        return Corridor()
    return Corridor(
        s_m=msg.corridor_s_m,
        x_m=msg.corridor_x_m,
        y_m=msg.corridor_y_m,
        yaw_rad=msg.corridor_yaw_rad,
        left_m=msg.corridor_left_m,
        right_m=msg.corridor_right_m,
        max_m=float(msg.corridor_max_m),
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
