"""``fencesctl run``: convert -> fuse -> extract in one pass."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import typer

from fencesctl.cli.app import app
from fencesctl.cli.common import FORCE_HELP, handle_errors, print_json, stdout
from fencesctl.cli.findings import STRICT_HELP, exit_if_strict
from fencesctl.cli.stages import load_pipeline, print_outputs, print_sensor_summary, progress_bar


@app.command()
def run(
    log: Path = typer.Argument(..., help="MCAP file, ROS 1 .bag file or ROS 2 bag folder."),
    out: Path = typer.Option(..., "-o", "--out", help="Output folder."),
    pipeline: Path | None = typer.Option(
        None, "--pipeline", "-p", help="Pipeline YAML, or a shipped name (fencesctl pipeline list)."
    ),
    method: str | None = typer.Option(
        None, "--method", help="Extraction method paper | refined (overrides the pipeline)."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print summary.json to stdout as well."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
    strict: bool = typer.Option(False, "--strict", help=STRICT_HELP),
    recover: bool = typer.Option(False, "--recover", help="Read a truncated MCAP file up to the cut."),
    force: bool = typer.Option(False, "--force", help=FORCE_HELP),
) -> None:
    """Run the whole chain on LOG in one streaming pass: sensors -> Fences -> grid -> Fences.

    Writes into OUT: fences.mcap (sensor and fused Fences, the grid channel; Foxglove views in
    fences.foxglove.mcap), vertices.parquet and contours.parquet (the fused sets; the sensor
    sets too with outputs.sensor_tables), grid.npz / grid.mcap / grid.png, fences.png (grid
    with fused Fences, like the paper's Fig. 9) and summary.json (counts, time per stage,
    bytes of Fences vs grid).
    Zero configuration on a standard ROS log. A log none of whose readings gives Fences exits
    with 4 and writes nothing. Earlier outputs in OUT are replaced only with --force; an input
    never is.
    """
    with handle_errors("run"):
        from fencesctl.core.config import from_mapping, to_mapping
        from fencesctl.extraction.params import ExtractionParams
        from fencesctl.io.paths import check_output_folder
        from fencesctl.pipeline import stages

        config = load_pipeline(pipeline)
        if method is not None:
            data = {**to_mapping(config.extraction), "method": method}
            config = replace(config, extraction=from_mapping(ExtractionParams, data, "extraction"))
        inputs = [log] if pipeline is None else [log, pipeline]
        check_output_folder(out, stages.output_names("run", config), inputs, force=force)
        with progress_bar("run", None, quiet=quiet or json_out) as bar:
            summary = stages.run(log, out, config, bar.advance, bar.set_total, recover=recover, replace=force)
        if json_out:
            print_json(summary)
            exit_if_strict("run", summary["warnings"], strict=strict)
            return
        print_sensor_summary(summary)
        f = summary["fused"]
        g = summary["grid"]
        stdout.print(
            f"grid: {g['shape'][0]} x {g['shape'][1]} cells at {g['resolution_m']} m, {g['tiles']} tiles; "
            f"fused ({summary['extraction_method']}): {f['free_polygons']} free polygons, "
            f"{f['obstacle_polylines']} obstacle polylines, {f['vertices']} vertices; "
            f"grid/Fences bytes {summary['bytes']['ratio_grid_to_fences']}x"
        )
        print_outputs(out)
        exit_if_strict("run", summary["warnings"], strict=strict)
