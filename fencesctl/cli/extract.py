"""``fencesctl extract``: occupancy grid -> fused Fences."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import typer

from fencesctl.cli.app import app
from fencesctl.cli.common import FORCE_HELP, handle_errors, print_json, stdout
from fencesctl.cli.stages import load_pipeline, print_outputs


@app.command()
def extract(
    grid: Path = typer.Argument(..., help="fuse's output folder or its grid.npz."),
    out: Path = typer.Option(..., "-o", "--out", help="Output folder for fences.mcap, *.parquet and fences.png."),
    pipeline: Path | None = typer.Option(None, "--pipeline", "-p", help="Pipeline YAML (extraction section)."),
    method: str | None = typer.Option(None, "--method", help="paper | refined (overrides the pipeline)."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
    force: bool = typer.Option(False, "--force", help=FORCE_HELP),
) -> None:
    """Extract fused Fences from a grid (paper Fig. 10) and draw them over it like Fig. 9.

    Free space: threshold P < p_free and contours with holes. Obstacles: threshold
    P > p_occupied, distance transform, medial axis, polylines. 'refined' places obstacle
    vertices on the occupancy ridge to sub-cell accuracy and fits sigma_m to the band profile.
    """
    with handle_errors("extract"):
        from fencesctl.core.config import from_mapping, to_mapping
        from fencesctl.extraction.params import ExtractionParams
        from fencesctl.io.paths import check_output_folder
        from fencesctl.pipeline import stages

        config = load_pipeline(pipeline)
        if method is not None:
            data = {**to_mapping(config.extraction), "method": method}
            config = replace(config, extraction=from_mapping(ExtractionParams, data, "extraction"))
        inputs = [stages.grid_input_file(grid)] + ([] if pipeline is None else [pipeline])
        check_output_folder(out, stages.output_names("extract", config), inputs, force=force)
        summary = stages.extract(grid, out, config, replace=force)
        if json_out:
            print_json(summary)
        else:
            f = summary["fused"]
            stdout.print(
                f"{summary['method']}: {f['free_polygons']} free polygons, {f['obstacle_polylines']} obstacle polylines, "
                f"{f['vertices']} vertices ({f['fences_bytes']} B vs grid {summary['grid_bytes']} B) "
                f"in {summary['seconds']['total']:.2f} s"
            )
            print_outputs(out)
