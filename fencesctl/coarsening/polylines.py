"""Fewer obstacle polylines: ends joined across small gaps, fragments absorbed by the polyline they lie along.

A fused set's obstacle polylines come from the medial axis of the occupied cells, in many short
pieces (the street sample: 237 polylines, median length 0.6 m, 139 of two vertices). Every one
costs a contour and keeps both its ends, so they set the floor of vertex removal. Two steps
lower it, both in the safe direction:

* :func:`join_polylines` (before vertex removal). Two polylines whose ends are each other's
  nearest end, at most ``tolerance_m`` apart, become one: the second is appended to the
  first, oriented so that the two ends meet, and the gap is bridged by a segment. Nothing is
  removed, so no accuracy is lost; the bridge claims obstacle over a gap no wider than the
  tolerance (obstacle is the conservative reading). The joined ends become inner vertices that
  vertex removal may then take, under its own rules. A polyline joins at most one other per
  round; rounds repeat, so chains join pair by pair.
* :func:`absorb_polylines` (after vertex removal). A polyline that lies wholly within
  ``tolerance_m`` of a longer one (a parallel fragment, a spur) goes, if that longer one is not
  itself within the tolerance of a still longer one (absorbers are never absorbed, so one pass
  suffices and no coverage is chained). Every fine vertex ``u`` of the absorbed polyline is
  assigned to its nearest segment among the absorbers; both ends of that segment take
  ``max(sigma, sqrt(sigma_u**2 + d_u**2))`` (``d_u`` the distance to it) and
  ``min(existence, existence_u)``, so the sigma interpolated at the nearest point covers ``u``
  and the merged stretch is nowhere more certain than what it merged. An obstacle vertex is
  only absorbed by a segment with obstacle at both ends (labels survive); a polyline one
  vertex of which cannot be absorbed so stays whole.

:func:`fencesctl.coarsening.checks.check_coarsening` checks absorbed polylines independently
(count ``absorbed``).
"""

from __future__ import annotations

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from fencesctl.core.fences import ContourKind, Fences, Label

__all__ = ["absorb_polylines", "join_polylines", "polyline_segments"]


def _polyline_positions(fences: Fences) -> NDArray[np.int64]:
    counts = np.diff(fences.offsets)
    return np.flatnonzero((fences.kind == ContourKind.POLYLINE) & (counts >= 1))


def join_polylines(fences: Fences, tolerance_m: float, *, max_rounds: int = 16) -> tuple[Fences, int]:
    """Join polylines whose ends lie within ``tolerance_m`` of each other (see the module docstring).

    Returns:
        ``(set, joins made)``; the set is ``fences`` when none was made.
    """
    total = 0
    for _ in range(max_rounds):
        fences, joined = _join_round(fences, tolerance_m)
        if joined == 0:
            break
        total += joined
    return fences, total


def _join_round(fences: Fences, tolerance_m: float) -> tuple[Fences, int]:
    lines = _polyline_positions(fences)
    if tolerance_m <= 0.0 or lines.size < 2:
        return fences, 0
    # ends: 2 per polyline (0 = first vertex, 1 = last vertex)
    first_v = fences.offsets[:-1][lines]
    last_v = fences.offsets[1:][lines] - 1
    end_v = np.concatenate([first_v, last_v])
    owner = np.concatenate([np.arange(lines.size), np.arange(lines.size)])
    tree = cKDTree(fences.coords[end_v])
    k = min(4, end_v.size)
    dist, idx = tree.query(fences.coords[end_v], k=k, distance_upper_bound=tolerance_m)
    dist, idx = np.atleast_2d(dist), np.atleast_2d(idx)
    valid = idx < end_v.size
    other = valid & (owner[np.minimum(idx, end_v.size - 1)] != owner[:, None])
    # nearest end of another polyline and of the same class (the first such column)
    cls = fences.contour_class[lines]
    same_class = other & (cls[owner[np.minimum(idx, end_v.size - 1)]] == cls[owner][:, None])
    has = np.any(same_class, axis=1)
    col = np.argmax(same_class, axis=1)
    nearest = np.where(has, idx[np.arange(end_v.size), col], -1)
    e = np.flatnonzero(has)
    mutual = e[(nearest[nearest[e]] == e) & (e < nearest[e])]
    if mutual.size == 0:
        return fences, 0
    a_end, b_end = mutual, nearest[mutual]
    a_line, b_line = owner[a_end], owner[b_end]
    # each polyline in one join per round
    uses = np.bincount(np.concatenate([a_line, b_line]), minlength=lines.size)
    one = (uses[a_line] == 1) & (uses[b_line] == 1)
    a_end, b_end, a_line, b_line = a_end[one], b_end[one], a_line[one], b_line[one]
    if a_end.size == 0:
        return fences, 0
    # joined contour = A oriented to end at its joined end, then B oriented to start at its joined end
    n_lines = lines.size
    a_reverse = a_end < n_lines  # A joins at its first vertex: reverse A
    b_reverse = b_end >= n_lines  # B joins at its last vertex: reverse B
    k_all = fences.n_contours
    order_key = np.arange(k_all, dtype=np.float64)  # B goes right after A in the contour order
    order_key[lines[b_line]] = lines[a_line] + 0.5
    reverse = np.zeros(k_all, dtype=bool)
    reverse[lines[a_line[a_reverse]]] = True
    reverse[lines[b_line[b_reverse]]] = True
    contour_order = np.argsort(order_key, kind="stable")
    counts = np.diff(fences.offsets)
    starts = fences.offsets[:-1]
    c_of = np.repeat(contour_order, counts[contour_order])
    pos = np.arange(c_of.size) - np.repeat(
        np.cumsum(counts[contour_order]) - counts[contour_order], counts[contour_order]
    )
    vertex = np.where(reverse[c_of], starts[c_of] + counts[c_of] - 1 - pos, starts[c_of] + pos)
    merged_away = np.zeros(k_all, dtype=bool)
    merged_away[lines[b_line]] = True
    # new contour table: every contour in the new order except the B's, which belong to their A
    owner_c = contour_order.copy()
    owner_c[merged_away[contour_order]] = -1
    out_c = contour_order[~merged_away[contour_order]]
    group = np.maximum.accumulate(np.where(owner_c >= 0, np.arange(k_all), -1))  # B takes the A before it
    new_counts = np.bincount(group, weights=counts[contour_order], minlength=k_all)[owner_c >= 0].astype(np.int64)
    return Fences(
        coords=fences.coords[vertex],
        offsets=np.concatenate([[0], np.cumsum(new_counts)]),
        sigma_m=fences.sigma_m[vertex],
        existence=fences.existence[vertex],
        label=fences.label[vertex],
        kind=fences.kind[out_c],
        contour_class=fences.contour_class[out_c],
        contour_id=fences.contour_id[out_c],
        parent_id=fences.parent_id[out_c],
        stamp_ns=fences.stamp_ns,
        frame_id=fences.frame_id,
        source=fences.source,
        viewpoint=fences.viewpoint,
    ), int(a_end.size)


def polyline_segments(fences: Fences) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """Segments of the polylines of ``fences`` as ``(start vertex, end vertex, contour position)``."""
    counts = np.diff(fences.offsets)
    lines = np.flatnonzero((fences.kind == ContourKind.POLYLINE) & (counts >= 2))
    n_seg = counts[lines] - 1
    c = np.repeat(lines, n_seg)
    start = np.repeat(fences.offsets[:-1][lines], n_seg) + (
        np.arange(c.size) - np.repeat(np.cumsum(n_seg) - n_seg, n_seg)
    )
    return start.astype(np.int64), (start + 1).astype(np.int64), c.astype(np.int64)


def _nearest_on_segments(
    q: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Distance from ``q[i]`` to segment ``a[i]-b[i]`` and the parameter ``t`` of the nearest point."""
    ab = b - a
    length2 = np.einsum("ij,ij->i", ab, ab)
    t = np.clip(np.einsum("ij,ij->i", q - a, ab) / np.where(length2 > 0.0, length2, 1.0), 0.0, 1.0)
    return np.asarray(np.hypot(*(q - (a + t[:, None] * ab)).T), dtype=np.float64), t


def _vertex_index(fences: Fences, pos: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Vertex indices of the contours at ``pos``, in that order, and the position in ``pos`` each belongs to."""
    counts = np.diff(fences.offsets)[pos]
    owner = np.repeat(np.arange(pos.size), counts)
    first = np.cumsum(counts) - counts
    return fences.offsets[:-1][pos][owner] + np.arange(owner.size) - first[owner], owner


def _line_geoms(fences: Fences, pos: NDArray[np.int64]) -> NDArray[np.object_]:
    """Each polyline at ``pos`` as a shapely linestring (a polyline has at least 2 vertices)."""
    idx, owner = _vertex_index(fences, pos)
    return np.asarray(shapely.linestrings(fences.coords[idx], indices=owner), dtype=object)


def absorb_polylines(
    coarse: Fences, base: Fences, kept: NDArray[np.bool_], tolerance_m: float
) -> tuple[Fences, NDArray[np.bool_], int]:
    """Drop polylines of ``coarse`` within ``tolerance_m`` of a longer one (see the module docstring).

    Args:
        coarse: the set after vertex removal; its contours are those of ``base`` (or fewer).
        base: the fine set ``kept`` refers to.
        kept: ``(N_base,)`` the fine vertices ``coarse`` keeps.
        tolerance_m: largest distance of an absorbed polyline from its absorber.

    Returns:
        ``(set, kept mask over base, polylines absorbed)``.
    """
    lines = np.flatnonzero(coarse.kind == ContourKind.POLYLINE)
    if tolerance_m <= 0.0 or lines.size < 2:
        return coarse, kept, 0
    geoms = _line_geoms(coarse, lines)
    base_lines = np.flatnonzero(base.kind == ContourKind.POLYLINE)
    order = np.argsort(base.contour_id[base_lines])
    at = np.searchsorted(base.contour_id[base_lines], coarse.contour_id[lines], sorter=order)
    base_of = base_lines[order[np.clip(at, 0, base_lines.size - 1)]]
    fine_geoms = _line_geoms(base, base_of)
    length = shapely.length(geoms)
    q, p = shapely.STRtree(geoms).query(fine_geoms, predicate="dwithin", distance=tolerance_m)
    longer = (length[p] > length[q]) | ((length[p] == length[q]) & (p < q))
    q, p = q[longer], p[longer]
    covered = shapely.covers(shapely.buffer(geoms[p], tolerance_m), fine_geoms[q])
    q, p = q[covered], p[covered]
    absorber = np.ones(lines.size, dtype=bool)
    absorber[q] = False  # within the tolerance of a longer one: may be absorbed, never absorbs
    absorbed = np.zeros(lines.size, dtype=bool)
    absorbed[q[absorber[p]]] = True
    s0, s1, sc = polyline_segments(coarse)
    own = np.isin(sc, lines[absorber])
    s0, s1 = s0[own], s1[own]
    if not np.any(absorbed) or s0.size == 0:
        return coarse, kept, 0
    # every fine vertex of an absorbed polyline -> its nearest segment among the absorbers
    u, u_line = _vertex_index(base, base_of)
    take = absorbed[u_line]
    u, u_line = u[take], u_line[take]
    seg_tree = shapely.STRtree(shapely.linestrings(np.stack([coarse.coords[s0], coarse.coords[s1]], axis=1)))
    nearest = np.asarray(seg_tree.query_nearest(shapely.points(base.coords[u]), all_matches=False)[1], dtype=np.int64)
    d, _ = _nearest_on_segments(base.coords[u], coarse.coords[s0[nearest]], coarse.coords[s1[nearest]])
    obstacle = coarse.label == Label.OBSTACLE
    bad = (base.label[u] == Label.OBSTACLE) & ~(obstacle[s0[nearest]] & obstacle[s1[nearest]])
    bad |= d > tolerance_m
    refused = np.zeros(lines.size, dtype=bool)
    refused[u_line[bad]] = True
    absorbed &= ~refused
    if not np.any(absorbed):
        return coarse, kept, 0
    go = absorbed[u_line]
    sigma = coarse.sigma_m.copy()
    exist = coarse.existence.copy()
    cover = np.hypot(base.sigma_m[u[go]], d[go])
    for end in (s0[nearest[go]], s1[nearest[go]]):
        np.maximum.at(sigma, end, cover)
        np.minimum.at(exist, end, base.existence[u[go]])
    drop_c = np.zeros(coarse.n_contours, dtype=bool)
    drop_c[lines[absorbed]] = True
    keep_v = ~drop_c[coarse.vertex_contour]
    out = Fences(
        coords=coarse.coords[keep_v],
        offsets=np.concatenate([[0], np.cumsum(np.diff(coarse.offsets)[~drop_c])]),
        sigma_m=sigma[keep_v],
        existence=exist[keep_v],
        label=coarse.label[keep_v],
        kind=coarse.kind[~drop_c],
        contour_class=coarse.contour_class[~drop_c],
        contour_id=coarse.contour_id[~drop_c],
        parent_id=coarse.parent_id[~drop_c],
        stamp_ns=coarse.stamp_ns,
        frame_id=coarse.frame_id,
        source=coarse.source,
        viewpoint=coarse.viewpoint,
    )
    new_kept = kept.copy()
    new_kept[np.isin(base.vertex_contour, base_of[absorbed])] = False
    return out, new_kept, int(absorbed.sum())
