"""``fencesctl simulate``: every format, determinism, summaries and one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from fencesctl.cli.app import app
from fencesctl.io.ground_truth import read_ground_truth, read_true_trajectory
from fencesctl.io.reader import open_log

runner = CliRunner()


def simulate(*args: str) -> tuple[int, str, str]:
    result = runner.invoke(app, ["simulate", *args])
    return result.exit_code, result.stdout, result.stderr


@pytest.mark.parametrize(("fmt", "name"), [("mcap", "s.mcap"), ("ros1", "s.bag"), ("ros2", "s_folder")])
def test_every_format_writes_a_readable_log_with_truth(tmp_path: Path, fmt: str, name: str) -> None:
    out = tmp_path / name
    code, stdout, stderr = simulate("indoor", "-o", str(out), "--format", fmt, "--duration", "1", "--json")
    assert code == 0, stderr
    summary = json.loads(stdout)
    assert summary["format"] == fmt
    assert summary["scenario"] == "indoor"
    with open_log(out) as log:
        topics = {t.name: t.count for t in log.topics}
        assert topics == summary["topics"]
        assert log.duration_ns == pytest.approx(1e9, abs=1)
    assert topics["/odom"] == 51
    assert topics["/tf"] == 51
    assert topics["/lidar_front/scan"] == 11
    assert topics["/tf_static"] == 1
    assert topics["/ground_truth"] == 1
    assert topics["/ultrasonic/front_left/echoes"] == topics["/ultrasonic/front_left/range"] == 10
    truth = read_ground_truth(out)
    assert truth.world == "indoor"
    assert truth.observable.n_polygons >= 1
    size = sum(p.stat().st_size for p in out.rglob("*")) if out.is_dir() else out.stat().st_size
    assert summary["bytes"] == size


@pytest.mark.parametrize("name", ["a.mcap", "a.bag"])
def test_same_seed_same_bytes(tmp_path: Path, name: str) -> None:
    paths = [tmp_path / "1" / name, tmp_path / "2" / name, tmp_path / "3" / name]
    for p, seed in zip(paths, ["5", "5", "6"], strict=True):
        code, _, stderr = simulate("street", "-o", str(p), "--duration", "1.5", "--seed", seed)
        assert code == 0, stderr
    assert paths[0].read_bytes() == paths[1].read_bytes()
    assert paths[0].read_bytes() != paths[2].read_bytes()


def test_no_drift_odometry_is_the_true_trajectory(tmp_path: Path) -> None:
    out = tmp_path / "n.mcap"
    code, _, stderr = simulate("car_park", "-o", str(out), "--duration", "3", "--no-drift", "--no-range")
    assert code == 0, stderr
    traj = read_true_trajectory(out)
    with open_log(out) as log:
        assert not any(t.name.endswith("/range") for t in log.topics)
        odom = {m.msg.header.stamp.sec * 10**9 + m.msg.header.stamp.nanosec: m.msg for m in log.messages(["/odom"])}
    xy = np.array([[odom[int(s)].pose.pose.position.x, odom[int(s)].pose.pose.position.y] for s in traj.stamp_ns])
    np.testing.assert_allclose(xy, np.column_stack([traj.x_m, traj.y_m]), atol=1e-9)
    assert traj.x_m[-1] == pytest.approx(9.0, abs=1e-9)  # 3 s at 3 m/s along the first straight


def _topics_and_frames(path: Path) -> tuple[dict[str, int], set[str]]:
    with open_log(path) as log:
        topics = {t.name: t.count for t in log.topics}
        (static,) = [m.msg for m in log.messages(["/tf_static"])]
    return topics, {t.child_frame_id for t in static.transforms}


def _echoes(path: Path) -> list[tuple[int, list[float]]]:
    with open_log(path) as log:
        return [(m.log_time_ns, m.msg.ranges.tolist()) for m in log.messages(["/ultrasonic/right_front/echoes"])]


def test_sensors_option_makes_single_kind_logs(tmp_path: Path) -> None:
    paths = {k: tmp_path / f"{k.replace(',', '_')}.mcap" for k in ("lidar,ultrasonic", "ultrasonic", "lidar")}
    for kinds, path in paths.items():
        code, _, stderr = simulate(
            "parking", "-o", str(path), "--duration", "2", "--lidar-beams", "41", "--sensors", kinds
        )
        assert code == 0, stderr
    both, both_frames = _topics_and_frames(paths["lidar,ultrasonic"])
    us, us_frames = _topics_and_frames(paths["ultrasonic"])
    lidar, lidar_frames = _topics_and_frames(paths["lidar"])
    assert "/lidar_front/scan" in both
    assert "/lidar_front/scan" in lidar
    assert "/lidar_front/scan" not in us
    assert not any(t.startswith("/ultrasonic/") for t in lidar)
    assert {t for t in both if t.startswith("/ultrasonic/")} == {t for t in us if t.startswith("/ultrasonic/")}
    assert "lidar_front" not in us_frames
    assert len(us_frames) == 12
    assert lidar_frames == {"lidar_front"}
    assert both_frames == us_frames | lidar_frames
    # a kind's readings do not depend on which other kinds are simulated
    assert _echoes(paths["ultrasonic"]) == _echoes(paths["lidar,ultrasonic"])
    t_both, t_us, t_lidar = (read_ground_truth(paths[k]) for k in ("lidar,ultrasonic", "ultrasonic", "lidar"))
    assert t_lidar.observable_low is not None
    assert t_lidar.observable_low.n_polygons == 0
    assert t_us.observable_low is not None
    assert t_us.observable_low.n_polygons >= 1
    assert (t_both.extra["sensors"], t_us.extra["sensors"], t_lidar.extra["sensors"]) == (
        "lidar,ultrasonic",
        "ultrasonic",
        "lidar",
    )


def test_parking_scene_truth_names_the_gaps_and_the_corridor(tmp_path: Path) -> None:
    out = tmp_path / "p.mcap"
    code, stdout, stderr = simulate("parking", "-o", str(out), "--duration", "15", "--sensors", "ultrasonic", "--json")
    assert code == 0, stderr
    assert json.loads(stdout)["sensors"] == ["ultrasonic"]
    truth = read_ground_truth(out)
    gaps = truth.parking_gaps
    seven = [i for i, n in enumerate(gaps.names) if abs(gaps.length_m[i] - 7.0) < 1e-9]
    assert len(seven) == 1
    # 15 s at 2.5 m/s from the start 8.5 m west of the map's origin: the vehicle passed the 7 m gap
    # (map x 18.25 .. 25.25, odom x 26.75 .. 33.75) with its right side sensors
    np.testing.assert_allclose(gaps.centre_x_m[seven[0]], 30.25)
    assert gaps.observed_fraction[seven[0]] > 0.9
    assert truth.corridor.s_m[-1] == pytest.approx(37.5)
    np.testing.assert_allclose(np.nanmin(truth.corridor.right_m), 2.1)  # flanks of the parked cars


def test_text_summary_lists_topics(tmp_path: Path) -> None:
    code, stdout, stderr = simulate(
        "street", "-o", str(tmp_path / "x.mcap"), "--duration", "0.5", "--lidar-beams", "11"
    )
    assert code == 0, stderr
    assert "/lidar_front/scan" in stdout
    assert "messages over 0.5 s" in stdout
    assert "sensors: lidar, ultrasonic; ground truth names 8 parking gaps" in stdout


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["moon", "-o", "x.mcap"], "known scenarios: car_park, indoor, parking, street"),
        (["street", "-o", "x.mcap", "--duration", "0"], "duration"),
        (["street", "-o", "x.mcap", "--lidar-beams", "1"], "lidar beams"),
        (["street", "-o", "x.mcap", "--format", "zip"], "unknown format 'zip'"),
        (["street", "-o", "x.mcap", "--sensors", "radar"], "sensors must be a non-empty list of lidar, ultrasonic"),
        (["street", "-o", "x.mcap", "--sensors", ","], "sensors must be a non-empty list"),
    ],
)
def test_bad_arguments_give_one_error_line(tmp_path: Path, args: list[str], needle: str) -> None:
    args = [a if a != "x.mcap" else str(tmp_path / a) for a in args]
    code, _, stderr = simulate(*args)
    assert code == 1
    lines = stderr.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("fencesctl simulate: error:")
    assert needle in lines[0]
    assert not (tmp_path / "x.mcap").exists()
