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
    "contour_thickness_m",
    "encode",
    "frame_transforms",
    "grid_message",
    "json_schema",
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


_SENTINELS = (float("nan"), float("-inf"), float("inf"))
_SENTINEL_TEXT = ("NaN", "-Infinity", "Infinity")  # json's spelling; longest first when replacing


def _objects_json(rows: NDArray[np.float64], keys: tuple[str, ...], tail: str = "") -> str:
    """JSON array of objects ``[{k0: v0, k1: v1, ...}, ...]`` for a finite ``(n, len(keys))`` array.

    ``json`` formats all numbers in C at once; the object syntax is then spliced in by string
    replacement. Between the values of a row we interleave non-finite sentinels (``NaN``,
    ``-Infinity``, ``Infinity``), which finite data never produce, so each one marks exactly
    where the next key goes. This avoids building one Python dict per vertex. At most four keys.
    """
    n, width = rows.shape
    if n == 0:
        return "[]"
    spread = np.empty((n, 2 * width - 1))
    spread[:, 0::2] = rows
    for j in range(1, width):
        spread[:, 2 * j - 1] = _SENTINELS[j - 1]
    text = json.dumps(spread.tolist(), separators=(",", ":"))
    order = sorted(range(1, width), key=lambda j: -len(_SENTINEL_TEXT[j - 1]))
    for j in order:
        text = text.replace(f",{_SENTINEL_TEXT[j - 1]},", f',"{keys[j]}":')
    opener = f'{{"{keys[0]}":'
    return "[" + opener + text[2:-2].replace("],[", tail + "}," + opener) + tail + "}]"


def _line_json(
    points: NDArray[np.float64],
    rgba: NDArray[np.float64],
    line_type: int,
    thickness_m: float,
) -> str:
    pts = _objects_json(np.round(points, _DECIMALS), ("x", "y"), ',"z":0')
    cols = _objects_json(np.round(rgba, 3), ("r", "g", "b", "a"))
    head = json.dumps(
        {"type": line_type, "pose": _IDENTITY_POSE, "thickness": thickness_m, "scale_invariant": False},
        separators=(",", ":"),
    )[:-1]
    mean = np.round(rgba.mean(axis=0), 3).tolist() if rgba.shape[0] else [0.0, 0.0, 0.0, 1.0]
    color = json.dumps(dict(zip("rgba", mean, strict=True)), separators=(",", ":"))
    return f'{head},"points":{pts},"color":{color},"colors":{cols},"indices":[]}}'


def vertex_colors(fences: Fences) -> NDArray[np.float64]:
    """``(N, 4)`` RGBA in ``[0, 1]`` per vertex: class colour, label shade, alpha from existence."""
    rgb_table = np.array([CLASS_RGB[ContourClass(int(c))] for c in sorted(CLASS_RGB)])
    rgb = rgb_table[fences.contour_class[fences.vertex_contour].astype(np.intp)]
    fov = (fences.label == Label.FIELD_OF_VIEW)[:, None]
    rgb = np.where(fov, 0.5 * (rgb + 1.0), rgb)
    alpha = np.clip(fences.existence, MIN_ALPHA, 1.0)[:, None]
    return np.hstack([rgb, alpha])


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
    rgba = vertex_colors(fences)
    thickness = contour_thickness_m(fences)
    lines = []
    for k in range(fences.n_contours):  # one primitive per contour; vertices stay vectorised
        sl = fences.contour_slice(k)
        line_type = LINE_LOOP if fences.kind[k] == ContourKind.POLYGON else LINE_STRIP
        lines.append(_line_json(fences.coords[sl], rgba[sl], line_type, float(thickness[k])))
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
