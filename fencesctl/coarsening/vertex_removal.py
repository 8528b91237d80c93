"""Coarsening by safe vertex removal: free space only shrinks, removed accuracy moves into ``sigma_m``.

The paper claims that Fences "can easily adapt to bandwidth limitations" by trading accuracy
for size (section I); DESIGN.md "Functions and coarsening" fixes the safe direction. This
module removes vertices of a Fences set, vectorised over all contours, in rounds. A vertex
``v`` between its kept neighbours ``p`` and ``n`` may go only if all of these hold:

1. **Error bound.** Every fine vertex ``u`` the new segment ``p-n`` stands for (those between
   ``p`` and ``n`` in the fine contour, ``v`` and all vertices removed earlier) lies within
   ``tolerance_m`` of that segment. So the fine contour stays within ``tolerance_m`` of the
   coarse one (the distance to a segment is convex, so fine edges between such vertices do too).
2. **Labels survive.** ``label[p] == label[v] == label[n]``: a stretch is only ever merged with
   stretches of its own label, so an obstacle stretch of a free-space boundary is never
   relabelled field of view (nor the reverse), and every label change along a contour keeps
   both of its vertices.
3. **Free space only shrinks** (polygons of class free space). Each ring is oriented with free
   space on its left (outer rings counter-clockwise, holes clockwise). Removing ``v`` replaces
   ``p-v-n`` with the chord ``p-n``, which adds or removes the triangle ``(p, v, n)``: only a
   certain left turn at ``v`` (orientation beyond its floating-point error bound, or exactly
   collinear on an axis) puts that triangle on the free side, so the free polygon loses it
   (an outer ring shrinks, a hole grows). The closed triangle, grown by
   :data:`CONTACT_M`, must hold no other vertex of the same polygon (outer ring and holes):
   then no edge crosses the chord and the polygon stays simple.
4. In one round no two removed vertices of a contour are closer than three positions, so
   their triangles share no corner and every removal stays valid next to the others (each is
   checked against the vertices before the round). A vertex whose triangle was blocked is
   retried only after one of its neighbours changed.

Among the removable vertices each round takes those whose error is the smallest within two
positions on either side (ties by index): a greedy, cheapest-first order like Visvalingam's,
computed for all vertices at once. Rounds repeat until no vertex can go.

What the kept vertices take over from the ones they absorb (``u`` ranges over the fine
vertices strictly between ``p`` and ``n``, with their fine ``sigma_m`` and existence, and
``d_u`` their distance to the segment ``p-n``):

* ``sigma_m[p], sigma_m[n] <- max(sigma, max_u sqrt(sigma_u**2 + d_u**2))``: the displacement is
  added to the removed vertex's own uncertainty as an independent error, and because both
  ends are raised the sigma interpolated linearly anywhere along ``p-n``
  (:mod:`fencesctl.core.interpolation`) covers it. So every removed vertex lies within the
  coarse contour's positional uncertainty, and the lost accuracy shows up in ``sigma_m``.
* ``existence[p], existence[n] <- min(existence, min_u existence_u)``: the merged stretch is
  nowhere more certain than the least certain vertex it merged.

The raised ends also raise (or lower) the attributes of the stretches on their other side:
that only errs in the safe direction. Both rules apply to every contour class (the free-space
boundary also keeps its accuracy in ``sigma_m``). Obstacle contours have no containment rule;
their polyline ends are always kept.

Polygons the rule 3 argument does not hold for are left as they are: a free-space polygon
(outer ring with its holes) that shapely finds invalid (self-touching or crossing rings, as
Douglas-Peucker may leave them), and a hole whose parent is not a free-space polygon of the
set. :attr:`Coarsening.frozen_polygons` counts them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray

from fencesctl.core.errors import FencesValidationError
from fencesctl.core.fences import NO_PARENT, ContourClass, ContourKind, Fences

__all__ = ["CONTACT_M", "Coarsening", "coarsen", "coarsen_detailed"]

CONTACT_M = 1e-7
"""Distance (metres) within which a vertex counts as touching a removal triangle (and blocks it)."""

# Shewchuk's error bound of the 2D orientation determinant (ccwerrboundA), doubled for margin.
_ORIENT_ERROR = 2.0 * (3.0 + 16.0 * 2.0**-53) * 2.0**-53

_INF_RANK = np.iinfo(np.int64).max


@dataclass(frozen=True, eq=False)
class Coarsening:
    """Result of :func:`coarsen_detailed`.

    Attributes:
        fences: the coarse set (same contours, ids and order; a subset of the vertices).
        kept: ``(N,)`` bool over the fine vertices: which of them the coarse set keeps.
        tolerance_m: the tolerance used.
        rounds: removal rounds run.
        frozen_polygons: free-space polygons (outer ring + holes) left untouched (see module).
    """

    fences: Fences
    kept: NDArray[np.bool_]
    tolerance_m: float
    rounds: int
    frozen_polygons: int


def _ring_areas(coords: NDArray[np.float64], offsets: NDArray[np.int64], vc: NDArray[np.int64]) -> NDArray[np.float64]:
    """Signed shoelace area of every contour taken as a closed ring (counter-clockwise > 0)."""
    n = coords.shape[0]
    if n == 0:
        return np.zeros(offsets.size - 1)
    nxt = np.arange(1, n + 1, dtype=np.int64)
    ends = offsets[1:]
    nonempty = ends > offsets[:-1]
    nxt[ends[nonempty] - 1] = offsets[:-1][nonempty]
    x, y = coords[:, 0], coords[:, 1]
    # centred on each contour's first vertex to keep the products small
    x0 = x[offsets[:-1][vc]]
    y0 = y[offsets[:-1][vc]]
    term = (x - x0) * (y[nxt] - y0) - (x[nxt] - x0) * (y - y0)
    return np.asarray(0.5 * np.bincount(vc, weights=term, minlength=offsets.size - 1), dtype=np.float64)


def _polygon_groups(fences: Fences) -> tuple[NDArray[np.int64], NDArray[np.bool_], NDArray[np.float64], int]:
    """Per contour: polygon group (outer ring position, -1 if none), frozen flag, free-side sign.

    The sign is ``+1`` when free space lies left of the ring's direction, ``-1`` when right,
    ``0`` for contours that are not free-space polygons.
    """
    k = fences.n_contours
    group = np.full(k, -1, dtype=np.int64)
    frozen = np.zeros(k, dtype=bool)
    side = np.zeros(k)
    free = (fences.kind == ContourKind.POLYGON) & (fences.contour_class == ContourClass.FREE_SPACE)
    if not np.any(free):
        return group, frozen, side, 0
    ids = fences.contour_id
    is_hole = fences.parent_id != NO_PARENT
    sorter = np.argsort(ids)
    found = np.searchsorted(ids, fences.parent_id, sorter=sorter).clip(0, max(k - 1, 0))
    parent_pos = sorter[found]
    parent_ok = ids[parent_pos] == fences.parent_id
    outer = free & ~is_hole
    hole_ok = free & is_hole & parent_ok & outer[parent_pos]
    group[outer] = np.flatnonzero(outer)
    group[hole_ok] = parent_pos[hole_ok]
    frozen[free & is_hole & ~hole_ok] = True
    area = _ring_areas(fences.coords, fences.offsets, fences.vertex_contour)
    side[outer] = np.sign(area[outer])
    side[hole_ok] = -np.sign(area[hole_ok])
    frozen[free & (side == 0)] = True  # a ring without area has no inside to keep

    # validity of every outer ring with its holes, as shapely (GEOS) sees it
    members = np.flatnonzero(group >= 0)
    if members.size:
        counts = np.diff(fences.offsets)
        vmask = np.repeat(group >= 0, counts)
        ring_of_vertex = np.repeat(np.arange(k), counts)[vmask]
        rings = shapely.linearrings(fences.coords[vmask], indices=np.searchsorted(members, ring_of_vertex))
        order = np.lexsort((is_hole[members], group[members]))
        _, polygon_index = np.unique(group[members][order], return_inverse=True)
        polygons = shapely.polygons(rings[order], indices=polygon_index)
        outer_of_polygon = np.unique(group[members][order])
        bad_outer = outer_of_polygon[~shapely.is_valid(polygons)]
        frozen |= np.isin(group, bad_outer) & (group >= 0)
    n_frozen = int(np.count_nonzero(frozen & outer)) + int(np.count_nonzero(frozen & free & is_hole & ~hole_ok))
    return group, frozen, side, n_frozen


def _segment_distance(q: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distance from each point ``q[i]`` to the segment ``a[i]-b[i]``."""
    ab = b - a
    length2 = np.einsum("ij,ij->i", ab, ab)
    t = np.einsum("ij,ij->i", q - a, ab) / np.where(length2 > 0.0, length2, 1.0)
    t = np.clip(t, 0.0, 1.0)
    return np.asarray(np.hypot(*(q - (a + t[:, None] * ab)).T), dtype=np.float64)


def _certain_left_turn(p: NDArray[np.float64], v: NDArray[np.float64], n: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Whether ``p -> v -> n`` turns left beyond doubt (or is exactly collinear along an axis)."""
    left = (v[:, 0] - p[:, 0]) * (n[:, 1] - v[:, 1])
    right = (v[:, 1] - p[:, 1]) * (n[:, 0] - v[:, 0])
    det = left - right
    certain = det > _ORIENT_ERROR * (np.abs(left) + np.abs(right))
    on_axis = ((p[:, 0] == v[:, 0]) & (v[:, 0] == n[:, 0])) | ((p[:, 1] == v[:, 1]) & (v[:, 1] == n[:, 1]))
    return np.asarray(certain | on_axis, dtype=bool)


def _touches_triangle(
    q: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64]
) -> NDArray[np.bool_]:
    """Whether ``q[i]`` lies in the closed triangle ``a[i] b[i] c[i]`` or within :data:`CONTACT_M` of it."""

    def cross(o: NDArray[np.float64], e: NDArray[np.float64], r: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.asarray((e[:, 0] - o[:, 0]) * (r[:, 1] - o[:, 1]) - (e[:, 1] - o[:, 1]) * (r[:, 0] - o[:, 0]))

    orient = np.sign(cross(a, b, c))
    d1, d2, d3 = cross(a, b, q) * orient, cross(b, c, q) * orient, cross(c, a, q) * orient
    inside = (orient != 0) & (d1 >= 0) & (d2 >= 0) & (d3 >= 0)
    near = (
        (_segment_distance(q, a, b) <= CONTACT_M)
        | (_segment_distance(q, b, c) <= CONTACT_M)
        | (_segment_distance(q, c, a) <= CONTACT_M)
    )
    return np.asarray(inside | near, dtype=bool)


class _Rings:
    """Per-vertex view of the contours needed by the rounds (fine indices, ring arithmetic)."""

    def __init__(self, fences: Fences) -> None:
        self.fences = fences
        vc = fences.vertex_contour
        counts = np.diff(fences.offsets)
        self.vc = vc
        self.start = fences.offsets[:-1][vc]
        self.length = counts[vc]
        self.closed_c = fences.kind == ContourKind.POLYGON
        self.min_c = np.where(self.closed_c, 3, 2)
        self.group_c, self.frozen_c, self.side_c, self.frozen_polygons = _polygon_groups(fences)


def _neighbours(
    kept_idx: NDArray[np.int64], rings: _Rings
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """For each kept vertex (positions into ``kept_idx``): previous and next kept position (-1 at open ends), count."""
    m = kept_idx.size
    c = rings.vc[kept_idx]
    k = rings.fences.n_contours
    count_c = np.bincount(c, minlength=k)
    first_c = np.cumsum(count_c) - count_c
    pos = np.arange(m, dtype=np.int64)
    first = pos == first_c[c]
    last = pos == first_c[c] + count_c[c] - 1
    closed = rings.closed_c[c]
    prev = pos - 1
    nxt = pos + 1
    prev[first] = np.where(closed[first], first_c[c[first]] + count_c[c[first]] - 1, -1)
    nxt[last] = np.where(closed[last], first_c[c[last]], -1)
    return prev, nxt, count_c[c]


def _span_values(
    rings: _Rings,
    a_idx: NDArray[np.int64],
    b_idx: NDArray[np.int64],
    sigma0: NDArray[np.float64],
    exist0: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Over the fine vertices strictly between ``a_idx[i]`` and ``b_idx[i]`` (forward along the contour).

    Returns ``(max distance to segment a-b, max sqrt(sigma^2 + d^2), min existence)``; every
    span holds at least one vertex.
    """
    start = rings.start[a_idx]
    length = rings.length[a_idx]
    inner = (b_idx - a_idx) % length - 1  # vertices strictly between, >= 1
    owner = np.repeat(np.arange(a_idx.size), inner)
    first = np.cumsum(inner) - inner
    step = np.arange(owner.size, dtype=np.int64) - first[owner] + 1
    u = start[owner] + (a_idx[owner] - start[owner] + step) % length[owner]
    coords = rings.fences.coords
    d = _segment_distance(coords[u], coords[a_idx][owner], coords[b_idx][owner])
    cover = np.hypot(sigma0[u], d)
    return (
        np.maximum.reduceat(d, first),
        np.maximum.reduceat(cover, first),
        np.minimum.reduceat(exist0[u], first),
    )


def _blocked_by_vertices(
    rings: _Rings, kept_idx: NDArray[np.int64], p: NDArray[np.int64], v: NDArray[np.int64], n: NDArray[np.int64]
) -> NDArray[np.bool_]:
    """Whether another kept vertex of the same free polygon touches each triangle ``(p, v, n)`` (fine indices)."""
    blocked = np.zeros(v.size, dtype=bool)
    if v.size == 0:
        return blocked
    group_v = rings.group_c[rings.vc]
    pool = kept_idx[group_v[kept_idx] >= 0]
    coords = rings.fences.coords
    tri = np.stack([coords[p], coords[v], coords[n]], axis=1)
    lo = tri.min(axis=1) - CONTACT_M
    hi = tri.max(axis=1) + CONTACT_M
    tree = shapely.STRtree(shapely.points(coords[pool]))
    which, hit = tree.query(shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1]))
    q = pool[hit]
    other = (q != p[which]) & (q != v[which]) & (q != n[which]) & (group_v[q] == group_v[v[which]])
    which, q = which[other], q[other]
    touch = _touches_triangle(coords[q], coords[p[which]], coords[v[which]], coords[n[which]])
    blocked[which[touch]] = True
    return blocked


def _check_tolerance(tolerance_m: float) -> None:
    if not (math.isfinite(tolerance_m) and tolerance_m >= 0.0):
        msg = f"coarsen: tolerance_m must be a finite number >= 0, got {tolerance_m!r}"
        raise FencesValidationError(msg)


def coarsen_detailed(fences: Fences, tolerance_m: float) -> Coarsening:
    """:func:`coarsen`, with the kept-vertex mask and counters.

    Raises:
        FencesValidationError: if ``tolerance_m`` is negative or not finite.
    """
    _check_tolerance(tolerance_m)
    n = fences.n_vertices
    kept = np.ones(n, dtype=bool)
    sigma = fences.sigma_m.copy()
    exist = fences.existence.copy()
    rings = _Rings(fences)
    blocked = np.zeros(n, dtype=bool)
    rounds = 0
    while n:
        kept_idx = np.flatnonzero(kept)
        prev, nxt, count = _neighbours(kept_idx, rings)
        c = rings.vc[kept_idx]
        cand = (prev >= 0) & (nxt >= 0) & (count > rings.min_c[c]) & ~rings.frozen_c[c] & ~blocked[kept_idx]
        lab = fences.label
        cand &= (lab[kept_idx] == lab[kept_idx[np.where(prev >= 0, prev, 0)]]) & (
            lab[kept_idx] == lab[kept_idx[np.where(nxt >= 0, nxt, 0)]]
        )
        j = np.flatnonzero(cand)
        if j.size == 0:
            break
        p_idx, v_idx, n_idx = kept_idx[prev[j]], kept_idx[j], kept_idx[nxt[j]]
        side = rings.side_c[rings.vc[v_idx]]
        coords = fences.coords
        # orient every free-space ring with free space on the left: flip p and n where it lies right
        flip = side < 0
        a = np.where(flip[:, None], coords[n_idx], coords[p_idx])
        b = np.where(flip[:, None], coords[p_idx], coords[n_idx])
        turn_ok = (side == 0) | _certain_left_turn(a, coords[v_idx], b)
        j, p_idx, v_idx, n_idx = j[turn_ok], p_idx[turn_ok], v_idx[turn_ok], n_idx[turn_ok]
        if j.size == 0:
            break
        error, cover, least = _span_values(rings, p_idx, n_idx, fences.sigma_m, fences.existence)
        ok = error <= tolerance_m
        j, p_idx, v_idx, n_idx = j[ok], p_idx[ok], v_idx[ok], n_idx[ok]
        error, cover, least = error[ok], cover[ok], least[ok]
        if j.size == 0:
            break
        # the cheapest within two positions on either side goes first
        rank = np.full(kept_idx.size, _INF_RANK, dtype=np.int64)
        rank[j[np.lexsort((v_idx, error))]] = np.arange(j.size)
        mine = rank[j]
        chosen = np.ones(j.size, dtype=bool)
        for step in (prev, nxt):
            once = step[j]
            chosen &= (once < 0) | (mine < rank[np.where(once >= 0, once, 0)]) | (once == j)
            twice = np.where(once >= 0, step[np.where(once >= 0, once, 0)], -1)
            chosen &= (twice < 0) | (mine < rank[np.where(twice >= 0, twice, 0)]) | (twice == j)
        pick = np.flatnonzero(chosen)
        free = rings.side_c[rings.vc[v_idx[pick]]] != 0
        stop = np.zeros(pick.size, dtype=bool)
        stop[free] = _blocked_by_vertices(rings, kept_idx, p_idx[pick][free], v_idx[pick][free], n_idx[pick][free])
        blocked[v_idx[pick][stop]] = True
        go = pick[~stop]
        rounds += 1
        if go.size == 0:
            continue
        kept[v_idx[go]] = False
        for end in (p_idx[go], n_idx[go]):
            np.maximum.at(sigma, end, cover[go])
            np.minimum.at(exist, end, least[go])
            blocked[end] = False  # their triangles changed: try them again
    counts = np.bincount(rings.vc[kept], minlength=fences.n_contours) if n else np.zeros(fences.n_contours, np.int64)
    coarse = Fences(
        coords=fences.coords[kept],
        offsets=np.concatenate([[0], np.cumsum(counts)]),
        sigma_m=sigma[kept],
        existence=exist[kept],
        label=fences.label[kept],
        kind=fences.kind,
        contour_class=fences.contour_class,
        contour_id=fences.contour_id,
        parent_id=fences.parent_id,
        stamp_ns=fences.stamp_ns,
        frame_id=fences.frame_id,
        source=fences.source,
    )
    return Coarsening(coarse, kept, float(tolerance_m), rounds, rings.frozen_polygons)


def coarsen(fences: Fences, tolerance_m: float) -> Fences:
    """Remove vertices of ``fences`` in the safe direction, every removed vertex within ``tolerance_m``.

    See the module docstring for the rules: free-space polygons only shrink (holes only
    grow), labels survive, ``sigma_m`` of the kept vertices grows to cover what they absorb
    and existence of a merged stretch is the minimum of what it merged. Contours, their ids,
    order, kinds and classes are unchanged; ``tolerance_m = 0`` removes only vertices that
    lie exactly on their neighbours' segment.

    Args:
        fences: the fine set, any frame and source.
        tolerance_m: largest distance, metres, of a removed vertex from the coarse contour.

    Returns:
        The coarse set: a subset of the vertices of ``fences`` with updated ``sigma_m`` and
        existence.

    Raises:
        FencesValidationError: if ``tolerance_m`` is negative or not finite.
    """
    return coarsen_detailed(fences, tolerance_m).fences
