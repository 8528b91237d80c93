"""Outlines of extended obstacles: the boundary of wide occupied components as closed polylines.

Fig. 10 reduces every obstacle band to its medial axis, which is right for a line-like object
(a wall: a band a few cells wide around it). An extended object (a table seen from every side,
a cluster of chairs, a car) fills a wide occupied component; its medial axis lies up to half
the component's width from the edges that were actually observed. The paper represents such
regions by polylines of their known parts; here a component whose band is wider than twice
``outline_halfwidth_m`` somewhere (distance transform ``> halfwidth + half a cell``) also
gets its outer boundary: the centres of its boundary cells in order (``cv2.findContours``),
simplified with the extraction's tolerance, stored closed (first vertex repeated at the end)
like every closed obstacle outline; an outline shorter than the tolerance is left out (its
medial axis stands for it within the tolerance). ``sigma_m`` is half a cell (a boundary cell's centre is
within half a cell of the edge it stands for), existence ``(P - 0.5) / 0.5`` of the cell.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from fencesctl.core.contours import contour_lengths
from fencesctl.core.fences import Fences
from fencesctl.core.grid import GridSpec
from fencesctl.extraction.obstacles import fused_polylines
from fencesctl.extraction.params import ExtractionParams
from fencesctl.extraction.simplify import simplify_ragged


def wide_components(band: NDArray[np.bool_], halfwidth_cells: float) -> NDArray[np.bool_]:
    """Mask of the 8-connected components of ``band`` wider than ``2 * halfwidth_cells`` somewhere."""
    band8 = band.astype(np.uint8)
    dist = cv2.distanceTransform(band8, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    n, labels_mat = cv2.connectedComponents(band8, connectivity=8)
    labels = np.asarray(labels_mat, dtype=np.intp)
    widest = np.zeros(n, dtype=np.float64)
    np.maximum.at(widest, labels.ravel(), dist.ravel())
    wide = widest > halfwidth_cells + 0.5
    wide[0] = False  # the background
    return np.asarray(wide[labels], dtype=np.bool_)


def extract_outlines(
    prob: NDArray[np.float64],
    spec: GridSpec,
    params: ExtractionParams,
    *,
    first_id: int = 0,
    stamp_ns: int = 0,
) -> Fences:
    """Closed obstacle polylines around the wide components of ``P > p_occupied`` (see the module doc).

    Args:
        prob: ``(rows, cols)`` occupancy probabilities on ``spec``; unknown cells 0.5.
        spec: the grid's geometry.
        params: ``p_occupied``, ``outline_halfwidth_m`` (``None``: no outlines) and the tolerance.
        first_id: ``contour_id`` of the first outline.
        stamp_ns: stamp of the returned set.
    """
    empty = Fences.empty(stamp_ns=stamp_ns, frame_id=spec.frame_id, source="fused")
    if params.outline_halfwidth_m is None:
        return empty
    res = spec.resolution_m
    mask = wide_components(prob > params.p_occupied, params.outline_halfwidth_m / res)
    if not mask.any():
        return empty
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    rings = [c.reshape(-1, 2).astype(np.float64) for c in contours if len(c) >= 3]
    if not rings:
        return empty
    # stored closed: the first point repeated at the end
    closed = [np.vstack([r, r[:1]]) for r in rings]
    counts = np.array([c.shape[0] for c in closed], dtype=np.int64)
    points = np.concatenate(closed)  # (col, row) cell centres
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    index, offsets = simplify_ragged(points, offsets, np.zeros(counts.size, dtype=bool), params.tolerance_m(res) / res)
    # an outline shorter than the tolerance says nothing its medial axis does not (and every
    # fused polyline is at least that long)
    length = contour_lengths(points[index], offsets, np.zeros(offsets.size - 1, dtype=bool)) * res
    keep = length >= max(params.tolerance_m(res), 0.5 * res)
    if not keep.any():
        return empty
    counts = np.diff(offsets)[keep]
    index = index[np.repeat(keep, np.diff(offsets))]
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    cells = points[index]
    col, row = cells[:, 0].astype(np.intp), cells[:, 1].astype(np.intp)
    existence = np.clip((prob[row, col] - 0.5) / 0.5, 0.0, 1.0)
    sigma_m = np.full(cells.shape[0], 0.5 * res)
    return fused_polylines(spec.from_cell_coords(cells), offsets, sigma_m, existence, spec, first_id, stamp_ns)
