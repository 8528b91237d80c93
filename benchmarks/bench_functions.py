"""The functions on Fences against issue #15's targets, on simulated scenes.

    .venv/bin/python benchmarks/bench_functions.py [--work DIR] [--reuse] [--seed 4] [--only parking_us ...]
        [--pipeline NAME|YAML] [--logs DIR]

Simulates, with and without odometry drift (``fencesctl simulate --seed 4 [--no-drift]``):

* ``parking`` - the parking scene with LiDAR + ultrasonic sensors, and ``parking_us`` - the
  same drive with ultrasonic sensors only (``--sensors ultrasonic``);
* ``street`` - the street scene, for the corridor;

runs ``fencesctl run --pipeline street`` on each (``--pipeline``: another shipped pipeline or a
YAML file, to measure a fusion setting; ``--logs DIR`` takes the logs an earlier ``--work`` simulated,
so that the variant runs on the very same drives), then ``fencesctl functions parking`` (parking
scenes; also ``--sensor-only``, in a hard-linked copy ``out_<tag>_sensor_only/``) or
``functions corridor`` (street) and ``fencesctl metrics functions --truth``, all as a user
would, one subprocess each. Printed per scene: the scores against the targets (parking:
recall >= 0.9, precision 1.0, no space on a true object; corridor: median boundary error <=
0.3 m without drift, reported with drift) with ``ok`` / ``MISS``; per parking gap, the room the
fused Fences leave in it (:func:`fencesctl.metrics.functions.gap_room` on the safe free space
the finder searches: free share of the gap, the longest rectangle of the kind's depth it holds)
so that a miss says whether the map or the finder is short, and the same room of the free
polygons alone with how far the finder grows the obstacle contours at each end of the gap
(``sigma_factor`` x the contour's largest sigma + ``clearance_m``: where the free polygons hold
more room than the safe free space, that growth is the limit), beside the room the truth says
the rig could see free for every obstacle class and whether the gap therefore counts in the
recall (:func:`fencesctl.metrics.functions.gaps_large_enough`); with drift also the map's room
placed without drift where the vehicle passed the gap; the rig-blind recall over every gap at
least the kind's length (``parking_recall_all_long_enough``); the ``local_*`` scores (each
space moved by the odometry error when it was found: what the function got right around the
vehicle, apart from the drift); and the time of each function as a
ratio to the ``run`` that made its Fences (measured here, same machine, same load).

``--reuse`` keeps the logs and output folders already in ``--work`` (``<scene>_<drift|nodrift>.mcap``,
``out_<scene>_<drift|nodrift>/``) and reruns only what is missing, then the functions and
metrics; the ratio of a reused run is then to the time its ``summary.json`` recorded (said
in the line). Per parking gap the bench also says whether a found space matched it, or why the
best space touching it did not (on a true object, sticking out of the gap, IoU). A full run simulates and fuses six 64 s / 30 s drives: expect tens of minutes on a
busy 2-core machine.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from fencesctl.functions import DEFAULT_SIZES, FencesScene, ParkingParams
from fencesctl.io.ground_truth import read_ground_truth, read_true_trajectory
from fencesctl.metrics.functions import (
    INSIDE_SHARE,
    MIN_IOU,
    SpaceGapPairs,
    gap_room,
    gaps_large_enough,
    placed_without_drift,
    seen_free_region,
    space_gap_pairs,
)
from fencesctl.pipeline.functions_stage import PARKING_FILE, fused_sets, load_trajectory, read_spaces

FENCESCTL = Path(sys.executable).with_name("fencesctl")
TARGET_RECALL = 0.9
TARGET_PRECISION = 1.0
TARGET_CORRIDOR_M = 0.3


@dataclass(frozen=True)
class Scene:
    name: str
    scenario: str
    sensors: str
    function: str


SCENES = (
    Scene("parking", "parking", "lidar,ultrasonic", "parking"),
    Scene("parking_us", "parking", "ultrasonic", "parking"),
    Scene("street", "street", "lidar,ultrasonic", "corridor"),
)


def _run(*args: str | Path) -> tuple[float, str]:
    start = time.perf_counter()
    done = subprocess.run([str(FENCESCTL), *map(str, args)], capture_output=True, text=True, check=False)
    if done.returncode != 0:
        msg = f"fencesctl {' '.join(map(str, args))} failed ({done.returncode}): {done.stderr.strip()[-500:]}"
        raise SystemExit(msg)
    return time.perf_counter() - start, done.stdout


def _mark(ok: bool) -> str:
    return "ok" if ok else "MISS"


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.3f}"
    return str(value)


def bench(
    scene: Scene, drift: bool, work: Path, *, seed: int, reuse: bool, pipeline: str = "street", logs: Path | None = None
) -> dict[str, Any]:
    tag = f"{scene.name}_{'drift' if drift else 'nodrift'}"
    log, out = work / f"{tag}.mcap", work / f"out_{tag}"
    if logs is not None and (logs / log.name).is_file():  # the logs of another work folder, not simulated again
        log = logs / log.name
    elif not (reuse and log.exists()):
        sim: list[str | Path] = [
            "simulate",
            scene.scenario,
            "-o",
            log,
            "--seed",
            str(seed),
            "--sensors",
            scene.sensors,
            "--force",
        ]
        _run(*sim, *([] if drift else ["--no-drift"]))
    run_s, run_from = float("nan"), "measured"
    if not (reuse and (out / "summary.json").is_file()):
        run_s, _ = _run("run", log, "-o", out, "--pipeline", pipeline, "--force")
    else:  # reused: the time the run recorded itself (same machine, perhaps another load)
        run_s = float(json.loads((out / "summary.json").read_text())["seconds"]["total"])
        run_from = "summary.json"
    function_s, _ = _run("functions", scene.function, out, "--log", log, "--json")
    _, text = _run("metrics", "functions", out, "--truth", log, "--json")
    result: dict[str, Any] = {
        "scene": scene.name,
        "drift": drift,
        "run_s": run_s,
        "run_from": run_from,
        "function_s": function_s,
    }
    result.update(json.loads(text))
    if scene.function == "parking":
        fused = fused_sets(out)[-1]
        params = ParkingParams()
        fenced = FencesScene(fused, sigma_factor=params.sigma_factor, clearance_m=params.clearance_m)
        sizes = {k.value: v for k, v in DEFAULT_SIZES.items()}
        # room where a matching space may lie: in the gap, up to 0.5 m beyond its aisle line
        truth = read_ground_truth(log)
        rooms = gap_room(fenced.safe, truth, sizes)
        # the same on the free polygons alone: where it is longer, the obstacles' growth is the limit
        free_rooms = gap_room(fenced.free, truth, sizes)
        local_rooms = _local_rooms(fenced.safe, truth, sizes, log, fused.frame_id) if drift else None
        # room the sensors could see free for every obstacle class (what fusion asks of a free
        # cell): no finder can do better than this; a gap counts in the recall when it holds
        # the kind's size (the metric's own rule, gaps_large_enough)
        seen_rooms = gap_room(seen_free_region(truth), truth, sizes)
        counted = gaps_large_enough(truth, sizes)
        polygons, kinds = read_spaces(out / PARKING_FILE)
        pairs = space_gap_pairs(polygons, kinds, truth)
        # is each end of the gap delimited in the map: a fused obstacle polyline within 1 m of
        # the middle of the gap's end (the finder's obstacle reach)
        corners = truth.parking_gaps.corners_m()
        ends = np.stack([0.5 * (corners[:, 0] + corners[:, 3]), 0.5 * (corners[:, 1] + corners[:, 2])], axis=1)
        dist, _ = fenced.nearest_obstacle(ends.reshape(-1, 2))
        ends_seen = (dist.reshape(-1, 2) <= params.obstacle_reach_m).sum(axis=1)
        growth = _end_growth(fenced, ends.reshape(-1, 2), params).reshape(-1, 2)
        # the paper's "sensors plugged straight into functions": the same search on the sensor
        # sets in 4 s windows, in a copy of the folder (hard links) so both results stay
        sensor_out = work / f"out_{tag}_sensor_only"
        shutil.rmtree(sensor_out, ignore_errors=True)
        shutil.copytree(out, sensor_out, copy_function=os.link)
        sensor_s, _ = _run("functions", "parking", sensor_out, "--log", log, "--sensor-only", "--json")
        _, sensor_text = _run("metrics", "functions", sensor_out, "--truth", log, "--json")
        result["sensor_only"] = {**json.loads(sensor_text), "function_s": sensor_s}
        result["gaps"] = [
            {
                **r.as_dict(),
                "ends_seen": int(k),
                "free_room_m": free_rooms[i].room_length_m,
                "end_growth_m": [float(v) for v in growth[i]],
                "seen_room_m": o.room_length_m,
                "counted": bool(counted[i]),
                **({} if local_rooms is None else {"local_room_m": local_rooms[i]}),
                **_verdict(i, pairs, polygons),
            }
            for i, (r, k, o) in enumerate(zip(rooms, ends_seen.tolist(), seen_rooms, strict=True))
        ]
    return result


def _end_growth(fenced: FencesScene, points_m: NDArray[np.float64], params: ParkingParams) -> NDArray[np.float64]:
    """Per point: how far the finder grows the obstacle contours within its obstacle reach (NaN: none).

    The finder grows a whole contour by ``sigma_factor`` times the contour's *largest* sigma plus
    ``clearance_m`` (:class:`~fencesctl.functions.FencesScene`), so one wide spot of a car's
    outline (its corner) sets the margin along the whole face.
    """
    growth = params.sigma_factor * fenced.obstacle_sigma_m + params.clearance_m
    out = np.full(points_m.shape[0], np.nan)
    if growth.size == 0:
        return out
    near = shapely.dwithin(fenced.obstacle_lines[:, None], shapely.points(points_m)[None, :], params.obstacle_reach_m)
    held = near.any(axis=0)
    out[held] = np.max(np.where(near, growth[:, None], -np.inf), axis=0)[held]
    return out


def _local_rooms(safe: Any, truth: Any, sizes: Any, log: Path, frame_id: str) -> list[float]:
    """Per gap: the room of the map's safe free space placed without drift where the vehicle passed the gap.

    With drift the map and the truth disagree more the longer the drive ran; like the
    ``local_*`` scores (:func:`placed_without_drift`), the map is moved by the odometry error
    at the time the vehicle was nearest the gap's middle, so the room says what the map held
    around the vehicle then.
    """
    true = read_true_trajectory(log)
    est = load_trajectory(log, frame_id)
    est_poses = (est.stamp_ns, np.column_stack([est.x_m, est.y_m, est.yaw_rad]))
    true_poses = (true.stamp_ns, np.column_stack([true.x_m, true.y_m, true.yaw_rad]))
    gaps = truth.parking_gaps
    centres = np.column_stack([gaps.centre_x_m, gaps.centre_y_m])
    nearest = np.argmin(np.hypot(true.x_m[None, :] - centres[:, :1], true.y_m[None, :] - centres[:, 1:]), axis=1)
    out = []
    for i, k in enumerate(nearest.tolist()):
        moved = placed_without_drift(np.array([safe], dtype=object), true.stamp_ns[k : k + 1], est_poses, true_poses)
        out.append(gap_room(moved[0], truth, sizes)[i].room_length_m)
    return out


def _verdict(gap: int, pairs: SpaceGapPairs, polygons: Any) -> dict[str, Any]:
    """Whether a found space matched the gap, else why the best space touching it did not."""
    mine = np.flatnonzero(pairs.gap == gap)
    if mine.size == 0:
        return {"found": False, "why": "no space found in it"}
    best = mine[np.argmax(pairs.matched[mine] * 10.0 + pairs.iou[mine])]
    x0, y0, x1, y1 = polygons[int(pairs.space[best])].bounds
    where = f"space x {x0:.2f}..{x1:.2f} y {y0:.2f}..{y1:.2f}, IoU {pairs.iou[best]:.2f}, in gap {pairs.inside_share[best]:.2f}"
    if pairs.matched[best]:
        return {"found": True, "why": f"matched: {where}"}
    reasons = [
        *(["on a true object"] if pairs.on_object[best] else []),
        *([f"sticks out of the gap (needs {INSIDE_SHARE})"] if pairs.inside_share[best] < INSIDE_SHARE else []),
        *([f"IoU below {MIN_IOU}"] if pairs.iou[best] < MIN_IOU else []),
    ]
    return {"found": False, "why": f"unmatched ({', '.join(reasons)}): {where}"}


def report(r: dict[str, Any]) -> None:
    nan = float("nan")
    drift = "drift" if r["drift"] else "no drift"
    ratio = r["function_s"] / r["run_s"] if math.isfinite(r["run_s"]) and r["run_s"] > 0 else float("nan")
    timing = f"function {r['function_s']:.1f} s = {_fmt(ratio)} x its run ({_fmt(r['run_s'])} s, {r['run_from']})"
    if "parking_recall" in r:
        recall, precision, on = r["parking_recall"], r["parking_precision"], r["spaces_on_obstacles"]
        ok_recall = recall >= TARGET_RECALL
        ok_precision = r["parking_spaces_found"] > 0 and precision >= TARGET_PRECISION
        print(
            f"{r['scene']:<11} {drift:<9} spaces {r['parking_spaces_found']:>2}  "
            f"gaps found {r['parking_found_gaps']}/{r['parking_gaps_large_enough']}  "
            f"recall {_fmt(recall)} (>= {TARGET_RECALL}: {_mark(ok_recall)})  "
            f"precision {_fmt(precision)} (= 1: {_mark(ok_precision)})  "
            f"on objects {on} ({_mark(on == 0)})  {timing}"
        )
        print(
            f"{'':<11} {'':<9} over every gap at least the kind's length (rig-blind): gaps found "
            f"{r['parking_found_long_enough_gaps']}/{r['parking_gaps_long_enough']}  "
            f"parking_recall_all_long_enough {_fmt(r['parking_recall_all_long_enough'])}"
        )
        if "local_parking_recall" in r:
            print(
                f"{'':<11} {'':<9} placed without drift (local_*): gaps found "
                f"{r['local_parking_found_gaps']}/{r['local_parking_gaps_large_enough']}  "
                f"recall {_fmt(r['local_parking_recall'])}  precision {_fmt(r['local_parking_precision'])}  "
                f"on objects {r['local_spaces_on_obstacles']}"
            )
        so = r.get("sensor_only")
        if so:
            print(
                f"{'':<11} {'':<9} --sensor-only: spaces {so['parking_spaces_found']:>2}  "
                f"gaps found {so['parking_found_gaps']}/{so['parking_gaps_large_enough']}  "
                f"recall {_fmt(so['parking_recall'])}  precision {_fmt(so['parking_precision'])}  "
                f"on objects {so['spaces_on_obstacles']}  (without drift: recall {_fmt(so.get('local_parking_recall', nan))}, "
                f"precision {_fmt(so.get('local_parking_precision', nan))}, "
                f"on objects {so.get('local_spaces_on_obstacles', '-')})  function {so['function_s']:.1f} s = "
                f"{_fmt(so['function_s'] / r['run_s'] if r['run_s'] > 0 else float('nan'))} x its run"
            )
        need = {k.value: v.along_m for k, v in DEFAULT_SIZES.items()}
        for g in r.get("gaps", []):
            short = g["room_length_m"] < need[g["kind"]]
            print(
                f"    {g['name']:<16} {g['kind']:<13} true {g['length_m']:5.2f} m  free share {g['free_share']:.2f}  "
                f"room {g['room_length_m']:5.2f} m (kind needs {need[g['kind']]:.1f}: "
                f"{'map too short' if short else 'fits'}, far side {_fmt(g['room_far_side_m'])} m off the back line)  "
                f"ends delimited in the map {g['ends_seen']}/2  free polygons alone {g['free_room_m']:5.2f} m, "
                f"obstacles grown by {_fmt(g['end_growth_m'][0])} / {_fmt(g['end_growth_m'][1])} m at the ends  "
                f"room seen free for every class in truth "
                f"{g['seen_room_m']:5.2f} m ({'counted in the recall' if g['counted'] else 'not counted'})"
                + (f"  map room placed without drift {g['local_room_m']:5.2f} m" if "local_room_m" in g else "")
            )
            print(f"        {'FOUND' if g['found'] else 'not found'}: {g['why']}")
    else:
        median = r["corridor_boundary_error_median_m"]
        verdict = _mark(median <= TARGET_CORRIDOR_M) if not r["drift"] else "reported"
        print(
            f"{r['scene']:<11} {drift:<9} corridor points scored {r['corridor_points_scored']}  "
            f"median {_fmt(median)} m (<= {TARGET_CORRIDOR_M}: {verdict})  "
            f"p90 {_fmt(r['corridor_boundary_error_p90_m'])} m  {timing}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--work", type=Path, default=None, help="folder for logs and outputs (default: a temp dir)")
    parser.add_argument("--reuse", action="store_true", help="keep logs / outputs already in --work")
    parser.add_argument("--seed", type=int, default=4)
    parser.add_argument("--only", nargs="*", default=[s.name for s in SCENES], choices=[s.name for s in SCENES])
    parser.add_argument(
        "--pipeline", default="street", help="pipeline of the runs: a shipped name or a YAML file (default: street)"
    )
    parser.add_argument(
        "--logs", type=Path, default=None, help="take the simulated logs from this folder (another --work) when there"
    )
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench_functions_") as tmp:
        work = args.work or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        for scene in SCENES:
            if scene.name not in args.only:
                continue
            for drift in (False, True):
                report(
                    bench(scene, drift, work, seed=args.seed, reuse=args.reuse, pipeline=args.pipeline, logs=args.logs)
                )
                sys.stdout.flush()


if __name__ == "__main__":
    main()
