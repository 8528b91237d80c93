"""find_parking_spaces on hand-built Fences: the cases of issue #15 and a Hypothesis property."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import shapely
import shapely.affinity
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.typing import ArrayLike

from fencesctl.core.errors import PipelineConfigError
from fencesctl.core.transforms import SE2
from fencesctl.functions import (
    EDGES,
    ParkingParams,
    ParkingSpaces,
    SpaceKind,
    Trajectory,
    find_parking_spaces,
    first_complete,
)
from fencesctl.functions.parking import _boundary_turn
from fencesctl.functions.scene import BOUND_CODES
from tests.functions.scenes import box, build, outline, street

PARALLEL = ParkingParams(kinds=(SpaceKind.PARALLEL,))


def straight(length_m: float = 40.0, y_m: float = 0.0) -> Trajectory:
    x = np.linspace(0.0, length_m, int(length_m * 2) + 1)
    return Trajectory.from_points(np.column_stack([x, np.full_like(x, y_m)]))


def right_side(spaces: ParkingSpaces) -> ParkingSpaces:  # the cars are on the right of a drive along +x
    return spaces.take(np.flatnonzero(spaces.side == 1))


def test_gap_between_two_boxes_is_found_with_its_largest_length() -> None:
    # cars x 4..10 and 16.5..22 against a kerb at y = -5: a 6.5 m gap, 2 m deep up to the car fronts
    free, obstacles = street([(4.0, 10.0), (16.5, 22.0)], length_m=26.0)
    fences = build(free, obstacles, sigma_m=0.05)
    spaces = right_side(find_parking_spaces(fences, straight(26.0), PARALLEL))
    assert spaces.size == 1
    grow = 0.05 + 0.1  # 1 sigma + clearance off each car
    assert spaces.length_m[0] == pytest.approx(6.5 - 2 * grow, abs=0.1 + 1e-9)
    x = spaces.corners[0, :, 0]
    y = spaces.corners[0, :, 1]
    assert x.min() == pytest.approx(10.0 + grow, abs=0.1 + 1e-9)
    assert x.max() == pytest.approx(16.5 - grow, abs=0.1 + 1e-9)
    # pushed against the kerb zone, the kind's depth
    assert y.min() == pytest.approx(-5.0 + grow, abs=0.1 + 1e-9)
    assert y.max() - y.min() == pytest.approx(2.2)
    bounds = dict(zip(EDGES, spaces.bounds[0].tolist(), strict=True))
    assert BOUND_CODES[bounds["far"]] == "obstacle"
    assert BOUND_CODES[bounds["front"]] == "obstacle"
    assert BOUND_CODES[bounds["back"]] == "obstacle"
    assert BOUND_CODES[bounds["near"]] == "open"
    assert spaces.min_existence[0] == pytest.approx(0.9)
    # free from the kerb zone up to the lane clearance (half the vehicle width + 0.2 m)
    assert spaces.width_available_m[0] == pytest.approx(5.0 - grow - (0.95 + 0.2), abs=0.1 + 1e-9)


def test_gap_too_short_is_not_found() -> None:
    free, obstacles = street([(4.0, 10.0), (15.0, 22.0)], length_m=26.0)  # 5.0 m < 5.5 m + margins
    spaces = right_side(find_parking_spaces(build(free, obstacles), straight(26.0), PARALLEL))
    assert spaces.size == 0


def test_gap_cut_off_from_the_path_is_not_found() -> None:
    # the same 6.5 m gap between two car ends, but a wall at y = -2.25 separates it from the lane
    ends: list[ArrayLike] = [[(10.0, -5.0), (10.0, -2.0)], [(16.5, -5.0), (16.5, -2.0)], [(0.0, -5.0), (26.0, -5.0)]]
    gap = box(10.0, -5.0, 16.5, -2.5)
    lane = box(0.0, -2.0, 26.0, 5.0)
    wall = [(0.0, -2.25), (26.0, -2.25)]
    fences = build(shapely.union(gap, lane), [wall, *ends])
    spaces = right_side(find_parking_spaces(fences, straight(26.0), PARALLEL))
    assert spaces.size == 0
    # the control: without the wall the gap is reachable and found
    open_gap = shapely.union(box(10.0, -5.0, 16.5, -2.0), lane)
    found = right_side(find_parking_spaces(build(open_gap, ends), straight(26.0), PARALLEL))
    assert found.size == 1


def test_gap_bounded_by_the_field_of_view_says_so() -> None:
    # no kerb seen: free space between the cars ends at y = -4.95 where the sensors stopped seeing
    cars = [box(4.0, -5.0, 10.0, -3.0), box(16.5, -5.0, 22.0, -3.0)]
    free = shapely.difference(box(0.0, -4.95, 26.0, 5.0), shapely.union_all(cars))
    spaces = right_side(find_parking_spaces(build(free, [outline(c) for c in cars]), straight(26.0), PARALLEL))
    assert spaces.size == 1
    far = EDGES.index("far")
    assert BOUND_CODES[spaces.bounds[0, far]] == "field_of_view"
    assert BOUND_CODES[spaces.bounds[0, EDGES.index("front")]] == "obstacle"
    assert spaces.corners[0, :, 1].min() == pytest.approx(-4.95, abs=0.1 + 1e-9)


@pytest.mark.parametrize(("kerb_seen", "corner_arc"), [(False, False), (True, False), (True, True)])
def test_a_space_sticking_out_of_the_row_into_the_aisle_is_no_space(kerb_seen: bool, corner_arc: bool) -> None:
    # the cars' aisle sides at y = -3; free space between them reaches only to y = -4.3 (the
    # field of view), not to the kerb at y = -5: a 2.2 m space there would reach y = -2.1,
    # 0.9 m out of the row, into the aisle (gap_0 of the parking scene). An echo arc at the
    # front car's corner reaching out to y = -2.0 does not move the row's line
    cars = [box(4.0, -5.0, 10.0, -3.0), box(16.5, -5.0, 22.0, -3.0)]
    free = shapely.difference(box(0.0, -4.3, 26.0, 5.0), shapely.union_all(cars))
    kerb = [[(0.0, -5.0), (26.0, -5.0)]] if kerb_seen else []
    arc = [[(16.55, -3.1), (16.7, -2.0)]] if corner_arc else []
    fences = build(free, [*kerb, *arc, *[outline(c) for c in cars]])
    assert right_side(find_parking_spaces(fences, straight(26.0), PARALLEL)).size == 0
    # the rule is what rejects it: allowed 1 m out of line, the same free space holds it
    lenient = ParkingParams(kinds=(SpaceKind.PARALLEL,), max_protrusion_m=1.0)
    spaces = right_side(find_parking_spaces(fences, straight(26.0), lenient))
    assert spaces.size == 1
    assert spaces.corners[0, :, 1].max() == pytest.approx(-4.3 + 2.2, abs=0.1 + 1e-9)


@pytest.mark.parametrize(("front_car", "found"), [("flank", True), ("none", False)])
def test_a_car_whose_end_face_is_unmapped_still_closes_the_gap(front_car: str, found: bool) -> None:
    # no kerb seen (free space ends at the field of view, y = -4.95); the car behind the gap is
    # mapped whole, the one ahead only by its flank (its end face, seen by an oblique echo
    # only, left out of the map): its flank's end 0.15 m beyond the gap still bounds it
    cars = [box(4.0, -5.0, 10.0, -3.0), box(16.5, -5.0, 22.0, -3.0)]
    free = shapely.difference(box(0.0, -4.95, 26.0, 5.0), shapely.union_all(cars))
    flank = [[(16.5, -3.0), (22.0, -3.0)]] if front_car == "flank" else []
    fences = build(free, [outline(cars[0]), *flank])
    spaces = right_side(find_parking_spaces(fences, straight(26.0), PARALLEL))
    in_gap = [i for i in range(spaces.size) if shapely.covered_by(spaces.polygons[i], box(10.0, -5.0, 16.5, 0.0))]
    assert len(in_gap) == int(found)
    if found:
        bound = {e: BOUND_CODES[spaces.bounds[in_gap[0], EDGES.index(e)]] for e in EDGES}
        assert (bound["far"], bound["front"], bound["back"]) == ("field_of_view", "obstacle", "obstacle")


@pytest.mark.parametrize(("car_depth_m", "found"), [(2.0, True), (1.8, False)])
def test_a_space_against_the_kerb_may_stick_out_of_a_shallow_row_by_the_tolerance(
    car_depth_m: float, found: bool
) -> None:
    # pressed against the kerb's grown zone, a 2.2 m space sticks out of a row of cars
    # car_depth_m deep by 2.2 - car_depth_m (the clearance kept from the kerb not counted):
    # 0.2 m is within the 0.3 m tolerance, 0.4 m is not
    free, obstacles = street([(4.0, 10.0), (16.5, 22.0)], car_depth_m=car_depth_m, length_m=26.0)
    spaces = right_side(find_parking_spaces(build(free, obstacles), straight(26.0), PARALLEL))
    assert spaces.size == int(found)
    if found:
        assert spaces.corners[0, :, 1].min() == pytest.approx(-5.0 + 0.15, abs=0.1 + 1e-9)


def test_a_bay_whose_free_space_stops_short_of_the_wall_sticks_out_and_is_no_space() -> None:
    # cars parked across, fronts at y = -2.2, wall at y = -7; free space in the bay between
    # them reaches only to y = -6.2: a 5 m deep bay would reach y = -1.2, 1 m into the aisle
    cars = [box(6.0, -7.0, 8.0, -2.2), box(11.0, -7.0, 13.0, -2.2)]
    seen = shapely.union(box(0.0, -2.2, 20.0, 4.0), box(8.0, -6.2, 11.0, -2.0))
    fences = build(seen, [outline(c) for c in cars] + [[(0.0, -7.0), (20.0, -7.0)]])
    params = ParkingParams(kinds=(SpaceKind.PERPENDICULAR,))
    in_bay = box(8.0, -7.0, 11.0, 0.0)
    spaces = right_side(find_parking_spaces(fences, straight(20.0), params))
    assert not any(shapely.intersects(p, in_bay) for p in spaces.polygons)
    lenient = ParkingParams(kinds=(SpaceKind.PERPENDICULAR,), max_protrusion_m=1.5)
    spaces = right_side(find_parking_spaces(fences, straight(20.0), lenient))
    assert sum(bool(shapely.covered_by(p, in_bay)) for p in spaces.polygons) == 1


def test_low_existence_free_space_holds_no_space() -> None:
    free, obstacles = street([(4.0, 10.0), (16.5, 22.0)], length_m=26.0)
    fences = build(free, obstacles, free_existence=0.2)
    assert find_parking_spaces(fences, straight(26.0), PARALLEL).size == 0
    relaxed = ParkingParams(kinds=(SpaceKind.PARALLEL,), min_existence=0.1)
    assert right_side(find_parking_spaces(fences, straight(26.0), relaxed)).size == 1


def test_perpendicular_bay_between_cars_parked_across_the_road() -> None:
    # cars 2 m wide, 4.8 m deep, parked across; a 3 m bay between them at x 8..11
    cars = [box(6.0, -7.0, 8.0, -2.2), box(11.0, -7.0, 13.0, -2.2)]
    free = shapely.difference(box(0.0, -7.0, 20.0, 4.0), shapely.union_all(cars))
    obstacles = [outline(c) for c in cars] + [[(0.0, -7.0), (20.0, -7.0)]]
    params = ParkingParams(kinds=(SpaceKind.PERPENDICULAR,))
    spaces = right_side(find_parking_spaces(build(free, obstacles), straight(20.0), params))
    # the bay, and the open ground against the wall beyond each outer car (x < 6, x > 13), whose
    # other end is where the sensors stopped seeing (x = 0, x = 20): the ends of the row
    in_bay = [i for i in range(spaces.size) if shapely.covered_by(spaces.polygons[i], box(8.0, -7.0, 11.0, 0.0))]
    assert len(in_bay) == 1
    assert spaces.size == 3
    row_ends = sorted(
        (float(spaces.corners[i, :, 0].min()), float(spaces.corners[i, :, 0].max())) for i in range(3) if i != in_bay[0]
    )
    assert row_ends == [pytest.approx((0.0, 6.0 - 0.15), abs=0.1), pytest.approx((13.0 + 0.15, 20.0), abs=0.1)]
    strict = ParkingParams(kinds=(SpaceKind.PERPENDICULAR,), obstacle_sides=3)
    assert right_side(find_parking_spaces(build(free, obstacles), straight(20.0), strict)).size == 1
    i = in_bay[0]
    assert spaces.kind[i] == SpaceKind.PERPENDICULAR
    assert spaces.length_m[i] == pytest.approx(3.0 - 0.3, abs=0.1 + 1e-9)
    assert spaces.depth_m[i] == pytest.approx(5.0)


def test_space_is_turned_onto_a_slanted_kerb() -> None:
    angle = np.radians(8.0)
    free, obstacles = street([(4.0, 10.0), (16.5, 22.0)], length_m=26.0)
    fences = build(free, obstacles)
    rotated = fences.transformed(SE2(0.0, 0.0, angle), "odom")
    spaces = right_side(find_parking_spaces(rotated, straight(26.0, y_m=2.0), PARALLEL))
    gap = shapely.affinity.rotate(box(10.0, -5.0, 16.5, -2.0), angle, origin=(0, 0), use_radians=True)
    in_gap = [i for i in range(spaces.size) if shapely.covered_by(spaces.polygons[i], gap)]
    assert len(in_gap) == 1
    edge = spaces.corners[in_gap[0], 1] - spaces.corners[in_gap[0], 0]
    assert np.arctan2(edge[1], edge[0]) == pytest.approx(angle, abs=1e-6)


def test_a_space_turns_only_onto_a_boundary_whose_directions_agree() -> None:
    deg = np.radians
    nan = np.nan
    turns = np.array(
        [
            deg([8.0, 8.0, 8.1, 7.9, 8.0, nan, nan, nan, nan]),  # a straight slanted kerb: 8 deg
            deg([-13.0, 12.5, 15.0, 10.8, -44.1, -25.9, -18.0, 8.9, -16.4]),  # a jagged wall
            deg([5.0, 5.0, nan, nan, nan, nan, nan, nan, nan]),  # two probes only
        ]
    )
    agreed, med = _boundary_turn(turns)
    assert agreed.tolist() == [True, False, False]
    assert med[0] == pytest.approx(deg(8.0))


def test_first_complete_takes_the_earliest_set_that_held_the_space() -> None:
    free, obstacles = street([(4.0, 10.0), (16.5, 22.0)], length_m=26.0)
    early = find_parking_spaces(build(free, obstacles, stamp_ns=5), straight(26.0), PARALLEL)
    late = find_parking_spaces(build(free, obstacles, stamp_ns=9), straight(26.0), PARALLEL)
    empty = find_parking_spaces(build(box(0.0, -1.0, 26.0, 1.0), [], stamp_ns=1), straight(26.0), PARALLEL)
    merged = first_complete(late, [empty, early])
    assert merged.size == late.size
    assert set(merged.first_complete_ns.tolist()) == {5}


def test_params_are_validated() -> None:
    with pytest.raises(PipelineConfigError, match="min_existence"):
        ParkingParams(min_existence=1.5)
    with pytest.raises(PipelineConfigError, match="kinds"):
        ParkingParams(kinds=())
    with pytest.raises(PipelineConfigError, match="obstacle_sides"):
        ParkingParams(obstacle_sides=4)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    gaps=st.lists(st.floats(3.0, 9.0), min_size=2, max_size=3),
    cars=st.lists(st.floats(3.5, 6.0), min_size=3, max_size=3),
    sigma=st.floats(0.0, 0.4),
    depth=st.floats(1.5, 2.5),
    lane_y=st.floats(-0.5, 1.0),
)
def test_found_space_never_meets_an_obstacle_grown_by_its_sigma(
    gaps: list[float], cars: list[float], sigma: float, depth: float, lane_y: float
) -> None:
    x = 1.0
    spans = []
    for car, gap in zip(cars, [*gaps, 0.0], strict=False):
        spans.append((x, x + car))
        x += car + gap
    free, obstacles = street(spans, car_depth_m=depth, length_m=x + 2.0)
    fences = build(free, obstacles, sigma_m=sigma)
    params = ParkingParams(kinds=(SpaceKind.PARALLEL,))
    spaces = find_parking_spaces(fences, straight(x + 2.0, y_m=lane_y), params)
    lines = np.array([shapely.linestrings(np.asarray(o)) for o in obstacles], dtype=object)
    zones = shapely.buffer(lines, sigma)
    for polygon in spaces.polygons:
        assert not np.any(shapely.intersects(lines, polygon))
        assert not np.any(shapely.intersects(zones, polygon))
        assert shapely.covered_by(polygon, free)
    # in line with the cars: pressed against the kerb's zone (sigma + 0.1 m, refined to within
    # half a cell), the near side lies at most the tolerance beyond the cars' aisle sides
    for corners in right_side(spaces).corners:
        assert corners[:, 1].max() <= -5.0 + depth + params.max_protrusion_m + sigma + 0.1 + 0.05 + 1e-9
    # every gap long enough for the minimum space plus margins is found on the right
    right = right_side(spaces)
    for (_, end), (start, _) in itertools.pairwise(spans):
        gap_box = box(end, -5.0, start, -5.0 + depth)
        # found for sure when it is longer than the space + its margins + one search cell and
        # the row is deep enough for the space to stand in line with the cars (the tolerance)
        if start - end >= 5.5 + 2 * (sigma + 0.1) + 0.1 and depth >= 2.2 - params.max_protrusion_m + 0.05:
            hit = [shapely.intersection(p, gap_box).area > 0 for p in right.polygons]
            assert any(hit), (spans, sigma, depth)


def test_a_gap_needs_two_obstacle_sides_of_its_far_side_and_ends() -> None:
    # 8 m of free space against a kerb, ending unseen at both ends: only the kerb delimits it
    kerb: ArrayLike = [(0.0, -5.0), (12.0, -5.0)]
    fences = build(box(0.0, -5.0, 8.0, 5.0), [[(0.0, -5.0), (8.0, -5.0)]])
    assert right_side(find_parking_spaces(fences, straight(8.0), PARALLEL)).size == 0
    # the kerb behind it and a car at one end (the end of a row): a gap, its other end unseen
    car = box(8.0, -5.0, 12.0, -3.0)
    fences = build(shapely.difference(box(0.0, -5.0, 12.0, 5.0), car), [kerb, outline(car)])
    spaces = right_side(find_parking_spaces(fences, straight(12.0), PARALLEL))
    assert spaces.size == 1
    bound = {e: BOUND_CODES[spaces.bounds[0, EDGES.index(e)]] for e in EDGES}
    assert (bound["far"], bound["front"], bound["back"]) == ("obstacle", "obstacle", "field_of_view")
    assert spaces.length_m[0] == pytest.approx(8.0 - 0.15, abs=0.1 + 1e-9)  # all the free length seen
    # ... not when all three outer sides must be obstacles
    three = ParkingParams(kinds=(SpaceKind.PARALLEL,), obstacle_sides=3)
    assert right_side(find_parking_spaces(fences, straight(12.0), three)).size == 0
    # free ground beside the end car with nothing seen behind it (no kerb, free space ends at
    # the field of view at y = -4.95): no gap, unless one obstacle side is enough
    fences = build(shapely.difference(box(0.0, -4.95, 12.0, 5.0), car), [outline(car)])
    assert right_side(find_parking_spaces(fences, straight(12.0), PARALLEL)).size == 0
    one = ParkingParams(kinds=(SpaceKind.PARALLEL,), obstacle_sides=1)
    spaces = right_side(find_parking_spaces(fences, straight(12.0), one))
    assert spaces.size == 1
    assert BOUND_CODES[spaces.bounds[0, EDGES.index("far")]] == "field_of_view"


def test_a_space_is_pushed_to_the_kerb_where_the_free_space_shallows_out_towards_an_unseen_end() -> None:
    # the end of a row: kerb at y = -5, a car at x 8..12; towards x = 0 the free space's lower
    # edge rises (field of view) from the kerb at x = 2 to y = -3.4 at x = 0
    car = box(8.0, -5.0, 12.0, -3.0)
    seen = shapely.Polygon([(0.0, -3.4), (2.0, -5.0), (12.0, -5.0), (12.0, 5.0), (0.0, 5.0)])
    fences = build(shapely.difference(seen, car), [[(0.0, -5.0), (12.0, -5.0)], outline(car)])
    spaces = right_side(find_parking_spaces(fences, straight(12.0), PARALLEL))
    assert spaces.size == 1
    y, x = spaces.corners[0, :, 1], spaces.corners[0, :, 0]
    # deepest where 5.5 m of stations reach side by side: x >= 8 - 0.15 - 5.5 + 0.2 (refined),
    # where the field-of-view edge is below y = -4.6; not out at the shallowest station (-3.4)
    assert y.min() < -4.6
    assert spaces.length_m[0] >= 5.5
    assert x.max() == pytest.approx(8.0 - 0.15, abs=0.1 + 1e-9)
    assert shapely.covered_by(spaces.polygons[0], seen)


def test_cars_beyond_the_uncertain_band_still_delimit_the_gap() -> None:
    # fused free space stops 0.8 m short of each car's end (the band fusion leaves neither free
    # nor occupied): the cars' polylines lie beyond the free edge and still bound the gap
    cars = [box(4.0, -5.0, 10.0, -3.0), box(17.5, -5.0, 23.0, -3.0)]
    lane = box(0.0, -3.0, 27.0, 5.0)
    free = shapely.union(lane, box(10.8, -5.0, 16.7, -3.0))
    fences = build(free, [[(0.0, -5.0), (27.0, -5.0)], *[outline(c) for c in cars]])
    spaces = right_side(find_parking_spaces(fences, straight(27.0), PARALLEL))
    assert spaces.size == 1
    assert spaces.length_m[0] == pytest.approx(5.9, abs=0.1 + 1e-9)
    assert {BOUND_CODES[spaces.bounds[0, EDGES.index(e)]] for e in ("front", "back")} == {"obstacle"}
    # reaching only 0.3 m beyond its ends, the finder sees two field-of-view ends: no gap
    near_only = ParkingParams(kinds=(SpaceKind.PARALLEL,), obstacle_reach_m=0.3)
    assert right_side(find_parking_spaces(fences, straight(27.0), near_only)).size == 0


def test_a_gap_running_past_a_turn_is_found_from_the_stretch_before_it() -> None:
    # the drive turns left (radius 3 m) at x = 14, before the gap x 10..17 ends: the straight
    # stretch, extended beyond its end, still measures the whole gap
    free, obstacles = street([(4.0, 10.0), (17.0, 22.0)], length_m=26.0)
    fences = build(free, obstacles)
    angle = np.linspace(0.0, 0.5 * np.pi, 12)
    arc = np.column_stack([14.0 + 3.0 * np.sin(angle), 3.0 - 3.0 * np.cos(angle)])
    path = np.vstack([np.column_stack([np.arange(0.0, 14.0, 0.5), np.zeros(28)]), arc])
    spaces = right_side(find_parking_spaces(fences, Trajectory.from_points(path), PARALLEL))
    in_gap = [i for i in range(spaces.size) if shapely.covered_by(spaces.polygons[i], box(10.0, -5.0, 17.0, 0.0))]
    assert len(in_gap) == 1
    assert spaces.length_m[in_gap[0]] == pytest.approx(7.0 - 0.3, abs=0.1 + 1e-9)
