"""``fencesctl render``: look at single readings and their sensor Fences."""

from __future__ import annotations

from pathlib import Path

import typer

from fencesctl.cli.app import app
from fencesctl.cli.common import FORCE_HELP, handle_errors, print_json, stdout
from fencesctl.cli.stages import load_pipeline
from fencesctl.core.errors import PipelineConfigError


@app.command()
def render(
    log: Path = typer.Argument(..., help="MCAP file, ROS 1 .bag file or ROS 2 bag folder."),
    out: Path = typer.Option(..., "-o", "--out", help="Folder for the PNG pictures."),
    topic: list[str] = typer.Option([], "--topic", "-t", help="Reading topic to draw (repeatable; default: all)."),
    index: list[int] = typer.Option([], "--index", "-i", help="Message index within its topic (repeatable)."),
    every: int = typer.Option(0, "--every", help="Draw every N-th reading instead of the first ones."),
    limit: int = typer.Option(3, "--limit", help="At most this many readings per topic (without --index)."),
    resolution_m: float | None = typer.Option(
        None, "--resolution-m", help="Picture cell size, metres (default: automatic)."
    ),
    extent_m: float | None = typer.Option(
        None, "--extent-m", help="Show only this far around the sensor, metres (default: the whole field of view)."
    ),
    pipeline: Path | None = typer.Option(
        None, "--pipeline", "-p", help="Pipeline YAML with the sensor model parameters."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print the written files as JSON."),
    force: bool = typer.Option(False, "--force", help=FORCE_HELP),
) -> None:
    """Draw readings the way the paper's figures 6-8 do, to check the sensor models by eye.

    For each chosen reading two pictures in the sensor frame: the existential-uncertainty
    field (free certainty blue, obstacle certainty red) and the same with its Fences
    (cyan free polygons, red obstacle polylines as wide as 2 sigma, yellow vertices).
    """
    with handle_errors("render"):
        from fencesctl.io.paths import check_output_folder
        from fencesctl.pipeline.render_stage import render_readings

        if limit < 1 or (extent_m is not None and not extent_m > 0):
            msg = f"--limit must be >= 1 and --extent-m > 0, got {limit} and {extent_m}"
            raise PipelineConfigError(msg)
        config = load_pipeline(pipeline)
        check_output_folder(out, [], [log] if pipeline is None else [log, pipeline], force=force)
        written = render_readings(
            log,
            out,
            config,
            topics=topic,
            indices=index,
            every=every,
            limit=limit,
            resolution_m=resolution_m,
            extent_m=extent_m,
            replace=force,
        )
        if json_out:
            print_json(written)
            return
        for item in written:
            stdout.print(f"{item['topic']} #{item['index']}: " + ", ".join(Path(f).name for f in item["files"]))
        if not written:
            stdout.print("no reading matched")
