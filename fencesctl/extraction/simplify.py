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


def _enforce_bound(line: NDArray[np.float64], idx: NDArray[np.int64], tolerance: float) -> NDArray[np.int64]:
    """Add back vertices until every vertex lies within ``tolerance`` of its simplified *segment*.

    ``cv2.approxPolyDP`` measures the distance to the infinite line through a span's ends, so
    a vertex that doubles back beyond an end can stay several tolerances from the kept
    segment (seen: 1.34x on a random ring). Each round inserts the worst vertex of every
    violating span, vectorised over spans; it ends after a few rounds at most.
    """
    n = line.shape[0]
    # float64 round-off only: a vertex OpenCV's float32 arithmetic dropped at the limit may come
    # back, which keeps the bound and at worst a vertex more
    slack = 1e-9 * max(1.0, float(np.abs(line).max(initial=0.0)))
    while idx.size >= 2:
        span = np.clip(np.searchsorted(idx, np.arange(n), side="right") - 1, 0, idx.size - 2)
        a, b = line[idx[span]], line[idx[span + 1]]
        ab = b - a
        length2 = np.einsum("ij,ij->i", ab, ab)
        t = np.clip(np.einsum("ij,ij->i", line - a, ab) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
        dist = np.hypot(*(line - (a + t[:, None] * ab)).T)
        bad = dist > tolerance + slack
        if not bad.any():
            break
        order = np.lexsort((-dist, span))  # per span, the farthest vertex first
        first = order[np.concatenate([[True], span[order][1:] != span[order][:-1]])]
        idx = np.union1d(idx, first[bad[first]]).astype(np.int64)
    return idx


def _open_indices(line: NDArray[np.float32], tolerance: float) -> NDArray[np.int64]:
    approx = cv2.approxPolyDP(line.reshape(-1, 1, 2), tolerance, closed=False)
    idx = _kept_indices(line, approx)
    idx[0], idx[-1] = 0, line.shape[0] - 1  # both ends are kept; duplicates map to the first copy
    return _enforce_bound(line.astype(np.float64), np.unique(idx), tolerance)


def _simplify_ring(ring: NDArray[np.float32], tolerance: float) -> NDArray[np.int64]:
    """Kept vertex indices of an open-stored ring, in ring order, every vertex within ``tolerance``.

    The ring is cut at its first vertex and at the vertex farthest from it, and each half is
    simplified as an open curve with the bound enforced (:func:`_enforce_bound`).
    """
    n = ring.shape[0]
    far = int(np.argmax(np.sum((ring.astype(np.float64) - ring[0].astype(np.float64)) ** 2, axis=1)))
    if far == 0:
        return np.zeros(1, dtype=np.int64)
    first = _open_indices(ring[: far + 1], tolerance)
    second_line = np.concatenate([ring[far:], ring[:1]])
    second = _open_indices(second_line, tolerance) + far
    idx = np.concatenate([first[:-1], second[:-1]]).astype(np.int64) % n
    # the two cut vertices were kept only because the ring was cut there: drop each one whose
    # neighbours' segment still holds every vertex in between within the tolerance
    ring64 = ring.astype(np.float64)
    for cut in (0, far):
        if idx.size <= 3:
            break
        at = int(np.flatnonzero(idx == cut)[0])
        prev, nxt = int(idx[at - 1]), int(idx[(at + 1) % idx.size])
        between = np.arange(prev + 1, prev + 1 + (nxt - prev - 1) % n) % n
        if _max_distance(ring64[between], ring64[prev], ring64[nxt]) <= tolerance:
            idx = np.delete(idx, at)
    return np.asarray(idx, dtype=np.int64)


def _max_distance(points: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    """Largest distance of ``points`` from the segment ``a``-``b``."""
    if points.shape[0] == 0:
        return 0.0
    ab = b - a
    length2 = float(ab @ ab)
    t = np.clip((points - a) @ ab / (length2 if length2 > 0 else 1.0), 0.0, 1.0)
    return float(np.hypot(*(points - (a + t[:, None] * ab)).T).max())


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
                idx = _simplify_ring(ring, float(tolerance))
                if idx.size < 3:  # a ring simplified to a spike: keep its traced shape
                    idx = np.arange(ring.shape[0], dtype=np.int64)
            if ring_polyline:
                idx = np.append(idx, idx[0])
        elif n <= 2:
            idx = np.arange(n, dtype=np.int64)
        else:
            idx = _open_indices(local, float(tolerance))
        pieces.append(idx + start)
    counts = np.array([p.size for p in pieces], dtype=np.int64)
    new_offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    index = np.concatenate(pieces) if pieces else np.zeros(0, dtype=np.int64)
    return index.astype(np.int64), new_offsets
