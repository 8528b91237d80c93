"""metrics/functions.py: parking precision / recall and corridor boundary error, hand-computed."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from fencesctl.core.truth import Corridor, GroundTruth, ParkingGaps, ParkingKind, PolygonSet
from fencesctl.functions import DEFAULT_SIZES
from fencesctl.metrics.functions import corridor_metrics, gap_room, parking_metrics

SIZES = {k.value: v for k, v in DEFAULT_SIZES.items()}


def truth(gap_lengths: list[float]) -> GroundTruth:
    # gaps along y in [-4, -2] (back line at -4, aisle above), cars between them
    x = 0.0
    centres = []
    cars = []
    for length in gap_lengths:
        cars.append([[(x - 5.0, -4.0), (x, -4.0), (x, -2.0), (x - 5.0, -2.0)]])
        centres.append(x + 0.5 * length)
        x += length + 5.0
    n = len(gap_lengths)
    gaps = ParkingGaps(
        names=tuple(f"g{i}" for i in range(n)),
        kinds=(ParkingKind.PARALLEL,) * n,
        centre_x_m=np.array(centres),
        centre_y_m=np.full(n, -3.0),
        yaw_rad=np.zeros(n),
        length_m=np.array(gap_lengths),
        depth_m=np.full(n, 2.0),
    )
    s = np.arange(0.0, 10.0, 1.0)
    corridor = Corridor(s, s, np.zeros_like(s), np.zeros_like(s), np.full_like(s, 3.0), np.full_like(s, np.nan), 20.0)
    empty = PolygonSet.from_rings([[[(0, 0), (1, 0), (1, 1)]]])
    return GroundTruth("odom", PolygonSet.from_rings(cars), empty, parking_gaps=gaps, corridor=corridor)


def test_a_space_inside_a_gap_with_enough_overlap_matches() -> None:
    t = truth([7.0, 4.0])  # the 4 m gap is too short for a parallel space
    # 6.5 x 2.2 m in the 7 x 2 m gap at x 0..7, sticking 0.2 m into the aisle
    inside = shapely.box(0.25, -3.95, 6.75, -1.75)
    m = parking_metrics(np.array([inside], dtype=object), ["parallel"], t, SIZES)
    assert m.parking_gaps_large_enough == 1
    assert m.parking_precision == 1.0
    assert m.parking_recall == 1.0
    inter = 6.5 * 1.95
    assert m.parking_mean_iou == pytest.approx(inter / (6.5 * 2.2 + 14.0 - inter))
    assert m.spaces_on_obstacles == 0


def test_a_space_over_a_car_or_of_another_kind_does_not_match() -> None:
    t = truth([7.0])
    over_car = shapely.box(-2.0, -3.95, 4.5, -1.75)  # 2 m of it on the car at x -5..0
    m = parking_metrics(np.array([over_car], dtype=object), ["parallel"], t, SIZES)
    assert m.parking_precision == 0.0
    assert m.parking_recall == 0.0
    assert m.spaces_on_obstacles == 1
    other_kind = shapely.box(0.25, -3.95, 6.75, -1.75)
    m = parking_metrics(np.array([other_kind], dtype=object), ["perpendicular"], t, SIZES)
    assert m.parking_matched_spaces == 0
    none = parking_metrics(np.zeros(0, dtype=object), [], t, SIZES)
    assert np.isnan(none.parking_precision)
    assert none.parking_recall == 0.0


def test_corridor_error_is_the_distance_to_the_true_boundary() -> None:
    t = truth([7.0])  # true left boundary: y = 3 for x in 0..9
    pts = np.array([[2.0, 3.1], [4.0, 2.7], [6.0, 3.0], [5.0, 10.0]])
    obstacle = np.array([True, True, True, False])  # the last one ends at the field of view: not scored
    m = corridor_metrics(pts, obstacle, t)
    assert m.corridor_points_scored == 3
    assert m.corridor_boundary_error_median_m == pytest.approx(0.1)
    assert m.corridor_boundary_error_mean_m == pytest.approx((0.1 + 0.3 + 0.0) / 3)


def test_gap_room_measures_the_longest_kind_deep_rectangle_the_free_space_holds() -> None:
    t = truth([7.0, 6.0])  # gaps x 0..7 and 12..18, back line y = -4, aisle line y = -2
    # free: the first gap whole up to 1 m beyond the aisle line; the second 0.8 m short of each
    # car and only from y = -3.5 up (0.5 m short of the kerb)
    free = shapely.union_all([shapely.box(0.0, -4.0, 7.0, 1.0), shapely.box(12.8, -3.5, 17.2, 1.0)])
    rooms = gap_room(free, t, SIZES)
    assert [r.name for r in rooms] == ["g0", "g1"]
    assert rooms[0].free_share == pytest.approx(1.0)
    assert rooms[0].room_length_m == pytest.approx(7.0, abs=0.1 + 1e-9)
    assert rooms[0].room_far_side_m == pytest.approx(0.0)
    assert rooms[1].free_share == pytest.approx(4.4 * 1.5 / (6.0 * 2.0))
    assert rooms[1].room_length_m == pytest.approx(4.4, abs=0.1 + 1e-9)  # < 5.5 m: cannot be found
    assert rooms[1].room_far_side_m == pytest.approx(0.5, abs=0.1 + 1e-9)
