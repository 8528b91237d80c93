"""The driving corridor on Fences: boundaries left and right of the driven path and its usable width.

Driving-path detection in the paper reads elongated obstacles (walls, guard rails, rows of
posts) from the Fences. :func:`driving_corridor` measures, at stations every
``station_step_m`` along the trajectory, how far free space reaches to each side of the path
(perpendicular to the heading) and what stops it:

* a ray from the station to each side, ``max_lateral_m`` long, finds where free space ends
  (the first crossing of its boundary; the ground the vehicle drove over counts as free, as
  body-mounted sensors never see their own footprint) and the first obstacle polyline it
  crosses (exact segment intersections, shapely 2 over an STRtree of the parts);
* the side is bounded by that **obstacle** when the obstacle lies before, or at most
  ``obstacle_reach_m`` beyond, the end of free space: the boundary is then the obstacle
  polyline itself (the Fences' best estimate of the surface), not the free-space edge, which
  fusion keeps off an obstacle by its uncertain band. Without such a polyline, the free-space
  edge is the boundary, labelled as its vertices say (``obstacle`` between two obstacle
  vertices, else ``field_of_view``: nothing seen beyond); ``open`` when nothing ends within
  ``max_lateral_m``;
* a station with no fused free space within half the vehicle width gets NaN distances (the
  map does not know the path there);
* ``free_m`` is how far free space reaches on the side; ``width_m = left_m + right_m``
  (boundary to boundary); ``usable_width_m`` is the drivable part: on each side the free
  reach, but no closer than ``sigma_factor * sigma_m`` to an obstacle boundary; the corridor
  is *narrow* where the usable width is below the vehicle width.

The left / right boundary polylines are the boundary points, one per station, broken where a
station has no bounded end.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray

from fencesctl.core.fences import Fences
from fencesctl.functions.params import CorridorParams
from fencesctl.functions.scene import FencesScene
from fencesctl.functions.trajectory import Trajectory

_OPEN = 2


@dataclass(frozen=True, eq=False)
class Corridor:
    """The corridor at S stations along the path, column-wise.

    Args:
        s_m: ``(S,)`` arc length along the trajectory, metres.
        stamp_ns: ``(S,)`` time the vehicle passed the station.
        points: ``(S, 2)`` station positions, metres.
        yaw_rad: ``(S,)`` heading at the station.
        left_m: ``(S,)`` distance to the left boundary (``max_lateral_m`` if open, NaN if unknown).
        right_m: ``(S,)`` distance to the right boundary.
        left_free_m: ``(S,)`` how far free space reaches to the left (<= ``left_m``; NaN if unknown).
        right_free_m: ``(S,)``.
        left_bound: ``(S,)`` code into :data:`~fencesctl.functions.scene.BOUND_CODES`.
        right_bound: ``(S,)``.
        left_sigma_m: ``(S,)`` sigma of the obstacle bounding the left side (0 otherwise).
        right_sigma_m: ``(S,)``.
        width_m: ``(S,)`` ``left_m + right_m``.
        usable_width_m: ``(S,)`` drivable width: the free reach of each side, kept
            ``sigma_factor * sigma_m`` off an obstacle boundary.
        vehicle_width_m: the vehicle width the corridor was checked against.
        frame_id: frame of the points.
    """

    s_m: NDArray[np.float64]
    stamp_ns: NDArray[np.int64]
    points: NDArray[np.float64]
    yaw_rad: NDArray[np.float64]
    left_m: NDArray[np.float64]
    right_m: NDArray[np.float64]
    left_free_m: NDArray[np.float64]
    right_free_m: NDArray[np.float64]
    left_bound: NDArray[np.int8]
    right_bound: NDArray[np.int8]
    left_sigma_m: NDArray[np.float64]
    right_sigma_m: NDArray[np.float64]
    width_m: NDArray[np.float64]
    usable_width_m: NDArray[np.float64]
    vehicle_width_m: float
    frame_id: str = ""

    @property
    def size(self) -> int:
        """Number of stations S."""
        return int(self.s_m.size)

    @property
    def narrow(self) -> NDArray[np.bool_]:
        """``(S,)`` stations where the usable width is below the vehicle width."""
        return np.asarray(np.nan_to_num(self.usable_width_m, nan=np.inf) < self.vehicle_width_m, dtype=bool)

    def boundary_points(self, side: str) -> NDArray[np.float64]:
        """``(S, 2)`` boundary point per station on ``side`` (``left`` | ``right``); NaN where open or unknown."""
        left = np.column_stack([-np.sin(self.yaw_rad), np.cos(self.yaw_rad)])
        dist, bound = (self.left_m, self.left_bound) if side == "left" else (self.right_m, self.right_bound)
        sign = 1.0 if side == "left" else -1.0
        pts = np.asarray(self.points + left * (sign * dist)[:, None], dtype=np.float64)
        pts[(bound == _OPEN) | ~np.isfinite(dist)] = np.nan
        return pts

    def boundary_lines(self, side: str) -> list[NDArray[np.float64]]:
        """The boundary on ``side`` as polylines: runs of >= 2 consecutive bounded stations."""
        pts = self.boundary_points(side)
        valid = np.asarray(np.isfinite(pts).all(axis=1), dtype=bool)
        runs = []
        for ok, group in itertools.groupby(range(pts.shape[0]), key=lambda i: bool(valid[i])):
            idx = list(group)
            if ok and len(idx) >= 2:
                runs.append(pts[idx[0] : idx[-1] + 1])
        return runs

    def narrow_intervals(self) -> list[tuple[float, float]]:
        """``(from_s_m, to_s_m)`` stretches of the path where the corridor is narrow."""
        out = []
        narrow = self.narrow
        for ok, group in itertools.groupby(range(self.size), key=lambda i: bool(narrow[i])):
            idx = list(group)
            if ok:
                out.append((float(self.s_m[idx[0]]), float(self.s_m[idx[-1]])))
        return out

    def summary(self) -> dict[str, float | int]:
        """Min / mean / median usable width over the known stations, and how much is narrow."""
        known = np.isfinite(self.usable_width_m)
        w = self.usable_width_m[known]
        return {
            "stations": self.size,
            "stations_known": int(known.sum()),
            "usable_width_min_m": float(w.min()) if w.size else float("nan"),
            "usable_width_mean_m": float(w.mean()) if w.size else float("nan"),
            "usable_width_median_m": float(np.median(w)) if w.size else float("nan"),
            "narrow_stations": int(self.narrow.sum()),
            "narrow_intervals": len(self.narrow_intervals()),
        }


def _first_hit(
    rays: NDArray[np.object_], origins: NDArray[np.object_], parts: NDArray[np.object_], default: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Distance from each ray's origin to its first crossing of any of ``parts`` and the crossing point."""
    dist = np.full(rays.size, default)
    point = np.full((rays.size, 2), np.nan)
    if parts.size == 0 or rays.size == 0:
        return dist, point
    tree = shapely.STRtree(parts)
    ri, pj = tree.query(rays, predicate="intersects")
    if ri.size == 0:
        return dist, point
    cross = shapely.intersection(rays[ri], parts[pj])
    d = shapely.distance(origins[ri], cross)
    # the nearest point of the crossing to the origin
    near = shapely.shortest_line(origins[ri], cross)
    xy = shapely.get_coordinates(shapely.get_point(near, 1))
    order = np.lexsort((d, ri))
    ri, d, xy = ri[order], d[order], xy[order]
    first = np.concatenate([[True], ri[1:] != ri[:-1]])
    dist[ri[first]] = np.minimum(d[first], default)
    point[ri[first]] = xy[first]
    return dist, point


@dataclass(frozen=True, eq=False)
class _SideResult:
    dist: NDArray[np.float64]
    free: NDArray[np.float64]
    bound: NDArray[np.int8]
    sigma: NDArray[np.float64]


def _side(
    scene: FencesScene,
    free: shapely.Geometry,
    stations_xy: NDArray[np.float64],
    direction: NDArray[np.float64],
    known: NDArray[np.bool_],
    params: CorridorParams,
) -> _SideResult:
    reach = params.max_lateral_m
    ends = stations_xy + direction * reach
    rays = shapely.linestrings(np.stack([stations_xy, ends], axis=1))
    origins = shapely.points(stations_xy)
    free_parts = shapely.get_parts(shapely.boundary(free)) if not free.is_empty else np.zeros(0, object)
    free_d, free_xy = _first_hit(rays, origins, np.asarray(free_parts, dtype=object), reach)
    obs_d, _ = _first_hit(rays, origins, scene.obstacle_lines, np.inf)
    hit_obstacle = obs_d <= np.minimum(free_d + params.obstacle_reach_m, reach)
    dist = np.where(hit_obstacle, obs_d, free_d)
    bound = np.full(dist.size, _OPEN, dtype=np.int8)
    ended = free_d < reach
    if np.any(ended):
        bound[ended] = scene.boundary_label(free_xy[ended], 0.05)
    bound[hit_obstacle] = 0
    sigma = np.zeros(dist.size)
    if np.any(hit_obstacle):
        _, sig = scene.nearest_obstacle(stations_xy[hit_obstacle] + direction[hit_obstacle] * obs_d[hit_obstacle, None])
        sigma[hit_obstacle] = sig
    free_reach = np.minimum(free_d, dist)
    dist[~known] = np.nan
    free_reach[~known] = np.nan
    return _SideResult(dist, free_reach, bound, sigma)


def _driven_free(scene: FencesScene, trajectory: Trajectory, half_width_m: float) -> shapely.Geometry:
    """Free space with the vehicle's swept footprint added (its own sensors do not see it)."""
    if trajectory.size < 2:
        return scene.free
    swept = shapely.buffer(shapely.linestrings(trajectory.points), half_width_m, quad_segs=4)
    return shapely.union(scene.free, swept) if not scene.free.is_empty else swept


def driving_corridor(fences: Fences, trajectory: Trajectory, params: CorridorParams | None = None) -> Corridor:
    """The corridor along ``trajectory`` in one Fences set (see the module docstring).

    Args:
        fences: a fused set (or sensor sets joined), in the trajectory's frame.
        trajectory: the driven ``base_link`` poses.
        params: station spacing, reach, margins (defaults :class:`CorridorParams`).
    """
    params = params or CorridorParams()
    scene = FencesScene(fences)
    st = trajectory.stations(params.station_step_m)
    half_w = 0.5 * params.vehicle.width_m
    free = _driven_free(scene, trajectory, half_w)
    known = (
        np.asarray(shapely.dwithin(scene.free, shapely.points(st.points), half_w), dtype=bool)
        if st.size and not scene.free.is_empty
        else np.zeros(st.size, dtype=bool)
    )
    left = _side(scene, free, st.points, st.left, known, params)
    right = _side(scene, free, st.points, -st.left, known, params)
    width = left.dist + right.dist
    k = params.sigma_factor

    def drivable(side: _SideResult) -> NDArray[np.float64]:
        margin = np.where(side.bound == 0, side.dist - k * side.sigma, np.inf)
        return np.asarray(np.minimum(side.free, np.maximum(margin, 0.0)), dtype=np.float64)

    usable = drivable(left) + drivable(right)
    return Corridor(
        s_m=st.s_m,
        stamp_ns=st.stamp_ns,
        points=st.points,
        yaw_rad=st.yaw_rad,
        left_m=left.dist,
        right_m=right.dist,
        left_free_m=left.free,
        right_free_m=right.free,
        left_bound=left.bound,
        right_bound=right.bound,
        left_sigma_m=left.sigma,
        right_sigma_m=right.sigma,
        width_m=width,
        usable_width_m=usable,
        vehicle_width_m=params.vehicle.width_m,
        frame_id=fences.frame_id,
    )
