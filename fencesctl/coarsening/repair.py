"""Free-space polygons made valid before coarsening, the way the metrics read them.

Douglas-Peucker in the extraction may leave a free-space ring that touches itself or a hole
that touches its shell in two places (shapely: "Ring Self-intersection", "Interior is
disconnected"). The containment argument of :mod:`.vertex_removal` needs simple rings, and the
metrics already read such a polygon as ``shapely.make_valid(method="structure")`` of its rings
(:func:`fencesctl.metrics.geometry.free_space_polygons`). :func:`repair_free_polygons` replaces
each invalid free-space polygon with exactly that geometry, so the free space that coarsening
may only shrink is the free space the metrics measure.

The repaired rings reuse the original vertices; a vertex that ``make_valid`` adds (where rings
cross) takes the attributes (``sigma_m``, existence, label) of the nearest original vertex of
the same polygon. Repaired contours get new ids after the largest id of the set; holes name
their new outer ring.
"""

from __future__ import annotations

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from fencesctl.core.fences import NO_PARENT, ContourClass, ContourKind, Fences

__all__ = ["free_polygons", "repair_free_polygons"]

_POLYGON_TYPE = 3


def free_polygons(fences: Fences) -> tuple[NDArray[np.int64], NDArray[np.object_]]:
    """Each outer free-space polygon with its holes, as built from the rings without repair.

    Returns:
        ``(outer contour positions (P,), shapely polygons (P,))``; holes whose parent is not
        an outer free-space polygon are left out.
    """
    k = fences.n_contours
    free = (fences.kind == ContourKind.POLYGON) & (fences.contour_class == ContourClass.FREE_SPACE)
    is_hole = fences.parent_id != NO_PARENT
    outer = free & ~is_hole
    group = np.full(k, -1, dtype=np.int64)
    group[outer] = np.flatnonzero(outer)
    holes = np.flatnonzero(free & is_hole)
    if holes.size and np.any(outer):
        outer_pos = np.flatnonzero(outer)
        outer_ids = fences.contour_id[outer_pos]
        order = np.argsort(outer_ids)
        at = np.clip(np.searchsorted(outer_ids, fences.parent_id[holes], sorter=order), 0, outer_ids.size - 1)
        found = outer_ids[order[at]] == fences.parent_id[holes]
        group[holes[found]] = outer_pos[order[at[found]]]
    members = np.flatnonzero(group >= 0)
    if members.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=object)
    counts = np.diff(fences.offsets)
    vmask = np.repeat(group >= 0, counts)
    ring_of_vertex = np.repeat(np.arange(k), counts)[vmask]
    rings = shapely.linearrings(fences.coords[vmask], indices=np.searchsorted(members, ring_of_vertex))
    order = np.lexsort((is_hole[members], group[members]))
    outers, polygon_index = np.unique(group[members][order], return_inverse=True)
    return outers.astype(np.int64), np.asarray(shapely.polygons(rings[order], indices=polygon_index), dtype=object)


def repair_free_polygons(fences: Fences) -> tuple[Fences, int]:
    """``fences`` with every invalid free-space polygon replaced by its ``make_valid`` rings.

    Returns:
        ``(set, number of polygons repaired)``; the set is ``fences`` itself when none was invalid.
    """
    outer_pos, polygons = free_polygons(fences)
    if outer_pos.size == 0:
        return fences, 0
    bad = ~shapely.is_valid(polygons)
    if not np.any(bad):
        return fences, 0
    bad_outer = outer_pos[bad]
    fixed = shapely.make_valid(polygons[bad], method="structure", keep_collapsed=False)
    parts, _ = shapely.get_parts(fixed, return_index=True)
    parts = parts[(shapely.get_type_id(parts) == _POLYGON_TYPE) & ~shapely.is_empty(parts)]

    # the contours replaced: the bad outer rings and their holes
    ids = fences.contour_id
    replaced = np.isin(ids, ids[bad_outer]) | np.isin(fences.parent_id, ids[bad_outer])
    source_vertices = np.flatnonzero(replaced[fences.vertex_contour])
    tree = cKDTree(fences.coords[source_vertices])

    next_id = int(ids.max()) + 1
    ring_coords: list[NDArray[np.float64]] = []
    ring_parent: list[int] = []
    ring_id: list[int] = []
    for part in parts:  # one loop step per repaired polygon part (a handful), not per vertex
        shell_id = next_id
        rings = [shapely.get_exterior_ring(part)]
        rings += [shapely.get_interior_ring(part, i) for i in range(shapely.get_num_interior_rings(part))]
        for i, ring in enumerate(rings):
            xy = shapely.get_coordinates(ring)[:-1]
            if xy.shape[0] < 3:
                continue
            ring_coords.append(xy)
            ring_id.append(next_id)
            ring_parent.append(NO_PARENT if i == 0 else shell_id)
            next_id += 1
    kept = fences.select(~replaced)
    if not ring_coords:
        return kept, int(bad.sum())
    coords = np.concatenate(ring_coords)
    _, nearest = tree.query(coords)
    src = source_vertices[np.asarray(nearest, dtype=np.int64)]
    counts = np.array([len(c) for c in ring_coords], dtype=np.int64)
    n_rings = counts.size
    new = Fences(
        coords=coords,
        offsets=np.concatenate([[0], np.cumsum(counts)]),
        sigma_m=fences.sigma_m[src],
        existence=fences.existence[src],
        label=fences.label[src],
        kind=np.full(n_rings, ContourKind.POLYGON, dtype=np.int8),
        contour_class=np.full(n_rings, ContourClass.FREE_SPACE, dtype=np.int8),
        contour_id=np.array(ring_id, dtype=np.int64),
        parent_id=np.array(ring_parent, dtype=np.int64),
        stamp_ns=fences.stamp_ns,
        frame_id=fences.frame_id,
        source=fences.source,
        viewpoint=fences.viewpoint,
    )
    return Fences.concat([kept, new]), int(bad.sum())
