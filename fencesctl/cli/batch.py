"""``fencesctl batch``: run the pipeline over many logs, with one report and one exit code for CI."""

from __future__ import annotations

import signal
import sys
import time
from pathlib import Path

import typer
from rich.table import Table

from fencesctl.cli.app import app
from fencesctl.cli.common import State, handle_errors, print_json, progress, stderr, stdout
from fencesctl.cli.stages import load_pipeline
from fencesctl.pipeline import batch
from fencesctl.pipeline.batch_metrics import BATCH_METRICS
from fencesctl.pipeline.batch_report import JSON_FILE, PARQUET_FILE, BatchReport
from fencesctl.pipeline.batch_task import STATUS_FAILED, STATUS_OK, STATUS_SKIPPED, LogResult, LogTask

_METRICS_HELP = "Metric per log (repeatable): " + "; ".join(f"{m.name}: {m.help}" for m in BATCH_METRICS.values()) + "."


class _Progress:
    """One bar over logs (ok / failed / skipped / running, ETA); plain lines when stderr is no terminal."""

    def __init__(self, total: int, *, quiet: bool) -> None:
        self.total = total
        self.quiet = quiet
        self.counts = {STATUS_OK: 0, STATUS_FAILED: 0, STATUS_SKIPPED: 0}
        self.running = 0
        self.finished = 0
        self.bar = progress(enabled=None if not quiet else False)
        self.task = self.bar.add_task(self._text(), total=total)
        self.lines = not quiet and not stderr.is_terminal

    def _text(self) -> str:
        c = self.counts
        return f"batch: ok {c[STATUS_OK]} · failed {c[STATUS_FAILED]} · skipped {c[STATUS_SKIPPED]} · running {self.running}"

    def start(self, _: LogTask) -> None:
        self.running += 1
        self.bar.update(self.task, description=self._text())

    def result(self, result: LogResult) -> None:
        self.running = max(0, self.running - 1)
        self.finished += 1
        self.counts[result.status] = self.counts.get(result.status, 0) + 1
        self.bar.update(self.task, advance=1, description=self._text())
        row = result.row
        if result.status == STATUS_FAILED:
            self.bar.console.print(f"[red]failed[/] {row['name']}: {row['error']}", highlight=False)
            if State.debug and result.traceback:
                self.bar.console.print(result.traceback, highlight=False, markup=False)
        elif self.lines:
            secs = row.get("seconds_task")
            stderr.print(
                f"[{self.finished}/{self.total}] {result.status} {row['name']} ({secs:.1f} s)", highlight=False
            )


def _terminate(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def _print_report(report: BatchReport, outroot: Path, seconds: float) -> None:
    table = Table(title=f"batch: {len(report.rows)} logs -> {outroot}", title_justify="left")
    keys = [
        k for k in ("free_iou", "false_free_ratio", "chamfer_m", "free_iou_vs_grid") if any(k in r for r in report.rows)
    ]
    for col in ("log", "status", "readings", "vertices", *keys, "s", "note"):
        table.add_column(col, justify="right" if col not in ("log", "status", "note") else "left")
    for r in report.rows:
        note = r.get("error") or r.get("fail_if") or r.get("metrics_note") or ""
        values = [f"{r[k]:.4g}" if isinstance(r.get(k), float) else "-" for k in keys]
        secs = r.get("seconds_task")
        table.add_row(
            str(r["name"]),
            str(r["status"]),
            str(r.get("readings", "-")),
            str(r.get("vertices", "-")),
            *values,
            f"{secs:.1f}" if isinstance(secs, float) else "-",
            str(note),
        )
    stdout.print(table)
    t = report.totals()
    stdout.print(
        f"ok {t['ok']}, failed {t['failed']}, skipped (resumed) {t['skipped']}; "
        f"{t['ignored_files']} non-log files ignored; {t['threshold_violations']} threshold violations "
        f"in {t['logs_missing_thresholds']} logs; {seconds:.1f} s",
        highlight=False,
    )
    for name, n in t["metrics_unavailable"].items():
        stdout.print(f"metric {name} unavailable for {n} log(s)", highlight=False)
    for reason, n in t["metrics_unavailable_reasons"].items():
        stdout.print(f"  {n} x {reason}", highlight=False)
    stdout.print(f"report: {outroot / PARQUET_FILE}, {outroot / JSON_FILE}", highlight=False)


@app.command("batch")
def batch_cmd(
    logs: list[str] = typer.Argument(
        ..., help="Log files, folders (searched recursively for *.mcap, *.bag, ROS 2 bag folders) and globs."
    ),
    outroot: Path = typer.Option(
        ..., "-o", "--out", help="Output root: one folder per log, batch.parquet, batch.json."
    ),
    pipeline: Path | None = typer.Option(None, "--pipeline", "-p", help="Pipeline YAML (or a name in pipelines/)."),
    workers: int | None = typer.Option(
        None, "--workers", "-j", help="Worker processes (default: the CPUs available); 1 runs in this process."
    ),
    scheduler: str | None = typer.Option(
        None,
        "--scheduler",
        help="Run on dask.distributed: tcp://HOST:8786, or 'dask-local' for a LocalCluster of --workers processes.",
    ),
    metrics: list[str] = typer.Option([], "--metrics", "-m", help=_METRICS_HELP),
    fail_if: list[str] = typer.Option(
        [],
        "--fail-if",
        help=(
            "Exit 3 if any log meets this condition, e.g. 'false_free_ratio>0.001' (a requested metric's key) "
            "or 'readings_skipped>0' (a count column); repeatable."
        ),
    ),
    resume: bool = typer.Option(
        True, "--resume/--no-resume", help="Skip logs whose folder is complete for the same log bytes and config."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print batch.json to stdout."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress on stderr (failures are still printed)."),
) -> None:
    """Run the whole pipeline on every log and write one report: for CI and for fleets of drives.

    Each log gets OUTROOT/<name>/ with exactly what 'fencesctl run' writes, renamed into place
    when complete. OUTROOT/batch.parquet has one row per log (status, error, counts, seconds per
    stage, every requested metric); OUTROOT/batch.json the same plus totals and the config hash.
    A bad log fails alone. Exit code: 0 all good, 1 any log failed, 3 a --fail-if threshold was
    missed (failures take precedence). A rerun skips finished logs (--no-resume redoes them);
    after Ctrl-C the finished logs stay and the running ones leave nothing.

    CI: fencesctl batch drives/ -o out -p street -m truth --fail-if 'false_free_ratio>0.001'
    """
    with handle_errors("batch"):
        config = load_pipeline(pipeline)
        plan = batch.plan_batch(logs, outroot, config, metrics=metrics, fail_if=fail_if, resume=resume)
        n = workers if workers is not None else batch.default_workers()
        start = time.perf_counter()
        bar = _Progress(len(plan.tasks), quiet=quiet or json_out)
        # CI runners cancel a job with SIGTERM: stop as cleanly as on Ctrl-C.
        previous = signal.signal(signal.SIGTERM, _terminate)
        try:
            with bar.bar:
                report, _ = batch.run_batch(
                    plan, workers=n, scheduler=scheduler, on_start=bar.start, on_result=bar.result
                )
        except KeyboardInterrupt:
            sys.stderr.write(
                f"fencesctl batch: interrupted; {bar.finished} finished log folder(s) kept, the running ones "
                "removed; no report written. Run the same command again to continue.\n"
            )
            raise typer.Exit(130) from None
        finally:
            signal.signal(signal.SIGTERM, previous)
        if json_out:
            print_json(report.to_dict())
        else:
            _print_report(report, plan.tasks[0].outroot, time.perf_counter() - start)
        for v in report.violations:
            stderr.print(f"[red]threshold failed:[/] {v.name}: {v.line}", highlight=False)
    if report.exit_code:
        raise typer.Exit(report.exit_code)
