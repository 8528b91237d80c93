"""What every command shares: one-line errors, ``--debug``, JSON output, progress.

A command body is wrapped by :func:`handle_errors`: a :class:`FencesError` (or an ``OSError``)
becomes one line ``fencesctl <command>: error: ...`` on stderr and exit code 1, unless the
global ``--debug`` flag asked for the traceback.
"""

from __future__ import annotations

import contextlib
import json
import sys
from collections.abc import Iterator
from typing import Any

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from fencesctl.core.errors import FencesError

EXIT_ERROR = 1
"""Exit code for expected failures (bad input, bad config)."""
EXIT_THRESHOLD = 3
"""Exit code when a ``--fail-if`` threshold is violated."""

# Off a terminal (pipes, CI logs) rich would wrap at 80 columns and cut topic names.
stdout = Console(width=None if sys.stdout.isatty() else 200)
stderr = Console(stderr=True, width=None if sys.stderr.isatty() else 200)


class State:
    """Global options, set by the app callback."""

    debug: bool = False


@contextlib.contextmanager
def handle_errors(command: str) -> Iterator[None]:
    """Turn expected failures into one line on stderr and exit code 1."""
    try:
        yield
    except (FencesError, OSError) as err:
        if State.debug:
            raise
        text = str(err) or type(err).__name__
        sys.stderr.write(f"fencesctl {command}: error: {text}\n")
        raise typer.Exit(EXIT_ERROR) from None
    except KeyboardInterrupt:
        sys.stderr.write(f"fencesctl {command}: interrupted; no partial output was kept\n")
        raise typer.Exit(130) from None


def print_json(data: Any) -> None:
    """Write ``data`` as JSON to stdout (for scripts), one document."""
    sys.stdout.write(json.dumps(data, indent=2, sort_keys=False, default=str) + "\n")


def progress(*, enabled: bool | None = None) -> Progress:
    """A rich progress bar on stderr, shown only on a terminal unless ``enabled`` says otherwise."""
    show = stderr.is_terminal if enabled is None else enabled
    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=stderr,
        disable=not show,
        transient=True,
    )
