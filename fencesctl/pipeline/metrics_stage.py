"""Metrics of a stage's output folder: against ground truth, or against its own grid."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fencesctl.core.errors import LogReadError
from fencesctl.core.fences import Fences
from fencesctl.core.readings import BeamStatus, LaserScanReading, UltrasonicReading
from fencesctl.core.transforms import SE2
from fencesctl.fusion.logodds import expit
from fencesctl.io.decode import iter_readings
from fencesctl.io.fences_files import read_fences
from fencesctl.io.fences_mcap import FUSED_SOURCE
from fencesctl.io.grid_files import read_grid
from fencesctl.io.ground_truth import read_ground_truth
from fencesctl.io.reader import open_log
from fencesctl.metrics import grid_metrics, truth_metrics
from fencesctl.metrics.hits import HitsAccumulator
from fencesctl.pipeline.config import PipelineConfig
from fencesctl.pipeline.sensor_stage import SensorStage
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


_HITS_CHUNK = 256
"""Readings whose points are placed with one batched pose lookup (bounds memory per chunk)."""


def _sensor_points(reading: LaserScanReading | UltrasonicReading) -> NDArray[np.float64]:
    """Return positions of a reading in its sensor frame: LiDAR hits; echoes on the sensor axis."""
    if isinstance(reading, LaserScanReading):
        hit = reading.status == BeamStatus.HIT
        r = reading.ranges_m[hit]
        a = reading.angles_rad[hit]
        return np.column_stack([r * np.cos(a), r * np.sin(a)])
    e = reading.echoes_m
    return np.column_stack([e, np.zeros_like(e)])


def hits_report(outdir: Path, log_path: Path, config: PipelineConfig, *, tol_m: float = 0.25) -> dict[str, Any]:
    """The log's own returns against the latest fused set of ``outdir`` (:mod:`fencesctl.metrics.hits`).

    Readings are placed with the same pose source, mounts and topic plan as ``run`` with
    ``config`` would use, so the check scores the map against the evidence it was built from.

    Raises:
        LogReadError: the folder holds no fused set, or the log has no poses.
    """
    fused = latest_fused(outdir)
    acc = HitsAccumulator(fused, tol_m)
    with open_log(log_path) as log:
        stage = SensorStage(log, config)
        resolver = stage.resolver
        if resolver is None:
            msg = f"{log_path}: no poses, so returns cannot be placed in the fused frame {fused.frame_id!r}"
            raise LogReadError(msg)
        if fused.frame_id and resolver.fixed_frame != fused.frame_id:
            msg = f"{log_path}: poses are in {resolver.fixed_frame!r}, the fused Fences in {fused.frame_id!r}"
            raise LogReadError(msg)
        chunk: list[LaserScanReading | UltrasonicReading] = []

        def flush() -> None:
            by_frame: dict[str, list[int]] = {}
            for i, reading in enumerate(chunk):
                by_frame.setdefault(reading.frame_id, []).append(i)
            for frame, members in by_frame.items():
                poses, _, valid, _ = resolver.sensor_and_base_poses(frame, [chunk[i].stamp_ns for i in members])
                for i, pose, ok in zip(members, poses, valid, strict=True):
                    if not ok:
                        continue
                    reading = chunk[i]
                    local = _sensor_points(reading)
                    world = SE2(float(pose[0]), float(pose[1]), float(pose[2])).apply(local)
                    if isinstance(reading, LaserScanReading):
                        acc.add_lidar(stage.sources[reading.topic], world)
                    else:
                        acc.add_echoes(world[:1])  # the first echo: the nearest reflector in the lobe
            chunk.clear()

        for reading in iter_readings(log, [p.topic for p in stage.plans]):
            if isinstance(reading, LaserScanReading | UltrasonicReading):
                chunk.append(reading)
            if len(chunk) >= _HITS_CHUNK:
                flush()
        flush()
    return {"outdir": str(outdir), "log": str(log_path), **acc.result()}
