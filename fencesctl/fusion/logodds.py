"""Bayesian occupancy update in log-odds (Matthies & Elfes; paper section V).

A cell holds ``L = log(P / (1 - P))`` of its occupancy probability; the prior ``P = 0.5`` is
``L = 0``. Fusing an independent reading with inverse-sensor-model probability ``p`` adds
``logit(p)``. Addition commutes, so fusing readings in any order gives the same grid *as long
as the clamp does not bind*: the accumulated value is clipped after every update, and a
clipped sum depends on the order in which the terms arrived (e.g. ``+5, +5, -5`` clipped at
``+3.5`` ends at ``-1.5``, ``-5, +5, +5`` at ``+3.5``). With ``float32`` storage, two readings
fuse to bit-identical grids in either order; more readings agree to rounding.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import special

from fencesctl.fusion.params import FusionParams

NS_PER_S = 1_000_000_000


def logit(p: ArrayLike) -> NDArray[np.float64]:
    """Log-odds ``log(p / (1 - p))`` of probabilities ``p`` (any shape, ``p`` in ``[0, 1]``)."""
    return np.asarray(special.logit(np.asarray(p, dtype=np.float64)), dtype=np.float64)


def expit(logodds: ArrayLike) -> NDArray[np.float64]:
    """Probability ``1 / (1 + exp(-L))`` of log-odds ``L`` (any shape); inverse of :func:`logit`."""
    return np.asarray(special.expit(np.asarray(logodds, dtype=np.float64)), dtype=np.float64)


def clamp_bounds(params: FusionParams) -> tuple[float, float]:
    """``(L_min, L_max)`` log-odds bounds of the accumulated value (``logit`` of the clamp)."""
    return float(logit(params.clamp_min_p)), float(logit(params.clamp_max_p))


def decay_factor(elapsed_ns: ArrayLike, half_life_s: float | None) -> NDArray[np.float64]:
    """Factor ``0.5 ** (elapsed / half_life)`` that relaxes log-odds towards 0 (``P = 0.5``).

    Args:
        elapsed_ns: time since each cell was last observed, integer nanoseconds (any shape);
            negative values (time going backwards) count as 0.
        half_life_s: half-life in seconds, or ``None`` for no decay (factor 1).
    """
    dt = np.maximum(np.asarray(elapsed_ns, dtype=np.float64), 0.0)
    if half_life_s is None:
        return np.ones_like(dt)
    return np.asarray(np.exp2(-dt / (half_life_s * NS_PER_S)), dtype=np.float64)


def update(
    logodds: NDArray[np.float32],
    increment: NDArray[np.float32],
    bounds: tuple[float, float],
) -> None:
    """Fuse one patch in place: ``L = clip(L + l, L_min, L_max)``.

    Args:
        logodds: accumulated log-odds, ``float32`` array (a view into a tile is fine).
        increment: inverse-sensor-model log-odds ``l`` of the same shape; 0 means no evidence.
        bounds: ``(L_min, L_max)`` from :func:`clamp_bounds`.
    """
    np.add(logodds, increment, out=logodds)
    np.clip(logodds, np.float32(bounds[0]), np.float32(bounds[1]), out=logodds)
