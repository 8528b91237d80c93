"""A Fences set seen as the geometry a function needs: free space, obstacles, labels, existence.

Functions read Fences only (never a grid). :class:`FencesScene` turns one set (fused, or a
window of sensor sets joined into one) into shapely 2 geometry once:

* ``free`` - the union of the free-space polygons (holes subtracted; overlapping sensor
  polygons united);
* ``obstacles`` - every obstacle contour as a line (polylines as they are, obstacle polygons by
  their ring; one collection, not noded), and ``obstacle_zone`` - each grown by ``sigma_factor * max(sigma_m) +
  clearance_m`` of its own vertices (the largest sigma of a contour, so the zone covers the
  band of every vertex and of every point between them, where sigma is interpolated linearly);
* ``safe`` = ``free - obstacle_zone``: where a rectangle may lie;
* :meth:`existence_at` - the existential certainty of free space at points, interpolated
  *exactly as fusion rasterises it* (:mod:`fencesctl.fusion.rasterise`): along the x-row through
  a point, linearly between the nearest ring crossings to its left and right, each carrying
  the value interpolated along its edge. Where several free polygons overlap the largest
  value counts (a point is as free as its most certain observation); outside every polygon 0;
* :meth:`boundary_label` - what bounds free space near points: the label of the nearest
  free-space edge (the paper's obstacle / field of view, from its vertices: an edge between two
  obstacle vertices is an obstacle edge, any other edge ends at the field of view), or
  ``obstacle`` where an obstacle line or its grown zone is within reach.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from fencesctl.core.contours import polygon_groups
from fencesctl.core.errors import FencesValidationError
from fencesctl.core.fences import NO_PARENT, ContourClass, ContourKind, Fences, Label
from fencesctl.core.interpolation import segments
from fencesctl.metrics.geometry import free_space_polygons

BOUND_OPEN = "open"
"""A side with nothing beyond it within reach (free space goes on)."""
BOUND_OBSTACLE = Label.OBSTACLE.text
BOUND_FIELD_OF_VIEW = Label.FIELD_OF_VIEW.text
BOUND_CODES = (BOUND_OBSTACLE, BOUND_FIELD_OF_VIEW, BOUND_OPEN)
"""Code ``i`` of a bound is ``BOUND_CODES[i]``: 0 obstacle, 1 field of view, 2 open."""

_LABEL_STEP_M = 0.1
"""Spacing of the free-boundary samples that carry vertex labels."""


@dataclass(frozen=True, eq=False)
class _Rings:
    """The free-space rings as edges, grouped by the polygon (outer ring + holes) they belong to."""

    x0: NDArray[np.float64]
    y0: NDArray[np.float64]
    x1: NDArray[np.float64]
    y1: NDArray[np.float64]
    e0: NDArray[np.float64]
    e1: NDArray[np.float64]
    group: NDArray[np.int64]
    n_groups: int


def _free_rings(fences: Fences) -> _Rings:
    free_mask = (fences.kind == ContourKind.POLYGON) & (fences.contour_class == ContourClass.FREE_SPACE)
    free = fences.select(free_mask)
    start, end, contour = segments(free)
    group_of_contour, _ = polygon_groups(free.contour_id, free.parent_id, NO_PARENT)
    # a ring of no polygon (a hole of a hole) bounds nothing
    usable = group_of_contour[contour] >= 0
    start, end, contour = start[usable], end[usable], contour[usable]
    c = free.coords
    return _Rings(
        c[start, 0], c[start, 1], c[end, 0], c[end, 1],
        free.existence[start], free.existence[end],
        group_of_contour[contour], free.n_contours,
    )  # fmt: skip


def _obstacle_lines(
    fences: Fences, sigma_factor: float, clearance_m: float
) -> tuple[NDArray[np.object_], NDArray[np.float64], NDArray[np.float64]]:
    """Every obstacle contour as a shapely line, its largest sigma and how far it is grown."""
    idx = np.flatnonzero(fences.contour_class == ContourClass.OBSTACLE)
    lines = np.empty(idx.size, dtype=object)
    sigma = np.zeros(idx.size)
    for j, k in enumerate(idx):  # one shapely object per contour, not per vertex
        sl = fences.contour_slice(int(k))
        xy = fences.coords[sl]
        if fences.kind[k] == ContourKind.POLYGON:
            xy = np.vstack([xy, xy[:1]])
        lines[j] = shapely.linestrings(xy)
        sigma[j] = float(fences.sigma_m[sl].max())
    return lines, sigma, sigma_factor * sigma + clearance_m


@dataclass(frozen=True, eq=False)
class SceneGeometry:
    """The two unions a :class:`FencesScene` is made of: free space and grown obstacles.

    They are the costly part of a scene of many sensor sets (GEOS unions of hundreds of
    overlapping polygons). Both are unions, so the geometry of a set joined from two parts is
    the union of the parts' geometries: windows of sensor sets that overlap by half share
    their halves' geometry (:meth:`united`) instead of uniting every set twice.

    Sensor sets that see different obstacle classes (a LiDAR plane passes over a kerb that the
    ultrasonic sensors see) are kept apart as fusion keeps them (``fusion.free_needs_every_class``):
    with ``layers``, ``free`` is where *every* class was seen free, the intersection of the
    per-class unions (a LiDAR polygon over a kerb is no free space for the low class). Joining
    two parts unites each class's free space before intersecting: a place may be seen free
    for one class in one half window and for the other in the next.

    Args:
        free: the union of the free-space polygons (holes subtracted); with ``layers``, their
            intersection.
        zone: the union of the obstacles grown by ``sigma_factor * max(sigma_m) + clearance_m``.
        layers: the free space seen per obstacle class (the union of the free polygons of the
            sets whose sensor sees and clears that class), in one fixed class order; empty when
            every set counts for every class.
    """

    free: shapely.Geometry
    zone: shapely.Geometry
    layers: tuple[shapely.Geometry, ...] = ()

    @staticmethod
    def _union_free(fences: Fences) -> shapely.Geometry:
        polygons = free_space_polygons(fences)
        return shapely.union_all(polygons) if polygons.size else shapely.Polygon()

    @classmethod
    def of(
        cls,
        fences: Fences,
        *,
        sigma_factor: float = 1.0,
        clearance_m: float = 0.0,
        layers: Sequence[Fences] | None = None,
    ) -> SceneGeometry:
        """The geometry of ``fences`` (see :class:`FencesScene` for the arguments).

        Args:
            fences: the set(s) joined; their obstacles make ``zone``.
            sigma_factor: see :class:`FencesScene`.
            clearance_m: see :class:`FencesScene`.
            layers: per obstacle class, the part of ``fences`` whose sensors see and clear
                it (``None``: every free polygon counts for every class).
        """
        per_class = tuple(cls._union_free(part) for part in layers) if layers is not None else ()
        free = _intersect(per_class) if layers is not None else cls._union_free(fences)
        lines, _, grow = _obstacle_lines(fences, sigma_factor, clearance_m)
        if lines.size == 0:
            return cls(free, shapely.Polygon(), per_class)
        zones = shapely.buffer(lines, np.maximum(grow, 1e-6), quad_segs=4)
        return cls(free, shapely.union_all(zones), per_class)

    def united(self, other: SceneGeometry) -> SceneGeometry:
        """The geometry of the two sets joined (same ``sigma_factor``, ``clearance_m`` and classes)."""
        zone = shapely.union(self.zone, other.zone)
        if self.layers or other.layers:
            if len(self.layers) != len(other.layers):
                msg = f"cannot join scene geometries of {len(self.layers)} and {len(other.layers)} obstacle classes"
                raise FencesValidationError(msg)
            layers = tuple(shapely.union(a, b) for a, b in zip(self.layers, other.layers, strict=True))
            return SceneGeometry(_intersect(layers), zone, layers)
        return SceneGeometry(shapely.union(self.free, other.free), zone)


def _intersect(parts: Sequence[shapely.Geometry]) -> shapely.Geometry:
    """Where every one of ``parts`` is (no part: nothing)."""
    if not parts:
        return shapely.Polygon()
    out = parts[0]
    for part in parts[1:]:  # one per obstacle class: two or three
        out = shapely.intersection(out, part)
    return out


class FencesScene:
    """Geometry of one Fences set for the functions (see the module docstring).

    Args:
        fences: the set (fused, or several sensor sets of a window joined into one).
        sigma_factor: obstacles are grown by ``sigma_factor * sigma_m`` ...
        clearance_m: ... plus this, metres.
        geometry: the set's :class:`SceneGeometry` made with the same ``sigma_factor`` and
            ``clearance_m``, if the caller has it already (default: computed here).
    """

    def __init__(
        self,
        fences: Fences,
        *,
        sigma_factor: float = 1.0,
        clearance_m: float = 0.0,
        geometry: SceneGeometry | None = None,
    ) -> None:
        self.fences = fences
        geometry = geometry or SceneGeometry.of(fences, sigma_factor=sigma_factor, clearance_m=clearance_m)
        self.free: shapely.Geometry = geometry.free
        self.obstacle_lines, self.obstacle_sigma_m, _ = _obstacle_lines(fences, sigma_factor, clearance_m)
        # a collection, not a union: noding hundreds of overlapping sensor polylines costs
        # seconds per window of sensor sets, and nothing here needs them noded
        lines = self.obstacle_lines
        self.obstacles: shapely.Geometry = shapely.geometrycollections(lines) if lines.size else shapely.LineString()
        self.obstacle_zone: shapely.Geometry = geometry.zone
        self.safe: shapely.Geometry = shapely.difference(self.free, self.obstacle_zone)
        shapely.prepare(self.safe)
        self._insets: dict[float, shapely.Geometry] = {}
        shapely.prepare(self.free)
        shapely.prepare(self.obstacle_zone)
        self._rings = _free_rings(fences)
        self._label_tree, self._label_values = self._boundary_samples(fences)
        self._obstacle_tree, self._obstacle_sigma, self._obstacle_dir = self._obstacle_samples(fences)

    def safe_inset(self, distance_m: float) -> shapely.Geometry:
        """The safe free space shrunk by ``distance_m`` (prepared; computed once per distance)."""
        key = round(distance_m, 9)
        if key not in self._insets:
            inset = shapely.buffer(self.safe, -distance_m, quad_segs=2) if not self.safe.is_empty else self.safe
            shapely.prepare(inset)
            self._insets[key] = inset
        return self._insets[key]

    # -- existence -------------------------------------------------------------------------

    def existence_at(self, points_m: ArrayLike) -> NDArray[np.float64]:
        """``(P,)`` existential certainty of free space at ``(P, 2)`` points (0 outside free space)."""
        pts = np.asarray(points_m, dtype=np.float64).reshape(-1, 2)
        r = self._rings
        out = np.zeros(pts.shape[0])
        if r.x0.size == 0 or pts.shape[0] == 0:
            return out
        # crossing pairs (edge, point): the half-open rule y0 <= y < y1 (or reversed) counts a
        # vertex on the row once, as scanline fill does
        order = np.argsort(pts[:, 1], kind="stable")
        ys = pts[order, 1]
        lo_y = np.minimum(r.y0, r.y1)
        hi_y = np.maximum(r.y0, r.y1)
        first = np.searchsorted(ys, lo_y, side="left")
        last = np.searchsorted(ys, hi_y, side="left")
        counts = last - first
        edge = np.repeat(np.arange(r.x0.size), counts)
        if edge.size == 0:
            return out
        offs = np.arange(edge.size) - np.repeat(np.cumsum(counts) - counts, counts)
        point = order[first[edge] + offs]
        py = pts[point, 1]
        t = (py - r.y0[edge]) / (r.y1[edge] - r.y0[edge])
        x_cross = r.x0[edge] + t * (r.x1[edge] - r.x0[edge])
        value = r.e0[edge] + t * (r.e1[edge] - r.e0[edge])
        key = point * r.n_groups + r.group[edge]
        srt = np.lexsort((x_cross, key))
        key, x_cross, value = key[srt], x_cross[srt], value[srt]
        # per (point, polygon): crossings left of the point; an odd count means inside
        px = pts[key // r.n_groups, 0]
        left_of = x_cross <= px
        starts = np.flatnonzero(np.concatenate([[True], key[1:] != key[:-1]]))
        n_left = np.add.reduceat(left_of.astype(np.int64), starts)
        inside = (n_left % 2) == 1
        li = starts + n_left - 1  # last crossing left of the point
        ri = li + 1  # first crossing right of it (same group: an odd count leaves one)
        ok = inside
        li, ri = li[ok], ri[ok]
        gpx = px[li]
        span = x_cross[ri] - x_cross[li]
        w = np.where(span > 0, (gpx - x_cross[li]) / np.where(span > 0, span, 1.0), 0.0)
        v = value[li] + w * (value[ri] - value[li])
        np.maximum.at(out, key[li] // r.n_groups, v)
        return out

    # -- labels ----------------------------------------------------------------------------

    @staticmethod
    def _boundary_samples(fences: Fences) -> tuple[cKDTree | None, NDArray[np.int8]]:
        free_mask = (fences.kind == ContourKind.POLYGON) & (fences.contour_class == ContourClass.FREE_SPACE)
        free = fences.select(free_mask)
        start, end, _ = segments(free)
        if start.size == 0:
            return None, np.zeros(0, dtype=np.int8)
        p0, p1 = free.coords[start], free.coords[end]
        n = np.maximum(1, np.ceil(np.hypot(*(p1 - p0).T) / _LABEL_STEP_M)).astype(np.int64)
        seg = np.repeat(np.arange(start.size), n)
        t = (np.arange(seg.size) - np.repeat(np.cumsum(n) - n, n)) / n[seg]
        pts = p0[seg] + (p1[seg] - p0[seg]) * t[:, None]
        # an edge is obstacle-bounded only between two obstacle vertices; an edge that leaves
        # an obstacle vertex towards a field-of-view vertex bounds what was not seen
        both = (free.label[start] == Label.OBSTACLE) & (free.label[end] == Label.OBSTACLE)
        labels = np.where(both, Label.OBSTACLE, Label.FIELD_OF_VIEW).astype(np.int8)[seg]
        return cKDTree(pts), labels

    @staticmethod
    def _obstacle_samples(fences: Fences) -> tuple[cKDTree | None, NDArray[np.float64], NDArray[np.float64]]:
        obstacle = fences.select(fences.contour_class == ContourClass.OBSTACLE)
        start, end, _ = segments(obstacle)
        if start.size == 0:
            return None, np.zeros(0), np.zeros(0)
        p0, p1 = obstacle.coords[start], obstacle.coords[end]
        n = np.maximum(1, np.ceil(np.hypot(*(p1 - p0).T) / _LABEL_STEP_M)).astype(np.int64)
        seg = np.repeat(np.arange(start.size), n)
        t = (np.arange(seg.size) - np.repeat(np.cumsum(n) - n, n)) / n[seg]
        pts = np.vstack([p0[seg] + (p1[seg] - p0[seg]) * t[:, None], p1])
        sig = np.concatenate([
            obstacle.sigma_m[start][seg] + t * (obstacle.sigma_m[end][seg] - obstacle.sigma_m[start][seg]),
            obstacle.sigma_m[end],
        ])  # fmt: skip
        direction = np.arctan2(p1[:, 1] - p0[:, 1], p1[:, 0] - p0[:, 0])
        return cKDTree(pts), sig, np.concatenate([direction[seg], direction])

    def nearest_obstacle(self, points_m: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Distance (to the nearest obstacle sample, 0.1 m apart) and its sigma at ``(P, 2)`` points.

        ``inf`` / 0 where the set has no obstacle.
        """
        pts = np.asarray(points_m, dtype=np.float64).reshape(-1, 2)
        if self._obstacle_tree is None or pts.shape[0] == 0:
            return np.full(pts.shape[0], np.inf), np.zeros(pts.shape[0])
        d, i = self._obstacle_tree.query(pts)
        return np.asarray(d, dtype=np.float64), self._obstacle_sigma[i]

    def obstacle_points_near(self, point_m: ArrayLike, radius_m: float) -> NDArray[np.float64]:
        """``(M, 2)`` the obstacle samples (0.1 m apart along every obstacle contour) within ``radius_m`` of a point."""
        if self._obstacle_tree is None:
            return np.zeros((0, 2))
        centre = np.asarray(point_m, dtype=np.float64).reshape(2)
        idx = self._obstacle_tree.query_ball_point(centre, radius_m)
        return np.asarray(self._obstacle_tree.data[np.asarray(idx, dtype=np.int64)], dtype=np.float64).reshape(-1, 2)

    def obstacle_direction(self, points_m: ArrayLike, reach_m: float) -> NDArray[np.float64]:
        """Direction (radians, modulo pi) of the nearest obstacle segment within ``reach_m``; NaN if none."""
        pts = np.asarray(points_m, dtype=np.float64).reshape(-1, 2)
        out = np.full(pts.shape[0], np.nan)
        if self._obstacle_tree is None or pts.shape[0] == 0:
            return out
        d, i = self._obstacle_tree.query(pts, distance_upper_bound=reach_m)
        hit = np.isfinite(d)
        out[hit] = self._obstacle_dir[i[hit]]
        return out

    def boundary_label(self, points_m: ArrayLike, reach_m: float) -> NDArray[np.int8]:
        """What bounds free space at ``(P, 2)`` points: a :data:`BOUND_CODES` code per point.

        ``obstacle`` where an obstacle line is within ``reach_m`` (plus its zone), else the
        label of the nearest free-space boundary within ``reach_m``, else ``open``.
        """
        pts = np.asarray(points_m, dtype=np.float64).reshape(-1, 2)
        out = np.full(pts.shape[0], 2, dtype=np.int8)
        if self._label_tree is not None and pts.shape[0]:
            d, i = self._label_tree.query(pts, distance_upper_bound=reach_m)
            hit = np.isfinite(d)
            out[hit] = self._label_values[i[hit]]
        near_obstacle = shapely.intersects_xy(self.obstacle_zone, pts[:, 0], pts[:, 1])
        dist, _ = self.nearest_obstacle(pts)
        out[near_obstacle | (dist <= reach_m)] = 0
        return out
