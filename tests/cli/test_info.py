"""``fencesctl info``: tiny logs in every container, JSON keys, bad files -> one error line."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from fencesctl.cli.app import app
from fencesctl.testing_logs import (
    LASER_SCAN,
    ODOMETRY,
    RANGE,
    TF_MESSAGE,
    Entry,
    laser_scan,
    odometry,
    range_msg,
    tf_message,
    write_log,
)

T0 = 1_700_000_000 * 10**9
runner = CliRunner()


def tiny_log(path: Path, fmt: str) -> Path:
    out: list[Entry] = [("/tf_static", TF_MESSAGE, T0, tf_message([(T0, "base_link", "laser", 0.2, 0.0, 0.0)]))]
    for i in range(5):
        t = T0 + i * 100_000_000
        out.append(("/odom", ODOMETRY, t, odometry(t, 0.1 * i, 0.0, 0.0)))
        out.append(("/tf", TF_MESSAGE, t, tf_message([(t, "odom", "base_link", 0.1 * i, 0.0, 0.0)])))
        out.append(("/scan", LASER_SCAN, t + 1, laser_scan(t + 1, [1.0, np.inf, 2.0])))
    out.append(("/us", RANGE, T0 + 1, range_msg(T0 + 1, 1.0)))
    out.append(("/ir", RANGE, T0 + 2, range_msg(T0 + 2, 1.0, radiation_type=1)))
    out.append(("/scan", LASER_SCAN, T0 + 10 * 10**9, laser_scan(T0 + 10 * 10**9, [1.0, 2.0, 3.0])))  # after the poses
    out.append(("/us", RANGE, T0 + 3, range_msg(T0 + 3, math.nan)))
    return write_log(path, fmt, sorted(out, key=lambda e: e[2]))


@pytest.mark.parametrize(("fmt", "name"), [("mcap", "t.mcap"), ("ros1", "t.bag"), ("ros2", "t_bag")])
def test_info_table_on_every_container(tmp_path: Path, fmt: str, name: str) -> None:
    path = tiny_log(tmp_path / name, fmt)
    result = runner.invoke(app, ["info", str(path)])
    assert result.exit_code == 0, result.stderr
    out = result.stdout
    for text in ("/scan", "sensor_msgs/msg/LaserScan", "lidar", "ultrasonic", "odom", "base_link", "static", "dynamic"):
        assert text in out
    assert "pose source: tf" in out
    assert "20 messages" in out


def test_info_json_keys_and_coverage(tmp_path: Path) -> None:
    path = tiny_log(tmp_path / "t.mcap", "mcap")
    result = runner.invoke(app, ["info", str(path), "--json", "--coverage"])
    assert result.exit_code == 0, result.stderr
    doc = json.loads(result.stdout)
    assert {
        "path",
        "format",
        "message_count",
        "start_ns",
        "end_ns",
        "duration_s",
        "topics",
        "usable",
        "tf",
        "pose_source",
    } <= set(doc)
    assert doc["format"] == "mcap"
    assert doc["start_ns"] == T0
    assert doc["duration_s"] == pytest.approx(10.0, abs=1e-6)
    assert doc["usable"] == {"lidar": ["/scan"], "ultrasonic": ["/us"], "pose": ["/odom"], "tf": ["/tf", "/tf_static"]}
    assert {t["name"]: t["role"] for t in doc["topics"]}["/ir"] is None  # infrared Range is not used
    edges = {(e["parent"], e["child"]): e["static"] for e in doc["tf"]["edges"]}
    assert edges == {("base_link", "laser"): True, ("odom", "base_link"): False}
    assert doc["pose_source"]["source"] == "tf"
    assert doc["pose_source"]["fixed_frame"] == "odom"
    cov = doc["coverage"]
    assert cov["/scan"]["decoded"] == 6
    # scans are stamped 1 ns after each pose: the last one of the five and the lone late one have none
    assert cov["/scan"]["with_pose"] == 4
    assert cov["/scan"]["without_pose"] == {"after_last": 2}
    assert cov["/us"]["skipped"] == {"invalid_range": 1}
    assert cov["/us"]["without_pose"] == {"no_transform": 1}  # frame us_front has no mounting


def test_info_pose_source_option(tmp_path: Path) -> None:
    path = tiny_log(tmp_path / "t.mcap", "mcap")
    result = runner.invoke(app, ["info", str(path), "--json", "--pose-source", "odom"])
    assert result.exit_code == 0, result.stderr
    assert json.loads(result.stdout)["pose_source"]["topic"] == "/odom"
    result = runner.invoke(app, ["info", str(path), "--pose-source", "gps"])
    assert result.exit_code == 1
    assert "pose.source: 'gps'" in result.stderr


def _bad(tmp_path: Path, kind: str) -> Path:
    if kind == "random":
        p = tmp_path / "random.mcap"
        p.write_bytes(np.random.default_rng(0).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    elif kind == "truncated":
        full = tiny_log(tmp_path / "full.mcap", "mcap")
        p = tmp_path / "truncated.mcap"
        p.write_bytes(full.read_bytes()[:-200])
    elif kind == "empty":
        p = tmp_path / "empty.mcap"
        p.write_bytes(b"")
    elif kind == "missing":
        p = tmp_path / "missing.mcap"
    else:
        p = tmp_path / "garbage.bag"
        p.write_bytes(b"#ROSBAG V2.0\n" + bytes(range(256)) * 4)
    return p


@pytest.mark.parametrize("kind", ["random", "truncated", "empty", "missing", "garbage_bag"])
def test_bad_files_give_one_error_line(tmp_path: Path, kind: str) -> None:
    path = _bad(tmp_path, kind)
    result = runner.invoke(app, ["info", str(path)])
    assert result.exit_code == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("fencesctl info: error: ")
    assert path.name in lines[0]
    assert "Traceback" not in result.stderr + result.stdout


def test_debug_shows_the_exception(tmp_path: Path) -> None:
    path = _bad(tmp_path, "random")
    result = runner.invoke(app, ["--debug", "info", str(path)])
    assert result.exit_code != 0
    assert result.exception is not None
    assert "not a log" in str(result.exception)


def test_recover_reads_a_truncated_mcap(tmp_path: Path) -> None:
    path = _bad(tmp_path, "truncated")
    result = runner.invoke(app, ["info", str(path), "--recover", "--json"])
    assert result.exit_code == 0, result.stderr
    doc = json.loads(result.stdout)
    assert doc["problems"]


def test_info_and_run_use_the_same_topics(tmp_path: Path) -> None:
    # a sensor publishing all echoes (MultiEchoRange) and its first echo (Range), a lone
    # ultrasonic Range, an infrared Range: info used to list the first-echo topic as usable
    from fencesctl.io.schemas import MULTI_ECHO_MSGTYPE
    from fencesctl.testing_logs import multi_echo_range

    mounts = [(T0, "base_link", frame, 0.5, 0.0, 0.0) for frame in ("us_a", "us_b", "ir")]
    entries: list[Entry] = [("/tf_static", TF_MESSAGE, T0, tf_message(mounts))]
    for i in range(3):
        t = T0 + i * 100_000_000
        entries.append(("/odom", ODOMETRY, t, odometry(t, 0.1 * i, 0.0, 0.0)))
        entries.append(("/us/a/echoes", MULTI_ECHO_MSGTYPE, t, multi_echo_range(t, [1.0, 2.0], frame_id="us_a")))
        entries.append(("/us/a/range", RANGE, t, range_msg(t, 1.0, frame_id="us_a")))
        entries.append(("/us/b/range", RANGE, t, range_msg(t, 1.5, frame_id="us_b")))
        entries.append(("/ir", RANGE, t, range_msg(t, 1.0, frame_id="ir", radiation_type=1)))
    log = write_log(tmp_path / "us.mcap", "mcap", entries)
    res = runner.invoke(app, ["info", str(log), "--json"])
    assert res.exit_code == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["usable"]["ultrasonic"] == ["/us/a/echoes", "/us/b/range"]
    assert set(doc["ignored_topics"]) == {"/us/a/range", "/ir"}
    assert "first echo of /us/a/echoes" in doc["ignored_topics"]["/us/a/range"]
    res = runner.invoke(app, ["run", str(log), "-o", str(tmp_path / "o"), "--json"])
    assert res.exit_code == 0, res.stderr
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    converted = sorted(t for t, entry in summary["topics"].items() if entry.get("converted"))
    assert converted == sorted(doc["usable"]["ultrasonic"] + doc["usable"]["lidar"])
    assert summary["ignored_topics"] == doc["ignored_topics"]
    # a pipeline naming the first-echo topic makes both commands use it
    pipeline = tmp_path / "p.yaml"
    pipeline.write_text("sensors:\n  topics:\n    /us/a/range: {model: ultrasonic}\n")
    res = runner.invoke(app, ["info", str(log), "--json", "--pipeline", str(pipeline)])
    assert "/us/a/range" in json.loads(res.stdout)["usable"]["ultrasonic"]
