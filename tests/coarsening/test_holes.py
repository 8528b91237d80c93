"""Nearby holes merge into their convex hull: the holes grow, sigma covers what the hull absorbs."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from fencesctl.coarsening import coarsen_detailed
from fencesctl.coarsening.checks import check_coarsening
from fencesctl.coarsening.holes import merge_holes
from fencesctl.core.fences import Contour, ContourClass, ContourKind, Fences, Label
from fencesctl.metrics.geometry import free_space_geometry

FREE, POLY = ContourClass.FREE_SPACE, ContourKind.POLYGON


def square(x: float, y: float, side: float) -> list[tuple[float, float]]:
    return [(x, y), (x + side, y), (x + side, y + side), (x, y + side)]


def polygon_with_holes(gap: float, *, labels: tuple[int, int] = (0, 0)) -> Fences:
    outer = Contour(np.array(square(-10, -10, 20)), POLY, FREE, contour_id=0, label=Label.FIELD_OF_VIEW)
    a = Contour(np.array(square(0, 0, 1)), POLY, FREE, contour_id=1, parent_id=0, sigma_m=0.02, label=labels[0])
    b = Contour(np.array(square(1 + gap, 0, 1)), POLY, FREE, contour_id=2, parent_id=0, sigma_m=0.01, label=labels[1])
    return Fences.from_contours([outer, a, b], frame_id="map", source="fused")


def test_two_unit_squares_merge_into_their_hull_and_free_space_loses_the_gap() -> None:
    fine = polygon_with_holes(0.5)
    merged, n = merge_holes(fine, 0.5)
    assert n == 1
    assert merged.n_contours == 2
    # the hull keeps the first hole's id and its parent
    assert merged.parent_id[merged.contour_id == 1].tolist() == [0]
    ring = merged.vertex_contour == merged.contour_id.tolist().index(1)
    assert sorted(map(tuple, merged.coords[ring].tolist())) == [(0, 0), (0, 1), (2.5, 0), (2.5, 1)]
    lost = shapely.area(free_space_geometry(fine)) - shapely.area(free_space_geometry(merged))
    assert lost == pytest.approx(0.5)  # the 0.5 x 1 m gap
    # every absorbed corner, (1, 0), (1, 1), (1.5, 0) and (1.5, 1), lies on the hull's outline: d = 0
    assert merged.sigma_m[ring] == pytest.approx([0.02] * 4)  # max sqrt(sigma^2 + 0^2)
    assert math.isclose(float(merged.existence[ring].min()), 1.0)


def test_holes_farther_apart_than_the_tolerance_or_of_other_labels_stay_apart() -> None:
    assert merge_holes(polygon_with_holes(0.5), 0.49)[1] == 0
    assert merge_holes(polygon_with_holes(0.5, labels=(0, 1)), 0.5)[1] == 0


def test_a_hull_that_would_reach_beyond_the_tolerance_is_refused() -> None:
    # two long bars in an L: the hull fills the corner, far from both bars
    outer = Contour(np.array(square(-10, -10, 30)), POLY, FREE, contour_id=0)
    a = Contour(np.array([(0, 0), (8, 0), (8, 0.5), (0, 0.5)], dtype=float), POLY, FREE, contour_id=1, parent_id=0)
    b = Contour(np.array([(0, 0.8), (0.5, 0.8), (0.5, 8), (0, 8)], dtype=float), POLY, FREE, contour_id=2, parent_id=0)
    fine = Fences.from_contours([outer, a, b])
    assert merge_holes(fine, 0.5)[1] == 0


def test_coarsening_with_merged_holes_keeps_the_rules() -> None:
    fine = polygon_with_holes(0.3)
    result = coarsen_detailed(fine, 0.4)
    assert result.merged_holes == 1
    assert check_coarsening(result.base, result.fences, result.kept, tolerance_m=0.4).total == 0
    grown = shapely.difference(free_space_geometry(result.fences), free_space_geometry(fine))
    assert shapely.area(grown) <= 1e-9
