"""Metrics of a stage's output folder: against ground truth, or against its own grid."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from fencesctl.core.errors import LogReadError
from fencesctl.core.fences import Fences
from fencesctl.fusion.logodds import expit
from fencesctl.io.fences_files import read_fences
from fencesctl.io.fences_mcap import FUSED_SOURCE
from fencesctl.io.grid_files import read_grid
from fencesctl.io.ground_truth import read_ground_truth
from fencesctl.metrics import grid_metrics, truth_metrics
from fencesctl.pipeline.config import PipelineConfig
from fencesctl.pipeline.stages import GRID_FILE


def latest_fused(outdir: Path) -> Fences:
    """The last fused set of an output folder (``run`` or ``extract`` output).

    Raises:
        LogReadError: if the folder holds no fused Fences.
    """
    last: Fences | None = None
    for fences in read_fences(outdir, [FUSED_SOURCE]):
        last = fences
    if last is None:
        msg = f"{outdir}: no fused Fences (source 'fused'); run 'fencesctl run' or 'fencesctl extract' first"
        raise LogReadError(msg)
    return last


def _grid_cells(outdir: Path) -> int | None:
    path = outdir / GRID_FILE
    if not path.exists():
        return None
    _, spec, _, _ = read_grid(path)
    return spec.rows * spec.cols  # the dense grid, as a map message carries it


def truth_report(outdir: Path, truth_log: Path, *, tolerance_m: float = 0.2) -> dict[str, Any]:
    """:func:`~fencesctl.metrics.truth_metrics` of the latest fused set of ``outdir``."""
    fused = latest_fused(outdir)
    truth = read_ground_truth(truth_log)
    result = truth_metrics(fused, truth, tolerance_m=tolerance_m, grid_cells=_grid_cells(outdir))
    return {"outdir": str(outdir), "truth": str(truth_log), "world": truth.world, **result.as_dict()}


def grid_report(outdir: Path, config: PipelineConfig, grid_path: Path | None = None) -> dict[str, Any]:
    """:func:`~fencesctl.metrics.grid_metrics` of the latest fused set against the grid it came from."""
    fused = latest_fused(outdir)
    path = grid_path or outdir / GRID_FILE
    if path.is_dir():
        path = path / GRID_FILE
    logodds, spec, observed, _ = read_grid(path)
    prob = expit(logodds).astype(np.float32)
    result = grid_metrics(
        fused,
        prob,
        spec,
        p_free=config.extraction.p_free,
        p_occupied=config.extraction.p_occupied,
        observed=observed,
    )
    return {"outdir": str(outdir), "grid": str(path), **result.as_dict()}
