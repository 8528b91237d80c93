"""The one interpolation of vertex values along contours.

The paper stores uncertainties at vertices only and recovers values between them by
interpolation (section IV-A, "CREATE FENCES REPRESENTATION"). Every consumer (fusion,
metrics, pictures) calls these functions so that they all agree on the values between
vertices. Interpolation is linear in the arc length of each segment.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fencesctl.core.contours import segments as contour_segments
from fencesctl.core.fences import ContourKind

if TYPE_CHECKING:
    from fencesctl.core.fences import Fences


def interpolate(start: ArrayLike, end: ArrayLike, t: ArrayLike) -> NDArray[np.float64]:
    """Value at fraction ``t`` in ``[0, 1]`` between ``start`` (t=0) and ``end`` (t=1)."""
    a = np.asarray(start, dtype=np.float64)
    b = np.asarray(end, dtype=np.float64)
    tt = np.clip(np.asarray(t, dtype=np.float64), 0.0, 1.0)
    return np.asarray(a + (b - a) * tt, dtype=np.float64)


def segments(fences: Fences) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """All segments of all contours of ``fences`` as vertex index pairs (:func:`fencesctl.core.contours.segments`).

    Polygons include their closing segment (last vertex -> first vertex).

    Returns:
        ``(start, end, contour)``: ``(S,)`` vertex indices of each segment's ends and the
        contour position (0..K-1) it belongs to.
    """
    return contour_segments(fences.offsets, fences.kind == ContourKind.POLYGON)


def resample(
    fences: Fences, step_m: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """Points along every segment at most ``step_m`` apart, with interpolated attributes.

    Each segment contributes its start vertex and evenly spaced interior points; polyline ends
    are included. Used by fusion and metrics to read values between vertices.

    Returns:
        ``(points (P, 2), sigma_m (P,), existence (P,), contour (P,))``.
    """
    if step_m <= 0:
        msg = f"resample: step_m must be > 0, got {step_m}"
        raise ValueError(msg)
    i0, i1, contour = segments(fences)
    p0 = fences.coords[i0]
    p1 = fences.coords[i1]
    length = np.hypot(*(p1 - p0).T)
    pieces = np.maximum(1, np.ceil(length / step_m)).astype(np.int64)
    seg = np.repeat(np.arange(i0.size), pieces)
    first = np.repeat(np.cumsum(pieces) - pieces, pieces)
    t = (np.arange(seg.size) - first) / pieces[seg]
    pts = p0[seg] + (p1[seg] - p0[seg]) * t[:, None]
    sig = interpolate(fences.sigma_m[i0][seg], fences.sigma_m[i1][seg], t)
    ex = interpolate(fences.existence[i0][seg], fences.existence[i1][seg], t)
    con = contour[seg]
    # polyline end vertices are not the start of any segment: add them
    is_line = fences.kind == ContourKind.POLYLINE
    ends = fences.offsets[1:][is_line] - 1
    pts = np.concatenate([pts, fences.coords[ends]])
    sig = np.concatenate([sig, fences.sigma_m[ends]])
    ex = np.concatenate([ex, fences.existence[ends]])
    con = np.concatenate([con, np.flatnonzero(is_line)])
    return pts, sig, ex, con
