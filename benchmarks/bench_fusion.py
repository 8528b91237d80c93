"""Grid fusion throughput and memory, against OctoMap and a hand-written Bresenham ray caster.

Run: ``.venv/bin/python benchmarks/bench_fusion.py [--quick]``

Scenarios (all at 0.1 m cells, synthetic, built in this process):

* LiDAR: the paper's sector (160 deg, 75 m, 1081 beams) driving along a street with broken
  walls 8 m either side, a reading every metre; beams that miss the walls are no-returns.
  Fences come from ``fencesctl.sensors`` (``get_model("lidar", {})``) when it is importable,
  otherwise from a numpy fan builder below.
* Ultrasonic-sized: a 5 m, 60 deg fan (61 vertices) with an echo arc at 3 m.

Contenders, fed the same scans:

* (ours) ``TiledGrid.fuse`` of the Fences in the world frame, one set at a time, and
  ``TiledGrid.fuse_many`` of the same sets in compiled batches (the same grid);
* (a) OctoMap (``octomap-python``), ``insertPointCloud`` of the beam end points as a planar
  cloud, no-returns truncated with ``maxrange`` so they clear without marking a hit;
* (b) per-beam integer Bresenham in Python into a dense numpy log-odds array.

Printed: readings/s, cells updated/s, and ratios to (b) measured in the same run. Cells for
OctoMap are estimated as the cells its rays traverse (the Bresenham count). Then the peak
traced memory (tracemalloc) of the tiled grid for a 1 km and a 10 km straight drive, and for
a drive that turns a corner, against a dense grid of the bounding box.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import tracemalloc
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from fencesctl.core import SE2, Fences, LaserScanReading
from fencesctl.fusion import TiledGrid, logit
from fencesctl.fusion.batch import FuseOptions

RES = 0.1
L_HIT = float(logit(0.7))
L_MISS = float(logit(0.4))


# -- scans ---------------------------------------------------------------------------------


def street_ranges(x_m: float, heading_rad: float, n: int, fov_rad: float, range_max_m: float) -> NDArray[np.float64]:
    """Ranges of a scan at ``(x_m, 0)`` on a street with walls at y = +-8 m, 10 m on / 10 m off."""
    angle = heading_rad + np.linspace(-fov_rad / 2, fov_rad / 2, n)
    s = np.sin(angle)
    with np.errstate(divide="ignore"):
        r = np.where(s > 1e-9, 8.0 / s, np.where(s < -1e-9, -8.0 / s, np.inf))
    hit_x = x_m + r * np.cos(angle)
    wall_here = np.floor(np.nan_to_num(hit_x, posinf=1e9, neginf=-1e9) / 10.0) % 2 == 0
    return np.where(wall_here & (r < range_max_m), r, np.inf)


def fan_fences(ranges_m: NDArray[np.float64], fov_rad: float, range_max_m: float, c0: float = 0.7) -> Fences:
    """A sensor Fences built with numpy: fan polygon (linear certainty) + one polyline per wall run."""
    n = ranges_m.size
    angle = np.linspace(-fov_rad / 2, fov_rad / 2, n)
    hit = np.isfinite(ranges_m)
    r = np.where(hit, ranges_m, range_max_m)
    ends = np.column_stack([r * np.cos(angle), r * np.sin(angle)])
    coords = [np.vstack([[0.0, 0.0], ends])]
    sigma = [np.concatenate([[0.0], 0.03 + 0.003 * r])]
    existence = [np.concatenate([[c0], c0 * (1.0 - r / range_max_m)])]
    label = [np.concatenate([[1], np.where(hit, 0, 1)]).astype(np.int8)]
    edges = np.flatnonzero(np.diff(np.concatenate([[0], hit.astype(np.int8), [0]])))
    runs = [(a, b) for a, b in zip(edges[0::2], edges[1::2], strict=True) if b - a >= 2]
    for a, b in runs:
        coords.append(ends[a:b])
        sigma.append(0.03 + 0.003 * r[a:b])
        existence.append(np.full(b - a, 0.9))
        label.append(np.zeros(b - a, dtype=np.int8))
    k = 1 + len(runs)
    counts = [c.shape[0] for c in coords]
    return Fences(
        coords=np.vstack(coords),
        offsets=np.concatenate([[0], np.cumsum(counts)]),
        sigma_m=np.concatenate(sigma),
        existence=np.concatenate(existence),
        label=np.concatenate(label),
        kind=np.array([0] + [1] * (k - 1), dtype=np.int8),
        contour_class=np.array([0] + [1] * (k - 1), dtype=np.int8),
        contour_id=np.arange(k),
        parent_id=np.full(k, -1),
        frame_id="sensor",
        source="bench",
    )


def lidar_converter(fov_rad: float, range_max_m: float) -> tuple[str, Callable[[NDArray[np.float64]], Fences]]:
    """The project's LiDAR model if it can be used, else the numpy fan builder."""
    try:
        from fencesctl.sensors.registry import get_model

        model = get_model("lidar", {})
        n_probe = 11

        def convert(ranges_m: NDArray[np.float64]) -> Fences:
            reading = LaserScanReading(
                stamp_ns=0,
                frame_id="sensor",
                angle_min_rad=-fov_rad / 2,
                angle_increment_rad=fov_rad / (ranges_m.size - 1),
                range_min_m=0.1,
                range_max_m=range_max_m,
                ranges_m=ranges_m,
            )
            return model.convert(reading, source="lidar")

        convert(np.full(n_probe, 10.0))
    except Exception as err:  # any failure of the model means: use the fallback builder
        print(f"  (fencesctl.sensors lidar model not usable: {err!r}; using the numpy fan builder)")
        return "numpy fan builder", lambda r: fan_fences(r, fov_rad, range_max_m)
    return "fencesctl.sensors lidar model", convert


# -- contenders ----------------------------------------------------------------------------


def bresenham_fuse(
    grid: NDArray[np.float32], origin_cell: tuple[int, int], ends_cell: NDArray[np.int64], hit: NDArray[np.bool_]
) -> int:
    """Per-beam integer Bresenham from the sensor cell; misses on the way, a hit at the end."""
    r0, c0 = origin_cell
    cells = 0
    for (r1, c1), is_hit in zip(ends_cell.tolist(), hit.tolist(), strict=True):
        rows: list[int] = []
        cols: list[int] = []
        dr, dc = abs(r1 - r0), abs(c1 - c0)
        sr, sc = (1 if r1 > r0 else -1), (1 if c1 > c0 else -1)
        err = dc - dr
        r, c = r0, c0
        while (r, c) != (r1, c1):
            rows.append(r)
            cols.append(c)
            e2 = 2 * err
            if e2 > -dr:
                err -= dr
                c += sc
            if e2 < dc:
                err += dc
                r += sr
        grid[rows, cols] += L_MISS
        cells += len(rows)
        if is_hit:
            grid[r1, c1] += L_HIT
            cells += 1
        else:
            grid[r1, c1] += L_MISS
            cells += 1
    np.clip(grid, logit(0.12), logit(0.97), out=grid)
    return cells


def beam_ends(
    x_m: float, ranges_m: NDArray[np.float64], fov_rad: float, range_max_m: float
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    angle = np.linspace(-fov_rad / 2, fov_rad / 2, ranges_m.size)
    hit = np.isfinite(ranges_m)
    r = np.where(hit, ranges_m, range_max_m)
    return np.column_stack([x_m + r * np.cos(angle), r * np.sin(angle)]), hit


def try_octomap() -> object | None:
    try:
        import octomap  # type: ignore[import-not-found]
    except ImportError as err:
        print(f"  (octomap-python not importable: {err}; reporting only the Bresenham baseline)")
        return None
    module: object = octomap
    return module


# -- runs ----------------------------------------------------------------------------------


def throughput(
    name: str, n: int, fov_rad: float, range_max_m: float, n_ours: int, n_base: int, octomap: object | None, lidar: bool
) -> None:
    print(f"\n{name}: {n} beams, {math.degrees(fov_rad):.0f} deg, {range_max_m:g} m, {RES} m cells")
    poses_x = np.arange(max(n_ours, n_base), dtype=np.float64)
    scans = [street_ranges(x, 0.0, n, fov_rad, range_max_m) if lidar else np.full(n, 3.0) for x in poses_x]
    if lidar:
        how, convert = lidar_converter(fov_rad, range_max_m)
    else:
        how, convert = "numpy fan builder", (lambda r: fan_fences(r, fov_rad, range_max_m))
    print(f"  Fences from: {how}")
    sets = [convert(s).transformed(SE2(x, 0.0, 0.0), "map") for x, s in zip(poses_x, scans, strict=True)]

    grid = TiledGrid(RES, 256, "map")
    start = time.perf_counter()
    for f in sets[:n_ours]:
        grid.fuse(f)
    t_ours = (time.perf_counter() - start) / n_ours
    cells_ours = grid.cells_updated_total / n_ours
    batched = TiledGrid(RES, 256, "map")
    batched.fuse_many([(f, FuseOptions()) for f in sets[:1]])  # compile the batch kernel before timing
    batched = TiledGrid(RES, 256, "map")
    start = time.perf_counter()
    batched.fuse_many([(f, FuseOptions()) for f in sets[:n_ours]])
    t_many = (time.perf_counter() - start) / n_ours

    margin = range_max_m + 1.0
    cols = round((poses_x[-1] + 2 * margin) / RES)
    rows = round(2 * margin / RES)
    dense = np.zeros((rows, cols), dtype=np.float32)

    def to_cell(xy: NDArray[np.float64]) -> NDArray[np.int64]:
        return np.column_stack([np.floor((xy[:, 1] + margin) / RES), np.floor((xy[:, 0] + margin) / RES)]).astype(
            np.int64
        )

    cells_base = 0
    start = time.perf_counter()
    for x, s in list(zip(poses_x, scans, strict=True))[:n_base]:
        ends, hit = beam_ends(x, s, fov_rad, range_max_m)
        ((r0, c0),) = to_cell(np.array([[x, 0.0]])).tolist()
        cells_base += bresenham_fuse(dense, (r0, c0), to_cell(ends), hit)
    t_base = (time.perf_counter() - start) / n_base
    cells_base_per = cells_base / n_base

    print(f"  {'method':<34} {'readings/s':>11} {'Mcells/s':>9} {'cells/reading':>14} {'x Bresenham':>12}")

    def row(label: str, t: float, cells: float) -> None:
        print(f"  {label:<34} {1 / t:11.1f} {cells / t / 1e6:9.2f} {cells:14.0f} {t_base / t:12.2f}")

    row("fencesctl TiledGrid.fuse", t_ours, cells_ours)
    row("fencesctl TiledGrid.fuse_many", t_many, batched.cells_updated_total / n_ours)
    print(f"  fuse_many / fuse time per reading: {t_many / t_ours:.2f}x (same grid)")
    if octomap is not None:
        tree = octomap.OcTree(RES)  # type: ignore[attr-defined]
        start = time.perf_counter()
        for x, s in list(zip(poses_x, scans, strict=True))[:n_ours]:
            ends, hit = beam_ends(x, s, fov_rad, range_max_m)
            r = np.where(hit, 0.0, 1.0)
            # no-returns: push the end point past maxrange so the ray clears without a hit
            far = ends + (ends - np.array([x, 0.0])) * (0.05 * r)[:, None]
            cloud = np.column_stack([far, np.full(len(far), 0.05)])
            tree.insertPointCloud(cloud, np.array([x, 0.0, 0.05]), maxrange=range_max_m)
        t_octo = (time.perf_counter() - start) / n_ours
        row("(a) OctoMap insertPointCloud", t_octo, cells_base_per)
    row("(b) Python Bresenham, dense numpy", t_base, cells_base_per)
    print(f"  (ours over {n_ours} readings, Bresenham over {n_base}; OctoMap cells = Bresenham's estimate)")


def memory(n_readings: int, corner: bool) -> tuple[int, int, float, int]:
    """Peak traced bytes, final grid bytes, bounding-box dense bytes, tiles for a drive."""
    fov, r_max, n = math.radians(160), 20.0, 181
    grid = TiledGrid(RES, 256, "map")
    tracemalloc.start()
    for i in range(n_readings):
        if corner and i >= n_readings // 2:
            x, y, yaw = float(n_readings // 2), float(i - n_readings // 2), math.pi / 2
        else:
            x, y, yaw = float(i), 0.0, 0.0
        ranges = street_ranges(0.0, 0.0, n, fov, r_max)
        grid.fuse(fan_fences(ranges, fov, r_max).transformed(SE2(x, y, yaw), "map"))
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    x0, x1, y0, y1 = grid.bounds_m() or (0.0, 0.0, 0.0, 0.0)
    dense = (x1 - x0) / RES * (y1 - y0) / RES * (4 + 1)
    return peak, grid.nbytes, dense, grid.n_tiles


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer readings (smoke run)")
    args = parser.parse_args(argv)
    octomap = try_octomap()
    q = args.quick
    throughput("LiDAR sector", 1081, math.radians(160), 75.0, 3 if q else 20, 1 if q else 3, octomap, lidar=True)
    throughput(
        "Ultrasonic-sized fan", 61, math.radians(60), 5.0, 20 if q else 500, 10 if q else 200, octomap, lidar=False
    )

    print(
        "\nMemory of the tiled grid (256-cell tiles, float32 log-odds + bool observed), 160 deg / 20 m / 181-beam readings every metre"
    )
    short, long_ = (100, 1000) if q else (1000, 10000)
    results = {}
    for label, n_readings, corner in (
        (f"{short} m straight", short, False),
        (f"{long_} m straight", long_, False),
        (f"{long_} m with a corner", long_, True),
    ):
        results[label] = memory(n_readings, corner)
        peak, nbytes, dense, tiles = results[label]
        print(
            f"  {label:<22} tiles {tiles:6d}  grid {nbytes / 1e6:9.1f} MB  peak traced {peak / 1e6:9.1f} MB  dense bbox {dense / 1e6:11.1f} MB  (dense/tiled {dense / nbytes:8.1f})"
        )
    a, b = results[f"{short} m straight"], results[f"{long_} m straight"]
    print(
        f"  {long_} m / {short} m: grid bytes x{b[1] / a[1]:.2f}, peak traced x{b[0] / a[0]:.2f} (distance x{long_ / short:.0f})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
