"""Polylines joined across small gaps and absorbed by longer ones: hand-computed cases and properties."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fencesctl.coarsening import coarsen_detailed
from fencesctl.coarsening.checks import check_coarsening
from fencesctl.coarsening.polylines import join_polylines
from fencesctl.core.fences import Contour, ContourClass, ContourKind, Fences, Label
from tests.coarsening.conftest import walk_line

OBS = ContourClass.OBSTACLE
LINE = ContourKind.POLYLINE


def line(points: list[tuple[float, float]], contour_id: int, **kw: object) -> Contour:
    return Contour(np.array(points, dtype=float), LINE, OBS, contour_id=contour_id, **kw)  # type: ignore[arg-type]


def test_two_collinear_pieces_with_a_small_gap_become_one_segment() -> None:
    # B is given backwards and after a third, far polyline: the join orients and reorders it
    fine = Fences.from_contours(
        [line([(0.0, 0.0), (1.0, 0.0)], 1), line([(9.0, 9.0), (9.0, 10.0)], 2), line([(2.0, 0.0), (1.1, 0.0)], 3)]
    )
    joined, n = join_polylines(fine, 0.2)
    assert n == 1
    assert joined.contour_id.tolist() == [1, 2]
    assert joined.coords.tolist() == [[0.0, 0.0], [1.0, 0.0], [1.1, 0.0], [2.0, 0.0], [9.0, 9.0], [9.0, 10.0]]
    assert join_polylines(fine, 0.09)[1] == 0  # the gap is 0.1 m
    result = coarsen_detailed(fine, 0.2, obstacle_factor=1.0)
    assert result.joined_polylines == 1
    assert result.fences.coords.tolist() == [[0.0, 0.0], [2.0, 0.0], [9.0, 9.0], [9.0, 10.0]]
    assert check_coarsening(result.base, result.fences, result.kept, tolerance_m=0.2).total == 0


def test_a_parallel_fragment_is_absorbed_and_the_absorber_sigma_covers_it() -> None:
    long = line([(0.0, 0.0), (4.0, 0.0)], 1, sigma_m=np.array([0.01, 0.01]), existence=np.array([0.9, 0.9]))
    short = line([(1.0, 0.3), (2.0, 0.3)], 2, sigma_m=np.array([0.04, 0.04]), existence=np.array([0.5, 0.6]))
    fine = Fences.from_contours([long, short])
    assert coarsen_detailed(fine, 0.29, obstacle_factor=1.0).absorbed_polylines == 0  # 0.3 m away
    result = coarsen_detailed(fine, 0.3, obstacle_factor=1.0)
    assert result.absorbed_polylines == 1
    assert result.fences.contour_id.tolist() == [1]
    assert result.fences.sigma_m == pytest.approx([math.hypot(0.04, 0.3)] * 2)
    assert result.fences.existence == pytest.approx([0.5, 0.5])
    assert check_coarsening(result.base, result.fences, result.kept, tolerance_m=0.3).total == 0


def test_an_obstacle_fragment_is_not_absorbed_by_a_field_of_view_stretch() -> None:
    fov = np.full(2, Label.FIELD_OF_VIEW, dtype=np.int8)
    fine = Fences.from_contours([line([(0.0, 0.0), (4.0, 0.0)], 1, label=fov), line([(1.0, 0.1), (2.0, 0.1)], 2)])
    result = coarsen_detailed(fine, 0.5, obstacle_factor=1.0)
    assert result.absorbed_polylines == 0
    assert result.fences.n_contours == 2


def test_the_checker_catches_an_absorption_without_the_sigma() -> None:
    long = line([(0.0, 0.0), (4.0, 0.0)], 1)
    short = line([(1.0, 0.3), (2.0, 0.3)], 2)
    fine = Fences.from_contours([long, short])
    kept = np.array([True, True, False, False])
    coarse = fine.select(np.array([True, False]))  # dropped, sigma left at 0
    assert check_coarsening(fine, coarse, kept, tolerance_m=1.0).absorbed == 2


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), tolerance_m=st.sampled_from([0.05, 0.3, 1.0, 5.0]))
def test_property_many_random_lines_coarsen_safely(seed: int, tolerance_m: float) -> None:
    rng = np.random.default_rng(seed)
    lines = [walk_line(rng, int(rng.integers(2, 12)), i) for i in range(int(rng.integers(2, 25)))]
    # pieces near each other: cluster the walks' starts
    shifted = []
    for c in lines:
        xy = np.asarray(c.coords, dtype=np.float64)
        shifted.append(
            Contour(xy - xy[0] + rng.normal(size=2), LINE, OBS, c.sigma_m, c.existence, c.label, c.contour_id)
        )
    fine = Fences.from_contours(shifted)
    result = coarsen_detailed(fine, tolerance_m, obstacle_factor=1.0)
    assert check_coarsening(result.base, result.fences, result.kept, tolerance_m=tolerance_m).total == 0
    # the joins keep every fine vertex: the base is a reordering of the fine set
    assert result.base.n_vertices == fine.n_vertices
    assert sorted(map(tuple, result.base.coords.tolist())) == sorted(map(tuple, fine.coords.tolist()))
