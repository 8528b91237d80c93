"""driving_corridor on hand-built Fences: distances, labels, widths and narrow stretches."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from numpy.typing import ArrayLike

from fencesctl.functions import CorridorParams, Trajectory, VehicleParams, driving_corridor
from fencesctl.functions.scene import BOUND_CODES
from tests.functions.scenes import box, build, outline


def straight(length_m: float) -> Trajectory:
    x = np.linspace(0.0, length_m, int(length_m) + 1)
    return Trajectory.from_points(np.column_stack([x, np.zeros_like(x)]))


def test_walls_bound_the_corridor_and_a_pillar_narrows_it() -> None:
    # walls at y = +3 and y = -4; a pillar 10..12 reaching up to y = -0.5 leaves 3.5 m
    pillar = box(10.0, -4.0, 12.0, -0.5)
    free = shapely.difference(box(0.0, -4.0, 30.0, 3.0), pillar)
    walls: list[ArrayLike] = [[(0.0, 3.0), (30.0, 3.0)], [(0.0, -4.0), (30.0, -4.0)], outline(pillar)]
    sigma = 0.1
    fences = build(free, walls, sigma_m=sigma)
    params = CorridorParams(vehicle=VehicleParams(width_m=4.0))
    corridor = driving_corridor(fences, straight(30.0), params)
    s = corridor.s_m
    clear = (s >= 2) & (s <= 8)
    np.testing.assert_allclose(corridor.left_m[clear], 3.0, atol=1e-9)
    np.testing.assert_allclose(corridor.right_m[clear], 4.0, atol=1e-9)
    at_pillar = (s > 10) & (s < 12)
    np.testing.assert_allclose(corridor.right_m[at_pillar], 0.5, atol=1e-9)
    assert {BOUND_CODES[b] for b in corridor.left_bound[clear]} == {"obstacle"}
    np.testing.assert_allclose(corridor.usable_width_m[clear], 7.0 - 2 * sigma, atol=1e-9)
    # 3.5 m - 2 sigma < 4 m only beside the pillar (its edges at s = 10 and 12 touch the ray)
    narrow_s = set(s[corridor.narrow].tolist())
    assert 11.0 in narrow_s
    assert narrow_s <= {10.0, 11.0, 12.0}
    (start, end), *rest = corridor.narrow_intervals()
    assert not rest
    assert 10.0 <= start <= 11.0 <= end <= 12.0
    assert np.all(corridor.narrow == (corridor.usable_width_m < 4.0))
    summary = corridor.summary()
    assert summary["usable_width_min_m"] == pytest.approx(3.5 - 2 * sigma, abs=1e-9)
    left = corridor.boundary_lines("left")
    assert len(left) == 1
    np.testing.assert_allclose(left[0][:, 1], 3.0, atol=1e-9)


def test_free_space_ending_unseen_is_field_of_view_and_beyond_reach_is_open() -> None:
    fences = build(box(0.0, -20.0, 30.0, 2.5), [])
    corridor = driving_corridor(fences, straight(30.0), CorridorParams(max_lateral_m=15.0))
    inner = (corridor.s_m > 0) & (corridor.s_m < 30)
    assert {BOUND_CODES[b] for b in corridor.left_bound[inner]} == {"field_of_view"}
    np.testing.assert_allclose(corridor.left_m[inner], 2.5, atol=1e-9)
    assert {BOUND_CODES[b] for b in corridor.right_bound[inner]} == {"open"}
    np.testing.assert_allclose(corridor.right_m[inner], 15.0)
    assert corridor.boundary_lines("right") == []


def test_stations_outside_free_space_are_unknown() -> None:
    fences = build(box(10.0, -3.0, 20.0, 3.0), [])
    corridor = driving_corridor(fences, straight(30.0))
    outside = (corridor.s_m < 10) | (corridor.s_m > 20)
    assert np.all(np.isnan(corridor.width_m[outside]))
    assert not corridor.narrow[outside].any()


def test_an_obstacle_beyond_the_free_edge_bounds_the_corridor_within_reach() -> None:
    # free space stops 0.8 m short of the wall at y = +4 (the wall's uncertain band) and 3 m
    # short of a wall at y = -6: the near wall bounds the left side, the far one is too far
    walls: list[ArrayLike] = [[(0.0, 4.0), (30.0, 4.0)], [(0.0, -6.0), (30.0, -6.0)]]
    sigma = 0.2
    fences = build(box(0.0, -3.0, 30.0, 3.2), walls, sigma_m=sigma)
    corridor = driving_corridor(fences, straight(30.0), CorridorParams(obstacle_reach_m=1.5))
    inner = (corridor.s_m > 0) & (corridor.s_m < 30)
    np.testing.assert_allclose(corridor.left_m[inner], 4.0, atol=1e-9)
    np.testing.assert_allclose(corridor.left_free_m[inner], 3.2, atol=1e-9)
    assert {BOUND_CODES[b] for b in corridor.left_bound[inner]} == {"obstacle"}
    np.testing.assert_allclose(corridor.left_sigma_m[inner], sigma, atol=1e-9)
    np.testing.assert_allclose(corridor.right_m[inner], 3.0, atol=1e-9)
    assert {BOUND_CODES[b] for b in corridor.right_bound[inner]} == {"field_of_view"}
    # drivable: the free reach on both sides (the wall's sigma margin, 3.8 m, is farther)
    np.testing.assert_allclose(corridor.usable_width_m[inner], 3.2 + 3.0, atol=1e-9)
    left = corridor.boundary_lines("left")
    assert len(left) == 1
    np.testing.assert_allclose(left[0][1:-1, 1], 4.0, atol=1e-9)  # the ends sit on the edge of free space


def test_the_driven_footprint_counts_as_free() -> None:
    # body-mounted sensors leave a thin unseen strip along the path: the rays cross it
    strip = box(-1.0, -0.3, 31.0, 0.3)
    free = shapely.difference(box(0.0, -3.0, 30.0, 3.0), strip)
    fences = build(free, [[(0.0, 3.0), (30.0, 3.0)], [(0.0, -3.0), (30.0, -3.0)]])
    corridor = driving_corridor(fences, straight(30.0))
    inner = (corridor.s_m > 0) & (corridor.s_m < 30)
    np.testing.assert_allclose(corridor.left_m[inner], 3.0, atol=1e-9)
    np.testing.assert_allclose(corridor.right_m[inner], 3.0, atol=1e-9)
    assert np.all(corridor.left_bound[inner] == 0)
