"""Exact size of a Fences set as the ``fencesctl_msgs/msg/Fences`` CDR message the writer stores.

The budget of :func:`fencesctl.coarsening.coarsen_to_budget` is counted in the bytes of one
message on the ``/fences/...`` MCAP channels (``schemas/fencesctl_msgs/msg/Fences.msg``),
serialised as little-endian CDR (XCDR1, the ROS 2 default), before MCAP chunk compression:

* a 4-byte encapsulation header, then the fields in order; every primitive is aligned to its
  own size, counted from the end of the encapsulation header;
* ``header``: ``stamp.sec`` int32 + ``stamp.nanosec`` uint32 (8 B), ``frame_id`` string;
  then ``source`` string, ``viewpoint`` float64 sequence (3 values for a sensor set, none for a
  fused one) and ``set_id`` int64;
* a string is a uint32 length (aligned to 4) followed by its UTF-8 bytes and a NUL;
* a sequence is a uint32 count (aligned to 4) followed by its elements, the first one aligned
  to the element size (float64 / int64: 8);
* per vertex ``x_m, y_m, sigma_m, existence`` float64 and ``label`` uint8; per contour
  ``contour_offsets`` (K + 1 entries) int64, ``kind`` and ``contour_class`` uint8,
  ``contour_id`` and ``parent_id`` int64.

So a set of ``N`` vertices and ``K`` contours costs about ``33 N + 26 K`` bytes plus a few
dozen bytes of header and padding; :func:`cdr_nbytes` is exact (a test checks it against the
serialiser of :class:`fencesctl.io.fences_mcap.FencesMcapWriter` for many shapes).
"""

from __future__ import annotations

from fencesctl.core.fences import Fences

__all__ = ["cdr_nbytes", "cdr_nbytes_for"]

_ENCAPSULATION = 4


def _align(pos: int, size: int) -> int:
    return pos + (-pos) % size


def _string(pos: int, text: str) -> int:
    return _align(pos, 4) + 4 + len(text.encode("utf-8")) + 1


def _sequence(pos: int, count: int, item: int) -> int:
    pos = _align(pos, 4) + 4
    if count:
        pos = _align(pos, item) + count * item
    return pos


def cdr_nbytes_for(
    n_vertices: int, n_contours: int, *, frame_id: str = "", source: str = "", has_viewpoint: bool = False
) -> int:
    """Bytes of a Fences message with ``n_vertices`` vertices and ``n_contours`` contours.

    Args:
        n_vertices: N, the number of vertices.
        n_contours: K, the number of contours.
        frame_id: the header's frame name.
        source: the set's source name.
        has_viewpoint: whether the set carries a sensor viewpoint (3 float64).

    Returns:
        The length of the serialised message in bytes, encapsulation header included.
    """
    pos = 8  # header.stamp: int32 sec + uint32 nanosec
    pos = _string(pos, frame_id)
    pos = _string(pos, source)
    pos = _sequence(pos, 3 if has_viewpoint else 0, 8)  # viewpoint
    pos = _align(pos, 8) + 8  # set_id
    for item in (8, 8, 8, 8, 1):  # x_m, y_m, sigma_m, existence, label
        pos = _sequence(pos, n_vertices, item)
    pos = _sequence(pos, n_contours + 1, 8)  # contour_offsets
    for item in (1, 1, 8, 8):  # kind, contour_class, contour_id, parent_id
        pos = _sequence(pos, n_contours, item)
    return _ENCAPSULATION + pos


def cdr_nbytes(fences: Fences) -> int:
    """Bytes of ``fences`` as one ``fencesctl_msgs/msg/Fences`` CDR message (see the module docstring)."""
    return cdr_nbytes_for(
        fences.n_vertices,
        fences.n_contours,
        frame_id=fences.frame_id,
        source=fences.source,
        has_viewpoint=fences.viewpoint is not None,
    )
