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
from fencesctl.io.metrics_table import write_metrics_row
from fencesctl.io.paths import check_output_path
from fencesctl.metrics import failed, parse_fail_ifs
from fencesctl.pipeline import metrics_stage, stages

metrics_app = typer.Typer(no_args_is_help=True, help="Score fused Fences against ground truth or against their grid.")
app.add_typer(metrics_app, name="metrics")

FAIL_IF_HELP = "Condition that fails the run (exit 3), e.g. 'false_free_ratio>0.001'; repeatable."


def _report(data: dict[str, Any], *, json_out: bool, parquet: Path | None, fail_if: list[str], title: str) -> None:
    thresholds = parse_fail_ifs(fail_if)
    numbers = {k: v for k, v in data.items() if isinstance(v, int | float) and not isinstance(v, bool)}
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
        config = load_pipeline(pipeline)
        if parquet is not None:
            grid_file = stages.grid_input_file(grid_path or outdir)
            inputs = [*stages.fences_input_files(outdir), grid_file, *([] if pipeline is None else [pipeline])]
            check_output_path(parquet, inputs, force=force, what="--parquet file")
        data = metrics_stage.grid_report(outdir, config, grid_path)
        _report(data, json_out=json_out, parquet=parquet, fail_if=fail_if, title=f"{outdir} vs its grid")
