"""``fencesctl info LOG``: what a log holds and what fencesctl can use from it."""

from __future__ import annotations

import datetime as dt
from array import array
from collections import defaultdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer
from rich.table import Table

from fencesctl.cli.app import app
from fencesctl.cli.common import handle_errors, print_json, stdout
from fencesctl.cli.findings import STRICT_HELP, exit_if_strict, print_warnings
from fencesctl.cli.stages import load_pipeline
from fencesctl.core.errors import FencesError

if TYPE_CHECKING:  # the log libraries load when the command runs, not for its --help
    from fencesctl.io.decode import DecodeStats
    from fencesctl.io.pose_source import PoseConfig, PoseData
    from fencesctl.io.reader import LogSource
    from fencesctl.pipeline.config import PipelineConfig


def _iso(stamp_ns: int | None) -> str | None:
    if stamp_ns is None:
        return None
    t = dt.datetime.fromtimestamp(stamp_ns // 1_000_000_000, tz=dt.UTC)
    return t.replace(microsecond=(stamp_ns % 1_000_000_000) // 1000).isoformat()


def _roles(log: LogSource, pipeline: PipelineConfig, ignored: dict[str, str]) -> dict[str, str | None]:
    """Role of every topic: the sensor model ``run`` would use (:func:`plan_topics` decides), or pose / tf."""
    from fencesctl.io.decode import role_of
    from fencesctl.pipeline.sensor_stage import plan_topics

    models = {p.topic: p.model for p in plan_topics(log, pipeline, ignored)}
    out: dict[str, str | None] = {}
    for t in log.topics:
        role: str | None = role_of(t.msgtype) if t.decodable else None
        out[t.name] = models.get(t.name) if t.name in models or role in ("lidar", "ultrasonic") else role
    return out


def _coverage(log: LogSource, resolver: Any, stats: DecodeStats) -> dict[str, Any]:
    """Per reading topic: how many readings decode and how many get a pose (and why not)."""
    import numpy as np

    from fencesctl.core.poses import status_counts
    from fencesctl.io.decode import iter_readings

    stamps: dict[tuple[str, str], array[int]] = defaultdict(lambda: array("q"))
    for reading in iter_readings(log, stats=stats):
        stamps[reading.topic, reading.frame_id].append(reading.stamp_ns)
    out: dict[str, Any] = stats.as_dict()
    for (topic, frame), s in sorted(stamps.items()):
        entry = out[topic]
        entry.setdefault("frames", []).append(frame)
        if resolver is None:
            continue
        _, valid, status = resolver.sensor_poses(frame, np.frombuffer(s, dtype=np.int64))
        entry["with_pose"] = entry.get("with_pose", 0) + int(valid.sum())
        no_pose = entry.setdefault("without_pose", {})
        for reason, n in status_counts(status).items():
            no_pose[reason] = no_pose.get(reason, 0) + n
    return out


def _summary(
    log: LogSource, data: PoseData, config: PoseConfig, pipeline: PipelineConfig, *, coverage: bool
) -> dict[str, Any]:
    from fencesctl.core.findings import Findings
    from fencesctl.io.decode import DecodeStats
    from fencesctl.io.pose_source import no_poses_note, resolver_from_data

    ignored: dict[str, str] = {}
    roles = _roles(log, pipeline, ignored)
    usable: dict[str, list[str]] = {"lidar": [], "ultrasonic": [], "pose": [], "tf": []}
    for name, role in roles.items():
        if role is not None:
            usable[role].append(name)
    summary: dict[str, Any] = {
        "path": str(log.path),
        "format": log.format,
        "message_count": log.message_count,
        "start_ns": log.start_ns,
        "end_ns": log.end_ns,
        "start": _iso(log.start_ns),
        "end": _iso(log.end_ns),
        "duration_s": log.duration_ns / 1e9,
        "figures_from": log.figures_from,
        "topics": [
            {
                "name": t.name,
                "msgtype": t.msgtype,
                "count": t.count,
                **({"claimed_count": t.claimed_count} if t.claimed_count is not None else {}),
                "encoding": t.encoding,
                "decodable": t.decodable,
                "role": roles[t.name],
                **({"ignored": ignored[t.name]} if t.name in ignored else {}),
            }
            for t in log.topics
        ],
        "usable": usable,
        "ignored_topics": ignored,
        "tf": {
            "frames": data.tree.frames,
            "edges": [{"parent": e.parent, "child": e.child, "static": e.static, "count": e.count} for e in data.edges],
        },
    }
    resolver = None
    try:
        resolver = resolver_from_data(log, data, config)
        summary["pose_source"] = resolver.describe() if resolver is not None else None
        if resolver is None:
            summary["pose_source_error"] = no_poses_note(data)
    except FencesError as err:  # an ambiguous or missing pose source is information here
        summary["pose_source"] = None
        summary["pose_source_error"] = str(err)
    stats = DecodeStats()
    if coverage:
        summary["coverage"] = _coverage(log, resolver, stats)
    summary["problems"] = list(log.problems)
    if log.out_of_order:
        summary["problems"].append(f"{log.out_of_order} messages out of log-time order")
    found = Findings(log.findings)
    found.extend(data.findings)
    found.extend(stats.findings())
    summary["warnings"] = found.as_list()
    return summary


def _print(summary: dict[str, Any]) -> None:
    s = summary
    stdout.print(f"[bold]{s['path']}[/bold]  ({s['format']})")
    stdout.print(
        f"{s['message_count']} messages, {s['duration_s']:.3f} s  from {s['start']}  to {s['end']}", highlight=False
    )
    stdout.print(f"counts and times from {s['figures_from']}", highlight=False)
    topics = Table(title="Topics", title_justify="left")
    for col in ("topic", "type", "count", "encoding", "used as"):
        topics.add_column(col, justify="right" if col == "count" else "left")
    for t in s["topics"]:
        use = t["role"] or ("[dim]not decodable[/dim]" if not t["decodable"] else "[dim]-[/dim]")
        if "ignored" in t:
            use = f"[dim]ignored: {t['ignored']}[/dim]"
        count = str(t["count"]) + (f" [yellow](claimed {t['claimed_count']})[/]" if "claimed_count" in t else "")
        topics.add_row(t["name"], t["msgtype"] or "?", count, t["encoding"], use)
    stdout.print(topics)
    if s["tf"]["edges"]:
        tf = Table(title="TF edges", title_justify="left")
        for col in ("parent", "child", "kind", "transforms"):
            tf.add_column(col, justify="right" if col == "transforms" else "left")
        for e in s["tf"]["edges"]:
            tf.add_row(e["parent"], e["child"], "static" if e["static"] else "dynamic", str(e["count"]))
        stdout.print(tf)
        stdout.print(f"frames: {', '.join(s['tf']['frames'])}", highlight=False)
    pose = s.get("pose_source")
    if pose is not None:
        gap = f", largest gap {pose['largest_gap_s']:.3f} s" if "largest_gap_s" in pose else ""
        n = f"{pose.get('poses', '?')} poses" if pose["source"] != "tf" else f"chain {' -> '.join(pose['chain'])}"
        stdout.print(
            f"pose source: [bold]{pose['source']}[/bold] ({pose['reason']}); fixed frame {pose['fixed_frame']}, "
            f"base frame {pose['base_frame']}; {n}{gap}",
            highlight=False,
        )
    else:
        stdout.print(f"pose source: none ({s.get('pose_source_error', 'no TF, odometry or pose topics')})")
    for topic, c in s.get("coverage", {}).items():
        skipped = ", ".join(f"{k} {v}" for k, v in c["skipped"].items()) or "none"
        posed = f"{c['with_pose']} with a pose" if "with_pose" in c else "no poses"
        missing = ", ".join(f"{k} {v}" for k, v in c.get("without_pose", {}).items())
        stdout.print(
            f"{topic}: {c['decoded']} readings, {posed}{'; without: ' + missing if missing else ''}; skipped: {skipped}",
            highlight=False,
        )
    for p in s["problems"]:
        stdout.print(f"[yellow]warning:[/yellow] {p}", highlight=False)
    print_warnings(s["warnings"])


@app.command()
def info(
    log_path: str = typer.Argument(..., metavar="LOG", help="An .mcap file, a ROS 1 .bag or a ROS 2 bag folder."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON document for scripts."),
    coverage: bool = typer.Option(
        False, "--coverage", help="Also decode every reading and count how many get a pose (reads the whole log)."
    ),
    recover: bool = typer.Option(False, "--recover", help="Read a truncated MCAP file up to the cut."),
    pipeline: Path | None = typer.Option(
        None, "--pipeline", "-p", help="Pipeline YAML (or a shipped name): show the topics run would use with it."
    ),
    pose_source: str = typer.Option("auto", "--pose-source", help="auto | tf | odom | pose."),
    fixed_frame: str | None = typer.Option(None, "--fixed-frame", help="World frame for poses."),
    base_frame: str | None = typer.Option(None, "--base-frame", help="Vehicle base frame."),
    pose_topic: str | None = typer.Option(None, "--pose-topic", help="Odometry/PoseStamped topic to use."),
    max_gap_s: float = typer.Option(0.5, "--max-gap-s", help="Longest interpolated gap between poses, seconds."),
    strict: bool = typer.Option(False, "--strict", help=STRICT_HELP),
) -> None:
    """Show a log's format, topics, time span, TF frames and the pose source fencesctl would use."""
    with handle_errors("info"):
        from fencesctl.io.pose_source import PoseConfig, read_pose_data
        from fencesctl.io.reader import open_log

        config = PoseConfig(
            source=pose_source,  # type: ignore[arg-type]  # validated by PoseConfig
            fixed_frame=fixed_frame,
            base_frame=base_frame,
            topic=pose_topic,
            max_gap_s=max_gap_s,
        )
        topics_config = load_pipeline(pipeline)
        with open_log(log_path, recover=recover) as log:
            data = read_pose_data(log, config)
            summary = _summary(log, data, config, topics_config, coverage=coverage)
        if as_json:
            print_json(summary)
        else:
            _print(summary)
        exit_if_strict("info", summary["warnings"], strict=strict)
