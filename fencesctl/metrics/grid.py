"""Fences against the grid they were extracted from, and the sizes of both.

``grid_metrics`` answers "how faithfully do the extracted Fences represent the grid?"
(paper Fig. 10 run backwards):

* free space: the free-space polygons are filled again on the grid's cells with
  ``cv2.fillPoly`` and compared with the thresholded grid ``P < p_free``. OpenCV's fill rule
  marks a cell when its centre lies inside the polygon or within half a cell of its outline
  (cells the outline passes through). That is the rule under which ``cv2.findContours`` output
  (rings through the centres of the boundary cells) fills back to exactly the same cells;
  rings drawn along cell *edges* gain at most one row/column of cells on the tied sides.
* obstacles: points sampled along the obstacle contours (every half cell, ``sigma_m``
  interpolated) against the centres of the cells with ``P > p_occupied``, both ways.

Grid convention: :mod:`fencesctl.core.grid` (``[row, col]``, row along +y, cell centres at
``origin + (index + 0.5) * resolution_m``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from fencesctl.core.contours import fill_polygons, polygon_groups
from fencesctl.core.errors import FencesValidationError, PipelineConfigError
from fencesctl.core.fences import NO_PARENT, ContourClass, ContourKind, Fences
from fencesctl.core.grid import GridSpec, check_probabilities
from fencesctl.metrics.geometry import obstacle_samples, path_distance, weighted_mean

_FILL_SHIFT = 8
"""Fractional bits of the sub-cell vertex positions given to ``cv2.fillPoly``."""

_NAN = float("nan")


def fences_nbytes(fences: Fences) -> int:
    """Bytes of a Fences set's columnar arrays as serialised (no container overhead).

    Counted per vertex: ``x_m, y_m, sigma_m, existence`` as float64 (32 B) and the label as
    one byte; per contour: ``contour_id`` and ``parent_id`` int64, ``kind`` and
    ``contour_class`` one byte each (18 B); plus the ``K + 1`` int64 offsets. In total
    ``33 N + 26 K + 8`` bytes for ``N`` vertices and ``K`` contours. Stamp, frame and source
    are a constant per set and are not counted.
    """
    n, k = fences.n_vertices, fences.n_contours
    per_vertex = 4 * 8 + 1
    per_contour = 2 * 8 + 2 * 1
    return per_vertex * n + per_contour * k + 8 * (k + 1)


def grid_nbytes(shape: int | Sequence[int], dtype_bytes: int = 4) -> int:
    """Bytes of a dense grid of ``shape`` (or of that many cells) at ``dtype_bytes`` per cell."""
    cells = math.prod([shape] if isinstance(shape, int) else list(shape))
    return int(cells) * int(dtype_bytes)


@dataclass(frozen=True)
class GridMetrics:
    """Result of :func:`grid_metrics`.

    Args:
        free_iou_vs_grid: ``|R ∩ G| / |R ∪ G|`` in cells, ``R`` the refilled free polygons,
            ``G`` the cells with ``P < p_free`` (NaN if both are empty).
        free_precision_vs_grid: ``|R ∩ G| / |R|`` (NaN if ``R`` is empty).
        free_recall_vs_grid: ``|R ∩ G| / |G|`` (NaN if ``G`` is empty).
        obstacle_chamfer_vs_grid_m: ½ (mean distance from contour samples to the nearest
            occupied cell centre + mean distance from occupied cell centres to the nearest
            contour), metres; contour samples are weighted by arc length, cells equally.
        obstacle_hausdorff_vs_grid_m: the larger of both directed maxima, metres.
        obstacle_coverage_vs_grid: share of occupied cells whose centre is within
            ``resolution_m + sigma_m`` of a contour (sigma at one of the nearest samples).
        n_cells_free: number of cells with ``P < p_free`` (and observed).
        n_cells_occupied: number of cells with ``P > p_occupied`` (and observed).
        fences_bytes: :func:`fences_nbytes` of the Fences.
        grid_bytes: :func:`grid_nbytes` of the grid.
        size_ratio: ``fences_bytes / grid_bytes``.
    """

    free_iou_vs_grid: float
    free_precision_vs_grid: float
    free_recall_vs_grid: float
    obstacle_chamfer_vs_grid_m: float
    obstacle_hausdorff_vs_grid_m: float
    obstacle_coverage_vs_grid: float
    n_cells_free: int
    n_cells_occupied: int
    fences_bytes: int
    grid_bytes: int
    size_ratio: float

    def as_dict(self) -> dict[str, float]:
        """Plain ``{key: value}`` (JSON/Parquet ready)."""
        return dict(asdict(self))


def rasterise_free_space(fences: Fences, spec: GridSpec) -> NDArray[np.bool_]:
    """Cells of ``spec`` covered by the free-space polygons of ``fences`` (holes cut).

    The shared fill :func:`fencesctl.core.contours.fill_polygons` under its hole rule: each
    outer polygon with its holes is filled on the window of cells it spans (see the module
    docstring for which cells count), polygons are OR-ed, so overlapping polygons do not
    cancel, and a free island inside a hole is free. Vertices are placed with
    ``_FILL_SHIFT`` fractional bits.

    Returns:
        ``(rows, cols)`` boolean mask on ``spec``.
    """
    keep = (fences.kind == ContourKind.POLYGON) & (fences.contour_class == ContourClass.FREE_SPACE)
    free = fences.select(keep)
    if free.n_contours == 0 or spec.rows == 0 or spec.cols == 0:
        return np.zeros(spec.shape, dtype=bool)
    # far-away vertices are pulled in to the fixed-point range: such a polygon covers the grid
    limit = float(np.iinfo(np.int32).max // 4) / float(1 << _FILL_SHIFT)
    cells = np.clip(spec.to_cell_coords(free.coords), -limit, limit)
    group, _ = polygon_groups(free.contour_id, free.parent_id, NO_PARENT)
    return fill_polygons(spec.shape, cells, free.offsets, group, shift=_FILL_SHIFT) > 0


def _check_inputs(
    prob: NDArray[np.floating], spec: GridSpec, p_free: float, p_occupied: float, observed: NDArray[np.bool_] | None
) -> None:
    if prob.shape != spec.shape:
        msg = f"grid_metrics: probability grid of shape {prob.shape} does not match the GridSpec {spec.shape}"
        raise FencesValidationError(msg)
    if observed is not None and observed.shape != spec.shape:
        msg = f"grid_metrics: observed mask of shape {observed.shape} does not match the GridSpec {spec.shape}"
        raise FencesValidationError(msg)
    check_probabilities(prob, "grid_metrics")  # the check extract makes: a NaN grid has no metrics
    if not (0.0 <= p_free < 0.5):
        msg = f"grid_metrics: p_free must satisfy 0 <= p_free < 0.5 (paper Fig. 10), got {p_free!r}"
        raise PipelineConfigError(msg)
    if not (0.5 < p_occupied <= 1.0):
        msg = f"grid_metrics: p_occupied must satisfy 0.5 < p_occupied <= 1 (paper Fig. 10), got {p_occupied!r}"
        raise PipelineConfigError(msg)


def grid_metrics(
    fences: Fences,
    prob: ArrayLike,
    spec: GridSpec,
    *,
    p_free: float,
    p_occupied: float,
    observed: ArrayLike | None = None,
    grid_dtype_bytes: int | None = None,
) -> GridMetrics:
    """Agreement between extracted Fences and the occupancy grid they came from.

    Args:
        fences: Fences in ``spec.frame_id`` (usually extracted from ``prob``).
        prob: ``(rows, cols)`` occupancy probabilities ``P(occ)`` in ``[0, 1]`` on ``spec``; a
            grid holding NaN, inf or other values is refused, as extraction refuses it.
        spec: placement of ``prob``.
        p_free: free-space bound of the extraction, ``0 <= p_free < 0.5``.
        p_occupied: obstacle bound of the extraction, ``0.5 < p_occupied <= 1``.
        observed: optional ``(rows, cols)`` mask of observed cells; cells outside it are left
            out of every comparison (in the grid and in the refilled Fences).
        grid_dtype_bytes: bytes per cell for ``grid_bytes``; default the dtype of ``prob``.

    Returns:
        The metrics (see :class:`GridMetrics`).

    Raises:
        FencesValidationError: if shapes or frames disagree, or ``prob`` holds a value that is
            not a probability (:func:`~fencesctl.core.grid.check_probabilities`).
        PipelineConfigError: if the thresholds are outside the ranges of paper Fig. 10.
    """
    p = np.asarray(prob)
    seen = None if observed is None else np.asarray(observed, dtype=bool)
    _check_inputs(p, spec, p_free, p_occupied, seen)
    if fences.frame_id and spec.frame_id and fences.frame_id != spec.frame_id:
        msg = f"grid_metrics: Fences (source {fences.source!r}) in frame {fences.frame_id!r}, grid in {spec.frame_id!r}"
        raise FencesValidationError(msg)
    grid_free = p < p_free
    grid_occupied = p > p_occupied
    refilled = rasterise_free_space(fences, spec)
    if seen is not None:
        grid_free &= seen
        grid_occupied &= seen
        refilled &= seen
    both = int(np.count_nonzero(refilled & grid_free))
    n_refilled = int(np.count_nonzero(refilled))
    n_free = int(np.count_nonzero(grid_free))
    either = n_refilled + n_free - both

    def ratio(a: int, b: int) -> float:
        return a / b if b > 0 else _NAN

    rows, cols = np.nonzero(grid_occupied)
    centres = spec.cell_centres(rows, cols)
    samples = obstacle_samples(fences, 0.5 * spec.resolution_m)
    chamfer = hausdorff = coverage = _NAN
    if centres.shape[0] and samples.size:
        # occupied cells lie up to a few cells off the medial polyline: start with more neighbours
        cell_to_line, nearest = path_distance(centres, samples, k=8)
        line_to_cell, _ = cKDTree(centres).query(samples.points)
        chamfer = 0.5 * (weighted_mean(np.asarray(line_to_cell), samples.weights) + float(cell_to_line.mean()))
        hausdorff = float(max(cell_to_line.max(), line_to_cell.max()))
        # within one cell plus the sigma of the nearest sample, or of any of the k nearest
        reach = spec.resolution_m + samples.sigma_m[nearest]
        near = np.hypot(*np.moveaxis(centres[:, None, :] - samples.points[nearest], -1, 0))
        covered = (cell_to_line <= reach[:, 0]) | (near <= reach).any(axis=1)
        coverage = float(np.count_nonzero(covered)) / centres.shape[0]
    elif centres.shape[0]:
        coverage = 0.0

    fences_bytes = fences_nbytes(fences)
    grid_bytes = grid_nbytes(p.shape, p.dtype.itemsize if grid_dtype_bytes is None else grid_dtype_bytes)
    return GridMetrics(
        free_iou_vs_grid=ratio(both, either),
        free_precision_vs_grid=ratio(both, n_refilled),
        free_recall_vs_grid=ratio(both, n_free),
        obstacle_chamfer_vs_grid_m=float(chamfer),
        obstacle_hausdorff_vs_grid_m=hausdorff,
        obstacle_coverage_vs_grid=coverage,
        n_cells_free=n_free,
        n_cells_occupied=int(centres.shape[0]),
        fences_bytes=fences_bytes,
        grid_bytes=grid_bytes,
        size_ratio=fences_bytes / grid_bytes if grid_bytes else _NAN,
    )
