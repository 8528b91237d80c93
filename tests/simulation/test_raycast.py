from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fencesctl.simulation.raycast import NO_EDGE, cast_fans, cast_rays

WALL_X5 = np.array([[[5.0, -1000.0], [5.0, 1000.0]]])


def test_wall_at_x5_is_exact_for_single_rays() -> None:
    angles = np.linspace(-1.4, 1.4, 201)
    dist, edge = cast_rays(np.zeros((angles.size, 2)), angles, WALL_X5)
    np.testing.assert_allclose(dist, 5.0 / np.cos(angles), rtol=0, atol=1e-9)
    assert np.all(edge == 0)


def test_wall_at_x5_is_exact_for_fans() -> None:
    n = 321
    inc = math.radians(160.0) / (n - 1)
    dist, edge = cast_fans(np.zeros((1, 2)), [0.0], -math.radians(80.0), inc, n, WALL_X5)
    a = -math.radians(80.0) + inc * np.arange(n)
    np.testing.assert_allclose(dist[0], 5.0 / np.cos(a), rtol=0, atol=1e-9)
    assert np.all(edge == 0)


def test_rays_pointing_away_or_beyond_range_hit_nothing() -> None:
    dist, edge = cast_rays(np.zeros((3, 2)), [math.pi, math.pi / 2, 0.0], WALL_X5, max_range_m=4.0)
    assert np.all(np.isinf(dist))
    assert np.all(edge == NO_EDGE)


def test_first_of_two_walls_wins() -> None:
    edges = np.array([[[8.0, -5.0], [8.0, 5.0]], [[3.0, -1.0], [3.0, 1.0]]])
    dist, edge = cast_rays(np.zeros((2, 2)), [0.0, math.atan2(1.5, 3.0)], edges)  # passes above the near wall
    assert dist[0] == 3.0
    assert edge[0] == 1
    np.testing.assert_allclose(dist[1], math.hypot(8.0, 4.0), atol=1e-12)
    assert edge[1] == 0


def test_small_chunks_give_the_same_answer() -> None:
    rng = np.random.default_rng(3)
    edges = rng.uniform(-10, 10, (40, 2, 2))
    origins = rng.uniform(-10, 10, (500, 2))
    angles = rng.uniform(-math.pi, math.pi, 500)
    d1, e1 = cast_rays(origins, angles, edges)
    d2, e2 = cast_rays(origins, angles, edges, chunk_elements=7, max_range_m=100.0)
    np.testing.assert_array_equal(d1, d2)
    np.testing.assert_array_equal(e1, e2)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    angle_min=st.floats(-math.pi, 0.0),
    span=st.floats(0.1, 2 * math.pi),
    n_rays=st.integers(2, 90),
    max_range=st.sampled_from([math.inf, 3.0, 12.0]),
)
def test_fans_agree_with_brute_force(seed: int, angle_min: float, span: float, n_rays: int, max_range: float) -> None:
    rng = np.random.default_rng(seed)
    edges = rng.uniform(-10, 10, (25, 2, 2))
    origins = rng.uniform(-10, 10, (6, 2))
    headings = rng.uniform(-math.pi, math.pi, 6)
    inc = span / (n_rays - 1)
    d_fan, _ = cast_fans(origins, headings, angle_min, inc, n_rays, edges, max_range_m=max_range, chunk_pairs=30)
    angles = (headings[:, None] + angle_min + inc * np.arange(n_rays)).reshape(-1)
    d_ray, _ = cast_rays(np.repeat(origins, n_rays, axis=0), angles, edges, max_range_m=max_range)
    d_ray = d_ray.reshape(6, n_rays)
    np.testing.assert_array_equal(np.isinf(d_fan), np.isinf(d_ray))
    fin = np.isfinite(d_ray)
    np.testing.assert_allclose(d_fan[fin], d_ray[fin], rtol=0, atol=1e-9)
