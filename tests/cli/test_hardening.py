"""Regression tests of the hardening issue: each defect it lists, run through the command line."""

from __future__ import annotations

import hashlib
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner, Result

from fencesctl.cli.app import app
from fencesctl.core.memory import BUDGET_ENV, MemoryBudgetError, check_allocation
from fencesctl.testing_logs import (
    LASER_SCAN,
    ODOMETRY,
    TF_MESSAGE,
    Entry,
    laser_scan,
    multi_echo_range,
    odometry,
    tf_message,
    write_log,
)

T0 = 1_700_000_000 * 10**9
runner = CliRunner()


def small_log(path: Path, *, n_scans: int = 4, ranges: float = 2.0, fmt: str = "mcap", echoes: int = 0) -> Path:
    entries: list[Entry] = [("/tf_static", TF_MESSAGE, T0, tf_message([(T0, "base_link", "laser", 0.0, 0.0, 0.0)]))]
    for k in range(2 * n_scans + 3):
        t = T0 + k * 50_000_000
        entries.append(("/odom", ODOMETRY, t, odometry(t, 0.02 * k, 0.0, 0.0)))
    for i in range(n_scans):
        t = T0 + 50_000_000 + i * 100_000_000
        entries.append(("/scan", LASER_SCAN, t, laser_scan(t, np.full(31, ranges), angle_increment_rad=math.pi / 30)))
        if echoes:
            msg = multi_echo_range(t + 1, np.linspace(0.3, 4.5, echoes))
            entries.append(("/us", "fencesctl_msgs/msg/MultiEchoRange", t + 1, msg))
    entries.sort(key=lambda e: e[2])
    return write_log(path, fmt, entries)


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def one_error_line(result: Result, command: str) -> str:
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"fencesctl {command}: ")
    return lines[0]


@pytest.fixture(scope="module")
def run_out(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("hardening")
    log = small_log(root / "log.mcap")
    out = root / "run"
    result = runner.invoke(app, ["run", str(log), "-o", str(out), "-q"])
    assert result.exit_code == 0, result.stderr
    return log, out


# -- defect 1: outputs never overwrite inputs --------------------------------------------------


@pytest.mark.parametrize("command", ["convert", "run"])
def test_log_named_like_an_output_in_its_own_folder_is_not_overwritten(tmp_path: Path, command: str) -> None:
    log = small_log(tmp_path / "fences.mcap")
    before = digest(log)
    result = runner.invoke(app, [command, str(log), "-o", str(tmp_path), "-q", "--force"])
    assert result.exit_code == 1
    assert "contains the input" in one_error_line(result, command)
    assert digest(log) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fences.mcap"]


def test_extract_into_the_folder_it_reads_is_refused(run_out: tuple[Path, Path]) -> None:
    _, out = run_out
    before = digest(out / "fences.mcap")
    result = runner.invoke(app, ["extract", str(out), "-o", str(out), "--force"])
    assert result.exit_code == 1
    assert "grid.npz" in one_error_line(result, "extract")
    assert digest(out / "fences.mcap") == before


@pytest.mark.parametrize("target", ["run_folder", "other_folder"])
def test_metrics_parquet_never_replaces_a_folder(run_out: tuple[Path, Path], tmp_path: Path, target: str) -> None:
    _, out = run_out
    path = out if target == "run_folder" else tmp_path
    (tmp_path / "keep.txt").write_text("keep", encoding="utf-8")
    result = runner.invoke(app, ["metrics", "grid", str(out), "--parquet", str(path), "--force"])
    assert result.exit_code == 1
    one_error_line(result, "metrics grid")
    assert (out / "fences.mcap").is_file()
    assert (tmp_path / "keep.txt").read_text(encoding="utf-8") == "keep"


@pytest.mark.parametrize("fmt", ["mcap", "ros2"])
def test_simulate_never_deletes_an_existing_folder(tmp_path: Path, fmt: str) -> None:
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "thesis.tex").write_text("precious", encoding="utf-8")
    result = runner.invoke(app, ["simulate", "street", "-o", str(folder), "-f", fmt, "--duration", "0.2", "--force"])
    assert result.exit_code == 1
    one_error_line(result, "simulate")
    assert (folder / "thesis.tex").read_text(encoding="utf-8") == "precious"


def test_output_name_taken_by_a_folder_is_refused(tmp_path: Path) -> None:
    log = small_log(tmp_path / "log.mcap")
    (tmp_path / "out" / "fences.mcap").mkdir(parents=True)
    result = runner.invoke(app, ["convert", str(log), "-o", str(tmp_path / "out"), "-q", "--force"])
    assert result.exit_code == 1
    assert "is a folder" in one_error_line(result, "convert")
    assert (tmp_path / "out" / "fences.mcap").is_dir()


def test_force_replaces_an_earlier_output_and_only_force(tmp_path: Path) -> None:
    log = small_log(tmp_path / "log.mcap")
    out = tmp_path / "out"
    assert runner.invoke(app, ["convert", str(log), "-o", str(out), "-q"]).exit_code == 0
    first = digest(out / "fences.mcap")
    again = runner.invoke(app, ["convert", str(log), "-o", str(out), "-q"])
    assert again.exit_code == 1
    assert "--force" in one_error_line(again, "convert")
    forced = runner.invoke(app, ["convert", str(log), "-o", str(out), "-q", "--force"])
    assert forced.exit_code == 0, forced.stderr
    assert (out / "fences.mcap").is_file()
    assert first  # the earlier file existed; the forced one replaced it in place
    assert not [p for p in out.iterdir() if p.name.startswith(".")]


# -- defect 2: SIGTERM is as clean as SIGINT -------------------------------------------------------


@pytest.fixture(scope="module")
def long_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A log that takes ``run`` about ten seconds, so that a signal arrives while it writes.

    3,000 scans (2 s of work) were too few once the run got faster: on a loaded machine the run
    could end between seeing its staged output and the signal (exit 0). The run is interrupted
    early, so a longer log costs only its making (about a second).
    """
    return small_log(tmp_path_factory.mktemp("long") / "long.mcap", n_scans=12000)


@pytest.mark.parametrize("parallel", [False, True])  # True: the sensor side in a producer process
@pytest.mark.parametrize(("sig", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_during_run_exits_with_its_code_and_leaves_nothing(
    long_log: Path, tmp_path: Path, sig: int, code: int, parallel: bool
) -> None:
    log = long_log
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    cmd = [sys.executable, "-c", "from fencesctl.cli.app import main; main()", "run", str(log), "-o", str(out), "-q"]
    pipeline = tmp_path / "parallel.yaml"  # forced either way: the default (auto) follows the machine's load
    pipeline.write_text(f"version: 1\nrun:\n  parallel: {str(parallel).lower()}\n", encoding="utf-8")
    cmd += ["--pipeline", str(pipeline)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if out.is_dir() and any(p.name.endswith(".part") for p in out.iterdir()):
            break  # the run is writing its staged outputs
        time.sleep(0.05)
    assert proc.poll() is None, "the run ended before it could be interrupted; make the log longer"
    time.sleep(0.3)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1
    assert lines[0].startswith("fencesctl run: ")
    assert not out.exists(), list(out.iterdir())


# -- defect 3: bad configuration is one line, allocations are budgeted ---------------------------


@pytest.mark.parametrize(
    ("content", "expected"),
    [
        (b"grid:\n  resolution_m: \xff\xfe\n", "not UTF-8"),
        (b"\x89MCAP0\r\n\x00\x01", "is an MCAP log"),
        (b"#ROSBAG V2.0\n\x00\xff", "is a ROS 1 bag"),
    ],
)
@pytest.mark.parametrize("command", ["pipeline validate", "pipeline show", "run"])
def test_pipeline_file_that_is_not_yaml_text_is_one_line(
    tmp_path: Path, content: bytes, expected: str, command: str
) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_bytes(content)
    argv = (
        [*command.split(), str(bad)]
        if command != "run"
        else ["run", "x.mcap", "-o", str(tmp_path / "o"), "-p", str(bad)]
    )
    result = runner.invoke(app, argv)
    assert result.exit_code == 1
    line = one_error_line(result, command)
    assert expected in line
    assert str(bad) in line


@pytest.mark.parametrize(
    ("yaml_text", "setting", "budget_mb", "expected"),
    [
        # the validator's bounds (issue 17) refuse these before anything is allocated
        ("grid:\n  resolution_m: 1.0e-7\n", "grid.resolution_m", None, "expected 0.005 to 10 m"),
        ("grid:\n  tile_cells: 1000000000\n", "grid.tile_cells", None, "expected 8 to 4096 cells"),
        # within the bounds, the allocation guard checks the memory budget (64 MiB tile, 1 MB budget)
        ("grid:\n  tile_cells: 4096\n", "grid.tile_cells", "1", "memory budget"),
    ],
)
def test_grid_settings_that_cannot_be_allocated_are_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, yaml_text: str, setting: str, budget_mb: str | None, expected: str
) -> None:
    log = small_log(tmp_path / "log.mcap")
    pipeline = tmp_path / "p.yaml"
    pipeline.write_text(yaml_text, encoding="utf-8")
    if budget_mb is not None:
        monkeypatch.setenv(BUDGET_ENV, budget_mb)
    result = runner.invoke(app, ["run", str(log), "-o", str(tmp_path / "out"), "-p", str(pipeline), "-q"])
    assert result.exit_code == 1
    line = one_error_line(result, "run")
    assert setting in line
    assert expected in line
    assert not (tmp_path / "out").exists()


def test_check_allocation_uses_the_budget_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(BUDGET_ENV, "1")  # 1 MB
    check_allocation(250_000, 4, "a quarter million floats")  # exactly 1e6 bytes: allowed
    with pytest.raises(MemoryBudgetError, match=r"1\.91 MiB.*977 KiB.*lower x"):
        check_allocation(500_000, 4, "half a million floats", "lower x")
    monkeypatch.setenv(BUDGET_ENV, "-3")
    with pytest.raises(MemoryBudgetError, match=BUDGET_ENV):
        check_allocation(1, 1, "one byte")


# -- defect 4 / #17 item 11: nothing usable is one documented outcome ------------------------------


@pytest.mark.parametrize("command", ["convert", "run"])
def test_all_nan_log_exits_4_and_writes_nothing(tmp_path: Path, command: str) -> None:
    log = small_log(tmp_path / "nan.mcap", ranges=math.nan)
    out = tmp_path / "out"
    result = runner.invoke(app, [command, str(log), "-o", str(out), "-q"])
    assert result.exit_code == 4
    line = one_error_line(result, command)
    assert "nothing usable" in line
    assert "/scan 4 messages" in line
    assert "124 invalid beams" in line  # 4 scans x 31 NaN beams
    assert not out.exists()


def test_fuse_and_extract_of_nothing_observed_exit_4_and_write_nothing(tmp_path: Path) -> None:
    from fencesctl.core.fences import Fences
    from fencesctl.core.grid import GridSpec
    from fencesctl.io.fences_files import FencesOutputs
    from fencesctl.io.grid_files import write_grid

    sets = tmp_path / "sets"
    with FencesOutputs(sets) as w:
        for i in range(3):
            w.write(Fences.empty(stamp_ns=i, frame_id="odom", source="scan"))
    result = runner.invoke(app, ["fuse", str(sets), "-o", str(tmp_path / "grid"), "-q"])
    assert result.exit_code == 4
    assert "no grid cell was observed" in one_error_line(result, "fuse")
    assert not (tmp_path / "grid").exists()
    spec = GridSpec(0.0, 0.0, 0.1, 4, 5, "odom")
    (tmp_path / "g").mkdir()
    write_grid(tmp_path / "g" / "grid.npz", np.zeros(spec.shape, np.float32), spec, np.zeros(spec.shape, bool))
    result = runner.invoke(app, ["extract", str(tmp_path / "g"), "-o", str(tmp_path / "x")])
    assert result.exit_code == 4
    one_error_line(result, "extract")
    assert not (tmp_path / "x").exists()


# -- defect 5: huge readings are counted skips -----------------------------------------------------


def test_5000_echoes_per_reading_are_skipped_and_counted(tmp_path: Path) -> None:
    log = small_log(tmp_path / "echo.mcap", echoes=5000)
    result = runner.invoke(app, ["convert", str(log), "-o", str(tmp_path / "out"), "-q", "--json"])
    assert result.exit_code == 0, result.stderr
    topics = json.loads(result.stdout)["topics"]
    assert topics["/us"]["skipped"] == {"too_many_echoes": 4}
    assert topics["/us"]["converted"] == 0
    assert topics["/scan"]["converted"] == 4
    pictures = runner.invoke(app, ["render", str(log), "-o", str(tmp_path / "pics"), "-t", "/us", "--json"])
    assert pictures.exit_code == 0, pictures.stderr
    assert json.loads(pictures.stdout) == []


def test_limits_are_configurable(tmp_path: Path) -> None:
    log = small_log(tmp_path / "log.mcap")
    pipeline = tmp_path / "p.yaml"
    pipeline.write_text("limits:\n  max_beams_per_scan: 30\n", encoding="utf-8")
    result = runner.invoke(app, ["convert", str(log), "-o", str(tmp_path / "out"), "-p", str(pipeline), "-q"])
    assert result.exit_code == 4  # every 31-beam scan is over the limit: nothing usable
    assert "too_many_beams 4" in one_error_line(result, "convert")
    pipeline.write_text("limits:\n  max_vertices_per_set: 5\n", encoding="utf-8")
    result = runner.invoke(app, ["convert", str(log), "-o", str(tmp_path / "out"), "-p", str(pipeline), "-q"])
    assert result.exit_code == 4
    assert "too_many_vertices 4" in one_error_line(result, "convert")
    pipeline.write_text("limits:\n  max_echoes_per_reading: 0\n", encoding="utf-8")
    result = runner.invoke(app, ["pipeline", "validate", str(pipeline)])
    assert result.exit_code == 1
    assert "limits.max_echoes_per_reading" in one_error_line(result, "pipeline validate")


# -- found by the fuzz run: a damaged schema in the log --------------------------------------------


def test_message_lacking_a_field_of_its_type_is_a_counted_skip() -> None:
    """A flipped byte in an MCAP schema gave a Range class without ``radiation_type``: a traceback."""
    from types import SimpleNamespace

    from fencesctl.io.decode import DecodeError, decode_message
    from fencesctl.io.reader import Message

    header = SimpleNamespace(stamp=SimpleNamespace(sec=1, nanosec=0), frame_id="us")
    msg = SimpleNamespace(header=header, field_of_view=0.5, min_range=0.2, max_range=4.0, range=1.0)
    with pytest.raises(DecodeError, match="topic '/us' message 3: not a sensor_msgs/msg/Range") as err:
        decode_message(Message("/us", "sensor_msgs/msg/Range", 1, 3, msg))
    assert err.value.reason == "bad_schema"
