"""Compiled per-cell loops of the rasteriser (numba), with the numpy code they replace as reference.

Why compiled: the fan certainty and the obstacle bands are a few dozen arithmetic steps per
cell; the clipped float32 logit of every observed cell is one step, but ``scipy.special.logit``
spends 60 ns a cell on it (2 ms of a 12 ms LiDAR set). In numpy each step is a pass over a temporary array of every cell (and, for the bands,
of every segment/cell pair), so a LiDAR reading spends its time allocating and re-reading
temporaries; one loop per cell does the same arithmetic once, in registers. The numpy versions
(``_fan_cells_numpy`` and ``_band_pairs_numpy`` in :mod:`fencesctl.fusion.rasterise`) stay as the reference the tests
compare these kernels against; they agree to float64 rounding (``exp`` may differ in the
last bit).

The fan loop finds each cell's boundary edge without trigonometry: the chain's angles become
pseudo-angles (:func:`_pseudo_angle`, ``dy / (|dx| + |dy|)`` folded by quadrant, the same order
as ``atan2``), unwrapped with the chain's own turn count, and each cell's pseudo-angle is
galloped to from the previous cell's edge and bisected (cells come row by row, so it is usually
the same edge or the next). The edge found is the reference's ``searchsorted`` edge except for
a cell within rounding of an edge's ray, where the certainty is continuous; the certainty
itself is the reference's arithmetic on that edge (on FR079 and the 300 s street the grids are
equal to those of the ``atan2`` loop bit for bit). This cut the fan loop from about 110 to 50 ns
of CPU per cell on FR079.

:func:`logit32` is ``scipy.special.logit`` of float32 values, computed as scipy computes it
(``log(x / (1 - x))`` in float32, ``log1p(s) - log1p(-s)`` with ``s = 2 (x - 0.5)`` for
``0.3 <= x <= 0.65``, through the same C library functions): it equals scipy on every float32 in
``[0.01, 0.99]`` (all 56 million of them, checked), and the tests compare the two.

:func:`fuse_sets` (``_fuse_loop``) takes a whole batch of sets (:mod:`fencesctl.fusion.batch`)
through the fan and band loops above, "occupied wins", the same logit and the clamped float32
add into the tiles, set after set in log order, touching only the cells each set observed. Why
compiled: per set, the numpy path ran a dozen steps over the set's window and one clamped add per
tile, each with a fixed cost larger than the arithmetic of a 4,600-cell LiDAR set; what cannot be
expressed as whole-array operations without a Python loop per set is the in-order clamped add
(the clamp after every set makes the result depend on the order). The per-set path
(:meth:`~fencesctl.fusion.tiled_grid.TiledGrid.fuse`) is its reference: the grids are equal bit
for bit (``tests/fusion/test_batch.py``).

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


def _pseudo_angle(dx: float, dy: float) -> float:  # pragma: no cover - compiled; run by the tests through numba
    """A monotone stand-in for ``atan2(dy, dx)`` in ``[-2, 2]`` (``+-pi`` -> ``+-2``, ``0`` -> ``0``) without trigonometry.

    ``dy / (|dx| + |dy|)`` folded by quadrant ("diamond angle"): the same order as ``atan2``
    (one compare per quadrant and a division), within 0.05 of ``2 atan2 / pi``.
    """
    s = abs(dx) + abs(dy)
    if s == 0.0:
        return 0.0
    q = 1.0 - dx / s
    return q if dy >= 0.0 else -q


_pseudo_compiled: Any = None


def _bind_fan() -> None:
    """Compile :func:`_pseudo_angle` and bind it where :func:`_fan_loop` looks it up (before that compiles)."""
    global _pseudo_compiled  # noqa: PLW0603 - bound before the caller compiles
    if _pseudo_compiled is None:
        _pseudo_compiled = _jit("pseudo", _pseudo_angle)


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
    # the chain's angles as pseudo-angles (_pseudo_angle, period 4), unwrapped as ``ang`` is: the
    # search of a cell's edge compares pseudo-angles, in the same order as the angles, so each
    # cell needs no atan2 (ties on an edge's ray may pick the neighbouring edge, where the
    # certainty is continuous)
    pa = np.empty(m)
    quarter = 2.0 / np.pi
    for k in range(m):
        q = _pseudo_compiled(chain[k, 0] - apex_u, chain[k, 1] - apex_v)
        pa[k] = q + 4.0 * np.floor((ang[k] * quarter - q) / 4.0 + 0.5)
    a0 = pa[0]
    last = 0  # the previous cell's index: neighbouring cells see nearly the same angle
    row_start = 0
    next_row = 0
    rr = 0
    for i in range(flat.shape[0]):
        f = flat[i]
        if f >= next_row or f < row_start:  # cells come row by row: one division per row
            rr = f // cols
            row_start = rr * cols
            next_row = row_start + cols
        cc = f - row_start
        dx = cc - apex_u
        dy = rr - apex_v
        # into the chain's unwrapped range, as rasterise._fan_cells_numpy does with the angle
        w = _pseudo_compiled(dx, dy) - a0 + 2.0
        w = w - 4.0 * math.floor(w / 4.0)
        theta = a0 + w - 2.0
        if theta < a0 - 1e-12:
            theta += 4.0
        # searchsorted(pa, theta, side="right") - 1 (the last index with pa <= theta, -1 if
        # none), galloped to from the previous cell's index and bisected; clipped to [0, m - 2]
        j = last
        if pa[j] <= theta:
            step = 1
            hi = j + 1
            while hi < m and pa[hi] <= theta:
                j = hi
                step *= 2
                hi = j + step
            hi = min(hi, m)
            while hi - j > 1:  # pa[j] <= theta < pa[hi] (or hi == m)
                mid = (j + hi) // 2
                if pa[mid] <= theta:
                    j = mid
                else:
                    hi = mid
        else:
            step = 1
            hi = j
            lo = j - 1
            while lo >= 0 and pa[lo] > theta:
                hi = lo
                step *= 2
                lo = hi - step
            lo = max(lo, -1)
            while hi - lo > 1:  # pa[lo] <= theta < pa[hi] (or lo == -1)
                mid = (lo + hi) // 2
                if pa[mid] <= theta:
                    lo = mid
                else:
                    hi = mid
            j = lo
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
        if not dx * dx + dy * dy > 1e-24:  # the apex's own cell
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
    _bind_fan()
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


# -- fan set-up ------------------------------------------------------------------------------------


def _fan_prep_loop(  # pragma: no cover - compiled; run by the tests through numba
    coords: NDArray[np.float64],
    uv: NDArray[np.float64],
    existence: NDArray[np.float64],
    ring_off: NDArray[np.int64],
    viewpoint: NDArray[np.float64],
    apex_in: NDArray[np.int64],
    out_off: NDArray[np.int64],
    chain: NDArray[np.float64],
    chain_c: NDArray[np.float64],
    ang: NDArray[np.float64],
    apex_uv: NDArray[np.float64],
    c_apex: NDArray[np.float64],
    ok: NDArray[np.bool_],
) -> None:
    two_pi = 2.0 * np.pi
    for q in range(ring_off.shape[0] - 1):
        a = ring_off[q]
        b = ring_off[q + 1]
        n = b - a
        ok[q] = False
        if n < 3:  # a chain of one vertex has no edge (rasterise.fan_chain)
            continue
        apex = apex_in[q]
        if apex < 0:  # the vertex at the viewpoint, as rasterise._fan_apex finds it
            best_d = np.inf
            for j in range(a, b):
                d = math.hypot(coords[j, 0] - viewpoint[q, 0], coords[j, 1] - viewpoint[q, 1])
                if d < best_d:
                    best_d = d
                    apex = j - a
            if not best_d <= 1e-6:
                continue
        o = out_off[q]
        m = n - 1
        au = uv[a + apex, 0]
        av = uv[a + apex, 1]
        for k in range(m):
            j = a + (apex + 1 + k) % n
            chain[o + k, 0] = uv[j, 0]
            chain[o + k, 1] = uv[j, 1]
            chain_c[o + k] = existence[j]
            ang[o + k] = math.atan2(uv[j, 1] - av, uv[j, 0] - au)
        # rasterise._unwrap (np.unwrap), step for step
        cum = 0.0
        prev = ang[o]
        for k in range(1, m):
            raw = ang[o + k]
            dd = raw - prev
            ddmod = np.mod(dd + np.pi, two_pi) - np.pi
            if ddmod == -np.pi and dd > 0:
                ddmod = np.pi
            corr = 0.0 if abs(dd) < np.pi else ddmod - dd
            cum += corr
            prev = raw
            ang[o + k] = raw + cum
        up = True
        down = True
        total = 0.0
        for k in range(1, m):
            step = ang[o + k] - ang[o + k - 1]
            up = up and step >= -1e-9
            down = down and step <= 1e-9
            total += step
        if not (up or down):
            continue
        if total < 0:
            chain[o : o + m] = chain[o : o + m][::-1].copy()
            chain_c[o : o + m] = chain_c[o : o + m][::-1].copy()
            ang[o : o + m] = ang[o : o + m][::-1].copy()
        apex_uv[q, 0] = au
        apex_uv[q, 1] = av
        c_apex[q] = existence[a + apex]
        ok[q] = True


FanChains = tuple[
    NDArray[np.int64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.bool_],
]
"""``(out_off, chain, chain_c, ang, apex_uv, c_apex, ok)`` of :func:`fan_chains`."""


def fan_chains(
    coords: NDArray[np.float64],
    uv: NDArray[np.float64],
    existence: NDArray[np.float64],
    ring_off: NDArray[np.int64],
    viewpoint: NDArray[np.float64],
    apex: NDArray[np.int64] | None = None,
) -> FanChains:
    """The far boundaries of many rings seen from their apex (``rasterise.fan_chain`` of each, compiled).

    Args:
        coords: ``(N, 2)`` ring vertices in metres (to find the apex at ``viewpoint``).
        uv: the same vertices in cell coordinates.
        existence: ``(N,)`` their certainties.
        ring_off: ``(R + 1,)`` ring offsets.
        viewpoint: ``(R, 2)`` each ring's viewpoint, metres.
        apex: ``(R,)`` apex index within each ring, or ``None`` to find the vertex within 1e-6 m
            of the viewpoint.

    Returns:
        ``(out_off, chain, chain_c, ang, apex_uv, c_apex, ok)``: ring ``q``'s chain is
        ``out_off[q]:out_off[q + 1]`` of ``chain``, ``chain_c`` and ``ang`` (non-decreasing
        unwrapped angles); ``ok[q]`` is false where the ring is not a fan.
    """
    sizes = np.diff(ring_off)
    out_off = np.concatenate([[0], np.cumsum(np.maximum(sizes - 1, 0))]).astype(np.int64)
    total = int(out_off[-1])
    rings = ring_off.size - 1
    out: FanChains = (
        out_off,
        np.zeros((total, 2)),
        np.zeros(total),
        np.zeros(total),
        np.zeros((rings, 2)),
        np.zeros(rings),
        np.zeros(rings, dtype=bool),
    )
    apex_in = np.full(rings, -1, dtype=np.int64) if apex is None else np.asarray(apex, dtype=np.int64)
    _jit("fanprep", _fan_prep_loop)(
        np.ascontiguousarray(coords, dtype=np.float64),
        np.ascontiguousarray(uv, dtype=np.float64),
        np.ascontiguousarray(existence, dtype=np.float64),
        np.asarray(ring_off, dtype=np.int64),
        np.ascontiguousarray(viewpoint, dtype=np.float64).reshape(-1, 2),
        apex_in,
        *out,
    )
    return out


# -- clipped float32 logit -------------------------------------------------------------------------


def _logit_one(p: float, lo: float, hi: float) -> np.float32:  # pragma: no cover - compiled; run by the tests
    """The float32 logit (scipy's formula) of ``p`` clipped to ``[lo, hi]``: the one copy, called by both loops below."""
    x = np.float32(min(max(p, lo), hi))
    if x < np.float32(0.3) or x > np.float32(0.65):
        return np.float32(np.log(x / (np.float32(1.0) - x)))
    s = np.float32(2.0) * (x - np.float32(0.5))
    return np.float32(np.log1p(s) - np.log1p(-s))


def _logit_loop(  # pragma: no cover - compiled; run by the tests through numba
    p: NDArray[np.float64], lo: float, hi: float, out: NDArray[np.float32]
) -> None:
    for i in range(p.shape[0]):
        out[i] = _logit_compiled(p[i], lo, hi)


def logit32(p: NDArray[np.float64], lo: float, hi: float) -> NDArray[np.float32]:
    """``scipy.special.logit(np.clip(p, lo, hi).astype(np.float32))`` in one pass (see the module docstring)."""
    out = np.empty(p.size, dtype=np.float32)
    _bind_helpers()
    _jit("logit", _logit_loop)(np.ascontiguousarray(p, dtype=np.float64).reshape(-1), float(lo), float(hi), out)
    return out


# -- a batch of sets, rasterised and fused in log order ---------------------------------------------

_fan_compiled: Any = None
_band_compiled: Any = None
_logit_compiled: Any = None


def _bind_helpers() -> None:
    """Compile the loops the batch and logit loops call, and bind them where those loops look them up."""
    global _fan_compiled, _band_compiled, _logit_compiled  # noqa: PLW0603 - bound before the callers compile
    if _logit_compiled is None:
        _bind_fan()
        _fan_compiled = _jit("fan", _fan_loop)
        _band_compiled = _jit("band", _band_loop)
        _logit_compiled = _jit("logit_one", _logit_one)


def _fuse_loop(  # pragma: no cover - compiled; run by the tests through numba  # noqa: C901
    s_lo: int,
    s_hi: int,
    row0: NDArray[np.int64],
    col0: NDArray[np.int64],
    rows: NDArray[np.int64],
    cols: NDArray[np.int64],
    piece_off: NDArray[np.int64],
    seg_off: NDArray[np.int64],
    flags: NDArray[np.int64],
    plane_mask: NDArray[np.int64],
    hold_off: NDArray[np.int64],
    flat_off: NDArray[np.int64],
    chain_lo: NDArray[np.int64],
    chain_hi: NDArray[np.int64],
    apex: NDArray[np.float64],
    c_apex: NDArray[np.float64],
    flat_all: NDArray[np.intp],
    val_all: NDArray[np.float64],
    chain: NDArray[np.float64],
    chain_c: NDArray[np.float64],
    chain_ang: NDArray[np.float64],
    p0: NDArray[np.float64],
    p1: NDArray[np.float64],
    s0: NDArray[np.float64],
    s1: NDArray[np.float64],
    e0: NDArray[np.float64],
    e1: NDArray[np.float64],
    boxes: NDArray[np.int64],
    prob: NDArray[np.float64],
    bounds: NDArray[np.float32],
    tile_keys: NDArray[np.int64],
    tile_slots: NDArray[np.int64],
    tiles_lo: NDArray[np.float32],
    tiles_obs: NDArray[np.bool_],
    touched: NDArray[np.bool_],
    tile_cells: int,
    n_planes: int,
    cert: NDArray[np.float64],
    band: NDArray[np.float64],
    reach: NDArray[np.bool_],
    listed: NDArray[np.bool_],
    cells: NDArray[np.intp],
    vals: NDArray[np.float64],
    lut: NDArray[np.int64],
    hold_buf: NDArray[np.float32],
    n_cells: NDArray[np.int64],
    hold_box: NDArray[np.int64],
) -> None:
    floor, cutoff, hit_p, miss_p, p_lo, p_hi = prob[0], prob[1], prob[2], prob[3], prob[4], prob[5]
    l_lo = bounds[0]
    l_hi = bounds[1]
    zero = np.float32(0.0)
    t_cells = tile_cells
    cur_lo = tiles_lo[0]
    cur_obs = tiles_obs[0]
    for s in range(s_lo, s_hi):
        width = cols[s]
        n_list = 0
        # a set whose free space is one fan (a LiDAR scan, an ultrasonic lobe): its cells are
        # updated straight from the fan loop's values, without the certainty scratch and the
        # cell list, unless a band reaches them (then they take the listed path below with the
        # same certainty); any other set lists every cell with the larger certainty of its pieces
        first = piece_off[s]
        direct = piece_off[s + 1] - first == 1 and chain_lo[first] >= 0
        n_direct = 0
        d_a = 0
        if direct:
            d_a = flat_off[first]
            n_direct = flat_off[first + 1] - d_a
            lo = chain_lo[first]
            hi = chain_hi[first]
            _fan_compiled(
                flat_all[d_a : d_a + n_direct],
                width,
                apex[first, 0],
                apex[first, 1],
                chain[lo:hi],
                chain_c[lo:hi],
                chain_ang[lo:hi],
                c_apex[first],
                vals[:n_direct],
            )
        for q in range(piece_off[s], piece_off[s + 1] if not direct else first):
            a = flat_off[q]
            b = flat_off[q + 1]
            if chain_lo[q] >= 0:
                lo = chain_lo[q]
                hi = chain_hi[q]
                _fan_compiled(
                    flat_all[a:b],
                    width,
                    apex[q, 0],
                    apex[q, 1],
                    chain[lo:hi],
                    chain_c[lo:hi],
                    chain_ang[lo:hi],
                    c_apex[q],
                    vals[: b - a],
                )
                for j in range(a, b):
                    i = flat_all[j]
                    v = vals[j - a]
                    cert[i] = max(cert[i], v)
                    if not listed[i]:
                        listed[i] = True
                        cells[n_list] = i
                        n_list += 1
            else:
                for j in range(a, b):
                    i = flat_all[j]
                    cert[i] = max(cert[i], val_all[j])
                    if not listed[i]:
                        listed[i] = True
                        cells[n_list] = i
                        n_list += 1
        # obstacle bands (the largest P(occ) of the segments reaching a cell)
        g0 = seg_off[s]
        g1 = seg_off[s + 1]
        if g1 > g0:
            _band_compiled(
                p0[g0:g1],
                p1[g0:g1],
                s0[g0:g1],
                s1[g0:g1],
                e0[g0:g1],
                e1[g0:g1],
                boxes[0, g0:g1],
                boxes[1, g0:g1],
                boxes[2, g0:g1],
                boxes[3, g0:g1],
                floor,
                cutoff,
                width,
                band,
                reach,
            )
            for g in range(g0, g1):
                for row in range(boxes[2, g], boxes[3, g] + 1):
                    for col in range(boxes[0, g], boxes[1, g] + 1):
                        i = row * width + col
                        if reach[i] and not listed[i]:
                            listed[i] = True
                            cells[n_list] = i
                            n_list += 1
        clears = (flags[s] & 1) != 0
        marks = (flags[s] & 2) != 0
        hold = (flags[s] & 4) != 0
        mask = plane_mask[s]
        h0 = hold_off[s]
        inv_width = 1.0 / width
        for rr in range(rows[s]):
            r = row0[s] + rr
            tr = r // t_cells
            lut[0, rr] = tr
            lut[1, rr] = r - tr * t_cells
        for cc in range(width):
            c = col0[s] + cc
            tc = c // t_cells
            lut[2, cc] = tc
            lut[3, cc] = c - tc * t_cells
        cur_tr = np.int64(-(1 << 40))
        cur_tc = np.int64(-(1 << 40))
        n_banded = 0  # cells of the direct fan that a band reached too
        for j in range(n_direct + n_list):
            if j < n_direct:
                i = flat_all[d_a + j]
                v = max(0.0, vals[j])  # the certainty scratch starts at 0: max(cert[i], v) of the listed path
                if listed[i]:  # a band reached it: its entry in the cell list takes it, with this certainty
                    cert[i] = v
                    n_banded += 1
                    continue
                p = 0.5 - (0.5 - miss_p) * v  # no band: the free branch below
            else:
                i = cells[j - n_direct]
                # occupied wins over free inside one reading (rasterise.rasterise_into)
                bp = band[i]
                p = 0.5 + (hit_p - 0.5) * (2.0 * (bp - 0.5)) if bp > 0.5 else 0.5 - (0.5 - miss_p) * cert[i]
            inc = _logit_compiled(p, p_lo, p_hi)
            # window row and column without an integer division per cell (the float quotient is
            # off by at most one), then the tile and the cell in it from the per-row/column tables
            rr = int(i * inv_width)
            if rr * width > i:
                rr -= 1
            elif (rr + 1) * width <= i:
                rr += 1
            cc = i - rr * width
            if hold:
                if inc > zero:
                    hold_buf[h0 + i] = inc
                    # the bounding box of the held cells (explain_away.split_patch crops to it)
                    hold_box[s, 0] = min(hold_box[s, 0], rr)
                    hold_box[s, 1] = max(hold_box[s, 1], rr)
                    hold_box[s, 2] = min(hold_box[s, 2], cc)
                    hold_box[s, 3] = max(hold_box[s, 3], cc)
                inc = min(inc, zero)
            if not clears:
                inc = max(inc, zero)
            if not marks:
                inc = min(inc, zero)
            tr = lut[0, rr]
            tc = lut[2, cc]
            if tr != cur_tr or tc != cur_tc:
                at = np.searchsorted(tile_keys, (tr + _KEY_OFFSET) * _KEY_SPAN + (tc + _KEY_OFFSET))
                cur_tr = tr
                cur_tc = tc
                cur_lo = tiles_lo[tile_slots[at]]
                cur_obs = tiles_obs[tile_slots[at]]
                touched[at] = True
            lr = lut[1, rr]
            lc = lut[3, cc]
            for plane in range(n_planes):
                if (mask >> plane) & 1:
                    y = cur_lo[plane, lr, lc] + inc
                    cur_lo[plane, lr, lc] = min(max(y, l_lo), l_hi)
            cur_obs[lr, lc] = True
            if j >= n_direct:  # the scratch back to its rest values (the direct cells never touched it)
                cert[i] = 0.0
                band[i] = 0.5
                reach[i] = False
                listed[i] = False
        n_cells[s] = n_direct - n_banded + n_list


_KEY_OFFSET = 1 << 30
_KEY_SPAN = 1 << 31


def tile_key(tile_row: int, tile_col: int) -> int:
    """The sortable int64 key of a tile that :func:`fuse_sets` looks tiles up by."""
    return (tile_row + _KEY_OFFSET) * _KEY_SPAN + (tile_col + _KEY_OFFSET)


def fuse_sets(*args: Any) -> None:
    """Rasterise and fuse a batch of sets in log order (the arguments of ``_fuse_loop``; see :mod:`fencesctl.fusion.batch`)."""
    _bind_helpers()
    _jit("fuse", _fuse_loop)(*args)


# -- filled cells of windows stacked on a shared canvas ----------------------------------------------


def _canvas_loop(  # pragma: no cover - compiled; run by the tests through numba
    canvas: NDArray[np.uint8],
    band: NDArray[np.int64],
    heights: NDArray[np.int64],
    widths: NDArray[np.int64],
    flat: NDArray[np.intp],
    counts: NDArray[np.int64],
) -> bool:
    n = 0
    width = canvas.shape[1]
    for j in range(heights.shape[0]):
        h = heights[j]
        w = widths[j]
        start = n
        for r in range(band[j], band[j + 1]):
            local = r - band[j]
            for c in range(width):
                if canvas[r, c] != 0:
                    if local >= h or c >= w:
                        return False
                    flat[n] = local * w + c
                    n += 1
        counts[j] = n - start
    return True


def canvas_cells(
    canvas: NDArray[np.uint8], band: NDArray[np.int64], heights: NDArray[np.int64], widths: NDArray[np.int64]
) -> tuple[NDArray[np.intp], NDArray[np.int64]] | None:
    """The set cells of windows stacked on ``canvas`` (window ``j`` in rows ``band[j]:band[j] + heights[j]``, columns ``:widths[j]``).

    Returns:
        ``(flat, counts)``: each window's set cells as sorted flat indices in that window,
        window after window, and how many each has; ``None`` if a set cell lies outside every
        window (in the rows between them or beyond a window's width).

    Why compiled: ``flatnonzero`` of the canvas and the mapping of every cell back to its window
    cost several numpy passes over all filled cells; one pass over the canvas bytes does both.
    """
    flat = np.empty(int(np.count_nonzero(canvas)), dtype=np.intp)
    counts = np.zeros(heights.size, dtype=np.int64)
    ok = _jit("canvas", _canvas_loop)(canvas, band, heights, widths, flat, counts)
    return (flat, counts) if ok else None
