"""Coarsening to a byte budget: the smallest tolerance whose coarse set fits.

:func:`coarsen_to_budget` searches the tolerance of :func:`~fencesctl.coarsening.coarsen` by
bisection on a logarithmic scale. The result is always exactly ``coarsen(fences, tolerance_m)``
for the tolerance it reports, so it can be reproduced with ``fencesctl coarsen --tolerance-m``.

* If the fine set already fits, it is returned unchanged (tolerance 0).
* Otherwise the search starts between :data:`MIN_TOLERANCE_M` and the diagonal of the set's
  bounding box (at that tolerance the error bound no longer stops any removal, so that
  coarse set is the smallest the safety rules allow). If even that one does not fit, it is
  returned with ``met = False``: the rules (free space may not grow, labels survive, polyline
  ends stay) are never relaxed to meet a budget.
* The bisection stops when the bracket is narrower than ``relative_precision`` (2 %), after
  at most about a dozen coarsenings; it returns the smallest tolerance seen that fits.

Bytes are those of one ``fencesctl_msgs/msg/Fences`` CDR message (:func:`cdr_nbytes`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from fencesctl.coarsening.size import cdr_nbytes
from fencesctl.coarsening.vertex_removal import OBSTACLE_FACTOR, RELABEL_FACTOR, Coarsening, coarsen_detailed
from fencesctl.core.errors import FencesValidationError
from fencesctl.core.fences import Fences

__all__ = ["MIN_TOLERANCE_M", "BudgetResult", "coarsen_to_budget"]

MIN_TOLERANCE_M = 1e-4
"""Smallest tolerance the search tries, metres (0.1 mm; below it only collinear vertices go)."""


@dataclass(frozen=True, eq=False)
class BudgetResult:
    """Result of :func:`coarsen_to_budget`.

    Attributes:
        fences: the coarse set (``coarsen(fine, tolerance_m)``).
        base: the fine set the mask refers to (invalid free polygons repaired, see :mod:`.repair`).
        kept: ``(N,)`` bool over the vertices of ``base``, those the coarse set keeps.
        tolerance_m: tolerance that produced it, metres (0 if the fine set fitted).
        nbytes: its size in bytes (:func:`cdr_nbytes`).
        fine_nbytes: size of the fine set in bytes.
        max_bytes: the budget.
        met: whether ``nbytes <= max_bytes``.
        coarsenings: how many coarsenings the search ran.
        frozen_polygons: free-space polygons left untouched (see :mod:`.vertex_removal`).
        obstacle_tolerance_m: tolerance of the obstacle contours (``obstacle_factor * tolerance_m``).
    """

    fences: Fences
    base: Fences
    kept: NDArray[np.bool_]
    tolerance_m: float
    nbytes: int
    fine_nbytes: int
    max_bytes: int
    met: bool
    coarsenings: int
    frozen_polygons: int
    obstacle_tolerance_m: float = 0.0


def _diagonal(fences: Fences) -> float:
    if fences.n_vertices == 0:
        return 0.0
    span = np.ptp(fences.coords, axis=0)
    return float(np.hypot(span[0], span[1]))


def coarsen_to_budget(
    fences: Fences,
    max_bytes: int,
    *,
    relative_precision: float = 0.02,
    obstacle_factor: float = OBSTACLE_FACTOR,
    relabel_factor: float = RELABEL_FACTOR,
) -> BudgetResult:
    """The least coarsened version of ``fences`` that fits in ``max_bytes`` (see the module docstring).

    Args:
        fences: the fine set.
        max_bytes: budget in bytes of one Fences message.
        relative_precision: the search stops when the tolerance bracket ``hi / lo`` is within
            ``1 + relative_precision``.
        obstacle_factor: obstacle contours are coarsened at this multiple of the tolerance
            searched (:func:`~fencesctl.coarsening.coarsen`).
        relabel_factor: field of view a chord may turn into obstacle, as a multiple of the tolerance.

    Returns:
        The coarse set with its tolerance and size; ``met`` is False when no tolerance fits.

    Raises:
        FencesValidationError: for a budget below 1 byte or a precision not in ``(0, 1]``.
    """
    if int(max_bytes) != max_bytes or max_bytes < 1:
        msg = f"coarsen_to_budget: max_bytes must be a whole number of bytes >= 1, got {max_bytes!r}"
        raise FencesValidationError(msg)
    if not (0.0 < relative_precision <= 1.0):
        msg = f"coarsen_to_budget: relative_precision must be in (0, 1], got {relative_precision!r}"
        raise FencesValidationError(msg)
    max_bytes = int(max_bytes)
    fine_nbytes = cdr_nbytes(fences)
    if fine_nbytes <= max_bytes:
        return BudgetResult(
            fences, fences, np.ones(fences.n_vertices, dtype=bool), 0.0, fine_nbytes, fine_nbytes, max_bytes, True, 0, 0
        )
    hi_tol = max(_diagonal(fences), MIN_TOLERANCE_M)
    runs = 1
    best: Coarsening = coarsen_detailed(fences, hi_tol, obstacle_factor=obstacle_factor, relabel_factor=relabel_factor)
    best_nbytes = cdr_nbytes(best.fences)
    if best_nbytes > max_bytes:
        return BudgetResult(
            best.fences,
            best.base,
            best.kept,
            hi_tol,
            best_nbytes,
            fine_nbytes,
            max_bytes,
            False,
            runs,
            best.frozen_polygons,
            best.obstacle_tolerance_m,
        )
    lo_tol = MIN_TOLERANCE_M
    trial = coarsen_detailed(fences, lo_tol, obstacle_factor=obstacle_factor, relabel_factor=relabel_factor)
    runs += 1
    if cdr_nbytes(trial.fences) <= max_bytes:
        best, best_nbytes = trial, cdr_nbytes(trial.fences)
    else:
        while hi_tol / lo_tol > 1.0 + relative_precision:
            mid = math.sqrt(lo_tol * hi_tol)
            trial = coarsen_detailed(fences, mid, obstacle_factor=obstacle_factor, relabel_factor=relabel_factor)
            runs += 1
            size = cdr_nbytes(trial.fences)
            if size <= max_bytes:
                hi_tol, best, best_nbytes = mid, trial, size
            else:
                lo_tol = mid
    return BudgetResult(
        best.fences,
        best.base,
        best.kept,
        best.tolerance_m,
        best_nbytes,
        fine_nbytes,
        max_bytes,
        True,
        runs,
        best.frozen_polygons,
        best.obstacle_tolerance_m,
    )
