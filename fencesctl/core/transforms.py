"""Planar rigid transforms (SE(2)) and pose interpolation (REP-103: x forward, y left, yaw CCW).

Naming follows ``target_from_source``: ``world_from_vehicle.apply(points_vehicle)`` gives
``points_world``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fencesctl.core.errors import FencesValidationError


def wrap_angle(angle_rad: ArrayLike) -> NDArray[np.float64]:
    """Wrap angles to ``[-pi, pi)``."""
    a = np.asarray(angle_rad, dtype=np.float64)
    return np.asarray((a + np.pi) % (2.0 * np.pi) - np.pi, dtype=np.float64)


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Yaw (rotation about +z) of a unit quaternion, radians."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


@dataclass(frozen=True)
class SE2:
    """A planar rigid transform: rotation by ``yaw_rad``, then translation ``(x_m, y_m)``."""

    x_m: float = 0.0
    y_m: float = 0.0
    yaw_rad: float = 0.0

    def __post_init__(self) -> None:
        if not all(math.isfinite(v) for v in (self.x_m, self.y_m, self.yaw_rad)):
            msg = f"SE2: non-finite component in ({self.x_m}, {self.y_m}, {self.yaw_rad})"
            raise FencesValidationError(msg)

    @classmethod
    def identity(cls) -> SE2:
        """The identity transform."""
        return cls()

    def __matmul__(self, other: SE2) -> SE2:
        """Compose: ``(a @ b).apply(p) == a.apply(b.apply(p))``."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        return SE2(
            self.x_m + c * other.x_m - s * other.y_m,
            self.y_m + s * other.x_m + c * other.y_m,
            float(wrap_angle(self.yaw_rad + other.yaw_rad)),
        )

    def inverse(self) -> SE2:
        """The inverse transform."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        return SE2(-(c * self.x_m + s * self.y_m), s * self.x_m - c * self.y_m, -self.yaw_rad)

    def matrix(self) -> NDArray[np.float64]:
        """3x3 homogeneous matrix."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        return np.array([[c, -s, self.x_m], [s, c, self.y_m], [0.0, 0.0, 1.0]])

    def apply(self, points: ArrayLike) -> NDArray[np.float64]:
        """Transform ``(N, 2)`` points (metres) at once."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        out = np.empty_like(p)
        out[:, 0] = c * p[:, 0] - s * p[:, 1] + self.x_m
        out[:, 1] = s * p[:, 0] + c * p[:, 1] + self.y_m
        return out


def interpolate_se2(a: SE2, b: SE2, t: float) -> SE2:
    """Pose between ``a`` (``t = 0``) and ``b`` (``t = 1``): linear in x, y, shortest arc in yaw."""
    dyaw = float(wrap_angle(b.yaw_rad - a.yaw_rad))
    return SE2(
        a.x_m + t * (b.x_m - a.x_m),
        a.y_m + t * (b.y_m - a.y_m),
        float(wrap_angle(a.yaw_rad + t * dyaw)),
    )


def interpolate_poses(
    stamps_ns: NDArray[np.int64],
    x_m: NDArray[np.float64],
    y_m: NDArray[np.float64],
    yaw_rad: NDArray[np.float64],
    query_ns: ArrayLike,
    *,
    max_gap_ns: int | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Vectorised pose interpolation at many query stamps.

    Args:
        stamps_ns: ``(M,)`` strictly increasing pose stamps.
        x_m: ``(M,)`` x of each pose, metres.
        y_m: ``(M,)`` y of each pose, metres.
        yaw_rad: ``(M,)`` yaw of each pose, radians.
        query_ns: ``(Q,)`` stamps to interpolate at.
        max_gap_ns: a query between two poses further apart than this is not valid.

    Returns:
        ``(Q, 3)`` array of ``(x_m, y_m, yaw_rad)`` and a ``(Q,)`` validity mask; queries
        before the first or after the last pose are invalid (no extrapolation). A query equal
        to a pose stamp is valid whatever the gap.
    """
    q = np.asarray(query_ns, dtype=np.int64).reshape(-1)
    out = np.full((q.size, 3), np.nan)
    valid = np.zeros(q.size, dtype=bool)
    if stamps_ns.size == 0:
        return out, valid
    hi = np.searchsorted(stamps_ns, q, side="left")
    exact = (hi < stamps_ns.size) & (stamps_ns[np.minimum(hi, stamps_ns.size - 1)] == q)
    inside = (hi > 0) & (hi < stamps_ns.size)
    lo = np.clip(hi - 1, 0, stamps_ns.size - 1)
    hi_c = np.clip(hi, 0, stamps_ns.size - 1)
    gap = stamps_ns[hi_c] - stamps_ns[lo]
    if max_gap_ns is not None:
        inside &= gap <= max_gap_ns
    span = np.where(gap > 0, gap, 1).astype(np.float64)
    t = np.where(inside, (q - stamps_ns[lo]) / span, 0.0)
    dyaw = wrap_angle(yaw_rad[hi_c] - yaw_rad[lo])
    out[:, 0] = x_m[lo] + t * (x_m[hi_c] - x_m[lo])
    out[:, 1] = y_m[lo] + t * (y_m[hi_c] - y_m[lo])
    out[:, 2] = wrap_angle(yaw_rad[lo] + t * dyaw)
    e = np.flatnonzero(exact)
    out[e] = np.column_stack([x_m[hi[e]], y_m[hi[e]], yaw_rad[hi[e]]])
    valid = inside | exact
    out[~valid] = np.nan
    return out, valid
