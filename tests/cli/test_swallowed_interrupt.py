"""An interrupt that a callback from C swallows (numba compiling through ctypes) still stops the command."""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

import pytest
import typer

from fencesctl.cli.common import Terminated, handle_errors
from fencesctl.cli.stages import progress_bar

_CMP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(ctypes.c_int), ctypes.POINTER(ctypes.c_int))


def _swallow(kind: type[BaseException]) -> None:
    """Raise ``kind`` inside a callback that C (libc's qsort) calls: Python reports it as unraisable and goes on."""
    libc = ctypes.CDLL(ctypes.util.find_library("c"))

    def compare(a: object, b: object) -> int:
        raise kind

    values = (ctypes.c_int * 2)(2, 1)
    libc.qsort(values, 2, ctypes.sizeof(ctypes.c_int), _CMP(compare))


@pytest.mark.parametrize(
    ("kind", "code", "line"),
    [
        (KeyboardInterrupt, 130, "fencesctl run: interrupted; no partial output was kept"),
        (Terminated, 143, "fencesctl run: terminated (SIGTERM); no partial output was kept"),
    ],
)
def test_a_swallowed_interrupt_is_raised_at_the_next_progress_step(
    kind: type[KeyboardInterrupt], code: int, line: str, capsys: pytest.CaptureFixture[str]
) -> None:
    steps: list[str] = []

    def command() -> None:
        with handle_errors("run"):
            _swallow(kind)  # returns: the interrupt did not propagate
            steps.append("after the callback")
            with progress_bar("run", None, quiet=True) as bar:
                bar.advance(1)
                steps.append("after the progress step")

    with pytest.raises(typer.Exit) as exit_info:
        command()
    assert steps == ["after the callback"]
    assert exit_info.value.exit_code == code
    assert capsys.readouterr().err.splitlines() == [line]  # nothing of the swallowed traceback


def test_other_unraisable_exceptions_still_reach_the_previous_hook(capsys: pytest.CaptureFixture[str]) -> None:
    seen = []

    def hook(unraisable: object) -> None:
        seen.append(getattr(unraisable, "exc_type", None))

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sys, "unraisablehook", hook)
        with handle_errors("run"):
            _swallow(ValueError)
            with progress_bar("run", None, quiet=True) as bar:
                bar.advance(1)  # no interrupt kept: goes on
    assert seen == [ValueError]
