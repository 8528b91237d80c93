"""Rasterise one Fences set into an inverse-sensor-model patch (paper section V).

The paper rasterises "each contour of the Fences-representation of a certain sensor ...
using methods from computer graphics" before a Bayesian update. Here a set in the grid's
frame becomes a window of log-odds increments on the world cell lattice:

* **Free-space polygons** (``ContourKind.POLYGON`` + ``ContourClass.FREE_SPACE``, holes
  given by ``parent_id``) are filled with ``cv2.fillPoly`` at sub-pixel precision (``shift``),
  the outer ring and its holes in one call so that the holes stay empty (even-odd rule).
  Every filled cell gets a free certainty ``c`` and ``P(occ)`` from
  :func:`~fencesctl.fusion.evidence.free_probability`.
* **Fans.** A free polygon with a vertex at the set's ``viewpoint`` (a LiDAR sector, an
  ultrasonic lobe: the sensor is its apex) is star-shaped from it, and its certainty is
  interpolated along the sensor's rays: a cell at distance ``rho`` whose ray leaves the
  polygon at ``rho_b`` gets ``c_apex + (c_b - c_apex) rho / rho_b``, ``c_b`` interpolated along
  the boundary edge. That is exact for the LiDAR's certainty, linear in range, and it is the
  radial reading of an ultrasonic lobe whose boundary sits at the detection threshold
  (certainty 0): across the lobe the certainty falls from the sensor to the boundary, where
  row-wise interpolation between two boundary crossings would give almost 0 everywhere.
* **What "interpolated" means inside other polygons** (holes, rings around the sensor,
  fused sets). The Fences carry certainties at vertices
  only, and the shared interpolation (:mod:`fencesctl.core.interpolation`) makes them linear
  along each edge. Inside, this module uses *scanline (Gouraud) interpolation*, the classic
  scanline-fill companion: along each grid row (cell centres at integer row coordinates),
  ``c`` varies linearly between the polygon boundary crossings just left and just right of
  the cell, each carrying the edge-interpolated value. Consequences: values are exact on the
  contour, lie between the neighbouring boundary values, and any certainty field that is
  affine in ``(x, y)`` is reproduced exactly (for any polygon, with or without holes). A LiDAR
  fan whose certainty decreases linearly with range is not affine; the scanline value then
  deviates from the radial value by at most a few percent of the base certainty (about
  ``0.045 c0`` in the worst row of a 160 deg / 75 m fan), and the deviation depends on how the
  fan is oriented to the grid rows. A no-return vertex (label field of view, existence 0)
  still clears: the cells inside the polygon up to it get ``c > 0`` from the other vertices.
* **Obstacle contours** (``ContourClass.OBSTACLE``; polylines, and polygons with their
  closing edge) become bands of strength ``s = c exp(-d^2 / (2 sigma^2))``, computed here as
  ``P = 0.5 + 0.5 s`` and mapped by :func:`~fencesctl.fusion.evidence.occupied_probability`, where ``d`` is
  the distance of the cell centre to the nearest point of a segment and ``c``, ``sigma`` are
  linearly interpolated at that point. Distances are exact point-to-segment distances
  computed for the cells in each segment's bounding box grown by the cutoff (vectorised over
  all segment/cell pairs). ``sigma`` is floored at ``min_sigma_cells`` cells (default half a
  cell): a thinner band would fall between cell centres and vanish. The band ends at
  ``band_cutoff_sigmas`` sigmas. Where several segments reach a cell the largest ``P`` wins.
* **Occupied wins over free** inside one reading: where the band's ``P(occ) > 0.5`` it
  replaces the free value. Probabilities are clipped to ``[reading_min_p, reading_max_p]``
  and turned into log-odds; cells no contour reached get exactly 0 and ``observed = False``.

The per-cell loops of the fans and the bands, and the clipped float32 logit of the observed
cells, run compiled (:mod:`fencesctl.fusion.kernels`, numba) when numba imports;
``_fan_cells_numpy``, ``_band_pairs_numpy`` and ``scipy.special.logit`` are the same arithmetic,
kept as the reference and the fallback.

Cell convention: :class:`~fencesctl.core.grid.GridSpec`; continuous ``(col, row)`` from
:meth:`GridSpec.to_cell_coords` put cell centres on integers, as OpenCV's pixel centres.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import special
from scipy.spatial import cKDTree

from fencesctl.core.contours import fill_rings
from fencesctl.core.fences import NO_PARENT, ContourClass, ContourKind, Fences
from fencesctl.core.grid import GridSpec
from fencesctl.core.interpolation import interpolate, segments
from fencesctl.core.memory import check_allocation
from fencesctl.fusion import kernels
from fencesctl.fusion.evidence import free_probability, occupied_probability
from fencesctl.fusion.params import FusionParams

_PAIR_CHUNK = 1 << 22
"""Segment/cell pairs evaluated at once by the band rasteriser (bounds transient memory)."""

_BRUTE_FORCE_PAIRS = 1 << 16
"""Below this many cell/vertex pairs a nearest-vertex look-up is brute force, not a k-d tree."""


@dataclass(frozen=True, eq=False)
class Patch:
    """Evidence of one reading on a window of the world cell lattice.

    The lattice has cell ``[0, 0]`` with its outer corner at the frame origin; world cell
    ``[R, C]`` covers ``x in [C res, (C + 1) res)``, ``y in [R res, (R + 1) res)``.

    Args:
        spec: the window, ``GridSpec(col0 * res, row0 * res, res, rows, cols, frame_id)``.
        row0: world lattice row of ``logodds[0, 0]``.
        col0: world lattice column of ``logodds[0, 0]``.
        logodds: ``(rows, cols)`` float32 log-odds increments, 0 where not observed.
        observed: ``(rows, cols)`` bool, cells some contour of the reading reached.
    """

    spec: GridSpec
    row0: int
    col0: int
    logodds: NDArray[np.float32]
    observed: NDArray[np.bool_]

    @property
    def cells_observed(self) -> int:
        """Number of cells this reading updates."""
        return int(np.count_nonzero(self.observed))


def band_margin_m(fences: Fences, resolution_m: float, params: FusionParams) -> float:
    """Distance in metres beyond the obstacle vertices that the bands can reach."""
    is_obstacle = fences.contour_class[fences.vertex_contour] == ContourClass.OBSTACLE
    if not np.any(is_obstacle):
        return 0.0
    sigma = np.maximum(fences.sigma_m[is_obstacle], params.min_sigma_cells * resolution_m)
    return float(params.band_cutoff_sigmas * sigma.max())


def lattice_window(
    fences: Fences, resolution_m: float, params: FusionParams, frame_id: str = ""
) -> tuple[int, int, GridSpec] | None:
    """Smallest window of the world lattice holding everything ``fences`` can touch.

    Returns:
        ``(row0, col0, spec)``, or ``None`` for a set without vertices.
    """
    if fences.n_vertices == 0:
        return None
    margin = band_margin_m(fences, resolution_m, params) + resolution_m
    lo = fences.coords.min(axis=0) - margin
    hi = fences.coords.max(axis=0) + margin
    col0, row0 = (int(v) for v in np.floor(lo / resolution_m))
    col1, row1 = (int(v) for v in np.floor(hi / resolution_m))
    spec = GridSpec(col0 * resolution_m, row0 * resolution_m, resolution_m, row1 - row0 + 1, col1 - col0 + 1, frame_id)
    return row0, col0, spec


_BYTES_PER_CELL = 48
"""Bytes per patch cell of :func:`rasterise_into` (float64 certainty and band, masks, log-odds, temporaries)."""

_CHECKED_CELLS = 1 << 20
"""Windows above this many cells (48 MiB of patch) are checked against the memory budget first;
smaller ones cannot exhaust it, and the check (two ``sysconf`` calls) was a fixed cost per reading."""


def rasterise(fences: Fences, resolution_m: float, params: FusionParams | None = None) -> Patch | None:
    """Inverse-sensor-model patch of one set on the world lattice of ``resolution_m`` cells.

    Args:
        fences: the reading's Fences, already in the grid's frame.
        resolution_m: cell edge length, metres.
        params: fusion parameters (defaults if ``None``).

    Returns:
        The patch on the smallest lattice window covering the set, or ``None`` if the set has
        no vertices.
    """
    params = FusionParams() if params is None else params
    window = lattice_window(fences, resolution_m, params, fences.frame_id)
    if window is None:
        return None
    row0, col0, spec = window
    if spec.rows * spec.cols > _CHECKED_CELLS:
        check_allocation(
            float(spec.rows) * float(spec.cols),
            _BYTES_PER_CELL,
            f"the evidence patch of one set ({spec.rows} x {spec.cols} cells)",
            f"set from {fences.source!r} at stamp_ns {fences.stamp_ns} spans too far for grid.resolution_m {resolution_m} m",
        )
    logodds, observed = rasterise_into(fences, spec, params)
    return Patch(spec=spec, row0=row0, col0=col0, logodds=logodds, observed=observed)


def rasterise_into(
    fences: Fences, spec: GridSpec, params: FusionParams | None = None
) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
    """Inverse-sensor-model log-odds of one set on an arbitrary grid ``spec``.

    Contours partly outside ``spec`` are cut at its border.

    Returns:
        ``(logodds, observed)``: ``spec.shape`` float32 increments (0 where not observed) and
        bool mask of the cells the set reached.
    """
    params = FusionParams() if params is None else params
    uv = spec.to_cell_coords(fences.coords)  # once for both passes
    certainty, free = _free_certainty(fences, spec, params, uv)
    band, reach = _band_probability(fences, spec, params, uv)
    observed = free | reach
    hit = np.flatnonzero(observed)
    band_hit = band.reshape(-1)[hit]
    # occupied wins over free inside one reading: a reading never clears its own hits' band;
    # each probability is computed only where it is used (elementwise, so the same values)
    occ = band_hit > 0.5
    occ_at = np.flatnonzero(occ)
    p_hit = free_probability(certainty.reshape(-1)[hit], params)
    p_hit[occ_at] = occupied_probability(2.0 * (band_hit[occ_at] - 0.5), params)
    logodds = np.zeros(spec.shape, dtype=np.float32)
    if kernels.available():
        logodds.reshape(-1)[hit] = kernels.logit32(p_hit, params.reading_min_p, params.reading_max_p)
    else:
        p_hit32 = np.minimum(np.maximum(p_hit, params.reading_min_p), params.reading_max_p).astype(np.float32)
        logodds.reshape(-1)[hit] = special.logit(p_hit32)
    return logodds, observed


def free_certainty(
    fences: Fences, spec: GridSpec, params: FusionParams | None = None
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Free-space certainty of every cell covered by a free polygon (scanline interpolation).

    Each outer free polygon is filled together with its holes; where outer polygons overlap
    the larger certainty wins. Polygons are processed one outer ring at a time (a sensor set
    has one or a few), vectorised over their vertices and cells.

    Returns:
        ``(certainty, mask)``: ``spec.shape`` float64 certainty in ``[0, 1]`` (0 outside) and
        the bool fill mask.
    """
    params = FusionParams() if params is None else params
    return _free_certainty(fences, spec, params, spec.to_cell_coords(fences.coords))


def _free_certainty(
    fences: Fences, spec: GridSpec, params: FusionParams, uv: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """:func:`free_certainty` with the vertices already in cell coordinates ``uv``."""
    certainty = np.zeros(spec.shape, dtype=np.float64)
    mask = np.zeros(spec.shape, dtype=bool)
    if spec.rows == 0 or spec.cols == 0:
        return certainty, mask
    is_polygon = fences.kind == ContourKind.POLYGON
    top = fences.parent_id == NO_PARENT
    outer = np.flatnonzero(is_polygon & (fences.contour_class == ContourClass.FREE_SPACE) & top)
    if outer.size == 0:
        return certainty, mask
    has_holes = not top.all()
    offsets = fences.offsets.tolist()
    ring_segments: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]] | None = None
    filled = False
    for k in outer.tolist():
        holes = np.flatnonzero(is_polygon & (fences.parent_id == fences.contour_id[k])).tolist() if has_holes else []
        rings = [k, *holes]
        ring_slices = [slice(offsets[r], offsets[r + 1]) for r in rings]
        ring_uv = uv[ring_slices[0]] if len(rings) == 1 else np.concatenate([uv[s] for s in ring_slices])
        lo, hi = ring_uv.min(axis=0), ring_uv.max(axis=0)
        if hi[0] < -1 or hi[1] < -1 or lo[0] > spec.cols or lo[1] > spec.rows:
            continue
        ring_offsets = np.concatenate([[0], np.cumsum([sl.stop - sl.start for sl in ring_slices])])
        fill = fill_rings(spec.shape, ring_uv, ring_offsets, shift=params.polygon_shift_bits) > 0
        flat = np.flatnonzero(fill)
        if flat.size == 0:
            continue
        fan = _fan_apex(fences, k) if len(rings) == 1 else None
        if fan is not None:
            sl = ring_slices[0]
            values = _fan_values(flat, spec, uv[sl], fences.existence[sl], fan)
            if values is not None:
                if filled:
                    certainty.reshape(-1)[flat] = np.maximum(certainty.reshape(-1)[flat], values)
                    mask |= fill
                else:  # the first polygon filled: nothing to take the larger value of yet
                    certainty.reshape(-1)[flat] = np.maximum(values, 0.0)
                    mask = fill
                filled = True
                continue
        if ring_segments is None:  # only polygons that are not fans need the edges
            ring_segments = segments(fences)
        seg_start, seg_end, seg_contour = ring_segments
        in_group = np.isin(seg_contour, rings)
        values = _scanline_values(
            flat,
            uv[seg_start[in_group]],
            uv[seg_end[in_group]],
            fences.existence[seg_start[in_group]],
            fences.existence[seg_end[in_group]],
            spec,
            ring_uv,
            np.concatenate([fences.existence[s] for s in ring_slices]),
        )
        certainty.reshape(-1)[flat] = np.maximum(certainty.reshape(-1)[flat], values)
        mask |= fill
        filled = True
    return certainty, mask


_APEX_TOLERANCE_M = 1e-6
"""A polygon vertex this close to the set's viewpoint is the apex of a fan."""


def _fan_apex(fences: Fences, k: int) -> int | None:
    """Index (within contour ``k``) of the vertex at the set's viewpoint, or ``None``.

    A sensor's free polygon that starts at the sensor (a LiDAR sector, an ultrasonic lobe) is
    star-shaped from that vertex: every ray from the sensor leaves it once.
    """
    if fences.viewpoint is None:
        return None
    sl = fences.contour_slice(k)
    d = np.hypot(*(fences.coords[sl] - np.asarray(fences.viewpoint[:2])).T)
    j = int(np.argmin(d)) if d.size else -1
    return j if j >= 0 and d[j] <= _APEX_TOLERANCE_M else None


def _fan_values(
    flat: NDArray[np.intp],
    spec: GridSpec,
    ring_uv: NDArray[np.float64],
    ring_c: NDArray[np.float64],
    apex: int,
) -> NDArray[np.float64] | None:
    """Certainty at filled cells of a fan: linear along the ray from the apex to the far boundary.

    The far boundary is the ring without the apex's two edges; its vertices seen from the
    apex must turn one way (star-shaped). A cell at distance ``rho`` from the apex whose ray
    meets the far boundary at ``rho_b`` with certainty ``c_b`` (edge-interpolated) gets
    ``c_apex + (c_b - c_apex) * min(rho / rho_b, 1)``: exact for a LiDAR's certainty that is
    linear in range, and the radial reading of an ultrasonic lobe. Returns ``None`` when the
    far boundary is not angularly monotone (the caller falls back to scanline interpolation).
    """
    fan = fan_chain(ring_uv, ring_c, apex)
    if fan is None:
        return None
    apex_uv, chain, chain_c, ang, c_apex = fan
    if kernels.available():
        return kernels.fan_into(flat, spec.cols, apex_uv, chain, chain_c, ang, c_apex)
    return _fan_cells_numpy(flat, spec.cols, apex_uv, chain, chain_c, ang, c_apex)


FanChain = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], float]
"""``(apex_uv, chain, chain_c, ang, c_apex)`` of a fan (see :func:`fan_chain`)."""


def fan_chain(ring_uv: NDArray[np.float64], ring_c: NDArray[np.float64], apex: int) -> FanChain | None:
    """The far boundary of a fan seen from its apex, or ``None`` if it is not angularly monotone.

    Returns:
        ``(apex_uv, chain, chain_c, ang, c_apex)``: the apex, the ring without it in the order
        of non-decreasing unwrapped angle ``ang`` seen from the apex, the chain's certainties
        and the apex's certainty (the input of :func:`kernels.fan_into`).
    """
    n = ring_uv.shape[0]
    if kernels.available():  # the compiled set-up, the one the batch path uses (same arithmetic)
        _, chain, chain_c, ang, apex_uv, c_apex, ok = kernels.fan_chains(
            ring_uv, ring_uv, ring_c, np.array([0, n]), np.zeros((1, 2)), np.array([apex])
        )
        return (apex_uv[0], chain, chain_c, ang, float(c_apex[0])) if ok[0] else None
    order = (apex + 1 + np.arange(n - 1)) % n
    chain = ring_uv[order]
    chain_c = ring_c[order]
    apex_uv = ring_uv[apex]
    rel = chain - apex_uv
    ang = _unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
    step = ang[1:] - ang[:-1]
    if step.size == 0 or not (np.all(step >= -1e-9) or np.all(step <= 1e-9)):
        return None
    if step.sum() < 0:
        chain, chain_c, ang = chain[::-1], chain_c[::-1], ang[::-1]
    return apex_uv, chain, chain_c, ang, float(ring_c[apex])


def _unwrap(angles: NDArray[np.float64]) -> NDArray[np.float64]:
    """``np.unwrap(angles)`` of a 1-D array, step for step (its generic axis handling was a fixed cost per fan)."""
    dd = angles[1:] - angles[:-1]
    ddmod = np.mod(dd + np.pi, 2.0 * np.pi) - np.pi
    ddmod[(ddmod == -np.pi) & (dd > 0)] = np.pi
    correct = ddmod - dd
    correct[np.abs(dd) < np.pi] = 0.0
    out = angles.copy()
    out[1:] = angles[1:] + np.cumsum(correct)
    return out


def _fan_cells_numpy(
    flat: NDArray[np.intp],
    cols: int,
    apex_uv: NDArray[np.float64],
    chain: NDArray[np.float64],
    chain_c: NDArray[np.float64],
    ang: NDArray[np.float64],
    c_apex: float,
) -> NDArray[np.float64]:
    """The per-cell part of :func:`_fan_values` in numpy (the reference of :func:`kernels.fan_into`)."""
    rr, cc = np.divmod(flat, cols)
    d = np.column_stack([cc, rr]).astype(np.float64) - apex_uv
    rho = np.hypot(d[:, 0], d[:, 1])
    theta = np.arctan2(d[:, 1], d[:, 0])
    # bring each cell's angle into the chain's unwrapped range
    theta = ang[0] + np.mod(theta - ang[0] + np.pi, 2.0 * np.pi) - np.pi
    theta = np.where(theta < ang[0] - 1e-12, theta + 2.0 * np.pi, theta)
    e = np.clip(np.searchsorted(ang, theta, side="right") - 1, 0, chain.shape[0] - 2)
    a, b = chain[e], chain[e + 1]
    ab = b - a
    # ray apex + t * d meets a + s * ab:  t * d - s * ab = a - apex
    det = d[:, 0] * (-ab[:, 1]) + ab[:, 0] * d[:, 1]
    rhs = a - apex_uv
    ok = np.abs(det) > 1e-12
    safe = np.where(ok, det, 1.0)
    t = (rhs[:, 0] * (-ab[:, 1]) + ab[:, 0] * rhs[:, 1]) / safe
    sp = (d[:, 0] * rhs[:, 1] - d[:, 1] * rhs[:, 0]) / safe
    sp = np.clip(np.where(ok, sp, 0.0), 0.0, 1.0)
    c_b = interpolate(chain_c[e], chain_c[e + 1], sp)
    frac = np.where(ok & (t > 1e-12), np.minimum(1.0 / np.where(t > 1e-12, t, 1.0), 1.0), 1.0)
    frac = np.where(rho > 1e-12, frac, 0.0)
    return np.asarray(c_apex + (c_b - c_apex) * frac, dtype=np.float64)


def _scanline_values(
    flat: NDArray[np.intp],
    p0: NDArray[np.float64],
    p1: NDArray[np.float64],
    c0: NDArray[np.float64],
    c1: NDArray[np.float64],
    spec: GridSpec,
    ring_uv: NDArray[np.float64],
    ring_c: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Certainty at filled cells (sorted flat indices): linear between the row's boundary crossings.

    An edge ``p0 -> p1`` (cell coordinates) crosses row ``r`` if ``r`` lies in the half-open
    interval between its end rows (each vertex counted once, horizontal edges never); the
    crossings of a row pair into even-odd spans. Each *run* of consecutive filled cells of a
    row interpolates linearly in column between the left crossing of the first span it
    touches and the right crossing of the last, and keeps the end values beyond them (the
    sub-pixel fill also takes the cells the edges touch). So a cell whose centre lies inside
    the polygon gets exactly the Gouraud value of its span, unless the fill merged spans
    closer than a cell. Cells in rows without crossings take the value of the nearest ring
    vertex.
    """
    width = spec.cols + 3.0
    v_lo = np.minimum(p0[:, 1], p1[:, 1])
    v_hi = np.maximum(p0[:, 1], p1[:, 1])
    first = np.maximum(np.ceil(v_lo), 0.0).astype(np.int64)
    last = np.minimum(np.ceil(v_hi) - 1.0, spec.rows - 1.0).astype(np.int64)
    count = np.maximum(last - first + 1, 0)
    edge = np.repeat(np.arange(count.size), count)
    row = first[edge] + (np.arange(edge.size) - np.repeat(np.cumsum(count) - count, count))
    t = (row - p0[edge, 1]) / (p1[edge, 1] - p0[edge, 1])
    x = p0[edge, 0] + t * (p1[edge, 0] - p0[edge, 0])
    value = interpolate(c0[edge], c1[edge], t)
    key = row * width + (np.clip(x, -1.5, spec.cols + 0.5) + 1.5)
    order = np.argsort(key, kind="stable")
    key, x, value, row = key[order], x[order], value[order], row[order]
    # even-odd rule: the crossings of a row pair up into spans (closed rings cross each row an
    # even number of times under the half-open rule)
    spans = (key[0::2], key[1::2], x[0::2], x[1::2], value[0::2], value[1::2], row[0::2])

    rr, cc = np.divmod(flat, spec.cols)
    starts = np.flatnonzero(np.concatenate([[True], (np.diff(flat) != 1) | (cc[1:] == 0)]))
    ends = np.concatenate([starts[1:], [flat.size]]) - 1
    x_a, v_a, x_b, v_b = _run_brackets(rr[starts], cc[starts], cc[ends], spans, width)
    span = x_b - x_a
    inv_span = np.divide(1.0, span, out=np.zeros_like(span), where=span > 0)
    run_of_cell = np.repeat(np.arange(starts.size), ends - starts + 1)
    frac = np.clip((cc - x_a[run_of_cell]) * inv_span[run_of_cell], 0.0, 1.0)
    out = v_a[run_of_cell] + (v_b - v_a)[run_of_cell] * frac
    orphan = np.isnan(out)
    if np.any(orphan):
        out[orphan] = _nearest_vertex_value(rr[orphan], cc[orphan], ring_uv, ring_c)
    return out


_Spans = tuple[
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.int64],
]


def _run_brackets(
    rows: NDArray[np.intp],
    first: NDArray[np.intp],
    last: NDArray[np.intp],
    spans: _Spans,
    width: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """``(x_a, v_a, x_b, v_b)``: the crossings a fill run ``[first, last]`` of row ``rows`` spans.

    ``a`` is the left crossing of the first span that reaches the run's first cell (its pixel,
    ``first - 0.5``), ``b`` the right crossing of the last span starting before the end of
    the run's last pixel. A run that lies beside all spans of its row takes the nearest one;
    rows without spans give NaN.
    """
    left_key, right_key, left_x, right_x, left_v, right_v, span_row = spans
    n = left_key.size
    if n == 0:
        nan = np.full(rows.size, np.nan)
        return nan, nan, nan, nan
    base = rows * width + 1.5
    j1 = np.minimum(np.searchsorted(right_key, base + first - 0.5), n - 1)
    j1 = np.where((span_row[j1] != rows) & (j1 > 0) & (span_row[j1 - 1] == rows), j1 - 1, j1)
    j2 = np.maximum(np.searchsorted(left_key, base + last + 0.5, side="right") - 1, 0)
    j2 = np.where((span_row[j2] != rows) & (j2 < n - 1) & (span_row[np.minimum(j2 + 1, n - 1)] == rows), j2 + 1, j2)
    found = (span_row[j1] == rows) & (span_row[j2] == rows)
    j2 = np.maximum(j1, j2)
    return (
        np.where(found, left_x[j1], np.nan),
        np.where(found, left_v[j1], np.nan),
        np.where(found, right_x[j2], np.nan),
        np.where(found, right_v[j2], np.nan),
    )


def _nearest_vertex_value(
    rr: NDArray[np.intp], cc: NDArray[np.intp], ring_uv: NDArray[np.float64], ring_c: NDArray[np.float64]
) -> NDArray[np.float64]:
    query = np.column_stack([cc, rr]).astype(np.float64)
    if query.shape[0] * ring_uv.shape[0] <= _BRUTE_FORCE_PAIRS:
        d2 = ((query[:, None, :] - ring_uv[None, :, :]) ** 2).sum(axis=2)
        nearest = d2.argmin(axis=1)
    else:
        _, nearest = cKDTree(ring_uv).query(query)
    return np.asarray(ring_c[nearest], dtype=np.float64)


def band_probability(
    fences: Fences, spec: GridSpec, params: FusionParams | None = None
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Occupancy of the Gaussian bands around all obstacle contours.

    Returns:
        ``(p_occ, reach)``: ``spec.shape`` float64 ``P(occ)`` (0.5 where no band reaches) and
        the bool mask of cells within the cutoff of some segment.
    """
    params = FusionParams() if params is None else params
    return _band_probability(fences, spec, params, spec.to_cell_coords(fences.coords))


def _band_probability(
    fences: Fences, spec: GridSpec, params: FusionParams, uv: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """:func:`band_probability` with the vertices already in cell coordinates ``uv``."""
    p_flat = np.full(spec.rows * spec.cols, 0.5, dtype=np.float64)
    reach_flat = np.zeros(spec.rows * spec.cols, dtype=bool)
    shape = spec.shape
    if spec.rows == 0 or spec.cols == 0 or not np.any(fences.contour_class == ContourClass.OBSTACLE):
        return p_flat.reshape(shape), reach_flat.reshape(shape)
    seg_start, seg_end, seg_contour = segments(fences)
    is_obstacle = fences.contour_class[seg_contour] == ContourClass.OBSTACLE
    if not np.any(is_obstacle):
        return p_flat.reshape(shape), reach_flat.reshape(shape)
    i0, i1 = seg_start[is_obstacle], seg_end[is_obstacle]
    p0, p1 = uv[i0], uv[i1]
    floor = params.min_sigma_cells
    s0 = np.maximum(fences.sigma_m[i0] / spec.resolution_m, floor)
    s1 = np.maximum(fences.sigma_m[i1] / spec.resolution_m, floor)
    e0, e1 = fences.existence[i0], fences.existence[i1]
    reach = params.band_cutoff_sigmas * np.maximum(s0, s1)
    c_lo = np.maximum(np.ceil(np.minimum(p0[:, 0], p1[:, 0]) - reach), 0).astype(np.int64)
    c_hi = np.minimum(np.floor(np.maximum(p0[:, 0], p1[:, 0]) + reach), spec.cols - 1).astype(np.int64)
    r_lo = np.maximum(np.ceil(np.minimum(p0[:, 1], p1[:, 1]) - reach), 0).astype(np.int64)
    r_hi = np.minimum(np.floor(np.maximum(p0[:, 1], p1[:, 1]) + reach), spec.rows - 1).astype(np.int64)
    band_into = kernels.band_into if kernels.available() else _band_pairs_numpy
    band_into(
        p0,
        p1,
        s0,
        s1,
        e0,
        e1,
        (c_lo, c_hi, r_lo, r_hi),
        floor,
        params.band_cutoff_sigmas,
        spec.cols,
        p_flat,
        reach_flat,
    )
    return p_flat.reshape(shape), reach_flat.reshape(shape)


def _band_pairs_numpy(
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
    """Every segment/cell pair of the boxes in numpy, in chunks (the reference of :func:`kernels.band_into`)."""
    c_lo, c_hi, r_lo, r_hi = boxes
    n_cols = np.maximum(c_hi - c_lo + 1, 0)
    n_pairs = n_cols * np.maximum(r_hi - r_lo + 1, 0)
    bounds = np.concatenate([[0], np.cumsum(n_pairs)])
    cut = np.searchsorted(bounds, np.arange(0, int(bounds[-1]), _PAIR_CHUNK), side="right") - 1
    edges = [*np.unique(cut).tolist(), n_pairs.size]
    for a, b in itertools.pairwise(edges):
        sel = slice(a, b)
        seg = np.repeat(np.arange(a, b), n_pairs[sel])
        local = np.arange(seg.size) - (np.repeat(bounds[a:b], n_pairs[sel]) - bounds[a])
        col = c_lo[seg] + local % n_cols[seg]
        row = r_lo[seg] + local // n_cols[seg]
        # the same clamped projection as the compiled loop it is the reference of (kernels.band_into),
        # step for step, so that cells at the cutoff agree exactly (core.contours.segment_projection
        # measures inside a segment by the cross product and differs there by round-off)
        d = p1[seg] - p0[seg]
        length2 = np.einsum("ij,ij->i", d, d)
        rel_x = col - p0[seg, 0]
        rel_y = row - p0[seg, 1]
        along = np.divide(rel_x * d[:, 0] + rel_y * d[:, 1], length2, out=np.zeros_like(length2), where=length2 > 0)
        t = np.clip(along, 0.0, 1.0)
        dist2 = (rel_x - t * d[:, 0]) ** 2 + (rel_y - t * d[:, 1]) ** 2
        sigma = np.maximum(interpolate(s0[seg], s1[seg], t), floor)
        keep = dist2 <= (cutoff * sigma) ** 2
        cert = interpolate(e0[seg[keep]], e1[seg[keep]], t[keep])
        p = 0.5 + 0.5 * cert * np.exp(-dist2[keep] / (2.0 * sigma[keep] ** 2))
        flat = row[keep] * cols + col[keep]
        np.maximum.at(p_flat, flat, p)
        reach_flat[flat] = True
