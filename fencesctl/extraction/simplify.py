"""Bounded-error simplification of ragged contours (Douglas-Peucker via ``cv2.approxPolyDP``).

This is the paper's bandwidth knob (section I and DESIGN.md "Extraction"): every dropped vertex
lies within ``tolerance`` of the simplified contour and every simplified segment within
``tolerance`` of the original one. The simplification returns *indices* of the kept vertices
so that callers keep the attributes (``sigma_m``, existence, label) of exactly those vertices.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray


def _kept_indices(pts32: NDArray[np.float32], approx: NDArray[Any]) -> NDArray[np.int64]:
    # approxPolyDP returns copies of input points: match them bit-exactly to recover indices.
    keys = np.ascontiguousarray(pts32).view(np.int64).ravel()
    want = np.ascontiguousarray(approx.reshape(-1, 2)).view(np.int64).ravel()
    order = np.argsort(keys, kind="stable")
    pos = np.searchsorted(keys[order], want, side="left")
    return order[pos].astype(np.int64)


def simplify_ragged(
    points: NDArray[np.float64],
    offsets: NDArray[np.int64],
    closed: NDArray[np.bool_],
    tolerance: float,
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Douglas-Peucker simplification of many contours stored as coords + offsets.

    Polygons (``closed``) are rings stored open (first vertex not repeated). An open contour
    whose first and last points coincide is a ring stored closed (an obstacle outline): it is
    simplified as a ring and its first and last kept vertex coincide again. Exactly collinear
    vertices are dropped even for ``tolerance == 0``.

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
    pts32 = np.asarray(points, dtype=np.float32)
    pieces: list[NDArray[np.int64]] = []
    for k in range(offsets.size - 1):
        start, stop = int(offsets[k]), int(offsets[k + 1])
        n = stop - start
        local = pts32[start:stop]
        ring_polyline = (not closed[k]) and n >= 4 and bool(np.all(local[0] == local[-1]))
        if closed[k] or ring_polyline:
            ring = local[:-1] if ring_polyline else local
            if ring.shape[0] <= 3:
                idx = np.arange(ring.shape[0], dtype=np.int64)
            else:
                approx = cv2.approxPolyDP(ring.reshape(-1, 1, 2), float(tolerance), closed=True)
                idx = _kept_indices(ring, approx)
                if idx.size < 3:  # a ring simplified to a spike: keep its traced shape
                    idx = np.arange(ring.shape[0], dtype=np.int64)
            if ring_polyline:
                idx = np.append(idx, idx[0])
        elif n <= 2:
            idx = np.arange(n, dtype=np.int64)
        else:
            approx = cv2.approxPolyDP(local.reshape(-1, 1, 2), float(tolerance), closed=False)
            idx = _kept_indices(local, approx)
            # approxPolyDP keeps both ends of an open curve; make sure of it for the last one
            # when it coincides with an earlier point (bit-exact duplicates map to the first).
            idx[-1] = n - 1
        pieces.append(idx + start)
    counts = np.array([p.size for p in pieces], dtype=np.int64)
    new_offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    index = np.concatenate(pieces) if pieces else np.zeros(0, dtype=np.int64)
    return index.astype(np.int64), new_offsets
