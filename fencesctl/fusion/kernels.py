"""Compiled per-cell loops of the rasteriser (numba), with the numpy code they replace as reference.

Why compiled: the fan certainty and the obstacle bands are a few dozen arithmetic steps per
cell; the clipped float32 logit of every observed cell is one step, but ``scipy.special.logit``
spends 60 ns a cell on it (2 ms of a 12 ms LiDAR set). In numpy each step is a pass over a temporary array of every cell (and, for the bands,
of every segment/cell pair), so a LiDAR reading spends its time allocating and re-reading
temporaries; one loop per cell does the same arithmetic once, in registers. The numpy versions
(``_fan_cells_numpy`` and ``_band_pairs_numpy`` in :mod:`fencesctl.fusion.rasterise`) stay as the reference the tests
compare these kernels against; they agree to float64 rounding (``exp`` may differ in the
last bit).

:func:`logit32` is ``scipy.special.logit`` of float32 values, computed as scipy computes it
(``log(x / (1 - x))`` in float32, ``log1p(s) - log1p(-s)`` with ``s = 2 (x - 0.5)`` for
``0.3 <= x <= 0.65``, through the same C library functions): it equals scipy on every float32 in
``[0.01, 0.99]`` (all 56 million of them, checked), and the tests compare the two.

numba is imported on first use. Without it (or with ``FENCESCTL_NO_KERNELS=1`` in the
environment) :data:`available` is false and the rasteriser uses the numpy code.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

_compiled: dict[str, Callable[..., Any]] = {}
_state: dict[str, bool] = {}


def available() -> bool:
    """Whether the compiled kernels can be used (numba importable and not disabled)."""
    if "ok" not in _state:
        if os.environ.get("FENCESCTL_NO_KERNELS", "") not in ("", "0"):
            _state["ok"] = False
        else:
            try:
                import numba  # noqa: F401
            except ImportError:
                _state["ok"] = False
            else:
                _state["ok"] = True
    return _state["ok"]


def set_enabled(enabled: bool) -> bool:
    """Use the kernels (if numba imports) or the numpy reference; returns the previous setting (for tests)."""
    previous = available()
    _state.pop("ok")
    if not enabled:
        _state["ok"] = False
    return previous


def _jit(name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    if name not in _compiled:
        import numba

        _compiled[name] = cast("Callable[..., Any]", numba.njit(cache=True, nogil=True)(fn))
    return _compiled[name]


# -- obstacle bands ------------------------------------------------------------------------------


def _band_loop(  # pragma: no cover - compiled; run by the tests through numba
    p0: NDArray[np.float64],
    p1: NDArray[np.float64],
    s0: NDArray[np.float64],
    s1: NDArray[np.float64],
    e0: NDArray[np.float64],
    e1: NDArray[np.float64],
    c_lo: NDArray[np.int64],
    c_hi: NDArray[np.int64],
    r_lo: NDArray[np.int64],
    r_hi: NDArray[np.int64],
    floor: float,
    cutoff: float,
    cols: int,
    p_flat: NDArray[np.float64],
    reach_flat: NDArray[np.bool_],
) -> None:
    for k in range(p0.shape[0]):
        ax = p0[k, 0]
        ay = p0[k, 1]
        dx = p1[k, 0] - ax
        dy = p1[k, 1] - ay
        length2 = dx * dx + dy * dy
        for row in range(r_lo[k], r_hi[k] + 1):
            rel_y = row - ay
            for col in range(c_lo[k], c_hi[k] + 1):
                rel_x = col - ax
                along = (rel_x * dx + rel_y * dy) / length2 if length2 > 0 else 0.0
                t = min(max(along, 0.0), 1.0)
                ex = rel_x - t * dx
                ey = rel_y - t * dy
                dist2 = ex * ex + ey * ey
                sigma = max(s0[k] + (s1[k] - s0[k]) * t, floor)
                bound = cutoff * sigma
                if dist2 <= bound * bound:
                    cert = e0[k] + (e1[k] - e0[k]) * t
                    p = 0.5 + 0.5 * cert * math.exp(-dist2 / (2.0 * sigma * sigma))
                    i = row * cols + col
                    p_flat[i] = max(p_flat[i], p)
                    reach_flat[i] = True


def band_into(
    p0: NDArray[np.float64],
    p1: NDArray[np.float64],
    s0: NDArray[np.float64],
    s1: NDArray[np.float64],
    e0: NDArray[np.float64],
    e1: NDArray[np.float64],
    boxes: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]],
    floor: float,
    cutoff: float,
    cols: int,
    p_flat: NDArray[np.float64],
    reach_flat: NDArray[np.bool_],
) -> None:
    """Gaussian bands of segments ``p0 -> p1`` (cell coordinates) into ``p_flat`` (max) and ``reach_flat``.

    ``boxes`` is ``(c_lo, c_hi, r_lo, r_hi)``: each segment's inclusive cell box, already cut
    to the window. Same arithmetic as the numpy reference, one cell at a time.
    """
    c_lo, c_hi, r_lo, r_hi = boxes
    _jit("band", _band_loop)(
        np.ascontiguousarray(p0),
        np.ascontiguousarray(p1),
        s0,
        s1,
        e0,
        e1,
        c_lo,
        c_hi,
        r_lo,
        r_hi,
        float(floor),
        float(cutoff),
        int(cols),
        p_flat,
        reach_flat,
    )


# -- fans ----------------------------------------------------------------------------------------


def _fan_loop(  # pragma: no cover - compiled; run by the tests through numba
    flat: NDArray[np.intp],
    cols: int,
    apex_u: float,
    apex_v: float,
    chain: NDArray[np.float64],
    chain_c: NDArray[np.float64],
    ang: NDArray[np.float64],
    c_apex: float,
    out: NDArray[np.float64],
) -> None:
    m = ang.shape[0]
    a0 = ang[0]
    two_pi = 2.0 * np.pi
    last = 0  # the previous cell's index: neighbouring cells see nearly the same angle
    for i in range(flat.shape[0]):
        rr = flat[i] // cols
        cc = flat[i] - rr * cols
        dx = cc - apex_u
        dy = rr - apex_v
        rho = math.hypot(dx, dy)
        theta = math.atan2(dy, dx)
        # python-style modulo, as numpy's np.mod
        w = theta - a0 + np.pi
        w = w - two_pi * math.floor(w / two_pi)
        theta = a0 + w - np.pi
        if theta < a0 - 1e-12:
            theta += two_pi
        # searchsorted(ang, theta, side="right") - 1 (the last index with ang <= theta, -1 if
        # none; ang is non-decreasing), walked to from the previous cell's index instead of
        # bisected: cells come row by row, so the walk is a step or two; then clipped to [0, m - 2]
        j = last
        while j + 1 < m and ang[j + 1] <= theta:
            j += 1
        while j >= 0 and ang[j] > theta:
            j -= 1
        last = max(j, 0)
        e = min(max(j, 0), m - 2)
        ax = chain[e, 0]
        ay = chain[e, 1]
        abx = chain[e + 1, 0] - ax
        aby = chain[e + 1, 1] - ay
        det = dx * (-aby) + abx * dy
        rhs_x = ax - apex_u
        rhs_y = ay - apex_v
        ok = abs(det) > 1e-12
        safe = det if ok else 1.0
        t = (rhs_x * (-aby) + abx * rhs_y) / safe
        sp = (dx * rhs_y - dy * rhs_x) / safe if ok else 0.0
        sp = min(max(sp, 0.0), 1.0)
        c_b = chain_c[e] + (chain_c[e + 1] - chain_c[e]) * sp
        frac = min(1.0 / t, 1.0) if ok and t > 1e-12 else 1.0
        if not rho > 1e-12:
            frac = 0.0
        out[i] = c_apex + (c_b - c_apex) * frac


def fan_into(
    flat: NDArray[np.intp],
    cols: int,
    apex_uv: NDArray[np.float64],
    chain: NDArray[np.float64],
    chain_c: NDArray[np.float64],
    ang: NDArray[np.float64],
    c_apex: float,
) -> NDArray[np.float64]:
    """Fan certainty at filled cells ``flat`` (the loop of ``rasterise._fan_cells_numpy``).

    ``chain`` / ``chain_c`` / ``ang``: the far boundary from the apex, its certainties and its
    unwrapped, non-decreasing angles seen from the apex.
    """
    out = np.empty(flat.size, dtype=np.float64)
    _jit("fan", _fan_loop)(
        np.ascontiguousarray(flat, dtype=np.intp),
        int(cols),
        float(apex_uv[0]),
        float(apex_uv[1]),
        np.ascontiguousarray(chain, dtype=np.float64),
        np.ascontiguousarray(chain_c, dtype=np.float64),
        np.ascontiguousarray(ang, dtype=np.float64),
        float(c_apex),
        out,
    )
    return out


# -- clipped float32 logit -------------------------------------------------------------------------


def _logit_loop(  # pragma: no cover - compiled; run by the tests through numba
    p: NDArray[np.float64], lo: float, hi: float, out: NDArray[np.float32]
) -> None:
    low = np.float32(0.3)
    high = np.float32(0.65)
    one = np.float32(1.0)
    half = np.float32(0.5)
    two = np.float32(2.0)
    for i in range(p.shape[0]):
        x = np.float32(min(max(p[i], lo), hi))
        if x < low or x > high:
            out[i] = np.log(x / (one - x))
        else:
            s = two * (x - half)
            out[i] = np.log1p(s) - np.log1p(-s)


def logit32(p: NDArray[np.float64], lo: float, hi: float) -> NDArray[np.float32]:
    """``scipy.special.logit(np.clip(p, lo, hi).astype(np.float32))`` in one pass (see the module docstring)."""
    out = np.empty(p.size, dtype=np.float32)
    _jit("logit", _logit_loop)(np.ascontiguousarray(p, dtype=np.float64).reshape(-1), float(lo), float(hi), out)
    return out
