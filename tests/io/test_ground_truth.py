"""Ground truth <-> message, through every container, and the shipped sample logs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import shapely

from fencesctl.core.errors import LogReadError
from fencesctl.core.truth import GroundTruth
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
    truth = ground_truth(world, seen, frame_id="odom", stamp_ns=1_700_000_000_123_456_789, extra={"seed": "3"})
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


def test_message_round_trip_through_cdr() -> None:
    truth, traj = make_truth()
    store = typestore()
    data = store.serialize_cdr(ground_truth_to_message(truth, traj), GROUND_TRUTH_MSGTYPE)
    back = ground_truth_from_message(store.deserialize_cdr(data, GROUND_TRUTH_MSGTYPE))
    assert_truth_equal(truth, back)
    assert back.extra["materials"] == "wall,kerb,dark_car"
    assert back.extra["low"] == "0,1,0"
    assert back.extra["lidar_returns"] == "1,1,0"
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


def test_a_log_without_truth_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "empty.mcap"
    with open_log_writer(path, "mcap") as log:
        log.add_topic("/other", "std_msgs/msg/String")
        log.write("/other", 1, typestore().types["std_msgs/msg/String"](data="x"))
    with pytest.raises(LogReadError, match="/ground_truth"):
        read_ground_truth(path)


@pytest.mark.parametrize("name", ["street.mcap", "car_park.bag", "indoor"])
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
    size = sum(p.stat().st_size for p in path.rglob("*")) if path.is_dir() else path.stat().st_size
    assert size <= 2_000_000
