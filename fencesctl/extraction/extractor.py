"""The FencesExtractor of paper Fig. 10: probability grid -> fused Fences.

``f_f`` (free-space polygons, :mod:`fencesctl.extraction.free_space`) and ``f_o`` (obstacle
polylines, :mod:`fencesctl.extraction.obstacles`) are extracted from the same grid and joined
(Fig. 10, line 8). Free polygons get contour ids ``0 .. F-1`` in tracing order, obstacles follow;
the order is deterministic for a given grid and parameters.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fencesctl.core.errors import FencesValidationError
from fencesctl.core.fences import Fences
from fencesctl.core.grid import GridSpec, check_probabilities
from fencesctl.extraction.free_space import extract_free_space
from fencesctl.extraction.obstacles import extract_obstacles
from fencesctl.extraction.outlines import extract_outlines
from fencesctl.extraction.params import ExtractionParams

UNKNOWN_P = 0.5
"""Occupancy probability of a cell that was never observed."""


def prepare_grid(prob: ArrayLike, spec: GridSpec, observed: ArrayLike | None = None) -> NDArray[np.float64]:
    """Validated float64 copy of ``prob`` with unobserved cells set to :data:`UNKNOWN_P`.

    Args:
        prob: ``(rows, cols)`` occupancy probabilities in ``[0, 1]``, indexed ``[row, col]``.
        spec: the grid's geometry; its shape must match ``prob``.
        observed: optional ``(rows, cols)`` bool mask, ``False`` where a cell was never observed.

    Raises:
        FencesValidationError: naming the array, the expected shape or the first bad cell.
    """
    grid = np.array(prob, dtype=np.float64, copy=True)
    if grid.shape != spec.shape:
        msg = f"extract: grid 'prob' has shape {grid.shape}, GridSpec says {spec.shape}"
        raise FencesValidationError(msg)
    check_probabilities(grid, "extract")
    if observed is not None:
        seen = np.asarray(observed)
        if seen.shape != spec.shape:
            msg = f"extract: mask 'observed' has shape {seen.shape}, GridSpec says {spec.shape}"
            raise FencesValidationError(msg)
        grid[~seen.astype(bool)] = UNKNOWN_P
    return grid


@dataclass(frozen=True)
class FencesExtractor:
    """Paper Fig. 10 ``FencesExtractor(g, p_f, p_o)`` with its parameters bound once.

    Args:
        params: thresholds ``p_f``/``p_o``, method and simplification (:class:`ExtractionParams`).
    """

    params: ExtractionParams = field(default_factory=ExtractionParams)

    def __call__(
        self,
        prob: ArrayLike,
        spec: GridSpec,
        *,
        observed: ArrayLike | None = None,
        stamp_ns: int = 0,
    ) -> Fences:
        """Extract the fused Fences of one grid (see :func:`extract_fences`)."""
        grid = prepare_grid(prob, spec, observed)
        free = extract_free_space(grid, spec, self.params, first_id=0, stamp_ns=stamp_ns)
        obstacles = extract_obstacles(grid, spec, self.params, first_id=free.n_contours, stamp_ns=stamp_ns)
        first = free.n_contours + obstacles.n_contours
        outlines = extract_outlines(grid, spec, self.params, first_id=first, stamp_ns=stamp_ns)
        joined = Fences.concat([free, obstacles, outlines], stamp_ns=stamp_ns, source="fused")
        if joined.n_contours == 0:
            return Fences.empty(stamp_ns=stamp_ns, frame_id=spec.frame_id, source="fused")
        return joined


def extract_fences(
    prob: ArrayLike,
    spec: GridSpec,
    params: ExtractionParams | None = None,
    *,
    observed: ArrayLike | None = None,
    stamp_ns: int = 0,
) -> Fences:
    """Fused Fences of an occupancy grid (paper Fig. 10).

    Args:
        prob: ``(rows, cols)`` ``P(occ)`` in ``[0, 1]``, indexed ``[row, col]`` with row along
            +y of ``spec.frame_id`` (:mod:`fencesctl.core.grid` convention).
        spec: the grid's geometry; vertices are metres in ``spec.frame_id``.
        params: extraction parameters; ``None`` means the defaults.
        observed: optional ``(rows, cols)`` bool mask; unobserved cells count as unknown
            (``P = 0.5``), neither free nor occupied.
        stamp_ns: stamp of the returned set, integer nanoseconds.

    Returns:
        One Fences set, ``source = "fused"``: free-space polygons (holes with ``parent_id``)
        followed by obstacle polylines.

    Raises:
        FencesValidationError: if the grid or mask does not match ``spec`` or holds values
            outside ``[0, 1]``.
    """
    return FencesExtractor(params or ExtractionParams())(prob, spec, observed=observed, stamp_ns=stamp_ns)
