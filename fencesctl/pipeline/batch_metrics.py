"""The metrics ``fencesctl batch --metrics NAME`` can compute per log: one table, name -> function.

Each entry scores one log's output folder and returns a flat ``{key: float}``; the keys it can
report are listed up front, so that ``batch.parquet`` has the same columns whichever logs
succeed and ``--fail-if`` can name an unknown key before anything runs. Adding a metric (e.g.
``hits``) is one more :class:`BatchMetric` in :data:`BATCH_METRICS`.

Metrics reuse :mod:`fencesctl.pipeline.metrics_stage`: the numbers are those ``fencesctl
metrics truth|grid`` print. Keys shared by several metrics (``fences_bytes``, ``grid_bytes``,
``size_ratio``) mean the same quantity everywhere and share one column.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from fencesctl.core.errors import PipelineConfigError
from fencesctl.metrics.grid import GridMetrics
from fencesctl.metrics.hits import HITS_KEYS
from fencesctl.metrics.truth import TruthMetrics
from fencesctl.pipeline import metrics_stage
from fencesctl.pipeline.config import PipelineConfig

MetricFn = Callable[[Path, Path, PipelineConfig], dict[str, float]]
"""``(out_dir, log_path, config) -> {key: value}``; raises a FencesError when it cannot score the log."""


@dataclass(frozen=True)
class BatchMetric:
    """One ``--metrics`` choice.

    Attributes:
        name: the choice on the command line.
        keys: every key the function may report (the report's columns), in report order.
        fn: the function.
        help: one line for ``--help``.
    """

    name: str
    keys: tuple[str, ...]
    fn: MetricFn
    help: str


def numbers(report: dict[str, Any], keys: Iterable[str]) -> dict[str, float]:
    """The numeric entries of a metrics report that belong to ``keys``, as floats."""
    out: dict[str, float] = {}
    for key in keys:
        value = report.get(key)
        if isinstance(value, int | float):
            out[key] = float(value)
    return out


_TRUTH_KEYS = tuple(f.name for f in fields(TruthMetrics))
_GRID_KEYS = tuple(f.name for f in fields(GridMetrics))


def _truth(out_dir: Path, log_path: Path, config: PipelineConfig) -> dict[str, float]:
    # Ground truth is the log itself: simulated logs carry /ground_truth; other logs raise
    # LogReadError ("no ground truth: ..."), which batch records as the metric's reason.
    return numbers(metrics_stage.truth_report(out_dir, log_path), _TRUTH_KEYS)


def _grid(out_dir: Path, log_path: Path, config: PipelineConfig) -> dict[str, float]:
    return numbers(metrics_stage.grid_report(out_dir, config), _GRID_KEYS)


def _hits(out_dir: Path, log_path: Path, config: PipelineConfig) -> dict[str, float]:
    return numbers(metrics_stage.hits_report(out_dir, log_path, config), HITS_KEYS)


BATCH_METRICS: dict[str, BatchMetric] = {
    m.name: m
    for m in (
        BatchMetric("truth", _TRUTH_KEYS, _truth, "fused Fences vs the log's own /ground_truth (simulated logs)"),
        BatchMetric("grid", _GRID_KEYS, _grid, "fused Fences vs the grid they came from"),
        BatchMetric("hits", HITS_KEYS, _hits, "the log's own LiDAR returns vs the fused free space (any log)"),
    )
}
"""Every metric ``batch`` knows, by name."""


def metric_keys(names: Iterable[str]) -> tuple[str, ...]:
    """The report columns of the metrics ``names``, each key once, in table order."""
    keys: dict[str, None] = {}
    for name in names:
        keys.update(dict.fromkeys(BATCH_METRICS[name].keys))
    return tuple(keys)


def check_metric_names(names: Iterable[str]) -> tuple[str, ...]:
    """Validate ``--metrics`` choices (each once, in the order given).

    Raises:
        PipelineConfigError: for a name not in :data:`BATCH_METRICS`.
    """
    out: list[str] = []
    for name in names:
        if name not in BATCH_METRICS:
            msg = f"--metrics {name!r}: unknown metric; available: {', '.join(sorted(BATCH_METRICS))}"
            raise PipelineConfigError(msg)
        if name not in out:
            out.append(name)
    return tuple(out)
