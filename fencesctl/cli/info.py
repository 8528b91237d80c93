"""``fencesctl info LOG``: what a log holds and what fencesctl can use from it."""

from __future__ import annotations

import datetime as dt
from array import array
from collections import defaultdict
from typing import Any

import numpy as np
import typer
from rich.table import Table

from fencesctl.cli.app import app
from fencesctl.cli.common import handle_errors, print_json, stdout
from fencesctl.core.errors import FencesError
from fencesctl.core.poses import status_counts
from fencesctl.io.decode import ULTRASOUND, DecodeStats, iter_readings, role_of
from fencesctl.io.pose_source import PoseConfig, PoseData, read_pose_data, resolver_from_data
from fencesctl.io.reader import LogSource, open_log


def _iso(stamp_ns: int | None) -> str | None:
    if stamp_ns is None:
        return None
    t = dt.datetime.fromtimestamp(stamp_ns // 1_000_000_000, tz=dt.UTC)
    return t.replace(microsecond=(stamp_ns % 1_000_000_000) // 1000).isoformat()


def _range_role(log: LogSource, topic: str) -> str | None:
    """``ultrasonic`` if the first message of a Range topic is ULTRASOUND, else ``None``."""
    for m in log.messages([topic]):
        kind = getattr(m.msg, "radiation_type", None)  # a damaged schema may lack the field
        return "ultrasonic" if isinstance(kind, int) and int(kind) == ULTRASOUND else None
    return "ultrasonic"  # an empty topic: nothing to contradict the type


def _roles(log: LogSource) -> dict[str, str | None]:
    out: dict[str, str | None] = {}
    for t in log.topics:
        role: str | None = role_of(t.msgtype) if t.decodable else None
        if role == "ultrasonic" and t.msgtype.endswith("/Range") and t.count:
            role = _range_role(log, t.name)
        out[t.name] = role
    return out


def _coverage(log: LogSource, resolver: Any) -> dict[str, Any]:
    """Per reading topic: how many readings decode and how many get a pose (and why not)."""
    stats = DecodeStats()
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


def _summary(log: LogSource, data: PoseData, config: PoseConfig, *, coverage: bool) -> dict[str, Any]:
    roles = _roles(log)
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
        "topics": [
            {
                "name": t.name,
                "msgtype": t.msgtype,
                "count": t.count,
                "encoding": t.encoding,
                "decodable": t.decodable,
                "role": roles[t.name],
            }
            for t in log.topics
        ],
        "usable": usable,
        "tf": {
            "frames": data.tree.frames,
            "edges": [{"parent": e.parent, "child": e.child, "static": e.static, "count": e.count} for e in data.edges],
        },
    }
    resolver = None
    try:
        resolver = resolver_from_data(log, data, config)
        summary["pose_source"] = resolver.describe() if resolver is not None else None
    except FencesError as err:  # an ambiguous or missing pose source is information here
        summary["pose_source"] = None
        summary["pose_source_error"] = str(err)
    if coverage:
        summary["coverage"] = _coverage(log, resolver)
    summary["problems"] = list(log.problems)
    if log.out_of_order:
        summary["problems"].append(f"{log.out_of_order} messages out of log-time order")
    return summary


def _print(summary: dict[str, Any]) -> None:
    s = summary
    stdout.print(f"[bold]{s['path']}[/bold]  ({s['format']})")
    stdout.print(
        f"{s['message_count']} messages, {s['duration_s']:.3f} s  from {s['start']}  to {s['end']}", highlight=False
    )
    topics = Table(title="Topics", title_justify="left")
    for col in ("topic", "type", "count", "encoding", "used as"):
        topics.add_column(col, justify="right" if col == "count" else "left")
    for t in s["topics"]:
        use = t["role"] or ("[dim]not decodable[/dim]" if not t["decodable"] else "[dim]-[/dim]")
        topics.add_row(t["name"], t["msgtype"] or "?", str(t["count"]), t["encoding"], use)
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


@app.command()
def info(
    log_path: str = typer.Argument(..., metavar="LOG", help="An .mcap file, a ROS 1 .bag or a ROS 2 bag folder."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON document for scripts."),
    coverage: bool = typer.Option(
        False, "--coverage", help="Also decode every reading and count how many get a pose (reads the whole log)."
    ),
    recover: bool = typer.Option(False, "--recover", help="Read a truncated MCAP file up to the cut."),
    pose_source: str = typer.Option("auto", "--pose-source", help="auto | tf | odom | pose."),
    fixed_frame: str | None = typer.Option(None, "--fixed-frame", help="World frame for poses."),
    base_frame: str | None = typer.Option(None, "--base-frame", help="Vehicle base frame."),
    pose_topic: str | None = typer.Option(None, "--pose-topic", help="Odometry/PoseStamped topic to use."),
    max_gap_s: float = typer.Option(0.5, "--max-gap-s", help="Longest interpolated gap between poses, seconds."),
) -> None:
    """Show a log's format, topics, time span, TF frames and the pose source fencesctl would use."""
    with handle_errors("info"):
        config = PoseConfig(
            source=pose_source,  # type: ignore[arg-type]  # validated by PoseConfig
            fixed_frame=fixed_frame,
            base_frame=base_frame,
            topic=pose_topic,
            max_gap_s=max_gap_s,
        )
        with open_log(log_path, recover=recover) as log:
            data = read_pose_data(log, config)
            summary = _summary(log, data, config, coverage=coverage)
        if as_json:
            print_json(summary)
        else:
            _print(summary)
