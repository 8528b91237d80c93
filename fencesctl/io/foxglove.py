"""Foxglove visualisation messages for Fences, grids and poses, built with the official ``foxglove-sdk``.

The message types are those of the SDK (``foxglove.messages``), encoded by it as protobuf; the
MCAP schema of each channel is the SDK's own (``Message.get_schema()``: schema encoding
``protobuf``, a ``FileDescriptorSet``), so Foxglove and any protobuf reader decode them with
Foxglove's published schemas. Nothing here writes JSON or JSON Schema by hand.

How Fences look (3D panel, z = 0 plane): one ``SceneEntity`` per set, id = ``source``, so a
new set of a source replaces the previous one. Each contour is a ``LinePrimitive``:
free-space polygons as closed loops (``LINE_LOOP``) in cyan, obstacle polylines as open
strips (``LINE_STRIP``) in red; other class/kind combinations take the class colour and
their kind's line type. Each vertex carries its own colour whose alpha is its existential
certainty (floored at :data:`MIN_ALPHA` so that uncertain contours stay visible); a vertex
labelled ``field_of_view`` is drawn in the class colour blended halfway to white, so the
field-of-view ends of free space stand out from obstacle-bounded edges. Line thickness is
:data:`FREE_SPACE_THICKNESS_M` for free space and ``2 * mean(sigma_m)`` clamped to
``[MIN_THICKNESS_M, MAX_THICKNESS_M]`` for obstacles (the 1-sigma band). The SDK's types take
one ``Point3`` / ``Color`` object per vertex; :func:`scene_update` builds none: the SDK encodes
the entity and the fields all lines share, and the per-line and per-vertex fields are written
from the columns (:mod:`fencesctl.io.scene_wire`), byte-identical to the SDK's encoding of the
whole message (:func:`scene_update_sdk`, the reference). Coordinates are rounded to multiples of :data:`VIEW_GRID_M` and alphas to
multiples of ``1 / ALPHA_STEPS``: dyadic steps leave the low mantissa bytes of the protobuf
doubles zero, which zstd then removes (measured on street sensor sets: 2.6x fewer compressed
bytes than exact doubles). The Fences channel keeps the exact values.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

with warnings.catch_warnings():  # foxglove 0.30 warns on import about its deprecated 'schemas' alias
    warnings.simplefilter("ignore", DeprecationWarning)
    from foxglove import messages as fm

from fencesctl.core.fences import ContourClass, ContourKind, Fences, Label
from fencesctl.core.grid import GridSpec
from fencesctl.core.readings import StampedPose
from fencesctl.io import scene_wire

__all__ = [
    "ENCODING",
    "FRAME_TRANSFORMS",
    "GRID",
    "PALETTE",
    "SCENE_UPDATE",
    "contour_thickness_m",
    "frame_transforms",
    "grid_message",
    "scene_update",
    "scene_update_sdk",
    "scene_updates",
    "schema",
    "vertex_colors",
]

SCENE_UPDATE = "foxglove.SceneUpdate"
FRAME_TRANSFORMS = "foxglove.FrameTransforms"
GRID = "foxglove.Grid"
ENCODING = "protobuf"
"""Schema encoding and message encoding of every Foxglove channel."""
CLASS_RGB = {ContourClass.FREE_SPACE: (0.0, 1.0, 1.0), ContourClass.OBSTACLE: (1.0, 0.0, 0.0)}
_FIELD_OF_VIEW, _OBSTACLE, _POLYGON = int(Label.FIELD_OF_VIEW), int(ContourClass.OBSTACLE), int(ContourKind.POLYGON)
"""The codes as plain ints: an enum member looked up per set costs more than the comparison it feeds."""
MIN_ALPHA = 0.15
FREE_SPACE_THICKNESS_M = 0.03
MIN_THICKNESS_M = 0.03
MAX_THICKNESS_M = 0.5
VIEW_GRID_M = 1.0 / 4096.0
"""Coordinates of the views are rounded to multiples of this (0.24 mm; visualisation only)."""
ALPHA_STEPS = 256
"""Vertex alphas are rounded to multiples of ``1 / ALPHA_STEPS``."""

_TYPES: dict[str, Any] = {SCENE_UPDATE: fm.SceneUpdate, FRAME_TRANSFORMS: fm.FrameTransforms, GRID: fm.Grid}


@functools.cache
def schema(name: str) -> tuple[str, bytes]:
    """``(schema encoding, schema data)`` of :data:`SCENE_UPDATE`, :data:`GRID` or :data:`FRAME_TRANSFORMS`, from the SDK."""
    found = _TYPES[name].get_schema()
    if found.name != name:  # the SDK renamed a type: fail loudly rather than write a wrong channel
        msg = f"foxglove-sdk names the schema {found.name!r}, fencesctl expected {name!r}"
        raise RuntimeError(msg)
    return str(found.encoding), bytes(found.data)


def _timestamp(stamp_ns: int) -> Any:
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    return fm.Timestamp(sec=sec, nsec=nsec)


def _palette() -> tuple[tuple[float, float, float], ...]:
    out: list[tuple[float, float, float]] = []
    for klass in sorted(CLASS_RGB):
        r, g, b = CLASS_RGB[klass]
        out += [(r, g, b), (0.5 * (r + 1.0), 0.5 * (g + 1.0), 0.5 * (b + 1.0))]
    return tuple(out)


PALETTE = _palette()
"""RGB by code ``2 * contour_class + (label == field_of_view)``."""

_PALETTE_RGB = np.asarray(PALETTE, dtype=np.float64)
_PALETTE_RGB.setflags(write=False)


def vertex_colors(fences: Fences) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Per vertex: :data:`PALETTE` code (class colour, lighter for field of view) and alpha.

    Returns:
        ``(N,)`` palette codes and ``(N,)`` alphas = existence clipped to ``[MIN_ALPHA, 1]``.
    """
    return _codes(fences.contour_class[fences.vertex_contour], fences.label), _alpha(fences.existence)


def _codes(vertex_class: NDArray[np.int8], label: NDArray[np.int8]) -> NDArray[np.int64]:
    """:data:`PALETTE` code per vertex from its contour's class and its label."""
    return np.asarray(2 * vertex_class.astype(np.int64) + (label == _FIELD_OF_VIEW).astype(np.int64), dtype=np.int64)


def _alpha(existence: NDArray[np.float64]) -> NDArray[np.float64]:
    """Existence clipped to ``[MIN_ALPHA, 1]`` (``np.clip`` without its wrapper)."""
    return np.minimum(np.maximum(existence, MIN_ALPHA), 1.0)


def _thickness(contour_class: NDArray[np.int8], mean_sigma: NDArray[np.float64]) -> NDArray[np.float64]:
    """Line thickness per contour from its class and its vertices' mean sigma, metres."""
    obstacle = np.minimum(np.maximum(2.0 * mean_sigma, MIN_THICKNESS_M), MAX_THICKNESS_M)
    return np.where(contour_class == _OBSTACLE, obstacle, FREE_SPACE_THICKNESS_M)


def contour_thickness_m(fences: Fences) -> NDArray[np.float64]:
    """``(K,)`` line thickness per contour, metres (see the module docstring)."""
    k = fences.n_contours
    if k == 0:
        return np.zeros(0)
    counts = np.diff(fences.offsets)
    mean_sigma = np.add.reduceat(fences.sigma_m, fences.offsets[:-1]) / counts if fences.n_vertices else np.zeros(k)
    return _thickness(fences.contour_class, mean_sigma)


_IDENTITY = fm.Pose(position=fm.Vector3(x=0.0, y=0.0, z=0.0), orientation=fm.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))


@functools.cache
def _color_table() -> NDArray[np.object_]:
    """Every vertex ``Color`` there can be, by key ``code * (ALPHA_STEPS + 1) + alpha step``, built once.

    Alphas are multiples of ``1 / ALPHA_STEPS``, so there are ``len(PALETTE) * (ALPHA_STEPS + 1)``
    (1,028) distinct vertex colours in all; the sets share them.
    """
    table = np.empty(len(PALETTE) * (ALPHA_STEPS + 1), dtype=object)
    for code, (r, g, b) in enumerate(PALETTE):
        for step in range(ALPHA_STEPS + 1):
            table[code * (ALPHA_STEPS + 1) + step] = fm.Color(r=r, g=g, b=b, a=step / ALPHA_STEPS)
    return table


def _vertex_color_objects(code: NDArray[np.int64], alpha: NDArray[np.float64]) -> list[Any]:
    """One ``Color`` per vertex, looked up in :func:`_color_table` (shared, not built per vertex or per set)."""
    if code.size == 0:
        return []
    key = code * (ALPHA_STEPS + 1) + np.rint(alpha * ALPHA_STEPS).astype(np.int64)
    colors: list[Any] = _color_table()[key].tolist()
    return colors


def _entity(fences: Fences, lines: list[Any]) -> Any:
    return fm.SceneEntity(
        timestamp=_timestamp(fences.stamp_ns),
        frame_id=fences.frame_id,
        id=fences.source,
        lifetime=fm.Duration(sec=0, nsec=0),
        frame_locked=False,
        metadata=[
            fm.KeyValuePair(key="source", value=fences.source),
            fm.KeyValuePair(key="contours", value=str(fences.n_contours)),
            fm.KeyValuePair(key="vertices", value=str(fences.n_vertices)),
        ],
        lines=lines,
    )


@functools.cache
def _line_heads() -> tuple[bytes, bytes]:
    """A line's fields before ``thickness`` (type, pose; scale_invariant is false, so not written), by the SDK: strip, loop."""
    strip, loop = fm.LinePrimitiveLineType.LineStrip, fm.LinePrimitiveLineType.LineLoop
    return bytes(fm.LinePrimitive(type=strip, pose=_IDENTITY).encode()), bytes(
        fm.LinePrimitive(type=loop, pose=_IDENTITY).encode()
    )


def scene_update(fences: Fences, *, compiled: bool | None = None) -> bytes:
    """A ``foxglove.SceneUpdate`` (protobuf) showing one Fences set (module docstring for the look).

    The SDK encodes the entity and the fields every line shares; the fields of each line and
    vertex are written from the columns (:mod:`fencesctl.io.scene_wire`), so no object is built
    per vertex or per contour. The bytes equal the SDK's encoding of the whole message
    (:func:`scene_update_sdk`).

    Args:
        fences: the set; its ``frame_id`` becomes the entity frame, ``stamp_ns`` its timestamp.
        compiled: write the lines with the compiled loop (``True``) or with numpy (``False``,
            the reference the tests compare it with; slower than the SDK). ``None``: the
            compiled loop when numba is available, else the SDK's own encoding.
    """
    if compiled is None:
        compiled = scene_wire.kernel_available()
        if not compiled:
            return scene_update_sdk(fences)
    if compiled:
        return scene_updates([fences])[0]
    c = _LineColumns.of([fences])
    lines = _lines_numpy(fences.offsets, c.xy, c.thickness, c.line_rgba, c.vertex_rgba, c.is_loop)
    return _scene_message(fences, lines)


def scene_updates(sets: Sequence[Fences]) -> list[bytes]:
    """``[scene_update(f) for f in sets]``, the per-vertex and per-contour arithmetic done once for all sets.

    The colours, rounded positions, mean alphas and thicknesses of all the sets are computed
    over their columns end to end (:class:`_LineColumns`; a per-contour ``reduceat`` sums the
    same vertices in the same order), so each message is the same bytes as one set's alone;
    what stays per set is the entity (SDK) and the compiled line writer. Without the compiled
    writer each set takes :func:`scene_update` (the SDK's encoding).
    """
    if not sets:
        return []
    if not scene_wire.kernel_available():
        return [scene_update(f) for f in sets]
    c = _LineColumns.of(sets)
    heads = _line_heads()
    out: list[bytes] = []
    for i, fences in enumerate(sets):
        v, k = slice(c.v_at[i], c.v_at[i + 1]), slice(c.c_at[i], c.c_at[i + 1])
        lines = scene_wire.lines_compiled(
            fences.offsets, c.xy[v], c.thickness[k], c.line_rgba[k], c.vertex_rgba[v], c.is_loop[k], heads
        )
        out.append(_scene_message(fences, lines))
    return out


def _scene_message(fences: Fences, lines: bytes) -> bytes:
    """The ``SceneUpdate`` of ``fences`` with its written ``lines``: the SDK's entity, the lines inside it."""
    entity = bytes(_entity(fences, []).encode())
    tag = scene_wire.TAGS["SceneUpdate.entities"]
    return bytes([tag]) + scene_wire.varint(len(entity) + len(lines)) + entity + lines


@dataclass(frozen=True)
class _LineColumns:
    """What the line writers take, for several sets end to end (``v_at`` / ``c_at``: each set's first vertex / contour)."""

    v_at: list[int]
    c_at: list[int]
    xy: NDArray[np.float64]
    thickness: NDArray[np.float64]
    line_rgba: NDArray[np.float64]
    vertex_rgba: NDArray[np.float64]
    is_loop: NDArray[np.bool_]

    @classmethod
    def of(cls, sets: Sequence[Fences]) -> _LineColumns:
        counts = np.concatenate([np.diff(f.offsets) for f in sets])
        starts = np.concatenate([[0], np.cumsum(counts)])[:-1]
        klass = np.concatenate([f.contour_class for f in sets])
        vertex_class = klass[np.repeat(np.arange(counts.size), counts)]
        alpha = _alpha(np.concatenate([f.existence for f in sets]))
        alpha = np.round(alpha * ALPHA_STEPS) / ALPHA_STEPS
        line_rgba = np.empty((counts.size, 4))
        line_rgba[:, :3] = _PALETTE_RGB[2 * klass.astype(np.int64)]
        vertex_rgba = np.empty((alpha.size, 4))
        vertex_rgba[:, :3] = _PALETTE_RGB[_codes(vertex_class, np.concatenate([f.label for f in sets]))]
        vertex_rgba[:, 3] = np.rint(alpha * ALPHA_STEPS).astype(np.int64) / ALPHA_STEPS  # as the colour table's
        xy = np.round(np.concatenate([f.coords for f in sets]) / VIEW_GRID_M) * VIEW_GRID_M
        thickness = np.full(counts.size, FREE_SPACE_THICKNESS_M)
        if counts.size:
            line_rgba[:, 3] = np.add.reduceat(alpha, starts) / counts
            mean_sigma = np.add.reduceat(np.concatenate([f.sigma_m for f in sets]), starts) / counts
            thickness = _thickness(klass, mean_sigma)
        n_v = np.array([f.n_vertices for f in sets], dtype=np.int64)
        n_c = np.array([f.n_contours for f in sets], dtype=np.int64)
        return cls(
            v_at=np.concatenate([[0], np.cumsum(n_v)]).tolist(),
            c_at=np.concatenate([[0], np.cumsum(n_c)]).tolist(),
            xy=np.asarray(xy, dtype=np.float64),
            thickness=thickness,
            line_rgba=line_rgba,
            vertex_rgba=vertex_rgba,
            is_loop=np.concatenate([f.kind for f in sets]) == _POLYGON,
        )


def _lines_numpy(
    offsets: NDArray[np.int64],
    xy: NDArray[np.float64],
    thickness: NDArray[np.float64],
    line_rgba: NDArray[np.float64],
    vertex_rgba: NDArray[np.float64],
    is_loop: NDArray[np.bool_],
) -> bytes:
    """The lines of :func:`scene_update` field by field with numpy (the compiled loop's reference)."""
    tags = scene_wire.TAGS
    colour = [tags["Color.r"], tags["Color.g"], tags["Color.b"], tags["Color.a"]]
    heads = _line_heads()
    return scene_wire.line_fields(
        offsets,
        [heads[int(p)] for p in is_loop.tolist()],
        [
            (scene_wire.double_fields([(tags["LinePrimitive.thickness"], thickness)]), False),
            (
                scene_wire.double_fields(
                    [(tags["Point3.x"], xy[:, 0]), (tags["Point3.y"], xy[:, 1])], tags["LinePrimitive.points"]
                ),
                True,
            ),
            (scene_wire.double_fields([*zip(colour, line_rgba.T, strict=True)], tags["LinePrimitive.color"]), False),
            (scene_wire.double_fields([*zip(colour, vertex_rgba.T, strict=True)], tags["LinePrimitive.colors"]), True),
        ],
    )


def scene_update_sdk(fences: Fences) -> bytes:
    """:func:`scene_update` built the SDK's way, one ``Point3`` and ``Color`` object per vertex (the reference)."""
    code, alpha = vertex_colors(fences)
    alpha = np.round(alpha * ALPHA_STEPS) / ALPHA_STEPS
    thickness = contour_thickness_m(fences).tolist()
    counts = np.diff(fences.offsets)
    mean_alpha = (np.add.reduceat(alpha, fences.offsets[:-1]) / counts).tolist() if fences.n_contours else []
    xy = (np.round(fences.coords / VIEW_GRID_M) * VIEW_GRID_M).tolist()
    points = [fm.Point3(x=x, y=y, z=0.0) for x, y in xy]
    colors = _vertex_color_objects(code, alpha)
    offsets = fences.offsets.tolist()
    klass = fences.contour_class.tolist()
    polygon = (fences.kind == ContourKind.POLYGON).tolist()
    loop, strip = fm.LinePrimitiveLineType.LineLoop, fm.LinePrimitiveLineType.LineStrip
    lines = []
    for k in range(fences.n_contours):  # one primitive per contour, slicing the per-vertex objects
        lo, hi = offsets[k], offsets[k + 1]
        r, g, b = PALETTE[2 * klass[k]]
        lines.append(
            fm.LinePrimitive(
                type=loop if polygon[k] else strip,
                pose=_IDENTITY,
                thickness=thickness[k],
                scale_invariant=False,
                points=points[lo:hi],
                color=fm.Color(r=r, g=g, b=b, a=mean_alpha[k]),
                colors=colors[lo:hi],
            )
        )
    return bytes(fm.SceneUpdate(entities=[_entity(fences, lines)]).encode())


def frame_transforms(poses: Iterable[StampedPose]) -> bytes:
    """A ``foxglove.FrameTransforms`` (protobuf): each planar pose as a 3D transform (z = 0, yaw about +z)."""
    transforms = []
    for pose in poses:
        half = 0.5 * pose.yaw_rad
        transforms.append(
            fm.FrameTransform(
                timestamp=_timestamp(pose.stamp_ns),
                parent_frame_id=pose.frame_id,
                child_frame_id=pose.child_frame_id,
                translation=fm.Vector3(x=float(pose.x_m), y=float(pose.y_m), z=0.0),
                rotation=fm.Quaternion(x=0.0, y=0.0, z=float(np.sin(half)), w=float(np.cos(half))),
            )
        )
    return bytes(fm.FrameTransforms(transforms=transforms).encode())


def grid_message(probability: NDArray[np.floating[Any]], spec: GridSpec, *, stamp_ns: int) -> bytes:
    """A ``foxglove.Grid`` (protobuf) with one ``float32`` field ``probability`` (``NaN`` = unknown).

    Args:
        probability: ``(rows, cols)`` occupancy probability on ``spec``; ``NaN`` where unknown.
        spec: grid placement; the pose is the outer corner of cell ``[0, 0]``, rows along +y,
            which is Foxglove's row-major (y-major) layout as it is ours.
        stamp_ns: timestamp, ns.
    """
    data = np.ascontiguousarray(probability, dtype="<f4")
    message = fm.Grid(
        timestamp=_timestamp(stamp_ns),
        frame_id=spec.frame_id,
        pose=fm.Pose(
            position=fm.Vector3(x=spec.origin_x_m, y=spec.origin_y_m, z=0.0),
            orientation=fm.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
        ),
        column_count=spec.cols,
        cell_size=fm.Vector2(x=spec.resolution_m, y=spec.resolution_m),
        row_stride=4 * spec.cols,
        cell_stride=4,
        fields=[fm.PackedElementField(name="probability", offset=0, type=fm.PackedElementFieldNumericType.Float32)],
        data=data.tobytes(),
    )
    return bytes(message.encode())
