"""``run`` on two cores: the sensor side (read, poses, sensor models, sensor outputs) in a second process.

The main process fuses, extracts and writes the grid files; a producer process forked at the
start reads the log, places the readings and runs the sensor models
(:class:`~fencesctl.pipeline.sensor_stage.SensorStage`), sends each batch of sensor Fences to
the main process and writes the Fences files (``fences.mcap``, the Foxglove views, the Parquet
tables) into the run's staging folder. Both sides decide from the sets' stamps alone when a
periodic fused set is due (:class:`~fencesctl.pipeline.run_sink.PeriodicExtraction`): the
producer keeps the sets that follow a due set until the main process has sent it back, so
every file gets the calls of the one-process run in the same order and is byte-identical to it.

Flow control and memory: at most :data:`QUEUE_BATCHES` batches wait between the processes,
so the producer runs at most that far ahead of fusion, and the sets it holds for a periodic
fused set are bounded by the same count.

Failures: an error of the producer (a bad log, a bad reading, a full disk) is sent in the stream
where it happened and raised by the main process when fusion reaches it, with the producer's own
exception (so the command line prints the same one line with the same exit code as the
one-process run). Ctrl-C is the main process's: the producer ignores SIGINT; when the main
process fails or is interrupted it kills the producer and waits for it before the staging
folder (and with it whatever the producer had half written) is removed.
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import queue
import resource
import signal
import time
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fencesctl.core.errors import FencesError
from fencesctl.core.fences import Fences
from fencesctl.core.grid import GridSpec
from fencesctl.io.reader import open_log
from fencesctl.pipeline.config import PipelineConfig
from fencesctl.pipeline.run_sink import PeriodicExtraction, SensorWriter, fences_outputs
from fencesctl.pipeline.sensor_stage import SensorStage, StageClock, TopicPlan

QUEUE_BATCHES = 3
"""Batches of sensor sets (:data:`~fencesctl.pipeline.sensor_stage.BATCH_READINGS` readings) in flight to fusion."""

_POLL_S = 0.5
"""How often a waiting main process checks that the producer is still alive, seconds."""


def wanted(setting: bool | str) -> bool:
    """Whether ``run`` starts a producer for ``run.parallel`` = ``setting`` (``true``, ``false``, ``auto``).

    ``auto`` asks for one only where it was measured to help: a core idle as the run starts,
    that is the one-minute load average below the usable cores less one half (on 2 cores,
    below 1.5). With the other core busy, the producer's own CPU (numba and the sets' transfer)
    made the run slower, not faster (README, "Two processes").
    """
    if setting is False or not available():
        return False
    if setting is True:
        return True
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):  # no load average on this system: do not guess
        return False
    return load < _usable_cores() - 0.5


def _usable_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def available() -> bool:
    """Whether a producer process can help: two or more cores for this process and ``fork``.

    ``fork`` starts the producer without importing anything again (``spawn`` would pay the
    imports, about 3 s, in every run). A daemonic process (a Dask worker, say) may not start
    one, and is given its core by its pool anyway.
    """
    if multiprocessing.current_process().daemon:
        return False
    return _usable_cores() >= 2 and "fork" in multiprocessing.get_all_start_methods()


@dataclass(frozen=True)
class Started:
    """What the main process needs before the first set: the topics, the grid's frame and the counts."""

    plans: list[TopicPlan]
    frame_id: str | None
    expected_readings: int
    duration_ns: int


@dataclass(frozen=True)
class Ended:
    """The sensor stage after its last set: its summary (counts, warnings, seconds) and the last stamp."""

    summary: dict[str, Any]
    last_stamp_ns: int | None


@dataclass(frozen=True)
class Closed:
    """The producer's Fences files are complete in the staging folder."""

    seconds: dict[str, float]
    max_rss_mb: float


@dataclass(frozen=True)
class _Final:
    fused: Fences
    probability: NDArray[np.float32]
    spec: GridSpec
    observed: NDArray[np.bool_]
    stamp_ns: int
    write_grid: bool


_FUSED_DUE = object()
"""Placeholder in the producer's write queue for a periodic fused set the main process will send."""


def _portable(err: BaseException) -> BaseException:
    """``err`` if it survives pickling, else a :class:`FencesError` with its message (the one line stays)."""
    try:
        pickle.loads(pickle.dumps(err))  # noqa: S301 - our own object, checked for the round trip
    except Exception:
        text = str(err) or type(err).__name__
        return FencesError(text) if isinstance(err, FencesError) else RuntimeError(f"{type(err).__name__}: {text}")
    return err


_VERTEX_COLUMNS = ("coords", "sigma_m", "existence", "label", "_vertex_contour")
_CONTOUR_COLUMNS = ("kind", "contour_class", "contour_id", "parent_id")


@dataclass(frozen=True)
class PackedSets:
    """A batch of sensor sets as pooled columns: one pickled array per field, not one object per set.

    Pickling each :class:`Fences` took 47 us and unpickling 29 us a set (street sets); the
    pooled columns cross the pipe as a dozen arrays, and :meth:`unpack` gives back sets equal
    field for field (views into the pooled arrays, read-only like every set's), without
    validating them again: they were validated where they were made.
    """

    vertices: list[int]
    contours: list[int]
    columns: dict[str, NDArray[Any]]
    offsets: NDArray[np.int64]
    scalars: list[tuple[int, str, str, tuple[float, float, float] | None]]

    @classmethod
    def pack(cls, sets: list[Fences]) -> PackedSets:
        """Pool the columns of ``sets``."""
        if not sets:
            return cls([], [], {}, np.zeros(0, dtype=np.int64), [])
        columns = {
            name: np.concatenate([getattr(f, name) for f in sets]) for name in (*_VERTEX_COLUMNS, *_CONTOUR_COLUMNS)
        }
        return cls(
            [f.coords.shape[0] for f in sets],
            [f.offsets.size - 1 for f in sets],
            columns,
            np.concatenate([f.offsets for f in sets]),
            [(f.stamp_ns, f.frame_id, f.source, f.viewpoint) for f in sets],
        )

    def unpack(self) -> list[Fences]:
        """The sets, in order."""
        for array in (*self.columns.values(), self.offsets):
            array.setflags(write=False)
        vertex_at = np.concatenate(([0], np.cumsum(self.vertices))).tolist()
        contour_at = np.concatenate(([0], np.cumsum(self.contours))).tolist()
        out: list[Fences] = []
        put = object.__setattr__
        columns = self.columns
        for i, (stamp_ns, frame_id, source, viewpoint) in enumerate(self.scalars):
            f = object.__new__(Fences)
            v0, v1, c0, c1 = vertex_at[i], vertex_at[i + 1], contour_at[i], contour_at[i + 1]
            for name in _VERTEX_COLUMNS:
                put(f, name, columns[name][v0:v1])
            for name in _CONTOUR_COLUMNS:
                put(f, name, columns[name][c0:c1])
            put(f, "offsets", self.offsets[c0 + i : c1 + i + 1])
            put(f, "stamp_ns", stamp_ns)
            put(f, "frame_id", frame_id)
            put(f, "source", source)
            put(f, "viewpoint", viewpoint)
            out.append(f)
        return out


class _ProducerSide:
    """The producer process's loop: sensor stage -> sets to the main process; sensor outputs in run order."""

    def __init__(self, events: Any, control: Any) -> None:
        self.events = events
        self.control = control
        self.results: deque[Any] = deque()

    def _take(self, *, block: bool) -> bool:
        """Move what the main process sent into ``results``; ``block``: wait for one message."""
        try:
            self.results.append(self.control.get() if block else self.control.get_nowait())
        except queue.Empty:
            return False
        return True

    def _write_pending(self, pending: deque[Any], writer: SensorWriter, *, block: bool) -> None:
        """Write the held sets up to the first periodic fused set not yet sent (``block``: wait for it)."""
        while pending:
            head = pending[0]
            if head is _FUSED_DUE:
                if not self.results and not self._take(block=block):
                    return
                fused = self.results.popleft()
                if fused is not None:
                    writer.out.write(fused)
            else:
                writer.write(*head)
            pending.popleft()

    def run(self, log_path: Path, config: PipelineConfig, *, recover: bool) -> None:
        clock = StageClock()
        with open_log(log_path, recover=recover) as log:
            stage = SensorStage(log, config)
            self.events.put(("start", Started(stage.plans, stage.frame_id, stage.expected_readings, log.duration_ns)))
            staging = self.control.get()
            with fences_outputs(staging, config, sensor_tables=config.outputs.sensor_tables) as out:
                writer = SensorWriter(out, config)
                periodic = PeriodicExtraction(config.run.extract_every_s)
                pending: deque[Any] = deque()
                for batch in stage.batches():
                    self.events.put(("sets", PackedSets.pack([f for f, _ in batch])))
                    t = time.perf_counter()
                    for fences, base in batch:
                        if periodic.before(fences.stamp_ns) is not None:
                            pending.append(_FUSED_DUE)
                        if writer.enabled:
                            pending.append((fences, base))
                        periodic.after(fences.stamp_ns)
                    while self._take(block=False):
                        pass
                    self._write_pending(pending, writer, block=False)
                    clock.add("write", t)
                self.events.put(("end", Ended(stage.summary(), stage.last_stamp_ns)))
                t = time.perf_counter()
                self._write_pending(pending, writer, block=True)
                clock.add("write", t)
                final = self.results.popleft() if self.results else self.control.get()
                t = time.perf_counter()
                out.write(final.fused)
                if final.write_grid:
                    out.write_grid(final.probability, final.spec, stamp_ns=final.stamp_ns, observed=final.observed)
            clock.add("write", t)  # closing flushes and renames
        rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB
        self.events.put(("closed", Closed(clock.as_dict(), rss_mb)))


def _produce(log_path: Path, config: PipelineConfig, recover: bool, events: Any, control: Any) -> None:
    """The producer process's body: every outcome is a message to the main process, never a traceback.

    SIGINT is ignored (Ctrl-C reaches the whole process group; the main process decides) and
    SIGTERM keeps its default action: a producer that is stopped leaves its temporary files
    in the staging folder, which the main process removes once the producer has gone.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        _ProducerSide(events, control).run(log_path, config, recover=recover)
    except BaseException as err:
        events.put(("error", _portable(err)))
    events.close()
    events.join_thread()


class Producer:
    """The main process's end of a producer process (a context manager: leaving it stops the producer).

    ::

        with Producer(log_path, config) as producer:
            started = producer.started()
            with staged_folder(outdir) as staging:
                producer.open(staging)
                for fences in producer.sets(): ...
                producer.final(...)
                closed = producer.closed()
    """

    def __init__(self, log_path: Path, config: PipelineConfig, *, recover: bool = False) -> None:
        self.log_path = log_path
        self.config = config
        self.recover = recover
        self.ended: Ended | None = None
        context = multiprocessing.get_context("fork")
        self._events: Any = context.Queue(QUEUE_BATCHES)
        self._control: Any = context.Queue()
        self._process = context.Process(
            target=_produce,
            args=(log_path, config, recover, self._events, self._control),
            name="fencesctl-producer",
            daemon=True,
        )

    def __enter__(self) -> Producer:
        self._process.start()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        process = self._process
        if exc_type is not None:
            process.kill()  # nothing it writes is kept: the caller removes the staging folder once it has gone
        while True:
            try:
                process.join()
                break
            except KeyboardInterrupt:  # a second Ctrl-C: the staging folder must outlive the producer
                process.kill()
        for q in (self._control, self._events):
            q.cancel_join_thread()
            q.close()

    def _next(self, want: str) -> Any:
        """The producer's next message, which must be ``want``; raises the producer's error if it sent one."""
        while True:
            try:
                kind, value = self._events.get(timeout=_POLL_S)
                break
            except queue.Empty:
                if not self._process.is_alive():
                    code = self._process.exitcode
                    msg = f"{self.log_path}: the producer process ended unexpectedly (exit code {code})"
                    raise FencesError(msg) from None
        if kind == "error":
            raise value
        if kind != want:
            msg = f"{self.log_path}: the producer process sent {kind!r} where {want!r} was due"
            raise FencesError(msg)
        return value

    def started(self) -> Started:
        """Wait until the producer has opened the log and planned its topics."""
        started: Started = self._next("start")
        return started

    def open(self, staging: Path) -> None:
        """Let the producer write its Fences files into ``staging``."""
        self._control.put(staging)

    def sets(self) -> Iterator[Fences]:
        """The sensor sets in log order; afterwards :attr:`ended` holds the stage's summary."""
        while True:
            try:
                kind, value = self._events.get(timeout=_POLL_S)
            except queue.Empty:
                if not self._process.is_alive():
                    code = self._process.exitcode
                    msg = f"{self.log_path}: the producer process ended unexpectedly (exit code {code})"
                    raise FencesError(msg) from None
                continue
            if kind == "sets":
                yield from value.unpack()
            elif kind == "end":
                self.ended = value
                return
            elif kind == "error":
                raise value
            else:
                msg = f"{self.log_path}: the producer process sent {kind!r} among the sets"
                raise FencesError(msg)

    def fused(self, fused: Fences | None) -> None:
        """The periodic fused set the producer waits for (``None``: nothing observed yet, nothing written)."""
        self._control.put(fused)

    def final(
        self,
        fused: Fences,
        probability: NDArray[np.float32],
        spec: GridSpec,
        observed: NDArray[np.bool_],
        stamp_ns: int,
    ) -> None:
        """The final fused set and the grid for ``fences.mcap``: the producer writes them and closes its files."""
        self._control.put(_Final(fused, probability, spec, observed, stamp_ns, self.config.outputs.mcap))

    def closed(self) -> Closed:
        """Wait until the producer's files are complete in the staging folder."""
        closed: Closed = self._next("closed")
        return closed


__all__ = ["QUEUE_BATCHES", "Closed", "Ended", "Producer", "Started", "available"]
