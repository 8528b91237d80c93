"""MCAP messages written on the writer thread: the same bytes, errors raised, nothing half-written."""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.writer import Writer

from fencesctl.core import Fences, GridSpec, StampedPose
from fencesctl.io import fences_mcap, foxglove
from fencesctl.io.fences_mcap import FencesMcapWriter, read_fences_mcap
from fencesctl.testing import assert_fences_equal, sample_fences


def _sets(n: int) -> list[Any]:
    # a new source (so a new channel, registered mid-stream) every few sets
    return [sample_fences(stamp_ns=10**9 + i, source=f"s{min(i // 7, 4)}") for i in range(n)]


def _write(path: Path, sets: list[Any]) -> None:
    spec = GridSpec(0.0, 0.0, 0.5, 4, 6, "map")
    with FencesMcapWriter(path, chunk_size=2048) as out:
        for i, fences in enumerate(sets):
            out.write(fences)
            if i % 11 == 5:
                out.write_grid(np.full(spec.shape, 0.25), spec, stamp_ns=fences.stamp_ns)
            if i % 4 == 0:
                out.write_poses([StampedPose(fences.stamp_ns, "odom", "base_link", 0.1 * i, 0.0, 0.0)])


@pytest.mark.parametrize("batch", [1, 3, 1000])
def test_files_equal_direct_writes_whatever_the_batch(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, batch: int
) -> None:
    sets = _sets(40)
    monkeypatch.setattr(fences_mcap, "_BATCH_MESSAGES", batch)
    _write(tmp_path / "threaded.mcap", sets)
    # the reference: every message handed to the mcap writer on the caller's thread, at once
    monkeypatch.setattr(fences_mcap._McapFile, "add", _direct_add)
    _write(tmp_path / "direct.mcap", sets)
    for name in ("threaded.mcap", "threaded.foxglove.mcap"):
        assert (tmp_path / name).read_bytes() == (tmp_path / name.replace("threaded", "direct")).read_bytes()
    back = list(read_fences_mcap(tmp_path / "threaded.mcap"))
    assert len(back) == len(sets)
    for got, want in zip(back, sets, strict=True):
        assert_fences_equal(got, want)


def _direct_add(self: Any, channel_id: int, stamp_ns: int, data: bytes | Fences) -> None:
    if isinstance(data, Fences):  # a set's view, encoded on its own: the reference of the batched encoding
        data = foxglove.scene_update(data)
    self.writer.add_message(
        channel_id=channel_id, log_time=stamp_ns, publish_time=stamp_ns, data=data, sequence=self.messages
    )
    self.messages += 1


@pytest.mark.parametrize("fail_at", [1, 20, 90, 140])  # of 145 messages
def test_an_error_on_the_writer_thread_is_raised_and_leaves_no_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, fail_at: int
) -> None:
    monkeypatch.setattr(fences_mcap, "_BATCH_MESSAGES", 8)
    count = [0]
    threads: set[str] = set()
    real = Writer.add_message

    def flaky(self: Writer, *args: Any, **kwargs: Any) -> None:
        count[0] += 1
        threads.add(threading.current_thread().name)
        if count[0] == fail_at:
            msg = "disk full"
            raise OSError(msg)
        real(self, *args, **kwargs)

    monkeypatch.setattr(Writer, "add_message", flaky)
    with pytest.raises(OSError, match="disk full"):
        _write(tmp_path / "out.mcap", _sets(60))
    assert sorted(p.name for p in tmp_path.iterdir()) == []
    if fail_at > 1:  # by then batches have gone to the writer thread
        assert any(name.startswith("fencesctl-mcap") for name in threads)


def test_an_interrupted_join_waits_for_the_thread_then_raises(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Ctrl-C while the writer thread still writes: the stream is closed and removed only after it is done."""
    monkeypatch.setattr(fences_mcap, "_BATCH_MESSAGES", 4)
    release = threading.Event()
    finished: list[bool] = []
    real = Writer.add_message

    def slow(self: Writer, *args: Any, **kwargs: Any) -> None:
        if threading.current_thread().name.startswith("fencesctl-mcap"):
            release.wait(5.0)
        real(self, *args, **kwargs)
        finished.append(True)

    monkeypatch.setattr(Writer, "add_message", slow)
    shutdown = ThreadPoolExecutor.shutdown
    interrupts = {"n": 0}

    def interrupted_shutdown(self: Any, wait: bool = True, **kwargs: Any) -> None:
        if interrupts["n"] == 0:
            interrupts["n"] += 1
            release.set()
            raise KeyboardInterrupt
        shutdown(self, wait=wait, **kwargs)

    monkeypatch.setattr(ThreadPoolExecutor, "shutdown", interrupted_shutdown)
    with pytest.raises(KeyboardInterrupt):
        _interrupted_after(tmp_path / "out.mcap", _sets(6))
    assert release.is_set()
    assert len(finished) == 4  # the batch in flight was written out before the stream closed
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def _interrupted_after(path: Path, sets: list[Any]) -> None:
    with FencesMcapWriter(path, foxglove=False) as out:
        for fences in sets:
            out.write(fences)
        raise KeyboardInterrupt
