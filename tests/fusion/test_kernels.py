"""The compiled rasteriser kernels agree with the numpy code they replace (kept as the reference)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import special

from fencesctl.core.fences import NO_PARENT, ContourClass, ContourKind, Fences, Label
from fencesctl.core.grid import GridSpec
from fencesctl.fusion import kernels
from fencesctl.fusion.params import FusionParams
from fencesctl.fusion.rasterise import band_probability, free_certainty, rasterise
from fencesctl.io.reader import open_log
from fencesctl.pipeline.config import PIPELINES_DIR, load_config
from fencesctl.pipeline.sensor_stage import SensorStage

pytestmark = pytest.mark.skipif(not kernels.available(), reason="numba is not importable")

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"


class numpy_reference:  # noqa: N801  (used as a context manager, reads like a phrase)
    def __enter__(self) -> None:
        self.previous = kernels.set_enabled(False)

    def __exit__(self, *_: object) -> None:
        kernels.set_enabled(self.previous)


def sample_sets(log: str, pipeline: str, n: int) -> Iterator[Fences]:
    with open_log(SAMPLES / log) as source:
        yield from itertools.islice(SensorStage(source, load_config(PIPELINES_DIR / f"{pipeline}.yaml")), n)


@pytest.mark.parametrize(
    ("log", "pipeline"), [("street.mcap", "street"), ("car_park.bag", "car_park"), ("indoor", "indoor")]
)
def test_patches_of_sample_logs_equal_the_numpy_reference(log: str, pipeline: str) -> None:
    params = FusionParams()
    compared = 0
    for fences in sample_sets(log, pipeline, 60):
        got = rasterise(fences, 0.1, params)
        with numpy_reference():
            want = rasterise(fences, 0.1, params)
        if want is None:
            assert got is None
            continue
        assert got is not None
        assert (got.row0, got.col0, got.logodds.shape) == (want.row0, want.col0, want.logodds.shape)
        np.testing.assert_array_equal(got.observed, want.observed)
        np.testing.assert_allclose(got.logodds, want.logodds, rtol=0, atol=1e-6)
        compared += got.cells_observed
    assert compared > 1000


def polyline(points: list[tuple[float, float]], sigma: list[float], existence: list[float]) -> Fences:
    n = len(points)
    return Fences(
        coords=np.array(points, dtype=np.float64),
        offsets=np.array([0, n]),
        sigma_m=np.array(sigma),
        existence=np.array(existence),
        label=np.full(n, Label.OBSTACLE, dtype=np.int8),
        kind=np.array([ContourKind.POLYLINE], dtype=np.int8),
        contour_class=np.array([ContourClass.OBSTACLE], dtype=np.int8),
        contour_id=np.array([0]),
        parent_id=np.array([NO_PARENT]),
    )


coordinate = st.floats(-3.0, 3.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(
    points=st.lists(st.tuples(coordinate, coordinate), min_size=2, max_size=6),
    sigma=st.lists(st.floats(0.0, 0.4), min_size=6, max_size=6),
    existence=st.lists(st.floats(0.0, 1.0), min_size=6, max_size=6),
)
def test_bands_equal_the_numpy_reference(
    points: list[tuple[float, float]], sigma: list[float], existence: list[float]
) -> None:
    n = len(points)
    fences = polyline(points, sigma[:n], existence[:n])
    spec = GridSpec(-2.0, -2.5, 0.1, 45, 40)  # cuts some bands at the window's border
    got_p, got_reach = band_probability(fences, spec)
    with numpy_reference():
        want_p, want_reach = band_probability(fences, spec)
    np.testing.assert_array_equal(got_reach, want_reach)
    np.testing.assert_allclose(got_p, want_p, rtol=0, atol=1e-12)


def fan(ranges: list[float], span_rad: float, apex_c: float, edge_c: list[float], heading: float) -> Fences:
    angles = heading + np.linspace(-span_rad / 2, span_rad / 2, len(ranges))
    r = np.asarray(ranges)
    coords = np.vstack([[0.3, -0.2], np.column_stack([0.3 + r * np.cos(angles), -0.2 + r * np.sin(angles)])])
    n = coords.shape[0]
    return Fences(
        coords=coords,
        offsets=np.array([0, n]),
        sigma_m=np.zeros(n),
        existence=np.concatenate([[apex_c], edge_c]),
        label=np.full(n, Label.FIELD_OF_VIEW, dtype=np.int8),
        kind=np.array([ContourKind.POLYGON], dtype=np.int8),
        contour_class=np.array([ContourClass.FREE_SPACE], dtype=np.int8),
        contour_id=np.array([0]),
        parent_id=np.array([NO_PARENT]),
        viewpoint=(0.3, -0.2, heading),
    )


@settings(max_examples=60, deadline=None)
@given(
    data=st.data(),
    n=st.integers(2, 12),
    span=st.floats(0.2, 1.9 * math.pi),
    heading=st.floats(-math.pi, math.pi),
    apex_c=st.floats(0.0, 1.0),
)
def test_fans_equal_the_numpy_reference(
    data: st.DataObject, n: int, span: float, heading: float, apex_c: float
) -> None:
    ranges = data.draw(st.lists(st.floats(0.3, 3.0), min_size=n, max_size=n))
    edge_c = data.draw(st.lists(st.floats(0.0, 1.0), min_size=n, max_size=n))
    fences = fan(ranges, span, apex_c, edge_c, heading)
    spec = GridSpec(-3.0, -3.5, 0.1, 70, 66)
    got_c, got_mask = free_certainty(fences, spec)
    with numpy_reference():
        want_c, want_mask = free_certainty(fences, spec)
    np.testing.assert_array_equal(got_mask, want_mask)
    np.testing.assert_allclose(got_c, want_c, rtol=0, atol=1e-12)


def test_a_fan_with_linear_certainty_matches_the_analytic_value() -> None:
    """c(r) = 0.8 (1 - r / 4) on a 90 deg fan of radius 4 m, sampled at the cells inside it."""
    n = 91
    angles = np.linspace(-math.pi / 4, math.pi / 4, n)
    coords = np.vstack([[0.0, 0.0], np.column_stack([4.0 * np.cos(angles), 4.0 * np.sin(angles)])])
    fences = Fences(
        coords=coords,
        offsets=np.array([0, n + 1]),
        sigma_m=np.zeros(n + 1),
        existence=np.concatenate([[0.8], np.zeros(n)]),
        label=np.full(n + 1, Label.FIELD_OF_VIEW, dtype=np.int8),
        kind=np.array([ContourKind.POLYGON], dtype=np.int8),
        contour_class=np.array([ContourClass.FREE_SPACE], dtype=np.int8),
        contour_id=np.array([0]),
        parent_id=np.array([NO_PARENT]),
        viewpoint=(0.0, 0.0, 0.0),
    )
    spec = GridSpec(-0.5, -3.0, 0.1, 60, 46)
    certainty, mask = free_certainty(fences, spec)
    rows, cols = np.nonzero(mask)
    x = spec.origin_x_m + (cols + 0.5) * 0.1
    y = spec.origin_y_m + (rows + 0.5) * 0.1
    r = np.hypot(x, y)
    inside = (r < 3.9) & (np.abs(np.arctan2(y, x)) < math.pi / 4 - 0.05)
    assert inside.sum() > 500
    # the far boundary is a chord polygon of the arc: its range is within 4 (1 - cos(0.5 deg)) of 4 m
    np.testing.assert_allclose(certainty[rows[inside], cols[inside]], 0.8 * (1 - r[inside] / 4.0), atol=2e-4)


def test_logit_equals_scipy_on_every_float32_near_the_branches_and_the_clip() -> None:
    """Every float32 around scipy's branch points (0.3, 0.65), the clip bounds and 0.5, and a sweep."""
    lo, hi = 0.12, 0.97
    pieces = [np.linspace(0.0, 1.0, 200_001)]
    for centre in (0.3, 0.65, 0.5, lo, hi):
        bits = np.float32(centre).view(np.int32)
        pieces.append(np.arange(bits - 5000, bits + 5000, dtype=np.int32).view(np.float32).astype(np.float64))
    p = np.concatenate(pieces)
    want = special.logit(np.clip(p, lo, hi).astype(np.float32))
    np.testing.assert_array_equal(kernels.logit32(p, lo, hi), want)
    # and without a clip that hides the extremes
    q = p[(p > 1e-6) & (p < 1 - 1e-6)]
    np.testing.assert_array_equal(kernels.logit32(q, 0.0, 1.0), special.logit(q.astype(np.float32)))
