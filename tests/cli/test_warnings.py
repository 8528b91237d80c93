"""Never report nonsense as fact (issue 17): ``warnings`` and ``--strict`` in info, convert, run; metrics grid."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from fencesctl.cli.app import app
from fencesctl.core.grid import GridSpec
from fencesctl.io.grid_files import write_grid
from fencesctl.testing_logs import (
    LASER_SCAN,
    ODOMETRY,
    RANGE,
    TF_MESSAGE,
    Entry,
    flip_summary_bit,
    inflate_ros2_count,
    laser_scan,
    odometry,
    range_msg,
    tf_message,
    write_log,
)

T0 = 1_700_000_000 * 10**9
MS = 1_000_000
runner = CliRunner()


def small_log(path: Path, fmt: str = "mcap") -> Path:
    """12 odometry messages and 7 scans on ``/lidar_front/scan`` over 1.1 s."""
    out: list[Entry] = [
        ("/odom", ODOMETRY, T0 + i * 100 * MS, odometry(T0 + i * 100 * MS, 0.1 * i, 0, 0)) for i in range(12)
    ]
    out += [
        ("/lidar_front/scan", LASER_SCAN, T0 + i * 150 * MS, laser_scan(T0 + i * 150 * MS, [1.0, 2.0]))
        for i in range(7)
    ]
    return write_log(path, fmt, sorted(out, key=lambda e: e[2]))


def invoke_json(*args: str) -> tuple[int, Any, str]:
    res = runner.invoke(app, [*args, "--json"])
    return res.exit_code, (json.loads(res.stdout) if res.stdout.strip() else None), res.stderr


def by_kind(summary: dict[str, Any]) -> dict[tuple[str, str], dict[str, Any]]:
    return {(w["kind"], w["topic"]): w for w in summary["warnings"]}


def test_info_json_on_a_flipped_summary_byte_gives_the_true_topics_and_counts(tmp_path: Path) -> None:
    good = small_log(tmp_path / "good.mcap")
    code, truth, _ = invoke_json("info", str(good))
    assert code == 0
    assert truth["warnings"] == []
    assert truth["figures_from"] == "the summary section (CRC verified)"
    for where in ("topic", "channel_count"):
        bad = flip_summary_bit(good, tmp_path / f"bad_{where}.mcap", where, "/lidar_front/scan")
        code, info, _ = invoke_json("info", str(bad))
        assert code == 0
        assert [(t["name"], t["count"]) for t in info["topics"]] == [("/lidar_front/scan", 7), ("/odom", 12)]
        assert (info["message_count"], info["start_ns"], info["duration_s"]) == (19, T0, 1.1)
        assert "data section" in info["figures_from"]
        assert list(by_kind(info)) == [("summary_crc", "")]
    res = runner.invoke(app, ["info", str(bad), "--strict"])
    assert res.exit_code == 1
    assert "summary_crc" in res.stdout
    assert res.stderr.strip().splitlines() == ["fencesctl info: --strict: 1 warning(s): summary_crc"]
    assert runner.invoke(app, ["info", str(good), "--strict"]).exit_code == 0


def test_info_labels_inflated_ros2_counts_as_claims(tmp_path: Path) -> None:
    bag = small_log(tmp_path / "bag", "ros2")
    inflate_ros2_count(bag, "/lidar_front/scan", 999_251)
    code, info, _ = invoke_json("info", str(bag))
    assert code == 0
    scan = next(t for t in info["topics"] if t["name"] == "/lidar_front/scan")
    assert (scan["count"], scan["claimed_count"]) == (7, 999_251)
    assert info["message_count"] == 19
    assert ("metadata_count", "/lidar_front/scan") in by_kind(info)
    table = runner.invoke(app, ["info", str(bag)]).stdout
    assert "(claimed 999251)" in table


def nonsense_log(path: Path) -> Path:
    """All-NaN odometry, scans whose stamps repeat, and an ultrasonic sensor with a 50 rad field of view."""
    out: list[Entry] = []
    for i in range(6):
        t = T0 + i * 100 * MS
        out.append(("/odom", ODOMETRY, t, odometry(t, math.nan, 0.0, 0.0)))
        stamp = T0 + min(i, 3) * 100 * MS  # messages 4 and 5 repeat message 3's stamp
        out.append(("/scan", LASER_SCAN, t + 1, laser_scan(stamp, [1.0, 2.0, 1.5])))
        out.append(("/us", RANGE, t + 2, range_msg(t + 2, 1.0, field_of_view_rad=50.0 if i == 2 else 1.0)))
    return write_log(path, "mcap", sorted(out, key=lambda e: e[2]))


def test_convert_reports_every_warning_and_strict_fails_after_writing(tmp_path: Path) -> None:
    log = nonsense_log(tmp_path / "n.mcap")
    code, summary, _ = invoke_json("convert", str(log), "-o", str(tmp_path / "out"))
    assert code == 0
    warnings = by_kind(summary)
    assert (warnings["invalid_pose", "/odom"]["count"], warnings["invalid_pose", "/odom"]["first_index"]) == (6, 0)
    assert (warnings["stamp_duplicate", "/scan"]["count"], warnings["stamp_duplicate", "/scan"]["first_index"]) == (
        2,
        4,
    )
    assert (warnings["implausible_fov", "/us"]["count"], warnings["implausible_fov", "/us"]["first_index"]) == (1, 2)
    assert summary["topics"]["/scan"]["converted"] == 4
    assert summary["topics"]["/us"]["skipped"] == {"implausible_fov": 1}
    assert summary["poses"]["source"] is None
    assert "all invalid" in summary["poses"]["note"]
    assert "/odom: 6" in summary["poses"]["note"]
    table = runner.invoke(app, ["convert", str(log), "-o", str(tmp_path / "out2")]).stdout
    assert "Warnings" in table
    assert "implausible_fov" in table
    res = runner.invoke(app, ["convert", str(log), "-o", str(tmp_path / "out3"), "--strict", "--quiet"])
    assert res.exit_code == 1
    assert res.stderr.strip().splitlines()[-1].startswith("fencesctl convert: --strict: 3 warning(s)")
    assert (tmp_path / "out3" / "fences.mcap").is_file()  # the outputs are valid and kept


def loop_log(path: Path) -> Path:
    """odom -> base_link (moving), base_link -> laser, and a static laser -> odom that closes a loop."""
    out: list[Entry] = [
        ("/tf_static", TF_MESSAGE, T0, tf_message([(T0, "base_link", "laser", 0.2, 0.0, 0.0)])),
        ("/tf_static", TF_MESSAGE, T0 + 1, tf_message([(T0 + 1, "laser", "odom", 1.0, 0.0, 0.0)])),
    ]
    for i in range(11):
        t = T0 + i * 100 * MS
        out.append(("/tf", TF_MESSAGE, t, tf_message([(t, "odom", "base_link", 0.1 * i, 0.0, 0.0)])))
        out.append(("/scan", LASER_SCAN, t + 2, laser_scan(t + 2, np.full(31, 2.0))))
    return write_log(path, "mcap", sorted(out, key=lambda e: e[2]))


def test_run_keeps_the_fixed_frame_on_a_tf_loop_and_strict_fails(tmp_path: Path) -> None:
    log = loop_log(tmp_path / "loop.mcap")
    code, summary, _ = invoke_json("run", str(log), "-o", str(tmp_path / "out"), "--strict")
    assert code == 1
    assert summary["frame_id"] == "odom"
    assert (summary["poses"]["fixed_frame"], summary["poses"]["base_frame"]) == ("odom", "base_link")
    assert [w["kind"] for w in summary["warnings"]] == ["tf_loop"]
    on_disk = json.loads((tmp_path / "out" / "summary.json").read_text(encoding="utf-8"))
    assert on_disk["warnings"] == summary["warnings"]
    # every scan gets a pose in odom but the last one, 2 ns after the last pose
    assert summary["topics"]["/scan"]["converted"] == 10
    assert summary["topics"]["/scan"]["skipped"] == {"no_pose_after_last": 1}


def test_metrics_grid_refuses_a_nan_grid_as_extract_does(tmp_path: Path) -> None:
    spec = GridSpec(0.0, 0.0, 0.1, 20, 30, "odom")
    logodds = np.zeros(spec.shape, dtype=np.float32)
    logodds[5:15, 5:25] = -2.0
    write_grid(tmp_path / "g" / "grid.npz", logodds, spec)
    assert runner.invoke(app, ["extract", str(tmp_path / "g"), "-o", str(tmp_path / "out")]).exit_code == 0
    code, good, _ = invoke_json("metrics", "grid", str(tmp_path / "out"), "--grid", str(tmp_path / "g"))
    assert code == 0
    assert good["free_iou_vs_grid"] > 0.5  # a finite grid has metrics
    write_grid(tmp_path / "nan" / "grid.npz", np.full(spec.shape, np.nan, dtype=np.float32), spec)
    metrics = runner.invoke(app, ["metrics", "grid", str(tmp_path / "out"), "--grid", str(tmp_path / "nan"), "--json"])
    extract = runner.invoke(app, ["extract", str(tmp_path / "nan"), "-o", str(tmp_path / "out2")])
    assert (metrics.exit_code, extract.exit_code) == (1, 1)
    assert metrics.stdout == ""
    for res, who in ((metrics, "grid_metrics"), (extract, "extract")):
        (line,) = res.stderr.strip().splitlines()
        assert f"{who}: grid 'prob' cell [0, 0] is nan, expected a probability in [0, 1] (600 of 600 cells" in line


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("grid:\n  resolution_m: 1.0e-7\n  tile_cells: 1000000000\n", "grid.resolution_m: got 1e-07"),
        ("grid:\n  tile_cells: 1000000000\n", "grid.tile_cells: got 1000000000"),
        ("grid:\n  resolution_m: 0.1\n  resolution_m: 0.2\n", "grid.resolution_m: duplicate key at line 3"),
    ],
)
def test_pipeline_validate_refuses_what_run_cannot_do(tmp_path: Path, text: str, needle: str) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(text, encoding="utf-8")
    res = runner.invoke(app, ["pipeline", "validate", str(path)])
    assert res.exit_code == 1
    (line,) = res.stderr.strip().splitlines()
    assert needle in line
