"""Parameters of the grid -> Fences extraction (paper Fig. 10), validated once.

The two thresholds are the paper's ``p_f`` and ``p_o`` (section V: ``0 <= p_f < 0.5`` and
``0.5 < p_o <= 1``). The simplification tolerance is the paper's bandwidth knob: larger values
give fewer vertices and a larger (bounded) geometric error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from fencesctl.core.errors import PipelineConfigError

ExtractionMethod = Literal["paper", "refined"]
"""``paper``: medial axis + distance transform; ``refined``: sub-cell ridge and sigma fit."""

METHODS: tuple[ExtractionMethod, ...] = ("paper", "refined")


@dataclass(frozen=True)
class ExtractionParams:
    """How a probability grid becomes a fused Fences set.

    Args:
        p_free: cells with ``P(occ) < p_free`` are free space (paper ``p_f``),
            ``0 <= p_free < 0.5``.
        p_occupied: cells with ``P(occ) > p_occupied`` are obstacle (paper ``p_o``),
            ``0.5 < p_occupied <= 1``.
        method: ``"paper"`` places obstacle vertices on the medial axis (cell centres of the
            thinned band) with ``sigma_m`` from the distance transform; ``"refined"`` (default)
            fits the fusion's Gaussian band profile across the band for a sub-cell position,
            ``sigma_m`` and existence.
        simplify_tolerance_m: Douglas-Peucker tolerance in metres for both contour kinds;
            ``None`` (default) means half a cell, ``0`` keeps every traced vertex (only
            collinear free-space vertices are dropped).
        min_free_area_m2: outer free-space polygons with a smaller area (holes subtracted)
            are dropped, with their holes. Default ``0``: a lone free cell is still free
            space; raise it to drop speckle. Holes are never dropped for their size, because a
            dropped hole would turn an obstacle into free space.
        min_obstacle_length_m: obstacle polylines shorter than this (after simplification) are
            dropped. Default ``0``: every obstacle is kept, including point obstacles (a pole
            seen as one occupied blob becomes a segment as long as the simplification
            tolerance, at least half a cell, centred on the blob).
        obstacle_contact_cells: a free-space vertex is labelled ``obstacle`` when an occupied
            cell (``P > p_occupied``) lies within this Chebyshev distance, in cells, of a cell
            touching the vertex; ``field_of_view`` otherwise. Default 1 (occupied cell within
            one to two cells of the boundary).
        outline_halfwidth_m: an obstacle component whose band is wider than twice this
            somewhere (a table, clutter, a car seen from all round: an extended object, not a
            line) also gets its outline, the boundary of its occupied cells, as a closed
            obstacle polyline, so its observed edges are represented where they are and not
            only by a medial axis up to half its width away. Default 0.2 m; ``null``: medial
            axes only (Fig. 10 as published).

    Raises:
        PipelineConfigError: naming ``extraction.<field>`` and the bad value.
    """

    p_free: float = 0.3
    p_occupied: float = 0.7
    method: ExtractionMethod = "refined"
    simplify_tolerance_m: float | None = None
    min_free_area_m2: float = 0.0
    min_obstacle_length_m: float = 0.0
    obstacle_contact_cells: int = 1
    outline_halfwidth_m: float | None = 0.2

    def __post_init__(self) -> None:
        def fail(name: str, value: object, want: str) -> None:
            msg = f"extraction.{name}: got {value!r}, expected {want}"
            raise PipelineConfigError(msg)

        def real(name: str) -> float:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                fail(name, value, "a finite number")
            return float(value)

        if not 0.0 <= real("p_free") < 0.5:
            fail("p_free", self.p_free, "0 <= p_free < 0.5")
        if not 0.5 < real("p_occupied") <= 1.0:
            fail("p_occupied", self.p_occupied, "0.5 < p_occupied <= 1")
        if self.method not in METHODS:
            fail("method", self.method, " | ".join(METHODS))
        if self.simplify_tolerance_m is not None and real("simplify_tolerance_m") < 0:
            fail("simplify_tolerance_m", self.simplify_tolerance_m, "null or a tolerance >= 0 in metres")
        if real("min_free_area_m2") < 0:
            fail("min_free_area_m2", self.min_free_area_m2, "an area >= 0 in square metres")
        if real("min_obstacle_length_m") < 0:
            fail("min_obstacle_length_m", self.min_obstacle_length_m, "a length >= 0 in metres")
        contact = self.obstacle_contact_cells
        if isinstance(contact, bool) or not isinstance(contact, int) or not 0 <= contact <= 16:
            fail("obstacle_contact_cells", contact, "an integer number of cells in 0..16")
        if self.outline_halfwidth_m is not None and not real("outline_halfwidth_m") > 0:
            fail("outline_halfwidth_m", self.outline_halfwidth_m, "null or a half-width > 0 in metres")

    def tolerance_m(self, resolution_m: float) -> float:
        """The Douglas-Peucker tolerance in metres for a grid of ``resolution_m``."""
        if self.simplify_tolerance_m is None:
            return 0.5 * resolution_m
        return float(self.simplify_tolerance_m)
