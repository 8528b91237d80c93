"""Parking rows -> free gaps: hand-built rows, low objects, orientation, and the parking scene."""

from __future__ import annotations

from typing import Any, cast

import numpy as np
import pytest
import shapely

from fencesctl.core.errors import FencesValidationError
from fencesctl.core.truth import ParkingGaps, ParkingKind
from fencesctl.simulation.parking import ParkingRow, parking_gaps, row_gaps, with_observed_fraction
from fencesctl.simulation.scenarios import scenario
from fencesctl.simulation.world import World, WorldObject


def box(name: str, x0: float, y0: float, x1: float, y1: float, *, low: bool = False) -> WorldObject:
    return WorldObject(name, "car", shapely.box(x0, y0, x1, y1), low=low)


ROW = ParkingRow("r", ParkingKind.PARALLEL, (0.0, 0.0), (20.0, 0.0), 2.0, "kerb")


def test_gaps_between_two_cars_are_the_uncovered_stretches() -> None:
    world = World("w", (box("a", 2.0, 0.1, 6.5, 1.9), box("b", 10.0, 0.1, 14.5, 1.9), box("far", 0, 5, 20, 6)))
    gaps = row_gaps(ROW, world)
    # [0, 2] (2.0 m, exactly the minimum), [6.5, 10] and [14.5, 20]; "far" lies outside the strip
    np.testing.assert_allclose(gaps.length_m, [2.0, 3.5, 5.5])
    np.testing.assert_allclose(gaps.centre_x_m, [1.0, 8.25, 17.25])
    np.testing.assert_allclose(gaps.centre_y_m, [1.0, 1.0, 1.0])
    np.testing.assert_allclose(gaps.depth_m, 2.0)
    assert gaps.names == ("r_gap_0", "r_gap_1", "r_gap_2")
    assert gaps.start_object == ("", "a", "b")
    assert gaps.end_object == ("a", "b", "")
    assert gaps.back_object == ("kerb",) * 3
    assert gaps.kinds == (ParkingKind.PARALLEL,) * 3
    assert np.all(np.isnan(gaps.observed_fraction))
    np.testing.assert_allclose(gaps.corners_m()[1], [[6.5, 0.0], [10.0, 0.0], [10.0, 2.0], [6.5, 2.0]])


def test_short_stretches_and_low_objects_do_not_make_or_split_gaps() -> None:
    world = World(
        "w",
        (
            box("a", 1.0, 0.1, 6.0, 1.9),
            box("b", 7.0, 0.1, 12.0, 1.9),  # 1 m between bumpers: no gap
            box("stop", 14.0, 0.1, 15.0, 0.3, low=True),  # a wheel stop inside the gap
            box("c", 17.0, 0.1, 20.0, 1.9),
        ),
    )
    gaps = row_gaps(ROW, world)
    np.testing.assert_allclose(gaps.length_m, [5.0])  # 12 .. 17, the 1 m stretches dropped
    assert (gaps.start_object, gaps.end_object) == (("b",), ("c",))


def test_overlapping_objects_merge_and_the_nearest_names_bound_the_gap() -> None:
    world = World("w", (box("long", 0.0, 0.5, 8.0, 1.0), box("short", 3.0, 0.5, 5.0, 1.5), box("z", 12, 0, 13, 1)))
    gaps = row_gaps(ROW, world)
    np.testing.assert_allclose(gaps.length_m, [4.0, 7.0])
    assert gaps.start_object == ("long", "z")


def test_the_gap_frame_points_to_the_aisle_on_the_left_of_the_row() -> None:
    # back line along y = 10 running towards -x: the aisle (left of the direction) is at y < 10
    row = ParkingRow("n", ParkingKind.PERPENDICULAR, (20.0, 10.0), (0.0, 10.0), 5.0, "wall")
    world = World("w", (box("a", 4.0, 5.5, 6.0, 10.0),))
    gaps = row_gaps(row, world)
    np.testing.assert_allclose(gaps.length_m, [14.0, 4.0])  # 20 .. 6 and 4 .. 0 along the row
    np.testing.assert_allclose(gaps.centre_y_m, [7.5, 7.5])
    np.testing.assert_allclose(gaps.yaw_rad, np.pi)
    corners = gaps.corners_m()[0]
    np.testing.assert_allclose(corners[:2, 1], [10.0, 10.0], atol=1e-12)  # back-start, back-end on the wall
    np.testing.assert_allclose(corners[2:, 1], [5.0, 5.0], atol=1e-12)  # the aisle side
    assert shapely.LinearRing(corners).is_ccw
    assert gaps.start_object == ("", "a")
    assert gaps.end_object == ("a", "")


def test_observed_fraction_is_the_area_share_inside_the_observable_region() -> None:
    gaps = row_gaps(ROW, World("w", (box("a", 10.0, 0.0, 14.0, 2.0),)))
    seen = shapely.box(0.0, 0.0, 5.0, 1.0)  # half the depth of the first half of gap 0 (0..10)
    got = with_observed_fraction(gaps, seen).observed_fraction
    np.testing.assert_allclose(got, [0.25, 0.0])


def test_parking_gaps_validate_their_columns() -> None:
    two = [0.0, 0.0]
    with pytest.raises(FencesValidationError, match="length_m has 1 values, expected 2"):
        ParkingGaps(
            names=("a", "b"),
            kinds=(ParkingKind.PARALLEL, ParkingKind.PARALLEL),
            centre_x_m=np.array(two),
            centre_y_m=np.array(two),
            yaw_rad=np.array(two),
            length_m=np.array([1.0]),
            depth_m=np.array([1.0, 1.0]),
        )
    one = np.ones(1)
    with pytest.raises(FencesValidationError, match="kind must be one of"):
        ParkingGaps(
            names=("a",),
            kinds=cast("Any", ("diagonal",)),
            centre_x_m=one,
            centre_y_m=one,
            yaw_rad=one,
            length_m=one,
            depth_m=one,
        )
    with pytest.raises(FencesValidationError, match="start != end"):
        ParkingRow("x", ParkingKind.PARALLEL, (1.0, 1.0), (1.0, 1.0), 2.0)


def test_the_parking_scene_names_its_gaps_and_they_are_free() -> None:
    sc = scenario("parking")
    world, _ = sc.in_odom()
    gaps = sc.parking_gaps_in_odom(world)
    between = [i for i in range(len(gaps)) if gaps.start_object[i] and gaps.end_object[i]]
    kinds = [gaps.kinds[i] for i in between]
    lengths = sorted(float(gaps.length_m[i]) for i in between if gaps.kinds[i] == ParkingKind.PARALLEL)
    assert lengths == pytest.approx([4.0, 6.0, 7.0])  # too short, tight, comfortable
    assert ParkingKind.PERPENDICULAR in kinds
    boxes = shapely.polygons(gaps.corners_m())
    solid = shapely.union_all([o.polygon for o in world.objects if not o.low])
    assert np.all(shapely.area(shapely.intersection(boxes, solid)) < 1e-6)
    # each gap between cars touches both of them (bumper to bumper / flank to flank)
    by_name = {o.name: o.polygon for o in world.objects}
    for i in between:
        for name in (gaps.start_object[i], gaps.end_object[i]):
            assert shapely.distance(boxes[i], by_name[name]) < 1e-6


def test_the_parking_scenes_kerb_side_lane_holds_a_parallel_space() -> None:
    sc = scenario("parking")  # the map frame: the kerb face at y = -4.4, the cars' flanks at -2.1
    gaps = parking_gaps(sc.parking_rows, sc.world)
    parallel = gaps.select(np.array([k == ParkingKind.PARALLEL for k in gaps.kinds]))
    np.testing.assert_allclose(parallel.depth_m, 2.3)
    np.testing.assert_allclose(parallel.centre_y_m, -4.4 + 1.15)
    by_name = {o.name: o.polygon for o in sc.world.objects}
    kerb, cars = by_name["kerb_south"], [p for n, p in by_name.items() if n.startswith("car_parallel")]
    assert kerb.bounds[3] == pytest.approx(-4.4)  # the back line is the kerb's face
    assert {round(c.bounds[1] - kerb.bounds[3], 9) for c in cars} == {0.5}  # cars 0.5 m off the kerb
    assert {round(c.bounds[3], 9) for c in cars} == {-2.1}  # the aisle line
    # a default 5.5 m x 2.2 m space fits inside the 7.0 m gap with 0.1 m to spare across it
    i = int(np.argmin(np.abs(parallel.length_m - 7.0)))
    x = float(parallel.centre_x_m[i])
    space = shapely.box(x - 2.75, -4.35, x + 2.75, -2.15)
    assert shapely.polygons(parallel.corners_m()[i]).contains(space)
    assert not space.intersects(shapely.union_all([kerb, *cars]))


def test_street_gaps_match_its_layout() -> None:
    sc = scenario("street")
    gaps = parking_gaps(sc.parking_rows, sc.world)  # in the map frame
    inner = gaps.select([bool(a and b) for a, b in zip(gaps.start_object, gaps.end_object, strict=True)])
    assert sorted(inner.length_m.round(6).tolist()) == [6.5, 6.5, 6.5, 8.5]
    south = inner.select(np.array([n.startswith("south") for n in inner.names]))
    np.testing.assert_allclose(np.sort(south.centre_x_m), [39.5, 61.5])  # x 36.25..42.75 and 58.25..64.75
    np.testing.assert_allclose(south.centre_y_m, -6.05)  # kerb face -7.0 to the cars' flanks -5.1


def test_gaps_in_odom_move_with_the_start_pose() -> None:
    sc = scenario("street")  # starts at (5, -3) heading +x: odom = map shifted by (-5, +3)
    in_map = parking_gaps(sc.parking_rows, sc.world)
    in_odom = sc.parking_gaps_in_odom()
    np.testing.assert_allclose(in_odom.centre_x_m, in_map.centre_x_m - 5.0)
    np.testing.assert_allclose(in_odom.centre_y_m, in_map.centre_y_m + 3.0)
    np.testing.assert_allclose(in_odom.length_m, in_map.length_m)
    assert in_odom.names == in_map.names
