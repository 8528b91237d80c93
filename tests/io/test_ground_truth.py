"""Ground truth <-> message, through every container, and the shipped sample logs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import shapely

from fencesctl.core.errors import LogReadError, SchemaError
from fencesctl.core.truth import Corridor, GroundTruth, ParkingGaps, ParkingKind
from fencesctl.io.ground_truth import (
    TRUTH_TOPIC,
    TrueTrajectory,
    ground_truth_from_message,
    ground_truth_to_message,
    read_ground_truth,
    read_true_trajectory,
)
from fencesctl.io.logwriter import open_log_writer
from fencesctl.io.schemas import GROUND_TRUTH_MSGTYPE, typestore
from fencesctl.simulation.world import World, WorldObject, ground_truth

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"


def make_truth() -> tuple[GroundTruth, TrueTrajectory]:
    ring = shapely.box(-2, -2, 12, 12).difference(shapely.box(0, 0, 10, 10))
    world = World(
        "test",
        (
            WorldObject("outer", "wall", ring),
            WorldObject("kerb", "kerb", shapely.box(2, 2, 3, 2.2), low=True),
            WorldObject("car", "dark_car", shapely.box(5, 5, 7, 6), lidar_returns=False),
        ),
    )
    seen = shapely.box(0.5, 0.5, 9, 9).difference(shapely.box(4.5, 4.5, 7.5, 6.5))
    gaps = ParkingGaps(
        names=("row_gap_0", "row_gap_1"),
        kinds=(ParkingKind.PARALLEL, ParkingKind.PERPENDICULAR),
        centre_x_m=np.array([3.0, 8.0]),
        centre_y_m=np.array([1.0, 2.5]),
        yaw_rad=np.array([0.0, np.pi]),
        length_m=np.array([6.0, 3.2]),
        depth_m=np.array([1.9, 5.0]),
        start_object=("car_a", ""),
        end_object=("car_b", "car_c"),
        back_object=("kerb", ""),
        observed_fraction=np.array([1.0, 0.25]),
    )
    lane = Corridor(
        s_m=np.array([0.0, 0.5, 1.0]),
        x_m=np.array([1.0, 1.5, 2.0]),
        y_m=np.array([1.0, 1.0, 1.0]),
        yaw_rad=np.array([0.0, 0.0, 0.0]),
        left_m=np.array([2.0, np.nan, 2.5]),
        right_m=np.array([0.5, 0.5, 0.5]),
        max_m=20.0,
    )
    truth = ground_truth(
        world,
        seen,
        frame_id="odom",
        stamp_ns=1_700_000_000_123_456_789,
        extra={"seed": "3"},
        observable_low=shapely.box(1, 1, 4, 4),
        parking_gaps=gaps,
        corridor=lane,
    )
    traj = TrueTrajectory(
        np.array([1, 2, 3], dtype=np.int64),
        np.array([0.0, 1.0, 2.0]),
        np.array([0.0, 0.5, 1.0]),
        np.array([0.0, 0.1, 0.2]),
    )
    return truth, traj


def assert_truth_equal(a: GroundTruth, b: GroundTruth) -> None:
    assert (a.frame_id, a.world, a.stamp_ns) == (b.frame_id, b.world, b.stamp_ns)
    assert a.extra == b.extra
    for pa, pb in ((a.obstacles, b.obstacles), (a.observable, b.observable)):
        np.testing.assert_array_equal(pa.coords, pb.coords)
        np.testing.assert_array_equal(pa.offsets, pb.offsets)
        np.testing.assert_array_equal(pa.ring_polygon, pb.ring_polygon)
        np.testing.assert_array_equal(pa.ring_is_hole, pb.ring_is_hole)
        assert pa.names == pb.names
    assert a.materials == b.materials
    np.testing.assert_array_equal(a.low, b.low)
    np.testing.assert_array_equal(a.lidar_returns, b.lidar_returns)
    assert (a.observable_low is None) == (b.observable_low is None)
    if a.observable_low is not None and b.observable_low is not None:
        np.testing.assert_array_equal(a.observable_low.coords, b.observable_low.coords)
        np.testing.assert_array_equal(a.observable_low.offsets, b.observable_low.offsets)
    ga, gb = a.parking_gaps, b.parking_gaps
    assert (ga.names, ga.kinds, ga.start_object, ga.end_object, ga.back_object) == (
        gb.names,
        gb.kinds,
        gb.start_object,
        gb.end_object,
        gb.back_object,
    )
    for name in ("centre_x_m", "centre_y_m", "yaw_rad", "length_m", "depth_m", "observed_fraction"):
        np.testing.assert_array_equal(getattr(ga, name), getattr(gb, name))
    ca, cb = a.corridor, b.corridor
    assert ca.max_m == cb.max_m
    for name in ("s_m", "x_m", "y_m", "yaw_rad", "left_m", "right_m"):
        np.testing.assert_array_equal(getattr(ca, name), getattr(cb, name))


def test_message_round_trip_through_cdr() -> None:
    truth, traj = make_truth()
    store = typestore()
    data = store.serialize_cdr(ground_truth_to_message(truth, traj), GROUND_TRUTH_MSGTYPE)
    back = ground_truth_from_message(store.deserialize_cdr(data, GROUND_TRUTH_MSGTYPE))
    assert_truth_equal(truth, back)
    assert back.extra == {"seed": "3"}
    assert back.materials == ("wall", "kerb", "dark_car")
    assert back.low.tolist() == [False, True, False]
    assert back.lidar_returns.tolist() == [True, True, False]
    assert back.parking_gaps.kinds == (ParkingKind.PARALLEL, ParkingKind.PERPENDICULAR)
    assert np.isnan(back.corridor.left_m[1])
    assert back.obstacles.ring_is_hole.tolist() == [False, True, False, False]
    assert back.observable.ring_is_hole.tolist() == [False, True]


@pytest.mark.parametrize(("fmt", "name"), [("mcap", "t.mcap"), ("ros1", "t.bag"), ("ros2", "t_bag")])
def test_round_trip_through_a_log(tmp_path: Path, fmt: str, name: str) -> None:
    truth, traj = make_truth()
    path = tmp_path / name
    with open_log_writer(path, fmt) as log:
        log.add_topic(TRUTH_TOPIC, GROUND_TRUTH_MSGTYPE)
        log.write(TRUTH_TOPIC, truth.stamp_ns, ground_truth_to_message(truth, traj))
    assert_truth_equal(truth, read_ground_truth(path))
    back = read_true_trajectory(path)
    np.testing.assert_array_equal(back.stamp_ns, traj.stamp_ns)
    np.testing.assert_array_equal(back.yaw_rad, traj.yaw_rad)


def test_a_truth_without_the_optional_parts_round_trips() -> None:
    truth, _ = make_truth()
    bare = GroundTruth(truth.frame_id, truth.obstacles, truth.observable, truth.world, truth.stamp_ns)
    store = typestore()
    back = ground_truth_from_message(
        store.deserialize_cdr(
            store.serialize_cdr(ground_truth_to_message(bare), GROUND_TRUTH_MSGTYPE), GROUND_TRUTH_MSGTYPE
        )
    )
    assert back.observable_low is None  # not given stays not given (not "nothing low is observable")
    assert len(back.parking_gaps) == 0
    assert len(back.corridor) == 0
    assert back.materials == ()
    assert back.low_mask().tolist() == [False, False, False]
    assert back.lidar_returns_mask().tolist() == [True, True, True]


def test_inconsistent_gap_arrays_are_a_schema_error() -> None:
    truth, traj = make_truth()
    msg = ground_truth_to_message(truth, traj)
    msg.gap_length_m = np.array([6.0])  # two gaps, one length
    with pytest.raises(SchemaError, match="length_m has 1 values, expected 2"):
        ground_truth_from_message(msg)


def test_a_log_without_truth_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "empty.mcap"
    with open_log_writer(path, "mcap") as log:
        log.add_topic("/other", "std_msgs/msg/String")
        log.write("/other", 1, typestore().types["std_msgs/msg/String"](data="x"))
    with pytest.raises(LogReadError, match="/ground_truth"):
        read_ground_truth(path)


@pytest.mark.parametrize("name", ["street.mcap", "car_park.bag", "indoor", "parking.mcap"])
def test_shipped_sample_logs_carry_ground_truth(name: str) -> None:
    path = SAMPLES / name
    assert path.exists(), f"{path} missing: run python sample_logs/make_samples.py"
    truth = read_ground_truth(path)
    assert truth.world == Path(name).stem
    assert truth.frame_id == "odom"
    assert truth.obstacles.n_polygons > 10
    assert truth.observable.n_polygons >= 1
    seen = shapely.union_all(
        [
            shapely.Polygon(truth.observable.coords[a:b])
            for a, b, hole in zip(
                truth.observable.offsets[:-1], truth.observable.offsets[1:], truth.observable.ring_is_hole, strict=True
            )
            if not hole
        ]
    )
    assert seen.area > 50.0
    assert truth.observable_low is not None
    assert truth.materials
    assert truth.low.any()
    assert len(truth.corridor) > 10
    assert Path(name).stem == "indoor" or len(truth.parking_gaps) > 0
    size = sum(p.stat().st_size for p in path.rglob("*")) if path.is_dir() else path.stat().st_size
    assert size <= 2_000_000
