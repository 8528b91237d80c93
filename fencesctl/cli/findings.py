"""Warnings about what a log claims, as ``info``, ``convert`` and ``run`` show them, and ``--strict``.

The summaries carry ``warnings``: a list of ``{kind, topic, count, first_index, detail}``
(:class:`fencesctl.core.findings.Finding`). ``--strict`` makes any of them exit code 1, for CI,
after the outputs and the summary have been written (they are valid; the log is not).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

import typer
from rich.table import Table

from fencesctl.cli.common import EXIT_ERROR, stdout

STRICT_HELP = "Exit with code 1 if the log gives any warning (bad summary CRC, quaternion, TF loop, stamps, limits...)."


def print_warnings(warnings: Sequence[dict[str, Any]]) -> None:
    """A table of the warnings (nothing when there are none)."""
    if not warnings:
        return
    table = Table(title="Warnings: what the log claims that did not check out", title_justify="left")
    for col in ("kind", "topic", "count", "first message", "what was seen and done"):
        table.add_column(col, justify="right" if col in ("count", "first message") else "left", overflow="fold")
    for w in warnings:
        first = "-" if w["first_index"] is None else str(w["first_index"])
        table.add_row(f"[yellow]{w['kind']}[/]", w["topic"] or "(file)", str(w["count"]), first, w["detail"])
    stdout.print(table)


def exit_if_strict(command: str, warnings: Sequence[dict[str, Any]], *, strict: bool) -> None:
    """With ``--strict``, one line on stderr and exit code 1 when there is any warning."""
    if not strict or not warnings:
        return
    kinds = sorted({w["kind"] for w in warnings})
    sys.stderr.write(f"fencesctl {command}: --strict: {len(warnings)} warning(s): {', '.join(kinds)}\n")
    raise typer.Exit(EXIT_ERROR)
