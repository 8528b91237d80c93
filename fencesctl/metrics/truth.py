"""Fences against ground truth: free-space overlap, false free space, boundary error, sigma calibration.

Definitions (all areas in m², lengths in metres, everything in the truth's frame):

* ``F`` - the extracted free space: union of the free-space polygons of the Fences (holes cut).
* ``O`` - the true obstacles: union of ``truth.obstacles``.
* ``V`` - the observable region: union of ``truth.observable`` (what the sensors could see
  over the whole log, cut at the first true surface, so it does not enter obstacles).
* **truly free (observed)** ``T = V - O``. ``free_iou = |F ∩ T| / |F ∪ T|``,
  ``free_precision = |F ∩ T| / |F|``, ``free_recall = |F ∩ T| / |T|``.
* **false free space** ``false_free_m2 = |F ∩ O|``: area marked free that is truly occupied,
  wherever it lies (observed or not): the safety metric.
* **observed occupied** ``O ∩ grow(V, tolerance_m)``: the skin of every obstacle within
  ``tolerance_m`` of the observable region. Because ``V`` stops at the surface, growing it
  counts the first ``tolerance_m`` of a wall seen from outside as observed; the wall's far
  interior is not. ``false_free_ratio = false_free_m2 / |observed occupied|``; it is ``0`` when
  there is no false free space, ``inf`` when there is some but nothing occupied was observed,
  and it can exceed 1 if free space reaches deeper than ``tolerance_m`` into obstacles.
* **observed true boundary** ``B = boundary(O) ∩ grow(V, observed_margin_m)``: the parts of the
  obstacle outlines within a small margin of the observable region (the margin absorbs the
  round-off between ``V``'s edge and the outline it was cut at; keep it below the thickness
  of the thinnest obstacle so that unseen back faces stay out).
* **low obstacles** (``truth.low``: kerbs, wheel stops, under the LiDAR plane) belong to the
  observed true boundary only within ``V_low = truth.observable_low`` (the ultrasonic lobes),
  not wherever ``V`` reaches them: the LiDAR plane passes over them, so a LiDAR fan over a kerb
  saw no kerb and ``completeness`` must not be charged for it. Their part of ``B`` (the outline
  pieces within 1 µm of a low obstacle) is cut by ``grow(V_low, observed_margin_m)``. Without
  ``observable_low`` (older truths) or low flags, ``V`` is used. False free space and observed
  occupied are unchanged: free space claimed over a kerb is false wherever it lies.
* **dark obstacles** (``truth.lidar_returns`` False: the paper's non-returning objects) are
  treated like low ones for ``B``: a LiDAR ray that reaches a dark car returns nothing, so only
  the ultrasonic lobes can observe its outline. Their outline counts only within ``V_low``
  (``low_completeness`` stays the low obstacles' alone); ``dark_false_free_m2`` below still
  charges any free space claimed inside them.
* **extracted obstacle paths** ``E``: all contours of class obstacle, sampled with
  :func:`fencesctl.core.interpolation.resample` (``sigma_m`` interpolated linearly).

Boundary errors use points sampled at most ``sample_step_m`` apart along ``B`` and ``E`` and
the distance from each sample to the other *continuous* path
(:func:`fencesctl.metrics.geometry.path_distance`). Means and shares are weighted by the arc
length each sample stands for:

* ``chamfer_m`` = ½ (mean over E of d(e, B) + mean over B of d(b, E));
* ``hausdorff_m`` = max of both directed maxima;
* ``completeness`` = share of the length of ``B`` within ``tolerance_m`` of ``E``;
* ``sigma_within_1`` / ``sigma_within_2`` = share of the length of ``E`` whose distance to ``B``
  is at most 1 / 2 times the interpolated ``sigma_m`` (for a well calibrated Gaussian
  perpendicular error about 68 % / 95 %);
* ``low_completeness`` = ``completeness`` of the low obstacles' part of ``B`` alone (the kerbs:
  found only if ultrasonic evidence survives the LiDAR's free space); NaN without low obstacles;
* ``dark_false_free_m2`` = the part of ``false_free_m2`` inside obstacles that return no laser
  light (``truth.lidar_returns`` False: the paper's dark objects, cleared by no-return beams).

Distances are exact (to the piecewise-linear sampled paths); means and shares are trapezoid
sums over the samples, so a share is accurate to about half a sample piece per place where
the condition changes along the path, and a mean to about ``sample_step_m**2`` per metre.
Counts: ``n_free_polygons`` = outer free-space polygons (holes not counted),
``n_obstacle_polylines`` = obstacle contours, ``fences_vertices`` = all vertices;
``fences_bytes`` is :func:`fencesctl.metrics.grid.fences_nbytes`.

Undefined values (no extracted free space for precision, no observed boundary, no obstacle
contours) are NaN; :mod:`fencesctl.metrics.thresholds` treats NaN as a failed condition.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import shapely

from fencesctl.core.errors import FencesValidationError
from fencesctl.core.fences import ContourClass, ContourKind, Fences
from fencesctl.core.truth import GroundTruth
from fencesctl.metrics.geometry import (
    free_space_geometry,
    line_samples,
    obstacle_samples,
    path_distance,
    polygon_set_geometry,
    weighted_mean,
)
from fencesctl.metrics.grid import fences_nbytes, grid_nbytes

_NAN = float("nan")


def _ratio(numerator: float, denominator: float) -> float:
    return numerator / denominator if denominator > 0.0 else _NAN


@dataclass(frozen=True)
class TruthMetrics:
    """Result of :func:`truth_metrics`; see the module docstring for each definition.

    Areas in m², lengths in metres, ratios and shares in ``[0, 1]`` (``false_free_ratio``
    may exceed 1), NaN where undefined. ``grid_bytes`` and ``size_ratio`` are ``None`` when no
    grid size was given.
    """

    free_iou: float
    free_precision: float
    free_recall: float
    false_free_m2: float
    false_free_ratio: float
    extracted_free_m2: float
    truly_free_m2: float
    observed_occupied_m2: float
    chamfer_m: float
    hausdorff_m: float
    completeness: float
    sigma_within_1: float
    sigma_within_2: float
    observed_boundary_m: float
    extracted_obstacle_m: float
    n_free_polygons: int
    n_obstacle_polylines: int
    fences_vertices: int
    fences_bytes: int
    grid_bytes: int | None = None
    size_ratio: float | None = None
    dark_false_free_m2: float = 0.0
    low_completeness: float = _NAN

    def as_dict(self) -> dict[str, float]:
        """Plain ``{key: value}`` (JSON/Parquet ready); ``None`` entries are left out."""
        return {k: (float(v) if isinstance(v, float) else v) for k, v in asdict(self).items() if v is not None}


def _check_frames(fences: Fences, truth: GroundTruth) -> None:
    if fences.frame_id and truth.frame_id and fences.frame_id != truth.frame_id:
        msg = (
            f"truth_metrics: Fences (source {fences.source!r}) are in frame {fences.frame_id!r} "
            f"but the ground truth ({truth.world!r}) is in frame {truth.frame_id!r}"
        )
        raise FencesValidationError(msg)


def truth_metrics(
    fences: Fences,
    truth: GroundTruth,
    *,
    tolerance_m: float = 0.2,
    sample_step_m: float = 0.05,
    observed_margin_m: float = 0.05,
    grid_cells: int | None = None,
    grid_dtype_bytes: int = 4,
) -> TruthMetrics:
    """Compare a Fences set with the ground truth of its world (DESIGN.md "Metrics").

    Args:
        fences: the Fences to score, in ``truth.frame_id`` (usually the fused set).
        truth: obstacles and observable region of the simulated world.
        tolerance_m: distance within which an extracted obstacle counts as covering the true
            boundary (``completeness``) and depth of the observed obstacle skin
            (``false_free_ratio``), metres.
        sample_step_m: largest spacing of boundary samples, metres.
        observed_margin_m: growth of the observable region when selecting the observed true
            boundary, metres.
        grid_cells: number of cells of the grid these Fences stand in for; gives
            ``grid_bytes`` and ``size_ratio = fences_bytes / grid_bytes``.
        grid_dtype_bytes: bytes per grid cell for ``grid_bytes``.

    Returns:
        The metrics; see the module docstring for the definitions.

    Raises:
        FencesValidationError: if the frames differ or a length parameter is not positive.
    """
    for name, value in (("tolerance_m", tolerance_m), ("sample_step_m", sample_step_m)):
        if not (math.isfinite(value) and value > 0):
            msg = f"truth_metrics: {name} must be finite and > 0, got {value!r}"
            raise FencesValidationError(msg)
    if not (math.isfinite(observed_margin_m) and observed_margin_m >= 0):
        msg = f"truth_metrics: observed_margin_m must be finite and >= 0, got {observed_margin_m!r}"
        raise FencesValidationError(msg)
    _check_frames(fences, truth)

    free = free_space_geometry(fences)
    obstacles = polygon_set_geometry(truth.obstacles)
    observable = polygon_set_geometry(truth.observable)
    truly_free = shapely.difference(observable, obstacles)

    extracted_free_m2 = float(shapely.area(free))
    truly_free_m2 = float(shapely.area(truly_free))
    overlap_m2 = float(shapely.area(shapely.intersection(free, truly_free)))
    union_m2 = extracted_free_m2 + truly_free_m2 - overlap_m2
    false_free_m2 = float(shapely.area(shapely.intersection(free, obstacles)))
    low = truth.low_mask()
    dark = ~truth.lidar_returns_mask()
    # outlines that only the ultrasonic lobes can observe: under the LiDAR plane or returning no light
    lobes_only = low | dark
    low_seen = (
        None if truth.observable_low is None or not lobes_only.any() else polygon_set_geometry(truth.observable_low)
    )
    low_obstacles = None if low_seen is None else polygon_set_geometry(truth.obstacles.select(lobes_only))
    observed_occupied = shapely.intersection(obstacles, shapely.buffer(observable, tolerance_m))
    observed_occupied_m2 = float(shapely.area(observed_occupied))
    if false_free_m2 <= 0.0:
        false_free_ratio = 0.0
    elif observed_occupied_m2 <= 0.0:
        false_free_ratio = math.inf
    else:
        false_free_ratio = false_free_m2 / observed_occupied_m2

    seen_region = shapely.buffer(observable, observed_margin_m) if observed_margin_m > 0 else observable
    outline = shapely.intersection(shapely.boundary(obstacles), seen_region)
    if low_seen is not None:
        low_skin = shapely.buffer(low_obstacles, 1e-6)
        low_region = shapely.buffer(low_seen, observed_margin_m) if observed_margin_m > 0 else low_seen
        outline = shapely.union(
            shapely.difference(outline, low_skin),
            shapely.intersection(shapely.boundary(obstacles), shapely.intersection(low_skin, low_region)),
        )
    boundary = line_samples(outline, sample_step_m)
    extracted = obstacle_samples(fences, sample_step_m)

    chamfer_m = hausdorff_m = completeness = within_1 = within_2 = _NAN
    if boundary.size and extracted.size:
        e_to_b, _ = path_distance(extracted.points, boundary)
        b_to_e, _ = path_distance(boundary.points, extracted)
        chamfer_m = 0.5 * (weighted_mean(e_to_b, extracted.weights) + weighted_mean(b_to_e, boundary.weights))
        hausdorff_m = float(max(e_to_b.max(), b_to_e.max()))
        completeness = weighted_mean((b_to_e <= tolerance_m).astype(np.float64), boundary.weights)
        within_1 = weighted_mean((e_to_b <= extracted.sigma_m).astype(np.float64), extracted.weights)
        within_2 = weighted_mean((e_to_b <= 2.0 * extracted.sigma_m).astype(np.float64), extracted.weights)
    elif boundary.size:
        completeness = 0.0
    dark_false_free_m2 = (
        float(shapely.area(shapely.intersection(free, polygon_set_geometry(truth.obstacles.select(dark)))))
        if dark.any()
        else 0.0
    )
    low_completeness = _NAN
    if low_seen is not None and low.any():
        kerb_skin = shapely.buffer(polygon_set_geometry(truth.obstacles.select(low)), 1e-6)
        low_outline = shapely.intersection(shapely.boundary(obstacles), shapely.intersection(kerb_skin, low_region))
        low_boundary = line_samples(low_outline, sample_step_m)
        if low_boundary.size and extracted.size:
            low_to_e, _ = path_distance(low_boundary.points, extracted)
            low_completeness = weighted_mean((low_to_e <= tolerance_m).astype(np.float64), low_boundary.weights)
        elif low_boundary.size:
            low_completeness = 0.0

    is_free_polygon = (fences.kind == ContourKind.POLYGON) & (fences.contour_class == ContourClass.FREE_SPACE)
    is_outer = fences.parent_id < 0
    fences_bytes = fences_nbytes(fences)
    grid_bytes = None if grid_cells is None else grid_nbytes(grid_cells, grid_dtype_bytes)
    return TruthMetrics(
        free_iou=_ratio(overlap_m2, union_m2),
        free_precision=_ratio(overlap_m2, extracted_free_m2),
        free_recall=_ratio(overlap_m2, truly_free_m2),
        false_free_m2=false_free_m2,
        false_free_ratio=false_free_ratio,
        extracted_free_m2=extracted_free_m2,
        truly_free_m2=truly_free_m2,
        observed_occupied_m2=observed_occupied_m2,
        chamfer_m=float(chamfer_m),
        hausdorff_m=hausdorff_m,
        completeness=float(completeness),
        sigma_within_1=float(within_1),
        sigma_within_2=float(within_2),
        observed_boundary_m=boundary.length_m,
        extracted_obstacle_m=extracted.length_m,
        n_free_polygons=int(np.count_nonzero(is_free_polygon & is_outer)),
        n_obstacle_polylines=int(np.count_nonzero(fences.contour_class == ContourClass.OBSTACLE)),
        fences_vertices=fences.n_vertices,
        fences_bytes=fences_bytes,
        grid_bytes=grid_bytes,
        size_ratio=None if not grid_bytes else fences_bytes / grid_bytes,
        dark_false_free_m2=dark_false_free_m2,
        low_completeness=float(low_completeness),
    )
