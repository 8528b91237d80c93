"""``fencesctl functions parking|corridor``: the paper's functions, run on a Fences output folder."""

from __future__ import annotations

import math
import time
from pathlib import Path

import typer
from rich.table import Table

from fencesctl.cli.app import app
from fencesctl.cli.common import handle_errors, print_json, stdout
from fencesctl.functions.params import CorridorParams, ParkingParams, SpaceKind, VehicleParams

functions_app = typer.Typer(
    no_args_is_help=True,
    help=(
        "Driver-assistance functions that read Fences only (never the grid): a parking-space finder and a "
        "driving corridor. They run on the fused sets of an output folder, or (parking --sensor-only) straight "
        "on its sensor sets."
    ),
)
app.add_typer(functions_app, name="functions")

LOG_HELP = "Log the folder was made from, for the driven trajectory (default: the log named in OUT/summary.json)."
WIDTH_HELP = "Vehicle width, metres: narrower free space does not connect, the corridor reports narrower stretches."


def _fmt(value: float) -> str:
    return f"{value:.2f}" if math.isfinite(value) else "-"


@functions_app.command("parking")
def parking(
    outdir: Path = typer.Argument(
        ..., help="Output folder of 'run' (fused sets) or 'convert' (sensor sets, with --sensor-only)."
    ),
    kind: list[SpaceKind] = typer.Option(
        [],
        "--kind",
        "-k",
        help="Kind of space (parallel 5.5 x 2.2 m, perpendicular 2.5 x 5.0 m); repeatable; default both.",
    ),
    sensor_only: bool = typer.Option(
        False, "--sensor-only", help="Search the sensor sets in windows of log time instead of the fused set."
    ),
    window_s: float = typer.Option(
        4.0,
        "--window-s",
        help="Window of sensor sets joined for --sensor-only, seconds; a new window starts every half window.",
    ),
    min_existence: float = typer.Option(0.3, "--min-existence", help="Least free-space existence inside a space."),
    vehicle_width_m: float = typer.Option(1.9, "--vehicle-width-m", help=WIDTH_HELP),
    obstacle_sides: int = typer.Option(
        2,
        "--obstacle-sides",
        help="How many of a space's far side and two ends an obstacle must bound (none may be open): 2 accepts a "
        "gap between two cars, or against a kerb or wall beside one car (the other end at the field of view); "
        "3 asks for all three.",
    ),
    max_protrusion_m: float = typer.Option(
        0.3,
        "--max-protrusion-m",
        help="How far a space's aisle side may lie beyond the aisle side of the obstacles at its ends, metres "
        "(the clearance kept from a kerb or wall behind it not counted): a space sticking out of the row into "
        "the aisle is no parking lot. 0.3 m: a 2.2 m space holds the 1.9 m vehicle in line with its neighbours.",
    ),
    log: Path | None = typer.Option(None, "--log", help=LOG_HELP),
    json_out: bool = typer.Option(False, "--json", help="Print the spaces and a summary as JSON."),
) -> None:
    """Find parking spaces: rectangles in free space, reachable from the path, bounded by obstacles or the field of view.

    Writes OUT/parking_spaces.parquet (WKB geometry, GeoParquet), OUT/parking.png (over the grid and
    fused Fences; green: an obstacle bounds the far side, orange: the field of view),
    OUT/parking_spaces.mcap and OUT/parking_spaces.foxglove.mcap (open with fences.mcap in Foxglove).
    """
    with handle_errors("functions parking"):
        from fencesctl.functions import BOUND_CODES, EDGES, SIDES
        from fencesctl.pipeline import functions_stage as stage

        if not (math.isfinite(window_s) and window_s > 0):
            msg = f"--window-s: expected seconds > 0, got {window_s}"
            raise typer.BadParameter(msg)
        params = ParkingParams(
            kinds=tuple(dict.fromkeys(kind)) if kind else (SpaceKind.PARALLEL, SpaceKind.PERPENDICULAR),
            min_existence=min_existence,
            vehicle=VehicleParams(width_m=vehicle_width_m),
            obstacle_sides=obstacle_sides,
            max_protrusion_m=max_protrusion_m,
        )
        start = time.perf_counter()
        run = stage.find_in_output(outdir, params, log=log, sensor_only=sensor_only, window_s=window_s)
        spaces = run.spaces
        stamp = run.final.stamp_ns
        source = "fused" if run.mode == "fused" else "sensor_windows"
        rows = stage.write_spaces(outdir / stage.PARKING_FILE, spaces, source=source, stamp_ns=stamp)
        outputs = [str(outdir / stage.PARKING_FILE)]
        if stage.write_parking_png(outdir / stage.PARKING_PNG, outdir, run):
            outputs.append(str(outdir / stage.PARKING_PNG))
        outputs += [
            str(p) for p in stage.write_mcap(outdir / stage.PARKING_MCAP, [stage.spaces_as_fences(spaces, stamp)])
        ]
        summary = {
            "outdir": str(outdir),
            "mode": run.mode,
            "sets_searched": run.sets_used,
            "spaces": spaces.size,
            "by_kind": {k.value: sum(1 for x in spaces.kind if x == k) for k in params.kinds},
            "far_bound": {b: sum(1 for x in spaces.bound_text("far") if x == b) for b in BOUND_CODES[:2]},
            "seconds": round(time.perf_counter() - start, 3),
            "outputs": outputs,
        }
        if json_out:
            print_json({**summary, "parking_spaces": rows})
            return
        view = Table(
            title=f"{spaces.size} parking space(s) in {outdir} ({run.mode}, {run.sets_used} set(s))",
            title_justify="left",
        )
        for col in (
            "kind",
            "side",
            "length m",
            "depth free m",
            "min exist.",
            *(f"{e} bound" for e in EDGES),
            "first complete s",
        ):
            view.add_column(col, justify="right" if " m" in col or "exist" in col or " s" in col else "left")
        t0 = int(run.trajectory.stamp_ns[0]) if run.trajectory.size else 0
        for i in range(spaces.size):
            view.add_row(
                spaces.kind[i].value,
                SIDES[int(spaces.side[i])],
                _fmt(float(spaces.length_m[i])),
                _fmt(float(spaces.width_available_m[i])),
                _fmt(float(spaces.min_existence[i])),
                *(spaces.bound_text(e)[i] for e in EDGES),
                _fmt((int(spaces.first_complete_ns[i]) - t0) / 1e9),
            )
        stdout.print(view)
        stdout.print("outputs: " + ", ".join(outputs), highlight=False)


@functions_app.command("corridor")
def corridor(
    outdir: Path = typer.Argument(..., help="Output folder of 'run' or 'extract' (holds the fused Fences)."),
    vehicle_width_m: float = typer.Option(1.9, "--vehicle-width-m", help=WIDTH_HELP),
    station_step_m: float = typer.Option(
        1.0, "--step-m", help="Spacing of the corridor stations along the path, metres."
    ),
    max_lateral_m: float = typer.Option(
        15.0, "--max-lateral-m", help="Reach of the boundary search to each side, metres."
    ),
    log: Path | None = typer.Option(None, "--log", help=LOG_HELP),
    json_out: bool = typer.Option(
        False, "--json", help="Print the summary as JSON (widths, narrow stretches, outputs)."
    ),
) -> None:
    """The driving corridor: left and right boundaries along the path, usable width, where it narrows below the vehicle.

    Writes OUT/corridor.parquet (one row per station), OUT/corridor.png and the boundaries as
    obstacle polylines in OUT/corridor.mcap (+ corridor.foxglove.mcap views).
    """
    with handle_errors("functions corridor"):
        from fencesctl.pipeline import functions_stage as stage

        params = CorridorParams(
            vehicle=VehicleParams(width_m=vehicle_width_m), station_step_m=station_step_m, max_lateral_m=max_lateral_m
        )
        start = time.perf_counter()
        result, trajectory, fused = stage.corridor_in_output(outdir, params, log=log)
        stage.write_corridor(outdir / stage.CORRIDOR_FILE, result)
        outputs = [str(outdir / stage.CORRIDOR_FILE)]
        if stage.write_corridor_png(outdir / stage.CORRIDOR_PNG, outdir, result, trajectory, fused):
            outputs.append(str(outdir / stage.CORRIDOR_PNG))
        outputs += [
            str(p)
            for p in stage.write_mcap(outdir / stage.CORRIDOR_MCAP, [stage.corridor_as_fences(result, fused.stamp_ns)])
        ]
        summary = {
            "outdir": str(outdir),
            **result.summary(),
            "vehicle_width_m": vehicle_width_m,
            "narrow_stretches_s_m": result.narrow_intervals(),
            "seconds": round(time.perf_counter() - start, 3),
            "outputs": outputs,
        }
        if json_out:
            print_json(summary)
            return
        view = Table(title=f"corridor along {result.size} station(s) of {outdir}", title_justify="left")
        view.add_column("metric")
        view.add_column("value", justify="right")
        for key, value in summary.items():
            if isinstance(value, int | float):
                view.add_row(key, f"{value:.3g}" if isinstance(value, float) else str(value))
        stdout.print(view)
        stretches = ", ".join(f"{a:.0f}-{b:.0f} m" for a, b in result.narrow_intervals()) or "none"
        stdout.print(f"narrower than {vehicle_width_m} m at: {stretches}", highlight=False)
        stdout.print("outputs: " + ", ".join(outputs), highlight=False)
