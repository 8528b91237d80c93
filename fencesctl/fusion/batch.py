"""Fuse a batch of sets in one compiled pass: the same grid as one :meth:`TiledGrid.fuse` per set.

Per set, :meth:`~fencesctl.fusion.tiled_grid.TiledGrid.fuse` runs a dozen numpy steps over
the set's window (fill, fan certainty, bands, probabilities, logit, one clamped add per tile)
and pays each step's fixed cost: about 3 ms a LiDAR set for some 4,600 observed cells. Here
a batch of sets is prepared with a few numpy calls over the concatenated columns of all its
sets (windows, cell coordinates, obstacle segments and their boxes), the fans of all its sets
are filled by OpenCV on shared canvases (:func:`_fill_fans`: exactly the cells
:func:`~fencesctl.core.contours.fill_rings` gives, one ``cv2.fillPoly`` per canvas), and one compiled
call (:func:`fencesctl.fusion.kernels.fuse_sets`) then takes every set in log order through
fan certainty, bands, "occupied wins", the clipped logit and the clamped add into the tiles,
touching only the cells the set observed.

**Same grid.** The arithmetic per cell is that of the per-set path (the same compiled fan and
band loops, the same logit, float32 add and clamp), applied set after set in log order with
the clamp after every set, so the grid equals the per-set grid (the tests compare them bit for
bit on hand-built, generated and sample-log sets). What stays per set, and why:

* Repeated views (``_repeats_view``) and the frame and layer checks run per set before it is
  batched, in log order, as in ``fuse``.
* Free polygons that are not fans (holes, no viewpoint, a far boundary that is not angularly
  monotone) keep the scanline interpolation of :func:`~fencesctl.fusion.rasterise.free_certainty`,
  computed for their set in numpy; the batch takes the resulting certainties as they are.
* Sensors that ``explains_away``: the free part is fused in the batch; the positive increments
  are written to a buffer, and the held obstacle patch is cut from it as
  :func:`~fencesctl.fusion.explain_away.split_patch` cuts it in ``fuse`` (cropped to the
  bounding box of the held cells, which the kernel keeps while writing them). A batch ends before any
  set at whose stamp held evidence falls due, so :meth:`TiledGrid.flush` fuses it at the same
  point of the log, on the same grid, as the per-set path.
* With decay (``fusion.decay_half_life_s``) or without the compiled kernels
  (``FENCESCTL_NO_KERNELS=1``) every set goes through ``fuse``, the reference.
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np
from numpy.typing import NDArray

from fencesctl.core.contours import fill_rings
from fencesctl.core.contours import segments as contour_segments
from fencesctl.core.errors import FencesValidationError
from fencesctl.core.fences import NO_PARENT, ContourClass, ContourKind, Fences
from fencesctl.core.grid import GridSpec
from fencesctl.core.memory import check_allocation
from fencesctl.fusion import kernels
from fencesctl.fusion.explain_away import Beyond, HeldEchoes
from fencesctl.fusion.rasterise import (
    _BYTES_PER_CELL,
    _CHECKED_CELLS,
    Patch,
    _free_certainty,
)

if TYPE_CHECKING:
    from fencesctl.fusion.tiled_grid import TiledGrid

_POLYGON = int(ContourKind.POLYGON)
_FREE = int(ContourClass.FREE_SPACE)
_OBSTACLE = int(ContourClass.OBSTACLE)
"""Plain ints of the enum members (an enum attribute costs a microsecond, and these run per set)."""

BATCH_SETS = 256
"""Sets rasterised and fused per compiled call (bounds the batch's transient memory)."""


@dataclass(frozen=True)
class FuseOptions:
    """What one set may change in the grid: the keyword arguments of :meth:`TiledGrid.fuse`."""

    sees: Collection[str] | None = None
    clears: bool = True
    marks: bool = True
    explains_away: bool = False


class SetFuseError(FencesValidationError):
    """A set of a batch could not be fused; ``source`` names its source (the message says why)."""

    def __init__(self, message: str, source: str) -> None:
        super().__init__(message)
        self.source = source


@dataclass(frozen=True)
class _Pending:
    fences: Fences
    planes: tuple[int, ...]
    options: FuseOptions
    beyond: Beyond | None = None


def fuse_many(grid: TiledGrid, items: Iterable[tuple[Fences, FuseOptions]], batch_sets: int = BATCH_SETS) -> int:
    """Fuse ``(set, options)`` pairs in log order, as many :meth:`TiledGrid.fuse` calls would.

    Returns:
        Number of cells the sets updated (held echoes not included).

    Raises:
        SetFuseError: as :meth:`TiledGrid.fuse`, naming the bad set's source (the sets before it
            are fused).
    """
    if grid.params.decay_half_life_s is not None or not kernels.available():
        total_ref = 0
        for f, o in items:
            try:
                total_ref += grid.fuse(f, **_kwargs(o))  # type: ignore[arg-type]
            except FencesValidationError as err:
                raise SetFuseError(str(err), f.source) from err
        return total_ref
    total = 0
    pending: list[_Pending] = []
    last_ns: int | None = None  # the latest stamp of the batch (skipped sets too): held echoes due by then are fused
    tail = False  # a set was skipped after the last pending one
    try:
        for fences, options in items:
            try:
                grid._check_frame(fences)
                planes = grid._planes(options.sees)
            except FencesValidationError as err:
                raise SetFuseError(str(err), fences.source) from err
            if last_ns is not None and fences.stamp_ns < last_ns:  # time went back: a batch keeps stamps in order
                total += _fuse_batch(grid, pending, last_ns, tail=tail)
                pending = []
            last_ns = fences.stamp_ns
            tail = True
            if grid._repeats_view(fences):
                grid.repeat_views[fences.source] += 1
                continue
            if fences.n_vertices == 0:
                grid._count(fences.stamp_ns, 0)
                continue
            own, beyond = fences, None
            if options.explains_away and options.marks and options.clears:
                own, beyond = grid._split_beyond(fences)  # as fuse does: held apart, with its own lag
            pending.append(_Pending(own, planes, options, beyond))
            tail = False
            if len(pending) >= batch_sets:
                total += _fuse_batch(grid, pending, last_ns, tail=tail)
                pending = []
    finally:
        if last_ns is not None:
            total += _fuse_batch(grid, pending, last_ns, tail=tail)
    return total


def _kwargs(options: FuseOptions) -> dict[str, object]:
    return {
        "sees": options.sees,
        "clears": options.clears,
        "marks": options.marks,
        "explains_away": options.explains_away,
    }


@dataclass
class _Columns:
    """The concatenated columns of a batch's sets and each set's lattice window."""

    uv: NDArray[np.float64]
    v_off: NDArray[np.int64]
    row0: NDArray[np.int64]
    col0: NDArray[np.int64]
    rows: NDArray[np.int64]
    cols: NDArray[np.int64]


def _windows(sets: Sequence[Fences], res: float, floor_cells: float, cutoff: float) -> _Columns:
    """Every set's :func:`~fencesctl.fusion.rasterise.lattice_window` and its vertices in that window's cell coordinates."""
    counts = np.array([f.n_vertices for f in sets], dtype=np.int64)
    v_off = np.concatenate([[0], np.cumsum(counts)])
    coords = np.concatenate([f.coords for f in sets])
    sigma = np.concatenate([f.sigma_m for f in sets])
    klass = np.concatenate([f.contour_class for f in sets])
    k_off = np.concatenate([[0], np.cumsum([f.n_contours for f in sets])])
    vertex_contour = np.concatenate([f.vertex_contour + k_off[s] for s, f in enumerate(sets)])
    obstacle = klass[vertex_contour] == _OBSTACLE
    starts = v_off[:-1]
    floored = np.where(obstacle, np.maximum(sigma, floor_cells * res), -np.inf)
    widest = np.maximum.reduceat(floored, starts)
    margin = np.where(np.isfinite(widest), cutoff * widest, 0.0) + res
    lo = np.column_stack([np.minimum.reduceat(coords[:, 0], starts), np.minimum.reduceat(coords[:, 1], starts)])
    hi = np.column_stack([np.maximum.reduceat(coords[:, 0], starts), np.maximum.reduceat(coords[:, 1], starts)])
    first = np.floor((lo - margin[:, None]) / res).astype(np.int64)
    last = np.floor((hi + margin[:, None]) / res).astype(np.int64)
    col0, row0 = first[:, 0], first[:, 1]
    origin = np.repeat(np.column_stack([col0 * res, row0 * res]), counts, axis=0)
    uv = (coords - origin) / res - 0.5
    return _Columns(uv, v_off, row0, col0, last[:, 1] - row0 + 1, last[:, 0] - col0 + 1)


def _fuse_batch(grid: TiledGrid, pending: Sequence[_Pending], last_ns: int, *, tail: bool) -> int:  # noqa: C901 - one flat preparation
    """Rasterise and fuse ``pending`` (sets with vertices, not repeated views, stamps in order).

    Held evidence due before a set is fused before it unless neither it nor any set until the
    next such point touches the other's window (see :func:`_segments`); then what is due by
    ``last_ns`` (the batch's latest stamp) is fused, so the grid is that of the per-set path.
    ``tail``: sets were skipped after the last of ``pending`` (their stamps count for what is due).
    """
    if not pending:
        if tail:  # what the per-set path fuses before the skipped sets
            grid.flush(until_ns=last_ns)
        return 0
    params = grid.params
    res = grid.resolution_m
    sets = [p.fences for p in pending]
    cols_ = _windows(sets, res, params.min_sigma_cells, params.band_cutoff_sigmas)
    n_sets = len(sets)
    for s in np.flatnonzero(cols_.rows * cols_.cols > _CHECKED_CELLS).tolist():
        f = sets[s]
        check_allocation(
            float(cols_.rows[s]) * float(cols_.cols[s]),
            _BYTES_PER_CELL,
            f"the evidence patch of one set ({cols_.rows[s]} x {cols_.cols[s]} cells)",
            f"set from {f.source!r} at stamp_ns {f.stamp_ns} spans too far for grid.resolution_m {res} m",
        )

    # obstacle segments of all sets, their cell boxes cut to each window (rasterise._band_probability)
    k_counts = np.array([f.n_contours for f in sets], dtype=np.int64)
    k_base = np.concatenate([[0], np.cumsum(k_counts)])
    offsets = np.concatenate([sets[0].offsets[:1], *[f.offsets[1:] + cols_.v_off[s] for s, f in enumerate(sets)]])
    kind = np.concatenate([f.kind for f in sets])
    klass = np.concatenate([f.contour_class for f in sets])
    seg_start, seg_end, seg_contour = contour_segments(offsets, kind == _POLYGON)
    keep = klass[seg_contour] == _OBSTACLE
    i0, i1 = seg_start[keep], seg_end[keep]
    seg_set = np.searchsorted(k_base, seg_contour[keep], side="right") - 1
    seg_off = np.searchsorted(seg_set, np.arange(n_sets + 1)).astype(np.int64)
    sigma = np.concatenate([f.sigma_m for f in sets])
    existence = np.concatenate([f.existence for f in sets])
    floor = params.min_sigma_cells
    p0, p1 = cols_.uv[i0], cols_.uv[i1]
    s0 = np.maximum(sigma[i0] / res, floor)
    s1 = np.maximum(sigma[i1] / res, floor)
    reach = params.band_cutoff_sigmas * np.maximum(s0, s1)
    boxes = np.stack(
        [
            np.maximum(np.ceil(np.minimum(p0[:, 0], p1[:, 0]) - reach), 0).astype(np.int64),
            np.minimum(np.floor(np.maximum(p0[:, 0], p1[:, 0]) + reach), cols_.cols[seg_set] - 1).astype(np.int64),
            np.maximum(np.ceil(np.minimum(p0[:, 1], p1[:, 1]) - reach), 0).astype(np.int64),
            np.minimum(np.floor(np.maximum(p0[:, 1], p1[:, 1]) + reach), cols_.rows[seg_set] - 1).astype(np.int64),
        ]
    )

    # free space: one piece per filled polygon, a fan or precomputed scanline certainties; the
    # fans of every set without holes are set up in one compiled call
    flats: list[NDArray[np.intp]] = []
    values: list[NDArray[np.float64]] = []
    piece_set: list[int] = []
    piece_chain: list[tuple[int, int]] = []
    apexes: list[tuple[float, float, float]] = []
    candidates: list[tuple[int, int]] = []  # (set, contour) of outer free polygons of sets without holes
    to_fill: list[tuple[int, tuple[int, int], NDArray[np.float64]]] = []  # (piece, window shape, ring uv) of the fans
    outers: list[list[int]] = []
    for s, f in enumerate(sets):
        free = (f.kind == _POLYGON) & (f.contour_class == _FREE)
        top = f.parent_id == NO_PARENT
        outer = np.flatnonzero(free & top).tolist() if free.any() else []
        outers.append(outer)
        if outer and f.viewpoint is not None and top.all():
            candidates.extend((s, k) for k in outer)
    fans = _fan_setups(sets, cols_, candidates, (offsets, k_base, existence))
    for s, f in enumerate(sets):
        if not outers[s]:
            continue
        shape = (int(cols_.rows[s]), int(cols_.cols[s]))
        uv = cols_.uv[cols_.v_off[s] : cols_.v_off[s + 1]]
        mine = [fans.get((s, k)) for k in outers[s]]
        if any(fan is None for fan in mine):  # holes, no viewpoint or not a fan: scanline, per set
            spec = GridSpec(cols_.col0[s] * res, cols_.row0[s] * res, res, shape[0], shape[1], f.frame_id)
            certainty, mask = _free_certainty(f, spec, params, uv)
            flat = np.flatnonzero(mask)
            if flat.size:
                flats.append(flat)
                values.append(certainty.reshape(-1)[flat])
                piece_set.append(s)
                piece_chain.append((-1, -1))
                apexes.append((0.0, 0.0, 0.0))
            continue
        for k, fan in zip(outers[s], mine, strict=True):
            assert fan is not None
            to_fill.append((len(flats), shape, uv[f.contour_slice(k)]))
            flats.append(np.zeros(0, dtype=np.intp))  # filled below, all fans of the batch at once
            values.append(np.empty(0))
            piece_set.append(s)
            piece_chain.append(fan[:2])
            apexes.append(fan[2:])
    for (q, _, _), flat in zip(
        to_fill, _fill_fans([(sh, r) for _, sh, r in to_fill], params.polygon_shift_bits), strict=True
    ):
        flats[q] = flat
    sizes = np.array([a.size for a in flats], dtype=np.int64)
    flat_off = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    flat_all = np.concatenate(flats).astype(np.intp) if flats else np.zeros(0, dtype=np.intp)
    val_all = np.zeros(flat_all.size)
    for q, v in enumerate(values):
        if v.size:
            val_all[flat_off[q] : flat_off[q + 1]] = v
    piece_off = np.searchsorted(np.array(piece_set, dtype=np.int64), np.arange(n_sets + 1)).astype(np.int64)
    chain_bounds = np.array(piece_chain, dtype=np.int64).reshape(-1, 2)
    apex_arr = np.array(apexes, dtype=np.float64).reshape(-1, 3)

    # per set: what it may change, and where its held echoes go
    flags = np.array(
        [
            (1 if p.options.clears else 0)
            | (2 if p.options.marks else 0)
            | (4 if p.options.explains_away and p.options.marks else 0)
            for p in pending
        ],
        dtype=np.int64,
    )
    plane_mask = np.array([sum(1 << i for i in p.planes) for p in pending], dtype=np.int64)
    window_cells = cols_.rows * cols_.cols
    hold_cells = np.where((flags & 4) != 0, window_cells, 0)
    hold_off = np.concatenate([[0], np.cumsum(hold_cells)]).astype(np.int64)
    hold_buf = np.zeros(int(hold_off[-1]), dtype=np.float32)

    # the tiles the windows span, each in the grid's pool of arrays the kernel reaches
    keys_rc = _tiles_spanned(grid, cols_)
    slots = np.array([grid._pool_slot(key) for key in keys_rc], dtype=np.int64)
    touched = np.zeros(len(keys_rc), dtype=bool)
    biggest = int(window_cells.max())
    scratch = grid._batch_scratch(biggest)
    n_cells = np.zeros(n_sets, dtype=np.int64)
    # per set: (first row, last row, first column, last column) of its held cells in its window
    hold_box = np.tile(np.array([np.iinfo(np.int64).max, -1, np.iinfo(np.int64).max, -1], dtype=np.int64), (n_sets, 1))
    prob = np.array(
        [floor, params.band_cutoff_sigmas, params.hit_p, params.miss_p, params.reading_min_p, params.reading_max_p]
    )
    bounds = np.array(grid._bounds, dtype=np.float32)
    pool_lo, pool_obs = grid._pool_arrays()
    args = (
        cols_.row0,
        cols_.col0,
        cols_.rows,
        cols_.cols,
        piece_off,
        seg_off,
        flags,
        plane_mask,
        hold_off,
        flat_off,
        np.ascontiguousarray(chain_bounds[:, 0]),
        np.ascontiguousarray(chain_bounds[:, 1]),
        np.ascontiguousarray(apex_arr[:, :2]),
        np.ascontiguousarray(apex_arr[:, 2]),
        flat_all,
        val_all,
        fans.chain,
        fans.chain_c,
        fans.ang,
        np.ascontiguousarray(p0),
        np.ascontiguousarray(p1),
        s0,
        s1,
        existence[i0],
        existence[i1],
        np.ascontiguousarray(boxes),
        prob,
        bounds,
        np.array([kernels.tile_key(tr, tc) for tr, tc in keys_rc], dtype=np.int64),
        slots,
        pool_lo,
        pool_obs,
        touched,
        grid.tile_cells,
        len(grid.layers),
        *scratch,
        np.zeros((4, int(max(cols_.rows.max(), cols_.cols.max()))), dtype=np.int64),
        hold_buf,
        n_cells,
        hold_box,
    )
    lag_ns = round(params.explain_away_lag_s * 1e9)
    beyond_lag_ns = round(params.beyond_echo_lag_s * 1e9)

    def run(lo: int, hi: int) -> list[tuple[int, HeldEchoes]]:
        """Fuse sets ``lo:hi`` of the batch; returns their held echoes ``(set, echoes)``, in order.

        Their free space beyond the first echo is collected in ``beyond_new`` (the caller hands
        it to ``grid._held_beyond`` before flushing; ``_segments`` accounts for it).
        """
        out: list[tuple[int, HeldEchoes]] = []
        if hi <= lo:
            return out
        for s in range(lo, hi):
            b = pending[s].beyond
            if b is not None:
                f = pending[s].fences
                beyond_new.append((s, HeldEchoes(f.stamp_ns + beyond_lag_ns, f.stamp_ns, None, pending[s].planes, b)))
        kernels.fuse_sets(lo, hi, *args)
        grid._keep_tiles([k for k, hit in zip(keys_rc, touched.tolist(), strict=True) if hit])
        for s in range(lo, hi):
            f = pending[s].fences
            grid._count(f.stamp_ns, int(n_cells[s]))
            if flags[s] & 4 and hold_box[s, 1] >= 0:
                # the obstacle part of explain_away.split_patch: the held (positive) increments,
                # cropped to their bounding box (the kernel wrote only those into the buffer)
                r0, r1, c0, c1 = (int(v) for v in hold_box[s])
                buf = hold_buf[hold_off[s] : hold_off[s + 1]].reshape(int(cols_.rows[s]), int(cols_.cols[s]))
                logodds = buf[r0 : r1 + 1, c0 : c1 + 1].copy()
                row0, col0 = int(cols_.row0[s]) + r0, int(cols_.col0[s]) + c0
                spec = GridSpec(col0 * res, row0 * res, res, r1 - r0 + 1, c1 - c0 + 1, f.frame_id)
                obstacle = Patch(spec, row0, col0, logodds, logodds > 0)
                out.append((s, HeldEchoes(f.stamp_ns + lag_ns, f.stamp_ns, obstacle, pending[s].planes)))
        return out

    beyond_new: list[tuple[int, HeldEchoes]] = []

    def take_beyond() -> None:
        grid._held_beyond.extend(h for _, h in beyond_new)
        beyond_new.clear()

    start = 0
    for cut, until_ns in _segments(grid, pending, cols_, (flags & 4) != 0, lag_ns, beyond_lag_ns):
        grid._held.extend(h for _, h in run(start, cut))
        take_beyond()
        grid.flush(until_ns=until_ns)
        start = cut
    held = run(start, n_sets)
    # the per-set path fuses held evidence before each set: the last set's own echo is not fused
    # at its stamp (it may be due there with explain_away_lag_s 0) unless a later set came
    own = held.pop()[1] if held and not tail and held[-1][0] == n_sets - 1 else None
    own_beyond = beyond_new.pop()[1] if beyond_new and not tail and beyond_new[-1][0] == n_sets - 1 else None
    grid._held.extend(h for _, h in held)
    take_beyond()
    grid.flush(until_ns=last_ns)
    if own is not None:
        grid._held.append(own)
    if own_beyond is not None:
        grid._held_beyond.append(own_beyond)
    return int(n_cells.sum())


_FILL_GAP_ROWS = 2
"""Empty rows between two windows on a shared fill canvas (no ring comes near its window's border)."""

_CANVAS_CELLS = 1 << 23
"""Largest shared fill canvas (8 MiB of uint8, beside a batch's other transient arrays); more windows start another."""


def _fill_fans(pieces: Sequence[tuple[tuple[int, int], NDArray[np.float64]]], shift: int) -> list[NDArray[np.intp]]:
    """Each ``(window shape, ring)``'s filled cells (sorted flat indices in its window), as :func:`fill_rings` gives them.

    Why: one ``fill_rings`` call per ring cost more in fixed-point conversion, array splitting
    and ``flatnonzero`` than ``cv2.fillPoly`` itself (about 0.2 ms a set). Here the windows are
    stacked in whole rows on shared canvases (windows of similar width together, at most
    :data:`_CANVAS_CELLS` each), every ring moved down by its window's first canvas row in the
    fixed-point integers ``fill_rings`` hands to OpenCV (a translation by whole pixels, which
    the fill follows exactly), filled by one ``cv2.fillPoly`` call per canvas and read back with
    one ``flatnonzero``. A ring with a vertex outside its window's box of pixel centres is
    filled on its own by ``fill_rings`` (on the canvas it could fill cells of the next window);
    if a canvas still shows a cell outside every window, or its rows are beyond OpenCV's range,
    that canvas's rings are filled one by one instead.
    """
    out: list[NDArray[np.intp]] = [np.zeros(0, dtype=np.intp)] * len(pieces)
    if not pieces:
        return out
    heights = np.array([sh[0] for sh, _ in pieces], dtype=np.int64)
    widths = np.array([sh[1] for sh, _ in pieces], dtype=np.int64)
    bucket = np.ceil(np.log2(np.maximum(widths, 1))).astype(np.int64)
    scale = float(1 << shift)
    row_limit = (int(_INT32_LIMIT_FILL) >> shift) - 1
    for b in np.unique(bucket).tolist():
        members = np.flatnonzero(bucket == b)
        width = int(widths[members].max())
        start = 0
        while start < members.size:
            # as many windows as fit on one canvas (at least one)
            rows_needed = np.cumsum(heights[members[start:]] + _FILL_GAP_ROWS)
            fits = int(np.searchsorted(rows_needed, min(_CANVAS_CELLS // max(width, 1), row_limit), side="right"))
            group = members[start : start + max(fits, 1)]
            start += group.size
            _fill_canvas(pieces, group, heights, widths, width, scale, shift, out)
    return out


_INT32_LIMIT_FILL = 2**31 - 1


def _fill_canvas(
    pieces: Sequence[tuple[tuple[int, int], NDArray[np.float64]]],
    group: NDArray[np.int64],
    heights: NDArray[np.int64],
    widths: NDArray[np.int64],
    width: int,
    scale: float,
    shift: int,
    out: list[NDArray[np.intp]],
) -> None:
    """Fill the rings of ``group`` on one canvas ``width`` wide (see :func:`_fill_fans`); results into ``out``."""
    fixed_all = [np.rint(pieces[q][1] * scale) for q in group.tolist()]
    # A ring with a vertex outside its window's box of pixel centres may fill cells outside the
    # window, which on the canvas can be inside the next window, where no check can see them:
    # such rings are filled on their own. Inside the box, the fill stays inside the window.
    inside = [
        f.shape[0] == 0
        or (
            f.min() >= 0.0
            and f[:, 0].max() <= (int(widths[q]) - 1) * scale
            and f[:, 1].max() <= (int(heights[q]) - 1) * scale
        )
        for q, f in zip(group.tolist(), fixed_all, strict=True)
    ]
    for q, ok in zip(group.tolist(), inside, strict=True):
        if not ok:
            out[q] = _fill_one(pieces[q], shift)
    group = group[np.asarray(inside, dtype=bool)]
    fixed = [f for f, ok in zip(fixed_all, inside, strict=True) if ok]
    if group.size == 0:
        return
    band = np.concatenate([[0], np.cumsum(heights[group] + _FILL_GAP_ROWS)]).astype(np.int64)
    if int(band[-1]) << shift > _INT32_LIMIT_FILL or (width - 1) * scale > _INT32_LIMIT_FILL:
        for q in group.tolist():
            out[q] = _fill_one(pieces[q], shift)
        return
    rings = []
    for j, f in enumerate(fixed):
        ring = f.astype(np.int64)
        ring[:, 1] += int(band[j]) << shift
        if ring.shape[0] > 0:
            rings.append(ring.astype(np.int32).reshape(-1, 1, 2))
    canvas = np.zeros((int(band[-1]), width), dtype=np.uint8)
    if rings:
        cv2.fillPoly(canvas, rings, 255, lineType=cv2.LINE_8, shift=shift)
    cells = kernels.canvas_cells(canvas, band, heights[group], widths[group])
    if cells is None:  # a fill left its window: fill these rings one by one
        for q in group.tolist():
            out[q] = _fill_one(pieces[q], shift)
        return
    flat, counts = cells
    cuts = np.concatenate([[0], np.cumsum(counts)])
    for j, q in enumerate(group.tolist()):
        out[q] = flat[cuts[j] : cuts[j + 1]]


def _fill_one(piece: tuple[tuple[int, int], NDArray[np.float64]], shift: int) -> NDArray[np.intp]:
    shape, ring = piece
    return np.flatnonzero(fill_rings(shape, ring, np.array([0, ring.shape[0]]), shift=shift)).astype(np.intp)


def _patch_window(patch: Patch) -> tuple[int, int, int, int]:
    """``(row0, col0, rows, cols)`` of a patch's lattice window."""
    return patch.row0, patch.col0, patch.logodds.shape[0], patch.logodds.shape[1]


def _segments(
    grid: TiledGrid,
    pending: Sequence[_Pending],
    cols_: _Columns,
    holds: NDArray[np.bool_],
    lag_ns: int,
    beyond_lag_ns: int,
) -> list[tuple[int, int]]:
    """``(set index, stamp)``: before these sets of the batch, fuse the held evidence due by the stamp.

    :meth:`TiledGrid.fuse` fuses held evidence due at a set's stamp before the set. The batch
    may fuse it later, after sets that come after it in the log, where neither touches a cell
    the other reads or writes: each set's window is disjoint from the window of every held
    patch due by its stamp (a held patch of this batch is inside its set's window), and the
    update of a cell depends on that cell alone, so the grid is the same. Where a set's window
    meets one, the batch is cut before the set and what is due is fused there. Stamps are in
    order within a batch; if the due times are not (the log went back in time earlier), every
    due point is a cut, as in the per-set path.
    """
    stamps = [p.fences.stamp_ns for p in pending]
    ea = np.flatnonzero(holds)
    by = [j for j, p in enumerate(pending) if p.beyond is not None]

    # the two queues (echo arcs, free space beyond the first echo), each in due order, then merged
    def set_window(j: int) -> tuple[int, int, int, int]:
        return int(cols_.row0[j]), int(cols_.col0[j]), int(cols_.rows[j]), int(cols_.cols[j])

    def held_window(h: HeldEchoes) -> tuple[int, int, int, int]:
        patch = h.patch if h.patch is not None else h.beyond.patch  # type: ignore[union-attr]
        return _patch_window(patch)

    queues: list[tuple[list[int], list[int], list[tuple[int, int, int, int]]]] = []
    for old, new_sets, lag, new_wins in (
        (list(grid._held), ea.tolist(), lag_ns, [set_window(j) for j in ea.tolist()]),
        (list(grid._held_beyond), by, beyond_lag_ns, [_patch_window(pending[j].beyond.patch) for j in by]),  # type: ignore[union-attr]
    ):
        wins = [held_window(h) for h in old] + new_wins
        queue_due = [h.due_ns for h in old] + [stamps[j] + lag for j in new_sets]
        queue_owner = [-1] * len(old) + list(new_sets)  # batch set that holds it (-1: already held)
        queues.append((queue_due, queue_owner, wins))
    ordered = all(all(b >= a for a, b in zip(q[0], q[0][1:], strict=False)) for q in queues)
    due_l = queues[0][0] + queues[1][0]
    if not due_l:
        return []
    order = np.argsort(np.array(due_l, dtype=np.int64), kind="stable")
    due = np.array(due_l, dtype=np.int64)[order]
    owner = np.array(queues[0][1] + queues[1][1], dtype=np.int64)[order]
    win = np.array(queues[0][2] + queues[1][2], dtype=np.int64).reshape(-1, 4)[order]
    r0, c0 = win[:, 0], win[:, 1]
    r1, c1 = r0 + win[:, 2] - 1, c0 + win[:, 3] - 1
    row_lo, col_lo = cols_.row0, cols_.col0
    row_hi, col_hi = row_lo + cols_.rows - 1, col_lo + cols_.cols - 1
    cuts: list[tuple[int, int]] = []
    lo = hi = 0  # held patches [lo, hi) are due and not yet fused
    if not ordered:  # the per-set order: held evidence due is fused before every set
        return list(enumerate(stamps))
    for k, t in enumerate(stamps):
        while hi < due.size and due[hi] <= t and owner[hi] < k:
            hi += 1
        if hi > lo:
            sl = slice(lo, hi)
            if np.any((r0[sl] <= row_hi[k]) & (r1[sl] >= row_lo[k]) & (c0[sl] <= col_hi[k]) & (c1[sl] >= col_lo[k])):
                cuts.append((k, t))
                lo = hi
    return cuts


class _Fans(dict[tuple[int, int], tuple[int, int, float, float, float]]):
    """``{(set, contour): (chain start, chain end, apex u, apex v, apex certainty)}`` of the batch's fans."""

    chain: NDArray[np.float64]
    chain_c: NDArray[np.float64]
    ang: NDArray[np.float64]


def _fan_setups(
    sets: Sequence[Fences],
    cols_: _Columns,
    candidates: Sequence[tuple[int, int]],
    columns: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]],
) -> _Fans:
    """The far boundary of every candidate polygon that is a fan, in one :func:`kernels.fan_chains` call.

    ``columns``: the batch's concatenated contour offsets (into its concatenated vertices), the
    first contour of each set, and the concatenated existence; the candidates' rings are
    gathered from them with whole-array indexing, not a slice per ring.
    """
    fans = _Fans()
    if not candidates:
        fans.chain, fans.chain_c, fans.ang = np.zeros((0, 2)), np.zeros(0), np.zeros(0)
        return fans
    offsets, k_base, existence_all = columns
    cand = np.asarray(candidates, dtype=np.int64).reshape(-1, 2)
    contour = k_base[cand[:, 0]] + cand[:, 1]
    starts, stops = offsets[contour], offsets[contour + 1]
    sizes = stops - starts
    ring_off = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    index = np.arange(int(ring_off[-1]), dtype=np.int64) - np.repeat(ring_off[:-1] - starts, sizes)
    coords = np.concatenate([f.coords for f in sets])[index]
    views = np.array([f.viewpoint[:2] if f.viewpoint is not None else (np.nan, np.nan) for f in sets], dtype=np.float64)
    out_off, chain, chain_c, ang, apex_uv, c_apex, ok = kernels.fan_chains(
        coords, cols_.uv[index], existence_all[index], ring_off, views.reshape(-1, 2)[cand[:, 0]]
    )
    fans.chain, fans.chain_c, fans.ang = chain, chain_c, ang
    good = np.flatnonzero(ok).tolist()
    lo, hi = out_off[:-1].tolist(), out_off[1:].tolist()
    au, av, ca = apex_uv[:, 0].tolist(), apex_uv[:, 1].tolist(), c_apex.tolist()
    for q in good:
        fans[candidates[q]] = (lo[q], hi[q], au[q], av[q], ca[q])
    return fans


def _tiles_spanned(grid: TiledGrid, cols_: _Columns) -> list[tuple[int, int]]:
    """Sorted ``(tile_row, tile_col)`` of every tile a window of the batch spans."""
    t = grid.tile_cells
    r_lo = (cols_.row0 // t).tolist()
    r_hi = ((cols_.row0 + cols_.rows - 1) // t).tolist()
    c_lo = (cols_.col0 // t).tolist()
    c_hi = ((cols_.col0 + cols_.cols - 1) // t).tolist()
    spanned = {
        (tr, tc)
        for a, b, c, d in zip(r_lo, r_hi, c_lo, c_hi, strict=True)
        for tr in range(a, b + 1)
        for tc in range(c, d + 1)
    }
    return sorted(spanned)
