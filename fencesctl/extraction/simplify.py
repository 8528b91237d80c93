"""Bounded-error simplification of extracted contours, as kept-vertex indices.

This is the paper's bandwidth knob (section I and DESIGN.md "Extraction"): every dropped vertex
lies within ``tolerance`` of the simplified contour. The Douglas-Peucker itself is the shared
kernel :func:`fencesctl.core.contours.simplify_keep_mask`; this module adds what extraction
needs on top of it: outlines stored *closed* (first point repeated at the end) are simplified
as rings, and the result is returned as *indices* of the kept vertices so that callers keep the
attributes (``sigma_m``, existence, label) of exactly those vertices.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from fencesctl.core.contours import simplify_keep_mask


def simplify_ragged(
    points: NDArray[np.float64],
    offsets: NDArray[np.int64],
    closed: NDArray[np.bool_],
    tolerance: float,
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Douglas-Peucker simplification of many contours stored as coords + offsets.

    Polygons (``closed``) are rings stored open (first vertex not repeated). An open contour
    of at least 4 points whose first and last points coincide is a ring stored closed (an
    obstacle outline): it is simplified as a ring and closed again on its first kept vertex.
    Exactly collinear vertices are dropped even for ``tolerance == 0``.

    Args:
        points: ``(N, 2)`` vertex positions in any isotropic unit (cells, metres).
        offsets: ``(K + 1,)`` contour ``k`` owns ``points[offsets[k]:offsets[k + 1]]``.
        closed: ``(K,)`` whether contour ``k`` is a polygon ring.
        tolerance: maximum deviation, same unit as ``points``, ``>= 0``.

    Returns:
        ``(index (M,), new_offsets (K + 1,))``: kept vertices ``points[index]`` (global
        indices) of every contour in order, and the offsets of the simplified contours.
        A contour keeps at least 3 (polygon) or 2 (polyline) vertices when it had them.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    offsets = np.asarray(offsets, dtype=np.int64)
    closed = np.asarray(closed, dtype=bool)
    starts, ends = offsets[:-1], offsets[1:]
    size = ends - starts
    long_open = ~closed & (size >= 4)
    stored_closed = np.zeros(size.size, dtype=bool)
    if np.any(long_open):
        stored_closed[long_open] = np.all(pts[starts[long_open]] == pts[ends[long_open] - 1], axis=1)
    # a ring stored closed loses its repeated last point and is simplified as a ring
    body = np.ones(pts.shape[0], dtype=bool)
    body[ends[stored_closed] - 1] = False
    body_offsets = np.concatenate([[0], np.cumsum(size - stored_closed)]).astype(np.int64)
    keep = np.zeros(pts.shape[0], dtype=bool)
    keep[body] = simplify_keep_mask(pts[body], body_offsets, closed | stored_closed, float(tolerance))
    index = np.flatnonzero(keep).astype(np.int64)
    counts = np.bincount(np.repeat(np.arange(size.size), size)[index], minlength=size.size)
    new_offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    if np.any(stored_closed):
        # close each such ring again: repeat its first kept vertex after its last one
        rings = np.flatnonzero(stored_closed)
        index = np.insert(index, new_offsets[rings + 1], index[new_offsets[rings]])
        new_offsets = np.concatenate([[0], np.cumsum(counts + stored_closed)]).astype(np.int64)
    return index, new_offsets
