"""``fencesctl functions parking|corridor`` and ``metrics functions`` on a hand-built output folder."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
import shapely
from typer.testing import CliRunner

from fencesctl.cli.app import app
from fencesctl.core.truth import Corridor, GroundTruth, ParkingGaps, ParkingKind, PolygonSet
from fencesctl.functions import ParkingParams, SceneGeometry, SpaceKind
from fencesctl.io.fences_files import FencesOutputs, read_fences
from fencesctl.io.ground_truth import TRUTH_TOPIC, TrueTrajectory, ground_truth_to_message
from fencesctl.io.schemas import GROUND_TRUTH_MSGTYPE
from fencesctl.pipeline import functions_stage as stage
from fencesctl.testing_logs import ODOMETRY, odometry, write_log
from tests.functions.scenes import build, street

T0 = 1_700_000_000 * 10**9
runner = CliRunner()
CARS = [(4.0, 10.0), (16.5, 22.0)]  # a 6.5 m gap at x 10..16.5, kerb at y = -5, cars 2 m deep


def _truth(length_m: float, dy_m: float = 0.0) -> GroundTruth:
    """The hand-built street's truth, moved ``dy_m`` along y (as seen from a drifted odometry)."""
    cars = [[[(x0, -5.0 + dy_m), (x1, -5.0 + dy_m), (x1, -3.0 + dy_m), (x0, -3.0 + dy_m)]] for x0, x1 in CARS]
    gaps = ParkingGaps(
        names=("gap_0",),
        kinds=(ParkingKind.PARALLEL,),
        centre_x_m=np.array([13.25]),
        centre_y_m=np.array([-4.0 + dy_m]),
        yaw_rad=np.array([0.0]),
        length_m=np.array([6.5]),
        depth_m=np.array([2.0]),
    )
    s = np.arange(0.0, length_m + 1e-9, 0.5)
    right = np.where((s > 4.0) & (s < 22.0) & ~((s > 10.0) & (s < 16.5)), 3.0, 5.0)
    corridor = Corridor(s, s, np.zeros_like(s), np.zeros_like(s), np.full_like(s, np.nan), right, 20.0)
    return GroundTruth(
        frame_id="odom",
        obstacles=PolygonSet.from_rings(cars, names=["car_0", "car_1"]),
        observable=PolygonSet.from_rings([[[(0, -5), (length_m, -5), (length_m, 5), (0, 5)]]]),
        world="hand_built",
        parking_gaps=gaps,
        corridor=corridor,
    )


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    tmp = tmp_path_factory.mktemp("functions")
    length = 26.0
    entries = []
    for k in range(27):  # 1 m/s along +x for 26 s, odometry at 1 Hz (the trajectory is read every 50 ms)
        t = T0 + k * 10**9
        entries.append(("/odom", ODOMETRY, t, odometry(t, float(k), 0.0, 0.0)))
    entries.append((TRUTH_TOPIC, GROUND_TRUTH_MSGTYPE, T0 + 26 * 10**9, ground_truth_to_message(_truth(length))))
    log = write_log(tmp / "drive.mcap", "mcap", entries)
    free, obstacles = street(CARS, length_m=length)
    out = tmp / "out"
    with FencesOutputs(out, foxglove=False) as writer:
        # two sensor sets whose contour ids clash (--sensor-only joins them), made when the car
        # has passed the gap (spaces are sought beside the path driven in the window), then the fused sets
        left, right = shapely.box(0.0, -5.0, 14.0, 5.0), shapely.box(12.0, -5.0, length, 5.0)
        for k, part in enumerate((left, right)):
            writer.write(
                build(shapely.intersection(free, part), obstacles, stamp_ns=T0 + (14 + k) * 10**9, source="lidar")
            )
        writer.write(build(free, obstacles, stamp_ns=T0 + 13 * 10**9))
        writer.write(build(free, obstacles, stamp_ns=T0 + 26 * 10**9))
    return out, log


def test_parking_writes_geoparquet_png_mcap_and_json(folder: tuple[Path, Path]) -> None:
    out, log = folder
    result = runner.invoke(app, ["functions", "parking", str(out), "--log", str(log), "--kind", "parallel", "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    right = [s for s in data["parking_spaces"] if s["side"] == "right"]
    assert len(right) == 1
    space = right[0]
    assert space["bound_far"] == "obstacle"
    assert space["length_m"] == pytest.approx(6.2, abs=0.11)
    # found in the first fused set already (13 s), though the table holds the last one's spaces
    assert space["first_complete_ns"] == T0 + 13 * 10**9
    assert space["stamp_ns"] == T0 + 26 * 10**9
    table = pq.read_table(out / "parking_spaces.parquet")
    geo = json.loads(table.schema.metadata[b"geo"])
    assert geo["columns"]["geometry"]["encoding"] == "WKB"
    frame = pd.read_parquet(out / "parking_spaces.parquet")
    polygon = shapely.from_wkb(frame.loc[frame["side"] == "right", "geometry"].iloc[0])
    assert polygon.area == pytest.approx(space["length_m"] * 2.2, rel=1e-6)
    assert (out / "parking_spaces.mcap").is_file()
    assert (out / "parking_spaces.foxglove.mcap").is_file()
    views = list(read_fences(out / "parking_spaces.mcap"))
    assert [v.source for v in views] == ["parking_spaces"]
    assert views[0].n_contours == len(data["parking_spaces"])


def test_metrics_functions_scores_the_hand_built_gap(folder: tuple[Path, Path]) -> None:
    out, log = folder
    assert runner.invoke(app, ["functions", "parking", str(out), "--log", str(log), "-k", "parallel"]).exit_code == 0
    assert runner.invoke(app, ["functions", "corridor", str(out), "--log", str(log)]).exit_code == 0
    result = runner.invoke(app, ["metrics", "functions", str(out), "--truth", str(log), "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["parking_gaps_large_enough"] == 1
    assert data["parking_recall"] == 1.0
    assert (data["parking_gaps_long_enough"], data["parking_recall_all_long_enough"]) == (1, 1.0)
    assert data["spaces_on_obstacles"] == 0
    # the field-of-view edge on the left delimits no gap (no obstacle at its ends): nothing found there
    assert data["parking_precision"] == 1.0
    assert data["parking_spaces_found"] == 1
    assert data["corridor_boundary_error_median_m"] == pytest.approx(0.0, abs=1e-6)
    assert not any(k.startswith("local_") for k in data)  # the log has no true trajectory
    failing = runner.invoke(
        app, ["metrics", "functions", str(out), "--truth", str(log), "--fail-if", "parking_recall<1.1"]
    )
    assert failing.exit_code == 3


def test_corridor_parquet_has_one_row_per_metre(folder: tuple[Path, Path]) -> None:
    out, log = folder
    result = runner.invoke(app, ["functions", "corridor", str(out), "--log", str(log), "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["narrow_stations"] == 0
    frame = pd.read_parquet(out / "corridor.parquet")
    assert len(frame) == 27
    inner = frame[(frame.s_m > 5) & (frame.s_m < 9)]
    np.testing.assert_allclose(inner.right_m, 3.0, atol=1e-9)
    assert set(inner.right_bound) == {"obstacle"}
    lines = list(read_fences(out / "corridor.mcap"))
    assert [f.source for f in lines] == ["corridor"]
    assert lines[0].n_contours >= 2  # left and right boundaries (the right one broken at the gap)


def test_bad_inputs_are_one_line_errors(tmp_path: Path, folder: tuple[Path, Path]) -> None:
    out, _ = folder
    no_log = runner.invoke(app, ["functions", "parking", str(out)])
    assert no_log.exit_code == 1
    assert "summary.json" in no_log.stderr
    assert "--log" in no_log.stderr
    assert "Traceback" not in no_log.output
    empty = runner.invoke(app, ["functions", "corridor", str(tmp_path), "--log", str(tmp_path / "x.mcap")])
    assert empty.exit_code == 1
    assert len(empty.stderr.strip().splitlines()) == 1
    nothing = runner.invoke(app, ["metrics", "functions", str(tmp_path), "--truth", str(tmp_path / "x.mcap")])
    assert nothing.exit_code == 1


def test_sensor_only_joins_the_sensor_sets_of_a_window(folder: tuple[Path, Path]) -> None:
    out, log = folder
    args = ["functions", "parking", str(out), "--log", str(log), "-k", "parallel", "--sensor-only", "--window-s", "30"]
    result = runner.invoke(app, [*args, "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["mode"] == "sensor_only"
    right = [s for s in data["parking_spaces"] if s["side"] == "right"]
    # the gap x 10..16.5 is only whole in the union of the two sets (split at x 12..14)
    assert len(right) == 1
    assert right[0]["length_m"] == pytest.approx(6.2, abs=0.11)
    assert right[0]["source"] == "sensor_windows"


def test_a_bad_obstacle_sides_is_one_clear_line(folder: tuple[Path, Path]) -> None:
    out, log = folder
    result = runner.invoke(app, ["functions", "parking", str(out), "--log", str(log), "--obstacle-sides", "4"])
    assert result.exit_code != 0
    assert "obstacle_sides: expected 0, 1, 2 or 3, got 4" in result.output
    assert "Traceback" not in result.output


def test_a_negative_max_protrusion_is_one_clear_line(folder: tuple[Path, Path]) -> None:
    out, log = folder
    args = ["functions", "parking", str(out), "--log", str(log), "--max-protrusion-m", "-0.1"]
    result = runner.invoke(app, args)
    assert result.exit_code != 0
    assert "max_protrusion_m: expected a number >= 0, got -0.1" in result.output
    assert "Traceback" not in result.output


@pytest.mark.parametrize("ultrasound_sees_gap", [False, True])
def test_sensor_only_free_space_is_where_every_obstacle_class_was_seen_free(
    folder: tuple[Path, Path], tmp_path: Path, ultrasound_sees_gap: bool
) -> None:
    # a LiDAR plane (tall objects only) sees the whole street free; the ultrasonic sensors (low
    # and tall) see it up to x = 12 only, or all of it: the gap x 10..16.5 is free for the
    # low class (a kerb stone, a wheel stop) only where ultrasound saw it, as in fusion
    _, log = folder
    free, obstacles = street(CARS, length_m=26.0)
    out = tmp_path / "out"
    seen_low = free if ultrasound_sees_gap else shapely.intersection(free, shapely.box(0.0, -5.0, 12.0, 5.0))
    with FencesOutputs(out, foxglove=False) as writer:
        writer.write(build(free, obstacles, stamp_ns=T0 + 14 * 10**9, source="lidar"))
        writer.write(build(seen_low, obstacles, stamp_ns=T0 + 15 * 10**9, source="us"))
    plan = {"layers": ["low", "tall"], "sources": {"lidar": {"sees": ["tall"]}, "us": {"sees": ["low", "tall"]}}}
    (out / "summary.json").write_text(json.dumps({"fusion": plan}), encoding="utf-8")
    assert stage.clearing_classes(out) == (
        ("low", "tall"),
        {"lidar": frozenset({"tall"}), "us": frozenset({"low", "tall"})},
    )
    params = ParkingParams(kinds=(SpaceKind.PARALLEL,))
    run = stage.find_in_output(out, params, log=log, sensor_only=True, window_s=30.0)
    in_gap = [p for p in run.spaces.polygons if shapely.intersects(p, shapely.box(10.0, -5.0, 16.5, -3.0))]
    assert len(in_gap) == int(ultrasound_sees_gap)
    # a convert folder (no fusion plan) takes the models' default visibility from its topics
    topics = {"/scan": {"source": "lidar", "model": "lidar"}, "/us": {"source": "us", "model": "ultrasonic"}}
    (out / "summary.json").write_text(json.dumps({"topics": topics}), encoding="utf-8")
    assert stage.clearing_classes(out) == (
        ("low", "tall"),
        {"lidar": frozenset({"tall"}), "us": frozenset({"low", "tall"})},
    )


def test_sensor_windows_pair_half_windows_and_share_their_geometry(tmp_path: Path) -> None:
    out = tmp_path / "out"
    with FencesOutputs(out, foxglove=False) as writer:
        for k in range(10):  # a sensor set every second, each seeing its own 3 m of street
            free = shapely.box(1.5 * k, -2.0, 1.5 * k + 3.0, 2.0)
            wall = [(1.5 * k, -2.0), (1.5 * k + 3.0, -2.0)]
            writer.write(build(free, [wall], stamp_ns=T0 + k * 10**9, source="lidar"))
    windows = list(stage.sensor_windows(out, 4.0))
    # half windows of 2 s from the first set: [0, 2), [2, 4), ... [8, 10); windows pair neighbours
    assert [(w.start_ns - T0) // 10**9 for w in windows] == [0, 2, 4, 6]
    assert [(w.end_ns - w.start_ns) // 10**9 for w in windows] == [4] * 4
    assert [w.n_sets for w in windows] == [4] * 4
    assert [w.fences.stamp_ns for w in windows] == [T0 + (2 * i + 3) * 10**9 for i in range(4)]
    assert [[(t - T0) // 10**9 for t, _ in w.halves] for w in windows] == [[0, 2], [2, 4], [4, 6], [6, 8]]
    # the geometry of a window is the union of its halves' geometries
    w = windows[1]
    whole = SceneGeometry.of(w.fences, sigma_factor=1.0, clearance_m=0.1)
    a, b = (SceneGeometry.of(f, sigma_factor=1.0, clearance_m=0.1) for _, f in w.halves)
    united = a.united(b)
    assert shapely.symmetric_difference(united.free, whole.free).area < 1e-9
    assert shapely.symmetric_difference(united.zone, whole.zone).area < 1e-9
    assert whole.free.area == pytest.approx(shapely.box(3.0, -2.0, 10.5, 2.0).area)  # sets 2..5: x 3 .. 10.5


def test_local_scores_remove_the_odometry_drift(folder: tuple[Path, Path], tmp_path: Path) -> None:
    # the same drive, but the truth says the odometry was 3 m off to the right all along: the
    # true vehicle (and the world) lie 3 m further left than the Fences put them
    out, log = folder
    entries = []
    for k in range(27):
        t = T0 + k * 10**9
        entries.append(("/odom", ODOMETRY, t, odometry(t, float(k), 0.0, 0.0)))
    stamps = T0 + np.arange(27, dtype=np.int64) * 10**9
    true = TrueTrajectory(stamps, np.arange(27.0), np.full(27, 3.0), np.zeros(27))
    message = ground_truth_to_message(_truth(26.0, dy_m=3.0), true)
    entries.append((TRUTH_TOPIC, GROUND_TRUTH_MSGTYPE, T0 + 26 * 10**9, message))
    drifted = write_log(tmp_path / "drifted.mcap", "mcap", entries)
    assert runner.invoke(app, ["functions", "parking", str(out), "--log", str(log), "-k", "parallel"]).exit_code == 0
    result = runner.invoke(app, ["metrics", "functions", str(out), "--truth", str(drifted), "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["parking_recall"] == 0.0  # 3 m off in the start frame
    assert data["local_parking_recall"] == 1.0
    assert data["local_parking_precision"] == 1.0
    assert data["local_spaces_on_obstacles"] == 0
