"""Coarsening to a byte budget: fits when it can, reproducible by its tolerance, honest when it cannot."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from fencesctl.coarsening import OBSTACLE_FACTOR, cdr_nbytes, coarsen, coarsen_to_budget
from fencesctl.coarsening.checks import check_coarsening
from fencesctl.core.errors import FencesValidationError
from fencesctl.core.truth import GroundTruth, PolygonSet
from fencesctl.metrics import truth_metrics
from fencesctl.metrics.geometry import free_space_geometry
from tests.coarsening.conftest import random_set


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), share=st.floats(0.2, 1.0))
def test_a_met_budget_fits_and_is_coarsen_at_the_reported_tolerance(seed: int, share: float) -> None:
    fine = random_set(seed)
    budget = max(1, int(share * cdr_nbytes(fine)))
    result = coarsen_to_budget(fine, budget, relative_precision=0.25)
    assert result.fine_nbytes == cdr_nbytes(fine)
    assert result.nbytes == cdr_nbytes(result.fences)
    if result.met:
        assert result.nbytes <= budget
    else:
        assert result.nbytes > budget
    again = coarsen(fine, result.tolerance_m, obstacle_factor=OBSTACLE_FACTOR) if result.tolerance_m > 0 else fine
    assert np.array_equal(again.coords, result.fences.coords)
    assert result.obstacle_tolerance_m == pytest.approx(OBSTACLE_FACTOR * result.tolerance_m)
    found = check_coarsening(
        result.base,
        result.fences,
        result.kept,
        tolerance_m=result.tolerance_m,
        obstacle_tolerance_m=result.obstacle_tolerance_m,
    )
    assert found.total == 0


def test_a_set_that_fits_comes_back_unchanged() -> None:
    fine = random_set(3)
    result = coarsen_to_budget(fine, cdr_nbytes(fine))
    assert result.fences is fine
    assert (result.met, result.tolerance_m, result.coarsenings) == (True, 0.0, 0)


def test_an_unreachable_budget_is_reported_not_forced() -> None:
    fine = random_set(5)
    result = coarsen_to_budget(fine, 50)  # below the message header: nothing fits
    assert not result.met
    assert result.nbytes > 50
    # the smallest safe set still keeps an obstacle polyline, whose sigma covers all the others
    assert np.count_nonzero(result.fences.kind == 1) >= 1
    assert check_coarsening(result.base, result.fences, result.kept).total == 0


def test_bad_budget_is_one_clear_error() -> None:
    with pytest.raises(FencesValidationError, match="max_bytes"):
        coarsen_to_budget(random_set(1), 0)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), tolerance_m=st.sampled_from([0.1, 0.5, 2.0]))
def test_false_free_space_cannot_increase(seed: int, tolerance_m: float) -> None:
    # any truth: coarse free space lies inside fine free space, so |F ∩ O| can only go down
    fine = random_set(seed)
    rng = np.random.default_rng(seed)
    boxes = [
        [shapely.box(*xy, *(xy + rng.uniform(0.5, 8.0, 2))).exterior.coords[:-1]]
        for xy in rng.uniform(-60, 60, (12, 2))
    ]
    world = [[shapely.box(-100, -100, 100, 100).exterior.coords[:-1]]]
    truth = GroundTruth("map", PolygonSet.from_rings(boxes), PolygonSet.from_rings(world))
    before = truth_metrics(fine, truth)
    after = truth_metrics(coarsen(fine, tolerance_m), truth)
    assert after.false_free_m2 <= before.false_free_m2 + 1e-9 * max(1.0, shapely.area(free_space_geometry(fine)))
    assert after.extracted_free_m2 <= before.extracted_free_m2 + 1e-9 * max(1.0, before.extracted_free_m2)
    # the ratio's denominator (observed occupied area) does not depend on the Fences
    assert after.false_free_ratio <= before.false_free_ratio * (1 + 1e-9) + 1e-12
