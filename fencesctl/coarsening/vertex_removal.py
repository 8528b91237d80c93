"""Coarsening by safe vertex removal: free space only shrinks, removed accuracy moves into ``sigma_m``.

The paper claims that Fences "can easily adapt to bandwidth limitations" by trading accuracy
for size (section I); DESIGN.md "Functions and coarsening" fixes the safe direction. This
module removes vertices of a Fences set, vectorised over all contours, in rounds. A *run* of
one to :data:`MAX_RUN` consecutive vertices ``v1..vs`` between their kept neighbours ``p`` and
``n`` is replaced by the chord ``p-n`` only if all of these hold:

1. **Error bound.** Every fine vertex ``u`` the chord stands for (those between ``p`` and ``n``
   in the fine contour: the run and all vertices removed earlier) lies within ``tolerance_m``
   of the segment ``p-n``. So the fine contour stays within ``tolerance_m`` of the coarse one
   (the distance to a segment is convex, so the fine edges between such vertices do too).
2. **Labels survive, in the safe direction.** A label may change only from field of view to
   obstacle (the conservative reading: the free space is bounded there), never the reverse.
   When the run holds an obstacle vertex, both ends of the chord become obstacle, so a stretch
   labelled obstacle is always stood for by an obstacle chord; a field-of-view vertex may go
   into a chord of any label. A chord with an obstacle end turns the field of view it stands
   for into obstacle, so the fine segments with a field-of-view end between ``p`` and ``n`` may
   then total at most ``relabel_m`` (default :data:`RELABEL_FACTOR` x the tolerance): the teeth
   of a wall extracted as alternating obstacle and field-of-view cells merge into one obstacle
   stretch, while a long field-of-view boundary keeps its label. (A relabelled end also turns
   its segment on the other side half obstacle: at most one more fine segment.)
3. **Free space only shrinks** (polygons of class free space). Each ring is taken with free
   space on its left (outer rings counter-clockwise, holes clockwise). The chord cuts off the
   piece ``S = (p, v1, ..., vs, n)``. It must be a simple polygon lying on the free side
   (positive area beyond its floating-point error bound; for one vertex: a certain left turn,
   or exact collinearity along an axis), and no other vertex of the same polygon (outer ring
   and holes) may lie within :data:`CONTACT_M` of the closed ``S`` (GEOS's exact predicates).
   Then no edge can cross the chord, the ring stays simple and the polygon loses exactly
   ``S``: an outer ring shrinks, a hole grows.
4. **Independent removals.** A removal goes in a round only if it ranks best (smallest error,
   then the longest run, then the index) at every vertex ``p..n`` it touches, so the pieces
   of one round share no vertex and each stays valid next to the others (each was checked
   against the vertices before the round). Rounds repeat until nothing can go.

**Two tolerances.** Contours of class obstacle use ``obstacle_factor`` (default
:data:`OBSTACLE_FACTOR`) times the tolerance of the free-space polygons. The error of an
obstacle stretch is not lost: it moves into ``sigma_m``, which every consumer reads (fusion,
metrics, functions); free space cut off is lost for good. So, per byte, coarsening obstacles
harder is the cheaper trade, and a byte budget spends obstacle accuracy first. Everything
said below of "the tolerance" of an obstacle contour means its own.

Four steps come before the rounds:

* **Repair.** A free-space polygon that shapely finds invalid (self-touching rings, as
  Douglas-Peucker may leave them) is replaced by its ``make_valid`` rings
  (:mod:`.repair`): the geometry the metrics already read it as, so the containment argument
  holds and "free space only shrinks" is measured against the free space the metrics see.
* **Holes merged.** Holes of one polygon chained by gaps within the tolerance, of one label,
  become the convex hull of their vertices when that hull stays within the tolerance of them
  and clear of the other rings (:mod:`.holes`): the hole grows, the free space shrinks.
* **Polylines joined.** Obstacle polylines whose ends lie within the tolerance of each other
  become one, the gap bridged (:func:`.polylines.join_polylines`); the joined ends may then go.
* **Thin polygons.** An outer free-space polygon (with its holes) whose largest inscribed
  circle has a radius within ``tolerance_m`` is dropped whole: no point of it lies farther
  than the tolerance from its boundary, so dropping it loses free space within the tolerance,
  like any other removal.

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
vertex removal keeps their polyline ends (only joins and absorption below change them).

After the rounds, an obstacle polyline wholly within the tolerance of a longer one is absorbed
by it, the absorber's sigma raised to cover it (:func:`.polylines.absorb_polylines`).

A hole whose parent is not a free-space polygon of the set, and a free ring without area,
are left as they are (:attr:`Coarsening.frozen_polygons`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray

from fencesctl.coarsening.defaults import OBSTACLE_FACTOR, RELABEL_FACTOR
from fencesctl.coarsening.holes import merge_holes
from fencesctl.coarsening.polylines import absorb_polylines, join_polylines
from fencesctl.coarsening.repair import repair_free_polygons
from fencesctl.core.contours import polygon_groups, ring_areas, segment_distance
from fencesctl.core.errors import FencesValidationError
from fencesctl.core.fences import NO_PARENT, ContourClass, ContourKind, Fences, Label

__all__ = ["CONTACT_M", "OBSTACLE_FACTOR", "RELABEL_FACTOR", "Coarsening", "coarsen", "coarsen_detailed"]

CONTACT_M = 1e-7
"""Distance (metres) within which a vertex counts as touching a removal triangle (and blocks it)."""

# Shewchuk's error bound of the 2D orientation determinant (ccwerrboundA), doubled for margin.
_ORIENT_ERROR = 2.0 * (3.0 + 16.0 * 2.0**-53) * 2.0**-53

_INF_RANK = np.iinfo(np.int64).max

MAX_RUN = 4
"""Most consecutive vertices one removal replaces by a single chord."""


@dataclass(frozen=True, eq=False)
class Coarsening:
    """Result of :func:`coarsen_detailed`.

    Attributes:
        fences: the coarse set (the contours of ``base``, less dropped ones; a subset of its vertices).
        base: the fine set with invalid free-space polygons repaired (:mod:`.repair`); it is
            the input itself when nothing needed repair.
        kept: ``(N,)`` bool over the vertices of ``base``: which of them the coarse set keeps.
        tolerance_m: the tolerance used (free space; obstacle contours: ``obstacle_factor`` times it).
        obstacle_tolerance_m: the tolerance of the obstacle contours.
        rounds: removal rounds run.
        frozen_polygons: free-space polygons (outer ring + holes) left untouched (see module).
        repaired_polygons: invalid free-space polygons replaced by their valid rings first.
        dropped_contours: contours of free-space polygons dropped whole (see module).
        merged_holes: holes merged into convex hulls before the rounds (:mod:`.holes`).
        joined_polylines: joins of polyline ends before the rounds (:mod:`.polylines`).
        absorbed_polylines: polylines absorbed by a longer one after the rounds (:mod:`.polylines`).
    """

    fences: Fences
    base: Fences
    kept: NDArray[np.bool_]
    tolerance_m: float
    rounds: int
    frozen_polygons: int
    repaired_polygons: int
    dropped_contours: int
    merged_holes: int
    joined_polylines: int = 0
    absorbed_polylines: int = 0
    obstacle_tolerance_m: float = math.nan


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
    parent_pos, is_hole = polygon_groups(fences.contour_id, fences.parent_id, NO_PARENT)
    outer = free & ~is_hole
    hole_ok = free & is_hole & (parent_pos >= 0) & outer[np.maximum(parent_pos, 0)]
    group[outer] = np.flatnonzero(outer)
    group[hole_ok] = parent_pos[hole_ok]
    frozen[free & is_hole & ~hole_ok] = True
    area = ring_areas(fences.coords, fences.offsets)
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


def _certain_left_turn(p: NDArray[np.float64], v: NDArray[np.float64], n: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Whether ``p -> v -> n`` turns left beyond doubt (or is exactly collinear along an axis)."""
    left = (v[:, 0] - p[:, 0]) * (n[:, 1] - v[:, 1])
    right = (v[:, 1] - p[:, 1]) * (n[:, 0] - v[:, 0])
    det = left - right
    certain = det > _ORIENT_ERROR * (np.abs(left) + np.abs(right))
    on_axis = ((p[:, 0] == v[:, 0]) & (v[:, 0] == n[:, 0])) | ((p[:, 1] == v[:, 1]) & (v[:, 1] == n[:, 1]))
    return np.asarray(certain | on_axis, dtype=bool)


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
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Over the fine vertices strictly between ``a_idx[i]`` and ``b_idx[i]`` (forward along the contour).

    Returns ``(max distance to segment a-b, max sqrt(sigma^2 + d^2), min existence, field-of-view
    length)``, the last being the summed length of the fine segments from ``a`` to ``b`` with a
    field-of-view end (what a chord with an obstacle end relabels); every span holds at least
    one vertex.
    """
    start = rings.start[a_idx]
    length = rings.length[a_idx]
    inner = (b_idx - a_idx) % length - 1  # vertices strictly between, >= 1
    owner = np.repeat(np.arange(a_idx.size), inner)
    first = np.cumsum(inner) - inner
    step = np.arange(owner.size, dtype=np.int64) - first[owner] + 1
    u = start[owner] + (a_idx[owner] - start[owner] + step) % length[owner]
    before = start[owner] + (a_idx[owner] - start[owner] + step - 1) % length[owner]
    coords = rings.fences.coords
    d = segment_distance(coords[u], coords[a_idx][owner], coords[b_idx][owner])
    cover = np.hypot(sigma0[u], d)
    fov = rings.fences.label == Label.FIELD_OF_VIEW
    # the fine segments of the span: (before u, u) for every inner u, then (last inner, b)
    into_u = np.where(fov[u] | fov[before], np.hypot(*(coords[u] - coords[before]).T), 0.0)
    last = u[first + inner - 1]
    into_b = np.where(fov[last] | fov[b_idx], np.hypot(*(coords[b_idx] - coords[last]).T), 0.0)
    return (
        np.maximum.reduceat(d, first),
        np.maximum.reduceat(cover, first),
        np.minimum.reduceat(exist0[u], first),
        np.add.reduceat(into_u, first) + into_b,
    )


def _run_cut_ok(coords: NDArray[np.float64], chain: NDArray[np.int64], side: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Whether the piece ``(p, v1, ..., vs, n)`` a run removal cuts off is a simple polygon on the free side.

    ``chain`` is ``(M, s + 2)`` fine indices ``p, v1..vs, n``; ``side`` the free side of each ring.
    """
    pts = coords[chain]
    rel = pts - pts[:, :1, :]
    x, y = rel[:, :, 0], rel[:, :, 1]
    terms = x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y
    area2 = terms.sum(axis=1) * side
    bound = _ORIENT_ERROR * chain.shape[1] * np.abs(terms).sum(axis=1)
    ok = area2 > bound
    if np.any(ok):
        ok[ok] = shapely.is_valid(shapely.polygons(pts[ok]))
    return np.asarray(ok, dtype=bool)


def _blocked_by_vertices(rings: _Rings, kept_idx: NDArray[np.int64], chain: NDArray[np.int64]) -> NDArray[np.bool_]:
    """Whether another kept vertex of the same free polygon touches the piece each run removal cuts off.

    ``chain`` is ``(M, s + 2)`` fine indices ``p, v1..vs, n``; "touches" means within
    :data:`CONTACT_M` of the closed piece (GEOS's exact predicates, so no round-off lets one through).
    """
    blocked = np.zeros(chain.shape[0], dtype=bool)
    if chain.shape[0] == 0:
        return blocked
    group_v = rings.group_c[rings.vc]
    pool = kept_idx[group_v[kept_idx] >= 0]
    coords = rings.fences.coords
    pieces = shapely.polygons(coords[chain])
    tree = shapely.STRtree(shapely.points(coords[pool]))
    which, hit = tree.query(pieces, predicate="dwithin", distance=CONTACT_M)
    q = pool[hit]
    own = np.any(q[:, None] == chain[which], axis=1)
    other = ~own & (group_v[q] == group_v[chain[which, 0]])
    blocked[which[other]] = True
    return blocked


def _droppable(fences: Fences, rings: _Rings, tolerance_m: float) -> NDArray[np.bool_]:
    """Contours of free-space polygons no point of which lies farther than ``tolerance_m`` from their boundary."""
    drop = np.zeros(fences.n_contours, dtype=bool)
    if tolerance_m <= 0.0:
        return drop
    outers = np.flatnonzero((rings.group_c == np.arange(fences.n_contours)) & ~rings.frozen_c)
    if outers.size == 0:
        return drop
    members = np.isin(rings.group_c, outers)
    vmask = members[rings.vc]
    ring_index = np.searchsorted(np.flatnonzero(members), rings.vc[vmask])
    ring_geoms = shapely.linearrings(fences.coords[vmask], indices=ring_index)
    ring_pos = np.flatnonzero(members)
    is_hole = rings.group_c[ring_pos] != ring_pos
    order = np.lexsort((is_hole, rings.group_c[ring_pos]))
    outer_ids, polygon_index = np.unique(rings.group_c[ring_pos][order], return_inverse=True)
    polygons = shapely.polygons(ring_geoms[order], indices=polygon_index)
    # A polygon within ``t`` of its boundary lies in the tube of radius ``t`` around its rings,
    # whose area is at most 2 t L + pi t^2 per ring: a cheap necessary test before the exact one.
    rings_per_polygon = np.bincount(polygon_index, minlength=polygons.size)
    t = tolerance_m
    maybe = shapely.area(polygons) <= 2.0 * t * shapely.length(polygons) + np.pi * t * t * rings_per_polygon
    thin = np.zeros(polygons.size, dtype=bool)
    if np.any(maybe):
        # GEOS finds the largest inscribed circle to within ``precision``: the true radius is at most
        # the one returned plus that, and a polygon goes only if even that fits the tolerance
        precision = max(0.05 * t, 1e-3)
        radius = shapely.length(shapely.maximum_inscribed_circle(polygons[maybe], precision))
        thin[maybe] = radius + precision <= t
    drop[np.isin(rings.group_c, outer_ids[thin])] = True
    return drop


def _check_tolerance(tolerance_m: float) -> None:
    if not (math.isfinite(tolerance_m) and tolerance_m >= 0.0):
        msg = f"coarsen: tolerance_m must be a finite number >= 0, got {tolerance_m!r}"
        raise FencesValidationError(msg)


def _candidates(
    rings: _Rings,
    kept_idx: NDArray[np.int64],
    prev: NDArray[np.int64],
    nxt: NDArray[np.int64],
    count: NDArray[np.int64],
    run: int,
) -> NDArray[np.int64]:
    """``(M, run + 2)`` kept positions ``p, v1..v_run, n`` of every run of ``run`` vertices that may go (counts)."""
    c = rings.vc[kept_idx]
    start = np.flatnonzero((count >= rings.min_c[c] + run) & ~rings.frozen_c[c])
    chain = np.empty((start.size, run + 2), dtype=np.int64)
    chain[:, 0] = prev[start]
    chain[:, 1] = start
    for k in range(2, run + 2):
        before = chain[:, k - 1]
        chain[:, k] = np.where(before >= 0, nxt[np.maximum(before, 0)], -1)
    return np.asarray(chain[np.all(chain >= 0, axis=1)], dtype=np.int64)


def coarsen_detailed(
    fences: Fences,
    tolerance_m: float,
    *,
    relabel_m: float | None = None,
    relabel_factor: float = RELABEL_FACTOR,
    obstacle_factor: float = OBSTACLE_FACTOR,
) -> Coarsening:
    """:func:`coarsen`, with the kept-vertex mask and counters.

    Args:
        fences: the fine set.
        tolerance_m: the free-space tolerance, metres.
        relabel_m: most field-of-view length one chord may turn into obstacle, metres
            (default ``relabel_factor * tolerance_m``; 0 keeps every label change).
        relabel_factor: the default of ``relabel_m`` as a multiple of the tolerance.
        obstacle_factor: obstacle contours use ``obstacle_factor * tolerance_m`` (>= 1).

    Raises:
        FencesValidationError: if ``tolerance_m`` is negative or not finite.
    """
    _check_tolerance(tolerance_m)
    relabel = relabel_factor * tolerance_m if relabel_m is None else relabel_m
    _check_tolerance(relabel)
    obstacle_tolerance_m = obstacle_factor * tolerance_m
    if not (math.isfinite(obstacle_factor) and obstacle_factor >= 1.0):
        msg = f"coarsen: obstacle_factor must be a finite number >= 1, got {obstacle_factor!r}"
        raise FencesValidationError(msg)
    fences, repaired = repair_free_polygons(fences)
    fences, merged = merge_holes(fences, tolerance_m)
    fences, joined = join_polylines(fences, obstacle_tolerance_m)
    n = fences.n_vertices
    sigma = fences.sigma_m.copy()
    exist = fences.existence.copy()
    label = fences.label.copy()
    rings = _Rings(fences)
    tol_c = np.where(fences.contour_class == ContourClass.OBSTACLE, obstacle_tolerance_m, tolerance_m)
    dropped = _droppable(fences, rings, tolerance_m)
    kept = ~dropped[rings.vc] if n else np.ones(0, dtype=bool)
    coords = fences.coords
    rounds = 0
    while n:
        kept_idx = np.flatnonzero(kept)
        prev, nxt, count = _neighbours(kept_idx, rings)
        found: list[tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]] = []
        for run in range(1, MAX_RUN + 1):
            chain = _candidates(rings, kept_idx, prev, nxt, count, run)
            if chain.size == 0:
                continue
            fine = kept_idx[chain]
            side = rings.side_c[rings.vc[fine[:, 0]]]
            if run == 1:
                flip = side < 0
                a = np.where(flip[:, None], coords[fine[:, 2]], coords[fine[:, 0]])
                b = np.where(flip[:, None], coords[fine[:, 0]], coords[fine[:, 2]])
                shape_ok = (side == 0) | _certain_left_turn(a, coords[fine[:, 1]], b)
            else:
                shape_ok = side == 0
                free = ~shape_ok
                shape_ok[free] = _run_cut_ok(coords, fine[free], side[free])
            chain, fine = chain[shape_ok], fine[shape_ok]
            error, cover, least, fov_m = _span_values(rings, fine[:, 0], fine[:, -1], fences.sigma_m, fences.existence)
            # the chord is obstacle (at an end, or at both once an obstacle vertex goes): it may turn
            # at most ``relabel`` metres of field of view into obstacle
            obstacle_chord = np.any(label[fine] == Label.OBSTACLE, axis=1)
            ok = (error <= tol_c[rings.vc[fine[:, 0]]]) & (~obstacle_chord | (fov_m <= relabel))
            chain, fine, error, cover, least = chain[ok], fine[ok], error[ok], cover[ok], least[ok]
            is_free = rings.side_c[rings.vc[fine[:, 0]]] != 0
            ok = np.ones(chain.shape[0], dtype=bool)
            ok[is_free] = ~_blocked_by_vertices(rings, kept_idx, fine[is_free])
            padded = np.full((int(ok.sum()), MAX_RUN + 2), -1, dtype=np.int64)
            padded[:, : run + 2] = chain[ok]
            found.append((padded, error[ok], cover[ok], least[ok]))
        if not found or sum(f[0].shape[0] for f in found) == 0:
            break
        chain = np.concatenate([f[0] for f in found])
        error = np.concatenate([f[1] for f in found])
        cover = np.concatenate([f[2] for f in found])
        least = np.concatenate([f[3] for f in found])
        run_length = np.count_nonzero(chain >= 0, axis=1) - 2
        # cheapest first, longer runs first among equals; a removal goes when it is the best one
        # at every vertex it touches, so removals of one round share no vertex
        rank = np.empty(chain.shape[0], dtype=np.int64)
        rank[np.lexsort((chain[:, 1], -run_length, error))] = np.arange(chain.shape[0])
        valid = chain >= 0
        best = np.full(kept_idx.size, _INF_RANK, dtype=np.int64)
        np.minimum.at(best, chain[valid], np.broadcast_to(rank[:, None], chain.shape)[valid])
        chosen = np.all(~valid | (best[np.maximum(chain, 0)] == rank[:, None]), axis=1)
        rounds += 1
        go = np.flatnonzero(chosen)
        ends_p = kept_idx[chain[go, 0]]
        ends_n = kept_idx[chain[go, run_length[go] + 1]]
        inner = chain[go, 1:-1]
        kept[kept_idx[inner[(inner >= 0) & (np.arange(MAX_RUN)[None, :] < run_length[go, None])]]] = False
        # an obstacle vertex goes only into a chord that is obstacle at both ends
        run_obstacle = np.any((label[kept_idx[np.maximum(inner, 0)]] == Label.OBSTACLE) & (inner >= 0), axis=1)
        for end in (ends_p, ends_n):
            np.maximum.at(sigma, end, cover[go])
            np.minimum.at(exist, end, least[go])
            label[end[run_obstacle]] = Label.OBSTACLE
    keep_contour = ~dropped
    vmask = kept & keep_contour[rings.vc] if n else kept
    counts = np.bincount(rings.vc[vmask], minlength=fences.n_contours)[keep_contour]
    coarse = Fences(
        coords=fences.coords[vmask],
        offsets=np.concatenate([[0], np.cumsum(counts)]),
        sigma_m=sigma[vmask],
        existence=exist[vmask],
        label=label[vmask],
        kind=fences.kind[keep_contour],
        contour_class=fences.contour_class[keep_contour],
        contour_id=fences.contour_id[keep_contour],
        parent_id=fences.parent_id[keep_contour],
        stamp_ns=fences.stamp_ns,
        frame_id=fences.frame_id,
        source=fences.source,
        viewpoint=fences.viewpoint,
    )
    coarse, vmask, absorbed = absorb_polylines(coarse, fences, vmask, obstacle_tolerance_m)
    return Coarsening(
        coarse,
        fences,
        vmask,
        float(tolerance_m),
        rounds,
        rings.frozen_polygons,
        repaired,
        int(dropped.sum()),
        merged,
        joined,
        absorbed,
        obstacle_tolerance_m,
    )


def coarsen(fences: Fences, tolerance_m: float, *, obstacle_factor: float = OBSTACLE_FACTOR) -> Fences:
    """Remove vertices of ``fences`` in the safe direction, every removed vertex within ``tolerance_m``.

    See the module docstring for the rules: free-space polygons only shrink (holes only
    grow), labels survive, ``sigma_m`` of the kept vertices grows to cover what they absorb
    and existence of a merged stretch is the minimum of what it merged. Contours keep their
    ids, kinds and classes, except that thin free polygons are dropped, nearby holes merged and
    obstacle polylines joined end to end or absorbed by a longer one (the survivor keeps its
    id); ``tolerance_m = 0`` removes only vertices that lie exactly on their neighbours' segment.

    Args:
        fences: the fine set, any frame and source.
        tolerance_m: largest distance, metres, of a removed vertex from the coarse free-space contour.
        obstacle_factor: obstacle contours use ``obstacle_factor * tolerance_m`` (>= 1).

    Returns:
        The coarse set: a subset of the vertices of ``fences`` with updated ``sigma_m``,
        existence and labels (field of view -> obstacle only).

    Raises:
        FencesValidationError: if ``tolerance_m`` is negative or not finite, or ``obstacle_factor < 1``.
    """
    return coarsen_detailed(fences, tolerance_m, obstacle_factor=obstacle_factor).fences
