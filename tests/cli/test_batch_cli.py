"""``fencesctl batch`` on the command line: exit codes 0 / 1 / 3, ``--json``, one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from fencesctl.cli.app import app
from fencesctl.io.reader import MCAP_MAGIC
from fencesctl.pipeline.batch_metrics import BATCH_METRICS
from fencesctl.pipeline.simulate import SimulationConfig, simulate_log

runner = CliRunner()
LIGHT = {
    "grid": {"resolution_m": 0.2},
    "outputs": {"foxglove": False},
    "sensors": {"auto": False, "topics": {"/lidar_front/scan": {"model": "lidar"}}},
}


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("batch_cli")
    simulate_log(SimulationConfig(scenario="street", duration_s=1.0, lidar_beams=61), root / "logs" / "street.mcap")
    (root / "logs" / "broken.mcap").write_bytes(MCAP_MAGIC + b"\x02" * 300)
    (root / "logs" / "README.md").write_text("test drives\n")
    (root / "light.yaml").write_text(yaml.safe_dump(LIGHT))
    return root


def batch(folder: Path, *args: str) -> tuple[int, str, str]:
    base = ["batch", "-o", str(folder / "out"), "-p", str(folder / "light.yaml"), "--workers", "1", "-m", "truth"]
    res = runner.invoke(app, [*base, *args])
    return res.exit_code, res.stdout, res.stderr


def test_a_failed_log_gives_exit_1_and_the_json_report(folder: Path) -> None:
    code, out, err = batch(folder, str(folder / "logs"), "--json")
    assert code == 1, err
    doc = json.loads(out)
    assert (doc["totals"]["ok"], doc["totals"]["failed"], doc["totals"]["ignored_files"]) == (1, 1, 1)
    assert doc["exit_code"] == 1
    broken = next(r for r in doc["logs"] if r["name"] == "broken")
    assert broken["status"] == "failed"
    assert str(folder / "logs" / "broken.mcap") in broken["error"]
    assert f"failed broken: {broken['error']}" in " ".join(err.split())
    assert "Traceback" not in err
    assert json.loads((folder / "out" / "batch.json").read_text())["totals"] == doc["totals"]


def test_thresholds_give_exit_3_naming_the_log_and_exit_0_when_met(folder: Path) -> None:
    street = str(folder / "logs" / "street.mcap")
    code, out, err = batch(folder, street, "--fail-if", "free_iou < 2")
    assert code == 3, err
    assert "threshold failed: street: free_iou = " in err
    assert "street" in out
    assert "skipped" in out  # resumed from the first test's folder (or run now if alone)
    code, out, err = batch(folder, street, "--fail-if", "free_iou > 2", "--json")
    assert code == 0, err
    assert json.loads(out)["violations"] == []
    code, out, err = batch(folder, street, "--fail-if", "readings_converted>0", "--fail-if", "readings_skipped>0")
    assert code == 3, err
    assert "threshold failed: street: readings_converted = 11 > 0" in err  # 1 s of 10 Hz scans
    assert "readings_skipped" not in err


def test_no_resume_runs_again(folder: Path) -> None:
    code, out, err = batch(folder, str(folder / "logs" / "street.mcap"), "--no-resume", "--json")
    assert code == 0, err
    assert [r["status"] for r in json.loads(out)["logs"]] == ["ok"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["LOGS/street.mcap", "-m", "speed"],
            f"--metrics 'speed': unknown metric; available: {', '.join(sorted(BATCH_METRICS))}",
        ),
        (
            ["LOGS/street.mcap", "--fail-if", "free_iou_vs_grid>1"],
            "free_iou_vs_grid is reported by --metrics grid, which was not requested",
        ),
        (["LOGS/street.mcap", "--fail-if", "free_iou>>1"], "is not a number"),
        (["LOGS/street.mcap", "--fail-if", "speed>1"], "unknown metric key 'speed'"),
        (["LOGS/nothing.mcap"], "nothing.mcap: no such file or folder"),
        (["LOGS/street.mcap", "--workers", "0"], "--workers: got 0, expected an integer >= 1"),
        (["LOGS/*.txt"], "no logs found in"),
    ],
)
def test_bad_options_are_one_line_and_exit_1(folder: Path, args: list[str], message: str) -> None:
    code, _, err = batch(folder, *[a.replace("LOGS", str(folder / "logs")) for a in args])
    assert code == 1
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("fencesctl batch: error: ")
    assert message in lines[0]
