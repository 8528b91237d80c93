"""Fused Fences against the log's own returns: a check that needs no ground truth.

A LiDAR return is a place where something reflected the beam at the time of the scan. If the
fused map calls that place free, the map contradicts its own evidence (or the object moved).
Two shares summarise it:

* ``hits_in_free``: returns lying inside fused free space by more than ``tol_m`` (their
  distance to the free-space boundary exceeds the tolerance); lower is better, 0 is ideal
  for a static scene.
* ``hit_coverage``: returns within ``tol_m`` of a fused obstacle polyline; higher is better.

Ultrasonic echoes are placed on the sensor axis at their range (the echo's bearing is unknown
within the lobe), so their shares are reported beside the LiDAR ones, not mixed into them.
Points are given in the fused set's frame; the accumulator takes them in chunks so that a
long log is scored with flat memory.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
from numpy.typing import NDArray

from fencesctl.core.fences import ContourClass, Fences
from fencesctl.metrics.geometry import free_space_geometry


def _ratio(numerator: int, denominator: int) -> float:
    return float(numerator) / denominator if denominator else float("nan")


@dataclass
class _Counts:
    points: int = 0
    in_free: int = 0
    covered: int = 0

    def as_dict(self, prefix: str) -> dict[str, float | int]:
        return {
            f"{prefix}_points": self.points,
            f"{prefix}_in_free": _ratio(self.in_free, self.points),
            f"{prefix}_coverage": _ratio(self.covered, self.points),
        }


def obstacle_geometry(fences: Fences) -> shapely.Geometry:
    """All obstacle contours of ``fences`` as one geometry, metres (empty if none).

    Lines through the vertices, plus the vertices themselves: a point obstacle (a polyline of
    coincident vertices) has no length, and a zero-length line buffers to nothing.
    """
    obstacles = fences.select(fences.contour_class == ContourClass.OBSTACLE)
    if obstacles.n_vertices == 0:
        return shapely.GeometryCollection()
    counts = np.diff(obstacles.offsets)
    lined = np.repeat(counts >= 2, counts)
    parts = [shapely.multipoints(obstacles.coords)]
    if np.any(lined):
        parts.append(
            shapely.multilinestrings(
                shapely.linestrings(obstacles.coords[lined], indices=obstacles.vertex_contour[lined])
            )
        )
    return shapely.union_all(parts)


@dataclass
class HitsAccumulator:
    """Scores points against one fused set, chunk by chunk (see the module doc).

    Args:
        fused: the fused Fences (the map under test), in the frame of the points.
        tol_m: tolerance in metres (> 0) for "inside free space" and "near an obstacle".
    """

    fused: Fences
    tol_m: float = 0.25
    _per_source: dict[str, _Counts] = field(default_factory=dict, init=False)
    _echoes: _Counts = field(default_factory=_Counts, init=False)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.tol_m) and self.tol_m > 0):
            msg = f"hits: tol_m must be finite and > 0, got {self.tol_m!r}"
            raise ValueError(msg)
        free = free_space_geometry(self.fused)
        self._deep_free = shapely.buffer(free, -self.tol_m) if not free.is_empty else free
        obstacles = obstacle_geometry(self.fused)
        self._near_obstacle = shapely.buffer(obstacles, self.tol_m) if not obstacles.is_empty else obstacles
        shapely.prepare(self._deep_free)
        shapely.prepare(self._near_obstacle)

    def _score(self, points: NDArray[np.float64], counts: _Counts) -> None:
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        counts.points += int(pts.shape[0])
        if pts.shape[0] == 0:
            return
        if not self._deep_free.is_empty:
            counts.in_free += int(np.count_nonzero(shapely.contains_xy(self._deep_free, pts[:, 0], pts[:, 1])))
        if not self._near_obstacle.is_empty:
            counts.covered += int(np.count_nonzero(shapely.intersects_xy(self._near_obstacle, pts[:, 0], pts[:, 1])))

    def add_lidar(self, source: str, points: NDArray[np.float64]) -> None:
        """Score ``(N, 2)`` LiDAR return positions of ``source`` (metres, the fused frame)."""
        self._score(points, self._per_source.setdefault(source, _Counts()))

    def add_echoes(self, points: NDArray[np.float64]) -> None:
        """Score ``(N, 2)`` ultrasonic echo positions on their sensors' axes."""
        self._score(points, self._echoes)

    def result(self) -> dict[str, float | int]:
        """``hits_in_free``, ``hit_coverage`` and ``hit_points`` overall, per LiDAR source and for echoes."""
        total = _Counts()
        for c in self._per_source.values():
            total.points += c.points
            total.in_free += c.in_free
            total.covered += c.covered
        out: dict[str, float | int] = {
            "hits_in_free": _ratio(total.in_free, total.points),
            "hit_coverage": _ratio(total.covered, total.points),
            "hit_points": total.points,
            "tol_m": self.tol_m,
        }
        for source in sorted(self._per_source):
            out.update(self._per_source[source].as_dict(f"lidar_{source}"))
        out.update(self._echoes.as_dict("echo"))
        return out


HITS_KEYS: tuple[str, ...] = (
    "hits_in_free",
    "hit_coverage",
    "hit_points",
    "echo_in_free",
    "echo_coverage",
    "echo_points",
)
"""Keys of :meth:`HitsAccumulator.result` that exist for every log (the per-LiDAR-source keys vary)."""
