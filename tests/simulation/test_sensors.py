from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from fencesctl.core.transforms import SE2
from fencesctl.simulation.sensors import (
    LidarSpec,
    UltrasonicSpec,
    lidar_fans,
    sensor_poses,
    simulate_lidar,
    simulate_ultrasonic,
    vehicle_rig,
)
from fencesctl.simulation.world import World, WorldObject

ORIGIN = np.zeros((1, 3))


def wall(name: str, x0: float, *, dark: bool = False, low: bool = False) -> WorldObject:
    return WorldObject(name, "wall", shapely.box(x0, -200.0, x0 + 0.5, 200.0), lidar_returns=not dark, low=low)


def scan(world: World, spec: LidarSpec | None = None, poses: np.ndarray = ORIGIN, seed: int = 0) -> np.ndarray:
    s = spec or LidarSpec(range_noise_m=0.0)
    return simulate_lidar(s, world, poses, np.random.default_rng(seed)).ranges_m


def test_lidar_range_to_a_wall_is_exact() -> None:
    spec = LidarSpec(range_noise_m=0.0)
    r = scan(World("w", (wall("w", 5.0),)), spec)[0]
    np.testing.assert_allclose(r, 5.0 / np.cos(spec.angles_rad), rtol=0, atol=1e-9)


def test_lidar_mount_and_pose_are_applied() -> None:
    spec = LidarSpec(range_noise_m=0.0, mount=SE2(1.0, 0.0, 0.0))
    pose = np.array([[-2.0, 3.0, 0.0]])
    r = scan(World("w", (wall("w", 5.0),)), spec, pose)[0]
    np.testing.assert_allclose(r, 6.0 / np.cos(spec.angles_rad), rtol=0, atol=1e-9)
    np.testing.assert_allclose(
        sensor_poses(np.array([[0.0, 0.0, math.pi / 2]]), SE2(1.0, 0.0, 0.1)),
        [[0.0, 1.0, math.pi / 2 + 0.1]],
        atol=1e-12,
    )


def test_dark_objects_give_no_return_and_hide_what_is_behind() -> None:
    r = scan(World("w", (wall("dark", 5.0, dark=True), wall("behind", 9.0))))[0]
    assert np.all(np.isinf(r))


def test_low_objects_are_passed_over_by_the_lidar() -> None:
    spec = LidarSpec(range_noise_m=0.0)
    r = scan(World("w", (wall("kerb", 2.0, low=True), wall("behind", 9.0))), spec)[0]
    np.testing.assert_allclose(r, 9.0 / np.cos(spec.angles_rad), atol=1e-9)


def test_beyond_range_is_inf() -> None:
    r = scan(World("w", (wall("far", 80.0),)))[0]
    assert np.all(np.isinf(r))
    spec = LidarSpec(range_noise_m=0.0)
    r = scan(World("w", (wall("w", 30.0),)), spec)[0]
    expect = 30.0 / np.cos(spec.angles_rad)
    np.testing.assert_array_equal(np.isinf(r), expect > 75.0)


def test_lidar_noise_has_the_configured_sigma_and_follows_the_seed() -> None:
    spec = LidarSpec(range_noise_m=0.05)
    world = World("w", (wall("w", 5.0),))
    poses = np.zeros((60, 3))
    a = scan(world, spec, poses, seed=7)
    b = scan(world, spec, poses, seed=7)
    c = scan(world, spec, poses, seed=8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    err = a - 5.0 / np.cos(spec.angles_rad)[None, :]
    assert err.std() == pytest.approx(0.05, rel=0.05)
    assert abs(err.mean()) < 0.005


def test_lidar_fan_is_the_visible_region() -> None:
    room = WorldObject("room", "wall", shapely.box(-5.5, -5.5, 5.5, 5.5).difference(shapely.box(-5, -5, 5, 5)))
    spec = LidarSpec(range_noise_m=0.0)
    scans = simulate_lidar(spec, World("room", (room,)), ORIGIN, np.random.default_rng(0))
    fan = lidar_fans(spec, scans)[0]
    # sector |angle| <= 80 deg of the 10 m square around the sensor: 2 * (12.5 + 0.5 * 5 * (5 - 5 / tan 80))
    assert fan.area == pytest.approx(2 * (12.5 + 0.5 * 5 * (5 - 5 / math.tan(math.radians(80)))), rel=1e-9)


def test_ultrasound_echoes_from_low_and_dark_objects() -> None:
    spec = UltrasonicSpec("u", SE2(), range_noise_m=0.0)
    for obj in (wall("kerb", 2.0, low=True), wall("dark", 2.0, dark=True)):
        out = simulate_ultrasonic(spec, World("w", (obj,)), ORIGIN, np.random.default_rng(0))
        assert out.echoes_m[0, 0] == pytest.approx(2.0, abs=1e-9)
        assert out.amplitudes[0, 0] > 1.0


def test_vehicle_rig_layout() -> None:
    rig = vehicle_rig()
    names = [u.name for u in rig.ultrasonics]
    assert len(names) == 12
    assert len(set(names)) == 12
    assert sum(n.startswith("front") for n in names) == 4
    assert sum(n.startswith("rear") for n in names) == 4
    assert sum(n.startswith(("left", "right")) for n in names) == 4
    fp = rig.footprint()
    for u in rig.ultrasonics:  # every transducer sits on the body outline, looking outwards
        p = shapely.Point(u.mount.x_m, u.mount.y_m)
        assert fp.exterior.distance(p) < 0.2
        ahead = shapely.Point(
            u.mount.x_m + 0.3 * math.cos(u.mount.yaw_rad), u.mount.y_m + 0.3 * math.sin(u.mount.yaw_rad)
        )
        assert not fp.contains(ahead)
    assert len({u.phase_s for u in rig.ultrasonics}) == 12


def test_lidar_fan_never_covers_the_shadow_behind_an_object() -> None:
    post = WorldObject("post", "post", shapely.box(3.0, 0.013, 3.5, 0.52))
    spec = LidarSpec(range_noise_m=0.0)
    scans = simulate_lidar(spec, World("w", (post, wall("w", 10.0))), ORIGIN, np.random.default_rng(0))
    fan = lidar_fans(spec, scans)[0]
    # everything behind the post (x > 3.5) inside the angles it subtends from the sensor
    shadow = shapely.Polygon(
        [(3.5, 0.013 * 3.5 / 3.0), (10.0, 0.013 * 10 / 3.0), (10.0, 0.52 * 10 / 3.0), (3.5, 0.52 * 3.5 / 3.0)]
    )
    assert fan.intersection(shadow).area < 1e-9
    assert fan.is_valid
    # and in front of the wall away from the post, the fan reaches the wall
    assert fan.contains(shapely.Point(9.9, -1.0))
