"""Pictures of one sensor reading: its existential-uncertainty field and its Fences (paper figs. 6-8).

All functions are pure: arrays in, ``(H, W, 3)`` RGB ``uint8`` arrays out (encode with
:func:`encode_png`; writing files is the caller's business). A picture covers a
:class:`~fencesctl.core.grid.GridSpec` with ``+y`` up and ``+x`` to the right: picture row
``rows - 1 - r`` shows grid row ``r`` (the grid's rows grow with ``+y``).

Colours follow the paper: free-space certainty in blue and obstacle certainty in red
(figs. 6/7) on a dark background; Fences (fig. 8) as cyan free polygons (translucent fill,
outline), red obstacle polylines whose width is ``2 sigma_m`` (at least two pixels) and yellow
vertices; the field of view before the measurement is outlined in grey. :func:`add_axes` frames a picture with ticks and labels in metres.
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from fencesctl.core.contours import fill_polygons, polygon_groups
from fencesctl.core.errors import OutputError
from fencesctl.core.fences import NO_PARENT, ContourClass, ContourKind, Fences
from fencesctl.core.grid import GridSpec
from fencesctl.core.interpolation import segments
from fencesctl.sensors.base import SensorModel

__all__ = [
    "add_axes",
    "draw_fences",
    "encode_png",
    "existence_image",
    "field_image",
    "reading_picture",
    "view_grid",
]

Image = NDArray[np.uint8]

BACKGROUND = (16, 16, 24)
CYAN = (0, 230, 230)
RED = (255, 40, 40)
YELLOW = (255, 230, 0)
GREY = (110, 110, 120)
_SHIFT = 4  # OpenCV fixed-point bits for sub-pixel drawing
_MAX_PIXELS = 16_000_000


def view_grid(
    points_m: ArrayLike, *, resolution_m: float | None = None, margin: float = 0.05, max_side_px: int = 1200
) -> GridSpec:
    """A grid covering ``points_m`` plus a relative margin, with cells of ``resolution_m``.

    Args:
        points_m: ``(N, 2)`` points that must be visible, metres.
        resolution_m: cell size; ``None`` picks one so that the longer side has ``max_side_px``.
        margin: margin around the bounding box, as a fraction of its larger side.
        max_side_px: picture size used when ``resolution_m`` is ``None``.
    """
    p = np.asarray(points_m, dtype=np.float64).reshape(-1, 2)
    p = p[np.isfinite(p).all(axis=1)]
    if p.shape[0] == 0:
        p = np.array([[-1.0, -1.0], [1.0, 1.0]])
    lo, hi = p.min(axis=0), p.max(axis=0)
    side = float(max(hi[0] - lo[0], hi[1] - lo[1], 1e-3))
    lo, hi = lo - margin * side, hi + margin * side
    res = resolution_m if resolution_m is not None else (side * (1 + 2 * margin)) / max_side_px
    return GridSpec.covering(float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]), res)


def _check_size(grid: GridSpec) -> None:
    if grid.rows * grid.cols > _MAX_PIXELS or grid.rows == 0 or grid.cols == 0:
        msg = f"picture of {grid.rows} x {grid.cols} pixels: choose a coarser resolution_m (limit {_MAX_PIXELS} pixels)"
        raise OutputError(msg)


def existence_image(free: ArrayLike, obstacle: ArrayLike) -> Image:
    """Colour two certainty rasters on one grid: blue for free, red for obstacles (figs. 6/7).

    Args:
        free: ``(rows, cols)`` free-space certainty in ``[0, 1]``, grid orientation (row = +y).
        obstacle: ``(rows, cols)`` obstacle certainty in ``[0, 1]``, same grid.

    Returns:
        ``(rows, cols, 3)`` RGB picture with +y up.
    """
    f = np.clip(np.asarray(free, dtype=np.float64), 0.0, 1.0)
    o = np.clip(np.asarray(obstacle, dtype=np.float64), 0.0, 1.0)
    base = np.asarray(BACKGROUND, dtype=np.float64)
    rgb = np.empty((*f.shape, 3))
    rgb[..., 0] = base[0] + (255.0 - base[0]) * o
    rgb[..., 1] = base[1] * (1.0 - np.maximum(f, o)) + 60.0 * f
    rgb[..., 2] = base[2] + (255.0 - base[2]) * f * (1.0 - o)
    return np.ascontiguousarray(np.flipud(np.rint(rgb).astype(np.uint8)))


def field_image(model: SensorModel[Any], reading: Any, grid: GridSpec) -> Image:
    """The model's existential-uncertainty field (Fig. 3 step 2) of one reading on ``grid``.

    Evaluates :meth:`SensorModel.existence` at every cell centre of ``grid`` (sensor frame).

    Returns:
        ``(rows, cols, 3)`` RGB picture with +y up.
    """
    _check_size(grid)
    rows, cols = np.meshgrid(np.arange(grid.rows), np.arange(grid.cols), indexing="ij")
    centres = grid.cell_centres(rows.ravel(), cols.ravel())
    free, obstacle = model.existence(reading, centres)
    return existence_image(free.reshape(grid.shape), obstacle.reshape(grid.shape))


def _pixels(grid: GridSpec, points_m: NDArray[np.float64]) -> NDArray[np.float64]:
    """Metres -> picture pixel coordinates ``(x right, y down)`` of a +y-up picture."""
    cell = grid.to_cell_coords(points_m)
    return np.column_stack([cell[:, 0], (grid.rows - 1) - cell[:, 1]])


_FAR_PX = 1e6
"""Points farther than this from the picture are pulled in along the ray from its centre before
drawing, so OpenCV's int32 fixed-point coordinates cannot overflow (a LiDAR hit at 1e11 m). A
segment from inside the picture then turns by at most ~(picture size / 1e6) rad, well under a
pixel where it is visible."""


def _fixed(px: NDArray[np.float64]) -> NDArray[np.int32]:
    finite = px[np.all(np.isfinite(px), axis=1)]
    centre = np.clip(np.median(finite, axis=0) if finite.size else np.zeros(2), -_FAR_PX / 2, _FAR_PX / 2)
    offset = np.nan_to_num(px - centre, nan=0.0, posinf=_FAR_PX, neginf=-_FAR_PX)
    reach = np.abs(offset).max(axis=1, keepdims=True) if px.size else np.zeros((0, 1))
    scale = np.minimum(1.0, _FAR_PX / np.maximum(reach, 1.0))
    fixed: NDArray[np.int32] = np.rint((centre + offset * scale) * (1 << _SHIFT)).astype(np.int32)
    return fixed


def draw_fences(
    image: Image, fences: Fences, grid: GridSpec, *, vertex_radius_px: int = 2, fill_alpha: float = 0.3
) -> Image:
    """Draw Fences over a picture of ``grid`` (fig. 8): cyan polygons, red polylines, yellow vertices.

    Polylines are drawn ``2 sigma_m`` wide (mean of the segment's two vertices, at least two
    pixels); free polygons are filled translucently and outlined (the shared fill
    :func:`fencesctl.core.contours.fill_polygons`: holes left open, free islands inside
    holes filled, overlapping polygons united).

    Args:
        image: ``(grid.rows, grid.cols, 3)`` RGB picture with +y up (not modified).
        fences: the set, in the frame of ``grid``.
        grid: the grid the picture shows.
        vertex_radius_px: radius of the vertex dots, pixels.
        fill_alpha: opacity of the free-space fill.

    Returns:
        A new picture.
    """
    out = np.ascontiguousarray(image.copy())
    if out.shape[:2] != grid.shape:
        msg = f"draw_fences: picture of shape {out.shape[:2]} for a grid of {grid.shape}"
        raise OutputError(msg)
    if fences.n_vertices == 0:
        return out
    px = _pixels(grid, fences.coords)
    fx = _fixed(px)
    is_free = (fences.kind == ContourKind.POLYGON) & (fences.contour_class == ContourClass.FREE_SPACE)
    rings = np.split(fx, fences.offsets[1:-1])
    outer = [rings[i] for i in np.flatnonzero(is_free & (fences.parent_id < 0))]
    holes = [rings[i] for i in np.flatnonzero(is_free & (fences.parent_id >= 0))]
    if outer:
        group, _ = polygon_groups(fences.contour_id, fences.parent_id, NO_PARENT)
        group = np.where(is_free, group, -1)
        mask = fill_polygons(grid.shape, fx / (1 << _SHIFT), fences.offsets, group, shift=_SHIFT, line_type=cv2.LINE_AA)
        a = (mask.astype(np.float64) / 255.0 * fill_alpha)[..., None]
        out = np.rint(out * (1.0 - a) + np.asarray(CYAN, dtype=np.float64) * a).astype(np.uint8)
        cv2.polylines(out, outer + holes, True, CYAN, 1, lineType=cv2.LINE_AA, shift=_SHIFT)
    start, end, contour = segments(fences)
    line = fences.kind[contour] == ContourKind.POLYLINE
    if np.any(line):
        s, e = start[line], end[line]
        sigma = 0.5 * (fences.sigma_m[s] + fences.sigma_m[e])
        widest = min(32767, grid.rows + grid.cols)  # OpenCV's limit; wider covers the picture anyway
        wide = np.nan_to_num(2.0 * sigma / grid.resolution_m, nan=2.0, posinf=widest)
        width = np.clip(np.rint(wide), 2, widest).astype(np.int64)
        pairs = np.stack([fx[s], fx[e]], axis=1)
        for w in np.unique(width):  # one call per distinct width, not per segment
            cv2.polylines(out, list(pairs[width == w]), False, RED, int(w), lineType=cv2.LINE_AA, shift=_SHIFT)
    _dots(out, px, vertex_radius_px, YELLOW)
    return out


def _dots(image: Image, px: NDArray[np.float64], radius: int, colour: tuple[int, int, int]) -> None:
    """Paint filled discs of ``radius`` pixels at ``px`` (vectorised stamping)."""
    r = max(0, int(radius))
    px = px[np.all(np.abs(px) < 1e12, axis=1)]  # NaN or absurdly far vertices are off the picture anyway
    dy, dx = np.mgrid[-r : r + 1, -r : r + 1]
    disc = dx**2 + dy**2 <= r * r + r
    ox, oy = dx[disc], dy[disc]
    cx = np.rint(px[:, 0]).astype(np.int64)[:, None] + ox[None, :]
    cy = np.rint(px[:, 1]).astype(np.int64)[:, None] + oy[None, :]
    ok = (cx >= 0) & (cx < image.shape[1]) & (cy >= 0) & (cy < image.shape[0])
    image[cy[ok], cx[ok]] = colour


def _nice_step(span_m: float, target_ticks: int = 6) -> float:
    raw = span_m / max(target_ticks, 1)
    power = 10.0 ** math.floor(math.log10(raw))
    for mult in (1.0, 2.0, 5.0, 10.0):
        if mult * power >= raw:
            return mult * power
    return 10.0 * power


def add_axes(image: Image, grid: GridSpec, *, tick_m: float | None = None, title: str = "") -> Image:
    """Frame a +y-up picture of ``grid`` with x/y ticks and labels in metres (and a title).

    Args:
        image: ``(grid.rows, grid.cols, 3)`` picture.
        grid: the grid it shows.
        tick_m: tick spacing; ``None`` picks 1, 2 or 5 times a power of ten (~6 ticks).
        title: optional text above the picture.

    Returns:
        A larger picture: margins of 64 px left, 40 px below, 28 px above, 16 px right.
    """
    left, bottom, top, right = 64, 40, 28, 16
    h, w = image.shape[:2]
    out = np.full((h + top + bottom, w + left + right, 3), 255, dtype=np.uint8)
    out[top : top + h, left : left + w] = image
    x0, x1, y0, y1 = grid.extent_m
    step = tick_m or _nice_step(max(x1 - x0, y1 - y0))
    font, scale, ink = cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0)
    cv2.rectangle(out, (left - 1, top - 1), (left + w, top + h), ink, 1)
    for value in np.arange(math.ceil(x0 / step) * step, x1 + 1e-9, step):
        u = left + (value - x0) / grid.resolution_m
        ui = round(u)
        cv2.line(out, (ui, top + h), (ui, top + h + 5), ink, 1)
        text = f"{value:g}"
        (tw, th), _ = cv2.getTextSize(text, font, scale, 1)
        cv2.putText(out, text, (ui - tw // 2, top + h + 8 + th), font, scale, ink, 1, cv2.LINE_AA)
    for value in np.arange(math.ceil(y0 / step) * step, y1 + 1e-9, step):
        v = top + h - (value - y0) / grid.resolution_m
        vi = round(v)
        cv2.line(out, (left - 6, vi), (left - 1, vi), ink, 1)
        text = f"{value:g}"
        (tw, th), _ = cv2.getTextSize(text, font, scale, 1)
        cv2.putText(out, text, (left - 9 - tw, vi + th // 2), font, scale, ink, 1, cv2.LINE_AA)
    cv2.putText(out, "x [m]", (left + w - 40, top + h + 34), font, scale, ink, 1, cv2.LINE_AA)
    cv2.putText(out, "y [m]", (4, top - 10), font, scale, ink, 1, cv2.LINE_AA)
    if title:
        cv2.putText(out, title, (left, top - 10), font, 0.45, ink, 1, cv2.LINE_AA)
    return out


def reading_picture(
    model: SensorModel[Any],
    reading: Any,
    *,
    source: str = "sensor",
    grid: GridSpec | None = None,
    resolution_m: float | None = None,
    fences: bool = True,
    axes: bool = True,
    title: str = "",
) -> Image:
    """One reading as in the paper: its certainty field, optionally with its Fences and axes.

    Args:
        model: the sensor model.
        reading: a reading the model accepts.
        source: ``source`` of the Fences drawn.
        grid: the view; ``None`` covers the field of view and the Fences.
        resolution_m: cell size when ``grid`` is ``None``.
        fences: draw the reading's Fences over the field (fig. 8) or show the field alone (figs. 6/7).
        axes: frame the picture with ticks in metres.
        title: text above the picture (with ``axes``).

    Returns:
        RGB ``uint8`` picture with +y up.
    """
    converted = model.convert(reading, source=source)
    if grid is None:
        pts = np.concatenate([model.field_of_view(reading), converted.coords, np.zeros((1, 2))])
        grid = view_grid(pts, resolution_m=resolution_m)
    picture = field_image(model, reading, grid)
    fov = model.field_of_view(reading)
    if fov.shape[0] >= 3:
        cv2.polylines(picture, [_fixed(_pixels(grid, fov))], True, GREY, 1, lineType=cv2.LINE_AA, shift=_SHIFT)
    if fences:
        picture = draw_fences(picture, converted, grid)
    if axes:
        picture = add_axes(picture, grid, title=title)
    return picture


def encode_png(image: Image) -> bytes:
    """PNG bytes of an RGB ``uint8`` picture (no file is written)."""
    img = np.asarray(image)
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
        msg = f"encode_png: expected an (H, W, 3) uint8 picture, got {img.shape} {img.dtype}"
        raise OutputError(msg)
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(img[..., ::-1]))
    if not ok:
        msg = "encode_png: OpenCV could not encode the picture"
        raise OutputError(msg)
    return bytes(buf.tobytes())
