"""The driven trajectory the functions relate the Fences to."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fencesctl.core.errors import FencesValidationError
from fencesctl.core.transforms import wrap_angle


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Vehicle (``base_link``) poses in the frame of the Fences, in time order.

    Args:
        stamp_ns: ``(M,)`` stamps, int nanoseconds, non-decreasing.
        x_m: ``(M,)`` positions, metres.
        y_m: ``(M,)``.
        yaw_rad: ``(M,)`` headings (REP-103: counter-clockwise from +x), radians.
    """

    stamp_ns: NDArray[np.int64]
    x_m: NDArray[np.float64]
    y_m: NDArray[np.float64]
    yaw_rad: NDArray[np.float64]

    def __post_init__(self) -> None:
        put = object.__setattr__
        put(self, "stamp_ns", np.asarray(self.stamp_ns, dtype=np.int64).reshape(-1))
        for name in ("x_m", "y_m", "yaw_rad"):
            put(self, name, np.asarray(getattr(self, name), dtype=np.float64).reshape(-1))
        n = self.stamp_ns.size
        if any(getattr(self, name).size != n for name in ("x_m", "y_m", "yaw_rad")):
            msg = "Trajectory: stamp_ns, x_m, y_m and yaw_rad must have the same length"
            raise FencesValidationError(msg)
        if not all(np.all(np.isfinite(getattr(self, name))) for name in ("x_m", "y_m", "yaw_rad")):
            msg = "Trajectory: poses must be finite"
            raise FencesValidationError(msg)
        if np.any(np.diff(self.stamp_ns) < 0):
            msg = "Trajectory: stamp_ns must not decrease"
            raise FencesValidationError(msg)

    @classmethod
    def from_points(cls, points_m: ArrayLike, stamps_ns: ArrayLike | None = None) -> Trajectory:
        """A trajectory through ``(M, 2)`` points, headings along the path (tests, hand-built cases)."""
        pts = np.asarray(points_m, dtype=np.float64).reshape(-1, 2)
        d = np.diff(pts, axis=0)
        yaw = np.arctan2(d[:, 1], d[:, 0]) if len(d) else np.zeros(0)
        yaw = np.concatenate([yaw, yaw[-1:]]) if len(d) else np.zeros(len(pts))
        stamps = np.arange(len(pts), dtype=np.int64) * 100_000_000 if stamps_ns is None else stamps_ns
        return cls(np.asarray(stamps, dtype=np.int64), pts[:, 0], pts[:, 1], yaw)

    @property
    def size(self) -> int:
        """Number of poses M."""
        return int(self.stamp_ns.size)

    @property
    def points(self) -> NDArray[np.float64]:
        """``(M, 2)`` positions."""
        return np.column_stack([self.x_m, self.y_m])

    def until(self, stamp_ns: int) -> Trajectory:
        """The poses up to and including ``stamp_ns``."""
        keep = self.stamp_ns <= stamp_ns
        return Trajectory(self.stamp_ns[keep], self.x_m[keep], self.y_m[keep], self.yaw_rad[keep])

    def between(self, start_ns: int, end_ns: int) -> Trajectory:
        """The poses with ``start_ns <= stamp <= end_ns``."""
        keep = (self.stamp_ns >= start_ns) & (self.stamp_ns <= end_ns)
        return Trajectory(self.stamp_ns[keep], self.x_m[keep], self.y_m[keep], self.yaw_rad[keep])

    def stations(self, step_m: float) -> Stations:
        """Poses every ``step_m`` of arc length (linear in position, heading and time).

        A standing vehicle adds no stations; a trajectory shorter than a step gives its first pose.
        """
        if self.size == 0:
            return Stations(np.zeros(0), np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=np.int64))
        pts = self.points
        arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
        s = np.arange(0.0, arc[-1] + 1e-9, step_m)
        # np.interp needs strictly increasing x: drop the poses of a standing vehicle
        moving = np.concatenate([[True], np.diff(arc) > 1e-9])
        a = arc[moving]
        x = np.interp(s, a, pts[moving, 0])
        y = np.interp(s, a, pts[moving, 1])
        yaw_unwrapped = np.unwrap(self.yaw_rad[moving])
        yaw = wrap_angle(np.interp(s, a, yaw_unwrapped))
        stamp = np.rint(np.interp(s, a, self.stamp_ns[moving].astype(np.float64))).astype(np.int64)
        return Stations(s, np.column_stack([x, y]), np.asarray(yaw, dtype=np.float64), stamp)


@dataclass(frozen=True, eq=False)
class Stations:
    """Poses at regular arc length along a trajectory.

    Args:
        s_m: ``(S,)`` arc length from the first pose, metres.
        points: ``(S, 2)`` positions, metres.
        yaw_rad: ``(S,)`` headings, radians.
        stamp_ns: ``(S,)`` time the vehicle passed each station.
    """

    s_m: NDArray[np.float64]
    points: NDArray[np.float64]
    yaw_rad: NDArray[np.float64]
    stamp_ns: NDArray[np.int64]

    @property
    def size(self) -> int:
        """Number of stations S."""
        return int(self.s_m.size)

    @property
    def heading(self) -> NDArray[np.float64]:
        """``(S, 2)`` unit vectors along the heading."""
        return np.column_stack([np.cos(self.yaw_rad), np.sin(self.yaw_rad)])

    @property
    def left(self) -> NDArray[np.float64]:
        """``(S, 2)`` unit vectors to the left of the heading (REP-103 +y of base_link)."""
        return np.column_stack([-np.sin(self.yaw_rad), np.cos(self.yaw_rad)])
