"""Bounded-error Douglas-Peucker over ragged contours, keeping the kept vertices' indices."""

import numpy as np
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from fencesctl.extraction.simplify import simplify_ragged


def walk(seed: int, n: int) -> NDArray[np.float64]:
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.normal(size=(n, 2)), axis=0)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 100_000), n=st.integers(3, 60), tol=st.floats(0.0, 3.0))
def test_open_polylines_keep_their_ends_and_stay_within_tolerance(seed: int, n: int, tol: float) -> None:
    pts = walk(seed, n)
    index, offsets = simplify_ragged(pts, np.array([0, n]), np.array([False]), tol)
    assert offsets.tolist() == [0, index.size]
    assert index[0] == 0
    assert index[-1] == n - 1
    assert np.all(np.diff(index) > 0)  # a subsequence, in order
    simplified = shapely.LineString(pts[index])
    deviation = shapely.distance(shapely.points(pts), simplified)
    assert deviation.max() <= tol + 1e-4  # float32 inside OpenCV


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 100_000), n=st.integers(8, 80), tol=st.floats(0.01, 0.5))
def test_rings_stay_within_tolerance(seed: int, n: int, tol: float) -> None:
    rng = np.random.default_rng(seed)
    angle = np.sort(rng.uniform(0, 2 * np.pi, n))
    radius = 5.0 + rng.uniform(-0.5, 0.5, n)
    ring = np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
    index, _offsets = simplify_ragged(ring, np.array([0, n]), np.array([True]), tol)
    assert index.size >= 3
    assert set(index.tolist()) <= set(range(n))
    outline = shapely.LinearRing(ring[index])
    assert shapely.distance(shapely.points(ring), outline).max() <= tol + 1e-4


def test_ring_stored_as_polyline_keeps_first_equal_last() -> None:
    t = np.linspace(0, 2 * np.pi, 41)
    ring = np.column_stack([10 * np.cos(t), 10 * np.sin(t)])
    ring[-1] = ring[0]
    index, _ = simplify_ragged(ring, np.array([0, 41]), np.array([False]), 0.2)
    assert 4 <= index.size < 41
    assert np.array_equal(ring[index[0]], ring[index[-1]])


def test_zero_tolerance_drops_only_collinear_vertices_of_many_contours() -> None:
    square = np.array([[0, 0], [1, 0], [2, 0], [2, 1], [2, 2], [1, 2], [0, 2], [0, 1]], dtype=float)
    line = np.array([[5, 5], [6, 5], [7, 5], [7, 6]], dtype=float)
    pts = np.vstack([square, line])
    index, offsets = simplify_ragged(pts, np.array([0, 8, 12]), np.array([True, False]), 0.0)
    assert offsets.tolist() == [0, 4, 7]
    assert sorted(map(tuple, pts[index[:4]].tolist())) == [(0, 0), (0, 2), (2, 0), (2, 2)]
    assert pts[index[4:]].tolist() == [[5, 5], [7, 5], [7, 6]]


def test_short_contours_are_kept_as_they_are() -> None:
    pts = np.array([[0.0, 0.0], [1.0, 1.0], [3.0, 3.0], [3.0, 3.0], [4.0, 0.0], [5.0, 0.0], [5.0, 1.0]])
    offsets = np.array([0, 2, 4, 7])
    index, new = simplify_ragged(pts, offsets, np.array([False, False, True]), 10.0)
    assert new.tolist() == [0, 2, 4, 7]
    assert index.tolist() == [0, 1, 2, 3, 4, 5, 6]
