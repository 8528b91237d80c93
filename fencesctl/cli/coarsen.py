"""``fencesctl coarsen``: Fences to a tolerance or a byte budget, in the safe direction, and the curve."""

from __future__ import annotations

import math
from pathlib import Path

import typer
from rich.table import Table

from fencesctl.cli.app import app
from fencesctl.cli.common import EXIT_THRESHOLD, handle_errors, print_json, stderr, stdout
from fencesctl.cli.stages import progress_bar, warn
from fencesctl.coarsening.defaults import OBSTACLE_FACTOR
from fencesctl.core.errors import PipelineConfigError


def _print_curve(rows: list[dict[str, object]], outdir: Path) -> None:
    from fencesctl.pipeline import coarsen_stage

    table = Table(title=f"coarsening curve ({outdir / coarsen_stage.CURVE_TABLE})", title_justify="left")
    keys = ["kind", "max_bytes", "met", "tolerance_m", "nbytes", "bytes_share", "free_lost_share", "obstacle_chamfer_m"]
    keys += ["sigma_growth_m", "violations"]
    keys += [k for k in ("false_free_ratio", "completeness") if k in rows[0]]
    for key in keys:
        table.add_column(key, justify="right")
    for row in rows:
        shown = []
        for key in keys:
            value = row[key]
            shown.append(f"{value:.4g}" if isinstance(value, float) and math.isfinite(value) else str(value))
        table.add_row(*shown)
    stdout.print(table)


@app.command()
def coarsen(
    src: Path = typer.Argument(..., help="Output folder of any stage (convert, run, extract) or its fences.mcap."),
    out: Path | None = typer.Option(None, "-o", "--out", help="Folder for the coarsened outputs (and the curve)."),
    tolerance_m: float | None = typer.Option(
        None, "--tolerance-m", help="Remove vertices up to this distance (metres) from the coarse contour."
    ),
    max_bytes: int | None = typer.Option(
        None, "--max-bytes", help="Or: the least coarsening whose Fences message fits this many bytes (per set)."
    ),
    curve: bool = typer.Option(
        False, "--curve", help="Error against bytes for the fused set: coarsening.parquet + coarsening.png."
    ),
    truth: Path | None = typer.Option(
        None, "--truth", help="Log with ground truth for the curve (default: the log in summary.json, if it has truth)."
    ),
    obstacle_factor: float = typer.Option(
        OBSTACLE_FACTOR,
        "--obstacle-factor",
        min=1.0,
        help="Obstacle contours use this multiple of the tolerance (their error moves into sigma_m; "
        "free space cut off is lost), so a budget spends obstacle accuracy first.",
    ),
    source: list[str] = typer.Option([], "--source", help="Only sets of this source (e.g. fused); repeatable."),
    check: bool = typer.Option(True, "--check/--no-check", help="Verify the safety rules on every set."),
    foxglove: bool = typer.Option(True, "--foxglove/--no-foxglove", help="Write the Foxglove views as well."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary (or the curve rows) as JSON."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
) -> None:
    """Coarsen Fences to a tolerance or a byte budget, trading accuracy for size in the safe direction.

    Free-space polygons only shrink (holes only grow), every removed vertex lies within the
    positional uncertainty sigma_m of the coarse contour (sigma grows to cover it), labels
    survive and a merged stretch keeps the lowest existence it merged. Bytes are those of one
    fencesctl_msgs/msg/Fences CDR message.

    fencesctl coarsen OUT -o OUT2 --max-bytes 65536 writes the same files as OUT (fences.mcap,
    Parquet tables, grid files copied) plus coarsen.json. Exit 3 when a set cannot reach the
    budget without breaking the rules (it is written at its smallest safe size) or a rule check
    fails.

    fencesctl coarsen OUT --curve sweeps tolerances (and the budgets 1/2, 1/4 and 64 KiB) over
    the latest fused set and writes coarsening.parquet and coarsening.png into OUT (or -o):
    bytes against free area lost,
    obstacle chamfer to the fine set, sigma growth and, with ground truth, false_free_ratio
    and completeness.
    """
    with handle_errors("coarsen"):
        from fencesctl.pipeline import coarsen_stage
        from fencesctl.pipeline.config import CoarsenConfig

        if curve:
            if tolerance_m is not None or max_bytes is not None:
                msg = "--curve sweeps its own budgets; leave out --tolerance-m and --max-bytes"
                raise PipelineConfigError(msg)
            dst = out if out is not None else (src if src.is_dir() else src.parent)
            n = len(coarsen_stage.CURVE_TOLERANCES_M) + len(coarsen_stage.CURVE_BUDGET_SHARES) + 1
            with progress_bar("curve", n, quiet=quiet or json_out) as bar:
                rows = coarsen_stage.coarsening_curve(
                    src, dst, truth_log=truth, obstacle_factor=obstacle_factor, progress=bar.advance
                )
            if json_out:
                print_json(rows)
            else:
                _print_curve(rows, dst)
                stdout.print(f"outputs: {dst / coarsen_stage.CURVE_TABLE}, {dst / coarsen_stage.CURVE_PNG}")
            bad = sum(int(r["violations"]) for r in rows)
            if bad:
                stderr.print(f"[red]rule check failed:[/] {bad} violations over the curve")
                raise typer.Exit(EXIT_THRESHOLD)
            return
        if out is None:
            msg = "give -o OUT2 for the coarsened outputs (or --curve)"
            raise PipelineConfigError(msg)
        if (tolerance_m is None) == (max_bytes is None):
            msg = "give exactly one of --tolerance-m T and --max-bytes B"
            raise PipelineConfigError(msg)
        config = CoarsenConfig(tolerance_m=tolerance_m, max_bytes=max_bytes, obstacle_factor=obstacle_factor)
        with progress_bar("coarsen", None, quiet=quiet or json_out) as bar:
            summary = coarsen_stage.coarsen_folder(
                src,
                out,
                config,
                sources=source or None,
                check=check,
                foxglove=foxglove,
                progress=bar.advance,
            )
        if json_out:
            print_json(summary)
        else:
            for name, s in summary["sources"].items():
                stdout.print(
                    f"{name}: {s['sets']} sets, {s['fine_bytes']} -> {s['bytes']} bytes "
                    f"({s['bytes'] / max(1, s['fine_bytes']):.1%}), {s['fine_vertices']} -> {s['vertices']} vertices, "
                    f"tolerance up to {s['max_tolerance_m']:.3g} m",
                    highlight=False,
                )
            stdout.print(f"outputs: {', '.join(summary['outputs'])}", highlight=False)
        if summary["sets_over_budget"]:
            warn(
                f"{summary['sets_over_budget']} of {summary['sets']} sets cannot fit {max_bytes} bytes without "
                "breaking the safety rules; they were written at their smallest safe size"
            )
        violations = summary["violations"] or {}
        if any(violations.values()):
            stderr.print(f"[red]rule check failed:[/] {violations}")
        if summary["sets_over_budget"] or any(violations.values()):
            raise typer.Exit(EXIT_THRESHOLD)
