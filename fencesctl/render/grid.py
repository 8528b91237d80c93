"""Picture of an occupancy grid with its fused Fences drawn over it (paper Fig. 9).

The grid is shown in grey levels ``255 (1 - P)``: white is free, black occupied, mid grey
(``P = 0.5``, or a cell outside ``observed``) unknown. The picture has ``+y`` up and ``+x`` to the
right: picture rows ``(rows - 1 - r) * scale .. (rows - r) * scale - 1`` show grid row ``r``.
Fences are drawn as in the paper's figure: translucent cyan free space (the shared fill
:func:`fencesctl.core.contours.fill_polygons`: holes stay open, free islands inside holes are
filled again, overlapping polygons unite) with a cyan outline, red obstacle polylines ``2 sigma_m`` wide (at least two pixels;
one ``cv2.polylines`` call per distinct width), and yellow vertex dots (stamped at once).
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from fencesctl.core.contours import fill_polygons, polygon_groups
from fencesctl.core.errors import OutputError
from fencesctl.core.fences import NO_PARENT, ContourClass, ContourKind, Fences
from fencesctl.core.grid import GridSpec
from fencesctl.core.interpolation import segments

MAX_AUTO_SIDE_PX = 2048
"""Automatic scale: the largest integer scale whose longer picture side stays within this."""
MAX_PIXELS = 64_000_000
"""Largest picture (H x W) :func:`render_grid` will allocate."""
UNKNOWN_GREY = 128
"""Grey level of unknown / unobserved cells."""
CYAN = (0, 230, 230)
RED = (235, 30, 30)
YELLOW = (255, 230, 0)
SHIFT_BITS = 4
"""Fixed-point fractional bits of the sub-pixel coordinates handed to OpenCV drawing."""


def picture_pixels(spec: GridSpec, scale: int, points_m: ArrayLike) -> NDArray[np.float64]:
    """Metres -> continuous picture pixels ``(x right, y down)``, pixel centres on integers.

    Cell ``[r, c]`` covers pixels ``x in [c k, (c + 1) k)`` and ``y in [(rows - 1 - r) k, (rows - r) k)``
    for ``k = scale``; a point on a cell edge maps to the edge between the pixels.
    """
    cell = spec.to_cell_coords(points_m)
    return np.column_stack([(cell[:, 0] + 0.5) * scale - 0.5, (spec.rows - 0.5 - cell[:, 1]) * scale - 0.5])


def draw_fences_on_grid(
    image: NDArray[np.uint8], fences: Fences, spec: GridSpec, scale: int, *, vertex_radius_px: int, fill_alpha: float
) -> NDArray[np.uint8]:
    """Draw Fences over a +y-up picture of ``spec`` at ``scale`` pixels per cell (new array)."""
    out = np.ascontiguousarray(image.copy())
    px = picture_pixels(spec, scale, fences.coords)
    fixed = np.rint(px * (1 << SHIFT_BITS)).astype(np.int32)
    rings = np.split(fixed, fences.offsets[1:-1])
    free = (fences.kind == ContourKind.POLYGON) & (fences.contour_class == ContourClass.FREE_SPACE)
    free_rings = [rings[i] for i in np.flatnonzero(free)]
    if free_rings:
        group, _ = polygon_groups(fences.contour_id, fences.parent_id, NO_PARENT)
        group = np.where(free, group, -1)
        mask = fill_polygons(out.shape[:2], fixed / (1 << SHIFT_BITS), fences.offsets, group, shift=SHIFT_BITS)
        tint = np.empty_like(out)
        tint[...] = np.asarray(CYAN, dtype=np.uint8)
        blended = cv2.addWeighted(out, 1.0 - fill_alpha, tint, fill_alpha, 0.0)
        out = np.asarray(cv2.copyTo(blended, mask, out), dtype=np.uint8)
        cv2.polylines(out, free_rings, True, CYAN, 1, lineType=cv2.LINE_AA, shift=SHIFT_BITS)
    start, end, contour = segments(fences)
    line = fences.kind[contour] == ContourKind.POLYLINE
    if np.any(line):
        s, e = start[line], end[line]
        sigma_m = 0.5 * (fences.sigma_m[s] + fences.sigma_m[e])
        # A non-finite or huge sigma (a flat plateau of occupancy) is drawn as wide as the picture:
        # OpenCV takes at most 32767 px and an int.
        widest = min(32767, out.shape[0] + out.shape[1])
        wide = np.nan_to_num(2.0 * sigma_m * scale / spec.resolution_m, nan=2.0, posinf=widest)
        width = np.clip(np.rint(wide), 2, widest).astype(np.int64)
        pairs = np.stack([fixed[s], fixed[e]], axis=1)
        for w in np.unique(width):  # one call per distinct width, not per segment
            cv2.polylines(out, list(pairs[width == w]), False, RED, int(w), lineType=cv2.LINE_AA, shift=SHIFT_BITS)
    if vertex_radius_px >= 0 and fences.n_vertices:
        r = int(vertex_radius_px)
        dy, dx = np.nonzero(cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))
        ix = np.rint(px).astype(np.int64)
        xs = (ix[:, 0, None] + (dx - r)[None, :]).ravel()
        ys = (ix[:, 1, None] + (dy - r)[None, :]).ravel()
        ok = (xs >= 0) & (xs < out.shape[1]) & (ys >= 0) & (ys < out.shape[0])
        out[ys[ok], xs[ok]] = YELLOW
    return out


def _auto_scale(spec: GridSpec) -> int:
    side = max(spec.rows, spec.cols, 1)
    return max(1, MAX_AUTO_SIDE_PX // side)


def nice_length_m(span_m: float) -> float:
    """A length of 1, 2 or 5 times a power of ten, at most ``span_m`` (for scale bars)."""
    if not span_m > 0:
        return 0.0
    power = 10.0 ** math.floor(math.log10(span_m))
    return max(m * power for m in (1.0, 2.0, 5.0) if m * power <= span_m * (1 + 1e-9))


def _scale_bar(image: NDArray[np.uint8], pixels_per_m: float) -> None:
    """Draw a scale bar of a round length (about a fifth of the width) bottom left, in place."""
    h, w = image.shape[:2]
    length_m = nice_length_m(0.2 * w / pixels_per_m)
    length_px = round(length_m * pixels_per_m)
    if length_px < 4 or h < 24:
        return
    x0, y1 = 10, h - 10
    y0 = y1 - 6
    cv2.rectangle(image, (x0 - 1, y0 - 1), (x0 + length_px, y1 + 1), (0, 0, 0), -1)
    cv2.rectangle(image, (x0, y0), (x0 + length_px - 1, y1), (255, 255, 255), -1)
    text = f"{length_m:g} m"
    font = cv2.FONT_HERSHEY_SIMPLEX
    cv2.putText(image, text, (x0, y0 - 5), font, 0.45, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(image, text, (x0, y0 - 5), font, 0.45, (255, 255, 255), 1, cv2.LINE_AA)


def grid_grey(prob: ArrayLike, observed: ArrayLike | None = None) -> NDArray[np.uint8]:
    """``(rows, cols)`` grey levels ``255 (1 - P)`` in grid orientation, unobserved mid grey."""
    p = np.clip(np.nan_to_num(np.asarray(prob, dtype=np.float64), nan=0.5), 0.0, 1.0)
    grey = np.rint(255.0 * (1.0 - p)).astype(np.uint8)
    if observed is not None:
        grey[~np.asarray(observed, dtype=bool)] = UNKNOWN_GREY
    return grey


def render_grid(
    prob: ArrayLike,
    spec: GridSpec,
    fences: Fences | None = None,
    *,
    observed: ArrayLike | None = None,
    scale: int | None = None,
    scale_bar: bool = True,
    vertex_radius_px: int | None = None,
) -> NDArray[np.uint8]:
    """Fig. 9 picture: the grid in grey with fused Fences over it, ``+y`` up.

    Args:
        prob: ``(rows, cols)`` occupancy probabilities on ``spec`` (row along +y).
        spec: the grid's geometry; ``fences`` must be in its frame.
        fences: optional Fences set to draw over the grid.
        observed: optional ``(rows, cols)`` bool mask; unobserved cells are mid grey.
        scale: pixels per cell (integer >= 1); ``None`` picks the largest scale whose longer
            side stays within :data:`MAX_AUTO_SIDE_PX` (at least 1).
        scale_bar: draw a scale bar in metres at the bottom left.
        vertex_radius_px: radius of the vertex dots; ``None`` means ``1 + scale // 3``.

    Returns:
        ``(rows * scale, cols * scale, 3)`` RGB ``uint8`` picture.

    Raises:
        OutputError: on a shape mismatch, a bad scale, or a picture above :data:`MAX_PIXELS`.
    """
    grey = grid_grey(prob, observed)
    if grey.shape != spec.shape:
        msg = f"render_grid: grid of shape {grey.shape}, GridSpec says {spec.shape}"
        raise OutputError(msg)
    k = _auto_scale(spec) if scale is None else scale
    if isinstance(k, bool) or not isinstance(k, int) or k < 1:
        msg = f"render_grid: scale must be an integer >= 1, got {scale!r}"
        raise OutputError(msg)
    if spec.rows * spec.cols * k * k > MAX_PIXELS or spec.rows == 0 or spec.cols == 0:
        msg = f"render_grid: a {spec.rows * k} x {spec.cols * k} picture is empty or above {MAX_PIXELS} pixels"
        raise OutputError(msg)
    picture = np.ascontiguousarray(np.flipud(grey))
    if k > 1:
        picture = np.asarray(
            cv2.resize(picture, (spec.cols * k, spec.rows * k), interpolation=cv2.INTER_NEAREST), dtype=np.uint8
        )
    image = np.asarray(cv2.cvtColor(picture, cv2.COLOR_GRAY2RGB), dtype=np.uint8)
    if fences is not None and fences.n_vertices:
        radius = 1 + k // 3 if vertex_radius_px is None else vertex_radius_px
        image = draw_fences_on_grid(image, fences, spec, k, vertex_radius_px=radius, fill_alpha=0.35)
    if scale_bar:
        _scale_bar(image, k / spec.resolution_m)
    return image
