"""The simulated vehicle: a smooth path of lines and arcs, driven at constant speed, and odometry.

A :class:`Path` is a start pose followed by segments of constant curvature (``0`` for a line,
``1 / radius`` for an arc, positive turning left, REP-103). Poses are evaluated in closed form
at any arc length, so the true trajectory is exact at every sensor stamp.

Odometry integrates the true body-frame motion between consecutive odometry samples after
corrupting it with a :class:`OdometryDrift` (distance scale error, yaw-rate scale error and a
yaw-rate bias). The estimate starts at the true start pose: both live in the ``odom`` frame,
the frame the odometry starts in, which is also the frame of the ground truth. With drift the
estimate slowly diverges from the truth; with zero drift it reproduces it (to rounding).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fencesctl.core.errors import FencesValidationError
from fencesctl.core.transforms import SE2, wrap_angle


@dataclass(frozen=True)
class Segment:
    """A piece of path with constant curvature.

    Args:
        length_m: arc length, metres (> 0).
        curvature_1_m: ``1 / radius`` in 1/m, positive turning left; 0 for a straight line.
    """

    length_m: float
    curvature_1_m: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.length_m) and self.length_m > 0 and math.isfinite(self.curvature_1_m)):
            msg = f"path segment: length_m {self.length_m!r} must be finite > 0 and curvature finite"
            raise FencesValidationError(msg)


def line(length_m: float) -> Segment:
    """A straight segment of ``length_m`` metres."""
    return Segment(length_m, 0.0)


def arc(radius_m: float, angle_rad: float) -> Segment:
    """A circular arc of ``radius_m`` turning by ``angle_rad`` (positive: left)."""
    if radius_m <= 0 or angle_rad == 0:
        msg = f"path arc: radius_m {radius_m!r} must be > 0 and angle_rad {angle_rad!r} non-zero"
        raise FencesValidationError(msg)
    return Segment(radius_m * abs(angle_rad), math.copysign(1.0 / radius_m, angle_rad))


@dataclass(frozen=True, eq=False)
class Path:
    """A start pose and a chain of segments; closed paths can be driven in loops.

    Args:
        start: pose at arc length 0 in the path's frame.
        segments: the chain.
        closed_tolerance_m: end pose within this distance (and 1e-6 rad) of the start = closed.
    """

    start: SE2
    segments: tuple[Segment, ...]
    closed_tolerance_m: float = 1e-6
    _lengths: NDArray[np.float64] = field(init=False, repr=False)
    _kappa: NDArray[np.float64] = field(init=False, repr=False)
    _starts: NDArray[np.float64] = field(init=False, repr=False)
    _s0: NDArray[np.float64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not self.segments:
            msg = "path: needs at least one segment"
            raise FencesValidationError(msg)
        lengths = np.array([s.length_m for s in self.segments])
        kappa = np.array([s.curvature_1_m for s in self.segments])
        starts = np.zeros((len(self.segments) + 1, 3))
        starts[0] = (self.start.x_m, self.start.y_m, self.start.yaw_rad)
        for i in range(len(self.segments)):  # one step per segment (a handful), not per sample
            starts[i + 1] = _advance(starts[i : i + 1], lengths[i : i + 1], kappa[i : i + 1])[0]
        object.__setattr__(self, "_lengths", lengths)
        object.__setattr__(self, "_kappa", kappa)
        object.__setattr__(self, "_starts", starts)
        object.__setattr__(self, "_s0", np.concatenate([[0.0], np.cumsum(lengths)]))

    @property
    def length_m(self) -> float:
        """Total arc length, metres."""
        return float(self._s0[-1])

    @property
    def end(self) -> SE2:
        """Pose at the end of the last segment."""
        x, y, yaw = self._starts[-1]
        return SE2(float(x), float(y), float(wrap_angle(yaw)))

    @property
    def closed(self) -> bool:
        """Whether the end pose equals the start pose."""
        e, s = self.end, self.start
        return (
            math.hypot(e.x_m - s.x_m, e.y_m - s.y_m) <= self.closed_tolerance_m
            and abs(float(wrap_angle(e.yaw_rad - s.yaw_rad))) <= 1e-6
        )

    def poses_at(self, s_m: ArrayLike) -> NDArray[np.float64]:
        """``(Q, 3)`` poses ``(x_m, y_m, yaw_rad)`` at arc lengths ``s_m`` (clipped to the path)."""
        s = np.clip(np.asarray(s_m, dtype=np.float64).reshape(-1), 0.0, self.length_m)
        seg = np.clip(np.searchsorted(self._s0, s, side="right") - 1, 0, len(self.segments) - 1)
        local = s - self._s0[seg]
        out = _advance(self._starts[seg], local, self._kappa[seg])
        out[:, 2] = wrap_angle(out[:, 2])
        return out

    def curvature_at(self, s_m: ArrayLike) -> NDArray[np.float64]:
        """``(Q,)`` curvature (1/m) at arc lengths ``s_m``."""
        s = np.clip(np.asarray(s_m, dtype=np.float64).reshape(-1), 0.0, self.length_m)
        seg = np.clip(np.searchsorted(self._s0, s, side="right") - 1, 0, len(self.segments) - 1)
        return np.asarray(self._kappa[seg], dtype=np.float64)


def _advance(start: NDArray[np.float64], ds: NDArray[np.float64], kappa: NDArray[np.float64]) -> NDArray[np.float64]:
    """Closed-form pose after ``ds`` metres of constant curvature from ``start`` ``(Q, 3)``."""
    x0, y0, th0 = start[:, 0], start[:, 1], start[:, 2]
    th = th0 + kappa * ds
    straight = np.abs(kappa) < 1e-12
    k = np.where(straight, 1.0, kappa)
    x = np.where(straight, x0 + ds * np.cos(th0), x0 + (np.sin(th) - np.sin(th0)) / k)
    y = np.where(straight, y0 + ds * np.sin(th0), y0 - (np.cos(th) - np.cos(th0)) / k)
    return np.column_stack([x, y, th])


@dataclass(frozen=True, eq=False)
class Drive:
    """A path driven at constant speed from ``t = 0``; closed paths repeat, open ones stop at the end.

    Args:
        path: the path.
        speed_m_s: speed along the path, m/s (> 0).
    """

    path: Path
    speed_m_s: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.speed_m_s) and self.speed_m_s > 0):
            msg = f"drive: speed_m_s {self.speed_m_s!r} must be finite > 0"
            raise FencesValidationError(msg)

    def arc_length_at(self, t_s: ArrayLike) -> NDArray[np.float64]:
        """``(Q,)`` position along the path at times ``t_s`` (seconds from the start), metres."""
        s = self.speed_m_s * np.asarray(t_s, dtype=np.float64).reshape(-1)
        if self.path.closed:
            return np.asarray(np.mod(s, self.path.length_m), dtype=np.float64)
        return np.asarray(np.minimum(s, self.path.length_m), dtype=np.float64)

    def poses_at(self, t_s: ArrayLike) -> NDArray[np.float64]:
        """``(Q, 3)`` true poses ``(x_m, y_m, yaw_rad)`` at times ``t_s``."""
        return self.path.poses_at(self.arc_length_at(t_s))

    def velocities_at(self, t_s: ArrayLike) -> NDArray[np.float64]:
        """``(Q, 2)`` true body velocities ``(v_m_s, yaw_rate_rad_s)`` at times ``t_s``."""
        t = np.asarray(t_s, dtype=np.float64).reshape(-1)
        s = self.arc_length_at(t)
        moving = self.path.closed | (self.speed_m_s * t < self.path.length_m)
        v = np.where(moving, self.speed_m_s, 0.0)
        return np.column_stack([v, v * self.path.curvature_at(s)])


@dataclass(frozen=True)
class OdometryDrift:
    """Systematic odometry errors.

    Args:
        distance_scale: relative error of the travelled distance (0.003 = 0.3 % too long).
        yaw_scale: relative error of the yaw increments.
        yaw_rate_bias_rad_s: gyro bias added to the yaw rate, rad/s.
    """

    distance_scale: float = 0.003
    yaw_scale: float = 0.005
    yaw_rate_bias_rad_s: float = math.radians(0.1)

    @classmethod
    def none(cls) -> OdometryDrift:
        """No drift: the odometry equals the true trajectory."""
        return cls(0.0, 0.0, 0.0)


def odometry(
    t_s: ArrayLike, true_poses: ArrayLike, drift: OdometryDrift
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Dead-reckoned poses and body velocities from true poses sampled at ``t_s``.

    The true motion between samples ``k-1`` and ``k`` is taken in the body frame of sample
    ``k-1`` (``dx, dy, dyaw``), scaled (``1 + distance_scale``, ``1 + yaw_scale``), the bias
    ``yaw_rate_bias_rad_s * dt`` is added to ``dyaw``, and the increments are composed from the
    true first pose (cumulative sums, no per-sample loop).

    Args:
        t_s: ``(M,)`` increasing sample times, seconds.
        true_poses: ``(M, 3)`` true ``(x_m, y_m, yaw_rad)`` in ``odom``.
        drift: the error model.

    Returns:
        ``(M, 3)`` estimated poses in ``odom`` and ``(M, 3)`` body-frame velocities
        ``(vx_m_s, vy_m_s, yaw_rate_rad_s)`` of the estimate (backward differences; sample 0
        copies sample 1).
    """
    t = np.asarray(t_s, dtype=np.float64).reshape(-1)
    p = np.asarray(true_poses, dtype=np.float64).reshape(-1, 3)
    if t.size != p.shape[0]:
        msg = f"odometry: {t.size} stamps but {p.shape[0]} poses"
        raise FencesValidationError(msg)
    est = np.empty_like(p)
    vel = np.zeros_like(p)
    if t.size == 0:
        return est, vel
    dt = np.diff(t)
    dxy = np.diff(p[:, :2], axis=0)
    c, s = np.cos(p[:-1, 2]), np.sin(p[:-1, 2])
    body = np.column_stack([c * dxy[:, 0] + s * dxy[:, 1], -s * dxy[:, 0] + c * dxy[:, 1]])
    dyaw = wrap_angle(np.diff(p[:, 2]))
    body = body * (1.0 + drift.distance_scale)
    dyaw = dyaw * (1.0 + drift.yaw_scale) + drift.yaw_rate_bias_rad_s * dt
    yaw = p[0, 2] + np.concatenate([[0.0], np.cumsum(dyaw)])
    ce, se = np.cos(yaw[:-1]), np.sin(yaw[:-1])
    step = np.column_stack([ce * body[:, 0] - se * body[:, 1], se * body[:, 0] + ce * body[:, 1]])
    est[0] = p[0]
    est[1:, :2] = p[0, :2] + np.cumsum(step, axis=0)
    est[:, 2] = wrap_angle(yaw)
    if t.size > 1:
        safe = np.where(dt > 0, dt, 1.0)
        vel[1:, 0] = body[:, 0] / safe
        vel[1:, 1] = body[:, 1] / safe
        vel[1:, 2] = dyaw / safe
        vel[0] = vel[1]
    return est, vel
