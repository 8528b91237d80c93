"""Adaptive breakpoint detector for clustering consecutive LiDAR hits (Borges & Aldon, 2004).

Two consecutive points ``(r_{n-1}, phi_{n-1})`` and ``(r_n, phi_n)`` of a scan belong to the
same object unless their Euclidean distance exceeds

``D_max = r_{n-1} sin(dphi) / sin(lambda - dphi) + 3 sigma_r``

where ``dphi = |phi_n - phi_{n-1}|`` and ``lambda`` is the worst incidence angle of a surface
that should still count as connected (default 10 deg). The first term is the distance to the
next beam along a line that meets beam ``n-1`` at angle ``lambda``; the second absorbs range
noise. Pairs with ``dphi >= lambda`` always break. Used by the LiDAR model (paper section
IV-B, "some more work is necessary", cluster -> polyline).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["adaptive_breakpoints", "adaptive_breakpoints_of_beams", "breakpoint_distance_m", "cluster_offsets"]


def breakpoint_distance_m(
    previous_range_m: ArrayLike, angle_step_rad: ArrayLike, *, lambda_rad: float, sigma_r_m: float
) -> NDArray[np.float64]:
    """``D_max`` of Borges & Aldon for each pair of consecutive points.

    Args:
        previous_range_m: ``(M,)`` range of the earlier point of each pair, metres.
        angle_step_rad: ``(M,)`` absolute angle between the two beams, radians.
        lambda_rad: the incidence-angle parameter ``lambda``, radians, in ``(0, pi/2]``.
        sigma_r_m: range noise standard deviation, metres.

    Returns:
        ``(M,)`` threshold distances, metres (``-inf`` where ``dphi >= lambda``: always a break).
    """
    r = np.asarray(previous_range_m, dtype=np.float64)
    dphi = np.abs(np.asarray(angle_step_rad, dtype=np.float64))
    return _distance_m(r, dphi, np.sin(dphi), np.sin(lambda_rad - dphi), lambda_rad=lambda_rad, sigma_r_m=sigma_r_m)


def _distance_m(
    r: NDArray[np.float64],
    dphi: NDArray[np.float64],
    sin_dphi: NDArray[np.float64],
    sin_room: NDArray[np.float64],
    *,
    lambda_rad: float,
    sigma_r_m: float,
) -> NDArray[np.float64]:
    """``D_max`` from ``sin(dphi)`` and ``sin(lambda - dphi)`` (``sin_room``, used where ``dphi < lambda``)."""
    ok = dphi < lambda_rad
    denom = np.where(ok, sin_room, 1.0)
    d = r * sin_dphi / denom + 3.0 * sigma_r_m
    return np.asarray(np.where(ok, d, -np.inf), dtype=np.float64)


def adaptive_breakpoints(
    ranges_m: ArrayLike, angles_rad: ArrayLike, *, lambda_rad: float, sigma_r_m: float
) -> NDArray[np.bool_]:
    """Where consecutive points of a scan separate into different clusters.

    Args:
        ranges_m: ``(n,)`` ranges of the points in scan order (hits only), metres.
        angles_rad: ``(n,)`` beam angles of the points, radians, sensor frame.
        lambda_rad: incidence-angle parameter ``lambda``, radians.
        sigma_r_m: range noise standard deviation, metres.

    Returns:
        ``(n - 1,)`` booleans, ``True`` at ``i`` when points ``i`` and ``i + 1`` are separated.
    """
    r = np.asarray(ranges_m, dtype=np.float64).reshape(-1)
    phi = np.asarray(angles_rad, dtype=np.float64).reshape(-1)
    if r.size < 2:
        return np.zeros(0, dtype=bool)
    dphi = np.abs(np.diff(phi))
    return _breaks(r, dphi, np.cos(dphi), np.sin(dphi), np.sin(lambda_rad - dphi), lambda_rad, sigma_r_m)


def _breaks(
    r: NDArray[np.float64],
    dphi: NDArray[np.float64],
    cos_dphi: NDArray[np.float64],
    sin_dphi: NDArray[np.float64],
    sin_room: NDArray[np.float64],
    lambda_rad: float,
    sigma_r_m: float,
) -> NDArray[np.bool_]:
    # law of cosines: distance between consecutive points
    dist = np.sqrt(np.maximum(r[:-1] ** 2 + r[1:] ** 2 - 2.0 * r[:-1] * r[1:] * cos_dphi, 0.0))
    dmax = _distance_m(r[:-1], dphi, sin_dphi, sin_room, lambda_rad=lambda_rad, sigma_r_m=sigma_r_m)
    return np.asarray(dist > dmax, dtype=bool)


def adaptive_breakpoints_of_beams(
    ranges_m: ArrayLike, beam: ArrayLike, beam_angles_rad: ArrayLike, *, lambda_rad: float, sigma_r_m: float
) -> NDArray[np.bool_]:
    """:func:`adaptive_breakpoints` of points on the beams of a scan, with the same bits.

    Point ``i`` lies on beam ``beam[i]`` (``beam_angles_rad[beam[i]]``); the points of several
    scans of one beam geometry may follow each other (their pairs are computed like any other).
    The angle step of a pair of neighbouring beams (``beam[i + 1] = beam[i] + 1``, nearly every
    pair of a scan's hits) is the same subtraction for every scan, so its cosine and sines are
    computed once per beam, not once per pair; other pairs are computed as they come.

    Args:
        ranges_m: ``(m,)`` ranges of the points, metres.
        beam: ``(m,)`` beam index of each point.
        beam_angles_rad: ``(n,)`` angle of each beam, radians.
        lambda_rad: incidence-angle parameter ``lambda``, radians.
        sigma_r_m: range noise standard deviation, metres.

    Returns:
        ``(m - 1,)`` booleans, as :func:`adaptive_breakpoints` of ``ranges_m, beam_angles_rad[beam]``.
    """
    r = np.asarray(ranges_m, dtype=np.float64).reshape(-1)
    j = np.asarray(beam, dtype=np.intp).reshape(-1)
    angles = np.asarray(beam_angles_rad, dtype=np.float64).reshape(-1)
    if r.size < 2:
        return np.zeros(0, dtype=bool)
    dphi = np.abs(np.diff(angles[j]))
    step = np.abs(np.diff(angles))  # (n - 1,): dphi of a pair of neighbouring beams, the same operands
    if step.size == 0:  # one beam: no pair of neighbours
        step = np.zeros(1)
    # every pair first as if it were a pair of neighbours, then the few others computed as they come
    at = np.minimum(j[:-1], step.size - 1)
    cos_dphi = np.take(np.cos(step), at)
    sin_dphi = np.take(np.sin(step), at)
    sin_room = np.take(np.sin(lambda_rad - step), at)
    other = np.flatnonzero((j[1:] - j[:-1]) != 1)
    rest = dphi[other]
    cos_dphi[other] = np.cos(rest)
    sin_dphi[other] = np.sin(rest)
    sin_room[other] = np.sin(lambda_rad - rest)
    return _breaks(r, dphi, cos_dphi, sin_dphi, sin_room, lambda_rad, sigma_r_m)


def cluster_offsets(breaks: ArrayLike, n: int) -> NDArray[np.int64]:
    """Cluster boundaries from break flags.

    Args:
        breaks: ``(n - 1,)`` flags from :func:`adaptive_breakpoints`.
        n: number of points.

    Returns:
        ``(C + 1,)`` offsets: cluster ``c`` holds points ``offsets[c]:offsets[c + 1]``.
    """
    b = np.asarray(breaks, dtype=bool).reshape(-1)
    if n == 0:
        return np.zeros(1, dtype=np.int64)
    return np.concatenate([[0], np.flatnonzero(b) + 1, [n]]).astype(np.int64)
