"""What every command shares: one-line errors, exit codes, signals, ``--debug``, JSON output, progress.

A command body is wrapped by :func:`handle_errors`: a :class:`FencesError` (or an ``OSError``)
becomes one line ``fencesctl <command>: error: ...`` on stderr and exit code 1, unless the
global ``--debug`` flag asked for the traceback. SIGTERM (what CI runners and ``timeout``
send) is turned into :class:`Terminated`, a ``KeyboardInterrupt``, so that it unwinds through
the same clean-up as Ctrl-C: every temporary and staged output is removed, and the command
exits with 143 (SIGINT: 130) after one line. An interrupt that arrives while C code runs a
Python callback (numba compiling its kernels calls back through ctypes) is swallowed there by
Python, which would only print it and go on; :func:`handle_errors` keeps it instead and
:func:`raise_swallowed_interrupt` (called at every progress step) raises it again.

Exit codes (the README's table): 0 success, 1 bad input / bad config / refused output path,
2 bad command line (Click), 3 a ``--fail-if`` threshold violated, 4 nothing usable in a valid
input (:class:`~fencesctl.core.errors.NothingUsableError`), 130 interrupted (SIGINT),
143 terminated (SIGTERM).
"""

from __future__ import annotations

import contextlib
import json
import signal
import sys
import threading
from collections.abc import Iterator
from types import FrameType
from typing import Any

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from fencesctl.core.errors import FencesError, NothingUsableError

EXIT_ERROR = 1
"""Exit code for expected failures (bad input, bad config, an output path that is refused)."""
EXIT_USAGE = 2
"""Exit code of a bad command line (unknown option, missing argument); Click's own."""
EXIT_THRESHOLD = 3
"""Exit code when a ``--fail-if`` threshold is violated."""
EXIT_NOTHING_USABLE = 4
"""Exit code when a valid input holds nothing to work on (no reading converted); nothing is written."""
EXIT_SIGINT = 130
"""Exit code after Ctrl-C (128 + SIGINT)."""
EXIT_SIGTERM = 143
"""Exit code after SIGTERM (128 + SIGTERM)."""

FORCE_HELP = "Replace earlier outputs of the same names (never an input, never a folder fencesctl did not write)."
"""Help text of every command's ``--force``."""

# Off a terminal (pipes, CI logs) rich would wrap at 80 columns and cut topic names.
stdout = Console(width=None if sys.stdout.isatty() else 200)
stderr = Console(stderr=True, width=None if sys.stderr.isatty() else 200)


class State:
    """Global options, set by the app callback."""

    debug: bool = False


class Terminated(KeyboardInterrupt):
    """Raised in the main thread when SIGTERM arrives, so it unwinds like Ctrl-C."""


def _raise_terminated(signum: int, frame: FrameType | None) -> None:
    del signum, frame
    raise Terminated


_swallowed: list[type[KeyboardInterrupt]] = []
"""Interrupts that a callback from C swallowed (see the module docstring), newest last."""


def raise_swallowed_interrupt() -> None:
    """Raise the interrupt a callback from C swallowed since the last call, if one did."""
    if _swallowed:
        kind = _swallowed[-1]
        _swallowed.clear()
        raise kind


@contextlib.contextmanager
def _sigterm_raises() -> Iterator[None]:
    """While the block runs, SIGTERM raises :class:`Terminated` and swallowed interrupts are kept (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    previous_hook = sys.unraisablehook

    def keep_interrupts(unraisable: Any) -> None:
        kind = unraisable.exc_type
        if isinstance(kind, type) and issubclass(kind, KeyboardInterrupt):
            _swallowed.append(kind)  # not printed: raised again at the next progress step
            return
        previous_hook(unraisable)

    _swallowed.clear()
    sys.unraisablehook = keep_interrupts
    try:
        yield
    finally:
        sys.unraisablehook = previous_hook
        _swallowed.clear()
        signal.signal(signal.SIGTERM, previous)


@contextlib.contextmanager
def handle_errors(command: str) -> Iterator[None]:
    """Turn expected failures into one line on stderr and their exit code (see the module docstring)."""
    try:
        with _sigterm_raises():
            yield
    except NothingUsableError as err:
        if State.debug:
            raise
        sys.stderr.write(f"fencesctl {command}: nothing usable: {err}\n")
        raise typer.Exit(EXIT_NOTHING_USABLE) from None
    except (FencesError, OSError) as err:
        if State.debug:
            raise
        text = str(err) or type(err).__name__
        sys.stderr.write(f"fencesctl {command}: error: {_one_line(text)}\n")
        raise typer.Exit(EXIT_ERROR) from None
    except MemoryError:
        if State.debug:
            raise
        sys.stderr.write(f"fencesctl {command}: error: out of memory; no partial output was kept\n")
        raise typer.Exit(EXIT_ERROR) from None
    except Terminated:
        sys.stderr.write(f"fencesctl {command}: terminated (SIGTERM); no partial output was kept\n")
        raise typer.Exit(EXIT_SIGTERM) from None
    except KeyboardInterrupt:
        sys.stderr.write(f"fencesctl {command}: interrupted; no partial output was kept\n")
        raise typer.Exit(EXIT_SIGINT) from None


def _one_line(text: str) -> str:
    """Third-party messages sometimes span lines; the error stays one line."""
    return " ".join(text.split()) if "\n" in text else text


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
