"""Exact 2D ray casting against line segments (polygon edges), vectorised over rays x edges.

A ray starts at ``origin`` and runs along the unit vector ``(cos a, sin a)``; an edge is the
closed segment ``a -> b``. The hit distance is the exact solution of
``origin + t d = a + s (b - a)`` with ``t >= 0`` and ``0 <= s <= 1`` (two cross products), so a
wall at ``x = 5`` seen from the origin along angle ``a`` gives ``5 / cos a`` to rounding.
Rays are processed in chunks so that the ``(rays, edges)`` work arrays stay bounded, and each
chunk only looks at edges whose bounding box lies within ``max_range_m`` of its origins.
Edges parallel to a ray never hit it (a grazing ray meets the neighbouring edges at the vertex).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fencesctl.core.contours import segment_projection
from fencesctl.core.errors import FencesValidationError

NO_EDGE = -1
"""Edge index reported for a ray that hits nothing within range."""

DEFAULT_CHUNK_ELEMENTS = 1 << 18
"""Rays x edges evaluated at once (a few MB of float64 work arrays)."""


def cast_rays(
    origins_m: ArrayLike,
    angles_rad: ArrayLike,
    edges_m: ArrayLike,
    *,
    max_range_m: float = math.inf,
    chunk_elements: int = DEFAULT_CHUNK_ELEMENTS,
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Distance from each ray's origin to the first edge it meets.

    Args:
        origins_m: ``(B, 2)`` ray origins, metres, in the frame of the edges.
        angles_rad: ``(B,)`` ray directions, radians counter-clockwise from +x of that frame.
        edges_m: ``(E, 2, 2)`` segments ``[[ax, ay], [bx, by]]``, metres.
        max_range_m: hits further than this are ignored (and used to cull edges per chunk).
        chunk_elements: upper bound on rays x edges evaluated at once.

    Returns:
        ``(B,)`` hit distances in metres (``inf`` where nothing is hit within range) and
        ``(B,)`` index of the edge hit (:data:`NO_EDGE` where none).

    Raises:
        FencesValidationError: on mismatched shapes.
    """
    origins = np.asarray(origins_m, dtype=np.float64).reshape(-1, 2)
    angles = np.asarray(angles_rad, dtype=np.float64).reshape(-1)
    edges = np.asarray(edges_m, dtype=np.float64).reshape(-1, 2, 2)
    if origins.shape[0] != angles.shape[0]:
        msg = f"cast_rays: {origins.shape[0]} origins but {angles.shape[0]} angles"
        raise FencesValidationError(msg)
    n_rays = origins.shape[0]
    dist = np.full(n_rays, np.inf)
    hit = np.full(n_rays, NO_EDGE, dtype=np.int64)
    if n_rays == 0 or edges.shape[0] == 0:
        return dist, hit
    dirs = np.column_stack([np.cos(angles), np.sin(angles)])
    lo_e = edges.min(axis=1)
    hi_e = edges.max(axis=1)
    step = max(1, chunk_elements // edges.shape[0])
    for start in range(0, n_rays, step):
        sl = slice(start, min(start + step, n_rays))
        o = origins[sl]
        if math.isfinite(max_range_m):
            lo_o = o.min(axis=0) - max_range_m
            hi_o = o.max(axis=0) + max_range_m
            near = np.flatnonzero(np.all((hi_e >= lo_o) & (lo_e <= hi_o), axis=1))
        else:
            near = np.arange(edges.shape[0])
        if near.size == 0:
            continue
        d_c, i_c = _cast_chunk(o, dirs[sl], edges[near])
        found = i_c != NO_EDGE
        if math.isfinite(max_range_m):
            found &= d_c <= max_range_m
        dist[sl] = np.where(found, d_c, np.inf)
        hit[sl] = np.where(found, near[np.maximum(i_c, 0)], NO_EDGE)
    return dist, hit


def _cast_chunk(
    origins: NDArray[np.float64], dirs: NDArray[np.float64], edges: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    a = edges[None, :, 0, :]
    e = edges[None, :, 1, :] - edges[None, :, 0, :]
    w = a - origins[:, None, :]
    dx = dirs[:, 0:1]
    dy = dirs[:, 1:2]
    denom = dx * e[..., 1] - dy * e[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[..., 0] * e[..., 1] - w[..., 1] * e[..., 0]) / denom
        s = (w[..., 0] * dy - w[..., 1] * dx) / denom
    ok = (denom != 0.0) & (t >= 0.0) & (s >= 0.0) & (s <= 1.0)
    t = np.where(ok, t, np.inf)
    idx = np.argmin(t, axis=1)
    best = t[np.arange(t.shape[0]), idx]
    return best, np.where(np.isfinite(best), idx, NO_EDGE).astype(np.int64)


def cast_fans(
    origins_m: ArrayLike,
    headings_rad: ArrayLike,
    angle_min_rad: float,
    angle_increment_rad: float,
    n_rays: int,
    edges_m: ArrayLike,
    *,
    max_range_m: float = math.inf,
    chunk_pairs: int = DEFAULT_CHUNK_ELEMENTS,
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Ray casting for fans of regularly spaced rays sharing an origin (a scan, an ultrasonic fan).

    Ray ``k`` of fan ``i`` leaves ``origins_m[i]`` at angle
    ``headings_rad[i] + (angle_min_rad + k * angle_increment_rad)``. Each edge is only tested
    against the rays inside the angle it subtends from the origin (plus one ray either side,
    so that rounding never loses a hit) and only if it comes within ``max_range_m``; the hit
    itself is the exact intersection of :func:`cast_rays`, so both agree to rounding. The
    work is proportional to the rays times the edges they cross, not rays times all edges.

    Args:
        origins_m: ``(n, 2)`` fan origins, metres.
        headings_rad: ``(n,)`` fan headings, radians.
        angle_min_rad: angle of ray 0 relative to the heading, radians.
        angle_increment_rad: angle between consecutive rays (> 0), radians.
        n_rays: rays per fan.
        edges_m: ``(E, 2, 2)`` segments, metres.
        max_range_m: hits further than this are ignored.
        chunk_pairs: fans x edges examined at once.

    Returns:
        ``(n, n_rays)`` hit distances (``inf`` where none) and ``(n, n_rays)`` edge indices
        (:data:`NO_EDGE` where none).
    """
    origins = np.asarray(origins_m, dtype=np.float64).reshape(-1, 2)
    headings = np.asarray(headings_rad, dtype=np.float64).reshape(-1)
    edges = np.asarray(edges_m, dtype=np.float64).reshape(-1, 2, 2)
    if origins.shape[0] != headings.shape[0] or not angle_increment_rad > 0 or n_rays < 1:
        msg = (
            f"cast_fans: {origins.shape[0]} origins, {headings.shape[0]} headings, "
            f"angle_increment_rad {angle_increment_rad!r}, n_rays {n_rays!r}"
        )
        raise FencesValidationError(msg)
    n = origins.shape[0]
    dist = np.full(n * n_rays, np.inf)
    hit = np.full(n * n_rays, NO_EDGE, dtype=np.int64)
    if n == 0 or edges.shape[0] == 0:
        return dist.reshape(n, n_rays), hit.reshape(n, n_rays)
    step = max(1, chunk_pairs // edges.shape[0])
    for start in range(0, n, step):
        fans = np.arange(start, min(start + step, n))
        _fan_chunk(fans, origins, headings, angle_min_rad, angle_increment_rad, n_rays, edges, max_range_m, dist, hit)
    return dist.reshape(n, n_rays), hit.reshape(n, n_rays)


def _fan_chunk(
    fans: NDArray[np.int64],
    origins: NDArray[np.float64],
    headings: NDArray[np.float64],
    angle_min: float,
    inc: float,
    n_rays: int,
    edges: NDArray[np.float64],
    max_range_m: float,
    dist: NDArray[np.float64],
    hit: NDArray[np.int64],
) -> None:
    o = origins[fans]
    rel_a = edges[None, :, 0, :] - o[:, None, :]  # (F, E, 2)
    e = edges[:, 1, :] - edges[:, 0, :]  # (E, 2)
    # edges that pass within range of each fan's origin (the origin's distance to each edge)
    _, d2 = segment_projection(np.zeros(2), rel_a, rel_a + e[None])
    near = d2 <= max_range_m**2
    f_idx, e_idx = np.nonzero(near)
    if f_idx.size == 0:
        return
    pa = rel_a[f_idx, e_idx]
    pb = pa + e[e_idx]
    head = headings[fans[f_idx]]
    th_a = np.arctan2(pa[:, 1], pa[:, 0]) - head
    th_b = np.arctan2(pb[:, 1], pb[:, 0]) - head
    ccw = pa[:, 0] * pb[:, 1] - pa[:, 1] * pb[:, 0] >= 0
    lo = _wrap(np.where(ccw, th_a, th_b))
    width = np.mod(np.where(ccw, th_b, th_a) - lo, 2 * math.pi)
    width = np.where(width > math.pi, 0.0, width)  # degenerate (origin on the edge's line)
    starts: list[NDArray[np.int64]] = []
    counts: list[NDArray[np.int64]] = []
    for shift in (-2 * math.pi, 0.0, 2 * math.pi):  # the subtended interval may wrap past +-pi
        k0 = np.ceil((lo + shift - angle_min) / inc) - 1
        k1 = np.floor((lo + shift + width - angle_min) / inc) + 1
        k0 = np.clip(k0, 0, n_rays)
        k1 = np.clip(k1, -1, n_rays - 1)
        starts.append(k0.astype(np.int64))
        counts.append(np.maximum(k1 - k0 + 1, 0).astype(np.int64))
    k_start = np.concatenate(starts)
    k_count = np.concatenate(counts)
    pair = np.tile(np.arange(f_idx.size), 3)
    total = int(k_count.sum())
    if total == 0:
        return
    rep = np.repeat(np.arange(pair.size), k_count)
    first = np.concatenate([[0], np.cumsum(k_count)[:-1]])
    k = k_start[rep] + (np.arange(total) - first[rep])
    p = pair[rep]
    ang = head[p] + (angle_min + k * inc)
    dx, dy = np.cos(ang), np.sin(ang)
    ex, ey = e[e_idx[p], 0], e[e_idx[p], 1]
    wx, wy = pa[p, 0], pa[p, 1]
    denom = dx * ey - dy * ex
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (wx * ey - wy * ex) / denom
        s = (wx * dy - wy * dx) / denom
    ok = (denom != 0.0) & (t >= 0.0) & (s >= 0.0) & (s <= 1.0) & (t <= max_range_m)
    key = fans[f_idx[p[ok]]] * n_rays + k[ok]
    t = t[ok]
    np.minimum.at(dist, key, t)
    best = t == dist[key]
    hit[key[best]] = e_idx[p[ok]][best]


def _wrap(a: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.asarray(np.mod(a + math.pi, 2 * math.pi) - math.pi, dtype=np.float64)
