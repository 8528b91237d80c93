"""`batch` over a folder of simulated logs of all three formats, a corrupt file and a non-log file.

The logs are short (1 s) and the pipeline reads only the LiDAR at 0.2 m, so that the whole
module stays fast; the behaviour under test (one row per log, isolation of failures, atomic
folders, resume, thresholds, the same rows from every executor) does not depend on the size.
"""

from __future__ import annotations

import json
import math
import os
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from fencesctl.io.ground_truth import TRUTH_TOPIC
from fencesctl.io.reader import MCAP_MAGIC, open_log
from fencesctl.pipeline import batch, metrics_stage, stages
from fencesctl.pipeline.batch_metrics import BATCH_METRICS
from fencesctl.pipeline.batch_report import EXIT_FAILED, EXIT_OK, EXIT_THRESHOLD, BatchReport
from fencesctl.pipeline.batch_task import STAMP_DIR, LogResult, LogTask, config_hash, run_log_task
from fencesctl.pipeline.config import PipelineConfig, parse_config
from fencesctl.pipeline.simulate import SimulationConfig, simulate_log
from fencesctl.testing_logs import write_log

LIGHT = {
    "grid": {"resolution_m": 0.2},
    "outputs": {"foxglove": False},
    "sensors": {"auto": False, "topics": {"/lidar_front/scan": {"model": "lidar"}}},
}
TIMINGS = ("seconds_",)


def light_config() -> PipelineConfig:
    return parse_config(LIGHT)


def make_logs(root: Path) -> Path:
    """street.mcap, sub/car_park.bag, sub/indoor (ROS 2), notruth.mcap, corrupt.mcap, notes.txt."""
    root.mkdir(parents=True, exist_ok=True)
    for scenario, path, fmt in (
        ("street", root / "street.mcap", "mcap"),
        ("car_park", root / "sub" / "car_park.bag", "ros1"),
        ("indoor", root / "sub" / "indoor", "ros2"),
    ):
        simulate_log(SimulationConfig(scenario=scenario, duration_s=1.0, lidar_beams=61), path, fmt)
    with open_log(root / "street.mcap") as log:  # a real log's situation: no ground truth
        entries = [(m.topic, m.msgtype, m.log_time_ns, m.msg) for m in log.messages() if m.topic != TRUTH_TOPIC]
    write_log(root / "notruth.mcap", "mcap", entries)
    (root / "corrupt.mcap").write_bytes(MCAP_MAGIC + b"\x01not really an mcap record" * 40)
    (root / "notes.txt").write_text("drives of 2026-12-15\n")
    return root


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_logs(tmp_path_factory.mktemp("batch") / "logs")


@pytest.fixture(scope="module")
def first(logs: Path) -> tuple[batch.BatchPlan, BatchReport]:
    """One in-process batch with both metrics, into logs/../out."""
    plan = batch.plan_batch([str(logs)], logs.parent / "out", light_config(), metrics=["truth", "grid"])
    report, _ = batch.run_batch(plan, workers=1)
    return plan, report


def by_name(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    return {str(r["name"]): r for r in rows}


def without_timings(row: dict[str, Any], *, status: bool = True) -> dict[str, Any]:
    """The row without timings (and status), NaN as a string so that equal rows compare equal."""
    return {
        k: "NaN" if isinstance(v, float) and math.isnan(v) else v
        for k, v in row.items()
        if not k.startswith(TIMINGS) and (status or k != "status")
    }


def test_one_row_per_log_and_a_corrupt_log_fails_alone(first: tuple[batch.BatchPlan, BatchReport], logs: Path) -> None:
    _plan, report = first
    rows = by_name(report.rows)
    assert list(rows) == ["corrupt", "notruth", "street", "car_park", "indoor"]  # resolved-path order
    assert {n: r["status"] for n, r in rows.items()} == {
        "corrupt": "failed",
        "notruth": "ok",
        "street": "ok",
        "car_park": "ok",
        "indoor": "ok",
    }
    error = rows["corrupt"]["error"]
    assert str(logs / "corrupt.mcap") in error
    assert "\n" not in error
    assert {n: r["format"] for n, r in rows.items()} == {
        "corrupt": "mcap",
        "notruth": "mcap",
        "street": "mcap",
        "car_park": "ros1",
        "indoor": "ros2-sqlite3",
    }
    assert report.exit_code == EXIT_FAILED
    totals = report.totals()
    assert (totals["ok"], totals["failed"], totals["skipped"], totals["ignored_files"]) == (4, 1, 0, 1)
    assert totals["ignored_examples"] == [str(logs / "notes.txt")]
    for name in ("street", "car_park", "indoor"):
        assert rows[name]["size_bytes"] > 0
        assert rows[name]["duration_s"] == pytest.approx(1.0, abs=0.1)


def test_each_folder_holds_exactly_what_run_writes(
    first: tuple[batch.BatchPlan, BatchReport], logs: Path, tmp_path: Path
) -> None:
    plan, report = first
    outroot = plan.tasks[0].outroot
    alone = tmp_path / "alone"
    summary = stages.run(logs / "sub" / "car_park.bag", alone, light_config())
    expected = sorted(p.name for p in alone.iterdir())
    for name in ("notruth", "street", "car_park", "indoor"):
        assert sorted(p.name for p in (outroot / name).iterdir()) == expected, name
    assert not (outroot / "corrupt").exists()
    # Nothing else in the root: no staging folders left, the stamps hidden, the two report files.
    assert sorted(p.name for p in outroot.iterdir()) == sorted(
        [STAMP_DIR, "batch.json", "batch.parquet", "notruth", "street", "car_park", "indoor"]
    )
    row = by_name(report.rows)["car_park"]
    mine = json.loads((outroot / "car_park" / stages.SUMMARY_FILE).read_text())
    for key in ("sets_converted", "fused", "grid"):
        assert mine[key] == summary[key]  # the same run, deterministic
    assert row["readings_converted"] == summary["sets_converted"]
    assert row["vertices"] == summary["fused"]["vertices"]
    assert row["free_polygons"] == summary["fused"]["free_polygons"]
    assert row["observed_cells"] == summary["grid"]["observed_cells"]
    assert row["seconds_total"] > 0


def test_metrics_are_those_of_the_metrics_command(first: tuple[batch.BatchPlan, BatchReport], logs: Path) -> None:
    plan, report = first
    outroot = plan.tasks[0].outroot
    rows = by_name(report.rows)
    truth = metrics_stage.truth_report(outroot / "street", logs / "street.mcap")
    grid = metrics_stage.grid_report(outroot / "indoor", light_config())
    for key in BATCH_METRICS["truth"].keys:
        assert rows["street"][key] == pytest.approx(float(truth[key]), nan_ok=True), key
    for key in BATCH_METRICS["grid"].keys:
        assert rows["indoor"][key] == pytest.approx(float(grid[key]), nan_ok=True), key
    assert 0 < rows["street"]["free_iou"] <= 1


def test_a_log_without_ground_truth_has_null_truth_columns_and_a_counted_reason(
    first: tuple[batch.BatchPlan, BatchReport],
) -> None:
    _, report = first
    row = by_name(report.rows)["notruth"]
    assert row["status"] == "ok"
    assert row["metrics_unavailable"] == "truth"
    assert "no ground truth" in row["metrics_note"]
    only_truth = set(BATCH_METRICS["truth"].keys) - set(BATCH_METRICS["grid"].keys)
    assert all(row[k] is None for k in only_truth)
    assert row["free_iou_vs_grid"] is not None  # the grid metric does not need truth
    totals = report.totals()
    assert totals["metrics_unavailable"] == {"truth": 1}
    assert list(totals["metrics_unavailable_reasons"].values()) == [1]
    assert "no ground truth" in next(iter(totals["metrics_unavailable_reasons"]))


def test_the_parquet_and_json_reports_agree(first: tuple[batch.BatchPlan, BatchReport]) -> None:
    plan, _report = first
    outroot = plan.tasks[0].outroot
    table = pq.read_table(outroot / "batch.parquet")
    assert table.num_rows == 5
    assert table.schema.field("status").type == pa.string()
    assert table.schema.field("readings").type == pa.int64()
    assert table.schema.field("free_iou").type == pa.float64()
    meta = table.schema.metadata
    assert meta[b"fencesctl.config_hash"].decode() == config_hash(light_config()) == plan.config_hash
    parquet_rows = table.to_pylist()
    doc = json.loads((outroot / "batch.json").read_text())
    assert doc["config_hash"] == plan.config_hash
    assert doc["totals"]["logs"] == 5
    assert doc["exit_code"] == EXIT_FAILED
    assert [r["name"] for r in doc["logs"]] == [r["name"] for r in parquet_rows]
    for pr, jr in zip(parquet_rows, doc["logs"], strict=True):
        assert pr.keys() == jr.keys()
        for key, value in pr.items():
            if isinstance(value, float) and value != value:  # NaN is null in JSON
                assert jr[key] is None
            else:
                assert jr[key] == value, key
    failed_row = by_name(parquet_rows)["corrupt"]
    assert failed_row["readings"] is None
    assert failed_row["free_iou"] is None


def copy_outroot(plan: batch.BatchPlan, dst: Path) -> Path:
    shutil.copytree(plan.tasks[0].outroot, dst)
    return dst


def test_resume_skips_complete_folders_and_reruns_a_changed_log(
    first: tuple[batch.BatchPlan, BatchReport], logs: Path, tmp_path: Path
) -> None:
    plan, report = first
    out = copy_outroot(plan, tmp_path / "out")
    street = logs / "street.mcap"
    st = street.stat()
    os.utime(street, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))  # the log "changed"
    try:
        again = batch.plan_batch([str(logs)], out, light_config(), metrics=["truth", "grid"])
        report2, _ = batch.run_batch(again, workers=1)
    finally:
        os.utime(street, ns=(st.st_atime_ns, st.st_mtime_ns))
    rows = by_name(report2.rows)
    assert {n: r["status"] for n, r in rows.items()} == {
        "corrupt": "failed",
        "notruth": "skipped",
        "street": "ok",
        "car_park": "skipped",
        "indoor": "skipped",
    }
    before = by_name(report.rows)
    for name in rows:  # resumed rows carry the numbers of the run that made the folder
        assert without_timings(rows[name], status=False) == without_timings(before[name], status=False), name
    # Only the metrics asked for are reported, from the stamp; one the stamp lacks is computed
    # on the finished folder (here: as if the first batch had not asked for grid).
    stamp_path = out / STAMP_DIR / "indoor.json"
    stamp = json.loads(stamp_path.read_text())
    stamp["metrics_done"] = ["truth"]
    stamp["metric_values"] = {k: v for k, v in stamp["metric_values"].items() if k not in BATCH_METRICS["grid"].keys}
    stamp_path.write_text(json.dumps(stamp))
    only_grid = batch.plan_batch([str(logs / "sub")], out, light_config(), metrics=["grid"])
    report3, _ = batch.run_batch(only_grid, workers=1)
    assert [r["status"] for r in report3.rows] == ["skipped", "skipped"]
    assert all("free_iou" not in r for r in report3.rows)
    indoor = by_name(report3.rows)["indoor"]
    for key in BATCH_METRICS["grid"].keys:
        assert indoor[key] == pytest.approx(before["indoor"][key], nan_ok=True), key
    assert "free_iou_vs_grid" in json.loads(stamp_path.read_text())["metric_values"]


def test_run_parallel_does_not_change_the_config_hash() -> None:
    """How a run uses the cores is not what it writes: the hash is the same; the run section's other keys count."""
    hashes = {config_hash(parse_config({**LIGHT, "run": {"parallel": p}})) for p in (True, False, "auto")}
    assert hashes == {config_hash(light_config())}
    assert config_hash(parse_config({**LIGHT, "run": {"extract_every_s": 5.0}})) not in hashes


def test_another_config_is_not_resumed(first: tuple[batch.BatchPlan, BatchReport], logs: Path, tmp_path: Path) -> None:
    plan, _ = first
    out = copy_outroot(plan, tmp_path / "out")
    other = parse_config({**LIGHT, "extraction": {"method": "paper"}})
    assert config_hash(other) != plan.config_hash
    task = next(t for t in batch.plan_batch([str(logs / "sub" / "car_park.bag")], out, other).tasks)
    result = run_log_task(task)
    assert result.status == "ok"
    stamp = json.loads((out / STAMP_DIR / "car_park.json").read_text())
    assert stamp["config_hash"] == config_hash(other)
    assert json.loads((out / "car_park" / stages.SUMMARY_FILE).read_text())["extraction_method"] == "paper"


def _interrupt_after(n: int, seen: list[LogResult]) -> Callable[[LogResult], None]:
    def on_result(result: LogResult) -> None:
        seen.append(result)
        if len(seen) >= n:
            raise KeyboardInterrupt

    return on_result


def test_ctrl_c_inside_a_log_leaves_nothing_of_it(logs: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    real_run = stages.run

    def interrupted_run(log: Path, out: Path, config: PipelineConfig, *args: Any, **kwargs: Any) -> dict[str, Any]:
        def progress(_: int) -> None:
            assert out.is_dir()  # run is writing into the staging folder
            raise KeyboardInterrupt

        return real_run(log, out, config, progress)

    monkeypatch.setattr(stages, "run", interrupted_run)
    plan = batch.plan_batch([str(logs / "street.mcap")], tmp_path / "out", light_config())
    with pytest.raises(KeyboardInterrupt):
        batch.run_batch(plan, workers=1)
    # nothing of the interrupted log stays (an output root the batch made may go with it)
    assert not (tmp_path / "out").exists() or list((tmp_path / "out").iterdir()) == []


def _assert_clean(outroot: Path, names: list[str]) -> None:
    """Every log folder present is complete and stamped; no staging folder; no report."""
    for p in outroot.iterdir():
        assert not p.name.endswith(".part"), p
        assert p.name not in ("batch.parquet", "batch.json")
    for name in names:
        folder = outroot / name
        if folder.exists():
            assert (folder / stages.SUMMARY_FILE).is_file()


def test_interrupted_pool_batch_resumes_to_the_same_rows(
    first: tuple[batch.BatchPlan, BatchReport], logs: Path, tmp_path: Path
) -> None:
    _, report = first
    out = tmp_path / "out"
    inputs = [str(logs / "sub"), str(logs / "street.mcap")]
    plan = batch.plan_batch(inputs, out, light_config(), metrics=["truth", "grid"])
    names = [t.name for t in plan.tasks]
    from_pool: list[LogResult] = []
    with pytest.raises(KeyboardInterrupt):  # Ctrl-C after the first log; the other worker is mid-log
        batch.execute(plan.tasks, workers=2, on_result=_interrupt_after(1, from_pool))
    _assert_clean(out, names)
    finished = [n for n in names if (out / n).exists()]
    first_done = str(from_pool[0].row["name"])
    # the log reported first is complete; the other worker's log may have finished too before the
    # interrupt reached it (a loaded machine), but then it is complete and stamped as well
    assert first_done in finished
    again, _ = batch.run_batch(batch.plan_batch(inputs, out, light_config(), metrics=["truth", "grid"]), workers=1)
    rows = by_name(again.rows)
    assert [rows[n]["status"] for n in names] == ["skipped" if n in finished else "ok" for n in names]
    before = by_name(report.rows)
    for name in names:  # the pool and the resumed rows are the rows of the first, in-process batch
        assert without_timings(rows[name], status=False) == without_timings(before[name], status=False), name
    assert {**without_timings(from_pool[0].row), "fail_if": None} == without_timings(before[first_done])


def crash_on_street(task: LogTask) -> LogResult:
    """A worker function that dies on one log, as a worker killed for its memory would."""
    if task.name == "street":
        os._exit(3)
    return run_log_task(task)


def test_a_worker_that_dies_fails_only_its_log(logs: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    plan = batch.plan_batch([str(logs / "street.mcap"), str(logs / "sub" / "car_park.bag")], out, light_config())
    assert [t.name for t in plan.tasks] == ["street", "car_park"]
    started: list[str] = []
    results: list[LogResult] = []
    batch.run_pool(plan.tasks, 1, lambda t: started.append(t.name), results.append, crash_on_street, max_attempts=2)
    assert started == ["street", "car_park"]  # street tried twice (the error counts it), then the batch goes on
    rows = by_name([r.row for r in results])
    assert rows["street"]["status"] == "failed"
    assert "worker process died while running this log, 2 times" in rows["street"]["error"]
    assert rows["car_park"]["status"] == "ok"
    assert sorted(p.name for p in out.iterdir()) == [STAMP_DIR, "car_park"]


def test_thresholds_fail_with_exit_3_and_name_the_logs(
    first: tuple[batch.BatchPlan, BatchReport], logs: Path, tmp_path: Path
) -> None:
    plan, _ = first
    out = copy_outroot(plan, tmp_path / "out")
    good = [str(logs / "street.mcap"), str(logs / "notruth.mcap"), str(logs / "sub")]

    def report_for(fail_if: list[str], inputs: list[str]) -> BatchReport:
        p = batch.plan_batch(inputs, out, light_config(), metrics=["truth", "grid"], fail_if=fail_if)
        return batch.run_batch(p, workers=1)[0]

    missed = report_for(["free_iou < 2", "chamfer_m>1e6"], good)  # every free_iou is <= 1 < 2
    assert missed.exit_code == EXIT_THRESHOLD
    assert sorted(v.name for v in missed.violations) == ["car_park", "indoor", "street"]
    assert all(v.line.startswith("free_iou = ") for v in missed.violations)
    assert missed.not_evaluated == 2  # notruth: both conditions are on truth metrics
    assert by_name(missed.rows)["notruth"]["fail_if"] is None
    assert by_name(missed.rows)["street"]["fail_if"].startswith("free_iou = ")
    assert report_for(["free_iou > 2", "free_iou_vs_grid<0"], good).exit_code == EXIT_OK
    assert report_for(["free_iou < 2"], [str(logs)]).exit_code == EXIT_FAILED  # a failed log takes precedence
    doc = json.loads((out / "batch.json").read_text())
    assert {v["name"] for v in doc["violations"]} == {"car_park", "indoor", "street"}


def test_a_dask_local_cluster_gives_the_rows_of_the_local_run(
    first: tuple[batch.BatchPlan, BatchReport], logs: Path, tmp_path: Path
) -> None:
    import dask
    import distributed

    local_cluster: Any = distributed.LocalCluster  # untyped

    _, report = first
    out = tmp_path / "out"
    # The ROS 1 and ROS 2 logs and the corrupt one: both outcomes, on two workers.
    inputs = [str(logs / "sub"), str(logs / "corrupt.mcap")]
    plan = batch.plan_batch(inputs, out, light_config(), metrics=["truth", "grid"], resume=False)
    # Two worker processes on a loaded 2-core machine: generous timeouts, no dashboard port.
    timeouts = {"distributed.comm.timeouts.connect": "120s", "distributed.comm.timeouts.tcp": "300s"}
    with (
        dask.config.set(timeouts),
        local_cluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
        ) as cluster,
    ):
        on_dask, results = batch.run_batch(plan, workers=2, scheduler=cluster.scheduler_address)
    assert len(results) == 3
    local = by_name(report.rows)
    rows = by_name(on_dask.rows)
    assert list(rows) == ["corrupt", "car_park", "indoor"]
    for name in rows:
        assert without_timings(rows[name]) == without_timings(local[name]), name
    for name in ("car_park", "indoor"):  # the workers wrote the folders
        assert sorted(p.name for p in (out / name).iterdir()) == sorted(
            p.name for p in (first[0].tasks[0].outroot / name).iterdir()
        )
    assert on_dask.totals()["executor"] == cluster.scheduler_address
    parquet = pq.read_table(out / "batch.parquet").to_pylist()
    local_parquet = by_name(pq.read_table(first[0].tasks[0].outroot / "batch.parquet").to_pylist())
    assert [without_timings(r) for r in parquet] == [without_timings(local_parquet[n]) for n in rows]


def test_without_dask_the_scheduler_option_says_how_to_install_it(
    logs: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import importlib

    real_import = importlib.import_module

    def no_distributed(name: str, package: str | None = None) -> Any:
        if name == "distributed":
            raise ImportError(name)
        return real_import(name, package)

    monkeypatch.setattr(importlib, "import_module", no_distributed)
    plan = batch.plan_batch([str(logs)], tmp_path / "out", light_config())
    with pytest.raises(batch.DaskUnavailableError, match=r"pip install 'fencesctl\[dask\]'"):
        batch.execute(plan.tasks, workers=2, scheduler="tcp://127.0.0.1:8786")
    assert not (tmp_path / "out").exists()


def test_the_metric_table_has_hits_exactly_when_metrics_hits_exists(
    first: tuple[batch.BatchPlan, BatchReport], logs: Path
) -> None:
    hits_report = getattr(metrics_stage, "hits_report", None)
    assert ("hits" in BATCH_METRICS) == (hits_report is not None)
    assert {"truth", "grid"} <= set(BATCH_METRICS)
    if hits_report is not None:  # once `metrics hits` is merged: the batch entry gives its numbers
        folder = first[0].tasks[0].outroot / "notruth"
        got = BATCH_METRICS["hits"].fn(folder, logs / "notruth.mcap", light_config())
        want = hits_report(folder, logs / "notruth.mcap", light_config())
        assert got == {k: pytest.approx(float(want[k]), nan_ok=True) for k in got}
        assert set(got) == set(BATCH_METRICS["hits"].keys)
