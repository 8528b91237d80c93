"""Signals during the final renames, the clean-up and the Parquet writer thread's join (the race behind a flaky signal test)."""

from __future__ import annotations

import os
import shutil
import signal
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from types import FrameType
from typing import Any

import pyarrow as pa
import pytest

from fencesctl.io import atomic
from fencesctl.io.fences_parquet import _TableFile


@pytest.fixture
def other_thread() -> Iterator[Callable[[], None]]:
    """A live second thread, and a function that sends SIGTERM to it and returns once its C handler ran.

    The kernel hands a process-directed signal to any thread that does not block it; sending
    it to this thread is that case made deterministic. Python notes it there and runs the
    Python handler in the main thread at its next bytecode.
    """
    release = threading.Event()
    thread = threading.Thread(target=release.wait, args=(30,))
    thread.start()
    r, w = os.pipe()
    os.set_blocking(w, False)
    old_fd = signal.set_wakeup_fd(w)

    def send() -> None:
        signal.pthread_kill(thread.ident or 0, signal.SIGTERM)
        os.read(r, 1)  # the C handler wrote the wakeup byte: the signal is pending in Python

    try:
        yield send
    finally:
        signal.set_wakeup_fd(old_fd)
        os.close(r)
        os.close(w)
        release.set()
        thread.join()


@pytest.fixture
def sigterm_calls() -> Iterator[list[int]]:
    calls: list[int] = []

    def handler(signum: int, frame: FrameType | None) -> None:
        del frame
        calls.append(signum)
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield calls
    finally:
        signal.signal(signal.SIGTERM, previous)


def test_signal_to_another_thread_waits_for_the_renames(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, other_thread: Callable[[], None], sigterm_calls: list[int]
) -> None:
    """Before: ``pthread_sigmask`` held the signal for the main thread only, and the handler ran between two renames."""
    outdir = tmp_path / "out"
    real_replace = os.replace

    def replace_then_signal(src: Any, dst: Any) -> None:
        real_replace(src, dst)
        if Path(src).name == "a":
            other_thread()

    def stage_and_commit() -> None:
        with atomic.staged_folder(outdir) as staging:
            for name in ("a", "b", "c"):
                (staging / name).write_text(name)
            monkeypatch.setattr(os, "replace", replace_then_signal)

    with pytest.raises(KeyboardInterrupt):
        stage_and_commit()
    assert sigterm_calls == [signal.SIGTERM]  # handled once, after the renames
    assert sorted(p.name for p in outdir.iterdir()) == ["a", "b", "c"]  # all moved, no staging folder left


def test_signal_during_the_clean_up_does_not_stop_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, other_thread: Callable[[], None], sigterm_calls: list[int]
) -> None:
    """A second signal while the staging folder is removed (after a first one stopped the run) leaves nothing."""
    outdir = tmp_path / "new" / "out"
    real_rmtree = shutil.rmtree

    def rmtree_signalled(path: Any, *args: Any, **kwargs: Any) -> None:
        if not sigterm_calls:
            other_thread()
            for _ in range(1000):  # bytecodes: before the fix the handler ran here and the rmtree never did
                pass
        real_rmtree(path, *args, **kwargs)

    monkeypatch.setattr(shutil, "rmtree", rmtree_signalled)

    def interrupted_run() -> None:
        with atomic.staged_folder(outdir) as staging:
            (staging / "a").write_text("a")
            raise KeyboardInterrupt  # the first signal, during the run

    with pytest.raises(KeyboardInterrupt):
        interrupted_run()
    assert sigterm_calls == [signal.SIGTERM]
    assert not (tmp_path / "new").exists()


def test_table_file_joins_its_thread_and_closes_when_the_join_is_interrupted(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    schema = pa.schema([("x", pa.float64())])
    table_file = _TableFile(tmp_path / "t.parquet", schema, 10, "zstd")
    table_file.append(pa.table({"x": [1.0] * 25}))  # two row groups handed to the thread
    shutdown = table_file._thread.shutdown
    calls: list[bool] = []

    def interrupted_once(*, wait: bool = True) -> None:
        calls.append(wait)
        if len(calls) == 1:
            raise KeyboardInterrupt
        shutdown(wait=wait)

    monkeypatch.setattr(table_file._thread, "shutdown", interrupted_once)
    with pytest.raises(KeyboardInterrupt):
        table_file.close()
    assert calls == [True, True]  # joined again after the interruption
    assert not table_file.writer.is_open
