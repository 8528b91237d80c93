"""Foxglove visualisation messages (JSON encoding) for Fences, grids and poses.

Foxglove recognises a channel by its *schema name* (``foxglove.SceneUpdate``,
``foxglove.Grid``, ``foxglove.FrameTransforms``); with message encoding ``json`` the schema
encoding is ``jsonschema``. The JSON Schemas here are written by fencesctl from the field
list of Foxglove's public schema documentation (field names and enum values only), so no
new dependency is needed. ``bytes`` fields (``Grid.data``) are base64 strings, as the schema
says with ``contentEncoding``.

How Fences look (3D panel, z = 0 plane): one ``SceneEntity`` per set, id = ``source``, so a
new set of a source replaces the previous one. Each contour is a ``LinePrimitive``:
free-space polygons as closed loops (``LINE_LOOP``) in cyan, obstacle polylines as open
strips (``LINE_STRIP``) in red; other class/kind combinations take the class colour and
their kind's line type. Each vertex carries its own colour whose alpha is its existential
certainty (floored at :data:`MIN_ALPHA` so that uncertain contours stay visible); a vertex
labelled ``field_of_view`` is drawn in the class colour blended halfway to white, so the
field-of-view ends of free space stand out from obstacle-bounded edges. Line thickness is
:data:`FREE_SPACE_THICKNESS_M` for free space and ``2 * mean(sigma_m)`` clamped to
``[MIN_THICKNESS_M, MAX_THICKNESS_M]`` for obstacles (the 1-sigma band). Coordinates are
rounded to 0.1 mm in these messages (visualisation only; the Fences channel is exact).
"""

from __future__ import annotations

import base64
import json
from collections.abc import Iterable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fencesctl.core.fences import ContourClass, ContourKind, Fences, Label
from fencesctl.core.grid import GridSpec
from fencesctl.core.readings import StampedPose

__all__ = [
    "FRAME_TRANSFORMS",
    "GRID",
    "SCENE_UPDATE",
    "colors_json",
    "contour_thickness_m",
    "encode",
    "frame_transforms",
    "grid_message",
    "json_schema",
    "points_json",
    "scene_update",
    "vertex_colors",
]

SCENE_UPDATE = "foxglove.SceneUpdate"
FRAME_TRANSFORMS = "foxglove.FrameTransforms"
GRID = "foxglove.Grid"

LINE_STRIP = 0
LINE_LOOP = 1
FLOAT32 = 7
"""``foxglove.NumericType.FLOAT32``."""

CLASS_RGB = {ContourClass.FREE_SPACE: (0.0, 1.0, 1.0), ContourClass.OBSTACLE: (1.0, 0.0, 0.0)}
MIN_ALPHA = 0.15
FREE_SPACE_THICKNESS_M = 0.03
MIN_THICKNESS_M = 0.03
MAX_THICKNESS_M = 0.5
_DECIMALS = 4

# -- JSON Schemas -------------------------------------------------------------------------


def _obj(title: str, props: dict[str, Any]) -> dict[str, Any]:
    return {"title": title, "type": "object", "properties": props, "required": sorted(props)}


def _num() -> dict[str, str]:
    return {"type": "number"}


def _int() -> dict[str, Any]:
    return {"type": "integer", "minimum": 0}


def _str() -> dict[str, str]:
    return {"type": "string"}


def _arr(items: dict[str, Any]) -> dict[str, Any]:
    return {"type": "array", "items": items}


_TIME = {"title": "time", "type": "object", "properties": {"sec": _int(), "nsec": _int()}, "required": ["nsec", "sec"]}
_VEC3 = _obj("foxglove.Vector3", {"x": _num(), "y": _num(), "z": _num()})
_QUAT = _obj("foxglove.Quaternion", {"x": _num(), "y": _num(), "z": _num(), "w": _num()})
_POSE = _obj("foxglove.Pose", {"position": _VEC3, "orientation": _QUAT})
_COLOR = _obj("foxglove.Color", {"r": _num(), "g": _num(), "b": _num(), "a": _num()})
_POINT3 = _obj("foxglove.Point3", {"x": _num(), "y": _num(), "z": _num()})
_LINE = _obj(
    "foxglove.LinePrimitive",
    {
        "type": {"title": "foxglove.LineType", "type": "integer", "enum": [0, 1, 2]},
        "pose": _POSE,
        "thickness": _num(),
        "scale_invariant": {"type": "boolean"},
        "points": _arr(_POINT3),
        "color": _COLOR,
        "colors": _arr(_COLOR),
        "indices": _arr(_int()),
    },
)
_OTHER_PRIMITIVES = ("arrows", "cubes", "spheres", "cylinders", "triangles", "texts", "models")
_ENTITY = _obj(
    "foxglove.SceneEntity",
    {
        "timestamp": _TIME,
        "frame_id": _str(),
        "id": _str(),
        "lifetime": {**_TIME, "title": "duration"},
        "frame_locked": {"type": "boolean"},
        "metadata": _arr(_obj("foxglove.KeyValuePair", {"key": _str(), "value": _str()})),
        "lines": _arr(_LINE),
        **{name: _arr({"type": "object"}) for name in _OTHER_PRIMITIVES},
    },
)
_DELETION = _obj(
    "foxglove.SceneEntityDeletion",
    {"timestamp": _TIME, "type": {"type": "integer", "enum": [0, 1]}, "id": _str()},
)
_SCHEMAS: dict[str, dict[str, Any]] = {
    SCENE_UPDATE: _obj(SCENE_UPDATE, {"deletions": _arr(_DELETION), "entities": _arr(_ENTITY)}),
    FRAME_TRANSFORMS: _obj(
        FRAME_TRANSFORMS,
        {
            "transforms": _arr(
                _obj(
                    "foxglove.FrameTransform",
                    {
                        "timestamp": _TIME,
                        "parent_frame_id": _str(),
                        "child_frame_id": _str(),
                        "translation": _VEC3,
                        "rotation": _QUAT,
                    },
                )
            )
        },
    ),
    GRID: _obj(
        GRID,
        {
            "timestamp": _TIME,
            "frame_id": _str(),
            "pose": _POSE,
            "column_count": _int(),
            "cell_size": _obj("foxglove.Vector2", {"x": _num(), "y": _num()}),
            "row_stride": _int(),
            "cell_stride": _int(),
            "fields": _arr(
                _obj(
                    "foxglove.PackedElementField",
                    {"name": _str(), "offset": _int(), "type": {"type": "integer", "enum": list(range(9))}},
                )
            ),
            "data": {"type": "string", "contentEncoding": "base64"},
        },
    ),
}


def json_schema(name: str) -> bytes:
    """JSON Schema text (UTF-8) for one of :data:`SCENE_UPDATE`, :data:`GRID`, :data:`FRAME_TRANSFORMS`."""
    return json.dumps(_SCHEMAS[name], separators=(",", ":"), sort_keys=True).encode()


def encode(message: dict[str, Any] | str) -> bytes:
    """Compact UTF-8 JSON for a message dict (or an already encoded JSON text)."""
    text = message if isinstance(message, str) else json.dumps(message, separators=(",", ":"))
    return text.encode()


# -- messages -----------------------------------------------------------------------------


def _time(stamp_ns: int) -> dict[str, int]:
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


_IDENTITY_POSE = {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}
_POSE_JSON = json.dumps(_IDENTITY_POSE, separators=(",", ":"))


def _ragged_rows(values: NDArray[np.float64], offsets: NDArray[np.int64]) -> str:
    """Compact JSON of ``values`` rows with a ``[NaN, ...]`` row after every contour.

    ``json`` formats all numbers of a set in C in one call; finite data never print ``NaN``,
    so the separator rows mark the contour boundaries for a C-level ``split`` later.
    """
    n, width = values.shape
    k = offsets.size - 1
    out = np.full((n + k, width), np.nan)
    rows = np.arange(n) + np.repeat(np.arange(k), np.diff(offsets))  # shift by contours before
    out[rows] = values
    return json.dumps(out.tolist(), separators=(",", ":"))[2:-2]


def points_json(coords: NDArray[np.float64], offsets: NDArray[np.int64]) -> list[str]:
    """Per contour, the JSON array of ``foxglove.Point3`` (z = 0), coordinates rounded to 0.1 mm.

    No Python work per vertex: numbers are formatted once for the whole set, then the object
    syntax is spliced in by string replacement (numbers contain no ``,|[]``).
    """
    if offsets.size < 2:
        return []
    text = "|" + _ragged_rows(np.round(coords, _DECIMALS), offsets).replace("],[", "|")
    text = text.replace(",", ',"y":').replace('|NaN,"y":NaN', "\x00")
    text = text.removesuffix("\x00").replace("|", ',"z":0},{"x":')
    return ["[" + piece.removeprefix(',"z":0},') + ',"z":0}]' for piece in text.split("\x00")]


def colors_json(rgb_code: NDArray[np.int64], alpha: NDArray[np.float64], offsets: NDArray[np.int64]) -> list[str]:
    """Per contour, the JSON array of ``foxglove.Color`` from palette codes and alphas.

    Args:
        rgb_code: ``(N,)`` index into :data:`PALETTE` per vertex.
        alpha: ``(N,)`` opacity in ``[0, 1]`` per vertex (rounded to 0.001).
        offsets: ``(K + 1,)`` contour offsets.
    """
    if offsets.size < 2:
        return []
    rows = np.column_stack([rgb_code.astype(np.float64), np.round(alpha, 3)])
    text = "|" + _ragged_rows(rows, offsets).replace("],[", "|")
    text = text.replace("|NaN,NaN", "\x00").removesuffix("\x00")
    for code, (r, g, b) in enumerate(PALETTE):
        text = text.replace(f"|{float(code)!r},", f'}},{{"r":{r},"g":{g},"b":{b},"a":')
    return ["[" + piece.removeprefix("},") + "}]" for piece in text.split("\x00")]


def _palette() -> tuple[tuple[float, float, float], ...]:
    out: list[tuple[float, float, float]] = []
    for klass in sorted(CLASS_RGB):
        r, g, b = CLASS_RGB[klass]
        out += [(r, g, b), (0.5 * (r + 1.0), 0.5 * (g + 1.0), 0.5 * (b + 1.0))]
    return tuple(out)


PALETTE = _palette()
"""RGB by code ``2 * contour_class + (label == field_of_view)``."""


def vertex_colors(fences: Fences) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Per vertex: :data:`PALETTE` code (class colour, lighter for field of view) and alpha.

    Returns:
        ``(N,)`` palette codes and ``(N,)`` alphas = existence clipped to ``[MIN_ALPHA, 1]``.
    """
    klass = fences.contour_class[fences.vertex_contour].astype(np.int64)
    fov = (fences.label == Label.FIELD_OF_VIEW).astype(np.int64)
    return 2 * klass + fov, np.clip(fences.existence, MIN_ALPHA, 1.0)


def contour_thickness_m(fences: Fences) -> NDArray[np.float64]:
    """``(K,)`` line thickness per contour, metres (see the module docstring)."""
    k = fences.n_contours
    if k == 0:
        return np.zeros(0)
    counts = np.diff(fences.offsets)
    mean_sigma = np.add.reduceat(fences.sigma_m, fences.offsets[:-1]) / counts if fences.n_vertices else np.zeros(k)
    obstacle = np.clip(2.0 * mean_sigma, MIN_THICKNESS_M, MAX_THICKNESS_M)
    return np.where(fences.contour_class == ContourClass.OBSTACLE, obstacle, FREE_SPACE_THICKNESS_M)


def scene_update(fences: Fences) -> str:
    """A ``foxglove.SceneUpdate`` JSON text showing one Fences set (module docstring for the look).

    Args:
        fences: the set; its ``frame_id`` becomes the entity frame, ``stamp_ns`` its timestamp.

    Returns:
        The message as compact JSON text (pass to :func:`encode`).
    """
    code, alpha = vertex_colors(fences)
    thickness = contour_thickness_m(fences)
    points = points_json(fences.coords, fences.offsets)
    colors = colors_json(code, alpha, fences.offsets)
    counts = np.diff(fences.offsets)
    mean_alpha = np.round(np.add.reduceat(alpha, fences.offsets[:-1]) / counts, 3) if fences.n_contours else alpha
    lines = []
    for k in range(fences.n_contours):  # one primitive per contour; vertices were formatted at once
        line_type = LINE_LOOP if fences.kind[k] == ContourKind.POLYGON else LINE_STRIP
        r, g, b = PALETTE[2 * int(fences.contour_class[k])]
        lines.append(
            f'{{"type":{line_type},"pose":{_POSE_JSON},"thickness":{float(thickness[k])!r},"scale_invariant":false,'
            f'"points":{points[k]},"color":{{"r":{r},"g":{g},"b":{b},"a":{float(mean_alpha[k])!r}}},'
            f'"colors":{colors[k]},"indices":[]}}'
        )
    entity = {
        "timestamp": _time(fences.stamp_ns),
        "frame_id": fences.frame_id,
        "id": fences.source,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": False,
        "metadata": [
            {"key": "source", "value": fences.source},
            {"key": "contours", "value": str(fences.n_contours)},
            {"key": "vertices", "value": str(fences.n_vertices)},
        ],
        **{name: [] for name in _OTHER_PRIMITIVES},
    }
    head = json.dumps(entity, separators=(",", ":"))[:-1]
    return '{"deletions":[],"entities":[' + head + ',"lines":[' + ",".join(lines) + "]}]}"


def frame_transforms(poses: Iterable[StampedPose]) -> dict[str, Any]:
    """A ``foxglove.FrameTransforms`` message: each planar pose as a 3D transform (z = 0, yaw about +z)."""
    transforms = []
    for pose in poses:
        half = 0.5 * pose.yaw_rad
        transforms.append(
            {
                "timestamp": _time(pose.stamp_ns),
                "parent_frame_id": pose.frame_id,
                "child_frame_id": pose.child_frame_id,
                "translation": {"x": float(pose.x_m), "y": float(pose.y_m), "z": 0.0},
                "rotation": {"x": 0.0, "y": 0.0, "z": float(np.sin(half)), "w": float(np.cos(half))},
            }
        )
    return {"transforms": transforms}


def grid_message(probability: NDArray[np.floating[Any]], spec: GridSpec, *, stamp_ns: int) -> dict[str, Any]:
    """A ``foxglove.Grid`` with one ``float32`` field ``probability`` (``NaN`` = unknown).

    Args:
        probability: ``(rows, cols)`` occupancy probability on ``spec``; ``NaN`` where unknown.
        spec: grid placement; the pose is the outer corner of cell ``[0, 0]``, rows along +y,
            which is Foxglove's row-major (y-major) layout as it is ours.
        stamp_ns: timestamp, ns.
    """
    data = np.ascontiguousarray(probability, dtype="<f4")
    return {
        "timestamp": _time(stamp_ns),
        "frame_id": spec.frame_id,
        "pose": {
            "position": {"x": spec.origin_x_m, "y": spec.origin_y_m, "z": 0.0},
            "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
        },
        "column_count": spec.cols,
        "cell_size": {"x": spec.resolution_m, "y": spec.resolution_m},
        "row_stride": 4 * spec.cols,
        "cell_stride": 4,
        "fields": [{"name": "probability", "offset": 0, "type": FLOAT32}],
        "data": base64.b64encode(data.tobytes()).decode("ascii"),
    }
