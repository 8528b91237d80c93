"""Metrics: Fences against the grid they came from and against ground truth (pure functions)."""

from fencesctl.metrics.grid import GridMetrics, fences_nbytes, grid_metrics, grid_nbytes, rasterise_free_space
from fencesctl.metrics.thresholds import METRIC_KEYS, Threshold, failed, parse_fail_if, parse_fail_ifs
from fencesctl.metrics.truth import TruthMetrics, truth_metrics

__all__ = [
    "METRIC_KEYS",
    "GridMetrics",
    "Threshold",
    "TruthMetrics",
    "failed",
    "fences_nbytes",
    "grid_metrics",
    "grid_nbytes",
    "parse_fail_if",
    "parse_fail_ifs",
    "rasterise_free_space",
    "truth_metrics",
]
