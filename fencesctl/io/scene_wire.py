"""The per-vertex fields of a ``foxglove.SceneUpdate`` from a set's columns, without an object per vertex.

The foxglove SDK builds a ``LinePrimitive`` from one ``Point3`` and one ``Color`` object per
vertex (about 1 us each); a FR079 scene update has 750 vertices, so building them cost more
than everything else the writer does for the set. Protobuf's wire format lets a message be
written as the concatenation of its fields, in field-number order as the SDK writes them, so:

* the SDK encodes everything that is not per vertex: the entity (timestamp, frame, id,
  lifetime, metadata), each line's leading fields (type, pose, thickness, scale_invariant)
  and its colour, and, once per process, every vertex colour there can be
  (:func:`fencesctl.io.foxglove.scene_update` builds the table);
* this module writes the ``points`` fields from numpy (:func:`point_fields`: each ``Point3``
  is its tag, a one-byte length and its non-zero doubles; proto3 leaves a field at its default
  out, and so does the SDK, ``-0.0`` included; z is always 0), gathers the ``colors`` fields
  from that table (:func:`table_fields`), and frames each line and the entity (tag + varint
  length, :func:`line_fields`).

The result is byte-identical to the SDK's own encoding of the same message
(:func:`fencesctl.io.foxglove.scene_update_sdk`; tested on hand-built, sample-log and
Hypothesis sets, and the tags below against the SDK's published schema).
"""

from __future__ import annotations

import functools
import os
import sys
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["TAGS", "Fields", "double_fields", "kernel_available", "line_fields", "lines_compiled", "varint"]

TAGS = {
    "SceneUpdate.entities": 0x12,  # field 2, length-delimited
    "SceneEntity.lines": 0x5A,  # field 11, length-delimited
    "LinePrimitive.thickness": 0x19,  # field 3, 64-bit
    "LinePrimitive.points": 0x2A,  # field 5, length-delimited
    "LinePrimitive.color": 0x32,  # field 6, length-delimited
    "LinePrimitive.colors": 0x3A,  # field 7, length-delimited
    "Point3.x": 0x09,  # field 1, 64-bit
    "Point3.y": 0x11,  # field 2, 64-bit
    "Color.r": 0x09,
    "Color.g": 0x11,
    "Color.b": 0x19,
    "Color.a": 0x21,  # field 4, 64-bit
}
"""Protobuf field tags (``field_number << 3 | wire_type``) written here; a test checks them against the SDK's schema."""

Fields = tuple[bytes, NDArray[np.int64]]
"""Encoded fields, one per row, concatenated, and the ``(rows+1,)`` byte offsets of each."""


def varint(value: int) -> bytes:
    """The protobuf varint of a non-negative ``value``."""
    out = bytearray()
    while value > 0x7F:
        out.append((value & 0x7F) | 0x80)
        value >>= 7
    out.append(value)
    return bytes(out)


@functools.cache
def _record(n_columns: int, *, framed: bool) -> np.dtype[np.void]:
    """Packed record of ``n_columns`` tagged doubles, after a tag and length byte if ``framed``."""
    head = [("tag", "u1"), ("length", "u1")] if framed else []
    return np.dtype(head + [item for i in range(n_columns) for item in ((f"t{i}", "u1"), (f"v{i}", "<f8"))])


def double_fields(columns: Sequence[tuple[int, NDArray[np.float64]]], message_tag: int | None = None) -> Fields:
    """Per row, the tagged doubles ``columns`` (a value of 0 left out), optionally as one length-delimited message field.

    ``double_fields([(0x09, x), (0x11, y)], 0x2A)`` is a ``LinePrimitive.points`` field per row
    (a ``Point3`` with z = 0); ``double_fields([(0x19, t)])`` the bare ``thickness`` field.
    At most 14 columns (a message length below 128, one varint byte).
    """
    dtype = _record(len(columns), framed=message_tag is not None)
    n = columns[0][1].size
    records = np.empty(n, dtype=dtype)
    present = np.empty((n, len(columns)), dtype=bool)
    for i, (tag, values) in enumerate(columns):
        records[f"t{i}"] = tag
        records[f"v{i}"] = values
        present[:, i] = values != 0.0  # -0.0 == 0.0: left out too, as the SDK does
    size = 9 * present.sum(axis=1)
    if message_tag is not None:
        records["tag"] = message_tag
        records["length"] = size
        size += 2
    ends = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(size, out=ends[1:])
    if bool(present.all()):
        return records.tobytes(), ends
    keep = np.repeat(present, 9, axis=1)
    if message_tag is not None:
        keep = np.concatenate([np.ones((n, 2), dtype=bool), keep], axis=1)
    return records.view(np.uint8).reshape(n, dtype.itemsize)[keep].tobytes(), ends


def line_fields(offsets: NDArray[np.int64], heads: Sequence[bytes], per_line: Sequence[tuple[Fields, bool]]) -> bytes:
    """Every ``SceneEntity.lines`` field: per contour its head, then each of ``per_line`` in order, framed.

    Args:
        offsets: ``(K+1,)`` contour offsets into the vertices.
        heads: per contour, its leading encoded fields (bytes shared between contours).
        per_line: the line's other fields in field order, each ``(fields, per_vertex)``: one
            field per contour (``per_vertex=False``, ``K+1`` ends) or per vertex (``N+1`` ends).
    """
    views = [memoryview(data) for (data, _), _ in per_line]
    bounds = [(ends[offsets] if per_vertex else ends).tolist() for (_, ends), per_vertex in per_line]
    tag = TAGS["SceneEntity.lines"]
    parts: list[bytes | memoryview] = []
    for c, head in enumerate(heads):  # per contour, not per vertex
        pieces = [view[at[c] : at[c + 1]] for view, at in zip(views, bounds, strict=True)]
        size = len(head) + sum(p.nbytes for p in pieces)
        parts.append(bytes((tag, size)) if size < 0x80 else bytes((tag,)) + varint(size))
        parts.append(head)
        parts += pieces
    return b"".join(parts)


# -- compiled: every line of a set in one pass ------------------------------------------------------

_compiled: dict[str, Callable[..., Any]] = {}


def kernel_available() -> bool:
    """Whether :func:`lines_compiled` can run (numba imports, ``FENCESCTL_NO_KERNELS`` unset, little-endian host)."""
    disabled = os.environ.get("FENCESCTL_NO_KERNELS", "") not in ("", "0")
    if disabled not in _available:
        ok = not disabled and sys.byteorder == "little"
        if ok:
            try:
                import numba  # noqa: F401
            except ImportError:
                ok = False
        _available[disabled] = ok
    return _available[disabled]


_available: dict[bool, bool] = {}


def _lines_loop(  # pragma: no cover - compiled; run by the tests through numba
    offsets: NDArray[np.int64],
    xy: NDArray[np.float64],
    thickness: NDArray[np.float64],
    line_rgba: NDArray[np.float64],
    vertex_rgba: NDArray[np.float64],
    is_loop: NDArray[np.bool_],
    strip: NDArray[np.uint8],
    loop: NDArray[np.uint8],
) -> NDArray[np.uint8]:
    k = offsets.size - 1
    sizes = np.zeros(k, dtype=np.int64)
    total = 0
    for c in range(k):
        size = loop.size if is_loop[c] else strip.size
        size += 9 if thickness[c] != 0.0 else 0
        size += 2
        for j in range(4):
            size += 9 if line_rgba[c, j] != 0.0 else 0
        for i in range(offsets[c], offsets[c + 1]):
            size += 4
            for j in range(2):
                size += 9 if xy[i, j] != 0.0 else 0
            for j in range(4):
                size += 9 if vertex_rgba[i, j] != 0.0 else 0
        sizes[c] = size
        total += 1 + size
        while size > 0x7F:
            total += 1
            size >>= 7
        total += 1
    out = np.empty(total, dtype=np.uint8)
    scratch = np.empty(1, dtype=np.float64)
    raw = scratch.view(np.uint8)
    pos = 0
    for c in range(k):
        out[pos] = 0x5A  # SceneEntity.lines
        pos += 1
        size = sizes[c]
        while size > 0x7F:
            out[pos] = (size & 0x7F) | 0x80
            pos += 1
            size >>= 7
        out[pos] = size
        pos += 1
        head = loop if is_loop[c] else strip
        out[pos : pos + head.size] = head
        pos += head.size
        if thickness[c] != 0.0:
            out[pos] = 0x19  # LinePrimitive.thickness
            scratch[0] = thickness[c]
            for b in range(8):
                out[pos + 1 + b] = raw[b]
            pos += 9
        lo, hi = offsets[c], offsets[c + 1]
        for i in range(lo, hi):  # LinePrimitive.points: Point3.x, Point3.y; z = 0 is left out
            pos = _submessage_compiled(out, pos, 0x2A, xy[i], raw, scratch)
        pos = _submessage_compiled(out, pos, 0x32, line_rgba[c], raw, scratch)  # LinePrimitive.color
        for i in range(lo, hi):  # LinePrimitive.colors
            pos = _submessage_compiled(out, pos, 0x3A, vertex_rgba[i], raw, scratch)
    return out


def _submessage(  # pragma: no cover - compiled; run by the tests through numba
    out: NDArray[np.uint8],
    pos: int,
    tag: int,
    values: NDArray[np.float64],
    raw: NDArray[np.uint8],
    scratch: NDArray[np.float64],
) -> int:
    """Write field ``tag`` holding a message of doubles (fields 1, 2, ... of ``values``; zeros left out); return the end.

    The message is shorter than 128 bytes (at most four doubles), so its length takes one byte.
    """
    out[pos] = tag
    start = pos + 2
    pos = start
    for j in range(values.size):
        if values[j] != 0.0:
            out[pos] = 0x09 + 8 * j
            scratch[0] = values[j]
            for b in range(8):
                out[pos + 1 + b] = raw[b]
            pos += 9
    out[start - 1] = pos - start
    return pos


_submessage_compiled: Any = None


def lines_compiled(
    offsets: NDArray[np.int64],
    xy: NDArray[np.float64],
    thickness: NDArray[np.float64],
    line_rgba: NDArray[np.float64],
    vertex_rgba: NDArray[np.float64],
    is_loop: NDArray[np.bool_],
    heads: tuple[bytes, bytes],
) -> bytes:
    """Every ``SceneEntity.lines`` field of an entity in one compiled pass (equal to :func:`line_fields`'s bytes).

    Why compiled: each field's length depends on which of its doubles are zero, so the bytes
    of a line cannot be laid out by whole-array numpy steps without a pass per field and a
    mask per byte (measured: slower than the SDK on FR079 sets); one loop writes each byte once.

    Args:
        offsets: ``(K+1,)`` contour offsets.
        xy: ``(N, 2)`` vertex positions (z = 0).
        thickness: ``(K,)`` line thickness.
        line_rgba: ``(K, 4)`` line colours.
        vertex_rgba: ``(N, 4)`` vertex colours.
        is_loop: ``(K,)`` which head each line takes.
        heads: the encoded leading fields (type, pose) of a strip and of a loop.
    """
    if "lines" not in _compiled:
        import numba

        global _submessage_compiled  # noqa: PLW0603 - bound before the loop that calls it compiles
        _submessage_compiled = numba.njit(cache=True, nogil=True)(_submessage)
        _compiled["lines"] = numba.njit(cache=True, nogil=True)(_lines_loop)
    strip, loop = (np.frombuffer(h, dtype=np.uint8) for h in heads)
    out = _compiled["lines"](
        np.ascontiguousarray(offsets, dtype=np.int64),
        np.ascontiguousarray(xy, dtype=np.float64),
        np.ascontiguousarray(thickness, dtype=np.float64),
        np.ascontiguousarray(line_rgba, dtype=np.float64),
        np.ascontiguousarray(vertex_rgba, dtype=np.float64),
        np.ascontiguousarray(is_loop, dtype=np.bool_),
        strip,
        loop,
    )
    return bytes(out.tobytes())
