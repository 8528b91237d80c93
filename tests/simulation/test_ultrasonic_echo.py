from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from scipy.optimize import brentq

from fencesctl.core.transforms import SE2
from fencesctl.sensors.acoustics import PistonRadiator
from fencesctl.simulation.sensors import UltrasonicSpec, simulate_ultrasonic
from fencesctl.simulation.ultrasonic_echo import (
    echoes_at,
    fov_range_m,
    lobes,
    ray_fan_rad,
    select_echoes,
    threshold_pa,
)
from fencesctl.simulation.world import World, WorldObject

RAD = PistonRadiator()  # R = 1 cm, f = 40 kHz
MAX_RANGE = 4.5


def boundary_angle(r: float) -> float:
    """Main-lobe angle where p(r, phi) falls to the threshold (independent root finding)."""
    thr = threshold_pa(RAD, MAX_RANGE)
    return float(brentq(lambda a: float(RAD.pressure(r, a)) - thr, 0.0, RAD.first_null_rad - 1e-12, xtol=1e-14))


def test_threshold_is_on_axis_pressure_at_max_range() -> None:
    assert echoes_at(RAD, MAX_RANGE, MAX_RANGE, 0.0)
    assert not echoes_at(RAD, MAX_RANGE, MAX_RANGE * 1.0001, 0.0)


@pytest.mark.parametrize("r", [0.16, 0.3, 1.0, 2.5, 4.0])
def test_echo_extent_matches_the_threshold_contour(r: float) -> None:
    a = boundary_angle(r)
    assert echoes_at(RAD, MAX_RANGE, r, a - 1e-6)
    assert echoes_at(RAD, MAX_RANGE, r, -(a - 1e-6))
    assert not echoes_at(RAD, MAX_RANGE, r, a + 1e-6)
    # the closed-form field-of-view boundary agrees with the contour
    assert float(fov_range_m(RAD, MAX_RANGE, a)) == pytest.approx(r, rel=1e-6)


def test_first_null_bounds_the_main_lobe_at_short_range() -> None:
    null = RAD.first_null_rad
    assert math.degrees(null) == pytest.approx(31.63, abs=0.01)
    r = 0.16  # just beyond a 0.15 m blind zone: the contour hugs the null
    assert math.degrees(null - boundary_angle(r)) < 2.0
    assert echoes_at(RAD, MAX_RANGE, r, null - math.radians(1.8), min_range_m=0.15)
    assert not echoes_at(RAD, MAX_RANGE, r, null, min_range_m=0.15)
    assert not echoes_at(RAD, MAX_RANGE, r, null + math.radians(0.3), min_range_m=0.15)
    # nearer still, the contour converges on the null
    assert boundary_angle(0.02) < null
    assert null - boundary_angle(0.02) < null - boundary_angle(0.05) < null - boundary_angle(r)


def test_blind_zone_never_echoes() -> None:
    assert not echoes_at(RAD, MAX_RANGE, 0.1, 0.0, min_range_m=0.15)


def test_fov_is_zero_at_the_null_and_max_on_axis() -> None:
    r = fov_range_m(RAD, MAX_RANGE, [0.0, RAD.first_null_rad, math.pi / 2 + 0.1])
    assert r[0] == pytest.approx(MAX_RANGE)
    assert r[1] == 0.0
    assert r[2] == 0.0


def test_lobes_split_runs() -> None:
    runs = lobes(np.array([False, True, True, False, True, False, True, True, True]))
    assert [list(x) for x in runs] == [[1, 2], [4], [6, 7, 8]]


def test_ray_fan_is_symmetric_and_regular() -> None:
    a = ray_fan_rad(math.radians(0.5))
    assert a.size == 361
    assert a[0] == pytest.approx(-math.pi / 2)
    assert a[-1] == pytest.approx(math.pi / 2)
    assert np.allclose(np.diff(a), math.radians(0.5))


def test_select_echoes_by_hand() -> None:
    inf = np.inf
    row = np.array([[inf, 3.0, 2.0, 2.5, inf, 1.0, 1.1, 5.0, 4.9, inf]])
    # local minima: 2.0 (index 2), 1.0 (index 5), 4.9 (index 8)
    r, i = select_echoes(row, max_echoes=3, gap_m=0.3)
    np.testing.assert_array_equal(r[0], [1.0, 2.0, 4.9])
    np.testing.assert_array_equal(i[0], [5, 2, 8])
    r, _ = select_echoes(row, max_echoes=3, gap_m=1.5)
    np.testing.assert_array_equal(r[0], [1.0, 4.9, np.nan])
    r, _ = select_echoes(row, max_echoes=2, gap_m=0.3)
    np.testing.assert_array_equal(r[0], [1.0, 2.0])
    r, i = select_echoes(np.full((2, 4), inf))
    assert np.all(np.isnan(r))
    assert np.all(i == -1)


def _spec(**kw: float) -> UltrasonicSpec:
    args: dict[str, object] = {"range_noise_m": 0.0, "ray_step_rad": math.radians(0.1), "max_range_m": MAX_RANGE}
    args.update(kw)
    return UltrasonicSpec("test", SE2(), **args)  # type: ignore[arg-type]


def _echoes(world: World, spec: UltrasonicSpec) -> np.ndarray:
    out = simulate_ultrasonic(spec, world, np.zeros((1, 3)), np.random.default_rng(0))
    return np.asarray(out.echoes_m[0])


def test_two_walls_give_two_echoes() -> None:
    near = WorldObject("near", "wall", shapely.box(1.0, 0.05, 1.2, 1.0))
    far = WorldObject("far", "wall", shapely.box(2.5, -2.0, 2.7, -0.05))
    world = World("w", (near, far))
    e = _echoes(world, _spec())
    assert np.isfinite(e[:2]).all()
    assert np.isnan(e[2])
    assert e[0] == pytest.approx(math.hypot(1.0, 0.05), abs=0.003)
    assert e[1] == pytest.approx(math.hypot(2.5, 0.05), abs=0.003)
    assert np.isnan(_echoes(world, _spec(echo_gap_m=2.0))[1])
    one = _echoes(world, _spec(max_echoes=1))
    assert one.shape == (1,)
    assert one[0] == pytest.approx(math.hypot(1.0, 0.05), abs=0.003)


def test_a_small_post_echoes_only_inside_the_contour() -> None:
    r = 1.0
    a = boundary_angle(r)
    half = math.asin(0.01 / r)  # the post's angular half-size
    for angle, expected in ((a - half - math.radians(1.0), True), (a + half + math.radians(1.0), False)):
        post = WorldObject(
            "post", "post", shapely.Point(r * math.cos(angle), r * math.sin(angle)).buffer(0.01, quad_segs=8)
        )
        e = _echoes(World("w", (post,)), _spec())
        assert np.isfinite(e[0]) == expected, math.degrees(angle)
        if expected:
            assert e[0] == pytest.approx(r - 0.01, abs=0.002)


def test_nothing_in_range_gives_no_echo() -> None:
    wall = WorldObject("wall", "wall", shapely.box(5.0, -5.0, 5.5, 5.0))
    assert np.all(np.isnan(_echoes(World("w", (wall,)), _spec())))
