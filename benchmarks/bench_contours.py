"""The shared contour kernel's Douglas-Peucker against GEOS (``shapely.simplify``) in the same run.

Two inputs, both as ragged coords + offsets:

* **scans** - 50 LiDAR-like free polygons of 721 vertices (a sensor origin and 720 beams with a
  random-walk range) and a polyline of 240 vertices each, simplified all at once as open chains
  with the origin fixed (what the LiDAR model's decimation does);
* **grid rings** - every ring ``cv2.findContours`` traces in a 400 x 400 blobby free mask
  (what extraction simplifies), on the cell lattice, as rings.

The baseline is ``shapely.simplify(..., preserve_topology=False)`` (GEOS' Douglas-Peucker, one
vectorised call over an array of geometries, geometry construction not timed). It keeps no
indices and knows no fixed vertices, so it is a speed reference, not the same output; the
printed vertex counts show how close the two simplifications are. Ratios are kernel time over
GEOS time (below 1: the kernel is faster).

Run: ``.venv/bin/python benchmarks/bench_contours.py [--repeat 5]``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from functools import partial

import cv2
import numpy as np
import shapely
from numpy.typing import NDArray
from scipy.ndimage import gaussian_filter

from fencesctl.core.contours import simplify_keep_mask


def scans(seed: int = 0) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.bool_], NDArray[np.bool_]]:
    rng = np.random.default_rng(seed)
    parts, sizes = [], []
    for _ in range(50):
        phi = np.linspace(-2.0, 2.0, 720)
        r = 8.0 + np.cumsum(rng.normal(0.0, 0.05, 720))
        poly = np.vstack([[0.0, 0.0], np.column_stack([r * np.cos(phi), r * np.sin(phi)])])
        line = poly[1::3] * 0.97
        parts += [poly, line]
        sizes += [poly.shape[0], line.shape[0]]
    coords = np.concatenate(parts)
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    fixed = np.zeros(coords.shape[0], dtype=bool)
    fixed[offsets[:-1:2]] = True  # each polygon's origin
    return coords, offsets, np.zeros(len(sizes), dtype=bool), fixed


def grid_rings(seed: int = 0) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.bool_], NDArray[np.bool_]]:
    rng = np.random.default_rng(seed)
    field = gaussian_filter(rng.normal(size=(400, 400)), 4.0)
    mask = (field > 0).astype(np.uint8)
    contours, _ = cv2.findContours(mask, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    rings = [c.reshape(-1, 2).astype(np.float64) for c in contours if len(c) >= 4]
    coords = np.concatenate(rings)
    offsets = np.concatenate([[0], np.cumsum([r.shape[0] for r in rings])]).astype(np.int64)
    return coords, offsets, np.ones(len(rings), dtype=bool), np.zeros(coords.shape[0], dtype=bool)


def best_of(repeat: int, fn: Callable[[], object]) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="timed repetitions; the best is reported")
    args = parser.parse_args()
    print(
        f"{'input':<11} {'tol':>5} {'vertices':>9} {'kernel s':>9} {'GEOS s':>8} {'ratio':>6} {'kept':>7} {'GEOS kept':>9}"
    )
    for name, make, tolerances in (("scans", scans, (0.02, 0.1)), ("grid rings", grid_rings, (0.5, 1.0))):
        coords, offsets, closed, fixed = make()
        counts = np.diff(offsets)
        vertex_contour = np.repeat(np.arange(counts.size), counts)
        if closed.all():
            geoms = shapely.linearrings(coords, indices=vertex_contour)
        else:
            geoms = shapely.linestrings(coords, indices=vertex_contour)
        for tol in tolerances:
            keep = simplify_keep_mask(coords, offsets, closed, tol, fixed)
            simple = shapely.simplify(geoms, tol, preserve_topology=False)
            t_kernel = best_of(args.repeat, partial(simplify_keep_mask, coords, offsets, closed, tol, fixed))
            t_geos = best_of(args.repeat, partial(shapely.simplify, geoms, tol, preserve_topology=False))
            geos_kept = int(shapely.get_num_coordinates(simple).sum()) - (int(closed.sum()) if closed.all() else 0)
            print(
                f"{name:<11} {tol:>5} {coords.shape[0]:>9} {t_kernel:>9.4f} {t_geos:>8.4f} "
                f"{t_kernel / t_geos:>6.2f} {int(keep.sum()):>7} {geos_kept:>9}"
            )


if __name__ == "__main__":
    main()
