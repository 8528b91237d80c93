"""Holes of a free-space polygon merged into one convex hull, within the tolerance (holes only grow).

Small obstacles inside free space are holes of a few vertices each; a hole may only grow, so
vertex removal cannot make a convex one smaller, and every hole costs a contour. FR079's fused
set has 424 of them (two thirds of its bytes once coarsened). :func:`merge_holes` replaces a
pair of holes of one polygon by the convex hull of their vertices when all of this holds:

* the two holes are each other's nearest hole in the polygon, at most ``tolerance_m`` apart,
  and all their vertices carry the same label (labels survive); rounds repeat on the merged
  set, so chains of holes merge pair by pair while each hull passes;
* the hull lies within ``tolerance_m`` of the holes it merges (``hull`` is covered by the
  holes grown by the tolerance): the free space it takes is within the tolerance of what was
  not free, as for any other removal;
* the hull keeps :data:`~fencesctl.coarsening.vertex_removal.CONTACT_M` away from the outer
  ring and from every other hole of the polygon, so the polygon stays valid.

The hull's vertices are vertices of the merged holes. Its ``sigma_m`` is, at every vertex, the
largest ``sqrt(sigma_u**2 + d_u**2)`` over the merged vertices ``u`` (``d_u`` their distance to
the hull's outline), so the interpolated sigma anywhere on it covers every vertex it absorbed;
its existence is the least of the merged vertices. The hull takes the contour id of the first
hole of the cluster; the other holes go.
"""

from __future__ import annotations

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from fencesctl.core.contours import polygon_groups
from fencesctl.core.fences import NO_PARENT, ContourClass, ContourKind, Fences

__all__ = ["merge_holes"]

_CONTACT_M = 1e-7  # the same contact distance as vertex_removal.CONTACT_M (kept here to avoid a cycle)


def _hole_rings(fences: Fences) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Positions of the free-space holes whose parent is an outer free-space polygon, and that parent's position."""
    free = np.flatnonzero((fences.kind == ContourKind.POLYGON) & (fences.contour_class == ContourClass.FREE_SPACE))
    group, is_hole = polygon_groups(fences.contour_id[free], fences.parent_id[free], NO_PARENT)
    ok = is_hole & (group >= 0)
    return free[ok], free[group[ok]]


def merge_holes(fences: Fences, tolerance_m: float, *, max_rounds: int = 16) -> tuple[Fences, int]:
    """Merge nearby holes into convex hulls, a pair of mutually nearest holes per round (see the module docstring).

    Args:
        fences: a set whose free-space polygons are valid (:func:`.repair.repair_free_polygons`).
        tolerance_m: largest gap between merged holes and largest distance of a hull from them.
        max_rounds: rounds of pairwise merging at most.

    Returns:
        ``(set, holes merged away)``; the set is ``fences`` when none merged.
    """
    total = 0
    for _ in range(max_rounds):
        fences, merged = _merge_pairs(fences, tolerance_m)
        if merged == 0:
            break
        total += merged
    return fences, total


def _merge_pairs(fences: Fences, tolerance_m: float) -> tuple[Fences, int]:
    """One round: every pair of mutually nearest holes whose hull passes the rules becomes that hull."""
    holes, parent = _hole_rings(fences)
    if tolerance_m <= 0.0 or holes.size < 2:
        return fences, 0
    vmask = np.isin(fences.vertex_contour, holes)
    ring_of_vertex = np.searchsorted(holes, fences.vertex_contour[vmask])
    hole_geoms = shapely.polygons(shapely.linearrings(fences.coords[vmask], indices=ring_of_vertex))
    tree = shapely.STRtree(hole_geoms)
    # pairs of mutually nearest holes of one polygon, within the tolerance
    a, b = tree.query_nearest(hole_geoms, max_distance=tolerance_m, exclusive=True, all_matches=False)
    same = parent[a] == parent[b]
    a, b = a[same], b[same]
    nearest = np.full(holes.size, -1, dtype=np.int64)
    nearest[a] = b
    mutual = (nearest[b] == a) & (a < b)
    a, b = a[mutual], b[mutual]
    if a.size == 0:
        return fences, 0
    cluster = np.arange(holes.size, dtype=np.int64)
    cluster[b] = a
    size = np.bincount(cluster)
    multi = size[cluster] >= 2
    # one label per cluster
    lab = fences.label[vmask]
    lab_min = np.full(cluster.max() + 1, 255, dtype=np.int64)
    lab_max = np.full(cluster.max() + 1, -1, dtype=np.int64)
    vcl = cluster[ring_of_vertex]
    np.minimum.at(lab_min, vcl, lab)
    np.maximum.at(lab_max, vcl, lab)
    candidates = np.flatnonzero((size >= 2) & (lab_min == lab_max))
    if candidates.size == 0:
        return fences, 0
    members = multi & np.isin(cluster, candidates)
    # hull of each candidate cluster, and the holes grown by the tolerance
    in_cand = np.isin(vcl, candidates)
    cand_index = np.searchsorted(candidates, vcl[in_cand])
    by_cluster = np.argsort(cand_index, kind="stable")  # shapely wants the parts grouped in order
    points = shapely.multipoints(fences.coords[vmask][in_cand][by_cluster], indices=cand_index[by_cluster])
    hulls = shapely.convex_hull(points)
    member_pos = np.flatnonzero(members)
    member_cluster = np.searchsorted(candidates, cluster[member_pos])
    by_cluster = np.argsort(member_cluster, kind="stable")
    grown = shapely.buffer(
        shapely.multipolygons(hole_geoms[member_pos][by_cluster], indices=member_cluster[by_cluster]),
        tolerance_m * (1.0 + 1e-9),
    )
    ok = shapely.covers(grown, hulls) & (shapely.get_type_id(hulls) == 3)
    # clear of the outer ring and of every other hole of the polygon
    outer_pos = np.unique(parent)
    omask = np.isin(fences.vertex_contour, outer_pos)
    shells = shapely.linearrings(fences.coords[omask], indices=np.searchsorted(outer_pos, fences.vertex_contour[omask]))
    cand_parent = parent[member_pos][np.unique(np.searchsorted(candidates, cluster[member_pos]), return_index=True)[1]]
    which, hit = shapely.STRtree(shells).query(hulls, predicate="dwithin", distance=_CONTACT_M)
    ok[which[outer_pos[hit] == cand_parent[which]]] = False
    which, hit = tree.query(hulls, predicate="dwithin", distance=_CONTACT_M)
    foreign = (cluster[hit] != candidates[which]) & (parent[hit] == cand_parent[which])
    ok[which[foreign]] = False
    if not np.any(ok):
        return fences, 0
    chosen = candidates[ok]
    hull_geoms = hulls[ok]

    # the hull rings, their vertices mapped back onto the merged holes' vertices
    ring_xy, ring_index = shapely.get_coordinates(shapely.get_exterior_ring(hull_geoms), return_index=True)
    last = np.r_[ring_index[1:] != ring_index[:-1], True]
    ring_xy, ring_index = ring_xy[~last], ring_index[~last]  # drop each ring's closing point
    hole_vertex = np.flatnonzero(vmask)
    tree_v = cKDTree(fences.coords[hole_vertex])
    _, nearest = tree_v.query(ring_xy)
    src = hole_vertex[np.asarray(nearest, dtype=np.int64)]
    # sigma and existence per cluster over all merged vertices
    merged_v = np.isin(vcl, chosen)
    merged_cluster = np.searchsorted(chosen, vcl[merged_v])
    u = hole_vertex[merged_v]
    d = shapely.distance(shapely.points(fences.coords[u]), shapely.get_exterior_ring(hull_geoms)[merged_cluster])
    cover = np.zeros(chosen.size)
    least = np.ones(chosen.size)
    np.maximum.at(cover, merged_cluster, np.hypot(fences.sigma_m[u], d))
    np.minimum.at(least, merged_cluster, fences.existence[u])

    first_hole = np.full(chosen.size, np.iinfo(np.int64).max, dtype=np.int64)
    in_chosen = np.isin(cluster, chosen)
    np.minimum.at(first_hole, np.searchsorted(chosen, cluster[in_chosen]), holes[in_chosen])
    n_rings = chosen.size
    ring_counts = np.bincount(ring_index, minlength=n_rings)
    gone = np.zeros(fences.n_contours, dtype=bool)
    gone[holes[in_chosen]] = True
    rest = fences.select(~gone)
    # one construction of the whole set: the hulls' parents are in ``rest``
    return Fences(
        coords=np.concatenate([rest.coords, ring_xy]),
        offsets=np.concatenate([rest.offsets, rest.offsets[-1] + np.cumsum(ring_counts)]),
        sigma_m=np.concatenate([rest.sigma_m, np.maximum(fences.sigma_m[src], cover[ring_index])]),
        existence=np.concatenate([rest.existence, np.minimum(fences.existence[src], least[ring_index])]),
        label=np.concatenate([rest.label, fences.label[src]]),
        kind=np.concatenate([rest.kind, np.full(n_rings, ContourKind.POLYGON, dtype=np.int8)]),
        contour_class=np.concatenate([rest.contour_class, np.full(n_rings, ContourClass.FREE_SPACE, dtype=np.int8)]),
        contour_id=np.concatenate([rest.contour_id, fences.contour_id[first_hole]]),
        parent_id=np.concatenate([rest.parent_id, fences.parent_id[first_hole]]),
        stamp_ns=fences.stamp_ns,
        frame_id=fences.frame_id,
        source=fences.source,
        viewpoint=fences.viewpoint,
    ), int(gone.sum()) - n_rings
