"""Coarsening of a stage's output folder, and the error-versus-bytes curve of its fused set.

* :func:`coarsen_set` applies an ``outputs.coarsen`` setting to one set (used by ``run`` too);
* :func:`coarsen_folder` reads every Fences set of an output folder (sensor or fused), coarsens
  each one and writes the same files (``fences.mcap``, Foxglove views, Parquet tables) into a
  new folder; grid files are copied so that ``metrics`` works on the result;
* :func:`coarsening_curve` sweeps byte budgets over the latest fused set and writes
  ``coarsening.parquet`` (one row per budget) and ``coarsening.png``.
"""

from __future__ import annotations

import json
import math
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from fencesctl.coarsening import (
    OBSTACLE_FACTOR,
    BudgetResult,
    Coarsening,
    cdr_nbytes,
    coarsen_detailed,
    coarsen_to_budget,
)
from fencesctl.coarsening.checks import Violations, check_coarsening
from fencesctl.coarsening.compare import compare_coarse
from fencesctl.core.errors import LogReadError, OutputError
from fencesctl.core.fences import Fences
from fencesctl.core.truth import GroundTruth
from fencesctl.io.atomic import atomic_path
from fencesctl.io.coarsening_table import write_curve_table
from fencesctl.io.fences_files import FencesOutputs, read_fences
from fencesctl.io.fences_mcap import FUSED_SOURCE
from fencesctl.io.grid_files import read_grid
from fencesctl.io.ground_truth import read_ground_truth
from fencesctl.io.png import write_png
from fencesctl.metrics import grid_nbytes, truth_metrics
from fencesctl.pipeline.config import CoarsenConfig

CURVE_TABLE = "coarsening.parquet"
CURVE_PNG = "coarsening.png"
GRID_FILES = ("grid.npz", "grid.mcap", "grid.png")
CURVE_TOLERANCES_M = (0.0, 0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.5, 1.0, 2.0, 5.0)
"""Tolerances the curve sweeps, metres."""
CURVE_BUDGET_SHARES = (0.5, 0.25)
"""Budgets (shares of the fine set's bytes) the curve adds as rows of their own."""
DEFAULT_OBSTACLE_FACTOR = OBSTACLE_FACTOR
"""Obstacle contours' tolerance as a multiple of the free-space one, unless told otherwise."""
BUS_BUDGET_BYTES = 64 * 1024
"""A bus budget per set (the paper's motivation): added to the curve when the fine set exceeds it."""


@dataclass(frozen=True, eq=False)
class CoarsenedSet:
    """One set after :func:`coarsen_set`."""

    fences: Fences
    base: Fences
    kept: NDArray[np.bool_]
    tolerance_m: float
    nbytes: int
    fine_nbytes: int
    met: bool
    obstacle_tolerance_m: float = 0.0


def coarsen_set(fences: Fences, config: CoarsenConfig) -> CoarsenedSet:
    """Coarsen one set to ``config.tolerance_m`` or to ``config.max_bytes`` (unchanged when both are off).

    Obstacle contours use ``config.obstacle_factor`` times the tolerance (:func:`~fencesctl.coarsening.coarsen`).
    """
    obstacle_factor = config.obstacle_factor
    fine_nbytes = cdr_nbytes(fences)
    if config.max_bytes is not None:
        r = coarsen_to_budget(fences, config.max_bytes, obstacle_factor=obstacle_factor)
        return CoarsenedSet(
            r.fences, r.base, r.kept, r.tolerance_m, r.nbytes, fine_nbytes, r.met, r.obstacle_tolerance_m
        )
    if config.tolerance_m is not None:
        c = coarsen_detailed(fences, config.tolerance_m, obstacle_factor=obstacle_factor)
        nbytes = cdr_nbytes(c.fences)
        return CoarsenedSet(
            c.fences, c.base, c.kept, config.tolerance_m, nbytes, fine_nbytes, True, c.obstacle_tolerance_m
        )
    return CoarsenedSet(fences, fences, np.ones(fences.n_vertices, dtype=bool), 0.0, fine_nbytes, fine_nbytes, True)


def _copy_grid_files(src: Path, dst: Path) -> list[str]:
    copied: list[str] = []
    if not src.is_dir():
        return copied
    for name in GRID_FILES:
        if (src / name).is_file():
            with atomic_path(dst / name) as tmp:
                shutil.copyfile(src / name, tmp)
            copied.append(name)
    return copied


def coarsen_folder(
    src: Path,
    dst: Path,
    config: CoarsenConfig,
    *,
    sources: Sequence[str] | None = None,
    check: bool = True,
    foxglove: bool = True,
    progress: Callable[[int], None] = lambda _: None,
) -> dict[str, Any]:
    """Coarsen every Fences set of ``src`` into ``dst`` (same files); returns the summary.

    Args:
        src: an output folder (or ``fences.mcap``) of any stage.
        dst: the folder to write; must not be ``src``.
        config: the tolerance or the byte budget (one of them), and the obstacle factor.
        sources: only sets of these sources (``None``: all).
        check: verify every set with :func:`~fencesctl.coarsening.checks.check_coarsening`.
        foxglove: also write the Foxglove views.
        progress: called with 1 per set.

    Raises:
        LogReadError: if ``src`` holds no Fences.
        OutputError: if ``dst`` is ``src``.
    """
    if not config.enabled:
        msg = "coarsen: give a tolerance (tolerance_m) or a byte budget (max_bytes)"
        raise OutputError(msg)
    if dst.resolve() == (src if src.is_dir() else src.parent).resolve():
        msg = f"{dst}: coarsen writes a new folder; give another output folder than the input"
        raise OutputError(msg)
    start = time.perf_counter()
    dst.mkdir(parents=True, exist_ok=True)
    per_source: dict[str, dict[str, Any]] = {}
    violations: dict[str, int] = dict.fromkeys(Violations().as_dict(), 0)
    over_budget = 0
    with FencesOutputs(dst, foxglove=foxglove) as out:
        for fences in read_fences(src, sources):
            result = coarsen_set(fences, config)
            out.write(result.fences)
            if check:
                found = check_coarsening(
                    result.base,
                    result.fences,
                    result.kept,
                    tolerance_m=config.tolerance_m,
                    obstacle_tolerance_m=None if config.tolerance_m is None else result.obstacle_tolerance_m,
                )
                for key, value in found.as_dict().items():
                    violations[key] += value
            over_budget += not result.met
            s = per_source.setdefault(
                fences.source,
                {"sets": 0, "fine_bytes": 0, "bytes": 0, "fine_vertices": 0, "vertices": 0, "max_tolerance_m": 0.0},
            )
            s["sets"] += 1
            s["fine_bytes"] += result.fine_nbytes
            s["bytes"] += result.nbytes
            s["fine_vertices"] += fences.n_vertices
            s["vertices"] += result.fences.n_vertices
            s["max_tolerance_m"] = max(s["max_tolerance_m"], result.tolerance_m)
            progress(1)
        written = [str(p) for p in out.paths]
    if not per_source:
        msg = f"{src}: no Fences sets to coarsen" + (f" of sources {list(sources)}" if sources else "")
        raise LogReadError(msg)
    fine_total = sum(s["fine_bytes"] for s in per_source.values())
    total = sum(s["bytes"] for s in per_source.values())
    summary = {
        "input": str(src),
        "output": str(dst),
        "tolerance_m": config.tolerance_m,
        "max_bytes": config.max_bytes,
        "obstacle_factor": config.obstacle_factor,
        "sets": sum(s["sets"] for s in per_source.values()),
        "sets_over_budget": over_budget,
        "fine_bytes": fine_total,
        "bytes": total,
        "bytes_share": total / fine_total if fine_total else math.nan,
        "sources": per_source,
        "checked": check,
        "violations": violations if check else None,
        "outputs": [*written, *(str(dst / n) for n in _copy_grid_files(src, dst))],
        "seconds": round(time.perf_counter() - start, 3),
    }
    with atomic_path(dst / "coarsen.json") as tmp:
        tmp.write_text(json.dumps(summary, indent=2, default=str) + "\n", encoding="utf-8")
    return summary


def _latest_fused(src: Path) -> Fences:
    last: Fences | None = None
    for fences in read_fences(src, [FUSED_SOURCE]):
        last = fences
    if last is None:
        msg = f"{src}: no fused Fences (source 'fused') for the curve; run 'fencesctl run' or 'extract' first"
        raise LogReadError(msg)
    return last


def _truth_log(src: Path, truth_log: Path | None) -> Path | None:
    """The log with ground truth: the one given, else the log named in ``summary.json`` if it has truth."""
    if truth_log is not None:
        return truth_log
    summary = src / "summary.json" if src.is_dir() else src.parent / "summary.json"
    try:
        log = Path(json.loads(summary.read_text(encoding="utf-8"))["log"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    try:
        read_ground_truth(log)
    except LogReadError:
        return None
    return log


def _grid_bytes(src: Path) -> int | None:
    path = (src if src.is_dir() else src.parent) / "grid.npz"
    if not path.is_file():
        return None
    _, spec, _, _ = read_grid(path)
    return grid_nbytes(spec.shape)


def _curve_row(fine: Fences, result: Coarsening | BudgetResult, truth: GroundTruth | None) -> dict[str, Any]:
    found = check_coarsening(
        result.base,
        result.fences,
        result.kept,
        tolerance_m=result.tolerance_m,
        obstacle_tolerance_m=result.obstacle_tolerance_m,
    )
    row: dict[str, Any] = {
        "tolerance_m": result.tolerance_m,
        "obstacle_tolerance_m": result.obstacle_tolerance_m,
        **compare_coarse(fine, result.fences).as_dict(),
        "violations": found.total,
    }
    if truth is not None:
        m = truth_metrics(result.fences, truth)
        row |= {
            "false_free_ratio": m.false_free_ratio,
            "false_free_m2": m.false_free_m2,
            "completeness": m.completeness,
            "free_iou": m.free_iou,
            "chamfer_m": m.chamfer_m,
        }
    return row


def coarsening_curve(
    src: Path,
    dst: Path,
    *,
    truth_log: Path | None = None,
    tolerances_m: Sequence[float] = CURVE_TOLERANCES_M,
    budget_shares: Sequence[float] = CURVE_BUDGET_SHARES,
    obstacle_factor: float = OBSTACLE_FACTOR,
    progress: Callable[[int], None] = lambda _: None,
) -> list[dict[str, Any]]:
    """Error against bytes for the latest fused set of ``src``; writes the table and the picture into ``dst``.

    One row per tolerance of ``tolerances_m`` (``kind = "tolerance"``), then one per byte budget:
    each share of ``budget_shares`` of the fine bytes and the bus budget
    :data:`BUS_BUDGET_BYTES` when the fine set exceeds it (``kind = "budget"``, with
    ``max_bytes`` and ``met``). Each row holds the tolerance,
    :class:`~fencesctl.coarsening.compare.CoarseComparison` (bytes, free area lost, obstacle
    chamfer to the fine set, sigma growth), the rule violations (``violations``, 0 for a safe
    coarsening), ``grid_bytes`` and, with ground truth (``truth_log``, or the log named in
    ``src/summary.json`` when it has a truth channel), ``false_free_ratio``, ``false_free_m2``,
    ``completeness``, ``free_iou`` and ``chamfer_m`` of ``metrics truth``. Obstacle contours are
    coarsened at ``obstacle_factor`` times each tolerance (column ``obstacle_tolerance_m``).

    Raises:
        LogReadError: if ``src`` holds no fused set, or ``truth_log`` has no ground truth.
    """
    fine = _latest_fused(src)
    fine_nbytes = cdr_nbytes(fine)
    log = _truth_log(src, truth_log)
    truth = read_ground_truth(log) if log is not None else None
    grid_bytes = _grid_bytes(src)
    rows: list[dict[str, Any]] = []
    for tolerance in tolerances_m:
        row = _curve_row(fine, coarsen_detailed(fine, tolerance, obstacle_factor=obstacle_factor), truth)
        rows.append({"kind": "tolerance", "max_bytes": None, "met": None, **row, "grid_bytes": grid_bytes})
        progress(1)
    budgets = sorted({max(1, round(share * fine_nbytes)) for share in budget_shares}, reverse=True)
    if fine_nbytes > BUS_BUDGET_BYTES:
        budgets = sorted({*budgets, BUS_BUDGET_BYTES}, reverse=True)
    for budget in budgets:
        result = coarsen_to_budget(fine, budget, obstacle_factor=obstacle_factor)
        row = _curve_row(fine, result, truth)
        rows.append({"kind": "budget", "max_bytes": budget, "met": result.met, **row, "grid_bytes": grid_bytes})
        progress(1)
    dst.mkdir(parents=True, exist_ok=True)
    write_curve_table(dst / CURVE_TABLE, rows)
    curve_rows = [r for r in rows if r["kind"] == "tolerance"]
    write_png(dst / CURVE_PNG, render_curve(curve_rows, title=f"{fine.source} set of {src}"))
    return rows


# -- the picture ----------------------------------------------------------------------------

_W, _H, _M = 900, 300, 60  # panel size and margin, pixels
_BLACK, _GREY = (0, 0, 0), (200, 200, 200)
_COLOURS = ((31, 119, 180), (214, 39, 40), (44, 160, 44), (148, 103, 189))


def _panel(
    x: NDArray[np.float64], series: list[tuple[str, NDArray[np.float64]]], x_label: str, y_label: str
) -> NDArray[np.uint8]:
    img = np.full((_H, _W, 3), 255, dtype=np.uint8)
    x0, x1, y0, y1 = _M, _W - 20, 20, _H - 45
    x_max = float(np.nanmax(x)) if x.size else 1.0
    values = np.concatenate([s for _, s in series]) if series else np.zeros(1)
    y_max = float(np.nanmax(values)) if np.isfinite(values).any() else 1.0
    y_max = y_max * 1.1 if y_max > 0 else 1.0

    def px(xv: float, yv: float) -> tuple[int, int]:
        return int(x0 + (x1 - x0) * xv / x_max), int(y1 - (y1 - y0) * yv / y_max)

    for i in range(6):
        xv, yv = x_max * i / 5, y_max * i / 5
        gx = px(xv, 0)[0]
        cv2.line(img, (gx, y1), (gx, y0), _GREY, 1)
        cv2.line(img, (x0, px(0, yv)[1]), (x1, px(0, yv)[1]), _GREY, 1)
        cv2.putText(img, f"{xv:.3g}", (px(xv, 0)[0] - 15, y1 + 18), cv2.FONT_HERSHEY_SIMPLEX, 0.4, _BLACK, 1)
        cv2.putText(img, f"{yv:.3g}", (5, px(0, yv)[1] + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, _BLACK, 1)
    cv2.rectangle(img, (x0, y0), (x1, y1), _BLACK, 1)
    cv2.putText(img, x_label, (x0 + 250, _H - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.45, _BLACK, 1)
    for k, (name, y) in enumerate(series):
        colour = _COLOURS[k % len(_COLOURS)]
        pts = [px(float(a), float(b)) for a, b in zip(x, y, strict=True) if math.isfinite(b)]
        if len(pts) > 1:
            cv2.polylines(img, [np.array(pts, dtype=np.int32)], isClosed=False, color=colour, thickness=2)
        for p in pts:
            cv2.circle(img, p, 3, colour, -1)
        cv2.putText(img, name, (x0 + 10, y0 + 18 + 16 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1)
    cv2.putText(img, y_label, (x0 + 10, y0 - 5), cv2.FONT_HERSHEY_SIMPLEX, 0.4, _BLACK, 1)
    return img


def render_curve(rows: list[dict[str, Any]], *, title: str = "") -> NDArray[np.uint8]:
    """The curve as an RGB picture: free area lost (top) and obstacle error / sigma growth (bottom) vs kB."""
    kb = np.array([r["nbytes"] / 1024 for r in rows], dtype=np.float64)

    def col(key: str) -> NDArray[np.float64]:
        return np.array([float(r.get(key, math.nan)) for r in rows], dtype=np.float64)

    top_series = [("free area lost, %", 100 * col("free_lost_share"))]
    if "false_free_ratio" in rows[0]:
        top_series.append(("false free ratio, % (truth)", 100 * col("false_free_ratio")))
    top = _panel(kb, top_series, "bytes of the set, KiB", "%")
    bottom = _panel(
        kb,
        [
            ("obstacle chamfer to fine set, m", col("obstacle_chamfer_m")),
            ("sigma growth, m", col("sigma_growth_m")),
        ],
        "bytes of the set, KiB",
        "m",
    )
    head = np.full((30, _W, 3), 255, dtype=np.uint8)
    cv2.putText(head, f"coarsening: {title}", (10, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, _BLACK, 1)
    return np.concatenate([head, top, bottom], axis=0)
