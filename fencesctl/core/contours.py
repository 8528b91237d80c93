"""The one ragged-contour kernel: geometry of many contours stored as coords + offsets.

Every producer and consumer of Fences (sensor models, fusion, extraction, coarsening, metrics,
pictures, writers) works on the same layout, the one :mod:`fencesctl.core.fences` stores:

* ``coords`` ``(N, 2)`` float64 vertex positions in any isotropic unit (metres, cells, pixels);
* ``offsets`` ``(K + 1,)`` int64, contour ``k`` owns ``coords[offsets[k]:offsets[k + 1]]``;
* ``closed`` ``(K,)`` bool, whether contour ``k`` is a ring stored *open* (the first vertex is
  not repeated; the closing segment from the last vertex back to the first is implied).

and this module computes, once and vectorised over all contours (no Python loop per vertex),
the per-vertex columns they all need:

* :func:`successors` - index of the next vertex along the contour (``-1`` at a polyline's end),
  and :func:`segments`, the same as ``(start, end, contour)`` pairs;
* :func:`segment_lengths`, :func:`contour_lengths` - Euclidean lengths;
* :func:`ring_areas` - signed shoelace area of each contour taken as a ring;
* :func:`segment_projection`, :func:`segment_distance_sq`, :func:`segment_distance` - the
  nearest point of segments to points (its parameter along the segment) and the distance;
* :func:`simplify_keep_mask` - the bounded-error (Douglas-Peucker) simplification, GEOS'
  Douglas-Peucker through shapely with what GEOS lacks added around it (kept *indices*,
  fixed vertices, ring cuts);
* :func:`fill_polygons` - polygons with holes filled on a raster, with the one hole rule
  (``cv2.fillPoly``: with ``shapely.simplify`` the only library calls in ``core``).

**The hole rule** (Fences free space, DESIGN.md "The Fences model"): a polygon is an *outer*
ring (``parent_id == NO_PARENT``) together with the rings whose ``parent_id`` names it (its
holes). The covered area is the union over outer rings of *outer ring minus its holes*. A free
island inside a hole is an outer ring of its own and is covered again. A ring whose parent is
not an outer ring of the set (a hole of a hole) belongs to no polygon and is ignored, as
shapely's polygon model has no place for it (:func:`polygon_groups`).
"""

from __future__ import annotations

import itertools
from typing import Any

import cv2
import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from fencesctl.core.errors import FencesValidationError

__all__ = [
    "contour_lengths",
    "fill_polygons",
    "fill_rings",
    "polygon_groups",
    "ring_areas",
    "segment_distance",
    "segment_distance_sq",
    "segment_lengths",
    "segment_projection",
    "segments",
    "simplify_keep_mask",
    "successors",
    "vertex_contour",
]

_INT32_LIMIT = float(2**31 - 1)
_DISTANCE_SLACK = 1e-12
"""Relative slack on the simplification tolerance for the round-off of GEOS' distances."""


def vertex_contour(offsets: NDArray[np.int64]) -> NDArray[np.int64]:
    """``(N,)`` position ``0..K-1`` of the contour each vertex belongs to."""
    off: NDArray[np.int64] = np.asarray(offsets, dtype=np.int64)
    counts: NDArray[np.int64] = off[1:] - off[:-1]
    return np.repeat(np.arange(counts.size, dtype=np.int64), counts)


def successors(offsets: NDArray[np.int64], closed: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Index of the vertex that follows each vertex along its contour.

    The last vertex of a ring is followed by the ring's first vertex (a one-vertex ring by
    itself); the last vertex of an open contour by nothing (``-1``).

    Args:
        offsets: ``(K + 1,)`` contour offsets.
        closed: ``(K,)`` whether each contour is a ring stored open.

    Returns:
        ``(N,)`` int64 successor indices.
    """
    offsets = np.asarray(offsets, dtype=np.int64)
    closed = np.asarray(closed, dtype=bool)
    n = int(offsets[-1]) if offsets.size else 0
    nxt = np.arange(1, n + 1, dtype=np.int64)
    nonempty = offsets[1:] > offsets[:-1]
    last = offsets[1:][nonempty] - 1
    nxt[last] = np.where(closed[nonempty], offsets[:-1][nonempty], -1)
    return nxt


def segments(
    offsets: NDArray[np.int64], closed: NDArray[np.bool_]
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """All segments of all contours as vertex index pairs, in storage order.

    Rings include their closing segment (last vertex -> first vertex).

    Returns:
        ``(start (S,), end (S,), contour (S,))``: the vertex indices of each segment's ends and
        the position (``0..K-1``) of the contour it belongs to.
    """
    nxt = successors(offsets, closed)
    start = np.flatnonzero(nxt >= 0).astype(np.int64)
    return start, nxt[start], vertex_contour(offsets)[start]


def segment_lengths(
    coords: NDArray[np.float64], offsets: NDArray[np.int64], closed: NDArray[np.bool_]
) -> NDArray[np.float64]:
    """``(N,)`` length of the segment that starts at each vertex (0 at a polyline's end)."""
    pts = np.asarray(coords, dtype=np.float64).reshape(-1, 2)
    nxt = successors(offsets, closed)
    has = nxt >= 0
    out = np.zeros(pts.shape[0])
    out[has] = np.hypot(*(pts[nxt[has]] - pts[has]).T)
    return out


def contour_lengths(
    coords: NDArray[np.float64], offsets: NDArray[np.int64], closed: NDArray[np.bool_]
) -> NDArray[np.float64]:
    """``(K,)`` length of each contour (a ring's closing segment included)."""
    lengths = segment_lengths(coords, offsets, closed)
    k = np.asarray(offsets).size - 1
    return np.asarray(np.bincount(vertex_contour(offsets), weights=lengths, minlength=k), dtype=np.float64)


def ring_areas(coords: NDArray[np.float64], offsets: NDArray[np.int64]) -> NDArray[np.float64]:
    """``(K,)`` signed shoelace area of each contour taken as a ring (counter-clockwise > 0).

    Positions are taken relative to each ring's first vertex, which keeps the products small
    (and the round-off with them) for rings far from the origin.
    """
    pts = np.asarray(coords, dtype=np.float64).reshape(-1, 2)
    offsets = np.asarray(offsets, dtype=np.int64)
    k = offsets.size - 1
    if pts.shape[0] == 0:
        return np.zeros(k)
    vc = vertex_contour(offsets)
    nxt = successors(offsets, np.ones(k, dtype=bool))
    rel = pts - pts[offsets[:-1][vc]]
    term = rel[:, 0] * rel[nxt, 1] - rel[nxt, 0] * rel[:, 1]
    return np.asarray(0.5 * np.bincount(vc, weights=term, minlength=k), dtype=np.float64)


def segment_projection(
    points: ArrayLike, a: ArrayLike, b: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Nearest point of segments ``a``-``b`` to points: its parameter ``t`` and the squared distance.

    ``t`` in ``[0, 1]`` runs from ``a`` (0) to ``b`` (1), so an attribute at the nearest point
    is :func:`fencesctl.core.interpolation.interpolate` of the segment's end values at ``t``.
    A point whose projection falls inside the segment is measured with the cross product
    (``cross^2 / |ab|^2``), so a point exactly on the segment's line is at distance exactly 0
    (what lets a zero-tolerance simplification drop collinear lattice vertices); one beyond an
    end, by its distance to that end. A degenerate segment (``a == b``) is the point ``a``.

    Args:
        points: ``(..., 2)`` query points.
        a: ``(..., 2)`` segment starts, broadcasting against ``points``.
        b: ``(..., 2)`` segment ends, broadcasting against ``points``.

    Returns:
        ``(t, distance_sq)``, both of the broadcast shape without its last axis.
    """
    dot, length2, inside, distance_sq = _project(points, a, b)
    t = np.where(dot <= 0, 0.0, np.divide(dot, length2, out=np.ones_like(dot), where=inside))
    return np.asarray(t, dtype=np.float64), distance_sq


def _project(
    points: ArrayLike, a: ArrayLike, b: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_], NDArray[np.float64]]:
    """``(dot, |ab|^2, inside, distance_sq)`` of :func:`segment_projection`."""
    p = np.asarray(points, dtype=np.float64)
    a = np.asarray(a, dtype=np.float64)
    ab = np.asarray(b, dtype=np.float64) - a
    px, py = p[..., 0] - a[..., 0], p[..., 1] - a[..., 1]
    dx, dy = ab[..., 0], ab[..., 1]
    length2 = dx * dx + dy * dy
    dot = px * dx + py * dy
    inside = (dot > 0) & (dot < length2)
    cross = px * dy - py * dx
    beside = np.divide(cross * cross, length2, out=np.zeros_like(cross), where=inside)
    before = dot <= 0
    # beyond an end: the distance to that end (to a where dot <= 0, else to b)
    ex = np.where(before, px, px - dx)
    ey = np.where(before, py, py - dy)
    distance_sq = np.asarray(np.where(inside, beside, ex * ex + ey * ey), dtype=np.float64)
    return dot, np.broadcast_to(length2, dot.shape), inside, distance_sq


def segment_distance_sq(points: ArrayLike, a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """Squared distance from points to segments ``a``-``b`` (see :func:`segment_projection`)."""
    return _project(points, a, b)[3]


def segment_distance(points: ArrayLike, a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """Distance from points to segments ``a``-``b`` (see :func:`segment_distance_sq`)."""
    return np.sqrt(segment_distance_sq(points, a, b))


# -- simplification ---------------------------------------------------------------------------


def _first_max(
    values: NDArray[np.float64], group_start: NDArray[np.bool_], group: NDArray[np.int64]
) -> tuple[NDArray[Any], NDArray[Any]]:
    """Per run of one group (``group_start`` marks each run's first element): max and first arg."""
    firsts = np.flatnonzero(group_start)
    top = np.maximum.reduceat(values, firsts)
    pos = np.arange(values.size)
    arg = np.minimum.reduceat(np.where(values == top[group], pos, values.size), firsts)
    return top, arg


def _douglas_peucker(
    pts: NDArray[np.float64],
    keep: NDArray[np.bool_],
    vc: NDArray[np.int64],
    offsets: NDArray[np.int64],
    closed: NDArray[np.bool_],
    tolerance: float,
) -> None:
    """Douglas-Peucker of every chain between consecutive kept vertices, for all contours at once.

    Each chain (a ring's last kept vertex runs on to its first) is one GEOS line in a single
    ``shapely.simplify`` call: GEOS splits a chain at its farthest vertex from the chain's
    *segment* (the first one on ties) while that lies beyond the tolerance, exactly the rule
    documented in :func:`simplify_keep_mask`. The vertex index rides along as the Z
    coordinate, which GEOS carries through but ignores in its 2D distances, so the kept
    vertices come back as indices. ``keep`` is updated in place.
    """
    kept = np.flatnonzero(keep)
    if kept.size == 0:
        return
    contour = vc[kept]
    starts, size = offsets[:-1], np.diff(offsets)
    last = np.ones(kept.size, dtype=bool)
    last[:-1] = contour[1:] != contour[:-1]
    first = np.ones(kept.size, dtype=bool)
    first[1:] = last[:-1]
    nxt = np.empty_like(kept)
    nxt[:-1] = kept[1:]
    nxt[last] = kept[first]  # a ring's last kept vertex runs on to its first
    count = np.mod(nxt - kept, size[contour]) + 1  # vertices of the chain, both ends included
    count[last & ~closed[contour]] = 0  # an open contour's last vertex starts no chain
    count[count < 3] = 0  # adjacent kept vertices: nothing to remove
    if not np.any(count):
        return
    chain = np.repeat(np.arange(kept.size), count)
    step = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
    local = np.mod(kept[chain] - starts[contour[chain]] + step, size[contour[chain]])
    vertex = starts[contour[chain]] + local
    line = np.repeat(np.arange(np.count_nonzero(count)), count[count > 0])  # shapely wants 0..L-1
    lines = shapely.linestrings(np.column_stack([pts[vertex], vertex.astype(np.float64)]), indices=line)
    # GEOS rounds a distance twice (|cross| / |ab|^2 * |ab|): one equal to the tolerance on a
    # lattice may come out an ulp above it; the slack keeps such a vertex removable, as exact
    # arithmetic would
    simple = shapely.simplify(lines, tolerance * (1.0 + _DISTANCE_SLACK), preserve_topology=False)
    index = shapely.get_coordinates(simple, include_z=True)[:, 2]
    keep[index.astype(np.int64)] = True


def _drop_cuts(
    pts: NDArray[np.float64],
    keep: NDArray[np.bool_],
    cut: NDArray[np.int64],
    vc: NDArray[np.int64],
    starts: NDArray[np.int64],
    ends: NDArray[np.int64],
    tolerance: float,
) -> None:
    """Unkeep each ring vertex ``cut`` whose kept neighbours' segment holds the bound without it.

    A vertex is only dropped from a ring that keeps more than three. ``keep`` is updated in place.
    """
    ring = vc[cut]
    n_kept = np.bincount(vc[keep], minlength=starts.size)
    cut = cut[keep[cut] & (n_kept[ring] > 3)]
    if cut.size == 0:
        return
    ring = vc[cut]
    size = ends[ring] - starts[ring]
    kept = np.flatnonzero(keep)
    j = np.searchsorted(kept, cut)  # kept[j] == cut
    prev = kept[j - 1]
    prev = np.where((j == 0) | (vc[prev] != ring), kept[np.searchsorted(kept, ends[ring]) - 1], prev)
    nxt = kept[np.minimum(j + 1, kept.size - 1)]
    nxt = np.where((j + 1 >= kept.size) | (vc[nxt] != ring), kept[np.searchsorted(kept, starts[ring])], nxt)
    # the vertices strictly between prev and nxt along the ring, cut included
    local_prev = prev - starts[ring]
    count = np.mod(nxt - prev - 1, size)
    owner = np.repeat(np.arange(cut.size), count)
    step = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
    between = starts[ring][owner] + np.mod(local_prev[owner] + 1 + step, size[owner])
    dist = segment_distance(pts[between], pts[prev[owner]], pts[nxt[owner]])
    worst = np.full(cut.size, -np.inf)
    np.maximum.at(worst, owner, dist)
    keep[cut[worst <= tolerance]] = False


def simplify_keep_mask(
    coords: ArrayLike,
    offsets: ArrayLike,
    closed: ArrayLike,
    tolerance: float,
    fixed: ArrayLike | None = None,
) -> NDArray[np.bool_]:
    """Bounded-error Douglas-Peucker simplification of many contours at once: which vertices stay.

    The bound: every removed vertex lies within ``tolerance`` of the simplified contour's
    segment that replaces it (distance to the *segment*, not to the infinite line through its
    ends, so a vertex that doubles back beyond a segment's end is measured correctly). Exactly
    collinear vertices are removed even for ``tolerance == 0``.

    Anchors, kept from the start: both ends of an open contour; ``fixed`` vertices; for a ring,
    its first vertex and the vertex farthest from it. Each span between consecutive kept
    vertices is split at its farthest vertex (the first one on ties) while that lies beyond the
    tolerance: GEOS' Douglas-Peucker (``shapely.simplify``) on all spans of all contours in one
    call, the vertex indices carried through as Z (no loop per contour or vertex). A ring's two
    anchors were kept only because the ring had to be cut somewhere: afterwards each (first
    vertex, then the far one) is removed again, unless ``fixed``, when its neighbours' segment
    holds the vertices in between within the tolerance and the ring keeps more than three.

    Contours keep at least 2 (open) or 3 (ring) vertices when they had them: a ring that would
    keep fewer (a spike, or all its vertices at one point) keeps all its vertices.

    Args:
        coords: ``(N, 2)`` vertex positions in any isotropic unit.
        offsets: ``(K + 1,)`` contour offsets.
        closed: ``(K,)`` whether each contour is a ring stored open.
        tolerance: largest distance of a removed vertex from the simplified contour, ``>= 0``,
            in the unit of ``coords``.
        fixed: optional ``(N,)`` vertices that must stay (label changes, a sensor's origin).

    Returns:
        ``(N,)`` keep mask.
    """
    pts = np.asarray(coords, dtype=np.float64).reshape(-1, 2)
    offsets = np.asarray(offsets, dtype=np.int64)
    closed = np.asarray(closed, dtype=bool)
    if tolerance < 0 or not np.isfinite(tolerance):
        msg = f"simplify_keep_mask: tolerance must be finite and >= 0, got {tolerance}"
        raise ValueError(msg)
    n = pts.shape[0]
    keep = np.zeros(n, dtype=bool) if fixed is None else np.asarray(fixed, dtype=bool).copy()
    if n == 0:
        return keep
    starts, ends = offsets[:-1], offsets[1:]
    size = ends - starts
    vc = vertex_contour(offsets)
    nonempty = size > 0
    keep[starts[nonempty]] = True
    open_ = nonempty & ~closed
    keep[ends[open_] - 1] = True
    small = np.repeat((closed & (size <= 3)) | (~closed & (size <= 2)), size)
    keep |= small
    rings = np.flatnonzero(closed & (size > 3))
    far = np.zeros(0, dtype=np.int64)
    if rings.size:
        member = np.repeat(rings, size[rings])
        vertex = np.flatnonzero(np.isin(vc, rings))
        d2 = np.sum((pts[vertex] - pts[starts[member]]) ** 2, axis=1)
        first = np.concatenate([[True], member[1:] != member[:-1]])
        _, arg = _first_max(d2, first, np.cumsum(first) - 1)
        far = vertex[arg]
        keep[far] = True
    _douglas_peucker(pts, keep, vc, offsets, closed, float(tolerance))
    if rings.size:
        movable = np.ones(n, dtype=bool) if fixed is None else ~np.asarray(fixed, dtype=bool)
        for cut in (starts[rings], far[far != starts[rings]]):
            _drop_cuts(pts, keep, cut[movable[cut]], vc, starts, ends, float(tolerance))
    counts = np.bincount(vc[keep], minlength=size.size)
    spike = closed & (size > 3) & (counts < 3)
    keep |= np.repeat(spike, size)
    return keep


# -- filling ----------------------------------------------------------------------------------


def polygon_groups(
    contour_id: NDArray[np.int64], parent_id: NDArray[np.int64], no_parent: int
) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """Which polygon each ring belongs to under the hole rule (module docstring).

    Args:
        contour_id: ``(K,)`` ids of the rings (unique).
        parent_id: ``(K,)`` id of each ring's outer ring, ``no_parent`` for an outer ring.
        no_parent: the ``parent_id`` of an outer ring.

    Returns:
        ``(group (K,), is_hole (K,))``: the position (``0..K-1``) of the outer ring each ring
        belongs to (itself for an outer ring), ``-1`` for a ring that belongs to none (its
        parent is missing or is itself a hole); and whether each ring is a hole.
    """
    ids = np.asarray(contour_id, dtype=np.int64)
    parent = np.asarray(parent_id, dtype=np.int64)
    k = ids.size
    is_hole = parent != no_parent
    group = np.arange(k, dtype=np.int64)
    if not np.any(is_hole):
        return group, is_hole
    sorter = np.argsort(ids, kind="stable")
    pos = np.searchsorted(ids, parent[is_hole], sorter=sorter).clip(0, max(k - 1, 0))
    parent_pos = sorter[pos]
    found = ids[parent_pos] == parent[is_hole]
    usable = found & ~is_hole[parent_pos]
    group[is_hole] = np.where(usable, parent_pos, -1)
    return group, is_hole


def _fixed_point(
    coords: NDArray[np.float64], shift: int, dtype: type[np.int32] | type[np.int64] = np.int64
) -> NDArray[Any]:
    scaled = np.rint(np.asarray(coords, dtype=np.float64).reshape(-1, 2) * float(1 << shift))
    if np.any(np.abs(scaled) > _INT32_LIMIT):
        bad = np.asarray(coords).reshape(-1, 2)[np.abs(scaled).max(axis=1).argmax()].tolist()
        msg = f"fill: vertex at raster coordinates {bad} is beyond OpenCV's int32 range with shift={shift}"
        raise FencesValidationError(msg)
    return scaled.astype(dtype)


def fill_rings(
    shape: tuple[int, int],
    coords: ArrayLike,
    offsets: ArrayLike,
    *,
    shift: int,
    line_type: int = cv2.LINE_8,
) -> NDArray[np.uint8]:
    """One polygon (rings filled together, even-odd) on a ``shape`` raster, ``cv2.fillPoly``.

    Coordinates are raster ``(x = column, y = row)`` with pixel centres on integers. Under the
    even-odd rule an outer ring with holes inside it covers exactly *outer minus holes*, and a
    pixel the outline of any ring passes through is covered (OpenCV draws the outline), which is
    the rule under which ``cv2.findContours`` rings fill back to the very pixels they trace.

    Args:
        shape: ``(rows, cols)`` of the raster.
        coords: ``(N, 2)`` ring vertices in raster coordinates.
        offsets: ``(R + 1,)`` ring offsets.
        shift: fractional bits of the fixed-point vertex positions.
        line_type: ``cv2.LINE_8`` (a 0/255 mask) or ``cv2.LINE_AA`` (anti-aliased edges).

    Returns:
        ``shape`` uint8 raster, 255 inside.
    """
    image = np.zeros(shape, dtype=np.uint8)
    fixed = _fixed_point(np.asarray(coords, dtype=np.float64), shift, np.int32)
    cuts = [0, *np.asarray(offsets, dtype=np.int64)[1:-1].tolist(), fixed.shape[0]]  # as np.split cuts
    rings = [fixed[a:b].reshape(-1, 1, 2) for a, b in itertools.pairwise(cuts) if b > a]
    if rings and image.size:
        cv2.fillPoly(image, rings, 255, lineType=line_type, shift=shift)
    return image


def fill_polygons(
    shape: tuple[int, int],
    coords: ArrayLike,
    offsets: ArrayLike,
    group: ArrayLike,
    *,
    shift: int,
    line_type: int = cv2.LINE_8,
) -> NDArray[np.uint8]:
    """Polygons with holes on a ``shape`` raster under the hole rule (module docstring).

    Each polygon (its rings share a ``group``, see :func:`polygon_groups`) is filled with
    :func:`fill_rings` on the window of pixels it spans; polygons are combined with ``max``,
    so overlapping polygons unite instead of cancelling. Rings of group ``-1`` are skipped.
    One OpenCV call runs per polygon, never per vertex.

    Args:
        shape: ``(rows, cols)`` of the raster.
        coords: ``(N, 2)`` ring vertices in raster coordinates ``(x = column, y = row)``.
        offsets: ``(R + 1,)`` ring offsets.
        group: ``(R,)`` polygon number of each ring.
        shift: fractional bits of the fixed-point vertex positions.
        line_type: ``cv2.LINE_8`` or ``cv2.LINE_AA``.

    Returns:
        ``shape`` uint8 raster, 255 inside (graded at anti-aliased edges).
    """
    out = np.zeros(shape, dtype=np.uint8)
    pts = np.asarray(coords, dtype=np.float64).reshape(-1, 2)
    off = np.asarray(offsets, dtype=np.int64)
    grp = np.asarray(group, dtype=np.int64)
    size = np.diff(off)
    used = (grp >= 0) & (size > 0)
    if out.size == 0 or not np.any(used):
        return out
    fixed = _fixed_point(pts, shift)
    starts = off[:-1][used]
    lo = np.minimum.reduceat(fixed, off[:-1][size > 0], axis=0)[used[size > 0]] >> shift
    hi = (np.maximum.reduceat(fixed, off[:-1][size > 0], axis=0)[used[size > 0]] >> shift) + 2
    rings = np.flatnonzero(used)
    order = np.argsort(grp[rings], kind="stable")
    rings, lo, hi, starts = rings[order], lo[order], hi[order], starts[order]
    first = np.flatnonzero(np.concatenate([[True], grp[rings][1:] != grp[rings][:-1]]))
    bounds = np.append(first, rings.size)
    g_lo = np.minimum.reduceat(lo, first, axis=0) - 1
    g_hi = np.maximum.reduceat(hi, first, axis=0)
    rows, cols = shape
    for g in range(first.size):
        c0, r0 = max(int(g_lo[g, 0]), 0), max(int(g_lo[g, 1]), 0)
        c1, r1 = min(int(g_hi[g, 0]), cols), min(int(g_hi[g, 1]), rows)
        if c1 <= c0 or r1 <= r0:
            continue
        members = rings[bounds[g] : bounds[g + 1]]
        origin = np.array([c0, r0], dtype=np.int64) << shift
        window = np.zeros((r1 - r0, c1 - c0), dtype=np.uint8)
        polys = [(fixed[off[m] : off[m + 1]] - origin).astype(np.int32).reshape(-1, 1, 2) for m in members]
        cv2.fillPoly(window, polys, 255, lineType=line_type, shift=shift)
        np.maximum(out[r0:r1, c0:c1], window, out=out[r0:r1, c0:c1])
    return out
