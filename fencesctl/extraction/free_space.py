"""Free-space polygons from a probability grid (paper Fig. 10, lines 2-3).

THRESHOLD: a cell is free when ``P(occ) < p_free``. CONTOUREXTRACTION: ``cv2.findContours``
with the ``RETR_CCOMP`` two-level hierarchy gives outer polygons and their holes.

Boundary convention: the polygons run along the **cell edges** between free and non-free
cells (the "crack" boundary), so a traced polygon covers exactly the free cells: a point is
inside it iff it lies in a free cell. This is obtained by tracing on a doubled lattice ``U`` of
shape ``(2 rows + 1, 2 cols + 1)`` whose odd/odd entries are the cells, even entries their edges
and corners; ``U`` lattice point ``(t, s)`` is the continuous cell coordinate
``(col, row) = (s / 2 - 0.5, t / 2 - 0.5)`` of :meth:`GridSpec.to_cell_coords`. An edge or
corner belongs to the free set when a cell touching it is free; concave corners, which the
8-connected tracer cuts diagonally, are put back so that vertices lie on cell edges/corners.

Validity (OGC, as ``shapely.is_valid`` checks it) by construction: where two free cells touch
only at a corner (a 2 x 2 checkerboard of free and non-free cells) a crack ring would pass that
corner twice, a ring self-intersection or a hole touching its shell (a disconnected interior).
Before tracing, the less certain of the two diagonal free cells of every checkerboard is made
non-free (:func:`remove_pinches`, repeated until none is left): free space only shrinks, the
safe direction, by at most the cells of the pinches. The traced rings are then simple and
holes lie strictly inside their shell. Douglas-Peucker simplifies each ring on its own and may
make rings cross; every polygon (shell with its holes) is checked after simplification, and
one that is not valid keeps its traced rings, which are.

Attributes of each vertex (paper section V): ``sigma_m = 0``; ``existence`` = the smallest
``(0.5 - P) / 0.5`` (clipped to ``[0, 1]``) over the free cells touching the vertex;
``label = obstacle`` when an occupied cell (``P > p_occupied``) lies within
``obstacle_contact_cells`` cells of a cell touching the vertex, ``field_of_view`` otherwise.
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np
import shapely
from numpy.typing import NDArray

from fencesctl.core.contours import ring_areas
from fencesctl.core.fences import NO_PARENT, ContourClass, ContourKind, Fences, Label
from fencesctl.core.grid import GridSpec
from fencesctl.extraction.params import ExtractionParams
from fencesctl.extraction.simplify import simplify_ragged


def _insert_corners(pts: NDArray[np.int64], offsets: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Insert the lattice corner into every diagonal step of the traced rings (all at once)."""
    n = pts.shape[0]
    counts = np.diff(offsets)
    contour = np.repeat(np.arange(counts.size), counts)
    nxt = np.arange(1, n + 1)
    last = offsets[1:] - 1
    nxt[last] = offsets[:-1]
    step = pts[nxt] - pts
    diag = (np.abs(step[:, 0]) == 1) & (np.abs(step[:, 1]) == 1)
    # of the two lattice points completing the step, the corner is the one with both
    # coordinates even (edge midpoints have one odd coordinate)
    cand_a = np.column_stack([pts[nxt, 0], pts[:, 1]])
    cand_b = np.column_stack([pts[:, 0], pts[nxt, 1]])
    a_even = (cand_a[:, 0] % 2 == 0) & (cand_a[:, 1] % 2 == 0)
    corner = np.where(a_even[:, None], cand_a, cand_b)
    extra = diag.astype(np.int64)
    out_pos = np.arange(n) + np.concatenate([[0], np.cumsum(extra)[:-1]])
    out = np.empty((n + int(extra.sum()), 2), dtype=np.int64)
    out[out_pos] = pts
    out[out_pos[diag] + 1] = corner[diag]
    new_counts = np.bincount(contour, weights=1 + extra, minlength=counts.size).astype(np.int64)
    return out, np.concatenate([[0], np.cumsum(new_counts)]).astype(np.int64)


def trace_free_rings(
    free: NDArray[np.bool_],
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """Crack boundaries of the free cells on the doubled lattice.

    Args:
        free: ``(rows, cols)`` bool mask of free cells, indexed ``[row, col]``.

    Returns:
        ``(lattice (N, 2) int64 (s, t), offsets (K + 1,), parent (K,))``: ring vertices on
        the doubled lattice (``s`` along columns, ``t`` along rows, see the module docstring),
        and for each ring the position of its outer ring (``-1`` for outer rings).
    """
    rows, cols = free.shape
    lattice = np.zeros((2 * rows + 3, 2 * cols + 3), dtype=np.uint8)  # 1-lattice-point zero pad
    lattice[2:-1:2, 2:-1:2] = free.astype(np.uint8)
    lattice = cv2.dilate(lattice, np.ones((3, 3), np.uint8))
    contours, hierarchy = cv2.findContours(lattice, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    if len(contours) == 0:
        empty = np.zeros(0, dtype=np.int64)
        return np.zeros((0, 2), dtype=np.int64), np.zeros(1, dtype=np.int64), empty
    counts = np.array([c.shape[0] for c in contours], dtype=np.int64)
    pts = np.concatenate([c.reshape(-1, 2) for c in contours]).astype(np.int64) - 1
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    pts, offsets = _insert_corners(pts, offsets)
    parent = hierarchy.reshape(-1, 4)[:, 3].astype(np.int64)
    return pts, offsets, parent


def remove_pinches(free: NDArray[np.bool_], prob: NDArray[np.float64]) -> NDArray[np.bool_]:
    """``free`` without corner-only contacts: no 2 x 2 window is a checkerboard afterwards.

    In each checkerboard the diagonal free cell with the larger ``prob`` (the less certain
    free one; the lower-right / lower-left one on a tie) becomes non-free; this repeats until
    no checkerboard is left (each round only removes free cells, so it ends).

    Args:
        free: ``(rows, cols)`` free mask.
        prob: ``(rows, cols)`` occupancy probability, deciding which cell goes.

    Returns:
        A new mask, a subset of ``free``.
    """
    free = free.copy()
    while True:
        a, b = free[:-1, :-1], free[:-1, 1:]
        c, d = free[1:, :-1], free[1:, 1:]
        main = a & d & ~b & ~c  # free cells on the main diagonal only
        anti = b & c & ~a & ~d
        if not (main.any() or anti.any()):
            return free
        drop = np.zeros_like(free)
        drop_a = main & (prob[:-1, :-1] > prob[1:, 1:])
        drop[:-1, :-1] |= drop_a
        drop[1:, 1:] |= main & ~drop_a
        drop_b = anti & (prob[:-1, 1:] > prob[1:, :-1])
        drop[:-1, 1:] |= drop_b
        drop[1:, :-1] |= anti & ~drop_b
        free &= ~drop


def _polygons(
    coords: NDArray[np.float64], offsets: NDArray[np.int64], parent: NDArray[np.int64]
) -> NDArray[np.object_]:
    """Shapely polygon of every outer ring with its holes (``None`` at the holes' positions)."""
    counts = np.diff(offsets)
    rings = shapely.linearrings(coords, indices=np.repeat(np.arange(counts.size), counts))
    target = np.where(parent < 0, np.arange(parent.size), parent)
    order = np.lexsort((np.arange(parent.size), parent >= 0, target))  # shell first, then its holes
    out = np.full(parent.size, None, dtype=object)
    outer = np.flatnonzero(parent < 0)
    out[outer] = shapely.polygons(rings[order], indices=np.searchsorted(outer, target[order]))
    return out


def _simplify_valid(
    lattice_pts: NDArray[np.int64],
    offsets: NDArray[np.int64],
    parent: NDArray[np.int64],
    tol_lattice: float,
    to_coords: Callable[[NDArray[np.int64]], NDArray[np.float64]],
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Simplified rings (kept indices + offsets) whose polygons are valid; invalid ones stay as traced.

    Validity is checked on the output coordinates (``to_coords`` of the lattice points), not on
    the lattice: a vertex that the simplification leaves exactly on another edge of the lattice
    ring can cross it after the round-off of the map to metres.
    """
    index, new_offsets = simplify_ragged(
        lattice_pts.astype(np.float64), offsets, np.ones(parent.size, dtype=bool), tol_lattice
    )
    polygons = _polygons(to_coords(lattice_pts[index]), new_offsets, parent)
    outer = parent < 0
    bad_outer = np.zeros(parent.size, dtype=bool)
    bad_outer[outer] = ~shapely.is_valid(polygons[outer])
    bad = bad_outer | (~outer & bad_outer[np.maximum(parent, 0)])
    if not bad.any():
        return index, new_offsets
    traced_counts, simple_counts = np.diff(offsets), np.diff(new_offsets)
    from_traced = np.flatnonzero(np.repeat(bad, traced_counts))
    from_simple = index[np.repeat(~bad, simple_counts)]
    ring = np.concatenate(
        [np.repeat(np.flatnonzero(bad), traced_counts[bad]), np.repeat(np.flatnonzero(~bad), simple_counts[~bad])]
    )
    merged = np.concatenate([from_traced, from_simple])[np.argsort(ring, kind="stable")]
    counts = np.where(bad, traced_counts, simple_counts)
    return merged.astype(np.int64), np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)


def _vertex_attributes(
    lattice_pts: NDArray[np.int64],
    prob: NDArray[np.float64],
    free: NDArray[np.bool_],
    near_obstacle: NDArray[np.bool_],
) -> tuple[NDArray[np.float64], NDArray[np.int8]]:
    """Existence and label of lattice vertices from the (up to 4) cells touching each."""
    rows, cols = prob.shape
    s, t = lattice_pts[:, 0], lattice_pts[:, 1]
    existence = np.full(s.size, np.inf)
    near = np.zeros(s.size, dtype=bool)
    for r in ((t - 1) // 2, t // 2):
        for c in ((s - 1) // 2, s // 2):
            inside = (r >= 0) & (r < rows) & (c >= 0) & (c < cols)
            rr, cc = np.clip(r, 0, rows - 1), np.clip(c, 0, cols - 1)
            cell_free = inside & free[rr, cc]
            value = np.clip((0.5 - prob[rr, cc]) / 0.5, 0.0, 1.0)
            existence = np.where(cell_free, np.minimum(existence, value), existence)
            near |= inside & near_obstacle[rr, cc]
    existence = np.where(np.isfinite(existence), existence, 0.0)
    label = np.where(near, Label.OBSTACLE, Label.FIELD_OF_VIEW).astype(np.int8)
    return existence, label


def extract_free_space(
    prob: NDArray[np.float64],
    spec: GridSpec,
    params: ExtractionParams,
    *,
    first_id: int = 0,
    stamp_ns: int = 0,
) -> Fences:
    """Free-space polygons (with holes) of a probability grid, paper Fig. 10 lines 2-3.

    Args:
        prob: ``(rows, cols)`` occupancy probabilities on ``spec`` (row along +y); unknown
            cells must already be 0.5.
        spec: the grid's geometry; output coordinates are metres in ``spec.frame_id``.
        params: thresholds, simplification tolerance and minimum area.
        first_id: ``contour_id`` of the first polygon; the others follow consecutively.
        stamp_ns: stamp of the returned set.

    Returns:
        A ``fused`` Fences set of free-space polygons; holes have ``parent_id`` set to the id of
        their outer polygon. Every polygon with its holes is valid (module docstring).
        Vertices lie on cell edges before simplification and within the tolerance of them
        after it.
    """
    free = remove_pinches(prob < params.p_free, prob)
    occupied = prob > params.p_occupied
    k = params.obstacle_contact_cells
    near = cv2.dilate(occupied.astype(np.uint8), np.ones((2 * k + 1, 2 * k + 1), np.uint8)).astype(bool)
    lattice_pts, offsets, parent = trace_free_rings(free)
    if parent.size == 0:
        return Fences.empty(stamp_ns=stamp_ns, frame_id=spec.frame_id, source="fused")
    tol_lattice = 2.0 * params.tolerance_m(spec.resolution_m) / spec.resolution_m

    def to_coords(lattice: NDArray[np.int64]) -> NDArray[np.float64]:
        return np.asarray(spec.from_cell_coords(lattice * 0.5 - 0.5), dtype=np.float64)

    index, offsets = _simplify_valid(lattice_pts, offsets, parent, tol_lattice, to_coords)
    lattice_pts = lattice_pts[index]
    existence, label = _vertex_attributes(lattice_pts, prob, free, near)
    coords = to_coords(lattice_pts)

    areas = np.abs(ring_areas(coords, offsets))
    outer = parent < 0
    net = np.where(outer, areas, 0.0)
    np.subtract.at(net, parent[~outer], areas[~outer])
    keep_outer = outer & (net >= params.min_free_area_m2)
    keep = keep_outer | (~outer & keep_outer[np.maximum(parent, 0)])

    ids = np.full(parent.size, -1, dtype=np.int64)
    ids[keep] = first_id + np.arange(int(keep.sum()))
    parent_id = np.where(outer, NO_PARENT, ids[np.maximum(parent, 0)])
    counts = np.diff(offsets)
    vmask = np.repeat(keep, counts)
    return Fences(
        coords=coords[vmask],
        offsets=np.concatenate([[0], np.cumsum(counts[keep])]),
        sigma_m=np.zeros(int(vmask.sum())),
        existence=existence[vmask],
        label=label[vmask],
        kind=np.full(int(keep.sum()), ContourKind.POLYGON, dtype=np.int8),
        contour_class=np.full(int(keep.sum()), ContourClass.FREE_SPACE, dtype=np.int8),
        contour_id=ids[keep],
        parent_id=parent_id[keep],
        stamp_ns=stamp_ns,
        frame_id=spec.frame_id,
        source="fused",
    )
