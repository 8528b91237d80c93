"""The LiDAR model (:mod:`fencesctl.sensors.lidar`) over many scans at once.

:func:`convert_scans` gives, scan for scan, the sets and counters of
:meth:`LidarModel.convert_counted <fencesctl.sensors.lidar.LidarModel.convert_counted>`, but
computes the common case for all scans of a batch together: scans that share their beam
geometry (beam count, first angle, increment, range limits) are stacked into ``(B, n)``
arrays, and beam classification, dropouts, the free polygon with its shadow steps and the
obstacle clusters are each one vectorised pass over every beam of the group. Only the final
split into one :class:`~fencesctl.core.fences.Fences` per scan is per scan.

The batched path covers sector scans (less than 360 deg) without invalid beams and without
decimation (``max_error_m = 0``), e.g. every scan of FR079; any other scan (a 360 deg scan, an
invalid beam, a free polygon without area) is converted by the per-scan code, which stays the
reference the tests compare this module against.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from fencesctl.core.contours import ring_areas
from fencesctl.core.fences import Label
from fencesctl.core.readings import BeamStatus, LaserScanReading
from fencesctl.sensors.base import Conversion, Pool, free_and_obstacle_sets
from fencesctl.sensors.breakpoints import adaptive_breakpoints_of_beams, breakpoint_distance_m, cluster_offsets

if TYPE_CHECKING:
    from fencesctl.sensors.lidar import LidarModel

_FULL_TURN = 2.0 * math.pi
_HIT = int(BeamStatus.HIT)
_NO_RETURN = int(BeamStatus.NO_RETURN)
_INVALID = int(BeamStatus.INVALID)
_OBSTACLE = int(Label.OBSTACLE)
_FOV = int(Label.FIELD_OF_VIEW)


def convert_scans(model: LidarModel, readings: Sequence[LaserScanReading], *, source: str) -> list[Conversion]:
    """``[model.convert_counted(r, source=source) for r in readings]``, batched where it can be."""
    out: list[Conversion | None] = [None] * len(readings)
    if model.params.max_error_m <= 0:
        groups: dict[tuple[int, float, float, float, float], list[int]] = {}
        for i, r in enumerate(readings):
            key = (r.n_beams, r.angle_min_rad, r.angle_increment_rad, r.range_min_m, r.range_max_m)
            groups.setdefault(key, []).append(i)
        for rows in groups.values():
            if len(rows) < 2:
                continue
            for i, conversion in zip(rows, _convert_group(model, [readings[i] for i in rows], source), strict=True):
                out[i] = conversion
    return [c if c is not None else model.convert_counted(r, source=source) for c, r in zip(out, readings, strict=True)]


def _dropouts_2d(
    hit: NDArray[np.bool_], no_return: NDArray[np.bool_], ranges_m: NDArray[np.float64], shorter_than: int
) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Row by row what ``lidar._dropouts`` gives for one scan."""
    b, n = no_return.shape
    dropout = np.zeros((b, n), dtype=bool)
    clear = np.full((b, n), np.nan)
    if shorter_than <= 1 or not no_return.any():
        return dropout, clear
    padded = np.zeros((b, n + 2), dtype=np.int8)
    padded[:, 1:-1] = no_return
    edges = np.diff(padded, axis=1)  # (b, n + 1)
    rows_s, starts = np.nonzero(edges == 1)
    _, ends = np.nonzero(edges == -1)  # one past the run; runs pair up in row-major order
    inner = (starts > 0) & (ends < n) & (ends - starts < shorter_than)
    rows_s, starts, ends = rows_s[inner], starts[inner], ends[inner]
    bounded = hit[rows_s, starts - 1] & hit[rows_s, np.minimum(ends, n - 1)]
    rows_s, starts, ends = rows_s[bounded], starts[bounded], ends[bounded]
    if starts.size == 0:
        return dropout, clear
    lengths = ends - starts
    within = np.arange(int(lengths.sum())) - np.repeat(np.cumsum(lengths) - lengths, lengths)
    rr = np.repeat(rows_s, lengths)
    cc = np.repeat(starts, lengths) + within
    dropout[rr, cc] = True
    clear[rr, cc] = np.repeat(np.minimum(ranges_m[rows_s, starts - 1], ranges_m[rows_s, ends]), lengths)
    return dropout, clear


def _line_vertices(
    hit_range_m: NDArray[np.float64],
    hit_beam: NDArray[np.intp],
    angles_rad: NDArray[np.float64],
    hit_sigma_m: NDArray[np.float64],
    v_hit: NDArray[np.int64],
    single: NDArray[np.bool_],
    copies: NDArray[np.int64],
    half_rad: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """x, y and sigma of the polyline vertices: vertex ``v`` of hit ``v_hit[v]``.

    The per-scan rule (``lidar._obstacle_polylines``) puts a vertex at
    ``(r / cos(side)) * (cos, sin)(angle + side)``, ``side = 0`` except on the two vertices of a
    single hit (``-half``, ``+half``). With ``side = 0`` that is ``r * cos(angle)``,
    ``r * sin(angle + 0.0)`` exactly (``r / 1.0 == r``; ``angle + 0.0`` only turns ``-0.0``
    into ``0.0``, which ``cos`` does not see), so the trigonometry runs once per beam angle
    and per single-hit vertex instead of once per polyline vertex, with the same bits.
    """
    phi0 = angles_rad + 0.0
    cos_a = np.cos(phi0)
    sin_a = np.sin(phi0)
    lx = (hit_range_m * cos_a[hit_beam])[v_hit]
    ly = (hit_range_m * sin_a[hit_beam])[v_hit]
    ls = hit_sigma_m[v_hit]
    at = np.flatnonzero(np.repeat(single, copies))  # the two vertices of each single hit, in order
    if at.size:
        side = np.where(np.arange(at.size) % 2 == 0, -half_rad, half_rad)
        hits = v_hit[at]
        phi = angles_rad[hit_beam[hits]] + side
        along = hit_range_m[hits] / np.cos(side)
        lx[at] = along * np.cos(phi)
        ly[at] = along * np.sin(phi)
    return lx, ly, ls


def _convert_group(model: LidarModel, readings: list[LaserScanReading], source: str) -> list[Conversion | None]:
    """Scans of one beam geometry; ``None`` for a scan the batched path does not cover."""
    p = model.params
    first = readings[0]
    n = first.n_beams
    inc = first.angle_increment_rad
    full = n >= 3 and n * abs(inc) >= _FULL_TURN * (1.0 - 1e-6)
    if full or n < 2:
        return [None] * len(readings)
    max_range = p.max_range_m if p.max_range_m is not None else first.range_max_m
    if p.vanish_range_m is not None:
        vanish = p.vanish_range_m
    elif p.min_object_width_m is not None and abs(inc) > 0:
        vanish = min(max_range, p.min_object_width_m / abs(inc))
    else:
        vanish = max_range
    no_return_range = vanish if p.no_return_range_m is None else min(vanish, p.no_return_range_m)
    angles = first.angles_rad
    r = np.stack([rd.ranges_m for rd in readings])  # (B, n)
    with np.errstate(invalid="ignore"):
        is_hit = np.isfinite(r) & (r >= first.range_min_m) & (r <= first.range_max_m) & (r > 0)
        is_nr = (r == np.inf) | (np.isfinite(r) & (r > first.range_max_m))
        far = is_hit & (r > max_range)
    hit = is_hit & ~far
    no_return = (is_nr & ~is_hit) | far
    invalid = ~is_hit & ~is_nr
    usable = ~invalid.any(axis=1)
    dropout, dropout_range = _dropouts_2d(hit, no_return, r, p.min_no_return_beams)
    # -- free polygon: origin, one vertex per beam, shadow steps ----------------------------
    free_r = np.where(hit, r, np.where(dropout, dropout_range, no_return_range))
    bx = free_r * np.cos(angles)
    by = free_r * np.sin(angles)
    beam_sigma = np.where(hit, model.sigma_m(np.where(hit, r, 0.0)), 0.0)
    c = model.free_certainty(free_r, vanish)
    beam_ex = np.where(hit | dropout, c, p.no_return_certainty_fraction * c)
    beam_label = np.where(hit, _OBSTACLE, _FOV).astype(np.int8)
    rng = np.hypot(bx, by)
    ang = np.arctan2(by, bx)
    dphi = np.abs((ang[:, 1:] - ang[:, :-1] + np.pi) % (2.0 * np.pi) - np.pi)
    near = np.minimum(rng[:, :-1], rng[:, 1:])
    dist = np.hypot(bx[:, 1:] - bx[:, :-1], by[:, 1:] - by[:, :-1])
    dmax = breakpoint_distance_m(
        near, dphi, lambda_rad=math.radians(p.breakpoint_lambda_deg), sigma_r_m=p.range_sigma_m
    )
    step = np.zeros((len(readings), n), dtype=bool)  # a step vertex after beam j
    step[:, :-1] = (dist > dmax) & (np.abs(rng[:, :-1] - rng[:, 1:]) > 1e-9)
    mid = ang[:, :-1] + 0.5 * ((ang[:, 1:] - ang[:, :-1] + np.pi) % (2.0 * np.pi) - np.pi)
    # polygon area (shoelace over origin, beams, steps) must be > 0, as convert_counted checks
    poly_count = 1 + n + step.sum(axis=1)  # (B,)
    poly_offsets = np.concatenate([[0], np.cumsum(poly_count)]).astype(np.int64)
    slots = 1 + step.astype(np.int64)  # beam vertex plus its step
    beam_pos = poly_offsets[:-1, None] + 1 + np.cumsum(slots, axis=1) - slots  # (B, n) flat index of beam j
    total = int(poly_offsets[-1])
    px = np.zeros(total)
    py = np.zeros(total)
    ps = np.zeros(total)
    pe = np.empty(total)
    pl = np.empty(total, dtype=np.int8)
    pe[poly_offsets[:-1]] = p.free_certainty
    pl[poly_offsets[:-1]] = _FOV
    px[beam_pos] = bx
    py[beam_pos] = by
    ps[beam_pos] = beam_sigma
    pe[beam_pos] = beam_ex
    pl[beam_pos] = beam_label
    sb, sj = np.nonzero(step)
    at = beam_pos[sb, sj] + 1
    snear = near[sb, sj]
    smid = mid[sb, sj]
    px[at] = snear * np.cos(smid)
    py[at] = snear * np.sin(smid)
    pe[at] = model.free_certainty(snear, vanish)
    pl[at] = _FOV
    usable &= np.abs(ring_areas(np.column_stack([px, py]), poly_offsets)) > 1e-12
    # -- obstacles: clusters of consecutive hits ------------------------------------------------
    hb, hj = np.nonzero(hit)
    m = hb.size
    hr = r[hit]  # row-major, as np.nonzero(hit) orders hb, hj
    lam = math.radians(p.breakpoint_lambda_deg)
    breaks = adaptive_breakpoints_of_beams(hr, hj, angles, lambda_rad=lam, sigma_r_m=p.range_sigma_m)
    if m >= 2:
        cum_nr = np.cumsum(no_return.reshape(-1))
        flat_h = hb * n + hj
        breaks |= (cum_nr[flat_h[1:]] - cum_nr[flat_h[:-1]]) > 0
        breaks |= hb[1:] != hb[:-1]  # scans never join
    offsets = cluster_offsets(breaks, m) if m else np.zeros(1, dtype=np.int64)
    factor = model._edge_factor(offsets, False)
    sizes = np.diff(offsets)
    single = np.repeat(sizes == 1, sizes)
    copies = np.where(single, 2, 1)
    v_hit = np.repeat(np.arange(m), copies)
    v_ex = np.repeat(p.obstacle_certainty * factor, copies)
    lx, ly, ls = _line_vertices(
        hr, hj, angles, beam_sigma[hit], v_hit, single, copies, max(p.beam_divergence_rad, abs(inc)) / 2.0
    )
    line_offsets = np.concatenate([[0], np.cumsum(np.where(sizes == 1, 2, sizes))]).astype(np.int64)
    cluster_scan = hb[offsets[:-1]] if m else np.zeros(0, dtype=np.int64)
    first_cluster = np.searchsorted(cluster_scan, np.arange(len(readings) + 1))
    hits_per_scan = hit.sum(axis=1)
    nr_per_scan = no_return.sum(axis=1)
    dropout_per_scan = dropout.sum(axis=1)
    # -- one set per scan ---------------------------------------------------------------------
    kept = np.flatnonzero(usable)
    sets = free_and_obstacle_sets(
        Pool(np.column_stack([px, py]), poly_offsets, ps, pe, pl),
        kept,
        Pool(np.column_stack([lx, ly]), line_offsets, ls, v_ex),
        first_cluster[kept],
        first_cluster[kept + 1],
        stamps_ns=[readings[i].stamp_ns for i in kept.tolist()],
        frame_ids=[readings[i].frame_id for i in kept.tolist()],
        sources=[source] * kept.size,
    )
    built = dict(zip(kept.tolist(), sets, strict=True))
    out: list[Conversion | None] = []
    for i in range(len(readings)):
        fences = built.get(i)
        if fences is None:
            out.append(None)
            continue
        k = fences.n_contours
        counts = {
            "beams": n,
            "hits": int(hits_per_scan[i]),
            "no_return_beams": int(nr_per_scan[i]),
            "dropout_beams": int(dropout_per_scan[i]),
            "invalid_beams": 0,
            "free_polygons": 1,
            "obstacle_polylines": k - 1,
        }
        out.append(Conversion(fences, counts))
    return out
