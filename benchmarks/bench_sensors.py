"""Throughput of the sensor models (readings per second) against naive baselines in the same run.

LiDAR: :class:`fencesctl.sensors.LidarModel` on 1081-beam (270 deg, 0.25 deg) and 1800-beam
(360 deg, 0.2 deg) scans of a synthetic room with clutter, no-returns and invalid beams,
against a per-beam Python loop that builds the same free polygon (same labels, certainties,
sigmas, split at invalid beams) and the same breakpoint clusters.

Ultrasonic: :class:`fencesctl.sensors.UltrasonicModel` on single readings with 0, 1 and 3
echoes, against a baseline that finds the field-of-view boundary by one scalar root search
(``scipy.optimize.brentq``) per boundary angle; and ``convert_many`` on a batch of 252 readings
of 12 sensors (rates in readings per second) against ``convert_counted`` one reading at a time.
Sets: ``Fences.many`` splitting that batch's 252 sets off their pooled columns (validated once)
against the validating constructor per set (rates in sets per second).

Run: ``.venv/bin/python benchmarks/bench_sensors.py [--seconds 1.0]``.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np
from scipy import optimize

from fencesctl.core import ContourClass, ContourKind, Fences, Label, LaserScanReading, UltrasonicReading
from fencesctl.core.fences import FencesColumns
from fencesctl.sensors import LidarModel, LidarParams, UltrasonicModel


def room_scan(n: int, span_deg: float, seed: int = 0) -> LaserScanReading:
    """A scan of a 30 m x 18 m room with boxes, 5 % no-returns (dark objects) and 1 % NaN."""
    rng = np.random.default_rng(seed)
    full = span_deg >= 360.0
    inc = math.radians(span_deg) / (n if full else n - 1)
    ang = -math.radians(span_deg) / 2 + inc * np.arange(n)
    c, s = np.cos(ang), np.sin(ang)
    with np.errstate(divide="ignore"):
        tx = np.where(c > 0, 20.0 / c, np.where(c < 0, -10.0 / c, np.inf))
        ty = np.where(s > 0, 9.0 / s, np.where(s < 0, -9.0 / s, np.inf))
    r = np.minimum(tx, ty)
    for _ in range(8):  # boxes as range dips over a few degrees
        centre = rng.integers(0, n)
        width = rng.integers(5, 40)
        r[centre : centre + width] = np.minimum(r[centre : centre + width], rng.uniform(2.0, 12.0))
    r = r + rng.normal(0, 0.02, n)
    r[rng.random(n) < 0.05] = np.inf
    r[rng.random(n) < 0.01] = np.nan
    return LaserScanReading(0, "lidar", float(ang[0]), inc, 0.1, 30.0, r)


def naive_lidar(reading: LaserScanReading, params: LidarParams) -> Fences:
    """The per-beam loop users write: free polygon(s) + breakpoint clusters, one beam at a time."""
    n = reading.n_beams
    rmax = reading.range_max_m
    c0 = params.free_certainty
    lam = math.radians(params.breakpoint_lambda_deg)
    full = n * abs(reading.angle_increment_rad) >= 2 * math.pi * (1 - 1e-6)
    beams: list[tuple[float, float, float, float, int] | None] = []
    hits: list[tuple[int, float, float] | None] = []
    for i in range(n):
        r = float(reading.ranges_m[i])
        a = reading.angle_min_rad + i * reading.angle_increment_rad
        if math.isnan(r) or r == -math.inf or r <= 0 or r < reading.range_min_m:
            beams.append(None)
            hits.append(None)
        elif r == math.inf or r > rmax:
            beams.append((rmax * math.cos(a), rmax * math.sin(a), 0.0, 0.0, int(Label.FIELD_OF_VIEW)))
            hits.append(None)
        else:
            sigma = math.hypot(params.range_sigma_m, r * params.beam_divergence_rad / 2)
            beams.append((r * math.cos(a), r * math.sin(a), sigma, c0 * (1 - r / rmax), int(Label.OBSTACLE)))
            hits.append((i, r, a))
    contours: list[list[tuple[float, float, float, float, int]]] = []
    kinds: list[int] = []
    if full and all(b is not None for b in beams):
        contours.append([b for b in beams if b is not None])
        kinds.append(ContourKind.POLYGON)
    else:
        start = next((i for i, b in enumerate(beams) if b is None), 0) if full else 0
        run: list[tuple[float, float, float, float, int]] = []
        for k in range(n + 1):
            b = beams[(start + k) % n] if k < n else None
            if b is None:
                if len(run) >= 2:
                    contours.append([(0.0, 0.0, 0.0, c0, int(Label.FIELD_OF_VIEW)), *run])
                    kinds.append(ContourKind.POLYGON)
                run = []
            else:
                run.append(b)
    cluster: list[tuple[int, float, float]] = []
    last_no_return = -1
    for i in range(n):
        if beams[i] is not None and hits[i] is None:
            last_no_return = i
        h = hits[i]
        if h is None:
            continue
        if cluster:
            j, rp, ap = cluster[-1]
            dphi = abs(h[2] - ap)
            dist = math.sqrt(max(rp * rp + h[1] ** 2 - 2 * rp * h[1] * math.cos(dphi), 0.0))
            dmax = rp * math.sin(dphi) / math.sin(lam - dphi) + 3 * params.range_sigma_m if dphi < lam else -1.0
            if dist > dmax or last_no_return > j:
                contours.append(_polyline(cluster, params))
                kinds.append(ContourKind.POLYLINE)
                cluster = []
        cluster.append(h)
    if cluster:
        contours.append(_polyline(cluster, params))
        kinds.append(ContourKind.POLYLINE)
    rows = [v for c in contours for v in c]
    counts = [len(c) for c in contours]
    return Fences(
        coords=np.array([(v[0], v[1]) for v in rows]).reshape(-1, 2),
        offsets=np.concatenate([[0], np.cumsum(counts)]),
        sigma_m=np.array([v[2] for v in rows]),
        existence=np.array([v[3] for v in rows]),
        label=np.array([v[4] for v in rows]),
        kind=np.array(kinds),
        contour_class=np.array(
            [ContourClass.FREE_SPACE if k == ContourKind.POLYGON else ContourClass.OBSTACLE for k in kinds]
        ),
        contour_id=np.arange(len(contours)),
        parent_id=np.full(len(contours), -1),
    )


def _polyline(
    cluster: list[tuple[int, float, float]], params: LidarParams
) -> list[tuple[float, float, float, float, int]]:
    out = []
    m = len(cluster)
    pts = (
        cluster
        if m > 1
        else [(cluster[0][0], cluster[0][1], cluster[0][2]), (cluster[0][0], cluster[0][1], cluster[0][2])]
    )
    for k, (_, r, a) in enumerate(pts):
        d = min(k, len(pts) - 1 - k) if m > 1 else 0
        f = params.edge_certainty_fraction + (1 - params.edge_certainty_fraction) * min(d, 2) / 2
        sigma = math.hypot(params.range_sigma_m, r * params.beam_divergence_rad / 2)
        out.append((r * math.cos(a), r * math.sin(a), sigma, params.obstacle_certainty * f, int(Label.OBSTACLE)))
    return out


def naive_ultrasonic(model: UltrasonicModel, reading: UltrasonicReading) -> np.ndarray:
    """FoV boundary by one brentq root search per sampled angle (1 deg), cut at the first echo."""
    rad = model.radiator
    threshold = float(model.axis_level(reading.max_range_m))
    edge = float(optimize.brentq(lambda p: abs(float(rad.directivity(p))) - threshold, 0.0, rad.first_null_rad - 1e-12))
    out = [(0.0, 0.0)]
    first = float(reading.echoes_m[0]) if reading.echoes_m.size else math.inf
    for phi in np.linspace(-edge, edge, 2 * math.ceil(math.degrees(edge)) + 1):
        g = abs(float(rad.directivity(phi)))
        if g <= threshold:
            r = rad.near_field_peak_m
        else:
            r = float(
                optimize.brentq(
                    lambda x, g=g: float(model.axis_level(x)) * g - threshold,
                    rad.near_field_peak_m,
                    reading.max_range_m * 1.0000001,
                )
            )
        r = min(r, first)
        out.append((r * math.cos(phi), r * math.sin(phi)))
    return np.array(out)


def rate(fn: Callable[[], Any], seconds: float) -> float:
    """Calls per second of ``fn`` measured for about ``seconds``."""
    fn()
    count, t0 = 0, time.perf_counter()
    while True:
        fn()
        count += 1
        elapsed = time.perf_counter() - t0
        if elapsed >= seconds:
            return count / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=1.0, help="measuring time per case")
    parser.add_argument("--skip-lidar", action="store_true", help="only the ultrasonic cases")
    args = parser.parse_args()
    # the paper's semantics, which the naive loop implements: r_vanish at the maximum range,
    # every no-return beam clears to it at full certainty (the default clears 5 m at half); the
    # model also inserts step vertices at range jumps, which the comparison below leaves out
    params = LidarParams(
        min_object_width_m=None, min_no_return_beams=1, no_return_range_m=None, no_return_certainty_fraction=1.0
    )
    model = LidarModel(params)
    default_model = LidarModel()
    decimating = LidarModel(LidarParams(max_error_m=0.05))
    print(f"{'case':<44}{'model /s':>12}{'baseline /s':>14}{'ratio':>9}")
    for n, span in () if args.skip_lidar else ((1081, 270.0), (1800, 360.0)):
        rd = room_scan(n, span)
        ours, theirs = model.convert(rd, source="lidar"), naive_lidar(rd, params)
        # same free polygons (the naive loop does not join clusters across the 360 deg seam)
        free_ours = ours.select(ours.kind == ContourKind.POLYGON)
        free_theirs = theirs.select(theirs.kind == ContourKind.POLYGON)
        r_ours = np.hypot(*free_ours.coords.T)
        step = (free_ours.label == Label.FIELD_OF_VIEW) & (r_ours > 0) & ~np.isclose(r_ours, rd.range_max_m)
        assert np.allclose(free_ours.coords[~step], free_theirs.coords), (free_ours, free_theirs)
        assert np.allclose(free_ours.existence[~step], free_theirs.existence)
        a = rate(partial(default_model.convert, rd, source="lidar"), args.seconds)
        b = rate(partial(naive_lidar, rd, params), args.seconds)
        c = rate(partial(decimating.convert, rd, source="lidar"), args.seconds)
        print(f"{f'lidar {n} beams / {span:g} deg':<44}{a:>12.0f}{b:>14.0f}{a / b:>8.1f}x")
        print(f"{f'lidar {n} beams, decimated 5 cm':<44}{c:>12.0f}{b:>14.0f}{c / b:>8.1f}x")
    us = UltrasonicModel()
    for echoes in ((), (1.5,), (0.8, 1.9, 3.3)):
        rd_us = UltrasonicReading(0, "us", 0.5, 0.2, 5.0, np.array(echoes, dtype=float))
        a = rate(partial(us.convert, rd_us, source="us"), args.seconds)
        b = rate(partial(naive_ultrasonic, us, rd_us), args.seconds)
        print(f"{f'ultrasonic, {len(echoes)} echoes (baseline: FoV only)':<44}{a:>12.0f}{b:>14.0f}{a / b:>8.1f}x")
    # the batched model against its per-reading reference: 12 sensors x 21 readings (one pipeline
    # batch of 256), a third without echo, the others with one to three
    rng = np.random.default_rng(1)
    batch = [
        UltrasonicReading(i, f"us{i % 12}", 0.5, 0.2, 5.0, np.sort(rng.uniform(0.3, 4.9, i % 4))) for i in range(252)
    ]
    names = [r.frame_id for r in batch]
    a = rate(partial(us.convert_many, batch, source=names), args.seconds) * len(batch)
    b = rate(lambda: [us.convert_counted(r, source=r.frame_id) for r in batch], args.seconds) * len(batch)
    print(f"{'ultrasonic convert_many, 252 readings (vs one by one)':<44}{a:>12.0f}{b:>14.0f}{a / b:>8.1f}x")
    # the sets of that batch split off pooled columns (validated once) against the constructor per set
    sets = [c.fences for c in us.convert_many(batch, source=names)]

    def pooled(name: str) -> Any:
        return np.concatenate([getattr(f, name) for f in sets])

    sizes = np.concatenate([np.diff(f.offsets) for f in sets])
    columns = FencesColumns(
        coords=pooled("coords"),
        offsets=np.concatenate([[0], np.cumsum(sizes)]),
        sigma_m=pooled("sigma_m"),
        existence=pooled("existence"),
        label=pooled("label"),
        kind=pooled("kind"),
        contour_class=pooled("contour_class"),
        contour_id=pooled("contour_id"),
        parent_id=pooled("parent_id"),
    )
    bounds = np.concatenate([[0], np.cumsum([f.n_contours for f in sets])])
    stamps, frames, sources = [f.stamp_ns for f in sets], [f.frame_id for f in sets], [f.source for f in sets]
    views = [f.viewpoint for f in sets]
    a = rate(
        partial(Fences.many, columns, bounds, stamps_ns=stamps, frame_ids=frames, sources=sources, viewpoints=views),
        args.seconds,
    ) * len(sets)
    b = rate(
        lambda: [columns.set_of(bounds, i, stamps[i], frames[i], sources[i], views[i]) for i in range(len(sets))],
        args.seconds,
    ) * len(sets)
    print(f"{'Fences.many, 252 sets (vs Fences() per set)':<44}{a:>12.0f}{b:>14.0f}{a / b:>8.1f}x")


if __name__ == "__main__":
    main()
