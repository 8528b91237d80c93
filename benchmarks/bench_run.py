"""Whole-process ``fencesctl run``: FR079 against OctoMap, and the simulated street's wall time and memory.

Run: ``.venv/bin/python benchmarks/bench_run.py [--fr079 PATH] [--street-s 300] [--street-log PATH] [--quick]``

Each ``fencesctl`` command runs as a child process (the whole process: start-up, reading,
every stage, every default output), timed by the wall clock; its peak resident memory is the
child's ``ru_maxrss`` (``os.wait4``). Seconds per stage come from its ``summary.json``.

1. **FR079** (``/work/shared/realdata/freiburg079.mcap``, 4,791 LiDAR scans): ``fencesctl run``
   with the default config and all default outputs, then, in this same benchmark process and
   on the same scans (decoded and placed with fencesctl's own reader and pose resolver, which
   are not timed), the baselines every ratio is taken against:

   * OctoMap (``octomap-python``, the ``bench`` extra): ``OcTree(0.1).insertPointCloud`` of
     each scan's end points with ray casting from the sensor, no-returns cut at ``maxrange``;
   * a plain per-scan ``cv2.fillPoly`` log-odds reference (fill the scan polygon with the
     miss, add the hit to each end cell, clamp), the stand-in when OctoMap does not install;
   * a decode-only pass (every scan message deserialised and nothing else): the floor.

2. **Street** (``fencesctl simulate street --duration S``; 30 s and ``--street-s``, default
   300 s): simulate (wall, RSS), then ``run`` with the default config (wall, RSS, share per
   stage), and the long drive again with ``outputs.sensor_fences: false``. Printed: the long
   drive's RSS as a ratio to the 30 s drive's, and an hour of driving extrapolated from the
   long run's per-stage seconds (every stage but the final extraction and grid outputs scales
   with the drive; those two scale with the area, and the street loops).

Figures are machine-dependent: read the ratios.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

FR079 = Path("/work/shared/realdata/freiburg079.mcap")
RES = 0.1
L_HIT = math.log(0.7 / 0.3)
L_MISS = math.log(0.4 / 0.6)
L_MIN, L_MAX = math.log(0.12 / 0.88), math.log(0.97 / 0.03)


def fencesctl_exe() -> str:
    exe = Path(sys.executable).with_name("fencesctl")
    return str(exe) if exe.exists() else "fencesctl"


def child(args: list[str]) -> tuple[float, float]:
    """Run a command; returns ``(wall seconds, peak RSS MB)`` of that child."""
    start = time.perf_counter()
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
    if os.waitstatus_to_exitcode(status) != 0:
        sys.exit(f"failed ({os.waitstatus_to_exitcode(status)}): {' '.join(args)}\n{err}")
    return wall, usage.ru_maxrss / 1024.0  # Linux: KiB


def run_log(log: Path, out: Path, pipeline: Path | None = None) -> tuple[float, float, dict[str, float]]:
    """Wall, peak RSS and seconds per stage of one ``run``; ``seconds["processes"]`` says how many ran."""
    args = [fencesctl_exe(), "run", str(log), "-o", str(out), "--force", "--quiet"]
    if pipeline is not None:
        args += ["--pipeline", str(pipeline)]
    wall, rss = child(args)
    summary = json.loads((out / "summary.json").read_text())
    seconds = {k: float(v) for k, v in summary["seconds"].items()}
    seconds["processes"] = float(summary.get("processes", 1))
    return wall, rss, seconds


def processes(seconds: dict[str, float]) -> str:
    n = int(seconds.get("processes", 1))
    return "one process" if n == 1 else f"{n} processes (run.parallel auto: a core was idle), stages overlap"


def stage_line(seconds: dict[str, float]) -> str:
    stages = {k: v for k, v in seconds.items() if k != "processes"}
    total = stages.get("total", sum(stages.values()))
    parts = [f"{k} {v:.1f} s ({100 * v / total:.0f} %)" for k, v in sorted(stages.items(), key=lambda kv: -kv[1])]
    return ", ".join(p for p in parts if not p.startswith("total")) + f"; {processes(seconds)}"


# -- FR079 baselines ---------------------------------------------------------------------------


def fr079_scans(path: Path, limit: int | None) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, float]]:
    """``(origin_xyz, end points (N, 3), hit mask, max range)`` of every scan with a pose, world frame."""
    from fencesctl.core.readings import BeamStatus, LaserScanReading
    from fencesctl.io.decode import iter_readings
    from fencesctl.io.pose_source import read_pose_data, resolver_from_data
    from fencesctl.io.reader import open_log
    from fencesctl.pipeline.config import PipelineConfig

    config = PipelineConfig()
    out = []
    with open_log(path) as log:
        resolver = resolver_from_data(log, read_pose_data(log, config.pose), config.pose)
        if resolver is None:
            sys.exit(f"{path}: no poses")
        topics = [t.name for t in log.topics if t.msgtype.endswith("LaserScan")]
        for reading in iter_readings(log, topics):
            if not isinstance(reading, LaserScanReading):
                continue
            poses, _, valid, _ = resolver.sensor_and_base_poses(reading.frame_id, [reading.stamp_ns])
            if not valid[0]:
                continue
            x, y, yaw = poses[0]
            hit = reading.status == BeamStatus.HIT
            r = np.where(hit, reading.ranges_m, reading.range_max_m)
            a = reading.angles_rad + yaw
            ends = np.column_stack([x + r * np.cos(a), y + r * np.sin(a), np.zeros(r.size)])
            out.append((np.array([x, y, 0.0]), ends, hit, float(reading.range_max_m)))
            if limit is not None and len(out) >= limit:
                break
    return out


def octomap_insert(scans: list[Any]) -> float | None:
    try:
        import octomap  # type: ignore[import-not-found]
    except ImportError as err:
        print(f"  octomap-python not importable ({err}): OctoMap ratio not measured")
        return None
    tree = octomap.OcTree(RES)
    start = time.perf_counter()
    for origin, ends, hit, max_range in scans:
        # no-returns: end points pushed beyond maxrange so their rays clear without a hit
        far = np.where(hit[:, None], ends, origin + (ends - origin) * 1.05)
        tree.insertPointCloud(far, origin, maxrange=max_range)
    return time.perf_counter() - start


def fillpoly_reference(scans: list[Any]) -> float:
    """Per-scan ``cv2.fillPoly`` of the scan polygon into one dense log-odds array (miss), hits added."""
    lo = np.min([s[1][:, :2].min(axis=0) for s in scans], axis=0) - 1.0
    hi = np.max([s[1][:, :2].max(axis=0) for s in scans], axis=0) + 1.0
    cols, rows = (int(v) for v in np.ceil((hi - lo) / RES))
    grid = np.zeros((rows, cols), dtype=np.float32)
    mask = np.zeros((rows, cols), dtype=np.uint8)
    start = time.perf_counter()
    for origin, ends, hit, _ in scans:
        pts = (np.vstack([origin[None, :2], ends[:, :2]]) - lo) / RES
        mask[:] = 0
        cv2.fillPoly(mask, [np.rint(pts * 16).astype(np.int32)], 1, lineType=cv2.LINE_8, shift=4)
        grid[mask.view(bool)] += np.float32(L_MISS)
        cells = np.floor(pts[1:][hit]).astype(np.int64)
        ok = (cells[:, 0] >= 0) & (cells[:, 0] < cols) & (cells[:, 1] >= 0) & (cells[:, 1] < rows)
        np.add.at(grid, (cells[ok, 1], cells[ok, 0]), np.float32(L_HIT - L_MISS))
        np.clip(grid, L_MIN, L_MAX, out=grid)
    return time.perf_counter() - start


def decode_only(path: Path) -> float:
    from fencesctl.io.reader import open_log

    start = time.perf_counter()
    with open_log(path) as log:
        topics = [t.name for t in log.topics if t.msgtype.endswith("LaserScan")]
        for _ in log.messages(topics):
            pass
    return time.perf_counter() - start


def bench_fr079(path: Path, quick: bool, tmp: Path) -> None:
    print(f"\nFR079 ({path})")
    if not path.exists():
        print("  not found: skipped")
        return
    wall, rss, seconds = run_log(path, tmp / "fr079")
    print(f"  fencesctl run (default config, all outputs): {wall:.1f} s wall, {rss:.0f} MB RSS")
    print(f"  stages: {stage_line(seconds)}")
    scans = fr079_scans(path, 300 if quick else None)
    print(f"  baselines over the same {len(scans)} scans{' (--quick: first 300)' if quick else ''}:")
    scale = 1.0 if not quick else 4791 / max(1, len(scans))
    t_octo = octomap_insert(scans)
    t_fill = fillpoly_reference(scans)
    t_read = decode_only(path)
    if t_octo is not None:
        t_octo *= scale
        print(f"  OctoMap insertPointCloud: {t_octo:.1f} s -> fencesctl run = {wall / t_octo:.3f}x OctoMap")
    t_fill *= scale
    print(f"  per-scan cv2.fillPoly reference: {t_fill:.1f} s -> fencesctl run = {wall / t_fill:.2f}x fillPoly")
    if t_octo is not None:
        print(
            f"  fillPoly reference = {t_fill / t_octo:.3f}x OctoMap, decode-only pass = {t_read / t_octo:.3f}x OctoMap"
        )
    print(f"  decode-only pass (every scan message deserialised): {t_read:.1f} s")


# -- street ------------------------------------------------------------------------------------


def simulate(duration_s: float, out: Path) -> tuple[float, float]:
    return child([fencesctl_exe(), "simulate", "street", "-o", str(out), "--duration", str(duration_s), "--force"])


def hour_extrapolation(seconds: dict[str, float], duration_s: float) -> float:
    """Seconds for an hour: the per-drive stages scaled, the final extraction once.

    With two processes the stages overlap, so their sum would over-count: the run's own total
    (less the extraction) is scaled instead.
    """
    fixed = seconds.get("extract", 0.0)
    if seconds.get("processes", 1) > 1:
        return (seconds["total"] - fixed) * 3600.0 / duration_s + fixed
    per_drive = {k: v for k, v in seconds.items() if k not in ("total", "extract", "processes")}
    return sum(per_drive.values()) * 3600.0 / duration_s + fixed


def bench_street(long_s: float, tmp: Path, long_log: Path | None = None) -> None:
    print(f"\nSimulated street: 30 s and {long_s:g} s drives")
    results = {}
    for duration in (30.0, long_s):
        log = tmp / f"street_{duration:g}.mcap"
        if duration == long_s and long_log is not None:  # a drive simulated before (same seed): not again
            log = long_log
            print(f"  {duration:g} s drive: {log} (simulated before, not timed here)")
        else:
            wall, rss = simulate(duration, log)
            print(f"  simulate {duration:g} s: {wall:.1f} s wall, {rss:.0f} MB RSS")
        results[duration] = run_log(log, tmp / f"street_{duration:g}")
        w, r, sec = results[duration]
        print(f"  run {duration:g} s (default config): {w:.1f} s wall, {r:.0f} MB RSS")
        print(f"    stages: {stage_line(sec)}")
    quiet = tmp / "no_sensor_fences.yaml"
    quiet.write_text("version: 1\noutputs:\n  sensor_fences: false\n")
    w, r, sec = run_log(long_log or tmp / f"street_{long_s:g}.mcap", tmp / "street_quiet", quiet)
    print(f"  run {long_s:g} s, outputs.sensor_fences false: {w:.1f} s wall, {r:.0f} MB RSS")
    print(f"    stages: {stage_line(sec)}")
    rss_ratio = results[long_s][1] / results[30.0][1]
    print(f"  RSS {long_s:g} s / 30 s: {rss_ratio:.2f}x (target <= 1.5x)")
    print(f"  real-time factor of run ({long_s:g} s drive): {results[long_s][0] / long_s:.3f}")
    hour = hour_extrapolation(results[long_s][2], long_s)
    print(f"  one hour of street driving, extrapolated from per-stage seconds: {hour / 60:.1f} min")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--fr079", type=Path, default=FR079)
    ap.add_argument("--street-s", type=float, default=300.0, help="length of the long simulated drive, s")
    ap.add_argument("--quick", action="store_true", help="300 FR079 scans for the baselines, a 60 s street")
    ap.add_argument("--skip-fr079", action="store_true")
    ap.add_argument("--skip-street", action="store_true")
    ap.add_argument(
        "--street-log", type=Path, default=None, help="the long drive already simulated (--street-s its length, s)"
    )
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench_run_") as name:
        tmp = Path(name)
        if not args.skip_fr079:
            bench_fr079(args.fr079, args.quick, tmp)
        if not args.skip_street:
            bench_street(60.0 if args.quick else args.street_s, tmp, args.street_log)


if __name__ == "__main__":
    main()
