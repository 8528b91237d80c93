"""`fencesctl metrics truth|grid` on the room log, with a ground truth written by hand."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from fencesctl.cli.app import app
from fencesctl.core.truth import GroundTruth, PolygonSet
from fencesctl.io.ground_truth import TRUTH_TOPIC, ground_truth_to_message
from fencesctl.io.schemas import GROUND_TRUTH_MSGTYPE
from fencesctl.pipeline import stages
from fencesctl.pipeline.config import PipelineConfig
from fencesctl.testing_logs import write_log


def room_truth(half: tuple[float, float], thickness: float = 0.3) -> GroundTruth:
    hx, hy = half
    t = thickness
    walls = [
        [[(-hx - t, -hy - t), (hx + t, -hy - t), (hx + t, -hy), (-hx - t, -hy)]],
        [[(-hx - t, hy), (hx + t, hy), (hx + t, hy + t), (-hx - t, hy + t)]],
        [[(-hx - t, -hy), (-hx, -hy), (-hx, hy), (-hx - t, hy)]],
        [[(hx, -hy), (hx + t, -hy), (hx + t, hy), (hx, hy)]],
    ]
    inside = [[[(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]]]
    return GroundTruth(
        frame_id="odom",
        obstacles=PolygonSet.from_rings(walls, ["wall"] * 4),
        observable=PolygonSet.from_rings(inside),
        world="room",
    )


@pytest.fixture(scope="module")
def scored(
    room: Path, room_half_size: tuple[float, float], tmp_path_factory: pytest.TempPathFactory
) -> tuple[Path, Path]:
    base = tmp_path_factory.mktemp("metrics")
    out = base / "out"
    stages.run(room, out, PipelineConfig())
    truth_log = write_log(
        base / "truth.mcap",
        "mcap",
        [(TRUTH_TOPIC, GROUND_TRUTH_MSGTYPE, 1, ground_truth_to_message(room_truth(room_half_size)))],
    )
    return out, truth_log


def test_truth_metrics_of_the_room(scored: tuple[Path, Path], tmp_path: Path) -> None:
    out, truth_log = scored
    runner = CliRunner()
    res = runner.invoke(
        app,
        ["metrics", "truth", str(out), "--truth", str(truth_log), "--json", "--parquet", str(tmp_path / "m.parquet")],
    )
    assert res.exit_code == 0, res.stderr
    data = json.loads(res.stdout)
    for key in (
        "free_iou",
        "free_precision",
        "false_free_m2",
        "false_free_ratio",
        "chamfer_m",
        "hausdorff_m",
        "completeness",
        "sigma_within_1",
        "sigma_within_2",
        "fences_bytes",
        "grid_bytes",
    ):
        assert key in data
    assert data["free_iou"] > 0.85
    assert data["free_precision"] > 0.97
    assert data["chamfer_m"] < 0.1
    assert data["completeness"] > 0.8
    assert data["fences_bytes"] < data["grid_bytes"]
    row = pd.read_parquet(tmp_path / "m.parquet")
    assert len(row) == 1
    assert row["free_iou"].iloc[0] == pytest.approx(data["free_iou"])


def test_fail_if_gives_exit_3(scored: tuple[Path, Path]) -> None:
    out, truth_log = scored
    runner = CliRunner()
    res = runner.invoke(app, ["metrics", "truth", str(out), "--truth", str(truth_log), "--fail-if", "free_iou>0.5"])
    assert res.exit_code == 3
    assert "free_iou" in res.stderr
    res = runner.invoke(app, ["metrics", "truth", str(out), "--truth", str(truth_log), "--fail-if", "nonsense>1"])
    assert res.exit_code == 1
    assert "nonsense" in res.stderr


def test_grid_metrics_agree(scored: tuple[Path, Path]) -> None:
    out, _ = scored
    res = CliRunner().invoke(app, ["metrics", "grid", str(out), "--json"])
    assert res.exit_code == 0, res.stderr
    data = json.loads(res.stdout)
    assert data["free_iou_vs_grid"] > 0.95
    assert data["obstacle_chamfer_vs_grid_m"] < 0.1


def test_truth_missing_is_one_line(scored: tuple[Path, Path], room: Path) -> None:
    out, _ = scored
    res = CliRunner().invoke(app, ["metrics", "truth", str(out), "--truth", str(room)])
    assert res.exit_code == 1
    assert "ground truth" in res.stderr
    assert "Traceback" not in res.stderr


def test_a_run_agrees_with_its_own_returns(room: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    stages.run(room, out, PipelineConfig())
    runner = CliRunner()
    result = runner.invoke(app, ["metrics", "hits", str(out), "--log", str(room), "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["hit_points"] > 5000
    assert data["hits_in_free"] < 0.005  # a static room: no return may lie in its free space
    assert data["hit_coverage"] > 0.95
    assert data["lidar_scan_points"] == data["hit_points"]
    failed = runner.invoke(app, ["metrics", "hits", str(out), "--log", str(room), "--fail-if", "hit_coverage>0.5"])
    assert failed.exit_code == 3
    bad = runner.invoke(app, ["metrics", "hits", str(out), "--log", str(room), "--tol-m", "-1"])
    assert bad.exit_code == 1
    assert "--tol-m" in bad.output
