"""One log of a batch: ``run`` into a staging folder, score it, rename it into place.

:func:`run_log_task` is what every executor runs (in-process, a process pool, a Dask worker):
a pure function of a picklable :class:`LogTask`, returning a :class:`LogResult` whose
``row`` is one row of ``batch.parquet``. It never raises for a bad log: a failure is a row
with ``status = 'failed'`` and one ``error`` line.

**Atomic per log.** ``run`` writes into ``OUTROOT/.<name>.part/``; only when it and the metrics
have finished is that folder renamed to ``OUTROOT/<name>/``, so the folder appears complete
or not at all. On any error or interruption the staging folder is removed.

**Resume stamps.** After the rename, ``OUTROOT/.fencesctl-batch/<name>.json`` records the
log's identity (size and modification time; for a ROS 2 bag folder the sum of its files' sizes
and their latest modification time), the config hash, the fencesctl version and the row. A
later task for the same log is *skipped* (its row is taken from the stamp, its status
``skipped``) when all of them match and ``OUTROOT/<name>/summary.json`` exists; metrics the
stamp lacks are computed on the existing folder. The stamp is removed before a folder is
replaced and written only after the rename, so a stamp never vouches for a folder it did not
see complete. The output folder itself holds exactly what ``run`` writes.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import time
import traceback
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from fencesctl import __version__
from fencesctl.core.errors import FencesError
from fencesctl.io.reader import detect_format
from fencesctl.pipeline import stages
from fencesctl.pipeline.batch_metrics import BATCH_METRICS
from fencesctl.pipeline.config import PipelineConfig, parse_config

STAMP_DIR = ".fencesctl-batch"
STAMP_VERSION = 1
STATUS_OK = "ok"
STATUS_FAILED = "failed"
STATUS_SKIPPED = "skipped"


def config_hash(config: PipelineConfig) -> str:
    """SHA-256 (hex) of the effective configuration, every default filled in, as canonical JSON.

    ``run.parallel`` is left out: it says how a run uses the cores, not what it writes (the
    files are the same byte for byte), so turning it does not make a batch run its logs again.
    """
    data = config.to_dict()
    data["run"] = {k: v for k, v in data["run"].items() if k != "parallel"}
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def log_identity(path: Path) -> tuple[int, int]:
    """``(size_bytes, mtime_ns)`` of a log file, or summed / latest over a ROS 2 bag folder's files.

    Raises:
        OSError: if the log cannot be stat'ed.
    """
    if not path.is_dir():
        st = path.stat()
        return st.st_size, st.st_mtime_ns
    size, mtime = 0, path.stat().st_mtime_ns
    for sub in sorted(path.rglob("*")):
        if sub.is_file():
            st = sub.stat()
            size += st.st_size
            mtime = max(mtime, st.st_mtime_ns)
    return size, mtime


@dataclass(frozen=True)
class LogTask:
    """Everything a worker needs to process one log (picklable).

    Attributes:
        log: the log's resolved path (file or ROS 2 bag folder).
        name: its output folder name under ``outroot``.
        outroot: the batch's output root (must be visible to the worker).
        config_data: the effective pipeline as plain data (``PipelineConfig.to_dict()``; the
            config objects hold read-only mappings that do not pickle).
        config_hash: :func:`config_hash` of the config.
        metrics: names in :data:`~fencesctl.pipeline.batch_metrics.BATCH_METRICS` to compute.
        resume: skip the log when its stamp matches.
    """

    log: Path
    name: str
    outroot: Path
    config_data: dict[str, Any]
    config_hash: str
    metrics: tuple[str, ...] = ()
    resume: bool = True

    @property
    def config(self) -> PipelineConfig:
        """The pipeline, validated again from :attr:`config_data`."""
        return parse_config(self.config_data, origin="batch task")

    @property
    def target(self) -> Path:
        """The log's output folder."""
        return self.outroot / self.name

    @property
    def staging(self) -> Path:
        """Where ``run`` writes before the rename (hidden, beside the target)."""
        return self.outroot / f".{self.name}.part"

    @property
    def stamp(self) -> Path:
        """The log's resume stamp."""
        return self.outroot / STAMP_DIR / f"{self.name}.json"


@dataclass
class LogResult:
    """What a task returns.

    Attributes:
        row: one row of ``batch.parquet`` (plain JSON-able scalars).
        traceback: the traceback of an unexpected exception, for ``--debug``.
    """

    row: dict[str, Any]
    traceback: str | None = None

    @property
    def status(self) -> str:
        """``ok``, ``failed`` or ``skipped``."""
        return str(self.row["status"])


@dataclass
class _Metrics:
    values: dict[str, float] = field(default_factory=dict)
    done: list[str] = field(default_factory=list)
    notes: dict[str, str] = field(default_factory=dict)
    seconds: float = 0.0


def _one_line(err: BaseException) -> str:
    lines = str(err).strip().splitlines()
    return lines[0] if lines else type(err).__name__


def one_process_unless_asked(config: PipelineConfig) -> PipelineConfig:
    """``config`` with ``run.parallel: auto`` made ``false``: a batch task runs each log in one process.

    The batch's own workers use the cores; and a worker that has run earlier logs has started
    the thread pools of OpenCV and Arrow, after which forking a producer is not safe. An
    explicit ``true`` is kept.
    """
    if config.run.parallel == "auto":
        return replace(config, run=replace(config.run, parallel=False))
    return config


def _compute_metrics(task: LogTask, config: PipelineConfig, folder: Path, names: list[str], acc: _Metrics) -> None:
    """Score ``folder``; a metric that cannot be computed leaves its columns null and a reason."""
    start = time.perf_counter()
    for name in names:
        try:
            acc.values.update(BATCH_METRICS[name].fn(folder, task.log, config))
            acc.notes.pop(name, None)
        except FencesError as err:
            acc.notes[name] = _one_line(err)
        acc.done.append(name)
    acc.seconds += time.perf_counter() - start


def _counts(summary: dict[str, Any]) -> dict[str, Any]:
    topics = summary.get("topics", {}).values()
    fused = summary["fused"]
    return {
        "pose_source": summary.get("poses", {}).get("source"),
        "topics_used": len(summary.get("topics", {})),
        "readings": sum(int(t["messages"]) for t in topics),
        "readings_converted": int(summary["sets_converted"]),
        "readings_skipped": sum(int(n) for t in topics for n in t["skipped"].values()),
        "free_polygons": int(fused["free_polygons"]),
        "obstacle_polylines": int(fused["obstacle_polylines"]),
        "vertices": int(fused["vertices"]),
        "observed_cells": int(summary["grid"]["observed_cells"]),
        "extractions": int(summary["extractions"]),
    }


def _stage_seconds(summary: dict[str, Any]) -> dict[str, float]:
    return {f"seconds_{k}": float(v) for k, v in summary.get("seconds", {}).items()}


def _read_stamp(task: LogTask) -> dict[str, Any] | None:
    try:
        data = json.loads(task.stamp.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _write_stamp(task: LogTask, size: int, mtime_ns: int, row: dict[str, Any], metrics: _Metrics) -> None:
    stamp = {
        "stamp_version": STAMP_VERSION,
        "log": str(task.log),
        "size_bytes": size,
        "mtime_ns": mtime_ns,
        "config_hash": task.config_hash,
        "fencesctl": __version__,
        "metrics_done": sorted(set(metrics.done)),
        "metric_values": metrics.values,
        "metric_notes": metrics.notes,
        "row": row,
    }
    task.stamp.parent.mkdir(parents=True, exist_ok=True)
    tmp = task.stamp.with_name(f".{task.stamp.name}.part")
    tmp.write_text(json.dumps(stamp, indent=1, default=str) + "\n", encoding="utf-8")
    os.replace(tmp, task.stamp)


def _finish_row(row: dict[str, Any], metrics: _Metrics, task: LogTask) -> dict[str, Any]:
    row = dict(row)
    for name in task.metrics:
        for key in BATCH_METRICS[name].keys:
            row[key] = metrics.values.get(key)
    notes = [f"{n}: {metrics.notes[n]}" for n in task.metrics if n in metrics.notes]
    row["metrics_note"] = "; ".join(notes) or None
    row["metrics_unavailable"] = ",".join(n for n in task.metrics if n in metrics.notes) or None
    row["seconds_metrics"] = round(metrics.seconds, 4)
    return row


def _resumed(task: LogTask, size: int, mtime_ns: int, start: float) -> LogResult | None:
    stamp = _read_stamp(task)
    if stamp is None or not (task.target / stages.SUMMARY_FILE).is_file():
        return None
    same = (
        stamp.get("stamp_version") == STAMP_VERSION
        and stamp.get("log") == str(task.log)
        and stamp.get("size_bytes") == size
        and stamp.get("mtime_ns") == mtime_ns
        and stamp.get("config_hash") == task.config_hash
        and stamp.get("fencesctl") == __version__
        and isinstance(stamp.get("row"), dict)
    )
    if not same:
        return None
    metrics = _Metrics(
        values={k: float(v) for k, v in dict(stamp.get("metric_values", {})).items()},
        done=list(stamp.get("metrics_done", [])),
        notes=dict(stamp.get("metric_notes", {})),
    )
    missing = [n for n in task.metrics if n not in metrics.done]
    if missing:
        _compute_metrics(task, task.config, task.target, missing, metrics)
        _write_stamp(task, size, mtime_ns, stamp["row"], metrics)
    row = _finish_row(stamp["row"], metrics, task)
    row["status"] = STATUS_SKIPPED
    row["seconds_task"] = round(time.perf_counter() - start, 4)
    return LogResult(row)


def _is_replaceable(folder: Path) -> bool:
    """Only an earlier output (``summary.json`` inside) or an empty folder is replaced."""
    if not folder.exists():
        return True
    if not folder.is_dir():
        return False
    return (folder / stages.SUMMARY_FILE).is_file() or not any(folder.iterdir())


def remove_staging(task: LogTask) -> None:
    """Remove the task's staging folder, if any (after an interruption)."""
    shutil.rmtree(task.staging, ignore_errors=True)


def run_log_task(task: LogTask) -> LogResult:
    """Process one log: resume check, ``run`` in staging, metrics, rename, stamp.

    Never raises for a bad log or a failing stage (the row says why); only an interruption
    (KeyboardInterrupt, SystemExit) propagates, after the staging folder is removed.
    """
    start = time.perf_counter()
    row: dict[str, Any] = {"name": task.name, "path": str(task.log), "status": STATUS_FAILED, "error": None}
    tb: str | None = None
    try:
        size, mtime_ns = log_identity(task.log)
        row["size_bytes"] = size
        if task.resume:
            resumed = _resumed(task, size, mtime_ns, start)
            if resumed is not None:
                return resumed
        if not _is_replaceable(task.target):
            msg = f"{task.target}: exists and is not a fencesctl output folder (no summary.json); not replacing it"
            raise FencesError(msg)
        remove_staging(task)
        with contextlib.suppress(FencesError):
            row["format"] = detect_format(task.log)  # the magic bytes, so that failed rows say it too
        config = task.config
        summary = stages.run(task.log, task.staging, one_process_unless_asked(config))
        row["format"] = summary.get("format")
        row["duration_s"] = summary.get("duration_s")
        row.update(_counts(summary))
        row.update(_stage_seconds(summary))
        metrics = _Metrics()
        _compute_metrics(task, config, task.staging, list(task.metrics), metrics)
        row["status"] = STATUS_OK
        base = dict(row)  # the stamp keeps the metrics apart, so a resumed batch may ask for others
        row = _finish_row(row, metrics, task)
        task.stamp.unlink(missing_ok=True)
        if task.target.exists():
            shutil.rmtree(task.target)
        os.replace(task.staging, task.target)
        _write_stamp(task, size, mtime_ns, base, metrics)
    except (FencesError, OSError) as err:
        line = _one_line(err)
        # The line names the log, whichever layer raised (a config error names only the key).
        row = {**row, "status": STATUS_FAILED, "error": line if str(task.log) in line else f"{task.log}: {line}"}
    except Exception as err:  # a bug met by one log must not stop the batch; --debug shows it
        row = {
            **row,
            "status": STATUS_FAILED,
            "error": f"{task.log}: internal error: {type(err).__name__}: {_one_line(err)}",
        }
        tb = traceback.format_exc()
    finally:
        remove_staging(task)
    if row["status"] == STATUS_FAILED:
        with contextlib.suppress(OSError):
            task.stamp.unlink(missing_ok=True)
    row["seconds_task"] = round(time.perf_counter() - start, 4)
    return LogResult(row, tb)
