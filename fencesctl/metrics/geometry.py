"""Fences and ground truth as shapely geometry and as sampled paths, for the metrics.

Two views of the same contours are needed to compare them:

* **areas** - free-space polygons (with holes) and ground-truth polygons become shapely 2
  geometries, built in one vectorised call each (:func:`free_space_geometry`,
  :func:`polygon_set_geometry`);
* **paths** - obstacle contours and true obstacle boundaries become points sampled at most
  ``step_m`` apart along their arc length (:class:`PathSamples`). Each sample keeps its
  neighbours along the path, so that the exact distance from a query point to the *continuous*
  path (not only to the nearest sample) can be found with a k-d tree (:func:`path_distance`).

All coordinates are metres in the frame of the inputs; nothing here changes frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from fencesctl.core.contours import polygon_groups, segment_distance_sq, successors
from fencesctl.core.fences import NO_PARENT, ContourClass, ContourKind, Fences
from fencesctl.core.interpolation import resample
from fencesctl.core.truth import PolygonSet

# shapely type ids of geometries that hold several parts
_MULTI_TYPE_IDS = (4, 5, 6, 7)
# shapely type ids of lines (LineString, LinearRing)
_LINE_TYPE_IDS = (1, 2)

NEIGHBOURS = 4
"""Nearest samples whose adjacent pieces :func:`path_distance` examines first."""


@dataclass(frozen=True, eq=False)
class PathSamples:
    """Points sampled along a set of paths (open or closed), in path order.

    Args:
        points: ``(P, 2)`` sample positions, metres.
        weights: ``(P,)`` arc length each sample stands for, metres (trapezoid rule: half of
            each adjacent piece), so ``weights.sum()`` is the total path length.
        next_index: ``(P,)`` index of the following sample on the same path, ``-1`` at the end
            of an open path. The path between a sample and its successor is a straight piece.
        prev_index: ``(P,)`` index of the preceding sample, ``-1`` at the start of an open path.
        sigma_m: ``(P,)`` positional standard deviation at each sample, metres (interpolated
            from the vertices for Fences; zeros for ground truth).
    """

    points: NDArray[np.float64]
    weights: NDArray[np.float64]
    next_index: NDArray[np.int64]
    prev_index: NDArray[np.int64]
    sigma_m: NDArray[np.float64]

    @property
    def size(self) -> int:
        """Number of samples P."""
        return int(self.points.shape[0])

    @property
    def length_m(self) -> float:
        """Total length of the sampled paths, metres."""
        return float(self.weights.sum())

    @classmethod
    def empty(cls) -> PathSamples:
        """No samples at all."""
        none = np.zeros(0, dtype=np.int64)
        return cls(np.zeros((0, 2)), np.zeros(0), none, none.copy(), np.zeros(0))


def _polygons_from_rings(
    coords: NDArray[np.float64],
    vertex_ring: NDArray[np.int64],
    ring_polygon: NDArray[np.int64],
    ring_is_hole: NDArray[np.bool_],
) -> NDArray[np.object_]:
    """Valid shapely polygons from open rings; ``ring_polygon`` groups holes with their shell.

    Rings may have any orientation and are closed implicitly. Invalid polygons (self-touching
    rings after simplification) are repaired with ``make_valid(method="structure")``, which
    unites shells and subtracts holes, so the area is the one the rings enclose.
    """
    if ring_polygon.size == 0:
        return np.zeros(0, dtype=object)
    rings = shapely.linearrings(coords, indices=vertex_ring)
    order = np.lexsort((ring_is_hole, ring_polygon))
    _, polygon_index = np.unique(ring_polygon[order], return_inverse=True)
    polygons = shapely.polygons(rings[order], indices=polygon_index)
    bad = ~shapely.is_valid(polygons)
    if np.any(bad):
        polygons[bad] = shapely.make_valid(polygons[bad], method="structure", keep_collapsed=False)
    return np.asarray(polygons, dtype=object)


def free_space_polygons(fences: Fences) -> NDArray[np.object_]:
    """One shapely polygon per free-space outer ring of ``fences``, with its holes.

    Free space = contours of kind polygon and class free space. A polygon whose ``parent_id``
    names another polygon is a hole of it (:mod:`fencesctl.core.fences`); holes whose parent
    is not an outer free-space polygon are dropped with it (``Fences.select``).

    Returns:
        ``(P,)`` object array of valid shapely (Multi)Polygons, metres, in ``fences.frame_id``.
    """
    keep = (fences.kind == ContourKind.POLYGON) & (fences.contour_class == ContourClass.FREE_SPACE)
    free = fences.select(keep)
    if free.n_contours == 0:
        return np.zeros(0, dtype=object)
    ring_polygon, is_hole = polygon_groups(free.contour_id, free.parent_id, NO_PARENT)
    usable = ring_polygon >= 0
    if not np.all(usable):
        free = free.select(usable)
        ring_polygon, is_hole = polygon_groups(free.contour_id, free.parent_id, NO_PARENT)
    return _polygons_from_rings(free.coords, free.vertex_contour, ring_polygon, is_hole)


def free_space_geometry(fences: Fences) -> shapely.Geometry:
    """Union of all free-space polygons of ``fences`` (see :func:`free_space_polygons`)."""
    return shapely.union_all(free_space_polygons(fences))


def polygon_set_geometry(polygons: PolygonSet) -> shapely.Geometry:
    """Union of a ground-truth :class:`~fencesctl.core.truth.PolygonSet`, metres."""
    counts = np.diff(polygons.offsets)
    vertex_ring = np.repeat(np.arange(counts.size, dtype=np.int64), counts)
    parts = _polygons_from_rings(polygons.coords, vertex_ring, polygons.ring_polygon, polygons.ring_is_hole)
    return shapely.union_all(parts)


def _path_links(group: NDArray[np.int64], closed: NDArray[np.bool_]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Successor/predecessor indices of samples stored path after path.

    Args:
        group: ``(P,)`` path number of each sample, non-decreasing.
        closed: ``(G,)`` per path number, whether the last sample connects back to the first.
    """
    n = group.size
    if n == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    counts = np.bincount(group, minlength=closed.size)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    nxt = successors(offsets, closed)
    # a one-sample path has no piece to walk along
    nxt[np.repeat(counts == 1, counts)] = -1
    prv = np.full(n, -1, dtype=np.int64)
    has = nxt >= 0
    prv[nxt[has]] = np.flatnonzero(has)
    return nxt, prv


def _trapezoid_weights(points: NDArray[np.float64], nxt: NDArray[np.int64]) -> NDArray[np.float64]:
    """Half of the length of each piece goes to each of its two end samples."""
    has_next = nxt >= 0
    piece = np.zeros(points.shape[0])
    piece[has_next] = np.hypot(*(points[nxt[has_next]] - points[has_next]).T)
    weights = 0.5 * piece
    np.add.at(weights, nxt[has_next], 0.5 * piece[has_next])
    return weights


def obstacle_samples(fences: Fences, step_m: float) -> PathSamples:
    """Samples along every obstacle contour of ``fences``, with interpolated ``sigma_m``.

    Obstacle contours are those of class obstacle (polylines, and closed outlines if a producer
    emits them; their closing segment is included). Points and ``sigma_m`` come from
    :func:`fencesctl.core.interpolation.resample`, the interpolation shared with fusion, so a
    sample's sigma is the linear interpolation of its segment's vertex sigmas.

    Args:
        fences: any set; other contours are ignored.
        step_m: largest distance between consecutive samples, metres (> 0).
    """
    keep = fences.contour_class == ContourClass.OBSTACLE
    obstacles = fences.select(keep)
    if obstacles.n_contours == 0:
        return PathSamples.empty()
    points, sigma, _, contour = resample(obstacles, step_m)
    # resample lists segment samples contour by contour and appends polyline end vertices;
    # a stable sort by contour puts every end vertex after the rest of its polyline
    order = np.argsort(contour, kind="stable")
    points, sigma, contour = points[order], sigma[order], contour[order]
    nxt, prv = _path_links(contour, obstacles.kind == ContourKind.POLYGON)
    return PathSamples(points, _trapezoid_weights(points, nxt), nxt, prv, sigma)


def line_parts(geometry: shapely.Geometry) -> NDArray[np.object_]:
    """The LineString parts of any geometry (points and polygons in collections are dropped)."""
    parts = np.asarray([geometry], dtype=object)
    while True:
        parts = parts[~shapely.is_empty(parts)]
        multi = np.isin(shapely.get_type_id(parts), _MULTI_TYPE_IDS)
        if not np.any(multi):
            break
        parts = np.concatenate([parts[~multi], shapely.get_parts(parts[multi])])
    return np.asarray(parts[np.isin(shapely.get_type_id(parts), _LINE_TYPE_IDS)], dtype=object)


def line_samples(geometry: shapely.Geometry, step_m: float) -> PathSamples:
    """Samples at most ``step_m`` apart along the line parts of ``geometry``.

    Every original vertex is kept and each piece is split evenly (``shapely.segmentize``). A
    closed line repeats its first point at the end, so it is sampled as an open path that ends
    where it starts; the trapezoid weights stay exact.

    Args:
        geometry: a (Multi)LineString or a collection holding lines, metres.
        step_m: largest distance between consecutive samples, metres (> 0).
    """
    if step_m <= 0:
        msg = f"line_samples: step_m must be > 0, got {step_m}"
        raise ValueError(msg)
    parts = line_parts(geometry)
    # zero-length pieces (touching points of an intersection) carry no boundary
    parts = parts[shapely.length(parts) > 0.0]
    if parts.size == 0:
        return PathSamples.empty()
    dense = shapely.segmentize(parts, step_m)
    points, group = shapely.get_coordinates(dense, return_index=True)
    group = group.astype(np.int64)
    nxt, prv = _path_links(group, np.zeros(parts.size, dtype=bool))
    return PathSamples(points, _trapezoid_weights(points, nxt), nxt, prv, np.zeros(group.size))


def _squared_distance_via_samples(
    query: NDArray[np.float64], path: PathSamples, nearest: NDArray[np.int64]
) -> NDArray[np.float64]:
    """Smallest squared distance from each query to the pieces that start or end at its ``nearest`` samples.

    Piece ``j`` runs from sample ``j`` to ``next_index[j]`` (a point if there is none); the
    pieces touching sample ``i`` are ``i`` and ``prev_index[i]``.
    """
    points = path.points
    end = np.where(path.next_index >= 0, path.next_index, np.arange(path.size))
    before = path.prev_index[nearest]
    q = query[:, None, :]
    best = np.full(nearest.shape, np.inf)
    for piece in (nearest, np.where(before >= 0, before, nearest)):
        np.minimum(best, segment_distance_sq(q, points[piece], points[end[piece]]), out=best)
    return np.asarray(best.min(axis=1), dtype=np.float64)


def path_distance(
    query: NDArray[np.float64], path: PathSamples, *, k: int = NEIGHBOURS
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Exact distance from each query point to the sampled paths, and the nearest samples.

    The paths are the straight pieces between consecutive samples. The nearest samples are
    found with :class:`scipy.spatial.cKDTree`, and the distance is the smallest distance to
    the pieces that start or end at them. The closest piece has an end within
    ``d + L/2`` of the query (``d`` its distance, ``L`` the longest piece), so a query whose
    examined samples do not yet reach that far is asked again with twice as many samples;
    the result is the distance to the continuous path, not to the nearest sample.

    Args:
        query: ``(Q, 2)`` points, metres.
        path: the samples to measure against; without samples every distance is ``inf``.
        k: number of nearest samples examined first (and returned).

    Returns:
        ``(distance_m (Q,), nearest (Q, k'))`` with ``k' = min(k, path.size)``: the indices of
        the ``k'`` nearest samples, nearest first.
    """
    q = np.asarray(query, dtype=np.float64).reshape(-1, 2)
    if path.size == 0:
        return np.full(q.shape[0], np.inf), np.zeros((q.shape[0], 0), dtype=np.int64)
    has_next = path.next_index >= 0
    half_piece = 0.5 * float(
        np.hypot(*(path.points[path.next_index[has_next]] - path.points[has_next]).T).max(initial=0.0)
    )
    tree = cKDTree(path.points)
    kk = max(1, min(k, path.size))
    reach, nearest = tree.query(q, k=kk)
    nearest = np.asarray(nearest, dtype=np.int64).reshape(q.shape[0], kk)
    reach = np.asarray(reach, dtype=np.float64).reshape(q.shape[0], kk)
    distance = np.sqrt(_squared_distance_via_samples(q, path, nearest))
    todo = np.flatnonzero(reach[:, -1] < distance + half_piece) if kk < path.size else np.zeros(0, np.int64)
    while todo.size:
        kk = min(2 * kk, path.size)
        more_reach, more = tree.query(q[todo], k=kk)
        more = np.asarray(more, dtype=np.int64).reshape(todo.size, kk)
        distance[todo] = np.sqrt(_squared_distance_via_samples(q[todo], path, more))
        if kk == path.size:
            break
        short = np.asarray(more_reach, dtype=np.float64).reshape(todo.size, kk)[:, -1] < distance[todo] + half_piece
        todo = todo[short]
    return distance, nearest


def weighted_mean(values: NDArray[np.float64], weights: NDArray[np.float64]) -> float:
    """Length-weighted mean; unweighted if all weights are zero; NaN for no values."""
    if values.size == 0:
        return float("nan")
    total = float(weights.sum())
    if total <= 0.0:
        return float(values.mean())
    return float(np.dot(values, weights) / total)
