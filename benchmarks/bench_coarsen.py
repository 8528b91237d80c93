"""Coarsening curve of a run's fused set: bytes against free area, obstacle error and (with truth) false free space.

Usage: ``.venv/bin/python benchmarks/bench_coarsen.py OUT [OUT ...]`` where each ``OUT`` is the
output folder of ``fencesctl run`` (the latest fused set of its ``fences.mcap`` is used; ground
truth is read from the log named in ``OUT/summary.json`` when it has a truth channel).

For each folder it prints, for a sweep of tolerances and for the budgets 1/2, 1/4 and 64 KiB:
bytes of the message and their ratio to the fine set, the free area kept, the obstacle chamfer
to the fine set, the mean sigma growth, the obstacle-labelled share of the free boundary, the
rule violations and, with truth, ``false_free_ratio`` and completeness; then the fine set's
bytes against the dense grid and the 64 KiB bus budget. The baseline, run in the same process,
is the set coarsened with one tolerance for every contour and no relabelling
(``obstacle_factor = 1``, ``relabel_factor = 0``): the budget rows print the free area kept
under both and the ratio of the coarsening times (new / baseline).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from fencesctl.coarsening import cdr_nbytes, coarsen_detailed, coarsen_to_budget
from fencesctl.coarsening.checks import check_coarsening
from fencesctl.coarsening.compare import compare_coarse
from fencesctl.core.errors import FencesError
from fencesctl.core.fences import Fences
from fencesctl.core.truth import GroundTruth
from fencesctl.io.fences_files import read_fences
from fencesctl.io.fences_mcap import FUSED_SOURCE
from fencesctl.io.grid_files import read_grid
from fencesctl.io.ground_truth import read_ground_truth
from fencesctl.metrics import grid_nbytes, truth_metrics

TOLERANCES_M = (0.05, 0.1, 0.15, 0.2, 0.3, 0.5, 1.0)
BUS_BYTES = 64 * 1024


def latest_fused(out: Path) -> Fences:
    last = None
    for fences in read_fences(out, [FUSED_SOURCE]):
        last = fences
    if last is None:
        sys.exit(f"{out}: no fused set")
    return last


def truth_of(out: Path) -> GroundTruth | None:
    try:
        log = Path(json.loads((out / "summary.json").read_text(encoding="utf-8"))["log"])
        return read_ground_truth(log)
    except (OSError, ValueError, KeyError, TypeError, FencesError):  # no summary, log or truth: no truth columns
        return None


def row(label: str, fine: Fences, coarse: Fences, violations: int, truth: GroundTruth | None) -> str:
    c = compare_coarse(fine, coarse)
    text = (
        f"{label:>22} {c.nbytes:>8,} {c.bytes_share:>6.1%} {1 - c.free_lost_share:>7.2%} "
        f"{c.obstacle_chamfer_m:>7.3f} {c.sigma_growth_m:>7.3f} {c.boundary_obstacle_share:>6.2f} {violations:>4}"
    )
    if truth is not None:
        m = truth_metrics(coarse, truth)
        text += f" {m.false_free_ratio:>7.4f} {m.completeness:>6.3f}"
    return text


def main() -> None:
    if len(sys.argv) < 2 or sys.argv[1] in {"-h", "--help"}:
        print(__doc__)
        return
    for out in map(Path, sys.argv[1:]):
        fine = latest_fused(out)
        truth = truth_of(out)
        fine_nbytes = cdr_nbytes(fine)
        print(f"\n== {out}: fused set {fine_nbytes:,} B ({fine.n_vertices:,} vertices, {fine.n_contours} contours)")
        grid_path = out / "grid.npz"
        if grid_path.is_file():
            _, spec, _, _ = read_grid(grid_path)
            gb = grid_nbytes(spec.shape)
            print(
                f"dense float32 grid {gb:,} B: {gb / fine_nbytes:.1f}x the fine set, "
                f"which is {fine_nbytes / BUS_BYTES:.2f}x a 64 KiB bus budget"
            )
        head = f"{'coarsening':>22} {'bytes':>8} {'share':>6} {'free':>7} {'chamf':>7} {'sigma+':>7} {'obst':>6} {'viol':>4}"
        print(head + (" ffr     compl" if truth is not None else ""))
        print(row("fine", fine, fine, 0, truth))
        for t in TOLERANCES_M:
            c = coarsen_detailed(fine, t)
            v = check_coarsening(c.base, c.fences, c.kept, tolerance_m=t, obstacle_tolerance_m=c.obstacle_tolerance_m)
            print(row(f"t={t} m", fine, c.fences, v.total, truth))
        budgets = [("1/2", round(fine_nbytes / 2)), ("1/4", round(fine_nbytes / 4))]
        if fine_nbytes > BUS_BYTES:
            budgets.append(("64 KiB", BUS_BYTES))
        for name, budget in budgets:
            start = time.perf_counter()
            r = coarsen_to_budget(fine, budget)
            new_s = time.perf_counter() - start
            start = time.perf_counter()
            base = coarsen_to_budget(fine, budget, obstacle_factor=1.0, relabel_factor=0.0)
            base_s = time.perf_counter() - start
            v = check_coarsening(r.base, r.fences, r.kept)
            label = f"{name} t={r.tolerance_m:.3f}{'' if r.met else ' UNMET'}"
            print(row(label, fine, r.fences, v.total, truth))
            kept_base = 1 - compare_coarse(fine, base.fences).free_lost_share
            base_note = f"met at t={base.tolerance_m:.3f}" if base.met else "UNMET"
            print(
                f"{'':>22} baseline (one tolerance, no relabelling): {base.nbytes:,} B, free kept {kept_base:.2%}, "
                f"{base_note}; time new/baseline {new_s / base_s:.2f} ({new_s:.1f} s / {base_s:.1f} s)"
            )


if __name__ == "__main__":
    main()
