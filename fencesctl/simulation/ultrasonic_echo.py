"""Ultrasonic echo model: which surfaces echo, and which echoes the sensor reports.

The sound field is the piston radiator of :mod:`fencesctl.sensors.acoustics` (paper eq. 1-3).
A surface point at range ``r`` and angle ``phi`` (sensor frame, +x the acoustic axis) echoes
when ``p(r, phi) >= p(max_range, 0)``, the on-axis pressure at the configured maximum range,
which is the detection threshold the sensor model uses for its field of view, and when it is
the first surface along its ray from the sensor (visibility by ray casting). Side lobes count
by magnitude, as in the acoustics module.

Along the fan of rays the first-surface range is a function of angle; the sensor reports the
distinct *local minima* of that function among the echoing rays (the nearest point of each
surface in the beam), ascending, keeping a minimum only if it is at least ``gap_m`` beyond
every echo already kept, up to ``max_echoes``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fencesctl.sensors.acoustics import PistonRadiator


def threshold_pa(radiator: PistonRadiator, max_range_m: float) -> float:
    """Detection threshold: the on-axis pressure (eq. 1) at ``max_range_m``, pascal."""
    return float(radiator.on_axis_pressure(max_range_m))


def echoes_at(
    radiator: PistonRadiator, max_range_m: float, range_m: ArrayLike, angle_rad: ArrayLike, *, min_range_m: float = 0.0
) -> NDArray[np.bool_]:
    """Whether a surface point at ``(range_m, angle_rad)`` is loud enough to echo (eq. 3 vs threshold).

    Args:
        radiator: the transducer.
        max_range_m: the sensor's maximum range on the axis (sets the threshold).
        range_m: ranges, metres (``inf`` = no surface).
        angle_rad: angles off the axis, radians (broadcast with ``range_m``).
        min_range_m: blind zone; closer points never echo.

    Returns:
        Boolean array of the broadcast shape.
    """
    r = np.asarray(range_m, dtype=np.float64)
    a = np.asarray(angle_rad, dtype=np.float64)
    finite = np.isfinite(r) & (r >= min_range_m) & (np.abs(a) <= math.pi / 2)
    safe = np.where(finite, r, 1.0)
    loud = radiator.pressure(safe, a) >= threshold_pa(radiator, max_range_m)
    return np.asarray(finite & loud, dtype=bool)


def fov_range_m(radiator: PistonRadiator, max_range_m: float, angle_rad: ArrayLike) -> NDArray[np.float64]:
    """Outer boundary of the field of view at each angle: where ``p(r, phi)`` falls to the threshold.

    Beyond the near-field peak eq. 1 decreases monotonically with range, so the boundary is
    ``r = k R^2 / (4 asin(p_thr / (2 rho0 c v0 |Gamma(phi)|)))``; ``0`` where even the
    near-field peak is below the threshold (at and around the nulls of eq. 2).

    Args:
        radiator: the transducer.
        max_range_m: the sensor's maximum range on the axis.
        angle_rad: angles off the axis, radians.

    Returns:
        Boundary ranges, metres, shape of ``angle_rad``; ``max_range_m`` on the axis.
    """
    a = np.asarray(angle_rad, dtype=np.float64)
    ratio = threshold_pa(radiator, max_range_m) / radiator.amplitude_pa
    gamma = np.abs(radiator.directivity(a))
    inside = (gamma > ratio) & (np.abs(a) <= math.pi / 2)
    arg = np.arcsin(np.clip(ratio / np.where(inside, gamma, 1.0), 0.0, 1.0))
    with np.errstate(divide="ignore"):
        r = radiator.wavenumber_rad_m * radiator.radius_m**2 / (4.0 * arg)
    out = np.where(inside, np.minimum(r, max_range_m), 0.0)
    return np.asarray(out, dtype=np.float64)


def ray_fan_rad(step_rad: float) -> NDArray[np.float64]:
    """``(n,)`` regular ray angles over ``[-pi/2, pi/2]`` (the half space in front of the membrane)."""
    n = math.floor(math.pi / step_rad + 1e-9) // 2
    return np.asarray(step_rad * np.arange(-n, n + 1, dtype=np.float64), dtype=np.float64)


def lobes(active: NDArray[np.bool_]) -> list[NDArray[np.int64]]:
    """Index runs of consecutive ``True`` rays (the main lobe and side lobes of the fan)."""
    a = np.concatenate([[False], np.asarray(active, dtype=bool), [False]])
    edges = np.flatnonzero(np.diff(a.astype(np.int8)))
    return [np.arange(lo, hi, dtype=np.int64) for lo, hi in zip(edges[0::2], edges[1::2], strict=True)]


def select_echoes(
    echo_range_m: ArrayLike, *, max_echoes: int = 3, gap_m: float = 0.3
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The echoes a sensor reports from the first-surface ranges of its ray fan.

    Args:
        echo_range_m: ``(R, n)`` per reading and ray (rays in angular order) the range of the
            first surface if it echoes, ``inf`` otherwise.
        max_echoes: echoes reported per reading at most.
        gap_m: two reported echoes differ by at least this, metres.

    Returns:
        ``(R, max_echoes)`` echo ranges ascending, ``NaN``-padded, and ``(R, max_echoes)`` the
        ray index of each echo (``-1`` for padding).
    """
    m = np.asarray(echo_range_m, dtype=np.float64)
    m = m.reshape(-1, m.shape[-1]) if m.ndim else m.reshape(1, 1)
    n_read, n_ray = m.shape
    inf_col = np.full((n_read, 1), np.inf)
    left = np.hstack([inf_col, m[:, :-1]])
    right = np.hstack([m[:, 1:], inf_col])
    minima = np.isfinite(m) & (m < left) & (m <= right)
    cand = np.where(minima, m, np.inf)
    order = np.argsort(cand, axis=1, kind="stable")
    n_cand = min(n_ray, max(int(minima.sum(axis=1).max(initial=0)), 1))
    order = order[:, :n_cand]
    ranges = np.take_along_axis(cand, order, axis=1)
    out = np.full((n_read, max_echoes), np.nan)
    idx = np.full((n_read, max_echoes), -1, dtype=np.int64)
    count = np.zeros(n_read, dtype=np.int64)
    last = np.full(n_read, -np.inf)
    rows = np.arange(n_read)
    for k in range(n_cand):  # a handful of candidate columns, vectorised over readings
        r = ranges[:, k]
        keep = np.isfinite(r) & (r - last >= gap_m) & (count < max_echoes)
        sel = rows[keep]
        out[sel, count[keep]] = r[keep]
        idx[sel, count[keep]] = order[keep, k]
        last = np.where(keep, r, last)
        count += keep
    return out, idx
