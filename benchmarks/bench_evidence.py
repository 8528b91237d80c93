"""Trustworthy fusion, measured: the bounds of the evidence model on simulated and real logs.

Not a test: it simulates logs, runs the whole pipeline on each and prints the figures with the
bound each must meet (and whether it does). Run it from the repository root:

    python benchmarks/bench_evidence.py                 # simulated scenes, both methods
    python benchmarks/bench_evidence.py --fr079 PATH    # also the real Freiburg 079 log

Cases:
* street, car_park, indoor simulated ``--no-drift``: false_free_ratio <= 0.01,
  completeness >= 0.90, kerbs found (low_completeness) where the scene has kerbs;
* the same with drift (reported, not gated);
* parking, ultrasonic only, ``--no-drift``: >= 80 % of the area of each parallel parking gap
  between two parked cars is fused free space (of the part some sensor could observe; the share
  of the whole gap is printed beside it). The gaps at the ends of the rows (bounded by one car)
  and the perpendicular bays are printed, not gated: the bays are deeper than the 4.5 m
  ultrasonic range, and their far part lies where the lobe's free certainty has faded
  (``sensors/ultrasonic.py``, the dB normalisation). free_recall >= 0.6,
  false_free_ratio <= 0.01, the parked cars' flanks are obstacles (share of the cars' sides
  along the row, the side facing the road, within 0.2 m of a fused obstacle; the observed rest
  of the cars' outline, mostly bumpers seen obliquely through the gaps, is printed beside it);
* the dark car of the street scene: free area claimed inside it (dark_false_free_m2);
* FR079 (if given): hits_in_free <= 0.005, hit_coverage >= 0.95.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import shapely

from fencesctl.io.ground_truth import read_ground_truth
from fencesctl.metrics.geometry import free_space_geometry
from fencesctl.metrics.hits import obstacle_geometry
from fencesctl.pipeline import metrics_stage, stages
from fencesctl.pipeline.config import PIPELINES_DIR, PipelineConfig, load_config
from fencesctl.pipeline.simulate import SimulationConfig, simulate_log

SCENES = {"street": "street", "car_park": "car_park", "indoor": "indoor"}
SEED = 1


def config_for(pipeline: str | None, method: str) -> PipelineConfig:
    base = load_config(PIPELINES_DIR / f"{pipeline}.yaml") if pipeline else PipelineConfig()
    outputs = dataclasses.replace(base.outputs, sensor_fences=False, foxglove=False, parquet=False, png=True)
    return dataclasses.replace(base, extraction=dataclasses.replace(base.extraction, method=method), outputs=outputs)  # type: ignore[arg-type]


def simulate(root: Path, scenario: str, *, drift: bool, sensors: tuple[str, ...] = ("lidar", "ultrasonic")) -> Path:
    name = f"{scenario}_{'drift' if drift else 'nodrift'}_{'_'.join(sensors)}.mcap"
    path = root / name
    if not path.exists():
        simulate_log(SimulationConfig(scenario=scenario, seed=SEED, drift=drift, sensors=sensors), path)
    return path


def run_truth(log: Path, out: Path, config: PipelineConfig) -> dict[str, Any]:
    start = time.perf_counter()
    stages.run(log, out, config)
    report = metrics_stage.truth_report(out, log)
    report["seconds"] = time.perf_counter() - start
    return report


def mark(ok: bool) -> str:
    return "ok " if ok else "MISS"


def scenes(root: Path, methods: list[str]) -> list[str]:
    lines = []
    for drift in (False, True):
        for scenario, pipeline in SCENES.items():
            log = simulate(root, scenario, drift=drift)
            for method in methods:
                r = run_truth(log, root / f"out_{scenario}_{drift}_{method}", config_for(pipeline, method))
                ffr, comp, low = r["false_free_ratio"], r["completeness"], r.get("low_completeness", math.nan)
                gate = (
                    ""
                    if drift
                    else (
                        f"  [{mark(ffr <= 0.01)} ffr<=0.01] [{mark(comp >= 0.90)} completeness>=0.90]"
                        + ("" if math.isnan(low) else f" [{mark(low >= 0.90)} kerbs>=0.90]")
                    )
                )
                lines.append(
                    f"{scenario:9s} {'drift' if drift else 'no drift':8s} {method:8s} "
                    f"false_free_ratio {ffr:.4f}  completeness {comp:.3f}  low_completeness {low:.3f}  "
                    f"free_iou {r['free_iou']:.3f}  free_recall {r['free_recall']:.3f}  "
                    f"dark_false_free_m2 {r.get('dark_false_free_m2', 0.0):.2f}  ({r['seconds']:.0f} s){gate}"
                )
                print(lines[-1], flush=True)
    return lines


def flank_share(truth: Any, fused: Any, tol_m: float = 0.2) -> tuple[float, float]:
    """Shares of the parked cars' observed boundary lying within ``tol_m`` of a fused obstacle.

    Returns ``(flanks, ends)``: ``flanks`` counts the boundary that runs along the parking row
    (within 45 deg of the row direction of the gap the car bounds: the sides of parallel-parked
    cars, the fronts of cars in bays), the side facing the driven path; ``ends`` the rest that a
    sensor could observe (the bumpers facing a gap, the sides of cars in bays seen through a gap).
    """
    gaps = truth.parking_gaps
    names = truth.obstacles.names
    row_yaw: dict[str, float] = {}
    for i, (a, b) in enumerate(zip(gaps.start_object, gaps.end_object, strict=True)):
        for n in (a, b):
            if n:
                row_yaw[n] = float(gaps.yaw_rad[i])
    if not row_yaw:
        return math.nan, math.nan
    from fencesctl.metrics.geometry import polygon_set_geometry

    seen = shapely.buffer(polygon_set_geometry(truth.observable_low or truth.observable), 0.05)
    near = shapely.buffer(obstacle_geometry(fused), tol_m)
    length = np.zeros(2)
    found = np.zeros(2)
    for name, yaw in row_yaw.items():
        car = polygon_set_geometry(truth.obstacles.select(np.array([n == name for n in names], dtype=bool)))
        ring = np.asarray(shapely.get_coordinates(shapely.boundary(car)))
        a, b = ring[:-1], ring[1:]
        d = b - a
        along = np.abs(d[:, 0] * math.cos(yaw) + d[:, 1] * math.sin(yaw)) >= math.cos(math.pi / 4) * np.hypot(
            d[:, 0], d[:, 1]
        )
        for k, seg in enumerate(shapely.linestrings(np.stack([a, b], axis=1))):
            part = shapely.intersection(seg, seen)
            which = 0 if along[k] else 1
            length[which] += part.length
            found[which] += shapely.intersection(part, near).length
    share = np.where(length > 0, found / np.maximum(length, 1e-12), math.nan)
    return float(share[0]), float(share[1])


def parking_ultrasonic(root: Path, methods: list[str]) -> list[str]:
    lines = []
    for drift in (False, True):
        log = simulate(root, "parking", drift=drift, sensors=("ultrasonic",))
        truth = read_ground_truth(log)
        rects = shapely.polygons(truth.parking_gaps.corners_m()) if len(truth.parking_gaps) else None
        for method in methods:
            out = root / f"out_parking_us_{drift}_{method}"
            r = run_truth(log, out, config_for("street", method))
            fused = metrics_stage.latest_fused(out)
            free = free_space_geometry(fused)
            shares, seen_shares = [], []
            if rects is not None:
                from fencesctl.metrics.geometry import polygon_set_geometry

                seen = polygon_set_geometry(truth.observable_low or truth.observable)
                for rect in rects:
                    shares.append(float(shapely.area(shapely.intersection(free, rect)) / shapely.area(rect)))
                    part = shapely.intersection(rect, seen)
                    seen_shares.append(float(shapely.area(shapely.intersection(free, part)) / max(part.area, 1e-9)))
            # a gap deeper than the ultrasonic range cannot be mapped beyond it: the gate reads the
            # share of the part of each gap that some sensor could observe; the whole-gap share is printed
            gaps = truth.parking_gaps
            gated = [
                seen_shares[i]
                for i in range(len(seen_shares))
                if gaps.start_object[i]
                and gaps.end_object[i]
                and getattr(gaps.kinds[i], "value", gaps.kinds[i]) == "parallel"
            ]
            worst = min(gated) if gated else math.nan
            flank, ends = flank_share(truth, fused)
            gate = (
                ""
                if drift
                else (
                    f"  [{mark(worst >= 0.8)} parallel gaps between cars>=0.8: {[round(v, 3) for v in gated]}] "
                    f"[{mark(r['free_recall'] >= 0.6)} recall>=0.6] "
                    f"[{mark(r['false_free_ratio'] <= 0.01)} ffr<=0.01] [{mark(flank >= 0.8)} flanks>=0.8]"
                )
            )
            lines.append(
                f"parking ultrasonic-only {'drift' if drift else 'no drift':8s} {method:8s} "
                f"gap free share {[round(s, 3) for s in shares]}  of observable part "
                f"{[round(s, 3) for s in seen_shares]}  free_recall {r['free_recall']:.3f}  "
                f"false_free_ratio {r['false_free_ratio']:.4f}  flanks {flank:.3f}  car ends {ends:.3f}  "
                f"({r['seconds']:.0f} s){gate}"
            )
            print(lines[-1], flush=True)
    return lines


def fr079(path: Path, root: Path, methods: list[str]) -> list[str]:
    lines = []
    for method in methods:
        out = root / f"out_fr079_{method}"
        start = time.perf_counter()
        stages.run(path, out, config_for(None, method))
        r = metrics_stage.hits_report(out, path, PipelineConfig())
        lines.append(
            f"FR079 {method:8s} hits_in_free {r['hits_in_free']:.4f} [{mark(r['hits_in_free'] <= 0.005)} <=0.005]  "
            f"hit_coverage {r['hit_coverage']:.4f} [{mark(r['hit_coverage'] >= 0.95)} >=0.95]  "
            f"({time.perf_counter() - start:.0f} s)"
        )
        print(lines[-1], flush=True)
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fr079", type=Path, default=None, help="path of freiburg079.mcap")
    parser.add_argument("--methods", default="refined,paper")
    parser.add_argument("--work", type=Path, default=None, help="folder for logs and outputs (default: a temp folder)")
    parser.add_argument("--only", default="scenes,parking,fr079")
    args = parser.parse_args()
    methods = args.methods.split(",")
    only = set(args.only.split(","))
    with tempfile.TemporaryDirectory() as tmp:
        root = args.work or Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        lines: list[str] = []
        if "scenes" in only:
            lines += scenes(root, methods)
        if "parking" in only:
            lines += parking_ultrasonic(root, methods)
        if args.fr079 is not None and "fr079" in only:
            lines += fr079(args.fr079, root, methods)
    print("\n".join(["", "summary:", *lines]))


if __name__ == "__main__":
    main()
