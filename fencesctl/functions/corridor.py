"""The driving corridor on Fences: boundaries left and right of the driven path and its usable width.

Driving-path detection in the paper reads elongated obstacles (walls, guard rails, rows of
posts) from the Fences. :func:`driving_corridor` measures, at stations every
``station_step_m`` along the trajectory, how far free space reaches to each side of the path
(perpendicular to the heading) and what stops it:

* a ray from the station to each side, ``max_lateral_m`` long, ends at the first crossing of
  an obstacle line or of the free-space boundary, whichever is nearer (exact segment
  intersections, shapely 2 over an STRtree of the parts);
* the end is labelled ``obstacle`` when an obstacle line is hit within
  ``obstacle_tolerance_m`` of where free space ends, or when the nearest free-space vertex
  there is labelled obstacle; ``field_of_view`` when free space simply ends there (nothing
  seen beyond); ``open`` when nothing ends within ``max_lateral_m``;
* a station that is not inside free space gets NaN distances (the map does not know the path
  there);
* ``width_m = left_m + right_m``; ``usable_width_m`` also keeps ``sigma_factor * sigma_m`` off
  each obstacle-bounded side; the corridor is *narrow* where the usable width is below the
  vehicle width.

The left / right boundary polylines are the ray ends, one per station, broken where a station
has no bounded end.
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
        left_bound: ``(S,)`` code into :data:`~fencesctl.functions.scene.BOUND_CODES`.
        right_bound: ``(S,)``.
        left_sigma_m: ``(S,)`` sigma of the obstacle bounding the left side (0 otherwise).
        right_sigma_m: ``(S,)``.
        width_m: ``(S,)`` ``left_m + right_m``.
        usable_width_m: ``(S,)`` width minus the sigma margins of obstacle-bounded sides.
        vehicle_width_m: the vehicle width the corridor was checked against.
        frame_id: frame of the points.
    """

    s_m: NDArray[np.float64]
    stamp_ns: NDArray[np.int64]
    points: NDArray[np.float64]
    yaw_rad: NDArray[np.float64]
    left_m: NDArray[np.float64]
    right_m: NDArray[np.float64]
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
        pts = self.points + left * (sign * dist)[:, None]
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


def _side(
    scene: FencesScene,
    stations_xy: NDArray[np.float64],
    direction: NDArray[np.float64],
    inside: NDArray[np.bool_],
    params: CorridorParams,
) -> tuple[NDArray[np.float64], NDArray[np.int8], NDArray[np.float64]]:
    reach = params.max_lateral_m
    ends = stations_xy + direction * reach
    rays = shapely.linestrings(np.stack([stations_xy, ends], axis=1))
    origins = shapely.points(stations_xy)
    free_parts = shapely.get_parts(shapely.boundary(scene.free)) if not scene.free.is_empty else np.zeros(0, object)
    free_d, free_xy = _first_hit(rays, origins, np.asarray(free_parts, dtype=object), reach)
    obs_d, obs_xy = _first_hit(rays, origins, scene.obstacle_lines, np.inf)
    tol = params.obstacle_tolerance_m
    hit_obstacle = obs_d <= free_d + tol
    dist = np.where(hit_obstacle, np.minimum(obs_d, free_d), free_d)
    bound = np.full(dist.size, _OPEN, dtype=np.int8)
    ended = free_d < reach
    if np.any(ended):
        bound[ended] = scene.boundary_label(free_xy[ended], tol)
    bound[hit_obstacle] = 0
    where = np.where(hit_obstacle[:, None], obs_xy, free_xy)
    sigma = np.zeros(dist.size)
    obstacle_bounded = bound == 0
    if np.any(obstacle_bounded):
        _, sig = scene.nearest_obstacle(where[obstacle_bounded])
        sigma[obstacle_bounded] = sig
    dist[~inside] = np.nan
    return dist, bound, sigma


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
    inside = (
        np.asarray(shapely.contains_xy(scene.free, st.points[:, 0], st.points[:, 1]), dtype=bool)
        if st.size
        else np.zeros(0, dtype=bool)
    )
    left_m, left_b, left_s = _side(scene, st.points, st.left, inside, params)
    right_m, right_b, right_s = _side(scene, st.points, -st.left, inside, params)
    width = left_m + right_m
    k = params.sigma_factor
    usable = width - k * (left_s + right_s)
    return Corridor(
        s_m=st.s_m,
        stamp_ns=st.stamp_ns,
        points=st.points,
        yaw_rad=st.yaw_rad,
        left_m=left_m,
        right_m=right_m,
        left_bound=left_b,
        right_bound=right_b,
        left_sigma_m=left_s,
        right_sigma_m=right_s,
        width_m=width,
        usable_width_m=usable,
        vehicle_width_m=params.vehicle.width_m,
        frame_id=fences.frame_id,
    )
