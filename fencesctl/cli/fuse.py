"""``fencesctl fuse``: sensor Fences -> occupancy grid."""

from __future__ import annotations

from pathlib import Path

import typer

from fencesctl.cli.app import app
from fencesctl.cli.common import FORCE_HELP, handle_errors, print_json, stdout
from fencesctl.cli.stages import load_pipeline, print_outputs, progress_bar


@app.command()
def fuse(
    fences: Path = typer.Argument(
        ..., help="convert's output folder, a fences.mcap file, or a folder with the Parquet tables."
    ),
    out: Path = typer.Option(..., "-o", "--out", help="Output folder for grid.npz, grid.mcap, grid.png."),
    pipeline: Path | None = typer.Option(None, "--pipeline", "-p", help="Pipeline YAML (grid and fusion sections)."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
    force: bool = typer.Option(False, "--force", help=FORCE_HELP),
) -> None:
    """Fuse sensor Fences into a tiled Bayesian occupancy grid (log-odds, paper section V).

    Reads Fences only, never raw sensor messages. Writes grid.npz (lossless log-odds with
    its GridSpec, read by 'fencesctl extract'), grid.mcap (nav_msgs/OccupancyGrid) and grid.png.
    """
    with handle_errors("fuse"):
        from fencesctl.io.paths import check_output_folder
        from fencesctl.pipeline import stages

        config = load_pipeline(pipeline)
        inputs = stages.fences_input_files(fences) + ([] if pipeline is None else [pipeline])
        check_output_folder(out, stages.output_names("fuse", config), inputs, force=force)
        with progress_bar("fuse", None, quiet=quiet or json_out) as bar:
            summary = stages.fuse(fences, out, config, bar.advance, replace=force)
        if json_out:
            print_json(summary)
        else:
            g = summary["grid"]
            stdout.print(
                f"fused {summary['sets_fused']} sets from {len(summary['sources'])} sources into a "
                f"{g['shape'][0]} x {g['shape'][1]} grid at {g['resolution_m']} m ({g['tiles']} tiles, "
                f"{g['observed_cells']} observed cells) in {summary['seconds']['total']:.2f} s"
            )
            print_outputs(out)
