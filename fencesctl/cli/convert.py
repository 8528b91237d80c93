"""``fencesctl convert``: readings -> sensor Fences."""

from __future__ import annotations

from pathlib import Path

import typer

from fencesctl.cli.app import app
from fencesctl.cli.common import FORCE_HELP, handle_errors, print_json
from fencesctl.cli.findings import STRICT_HELP, exit_if_strict
from fencesctl.cli.stages import load_pipeline, print_outputs, print_sensor_summary, progress_bar


@app.command()
def convert(
    log: Path = typer.Argument(..., help="MCAP file, ROS 1 .bag file or ROS 2 bag folder."),
    out: Path = typer.Option(
        ..., "-o", "--out", help="Output folder for fences.mcap, vertices.parquet, contours.parquet."
    ),
    pipeline: Path | None = typer.Option(
        None, "--pipeline", "-p", help="Pipeline YAML, or a shipped name (fencesctl pipeline list)."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
    strict: bool = typer.Option(False, "--strict", help=STRICT_HELP),
    recover: bool = typer.Option(False, "--recover", help="Read a truncated MCAP file up to the cut."),
    force: bool = typer.Option(False, "--force", help=FORCE_HELP),
) -> None:
    """Convert every LiDAR and ultrasonic reading of LOG into sensor Fences (paper Fig. 3).

    With no pipeline file every LaserScan topic gets the lidar model and every ultrasonic
    Range / MultiEchoRange topic the ultrasonic model, with the defaults that
    'fencesctl pipeline show' prints. Sets are in the log's fixed frame (from TF or
    odometry); a log without poses keeps them in their sensor frames, and the summary says so.

    A log none of whose readings gives Fences exits with 4 and writes nothing. Earlier outputs
    in OUT are replaced only with --force; an input never is.
    """
    with handle_errors("convert"):
        from fencesctl.io.paths import check_output_folder
        from fencesctl.pipeline import stages

        config = load_pipeline(pipeline)
        inputs = [log] if pipeline is None else [log, pipeline]
        check_output_folder(out, stages.output_names("convert", config), inputs, force=force)
        with progress_bar("convert", None, quiet=quiet or json_out) as bar:
            summary = stages.convert(log, out, config, bar.advance, bar.set_total, recover=recover, replace=force)
        if json_out:
            print_json(summary)
        else:
            print_sensor_summary(summary)
            print_outputs(out)
        exit_if_strict("convert", summary["warnings"], strict=strict)
