from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fencesctl.core.errors import PipelineConfigError
from fencesctl.fusion.logodds import clamp_bounds, decay_factor, expit, logit, update
from fencesctl.fusion.params import FusionParams


def test_logit_of_known_probabilities() -> None:
    assert logit(0.5) == 0.0
    assert float(logit(0.97)) == pytest.approx(math.log(0.97 / 0.03), rel=1e-12)
    assert float(logit(0.12)) == pytest.approx(math.log(0.12 / 0.88), rel=1e-12)


@given(st.floats(min_value=1e-6, max_value=1 - 1e-6))
def test_expit_inverts_logit(p: float) -> None:
    assert float(expit(logit(p))) == pytest.approx(p, rel=1e-9)


def test_clamp_bounds_are_the_logits_of_the_clamp() -> None:
    lo, hi = clamp_bounds(FusionParams(clamp_min_p=0.2, clamp_max_p=0.9))
    assert lo == pytest.approx(math.log(0.2 / 0.8))
    assert hi == pytest.approx(math.log(9.0))


def test_update_adds_then_clips() -> None:
    bounds = (-1.0, 2.0)
    grid = np.array([0.0, 1.5, -0.5, 0.0], dtype=np.float32)
    update(grid, np.array([0.25, 1.0, -1.0, 0.0], dtype=np.float32), bounds)
    np.testing.assert_array_equal(grid, np.array([0.25, 2.0, -1.0, 0.0], dtype=np.float32))


@given(
    st.lists(st.floats(-0.5, 1.5, width=32), min_size=3, max_size=3),
    st.lists(st.floats(-0.5, 1.5, width=32), min_size=3, max_size=3),
)
def test_two_updates_commute_when_the_clamp_does_not_bind(a: list[float], b: list[float]) -> None:
    bounds = clamp_bounds(FusionParams())  # about [-1.99, 3.48]: sums in [-1, 3] never bind
    la, lb = np.array(a, dtype=np.float32), np.array(b, dtype=np.float32)
    first = np.zeros(3, dtype=np.float32)
    update(first, la, bounds)
    update(first, lb, bounds)
    second = np.zeros(3, dtype=np.float32)
    update(second, lb, bounds)
    update(second, la, bounds)
    np.testing.assert_array_equal(first, second)
    np.testing.assert_allclose(first, la + lb, rtol=1e-6)


def test_order_matters_once_the_clamp_binds() -> None:
    # the documented caveat: +5 +5 -5 and -5 +5 +5 end in different places
    bounds = (-3.0, 3.0)
    up, down = np.array([5.0], dtype=np.float32), np.array([-5.0], dtype=np.float32)
    a = np.zeros(1, dtype=np.float32)
    for inc in (up, up, down):
        update(a, inc, bounds)
    b = np.zeros(1, dtype=np.float32)
    for inc in (down, up, up):
        update(b, inc, bounds)
    assert float(a[0]) == -2.0
    assert float(b[0]) == 3.0


def test_decay_factor_halves_per_half_life() -> None:
    np.testing.assert_allclose(decay_factor([0, 2_000_000_000, 4_000_000_000], 2.0), [1.0, 0.5, 0.25])
    np.testing.assert_array_equal(decay_factor([5_000_000_000], None), [1.0])
    np.testing.assert_array_equal(decay_factor([-1_000_000_000], 1.0), [1.0])


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("clamp_min_p", 0.0),
        ("clamp_min_p", 0.6),
        ("clamp_max_p", 1.0),
        ("reading_max_p", 0.4),
        ("band_cutoff_sigmas", -1.0),
        ("min_sigma_cells", 0.0),
        ("decay_half_life_s", 0.0),
        ("polygon_shift_bits", 17),
    ],
)
def test_bad_params_name_the_field(field: str, value: float) -> None:
    with pytest.raises(PipelineConfigError, match=f"fusion.{field}"):
        FusionParams(**{field: value})  # type: ignore[arg-type]
