"""``fencesctl metrics truth|grid``: how good are the fused Fences?"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import typer
from rich.table import Table

from fencesctl.cli.app import app
from fencesctl.cli.common import EXIT_THRESHOLD, FORCE_HELP, handle_errors, print_json, stderr, stdout
from fencesctl.cli.stages import load_pipeline
from fencesctl.core.errors import PipelineConfigError

metrics_app = typer.Typer(
    no_args_is_help=True, help="Score fused Fences against ground truth, their grid, or the log's own returns."
)
app.add_typer(metrics_app, name="metrics")

FAIL_IF_HELP = "Condition that fails the run (exit 3), e.g. 'false_free_ratio>0.001'; repeatable."


def _report(
    data: dict[str, Any],
    *,
    json_out: bool,
    parquet: Path | None,
    fail_if: list[str],
    title: str,
    known_keys: frozenset[str] | None = None,
) -> None:
    numbers = {k: v for k, v in data.items() if isinstance(v, int | float) and not isinstance(v, bool)}
    from fencesctl.io.metrics_table import write_metrics_row
    from fencesctl.metrics import METRIC_KEYS, failed, parse_fail_ifs

    thresholds = parse_fail_ifs(fail_if, known_keys=(known_keys or METRIC_KEYS) | numbers.keys())
    violated = failed(numbers, thresholds)
    data = {**data, "passed": not violated, "violations": violated}
    if parquet is not None:
        write_metrics_row(parquet, {k: v for k, v in data.items() if k != "violations"})
    if json_out:
        print_json(data)
    else:
        table = Table(title=title, title_justify="left")
        table.add_column("metric")
        table.add_column("value", justify="right")
        for key, value in numbers.items():
            shown = f"{value:.4g}" if isinstance(value, float) and math.isfinite(value) else str(value)
            table.add_row(key, shown)
        stdout.print(table)
    for line in violated:
        stderr.print(f"[red]threshold failed:[/] {line}")
    if violated:
        raise typer.Exit(EXIT_THRESHOLD)


@metrics_app.command("truth")
def truth(
    outdir: Path = typer.Argument(..., help="Output folder of 'run' or 'extract' (holds the fused Fences)."),
    truth_log: Path = typer.Option(
        ..., "--truth", help="Log with a ground-truth channel (made by 'fencesctl simulate')."
    ),
    tolerance_m: float = typer.Option(
        0.2, "--tolerance-m", help="Distance within which a true boundary counts as found."
    ),
    json_out: bool = typer.Option(
        False, "--json", help="Print JSON (keys free_iou, false_free_ratio, chamfer_m, ...)."
    ),
    parquet: Path | None = typer.Option(None, "--parquet", help="Also write the metrics as a one-row Parquet file."),
    fail_if: list[str] = typer.Option([], "--fail-if", help=FAIL_IF_HELP),
    force: bool = typer.Option(False, "--force", help=FORCE_HELP),
) -> None:
    """Fused Fences vs ground truth (logs made by 'fencesctl simulate').

    Free-space IoU and precision, false free space (the safety metric), chamfer and Hausdorff
    distance of obstacles, completeness, sigma calibration, and bytes of Fences vs grid.
    """
    with handle_errors("metrics truth"):
        from fencesctl.io.paths import check_output_path
        from fencesctl.pipeline import metrics_stage, stages

        if parquet is not None:
            inputs = [*stages.fences_input_files(outdir), outdir / stages.GRID_FILE, truth_log]
            check_output_path(parquet, inputs, force=force, what="--parquet file")
        data = metrics_stage.truth_report(outdir, truth_log, tolerance_m=tolerance_m)
        _report(data, json_out=json_out, parquet=parquet, fail_if=fail_if, title=f"{outdir} vs {truth_log}")


@metrics_app.command("grid")
def grid(
    outdir: Path = typer.Argument(..., help="Output folder of 'run' (fused Fences and grid.npz)."),
    grid_path: Path | None = typer.Option(None, "--grid", help="Grid file or folder if not in OUTDIR."),
    pipeline: Path | None = typer.Option(None, "--pipeline", "-p", help="Pipeline YAML whose thresholds to use."),
    json_out: bool = typer.Option(False, "--json", help="Print JSON."),
    parquet: Path | None = typer.Option(None, "--parquet", help="Also write the metrics as a one-row Parquet file."),
    fail_if: list[str] = typer.Option([], "--fail-if", help=FAIL_IF_HELP),
    force: bool = typer.Option(False, "--force", help=FORCE_HELP),
) -> None:
    """Fused Fences vs the grid they came from: the Fences rasterised again against the thresholded grid."""
    with handle_errors("metrics grid"):
        from fencesctl.io.paths import check_output_path
        from fencesctl.pipeline import metrics_stage, stages

        config = load_pipeline(pipeline)
        if parquet is not None:
            grid_file = stages.grid_input_file(grid_path or outdir)
            inputs = [*stages.fences_input_files(outdir), grid_file, *([] if pipeline is None else [pipeline])]
            check_output_path(parquet, inputs, force=force, what="--parquet file")
        data = metrics_stage.grid_report(outdir, config, grid_path)
        _report(data, json_out=json_out, parquet=parquet, fail_if=fail_if, title=f"{outdir} vs its grid")


@metrics_app.command("hits")
def hits(
    outdir: Path = typer.Argument(..., help="Output folder of 'run' or 'extract' (holds the fused Fences)."),
    log: Path = typer.Option(
        ..., "--log", help="The log the map was built from (any real log; no ground truth needed)."
    ),
    pipeline: Path | None = typer.Option(
        None, "--pipeline", "-p", help="Pipeline YAML of the run (same topics, poses and mounts); default: built-in."
    ),
    tol_m: float = typer.Option(
        0.25, "--tol-m", help="Tolerance in metres for 'inside free space' and 'near an obstacle'."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print JSON (keys hits_in_free, hit_coverage, ...)."),
    parquet: Path | None = typer.Option(None, "--parquet", help="Also write the metrics as a one-row Parquet file."),
    fail_if: list[str] = typer.Option(
        [], "--fail-if", help="Condition that fails the run (exit 3), e.g. 'hits_in_free>0.005'."
    ),
) -> None:
    """Fused Fences vs the log's own LiDAR returns: a check for any real log.

    hits_in_free is the share of valid returns (placed with the run's poses and mounts) lying
    inside fused free space by more than --tol-m: the map contradicts its evidence there.
    hit_coverage is the share within --tol-m of a fused obstacle polyline. Both are also
    given per LiDAR source; ultrasonic echoes (placed on the sensor axis) are reported beside them.
    """
    with handle_errors("metrics hits"):
        from fencesctl.pipeline import metrics_stage

        if not (math.isfinite(tol_m) and tol_m > 0):
            msg = f"--tol-m: got {tol_m!r}, expected a finite number of metres > 0"
            raise PipelineConfigError(msg)
        config = load_pipeline(pipeline)
        data = metrics_stage.hits_report(outdir, log, config, tol_m=tol_m)
        _report(data, json_out=json_out, parquet=parquet, fail_if=fail_if, title=f"{outdir} vs the returns of {log}")


@metrics_app.command("functions")
def functions(
    outdir: Path = typer.Argument(..., help="Output folder holding parking_spaces.parquet and/or corridor.parquet."),
    truth_log: Path = typer.Option(
        ..., "--truth", help="Simulated log with parking gaps and corridor in its ground truth."
    ),
    json_out: bool = typer.Option(
        False, "--json", help="Print JSON (parking_precision, parking_recall, corridor_boundary_error_median_m, ...)."
    ),
    parquet: Path | None = typer.Option(None, "--parquet", help="Also write the metrics as a one-row Parquet file."),
    fail_if: list[str] = typer.Option([], "--fail-if", help=FAIL_IF_HELP),
) -> None:
    """Functions vs ground truth: parking precision / recall (IoU >= 0.5 inside a true gap), corridor boundary error."""
    from fencesctl.metrics import parse_fail_ifs
    from fencesctl.metrics.functions import FUNCTION_METRIC_KEYS
    from fencesctl.pipeline.functions_stage import functions_report

    with handle_errors("metrics functions"):
        parse_fail_ifs(fail_if, known_keys=FUNCTION_METRIC_KEYS)  # a bad --fail-if fails before the work
        data = functions_report(outdir, truth_log)
        title = f"functions of {outdir} vs {truth_log}"
        _report(data, json_out=json_out, parquet=parquet, fail_if=fail_if, title=title, known_keys=FUNCTION_METRIC_KEYS)
