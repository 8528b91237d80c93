"""``fencesctl simulate``: write a simulated drive with ground truth as MCAP / ROS 1 / ROS 2 log."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer

from fencesctl.cli.app import app
from fencesctl.cli.common import FORCE_HELP, handle_errors, print_json, progress, stdout
from fencesctl.core.errors import FencesValidationError

if TYPE_CHECKING:
    from fencesctl.pipeline.simulate import SimulationSummary

_FORMATS = ("mcap", "ros1", "ros2")
SCENARIO_NAMES = ("car_park", "indoor", "parking", "street")
"""The scenarios' names for ``--help``, which must not import the simulator (a test checks them against it)."""
SENSOR_KINDS = ("lidar", "ultrasonic")
"""The simulated sensor kinds, likewise (``fencesctl.pipeline.simulate.SENSOR_KINDS``)."""


@app.command()
def simulate(
    scenario: str = typer.Argument(..., help=f"Scenario: {', '.join(SCENARIO_NAMES)}."),
    output: Path = typer.Option(..., "-o", "--output", help="Log to write (file, or folder for ros2)."),
    fmt: str | None = typer.Option(
        None, "--format", "-f", help="mcap | ros1 | ros2 (default: from the suffix: .mcap, .bag, else ros2)."
    ),
    seed: int = typer.Option(0, "--seed", help="Seed of all noise; the same seed gives the same log."),
    duration: float | None = typer.Option(
        None, "--duration", help="Seconds to drive (the path loops); default: the scenario's (30 s)."
    ),
    lidar_beams: int = typer.Option(321, "--lidar-beams", help="Beams per LiDAR scan."),
    drift: bool = typer.Option(True, "--drift/--no-drift", help="Small odometry drift, or odometry = truth."),
    sensors: str = typer.Option(
        ",".join(SENSOR_KINDS),
        "--sensors",
        help=(
            "Comma-separated sensor kinds to simulate: lidar, ultrasonic (default both). "
            "'--sensors ultrasonic' writes an ultrasonic-only log, '--sensors lidar' a LiDAR-only one; "
            "the ground truth's observable region is what the chosen sensors see."
        ),
    ),
    range_topics: bool = typer.Option(
        True, "--range/--no-range", help="Also publish sensor_msgs/Range per ultrasonic sensor."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
    force: bool = typer.Option(False, "--force", help=FORCE_HELP),
) -> None:
    """Simulate a drive through a scenario and write the log with its ground truth.

    The log carries /tf_static, /odom and /tf (50 Hz, dead-reckoned with drift unless
    --no-drift), the LiDAR scans and the ultrasonic echoes of the chosen --sensors, and one
    /ground_truth message at the end: the obstacles (materials, dark and low flags), the
    observable free space, the parking gaps between parked cars, the corridor along the
    driven path and the true trajectory. Scenario 'parking' is a parking search past
    parallel-parked cars and perpendicular bays.
    """
    with handle_errors("simulate"):
        from fencesctl.io.logwriter import LogFormat
        from fencesctl.io.paths import check_output_path
        from fencesctl.pipeline.simulate import SimulationConfig, format_for, simulate_log
        from fencesctl.simulation.scenarios import SCENARIOS

        if fmt is not None and fmt not in _FORMATS:
            msg = f"unknown format {fmt!r}; expected one of {', '.join(_FORMATS)}"
            raise FencesValidationError(msg)
        if scenario not in SCENARIOS:
            msg = f"unknown scenario {scenario!r}; known scenarios: {', '.join(sorted(SCENARIOS))}"
            raise FencesValidationError(msg)
        config = SimulationConfig(
            scenario=scenario,
            seed=seed,
            duration_s=duration,
            lidar_beams=lidar_beams,
            drift=drift,
            publish_range=range_topics,
            sensors=tuple(k for k in sensors.split(",") if k.strip()),
        )
        log_format = LogFormat(fmt) if fmt is not None else format_for(output)
        bag_folder = log_format in (LogFormat.ROS2, LogFormat.ROS2_MCAP)
        check_output_path(output, [], force=force, bag_folder=bag_folder, what="log")
        with progress() as bar:
            tasks: dict[str, Any] = {}

            def report(stage: str, done: int, total: int) -> None:
                if stage not in tasks:
                    tasks[stage] = bar.add_task(stage, total=total)
                bar.update(tasks[stage], completed=done, total=total)

            summary = simulate_log(config, output, log_format, report)
        if as_json:
            print_json(summary.to_dict())
        else:
            _print_summary(summary)


def _print_summary(s: SimulationSummary) -> None:
    stdout.print(f"wrote {s.path} ({s.format}, {s.bytes / 1e6:.2f} MB): scenario {s.scenario}, seed {s.seed}")
    stdout.print(f"{s.messages} messages over {s.duration_s:.1f} s")
    stdout.print(f"sensors: {', '.join(s.sensors)}; ground truth names {s.parking_gaps} parking gaps", highlight=False)
    width = max(len(t) for t in s.topics)
    for topic, count in s.topics.items():
        stdout.print(f"  {topic:<{width}}  {count:>6}", highlight=False)
