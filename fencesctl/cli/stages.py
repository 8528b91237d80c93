"""Shared printing and option helpers of the stage commands (convert, fuse, extract, run)."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rich.progress import Progress
from rich.table import Table

from fencesctl.cli.common import progress, raise_swallowed_interrupt, stderr, stdout
from fencesctl.cli.findings import print_warnings

if TYPE_CHECKING:
    from fencesctl.pipeline.config import PipelineConfig


def load_pipeline(file: Path | None) -> PipelineConfig:
    """The pipeline file given on the command line (a bare name means ``pipelines/<name>.yaml``)."""
    from fencesctl.pipeline.config import PIPELINES_DIR, load_config  # here, not at the top: keeps --help fast

    if file is not None and not file.exists() and not file.suffix and (PIPELINES_DIR / f"{file}.yaml").exists():
        file = PIPELINES_DIR / f"{file}.yaml"
    return load_config(file)


class Bar:
    """The two callbacks a stage reports progress through."""

    def __init__(self, bar: Progress, description: str, total: int | None) -> None:
        self._bar = bar
        self._task = bar.add_task(description, total=total)

    def advance(self, n: int) -> None:
        """``n`` more items done (and the place where an interrupt a C callback swallowed is raised)."""
        raise_swallowed_interrupt()
        self._bar.advance(self._task, n)

    def set_total(self, total: int) -> None:
        """The number of items, once the stage knows it."""
        self._bar.update(self._task, total=total)


@contextlib.contextmanager
def progress_bar(description: str, total: int | None, *, quiet: bool) -> Iterator[Bar]:
    """A progress bar on stderr (terminals only)."""
    bar = progress(enabled=None if not quiet else False)
    with bar:
        yield Bar(bar, description, total)


def print_sensor_summary(summary: dict[str, Any]) -> None:
    """One screen: readings per topic, skips with reasons, pose source, frame, time."""
    table = Table(title=f"{summary['log']} ({summary['format']})", title_justify="left")
    for col in ("topic", "model", "messages", "converted", "skipped (reason: n)"):
        table.add_column(col, justify="right" if col in ("messages", "converted") else "left")
    for topic, t in summary["topics"].items():
        skips = ", ".join(f"{k}: {v}" for k, v in t["skipped"].items()) or "-"
        table.add_row(topic, t["model"], str(t["messages"]), str(t["converted"]), skips)
    stdout.print(table)
    ignored = summary.get("ignored_topics", {})
    if ignored:
        stdout.print(
            f"ignored {len(ignored)} Range topic(s) repeating the first echo of a MultiEchoRange topic of the same "
            f"sensor (which is used instead): {', '.join(ignored)}",
            highlight=False,
        )
    poses = summary["poses"]
    if poses.get("source") is None:
        stdout.print(f"[yellow]poses: none[/] — {poses.get('note', '')}")
    else:
        stdout.print(f"poses: {poses['source']} ({poses.get('reason', '')}); frame [bold]{summary['frame_id']}[/]")
    print_warnings(summary.get("warnings", []))
    secs = summary["seconds"]
    stdout.print("time: " + ", ".join(f"{k} {v:.2f} s" for k, v in secs.items()))


def print_outputs(outdir: Path) -> None:
    """List the files in ``outdir`` with their sizes."""
    files = sorted(p for p in outdir.iterdir() if p.is_file() and not p.name.startswith("."))
    stdout.print("outputs: " + ", ".join(f"{p.name} ({p.stat().st_size / 1024:.0f} KiB)" for p in files))


def warn(text: str) -> None:
    """A warning line on stderr."""
    stderr.print(f"[yellow]warning:[/] {text}")
