"""The pipeline's stages wired to files: convert, fuse, extract, and the one-pass run.

Every stage writes the same names into its output folder (``fences.mcap``,
``vertices.parquet``, ``contours.parquet``; grids as ``grid.npz`` + ``grid.mcap``), with the
``source`` of each Fences set telling sensor sets from ``fused`` ones, so the output of any
stage is read the same way by the next one.

Every stage stages its files in a hidden folder inside the output folder and moves them in
only when it succeeded (:func:`~fencesctl.io.atomic.staged_folder`): a failure, Ctrl-C or
SIGTERM leaves the output folder as it was. ``replace=False`` refuses to replace files of an
earlier run (the command line's default; ``--force`` sets it).

**Nothing usable** (:class:`~fencesctl.core.errors.NothingUsableError`, exit code 4, nothing
written) is one documented outcome for ``convert`` and ``run`` alike: no reading of the log
became a sensor Fences set with a vertex (no reading topic, every reading skipped, or every
set empty; the message gives the counts per topic and skip reason). ``fuse`` says the same when
its sensor sets observe no grid cell, ``extract`` when its grid has no observed cell.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from fencesctl import __version__
from fencesctl.coarsening import cdr_nbytes
from fencesctl.core.config import to_mapping
from fencesctl.core.errors import FencesError, FencesValidationError, NothingUsableError
from fencesctl.core.fences import NO_PARENT, ContourClass, Fences
from fencesctl.core.grid import GridSpec
from fencesctl.core.readings import StampedPose
from fencesctl.extraction.extractor import extract_fences
from fencesctl.fusion.batch import BATCH_SETS, FuseOptions, SetFuseError
from fencesctl.fusion.logodds import expit
from fencesctl.fusion.tiled_grid import TiledGrid
from fencesctl.io.atomic import atomic_path, staged_folder
from fencesctl.io.fences_files import (
    CONTOURS_FILE,
    FOXGLOVE_FILE,
    MCAP_FILE,
    VERTICES_FILE,
    FencesOutputs,
    read_fences,
)
from fencesctl.io.fences_mcap import FUSED_SOURCE, FencesMcapWriter
from fencesctl.io.grid_files import read_grid, write_grid
from fencesctl.io.png import write_png
from fencesctl.io.reader import open_log
from fencesctl.metrics import fences_nbytes, grid_nbytes
from fencesctl.pipeline import producer
from fencesctl.pipeline.coarsen_stage import coarsen_set
from fencesctl.pipeline.config import PipelineConfig, VisibilityConfig
from fencesctl.pipeline.run_sink import PeriodicExtraction, SensorWriter, fences_outputs
from fencesctl.pipeline.sensor_stage import SensorStage, StageClock, TopicPlan
from fencesctl.render.grid import render_grid

Progress = Callable[[int], None]
"""Called with the number of items just processed."""
Total = Callable[[int], None]
"""Called once, before the first item, with the number of items to expect."""

GRID_FILE = "grid.npz"
GRID_MCAP = "grid.mcap"
GRID_PNG = "grid.png"
FENCES_PNG = "fences.png"
SUMMARY_FILE = "summary.json"


def output_names(command: str, config: PipelineConfig) -> list[str]:
    """The file names ``command`` (convert | fuse | extract | run) writes into its output folder."""
    o = config.outputs
    fences = ([MCAP_FILE] + ([FOXGLOVE_FILE] if o.foxglove else []) if o.mcap else []) + (
        [VERTICES_FILE, CONTOURS_FILE] if o.parquet else []
    )
    grid = [GRID_FILE] + ([GRID_MCAP] if o.mcap else []) + ([GRID_PNG] if o.png else [])
    names = {
        "convert": [*fences, SUMMARY_FILE],
        "fuse": grid,
        "extract": [*fences, *([FENCES_PNG] if o.png else [])],
        "run": [*fences, *grid, *([FENCES_PNG] if o.png else []), SUMMARY_FILE],
    }
    return names[command]


def fences_input_files(path: Path) -> list[Path]:
    """The files :func:`~fencesctl.io.fences_files.read_fences` reads for ``path`` (for the path guard)."""
    if path.is_dir():
        if (path / MCAP_FILE).is_file():
            return [path / MCAP_FILE]
        if (path / VERTICES_FILE).exists() or (path / CONTOURS_FILE).exists():
            return [path / VERTICES_FILE, path / CONTOURS_FILE]
    return [path]


def grid_input_file(path: Path) -> Path:
    """The grid file read for ``path`` (a folder means its ``grid.npz``)."""
    return path / GRID_FILE if path.is_dir() else path


def _noop(_: int) -> None:
    return None


def _nothing_converted(log_path: Path, plans: Sequence[TopicPlan], stage_summary: dict[str, Any]) -> NothingUsableError:
    """The one line for a log none of whose readings became a non-empty sensor Fences set.

    ``plans`` and ``stage_summary`` are the sensor stage's (:class:`SensorStage`).
    """
    if not plans:
        return NothingUsableError(
            f"{log_path}: no LiDAR or ultrasonic topic to convert (see 'fencesctl info {log_path}')"
        )
    parts = []
    for topic, t in stage_summary["topics"].items():
        skipped = ", ".join(f"{reason} {n}" for reason, n in t["skipped"].items())
        empty = t["converted"]
        invalid = t["model_counts"].get("invalid_beams", 0)
        sets = f"{empty} empty sets" + (f", {invalid} invalid beams (NaN or out of limits)" if invalid else "")
        detail = "; ".join(x for x in (f"skipped {skipped}" if skipped else "", sets if empty else "") if x)
        parts.append(f"{topic} {t['messages']} messages ({detail or 'none read'})")
    return NothingUsableError(f"{log_path}: no reading gave Fences with a vertex: {'; '.join(parts)}")


def _require_observed(state: FusedState, what: str) -> None:
    if state.spec.rows == 0 or state.spec.cols == 0 or not state.observed.any():
        msg = f"{what}: no grid cell was observed (every set is empty), so there is no grid to write"
        raise NothingUsableError(msg)


def _outputs(outdir: Path, config: PipelineConfig, *, sensor_tables: bool = True) -> FencesOutputs:
    return fences_outputs(outdir, config, sensor_tables=sensor_tables)


@dataclass(frozen=True)
class FusionPlan:
    """Grid layers and what each source's readings may change (see :class:`~fencesctl.pipeline.config.VisibilityConfig`)."""

    layers: tuple[str, ...]
    sources: dict[str, VisibilityConfig]
    note: str = ""

    @classmethod
    def for_sources(
        cls, config: PipelineConfig, models: dict[str, tuple[str | None, str]], note: str = ""
    ) -> FusionPlan:
        """Plan for ``{source: (topic, model)}``: one layer per obstacle class any sensor sees."""
        vis = {source: config.visibility(topic, model) for source, (topic, model) in models.items()}
        classes = sorted({c for v in vis.values() if v.sees for c in v.sees})
        return cls(tuple(classes) or ("all",), vis, note)

    def fuse(self, grid: TiledGrid, fences: Fences) -> int:
        """Fuse one set with its source's visibility (unknown sources: every layer, marking and clearing)."""
        return grid.fuse(fences, **asdict(self.options(fences.source)))

    def options(self, source: str) -> FuseOptions:
        """What a set of ``source`` may change in the grid (unknown sources: every layer, marking and clearing)."""
        v = self.sources.get(source)
        if v is None:
            return FuseOptions()
        return FuseOptions(sees=v.sees, clears=v.clears, marks=v.marks, explains_away=bool(v.explains_away))

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary of the plan."""
        out: dict[str, Any] = {
            "layers": list(self.layers),
            "sources": {s: to_mapping(v) for s, v in sorted(self.sources.items())},
        }
        if self.note:
            out["note"] = self.note
        return out


class _Batches:
    """Sets waiting to be fused in one compiled batch (:meth:`TiledGrid.fuse_many`), in log order."""

    def __init__(self, grid: TiledGrid, plan: FusionPlan, where: str) -> None:
        self.grid = grid
        self.plan = plan
        self.where = where
        self.items: list[tuple[Fences, FuseOptions]] = []

    def add(self, fences: Fences) -> None:
        self.items.append((fences, self.plan.options(fences.source)))
        if len(self.items) >= BATCH_SETS:
            self.fuse()

    def fuse(self) -> None:
        """Fuse what waits (before the grid is read)."""
        items, self.items = self.items, []
        try:
            self.grid.fuse_many(items)
        except SetFuseError as err:
            msg = f"{self.where} {err.source!r}: cannot fuse: {err}"
            raise FencesError(msg) from err
        except FencesError as err:  # e.g. a set too large for the memory budget (its message names the set)
            msg = f"{self.where.rsplit(': ', 1)[0]}: cannot fuse: {err}"
            raise FencesError(msg) from err


def _plan_from_stage(stage: SensorStage, config: PipelineConfig) -> FusionPlan:
    return FusionPlan.for_sources(config, {p.source: (p.topic, p.model) for p in stage.plans})


def _plan_from_folder(fences_path: Path, config: PipelineConfig) -> FusionPlan:
    """The plan of the ``convert`` run that wrote ``fences_path`` (its ``summary.json`` names each source's model)."""
    folder = fences_path if fences_path.is_dir() else fences_path.parent
    try:
        summary = json.loads((folder / SUMMARY_FILE).read_text(encoding="utf-8"))
        models = {t["source"]: (topic, t["model"]) for topic, t in summary["topics"].items()}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return FusionPlan(("all",), {}, f"no usable {SUMMARY_FILE} beside the input: every source sees every layer")
    return FusionPlan.for_sources(config, models)


def _grid_for(path: Path, config: PipelineConfig, frame_id: str = "", layers: tuple[str, ...] = ("all",)) -> TiledGrid:
    try:
        return TiledGrid(config.grid.resolution_m, config.grid.tile_cells, frame_id, config.fusion, layers)
    except FencesError as err:
        msg = f"{path}: cannot make the grid: {err}"
        raise FencesError(msg) from err


@dataclass
class FusedState:
    """A dense snapshot of the tiled grid."""

    logodds: NDArray[np.float32]
    spec: GridSpec
    observed: NDArray[np.bool_]

    @property
    def probability(self) -> NDArray[np.float32]:
        """``P(occ)``, 0.5 where never observed."""
        return expit(self.logodds).astype(np.float32)


def _snapshot(grid: TiledGrid) -> FusedState:
    logodds, spec, observed = grid.to_dense()
    return FusedState(logodds, spec, observed)


def _write_grid_outputs(
    outdir: Path, state: FusedState, config: PipelineConfig, stamp_ns: int, meta: dict[str, Any]
) -> None:
    write_grid(outdir / GRID_FILE, state.logodds, state.spec, state.observed, meta)
    if config.outputs.mcap:
        with FencesMcapWriter(outdir / GRID_MCAP, foxglove=False) as writer:
            writer.write_grid(state.probability, state.spec, stamp_ns=stamp_ns, observed=state.observed)
    if config.outputs.png:
        write_png(outdir / GRID_PNG, render_grid(state.probability, state.spec, observed=state.observed))


def _write_summary(outdir: Path, summary: dict[str, Any]) -> None:
    with atomic_path(outdir / SUMMARY_FILE) as tmp:
        tmp.write_text(json.dumps(summary, indent=2, default=str) + "\n", encoding="utf-8")


def convert(
    log_path: Path,
    outdir: Path,
    config: PipelineConfig,
    progress: Progress = _noop,
    total: Total = _noop,
    *,
    recover: bool = False,
    replace: bool = True,
) -> dict[str, Any]:
    """Every reading of ``log_path`` -> sensor Fences in ``outdir``; returns the summary.

    ``recover``: read a truncated MCAP file up to the cut (see :func:`open_log`).

    Raises:
        NothingUsableError: no reading gave a set with a vertex (nothing is written).
    """
    start = time.perf_counter()
    clock = StageClock()
    n_sets = 0
    nbytes = 0
    non_empty = 0
    with open_log(log_path, recover=recover) as log, staged_folder(outdir, replace=replace) as staging:
        stage = SensorStage(log, config)
        total(stage.expected_readings)
        with _outputs(staging, config) as out:
            writer = SensorWriter(out, config, every_set=True)
            for fences, base in _stage_sets(stage):
                t = time.perf_counter()
                writer.write(fences, base)
                clock.add("write", t)
                n_sets += 1
                non_empty += fences.n_vertices > 0
                nbytes += fences_nbytes(fences)
                progress(1)
            if non_empty == 0:
                raise _nothing_converted(log_path, stage.plans, stage.summary())
            t = time.perf_counter()
        clock.add("write", t)  # closing flushes and renames
        written = [str(outdir / p.name) for p in out.paths]
        summary = stage.summary()
        summary["seconds"] = {**summary["seconds"], **clock.as_dict(), "total": round(time.perf_counter() - start, 4)}
        summary["sets_written"] = n_sets
        summary["fences_bytes"] = nbytes
        summary["outputs"] = written
        _write_summary(staging, summary)
    return summary


def fuse(
    fences_path: Path, outdir: Path, config: PipelineConfig, progress: Progress = _noop, *, replace: bool = True
) -> dict[str, Any]:
    """Sensor Fences (convert's output) -> grid files in ``outdir``; returns the summary.

    Raises:
        NothingUsableError: no sensor set, or none observes a grid cell (nothing is written).
    """
    start = time.perf_counter()
    plan = _plan_from_folder(fences_path, config)
    grid = _grid_for(fences_path, config, layers=plan.layers)
    sources: dict[str, int] = {}
    skipped_fused = 0
    last_stamp = 0
    batches = _Batches(grid, plan, f"{fences_path}: source")
    for fences in read_fences(fences_path):
        if fences.source == FUSED_SOURCE:
            skipped_fused += 1
            continue
        batches.add(fences)
        sources[fences.source] = sources.get(fences.source, 0) + 1
        last_stamp = max(last_stamp, fences.stamp_ns)
        progress(1)
    batches.fuse()
    if grid.n_fused - skipped_fused <= 0 and not sources:
        msg = f"{fences_path}: no sensor Fences to fuse (only {skipped_fused} fused sets)"
        raise NothingUsableError(msg)
    grid.flush()
    fuse_s = time.perf_counter() - start
    state = _snapshot(grid)
    _require_observed(state, f"{fences_path}: {sum(sources.values())} sensor sets")
    meta = {"fencesctl": __version__, "sources": sources, "stamp_ns": last_stamp, "fusion": to_mapping(config.fusion)}
    with staged_folder(outdir, replace=replace) as staging:
        _write_grid_outputs(staging, state, config, last_stamp, meta)
    return {
        "input": str(fences_path),
        "sets_fused": sum(sources.values()),
        "sources": sources,
        "fused_sets_ignored": skipped_fused,
        "fusion": plan.as_dict(),
        "repeat_views_skipped": dict(sorted(grid.repeat_views.items())),
        "grid": _grid_summary(grid, state),
        "seconds": {"fuse": round(fuse_s, 4), "total": round(time.perf_counter() - start, 4)},
    }


def _grid_summary(grid: TiledGrid, state: FusedState) -> dict[str, Any]:
    return {
        "frame_id": state.spec.frame_id,
        "resolution_m": state.spec.resolution_m,
        "shape": list(state.spec.shape),
        "origin_m": [state.spec.origin_x_m, state.spec.origin_y_m],
        "tiles": grid.n_tiles,
        "tile_bytes": grid.nbytes,
        "observed_cells": int(state.observed.sum()),
        "cells_updated": grid.cells_updated_total,
        "echoes_explained": grid.echoes_explained,
        "beyond_first_echo_cleared": grid.beyond_cleared,
        "grid_bytes": grid_nbytes(state.spec.shape),  # dense float32, as a map message carries it
    }


def _extract(state: FusedState, config: PipelineConfig, stamp_ns: int) -> tuple[Fences, int]:
    """The fused set of ``state`` (coarsened with ``outputs.coarsen``) and its fine set's message bytes."""
    fused = extract_fences(state.probability, state.spec, config.extraction, observed=state.observed, stamp_ns=stamp_ns)
    fine_bytes = cdr_nbytes(fused)
    if config.outputs.coarsen.enabled:  # outputs.coarsen: the coarse set replaces the fine one
        fused = coarsen_set(fused, config.outputs.coarsen).fences
    return fused, fine_bytes


def _fences_picture(state: FusedState, fused: Fences, config: PipelineConfig, outdir: Path) -> None:
    if config.outputs.png:
        write_png(outdir / FENCES_PNG, render_grid(state.probability, state.spec, fused, observed=state.observed))


def _fused_summary(fused: Fences) -> dict[str, Any]:
    free = int(np.count_nonzero((fused.contour_class == ContourClass.FREE_SPACE) & (fused.parent_id == NO_PARENT)))
    holes = int(np.count_nonzero(fused.parent_id != NO_PARENT))
    return {
        "contours": fused.n_contours,
        "free_polygons": free,
        "free_polygon_holes": holes,
        "obstacle_polylines": int(np.count_nonzero(fused.contour_class == ContourClass.OBSTACLE)),
        "vertices": fused.n_vertices,
        "fences_bytes": fences_nbytes(fused),
    }


def _coarsen_summary(config: PipelineConfig, fused: Fences, fine_bytes: int) -> dict[str, Any]:
    """What ``outputs.coarsen`` did to the last fused set (message bytes before and after)."""
    return {**to_mapping(config.outputs.coarsen), "fine_message_bytes": fine_bytes, "message_bytes": cdr_nbytes(fused)}


def extract(grid_path: Path, outdir: Path, config: PipelineConfig, *, replace: bool = True) -> dict[str, Any]:
    """A grid file (fuse's output) -> fused Fences and a picture in ``outdir``.

    Raises:
        NothingUsableError: the grid has no observed cell (nothing is written).
    """
    start = time.perf_counter()
    path = grid_path / GRID_FILE if grid_path.is_dir() else grid_path
    logodds, spec, observed, meta = read_grid(path)
    if observed is None:
        observed = np.ones(spec.shape, dtype=bool)
    state = FusedState(logodds, spec, observed)
    _require_observed(state, str(path))
    stamp = int(meta.get("stamp_ns", 0)) if isinstance(meta.get("stamp_ns", 0), int) else 0
    with staged_folder(outdir, replace=replace) as staging, _outputs(staging, config) as out:
        try:
            fused, fine_bytes = _extract(state, config, stamp)
            out.write(fused)
            _fences_picture(state, fused, config, staging)
        except FencesValidationError as err:
            msg = f"{path}: {err}"
            raise FencesValidationError(msg) from err
    grid_bytes = grid_nbytes(spec.shape)
    return {
        "grid": str(path),
        "method": config.extraction.method,
        "fused": _fused_summary(fused),
        **({"coarsen": _coarsen_summary(config, fused, fine_bytes)} if config.outputs.coarsen.enabled else {}),
        "grid_bytes": grid_bytes,
        "seconds": {"total": round(time.perf_counter() - start, 4)},
    }


def run(
    log_path: Path,
    outdir: Path,
    config: PipelineConfig,
    progress: Progress = _noop,
    total: Total = _noop,
    *,
    recover: bool = False,
    replace: bool = True,
) -> dict[str, Any]:
    """Convert -> fuse -> extract in one streaming pass; writes everything and ``summary.json``.

    ``recover``: read a truncated MCAP file up to the cut (see :func:`open_log`). Where
    ``run.parallel`` asks for it (:func:`~fencesctl.pipeline.producer.wanted`) on a machine with
    two or more cores, the sensor side runs in a second process
    (:mod:`fencesctl.pipeline.producer`); the files are the same byte for byte.

    Raises:
        NothingUsableError: no reading gave a set with a vertex, or no grid cell was observed
            (nothing is written).
    """
    if producer.wanted(config.run.parallel):
        return _run_parallel(log_path, outdir, config, progress, total, recover=recover, replace=replace)
    return _run_sequential(log_path, outdir, config, progress, total, recover=recover, replace=replace)


@dataclass
class _Counts:
    """What the run loop counts of the sensor sets it fuses."""

    sets: int = 0
    non_empty: int = 0
    sensor_bytes: int = 0
    extractions: int = 0


class _FusedSink(Protocol):
    def __call__(self, fused: Fences | None) -> None: ...


def _fuse_stream(
    sets: Iterable[tuple[Fences, StampedPose | None]],
    grid: TiledGrid,
    batches: _Batches,
    config: PipelineConfig,
    clock: StageClock,
    progress: Progress,
    write_sensor: Callable[[Fences, StampedPose | None], None] | None,
    write_fused: _FusedSink,
) -> _Counts:
    """Fuse every set in log order, extracting the periodic sets as they fall due (``write_*``: where they go)."""
    counts = _Counts()
    periodic = PeriodicExtraction(config.run.extract_every_s)
    for fences, base in sets:
        due = periodic.before(fences.stamp_ns)
        if due is not None:
            t = time.perf_counter()
            batches.fuse()
            t = clock.add("fuse", t)
            snapshot = _snapshot(grid)
            fused = None
            if snapshot.observed.any():
                fused = _extract(snapshot, config, due)[0]
                counts.extractions += 1
            write_fused(fused)
            clock.add("extract", t)
        t = time.perf_counter()
        if write_sensor is not None:
            write_sensor(fences, base)
            t = clock.add("write", t)
        counts.sensor_bytes += fences_nbytes(fences)
        counts.sets += 1
        counts.non_empty += fences.n_vertices > 0
        batches.add(fences)
        clock.add("fuse", t)
        periodic.after(fences.stamp_ns)
        progress(1)
    return counts


def _stage_sets(stage: SensorStage) -> Iterator[tuple[Fences, StampedPose | None]]:
    for batch in stage.batches():
        yield from batch


def _run_sequential(
    log_path: Path,
    outdir: Path,
    config: PipelineConfig,
    progress: Progress,
    total: Total,
    *,
    recover: bool,
    replace: bool,
) -> dict[str, Any]:
    """:func:`run` in this process alone: read, model, fuse, extract and write one after the other."""
    start = time.perf_counter()
    clock = StageClock()
    with open_log(log_path, recover=recover) as log, staged_folder(outdir, replace=replace) as staging:
        duration_ns = log.duration_ns
        stage = SensorStage(log, config)
        total(stage.expected_readings)
        plan = _plan_from_stage(stage, config)
        grid = _grid_for(log_path, config, stage.frame_id or "", plan.layers)
        with _outputs(staging, config, sensor_tables=config.outputs.sensor_tables) as out:
            writer = SensorWriter(out, config)

            def write_fused(fused: Fences | None) -> None:
                if fused is not None:
                    out.write(fused)

            batches = _Batches(grid, plan, f"{log_path}: topic")
            counts = _fuse_stream(_stage_sets(stage), grid, batches, config, clock, progress, writer.write, write_fused)
            if counts.non_empty == 0:
                raise _nothing_converted(log_path, stage.plans, stage.summary())
            state, t = _fuse_the_rest(grid, batches, clock, f"{log_path}: {counts.sets} sensor sets")
            last = stage.last_stamp_ns or 0
            # a periodic set still due is at the last stamp (due <= last, and nothing came later):
            # the final set is that set, written once
            fused, fine_bytes = _extract(state, config, last)
            out.write(fused)
            _fences_picture(state, fused, config, staging)
            counts.extractions += 1
            t = clock.add("extract", t)
            if config.outputs.mcap:
                out.write_grid(state.probability, state.spec, stamp_ns=last, observed=state.observed)
            t = time.perf_counter()
        clock.add("write", t)
        t = time.perf_counter()
        _write_grid_outputs(staging, state, config, last, _grid_meta(log_path, last, config))
        clock.add("write", t)
        summary = _run_summary(stage.summary(), grid, state, plan, fused, fine_bytes, config, duration_ns, counts)
        _finish_summary(summary, clock, start, processes=1)
        _write_summary(staging, summary)
    return summary


def _fuse_the_rest(grid: TiledGrid, batches: _Batches, clock: StageClock, what: str) -> tuple[FusedState, float]:
    """Fuse what is batched and held, then the grid's state; ``what`` names the sets if nothing was observed.

    Returns the state and the time the fusion ended (where the extraction's seconds start).
    """
    t = time.perf_counter()
    batches.fuse()
    grid.flush()
    t = clock.add("fuse", t)
    state = _snapshot(grid)
    _require_observed(state, what)
    return state, t


def _grid_meta(log_path: Path, stamp_ns: int, config: PipelineConfig) -> dict[str, Any]:
    """What ``grid.npz`` records of the run that made it."""
    return {"fencesctl": __version__, "log": str(log_path), "stamp_ns": stamp_ns, "fusion": to_mapping(config.fusion)}


def _finish_summary(summary: dict[str, Any], clock: StageClock, start: float, *, processes: int) -> None:
    """Seconds per stage and in all, and how many processes ran (with 2, the stages' seconds overlap)."""
    summary["seconds"] = {**summary["seconds"], **clock.as_dict(), "total": round(time.perf_counter() - start, 4)}
    summary["processes"] = processes


def _run_parallel(
    log_path: Path,
    outdir: Path,
    config: PipelineConfig,
    progress: Progress,
    total: Total,
    *,
    recover: bool,
    replace: bool,
) -> dict[str, Any]:
    """:func:`run` on two cores: the sensor side and its files in a producer process, fusion here.

    Seconds per stage are each process's own: ``read_decode``, ``poses``, ``models`` and most of
    ``write`` (the Fences files) are the producer's and overlap ``fuse`` and ``extract``, so
    they add up to more than ``total``.
    """
    start = time.perf_counter()
    clock = StageClock()
    with producer.Producer(log_path, config, recover=recover) as remote:
        started = remote.started()
        total(started.expected_readings)
        plan = FusionPlan.for_sources(config, {p.source: (p.topic, p.model) for p in started.plans})
        with staged_folder(outdir, replace=replace) as staging:
            grid = _grid_for(log_path, config, started.frame_id or "", plan.layers)
            remote.open(staging)
            batches = _Batches(grid, plan, f"{log_path}: topic")
            sets = ((fences, None) for fences in remote.sets())
            counts = _fuse_stream(sets, grid, batches, config, clock, progress, None, remote.fused)
            ended = remote.ended
            if ended is None:  # the stream ended without the producer's summary
                msg = f"{log_path}: the producer process ended its sets without a summary"
                raise FencesError(msg)
            if counts.non_empty == 0:
                raise _nothing_converted(log_path, started.plans, ended.summary)
            state, t = _fuse_the_rest(grid, batches, clock, f"{log_path}: {counts.sets} sensor sets")
            last = ended.last_stamp_ns or 0
            fused, fine_bytes = _extract(state, config, last)
            remote.final(fused, state.probability, state.spec, state.observed, last)
            _fences_picture(state, fused, config, staging)
            counts.extractions += 1
            t = clock.add("extract", t)
            _write_grid_outputs(staging, state, config, last, _grid_meta(log_path, last, config))
            clock.add("write", t)
            closed = remote.closed()
            for name, seconds in closed.seconds.items():
                clock.seconds[name] = clock.seconds.get(name, 0.0) + seconds
            summary = _run_summary(
                ended.summary, grid, state, plan, fused, fine_bytes, config, started.duration_ns, counts
            )
            _finish_summary(summary, clock, start, processes=2)
            _write_summary(staging, summary)
    return summary


def _run_summary(
    stage_summary: dict[str, Any],
    grid: TiledGrid,
    state: FusedState,
    plan: FusionPlan,
    fused: Fences,
    fine_bytes: int,
    config: PipelineConfig,
    duration_ns: int,
    counts: _Counts,
) -> dict[str, Any]:
    summary = dict(stage_summary)
    grid_info = _grid_summary(grid, state)
    summary.update(
        {
            "fencesctl": __version__,
            "duration_s": round(duration_ns / 1e9, 6),
            "sets_converted": counts.sets,
            "sensor_fences_bytes": counts.sensor_bytes,
            "extractions": counts.extractions,
            "extraction_method": config.extraction.method,
            "fusion": plan.as_dict(),
            "repeat_views_skipped": dict(sorted(grid.repeat_views.items())),
            "fused": _fused_summary(fused),
            **({"coarsen": _coarsen_summary(config, fused, fine_bytes)} if config.outputs.coarsen.enabled else {}),
            "grid": grid_info,
            "bytes": {
                "fused_fences": fences_nbytes(fused),
                "grid_dense_float32": grid_info["grid_bytes"],
                "ratio_grid_to_fences": round(grid_info["grid_bytes"] / max(1, fences_nbytes(fused)), 2),
            },
        }
    )
    return summary
