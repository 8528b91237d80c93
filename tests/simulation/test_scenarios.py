from __future__ import annotations

import numpy as np
import pytest
import shapely

from fencesctl.core.errors import FencesValidationError
from fencesctl.core.transforms import SE2
from fencesctl.core.truth import ParkingKind
from fencesctl.simulation.scenarios import SCENARIOS, scenario


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_vehicle_never_touches_an_obstacle(name: str) -> None:
    sc = scenario(name)
    world, drive = sc.in_odom()
    # loops, but for the parking search, which passes its row from the west wall on and stops
    assert drive.path.closed == (name != "parking")
    assert drive.path.start == SE2()
    t = np.arange(0.0, drive.path.length_m / drive.speed_m_s, 0.25)
    poses = drive.poses_at(t)
    fp = sc.rig.footprint()
    bodies = [shapely.transform(fp, SE2(*map(float, p)).apply) for p in poses]
    solid = world.union()
    assert not np.any(shapely.intersects(np.array(bodies, dtype=object), solid))


def test_the_parking_search_passes_the_whole_kerb_side_row() -> None:
    sc = scenario("parking")
    world, drive = sc.in_odom()
    gaps = sc.parking_gaps_in_odom(world)
    parallel = gaps.select(np.array([k == ParkingKind.PARALLEL for k in gaps.kinds]))
    ends = parallel.centre_x_m[:, None] + 0.5 * np.array([-1.0, 1.0]) * parallel.length_m[:, None]
    # the right side sensors while the vehicle heads east along the row (its first leg)
    mounts = [u.mount for u in sc.rig.ultrasonics if u.name in ("right_front", "right_rear")]
    poses = drive.poses_at(np.arange(0.0, drive.path.segments[0].length_m + 1e-9, 0.1))
    x = np.array([[(SE2(*map(float, p)) @ m).x_m for m in mounts] for p in poses[::50]])
    west_wall = float(ends.min())  # the first gap runs from the west wall's face
    assert west_wall == pytest.approx(-1.5)  # the wall's face 1.5 m behind the start (map x -10 vs -8.5)
    assert x.min() - west_wall <= 2.0  # the rear side sensor starts 1.65 m from the wall
    assert x.max() >= float(ends[:-1, 1].max())  # and passes every gap between cars


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_worlds_have_the_promised_objects(name: str) -> None:
    sc = scenario(name)
    materials = {o.material for o in sc.world.objects}
    assert any(not o.lidar_returns for o in sc.world.objects), "a dark object"
    assert any(o.low for o in sc.world.objects), "a low object"
    assert "wall" in materials
    assert 1.0 <= sc.speed_m_s <= 5.0


def test_street_has_free_parking_spaces_between_parked_cars() -> None:
    sc = scenario("street")
    south = sorted(o.polygon.bounds[0] for o in sc.world.objects if o.name.startswith("car_south"))
    ends = sorted(o.polygon.bounds[2] for o in sc.world.objects if o.name.startswith("car_south"))
    gaps = np.array(south[1:]) - np.array(ends[:-1])
    assert (gaps > 6.0).sum() == 2  # room for a 4.6 m car plus manoeuvring
    assert {"car", "dark_car", "kerb", "post", "wall"} <= {o.material for o in sc.world.objects}


def test_in_odom_puts_the_start_at_the_origin() -> None:
    sc = scenario("car_park")
    world, _ = sc.in_odom()
    start = sc.map_from_odom
    a = sc.world.objects[5].polygon
    b = world.objects[5].polygon
    moved = shapely.transform(a, start.inverse().apply)
    assert moved.equals_exact(b, 1e-9)


def test_unknown_scenario_lists_the_known_ones() -> None:
    with pytest.raises(FencesValidationError, match="car_park, indoor, parking, street"):
        scenario("moon")
