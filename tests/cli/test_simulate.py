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


def test_text_summary_lists_topics(tmp_path: Path) -> None:
    code, stdout, stderr = simulate(
        "street", "-o", str(tmp_path / "x.mcap"), "--duration", "0.5", "--lidar-beams", "11"
    )
    assert code == 0, stderr
    assert "/lidar_front/scan" in stdout
    assert "messages over 0.5 s" in stdout


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["moon", "-o", "x.mcap"], "known scenarios: car_park, indoor, street"),
        (["street", "-o", "x.mcap", "--duration", "0"], "duration"),
        (["street", "-o", "x.mcap", "--lidar-beams", "1"], "lidar beams"),
        (["street", "-o", "x.mcap", "--format", "zip"], "unknown format 'zip'"),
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
