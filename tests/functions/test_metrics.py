"""metrics/functions.py: parking precision / recall and corridor boundary error, hand-computed."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import shapely
import shapely.affinity

from fencesctl.core.truth import Corridor, GroundTruth, ParkingGaps, ParkingKind, PolygonSet
from fencesctl.functions import DEFAULT_SIZES
from fencesctl.metrics.functions import (
    ParkingMetrics,
    best_fitting_rectangles,
    corridor_metrics,
    gap_room,
    gaps_large_enough,
    parking_metrics,
    placed_without_drift,
    seen_free_region,
)
from fencesctl.metrics.geometry import polygon_set_geometry

SIZES = {k.value: v for k, v in DEFAULT_SIZES.items()}


KERB_Y = -4.0
AISLE_Y = -1.7
"""The hand-built row: back line (kerb face) at y = -4, aisle line (cars' flanks) at y = -1.7: 2.3 m deep."""


def truth(
    gap_lengths: list[float],
    *,
    kerb: bool = True,
    observable: shapely.Geometry | None = None,
    observable_low: shapely.Geometry | None = None,
) -> GroundTruth:
    # gaps along y in [-4, -1.7] (back line at -4, aisle above), 5 m cars before each gap, a
    # 0.15 m kerb behind the back line; the sensors saw the whole row (y -6 .. 3) unless told
    x = 0.0
    centres = []
    cars = []
    for length in gap_lengths:
        cars.append([[(x - 5.0, KERB_Y), (x, KERB_Y), (x, AISLE_Y), (x - 5.0, AISLE_Y)]])
        centres.append(x + 0.5 * length)
        x += length + 5.0
    if kerb:
        cars.append([[(-5.0, KERB_Y - 0.15), (x, KERB_Y - 0.15), (x, KERB_Y), (-5.0, KERB_Y)]])
    n = len(gap_lengths)
    gaps = ParkingGaps(
        names=tuple(f"g{i}" for i in range(n)),
        kinds=(ParkingKind.PARALLEL,) * n,
        centre_x_m=np.array(centres),
        centre_y_m=np.full(n, 0.5 * (KERB_Y + AISLE_Y)),
        yaw_rad=np.zeros(n),
        length_m=np.array(gap_lengths),
        depth_m=np.full(n, AISLE_Y - KERB_Y),
    )
    s = np.arange(0.0, 10.0, 1.0)
    corridor = Corridor(s, s, np.zeros_like(s), np.zeros_like(s), np.full_like(s, 3.0), np.full_like(s, np.nan), 20.0)
    seen = shapely.box(-6.0, -6.0, x + 1.0, 3.0) if observable is None else observable
    return GroundTruth(
        "odom",
        PolygonSet.from_rings(cars),
        _polygon_set(seen),
        parking_gaps=gaps,
        corridor=corridor,
        observable_low=None if observable_low is None else _polygon_set(observable_low),
    )


def _polygon_set(geometry: shapely.Geometry) -> PolygonSet:
    parts = shapely.get_parts(geometry)
    return PolygonSet.from_rings(
        [[np.asarray(p.exterior.coords)[:-1], *(np.asarray(r.coords)[:-1] for r in p.interiors)] for p in parts]
    )


def score(t: GroundTruth, spaces: list[shapely.Polygon], kind: str = "parallel") -> ParkingMetrics:
    return parking_metrics(np.array(spaces, dtype=object), [kind] * len(spaces), t, SIZES)


def test_a_correct_single_car_space_in_a_long_gap_matches_its_best_fitting_rectangle() -> None:
    t = truth([14.75, 4.0])  # an end-of-row gap x 0..14.75; the 4 m gap is too short
    space = shapely.box(1.0, -3.9, 6.5, -1.7)  # 5.5 x 2.2 m, 0.1 m off the kerb
    whole_gap = shapely.box(0.0, KERB_Y, 14.75, AISLE_Y)
    assert space.intersection(whole_gap).area / space.union(whole_gap).area < 0.4  # the old rule missed it
    m = score(t, [space])
    assert (m.parking_gaps_large_enough, m.parking_matched_spaces, m.parking_found_gaps) == (1, 1, 1)
    assert (m.parking_precision, m.parking_recall) == (1.0, 1.0)
    assert m.parking_mean_iou == pytest.approx(1.0)  # the fitted rectangle is the space itself
    assert m.spaces_on_obstacles == 0


def test_two_spaces_in_a_double_gap_both_count_and_the_gap_once() -> None:
    t = truth([12.0])
    m = score(t, [shapely.box(0.3, -3.9, 5.8, -1.7), shapely.box(6.2, -3.9, 11.7, -1.7)])
    assert (m.parking_matched_spaces, m.parking_found_gaps, m.parking_precision, m.parking_recall) == (2, 1, 1.0, 1.0)


def test_the_best_fitting_rectangle_is_clamped_into_the_gap() -> None:
    t = truth([7.0, 9.0])  # g0 x 0..7, g1 x 12..21
    spaces = np.array(
        [
            shapely.box(-1.0, -3.6, 8.0, -1.4),  # 9 m long, 0.3 m into the aisle: length -> 7, pushed back
            shapely.box(18.0, -3.9, 23.5, -1.7),  # runs 2.5 m past g1's end: slid back inside
        ],
        dtype=object,
    )
    fitted = best_fitting_rectangles(spaces, t.parking_gaps, np.array([0, 1]))
    assert fitted[0].normalize().equals_exact(shapely.box(0.0, -3.9, 7.0, -1.7).normalize(), 1e-9)
    assert fitted[1].normalize().equals_exact(shapely.box(15.5, -3.9, 21.0, -1.7).normalize(), 1e-9)
    # a row running towards -x (aisle at y < 10): the clamp works in the gap's own frame
    gaps = ParkingGaps(("n",), (ParkingKind.PERPENDICULAR,), np.array([10.0]), np.array([7.5]), np.array([np.pi]),
                       np.array([4.0]), np.array([5.0]))  # fmt: skip
    bay = shapely.box(11.0, 4.0, 13.5, 9.0)  # 2.5 wide, 1 m into the aisle and 1 m past the +x end
    got = best_fitting_rectangles(np.array([bay], dtype=object), gaps, np.array([0]))[0]
    assert got.normalize().equals_exact(shapely.box(9.5, 5.0, 12.0, 10.0).normalize(), 1e-9)


def test_a_space_slightly_into_the_aisle_counts_one_far_into_it_does_not() -> None:
    t = truth([7.0])
    slight = shapely.box(0.75, -3.6, 6.25, -1.4)  # 0.3 m beyond the aisle line
    m = score(t, [slight])
    assert m.parking_precision == 1.0
    assert m.parking_mean_iou == pytest.approx(1.9 / 2.5)  # fitted y -3.9 .. -1.7: overlap 1.9 of 2.5 m
    far = shapely.box(0.75, -2.9, 6.25, -0.7)  # 1 m beyond: 0.5 m of its 2.2 m depth outside the open gap
    assert score(t, [far]).parking_matched_spaces == 0


def test_a_space_on_a_car_or_the_kerb_or_of_another_kind_never_matches() -> None:
    t = truth([14.75])
    on_car = shapely.box(-0.5, -3.9, 5.0, -1.7)  # 0.5 m onto the car at x -5..0 (1.1 m2)
    on_kerb = shapely.box(3.0, -4.1, 8.5, -1.9)  # 0.1 m onto the kerb (0.55 m2)
    m = score(t, [on_car, on_kerb])
    assert (m.parking_matched_spaces, m.parking_precision, m.parking_recall) == (0, 0.0, 0.0)
    assert m.spaces_on_obstacles == 2
    assert score(t, [shapely.box(1.0, -3.9, 6.5, -1.7)], "perpendicular").parking_matched_spaces == 0
    # a space turned 45 deg: its fitted rectangle is straight, the IoU below 0.5
    turned = np.array([shapely.affinity.rotate(shapely.box(4.0, -3.95, 9.5, -1.75), 45.0)], dtype=object)
    fitted = best_fitting_rectangles(turned, t.parking_gaps, np.array([0]))
    assert fitted[0].normalize().equals_exact(shapely.box(4.0, -3.95, 9.5, -1.75).normalize(), 1e-9)
    inter = shapely.area(shapely.intersection(turned, fitted))
    assert inter / shapely.area(shapely.union(turned, fitted)) < 0.4
    assert score(truth([14.75], kerb=False), list(turned)).parking_matched_spaces == 0
    none = parking_metrics(np.zeros(0, dtype=object), [], t, SIZES)
    assert np.isnan(none.parking_precision)
    assert none.parking_recall == 0.0


def test_recall_counts_the_gaps_seen_free_for_every_class_and_reports_the_long_enough_ones_beside() -> None:
    # gaps x 0..7, 12..19 and 24..31; every sensor saw the whole row, but low objects (the kerb)
    # only where the ultrasonic lobes reached: all of g0, 5.0 m of g1 (too short for 5.5 m),
    # 5.6 m of g2 from 0.2 m behind its back line up
    low = shapely.union_all(
        [shapely.box(-6.0, -6.0, 7.5, 3.0), shapely.box(12.0, -6.0, 17.0, 3.0), shapely.box(24.0, -4.2, 29.6, 3.0)]
    )
    t = truth([7.0, 7.0, 7.0], observable_low=low)
    np.testing.assert_array_equal(gaps_large_enough(t, SIZES), [True, False, True])
    rooms = gap_room(seen_free_region(t), t, SIZES)
    assert [r.room_length_m for r in rooms] == pytest.approx([7.0, 5.0, 5.6], abs=1e-9)
    m = score(t, [shapely.box(0.75, -3.9, 6.25, -1.7), shapely.box(24.05, -3.9, 29.55, -1.7)])
    assert (m.parking_gaps_large_enough, m.parking_found_gaps, m.parking_recall) == (2, 2, 1.0)
    assert (m.parking_gaps_long_enough, m.parking_found_long_enough_gaps) == (3, 2)
    assert m.parking_recall_all_long_enough == pytest.approx(2 / 3)
    # g2 seen for low objects only from y = -3.2 up: a 2.2 m deep rectangle there would reach
    # 0.7 m beyond the aisle line (y = -1.7), further than the 0.5 m a matching space may
    shallow = shapely.union_all([shapely.box(-6.0, -6.0, 7.5, 3.0), shapely.box(24.0, -3.2, 31.0, 3.0)])
    np.testing.assert_array_equal(gaps_large_enough(truth([7.0, 7.0, 7.0], observable_low=shallow), SIZES),
                                  [True, False, False])  # fmt: skip
    # without observable_low (older logs) the observable region alone says what was seen
    only = truth([7.0, 7.0], observable=shapely.box(-6.0, -6.0, 17.0, 3.0))  # g1 x 12..19 seen up to x 17
    np.testing.assert_array_equal(gaps_large_enough(only, SIZES), [True, False])
    assert score(only, []).parking_gaps_long_enough == 2


def test_a_true_object_inside_a_gap_splits_the_room_it_leaves() -> None:
    # a 0.3 m post in the middle of a 10 m gap (x 0..10) and of a 12 m one (x 15..27): what is
    # left beside it is 4.85 m (no 5.5 m space) and 5.85 m (room for one)
    t = truth([10.0, 12.0])
    posts = [
        [[(4.85, -3.0), (5.15, -3.0), (5.15, -2.7), (4.85, -2.7)]],
        [[(20.85, -3.0), (21.15, -3.0), (21.15, -2.7), (20.85, -2.7)]],
    ]
    rings = [[np.asarray(p.exterior.coords)[:-1]] for p in shapely.get_parts(polygon_set_geometry(t.obstacles))]
    t = dataclasses.replace(t, obstacles=PolygonSet.from_rings([*rings, *posts]))
    rooms = gap_room(seen_free_region(t), t, SIZES)
    assert [r.room_length_m for r in rooms] == pytest.approx([4.8, 5.8], abs=0.1 + 1e-9)
    np.testing.assert_array_equal(gaps_large_enough(t, SIZES), [False, True])
    m = score(t, [])
    assert (m.parking_gaps_large_enough, m.parking_gaps_long_enough) == (1, 2)


def test_corridor_error_is_the_distance_to_the_true_boundary() -> None:
    t = truth([7.0])  # true left boundary: y = 3 for x in 0..9
    pts = np.array([[2.0, 3.1], [4.0, 2.7], [6.0, 3.0], [5.0, 10.0]])
    obstacle = np.array([True, True, True, False])  # the last one ends at the field of view: not scored
    m = corridor_metrics(pts, obstacle, t)
    assert m.corridor_points_scored == 3
    assert m.corridor_boundary_error_median_m == pytest.approx(0.1)
    assert m.corridor_boundary_error_mean_m == pytest.approx((0.1 + 0.3 + 0.0) / 3)


def test_gap_room_measures_the_longest_kind_deep_rectangle_the_free_space_holds() -> None:
    t = truth([7.0, 6.0, 6.0])  # gaps x 0..7, 12..18 and 23..29, back line y = -4, aisle line y = -1.7
    # free: the first gap whole up to 1 m beyond the aisle line; the second 0.8 m short of each
    # car and only from y = -3.5 up (0.5 m short of the kerb); the third from y = -3.3 up, where
    # a 2.2 m deep rectangle would reach 0.6 m into the aisle, beyond the 0.5 m a space may
    free = shapely.union_all(
        [shapely.box(0.0, -4.0, 7.0, 1.0), shapely.box(12.8, -3.5, 17.2, 1.0), shapely.box(23.0, -3.3, 29.0, 1.0)]
    )
    rooms = gap_room(free, t, SIZES)
    assert [r.name for r in rooms] == ["g0", "g1", "g2"]
    assert rooms[0].free_share == pytest.approx(1.0)
    assert rooms[0].room_length_m == pytest.approx(7.0, abs=0.1 + 1e-9)
    assert rooms[0].room_far_side_m == pytest.approx(0.0)
    assert rooms[1].free_share == pytest.approx(4.4 * 1.8 / (6.0 * 2.3))
    assert rooms[1].room_length_m == pytest.approx(4.4, abs=0.1 + 1e-9)  # < 5.5 m: cannot be found
    assert rooms[1].room_far_side_m == pytest.approx(0.5, abs=0.1 + 1e-9)
    assert rooms[2].room_length_m == 0.0
    assert np.isnan(rooms[2].room_far_side_m)


def test_spaces_are_placed_without_drift_by_the_odometry_error_when_found() -> None:
    spaces = np.array([shapely.box(10.0, -1.0, 15.5, 1.2), shapely.box(0.0, 0.0, 1.0, 1.0)], dtype=object)
    # estimated poses run 1 m ahead and 0.1 rad left of the true ones from t = 10 s on
    stamps = np.array([0, 10, 20], dtype=np.int64) * 10**9
    true = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [20.0, 0.0, 0.0]])
    est = true + np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.1], [1.0, 0.0, 0.1]])
    found = np.array([15, 0], dtype=np.int64) * 10**9  # the first at 15 s, the second at the start
    moved = placed_without_drift(spaces, found, (stamps, est), (stamps, true))
    # at 15 s: estimated (16, 0, 0.1), true (15, 0, 0): p -> R(-0.1) (p - (16, 0)) + (15, 0)
    corners = np.asarray(spaces[0].exterior.coords)
    c, s = np.cos(-0.1), np.sin(-0.1)
    rel = corners - np.array([16.0, 0.0])
    expected = np.column_stack([c * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + c * rel[:, 1]]) + np.array([15.0, 0.0])
    np.testing.assert_allclose(np.asarray(moved[0].exterior.coords), expected, atol=1e-12)
    assert moved[1].equals_exact(spaces[1], 1e-12)  # no drift yet at the start
