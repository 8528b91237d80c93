"""The batch report: one row per log in ``batch.parquet``, the same plus totals in ``batch.json``.

Columns of ``batch.parquet`` (schema version :data:`BATCH_SCHEMA_VERSION`, stored with the
config hash in the file's key-value metadata), in this order:

- identity: ``name`` (the output folder under OUTROOT), ``path`` (resolved log path),
  ``format`` (``mcap``, ``ros1``, ``ros2-sqlite3``, ``ros2-mcap``), ``size_bytes``, ``duration_s``;
- outcome: ``status`` (``ok`` | ``failed`` | ``skipped``: resumed, its numbers from the run that
  made the folder), ``error`` (one line, failed logs only), ``fail_if`` (the ``--fail-if``
  conditions this log missed, ``; ``-separated), ``metrics_unavailable`` (metric names that
  could not be computed, e.g. ``truth`` for a log without ground truth) and ``metrics_note``
  (why);
- counts: ``pose_source``, ``topics_used``, ``readings``, ``readings_converted``,
  ``readings_skipped``, ``free_polygons``, ``obstacle_polylines``, ``vertices``,
  ``observed_cells``, ``extractions``;
- seconds: ``seconds_<stage>`` as in ``summary.json`` (``seconds_total`` is the whole ``run``),
  ``seconds_metrics``, ``seconds_task`` (the task, resume check and rename included);
- every key of every requested metric (float64; null where the metric was not computed, NaN
  where it was computed but is undefined, as ``fencesctl metrics`` reports it).

Strings are ``string``, counts ``int64``, everything else ``float64``; a missing value is null.
``batch.json`` holds the rows (NaN written as ``null``), ``totals``, the violations and the
effective config's hash.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from fencesctl import __version__
from fencesctl.core.errors import OutputError
from fencesctl.io.atomic import atomic_path
from fencesctl.metrics.thresholds import Threshold, failed
from fencesctl.pipeline.batch_metrics import BATCH_METRICS, metric_keys
from fencesctl.pipeline.batch_task import STATUS_FAILED, STATUS_OK, STATUS_SKIPPED

BATCH_SCHEMA_VERSION = 1
PARQUET_FILE = "batch.parquet"
JSON_FILE = "batch.json"

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_THRESHOLD = 3

_HEAD_STRINGS = ("name", "path", "format")
_HEAD_INTS = ("size_bytes",)
_HEAD_FLOATS = ("duration_s",)
_OUTCOME = ("status", "error", "fail_if", "metrics_unavailable", "metrics_note")
_COUNT_STRINGS = ("pose_source",)
_COUNTS = (
    "topics_used",
    "readings",
    "readings_converted",
    "readings_skipped",
    "free_polygons",
    "obstacle_polylines",
    "vertices",
    "observed_cells",
    "extractions",
)
_TAIL_SECONDS = ("seconds_metrics", "seconds_task")
COUNT_KEYS: tuple[str, ...] = ("duration_s", *_COUNTS)
"""Per-log numbers ``--fail-if`` may test besides the metrics (e.g. ``readings_skipped>0``)."""


@dataclass
class Violation:
    """One ``--fail-if`` condition missed by one log."""

    name: str
    path: str
    line: str


@dataclass
class BatchReport:
    """Rows and totals of a finished batch.

    Attributes:
        rows: one per log, in the batch's log order.
        metrics: the requested metric names.
        thresholds: the ``--fail-if`` conditions.
        config_hash: the effective config's hash.
        extra: discovery facts for the totals (ignored files, empty patterns, executor).
    """

    rows: list[dict[str, Any]]
    metrics: tuple[str, ...]
    thresholds: tuple[Threshold, ...]
    config_hash: str
    extra: dict[str, Any] = field(default_factory=dict)
    violations: list[Violation] = field(default_factory=list)
    not_evaluated: int = 0

    def __post_init__(self) -> None:
        self._evaluate()

    def _evaluate(self) -> None:
        """Check every threshold on every log that has numbers (ok or skipped)."""
        owner = {key: name for name in reversed(self.metrics) for key in BATCH_METRICS[name].keys}
        for row in self.rows:
            lines: list[str] = []
            if row.get("status") in (STATUS_OK, STATUS_SKIPPED):
                unavailable = set(filter(None, str(row.get("metrics_unavailable") or "").split(",")))
                for t in self.thresholds:
                    if owner.get(t.key) in unavailable:
                        self.not_evaluated += 1  # e.g. no ground truth: reported, not a failure
                        continue
                    value = row.get(t.key)
                    lines += failed({} if value is None else {t.key: float(value)}, [t])
            row["fail_if"] = "; ".join(lines) or None
            self.violations += [Violation(str(row["name"]), str(row["path"]), line) for line in lines]

    @property
    def exit_code(self) -> int:
        """1 if any log failed, else 3 if any threshold was missed, else 0."""
        if any(r.get("status") == STATUS_FAILED for r in self.rows):
            return EXIT_FAILED
        return EXIT_THRESHOLD if self.violations else EXIT_OK

    def seconds_columns(self) -> list[str]:
        """``seconds_<stage>`` columns present in any row, sorted, ``seconds_total`` last."""
        keys = {k for r in self.rows for k in r if k.startswith("seconds_") and k not in _TAIL_SECONDS}
        return sorted(keys, key=lambda k: (k == "seconds_total", k))

    def columns(self) -> list[tuple[str, pa.DataType]]:
        """The Parquet columns, in order, with their types."""
        cols: list[tuple[str, pa.DataType]] = [(k, pa.string()) for k in _HEAD_STRINGS]
        cols += [(k, pa.int64()) for k in _HEAD_INTS]
        cols += [(k, pa.float64()) for k in _HEAD_FLOATS]
        cols += [(k, pa.string()) for k in _OUTCOME]
        cols += [(k, pa.string()) for k in _COUNT_STRINGS]
        cols += [(k, pa.int64()) for k in _COUNTS]
        cols += [(k, pa.float64()) for k in (*self.seconds_columns(), *_TAIL_SECONDS)]
        cols += [(k, pa.float64()) for k in metric_keys(self.metrics)]
        return cols

    def totals(self) -> dict[str, Any]:
        """Counts over the batch: logs by status, metrics unavailable by reason, violations."""
        status = Counter(str(r.get("status")) for r in self.rows)
        unavailable: Counter[str] = Counter()
        reasons: Counter[str] = Counter()
        for r in self.rows:
            for name in filter(None, str(r.get("metrics_unavailable") or "").split(",")):
                unavailable[name] += 1
            for note in filter(None, str(r.get("metrics_note") or "").split("; ")):
                name, _, why = note.partition(": ")
                # The reason without the log's path, so that logs with the same reason add up.
                reasons[f"{name}: {why.removeprefix(str(r.get('path')) + ': ')}"] += 1
        done = [r for r in self.rows if r.get("status") == STATUS_OK]
        return {
            "logs": len(self.rows),
            "ok": status.get(STATUS_OK, 0),
            "failed": status.get(STATUS_FAILED, 0),
            "skipped": status.get(STATUS_SKIPPED, 0),
            "logs_missing_thresholds": len({v.name for v in self.violations}),
            "threshold_violations": len(self.violations),
            "thresholds_not_evaluated": self.not_evaluated,
            "metrics_unavailable": dict(sorted(unavailable.items())),
            "metrics_unavailable_reasons": dict(reasons.most_common()),
            "size_bytes": sum(int(r.get("size_bytes") or 0) for r in self.rows),
            "duration_s": round(sum(float(r.get("duration_s") or 0.0) for r in self.rows), 3),
            "seconds_run_ok_logs": round(sum(float(r.get("seconds_total") or 0.0) for r in done), 3),
            **self.extra,
        }

    def table(self) -> pa.Table:
        """The rows as an Arrow table of :meth:`columns`."""
        arrays = []
        names = []
        for key, dtype in self.columns():
            values = [_cell(r.get(key), dtype) for r in self.rows]
            arrays.append(pa.array(values, type=dtype))
            names.append(key)
        meta = {
            "fencesctl.batch_schema_version": str(BATCH_SCHEMA_VERSION),
            "fencesctl.config_hash": self.config_hash,
            "fencesctl.version": __version__,
        }
        return pa.Table.from_arrays(arrays, names=names).replace_schema_metadata(meta)

    def to_dict(self) -> dict[str, Any]:
        """``batch.json``: config hash, metrics, thresholds, totals, violations, rows."""
        cols = [k for k, _ in self.columns()]
        return {
            "fencesctl": __version__,
            "batch_schema_version": BATCH_SCHEMA_VERSION,
            "config_hash": self.config_hash,
            "metrics": list(self.metrics),
            "fail_if": [t.expr for t in self.thresholds],
            "exit_code": self.exit_code,
            "totals": self.totals(),
            "violations": [{"name": v.name, "path": v.path, "violation": v.line} for v in self.violations],
            "logs": [{k: _json_value(r.get(k)) for k in cols} for r in self.rows],
        }


def _cell(value: Any, dtype: pa.DataType) -> Any:
    if value is None:
        return None
    if pa.types.is_string(dtype):
        return str(value)
    if pa.types.is_int64(dtype):
        return int(value)
    return float(value)


def _json_value(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return value


def write_report(outroot: Path, report: BatchReport) -> tuple[Path, Path]:
    """Write ``batch.parquet`` and ``batch.json`` into ``outroot``, each atomically.

    Raises:
        OutputError: if either cannot be written.
    """
    parquet_path, json_path = outroot / PARQUET_FILE, outroot / JSON_FILE
    try:
        with atomic_path(parquet_path) as tmp:
            pq.write_table(report.table(), tmp)
        with atomic_path(json_path) as tmp:
            tmp.write_text(json.dumps(report.to_dict(), indent=2, allow_nan=False) + "\n", encoding="utf-8")
    except OSError as err:
        msg = f"{outroot}: cannot write the batch report: {err}"
        raise OutputError(msg) from err
    return parquet_path, json_path


def order_rows(rows: Iterable[dict[str, Any]], names: Sequence[str]) -> list[dict[str, Any]]:
    """Rows in the batch's log order (executors finish in any order)."""
    rank = {n: i for i, n in enumerate(names)}
    return sorted(rows, key=lambda r: rank.get(str(r["name"]), len(rank)))
