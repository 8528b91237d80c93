"""What a coarse set lost against its fine set: free area, obstacle geometry, certainty of position.

:func:`compare_coarse` gives the accuracy side of the error-versus-bytes curve, with the same
geometry as the metrics (:mod:`fencesctl.metrics.geometry`), no ground truth needed:

* ``free_lost_m2 = |F_fine| - |F_coarse|`` and its share of ``|F_fine|`` (F = union of the
  free-space polygons, holes cut); ``free_grown_m2 = |F_coarse - F_fine|`` is 0 for a safe
  coarsening (up to overlay round-off);
* ``obstacle_chamfer_m``: ½ (length-weighted mean distance from the coarse obstacle contours to
  the fine ones + the reverse), ``obstacle_hausdorff_m`` the larger directed maximum;
* ``sigma_mean_m``: length-weighted mean ``sigma_m`` along the coarse obstacle contours;
  ``sigma_growth_m`` the same minus the fine set's (the accuracy moved into the uncertainty);
* ``boundary_obstacle_share``: share of the free-space boundary length labelled obstacle (a
  segment counts by the share of its two ends that are obstacle), and ``fine_...`` of the fine
  set: coarsening may only raise it (field of view turned obstacle, never the reverse);
* ``obstacle_contours``: obstacle contours in the coarse set (joined and absorbed ones go).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import shapely

from fencesctl.coarsening.size import cdr_nbytes
from fencesctl.core.fences import ContourClass, ContourKind, Fences, Label
from fencesctl.core.interpolation import segments
from fencesctl.metrics.geometry import free_space_geometry, obstacle_samples, path_distance, weighted_mean

__all__ = ["CoarseComparison", "compare_coarse"]


@dataclass(frozen=True)
class CoarseComparison:
    """Result of :func:`compare_coarse`; areas m², lengths metres, NaN where undefined."""

    nbytes: int
    fine_nbytes: int
    bytes_share: float
    vertices: int
    fine_vertices: int
    free_m2: float
    fine_free_m2: float
    free_lost_m2: float
    free_lost_share: float
    free_grown_m2: float
    obstacle_chamfer_m: float
    obstacle_hausdorff_m: float
    sigma_mean_m: float
    sigma_growth_m: float
    boundary_obstacle_share: float
    fine_boundary_obstacle_share: float
    obstacle_contours: int
    fine_obstacle_contours: int

    def as_dict(self) -> dict[str, float | int]:
        """Plain ``{key: value}``."""
        return asdict(self)


def _boundary_obstacle_share(fences: Fences) -> float:
    """Share of the free-space boundary length labelled obstacle (NaN without free space)."""
    start, end, contour = segments(fences)
    free = (fences.kind[contour] == ContourKind.POLYGON) & (fences.contour_class[contour] == ContourClass.FREE_SPACE)
    start, end = start[free], end[free]
    length = np.hypot(*(fences.coords[end] - fences.coords[start]).T)
    total = float(length.sum())
    if total <= 0.0:
        return math.nan
    obstacle = (fences.label == Label.OBSTACLE).astype(np.float64)
    return float(np.sum(length * 0.5 * (obstacle[start] + obstacle[end])) / total)


def compare_coarse(fine: Fences, coarse: Fences, *, sample_step_m: float = 0.05) -> CoarseComparison:
    """Compare a coarse set with the fine set it came from (see the module docstring).

    Args:
        fine: the set before coarsening.
        coarse: the set after.
        sample_step_m: spacing of the samples along obstacle contours, metres.
    """
    fine_free = free_space_geometry(fine)
    coarse_free = free_space_geometry(coarse)
    fine_m2 = float(shapely.area(fine_free))
    coarse_m2 = float(shapely.area(coarse_free))
    grown = float(shapely.area(shapely.difference(coarse_free, fine_free)))
    a = obstacle_samples(fine, sample_step_m)
    b = obstacle_samples(coarse, sample_step_m)
    chamfer = hausdorff = sigma_mean = sigma_growth = math.nan
    if a.size and b.size:
        b_to_a, _ = path_distance(b.points, a)
        a_to_b, _ = path_distance(a.points, b)
        chamfer = 0.5 * (weighted_mean(b_to_a, b.weights) + weighted_mean(a_to_b, a.weights))
        hausdorff = float(max(b_to_a.max(), a_to_b.max()))
        sigma_mean = weighted_mean(b.sigma_m, b.weights)
        sigma_growth = sigma_mean - weighted_mean(a.sigma_m, a.weights)
    nbytes, fine_nbytes = cdr_nbytes(coarse), cdr_nbytes(fine)
    obstacle_class = ContourClass.OBSTACLE
    return CoarseComparison(
        nbytes=nbytes,
        fine_nbytes=fine_nbytes,
        bytes_share=nbytes / fine_nbytes,
        vertices=coarse.n_vertices,
        fine_vertices=fine.n_vertices,
        free_m2=coarse_m2,
        fine_free_m2=fine_m2,
        free_lost_m2=fine_m2 - coarse_m2,
        free_lost_share=(fine_m2 - coarse_m2) / fine_m2 if fine_m2 > 0 else math.nan,
        free_grown_m2=grown,
        obstacle_chamfer_m=float(chamfer),
        obstacle_hausdorff_m=float(hausdorff),
        sigma_mean_m=float(sigma_mean),
        sigma_growth_m=float(sigma_growth),
        boundary_obstacle_share=_boundary_obstacle_share(coarse),
        fine_boundary_obstacle_share=_boundary_obstacle_share(fine),
        obstacle_contours=int(np.count_nonzero(coarse.contour_class == obstacle_class)),
        fine_obstacle_contours=int(np.count_nonzero(fine.contour_class == obstacle_class)),
    )
