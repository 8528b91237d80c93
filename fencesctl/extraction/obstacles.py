"""Obstacle polylines from a probability grid (paper Fig. 10, lines 4-7), two methods.

``paper`` (as published): THRESHOLD ``P > p_occupied`` gives the obstacle bands; DISTANCETRANSFORM
(``cv2.distanceTransform``, L2, precise mask) gives each band cell's distance to the nearest
non-band cell; MEDIALAXISTRANSFORM (:func:`fencesctl.extraction.skeleton.thin`) reduces each band
to a line; LINEEXTRACTION (:func:`fencesctl.extraction.skeleton.trace`) turns it into polylines.
A vertex sits at the centre of its skeleton cell; ``sigma_m`` is the band's half-width there,
measured to the cell edge: ``(d - 0.5) * resolution_m`` with ``d`` the centre-to-centre distance
(so a one-cell band has ``sigma_m = res / 2``); existence is ``(P - 0.5) / 0.5`` of that cell,
clipped to ``[0, 1]``.

``refined`` (the paper's conclusion asks for a better "most likely position and real positional
uncertainty"): the fusion writes an obstacle of certainty ``c`` and uncertainty ``sigma`` as the
band ``P = 0.5 + 0.5 c exp(-d^2 / 2 sigma^2)`` (DESIGN.md "Grid fusion"). Across the band,
``ln(P - 0.5)`` is therefore a parabola in the signed distance ``t`` along the normal:
``ln(0.5 c) - (t - mu)^2 / (2 sigma^2)``. The profile is sampled (bilinear, quarter-cell steps)
along the normal of the traced polyline at every vertex, the run of samples with ``P > 0.5``
around the ridge (cut where the profile rises again towards a neighbouring ridge) is fitted by
weighted least squares (weights ``(P - 0.5)^2``, Guo's weighting for log-domain Gaussian fits),
and the vertex is moved to the mode ``mu`` (sub-cell), ``sigma_m = sigma`` and
``existence = c``. Free polyline ends are moved along the tangent to where the band's cap
starts: the level ``0.5 + 0.5 c e^{-1/2}`` is crossed one ``sigma`` beyond the true end of a
Gaussian-blurred segment. Where the fit is not possible (fewer than 4 samples, no maximum, a
mode more than 1.5 cells away) the vertex keeps the ``paper`` values; junction vertices keep
their position (the cluster centroid) and take the attributes of their neighbour on the polyline.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import map_coordinates

from fencesctl.core.contours import contour_lengths
from fencesctl.core.fences import NO_PARENT, ContourClass, ContourKind, Fences, Label
from fencesctl.core.grid import GridSpec
from fencesctl.extraction.params import ExtractionParams
from fencesctl.extraction.simplify import simplify_ragged
from fencesctl.extraction.skeleton import VERTEX_CHAIN, VERTEX_END, VERTEX_JUNCTION, TracedSkeleton, thin, trace

SAMPLE_STEP_CELLS = 0.25
"""Spacing of the profile samples across a band, cells."""
MAX_WINDOW_CELLS = 24.0
"""Largest half-length of a sampled profile, cells."""
MIN_EXCESS_P = 0.01
"""Samples with ``P <= 0.5 + MIN_EXCESS_P`` carry no band evidence and are not fitted."""
MAX_SHIFT_CELLS = 1.5
"""A fitted mode further than this from the skeleton cell is rejected."""
BILINEAR_VARIANCE_CELLS2 = 1.0 / 6.0
"""Variance, cells^2, that bilinear interpolation adds to a profile in any direction.

The bilinear kernel is the product of two unit tents (variance 1/6 each); projected onto a unit
direction ``n`` its variance is ``(n_x^2 + n_y^2) / 6 = 1/6``. A Gaussian band of standard deviation
``s`` is therefore seen with ``s^2 + 1/6`` and the same area, which the fit undoes.
"""
MIN_SIGMA_CELLS = 0.25
"""Floor of a fitted standard deviation, cells."""


def _tangents(
    points: NDArray[np.float64], offsets: NDArray[np.int64], ring: NDArray[np.bool_], reach: int = 2
) -> NDArray[np.float64]:
    """Unit tangents by central differences over ``reach`` vertices.

    Open polylines clamp at their ends; rings (last vertex repeating the first) wrap around.
    """
    n = points.shape[0]
    counts = np.diff(offsets)
    contour = np.repeat(np.arange(counts.size), counts)
    idx = np.arange(n)
    start = offsets[:-1][contour]
    stop = offsets[1:][contour]
    lo = np.maximum(idx - reach, start)
    hi = np.minimum(idx + reach, stop - 1)
    cyclic = ring[contour] & (counts[contour] > 2)
    period = np.maximum(counts[contour] - 1, 1)
    lo = np.where(cyclic, start + (idx - start - reach) % period, lo)
    hi = np.where(cyclic, start + (idx - start + reach) % period, hi)
    tangent = points[hi] - points[lo]
    norm = np.hypot(tangent[:, 0], tangent[:, 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        unit = tangent / norm[:, None]
    unit[norm == 0] = 0.0
    return unit


def _sample(prob: NDArray[np.float64], xy: NDArray[np.float64]) -> NDArray[np.float64]:
    """Bilinear samples of ``prob`` at continuous ``(col, row)`` positions of any leading shape."""
    flat = xy.reshape(-1, 2)
    values = map_coordinates(prob, [flat[:, 1], flat[:, 0]], order=1, mode="constant", cval=0.5)
    return np.asarray(values, dtype=np.float64).reshape(xy.shape[:-1])


def _fit_profiles(
    prob: NDArray[np.float64],
    centres: NDArray[np.float64],
    directions: NDArray[np.float64],
    window: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Fit ``0.5 + A exp(-(t - mu)^2 / 2 s^2)`` to profiles through ``centres`` along ``directions``.

    Args:
        prob: the grid.
        centres: ``(M, 2)`` ``(col, row)`` profile centres.
        directions: ``(M, 2)`` unit directions.
        window: ``(M,)`` half-length of each profile, cells.

    Returns:
        ``(mu, s, amplitude, ok)``, ``(M,)`` each: mode offset and standard deviation in cells,
        ``A`` (``0.5 c``), and whether the fit is valid.
    """
    m = centres.shape[0]
    half = int(np.ceil(min(float(window.max(initial=1.0)), MAX_WINDOW_CELLS) / SAMPLE_STEP_CELLS))
    t = np.arange(-half, half + 1) * SAMPLE_STEP_CELLS
    xy = centres[:, None, :] + t[None, :, None] * directions[:, None, :]
    p = _sample(prob, xy)
    excess = p - 0.5
    usable = (excess > MIN_EXCESS_P) & (np.abs(t)[None, :] <= window[:, None])
    # keep the run around the highest sample near the centre, up to where the profile rises again
    centre_zone = np.abs(t) <= MAX_SHIFT_CELLS
    peak = np.argmax(np.where(centre_zone[None, :] & usable, p, -np.inf), axis=1)
    cols = np.arange(t.size)[None, :]
    rising_right = np.zeros_like(usable)
    rising_right[:, 1:] = np.diff(p, axis=1) > 1e-6
    rising_left = np.zeros_like(usable)
    rising_left[:, :-1] = np.diff(p, axis=1) < -1e-6
    stop_right = ~usable | rising_right
    stop_left = ~usable | rising_left
    right = np.where((cols > peak[:, None]) & stop_right, cols, t.size).min(axis=1)
    left = np.where((cols < peak[:, None]) & stop_left, cols, -1).max(axis=1)
    run = (cols > left[:, None]) & (cols < right[:, None]) & usable
    w = np.where(run, excess, 0.0) ** 2
    y = np.log(np.where(run, excess, 1.0))
    basis = np.stack([np.ones_like(t), t, t * t], axis=1)  # (S, 3)
    lhs = np.einsum("ms,si,sj->mij", w, basis, basis)
    rhs = np.einsum("ms,si,ms->mi", w, basis, y)
    enough = run.sum(axis=1) >= 4
    lhs[~enough] = np.eye(3)
    rhs[~enough] = 0.0
    det = np.linalg.det(lhs)
    solvable = enough & (np.abs(det) > 1e-12)
    lhs[~solvable] = np.eye(3)
    coef = np.linalg.solve(lhs, rhs[..., None])[..., 0]
    c0, c1, c2 = coef[:, 0], coef[:, 1], coef[:, 2]
    ok = solvable & (c2 < 0)
    safe = np.where(ok, c2, -1.0)
    mu = -c1 / (2.0 * safe)
    seen_var = -1.0 / (2.0 * safe)
    seen_amplitude = np.exp(np.clip(c0 - c1 * c1 / (4.0 * safe), -50.0, 5.0))
    s = np.sqrt(np.maximum(seen_var - BILINEAR_VARIANCE_CELLS2, MIN_SIGMA_CELLS**2))
    amplitude = seen_amplitude * np.sqrt(seen_var) / s  # the blur keeps the profile's area
    ok &= (np.abs(mu) <= MAX_SHIFT_CELLS) & (np.sqrt(seen_var) < window) & np.isfinite(amplitude)
    return mu, s, amplitude, ok & (m > 0)


def _grouped_median(values: NDArray[np.float64], group: NDArray[np.int64], n_groups: int) -> NDArray[np.float64]:
    """Median of the finite ``values`` of each group (NaN for a group without any), vectorised."""
    ok = np.isfinite(values)
    v, g = values[ok], group[ok]
    order = np.lexsort((v, g))
    v, g = v[order], g[order]
    counts = np.bincount(g, minlength=n_groups)
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    out = np.full(n_groups, np.nan)
    has = counts > 0
    lo = start[has] + (counts[has] - 1) // 2
    hi = start[has] + counts[has] // 2
    out[has] = 0.5 * (v[lo] + v[hi])
    return out


def _end_shift(
    prob: NDArray[np.float64],
    ends: NDArray[np.float64],
    outward: NDArray[np.float64],
    amplitude: NDArray[np.float64],
    s: NDArray[np.float64],
    window: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Signed shift along ``outward`` (cells) that moves each free end onto the true end."""
    half = int(np.ceil(min(float(window.max(initial=1.0)), MAX_WINDOW_CELLS) / SAMPLE_STEP_CELLS))
    t = np.arange(-half, half + 1) * SAMPLE_STEP_CELLS
    p = _sample(prob, ends[:, None, :] + t[None, :, None] * outward[:, None, :])
    level = 0.5 + amplitude * np.exp(-0.5)
    above = (p >= level[:, None]) & (np.abs(t)[None, :] <= window[:, None])
    cols = np.arange(t.size)[None, :]
    centre = half
    # last sample of the run of samples above the level that contains (or precedes) the centre
    above_upto = np.where(above & (cols <= centre), cols, -1).max(axis=1)
    below_after = np.where(~above & (cols > above_upto[:, None]), cols, t.size).min(axis=1)
    last = below_after - 1
    shift = np.zeros(ends.shape[0])
    ok = (above_upto >= 0) & (below_after < t.size)
    i = np.clip(last, 0, t.size - 2)
    rows = np.arange(ends.shape[0])
    p0, p1 = p[rows, i], p[rows, i + 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.clip((p0 - level) / (p0 - p1), 0.0, 1.0)
    crossing = t[i] + frac * SAMPLE_STEP_CELLS
    shift[ok] = (crossing - s)[ok]
    return np.clip(shift, -window, window)


def _refine(
    prob: NDArray[np.float64],
    traced: TracedSkeleton,
    dist: NDArray[np.float64],
    sigma_cells: NDArray[np.float64],
    existence: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Sub-cell positions, sigma (cells), existence and vertices to drop (module docstring)."""
    points = traced.points.copy()
    sigma = sigma_cells.copy()
    exist = existence.copy()
    pr, pc = traced.pixels[:, 0], traced.pixels[:, 1]
    window = np.minimum(2.5 * dist[pr, pc] + 2.0, MAX_WINDOW_CELLS)
    tangent = _tangents(points, traced.offsets, traced.ring)
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    fit_at = (traced.kind != VERTEX_JUNCTION) & (np.hypot(normal[:, 0], normal[:, 1]) > 0)
    amplitude = np.full(points.shape[0], np.nan)
    fitted = np.zeros(points.shape[0], dtype=bool)
    if np.any(fit_at):
        mu, s, amp, ok = _fit_profiles(prob, points[fit_at], normal[fit_at], window[fit_at])
        sel = np.flatnonzero(fit_at)[ok]
        points[sel] += mu[ok, None] * normal[sel]
        sigma[sel] = s[ok]
        exist[sel] = np.clip(2.0 * amp[ok], 0.0, 1.0)
        amplitude[sel] = amp[ok]
        fitted[sel] = True

    counts = np.diff(traced.offsets)
    contour = np.repeat(np.arange(counts.size), counts)
    first = traced.offsets[:-1][contour]
    last = traced.offsets[1:][contour] - 1
    ring_last = traced.offsets[1:][traced.ring] - 1
    ring_first = traced.offsets[:-1][traced.ring]
    points[ring_last], sigma[ring_last], exist[ring_last] = points[ring_first], sigma[ring_first], exist[ring_first]
    # free ends: slide along the tangent onto the end of the band
    ends = np.flatnonzero((traced.kind == VERTEX_END) & (counts[contour] >= 2) & ~traced.ring[contour])
    ends = ends[np.isfinite(amplitude[ends])]
    if ends.size:
        inner = np.where(ends == first[ends], np.minimum(ends + 2, last[ends]), np.maximum(ends - 2, first[ends]))
        out = points[ends] - points[inner]
        norm = np.hypot(out[:, 0], out[:, 1])
        good = norm > 0
        ends, inner, out, norm = ends[good], inner[good], out[good], norm[good]
        outward = out / norm[:, None]
        # the polyline's typical amplitude and sigma describe the band better than the cap
        med_amp = _grouped_median(amplitude, contour, counts.size)[contour[ends]]
        med_sig = _grouped_median(np.where(fitted, sigma, np.nan), contour, counts.size)[contour[ends]]
        shift = _end_shift(prob, points[ends], outward, med_amp, med_sig, window[ends])
        neighbour = np.where(ends == first[ends], ends + 1, ends - 1)
        seg = np.hypot(*(points[ends] - points[neighbour]).T)
        shift = np.maximum(shift, -0.5 * seg)  # never fold back over the neighbour vertex
        points[ends] += shift[:, None] * outward
    drop = _refine_junctions(traced, dist, fitted, points, sigma, exist)
    _keep_on_band(points, traced.points, dist)
    return points, sigma, exist, drop


def _keep_on_band(points: NDArray[np.float64], traced: NDArray[np.float64], dist: NDArray[np.float64]) -> None:
    """Undo refinements that moved a vertex more than one cell off the occupied band (in place).

    A fit on a noisy or lopsided profile can slide a vertex out of the band it describes; such
    a vertex keeps its medial-axis position (the paper's), so refined vertices never lie
    further from an occupied cell than the paper's would.
    """
    if points.shape[0] == 0:
        return
    outside = np.ascontiguousarray((dist <= 0).astype(np.uint8))
    to_band = cv2.distanceTransform(outside, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    off = map_coordinates(to_band.astype(np.float64), [points[:, 1], points[:, 0]], order=1, mode="nearest") > 1.0
    points[off] = traced[off]


def _refine_junctions(
    traced: TracedSkeleton,
    dist: NDArray[np.float64],
    fitted: NDArray[np.bool_],
    points: NDArray[np.float64],
    sigma: NDArray[np.float64],
    exist: NDArray[np.float64],
) -> NDArray[np.bool_]:
    """Move each junction to the least-squares meeting point of its incident polylines (in place).

    Near a junction the cross profiles mix several bands, so each incident polyline is
    represented by the line through its fitted vertices at arc distance ``h + 1 .. h + 6``
    cells from the junction (``h`` the band half-width there). The junction moves to the point
    with the least sum of squared distances to those lines, when at least two of them cross
    at a clear angle; its ``sigma`` and existence become the median over those vertices, and
    the chain vertices closer than ``h + 1`` cells to it (their profiles mix bands) are dropped
    (free ends are kept, so every polyline keeps at least two vertices).

    Returns:
        ``(N,)`` bool, the vertices to drop.
    """
    drop = np.zeros(points.shape[0], dtype=bool)
    counts = np.diff(traced.offsets)
    contour = np.repeat(np.arange(counts.size), counts)
    junctions = np.flatnonzero((traced.kind == VERTEX_JUNCTION) & (counts[contour] >= 3))
    if junctions.size == 0:
        return drop
    keys = traced.pixels[junctions, 0] * (int(traced.pixels[:, 1].max()) + 1) + traced.pixels[junctions, 1]
    for key in np.unique(keys):
        members = junctions[keys == key]
        j_rc = traced.pixels[members[0]]
        h = float(dist[j_rc[0], j_rc[1]])
        normal_eq = np.zeros((2, 2))
        rhs = np.zeros(2)
        used: list[NDArray[np.int64]] = []
        near: list[NDArray[np.int64]] = []
        for v in members:
            k = int(contour[v])
            lo, hi = int(traced.offsets[k]), int(traced.offsets[k + 1])
            inward = np.arange(v + 1, hi) if v == lo else np.arange(v - 1, lo - 1, -1)
            steps = np.hypot(*np.diff(traced.points[np.concatenate([[v], inward])], axis=0).T)
            arc = np.cumsum(steps)
            sel = inward[(arc >= h + 1.0) & (arc <= h + 6.0) & fitted[inward]]
            near.append(inward[(arc < h + 1.0) & (traced.kind[inward] == VERTEX_CHAIN)])
            if sel.size < 3:
                continue
            pts = points[sel]
            centre = pts.mean(axis=0)
            _, vecs = np.linalg.eigh(np.cov((pts - centre).T))
            direction = vecs[:, 1]
            projector = np.eye(2) - np.outer(direction, direction)
            normal_eq += projector
            rhs += projector @ centre
            used.append(sel)
        if len(used) < 2 or np.linalg.eigvalsh(normal_eq)[0] < 0.25:
            continue
        meet = np.linalg.solve(normal_eq, rhs)
        if np.hypot(*(meet - points[members[0]])) > h + 2.0:
            continue
        points[members] = meet
        every = np.concatenate(used)
        sigma[members] = np.median(sigma[every])
        exist[members] = np.median(exist[every])
        drop[np.concatenate(near)] = True
    return drop


def _widen_points(
    coords: NDArray[np.float64],
    offsets: NDArray[np.int64],
    sigma_m: NDArray[np.float64],
    existence: NDArray[np.float64],
    min_length_m: float,
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """Replace every polyline shorter than ``min_length_m`` by a segment of that length.

    A point obstacle (one occupied blob) traces to coincident vertices: a zero-length line that
    GIS tools reject and functions cannot orient. Such a polyline becomes the two-vertex segment
    of length ``min_length_m`` centred on its vertices' mean, along its own end-to-end direction
    (x when the ends coincide), with the largest ``sigma_m`` and existence of its vertices, so
    the obstacle is neither lost nor made less certain. Vectorised over polylines.
    """
    lengths = contour_lengths(coords, offsets, np.zeros(offsets.size - 1, dtype=bool))
    short = lengths < min_length_m
    if not short.any():
        return coords, offsets, sigma_m, existence
    counts = np.diff(offsets)
    contour = np.repeat(np.arange(counts.size), counts)
    starts = offsets[:-1]
    centre = np.column_stack(
        [np.bincount(contour, weights=coords[:, i], minlength=counts.size) / np.maximum(counts, 1) for i in (0, 1)]
    )
    direction = coords[offsets[1:] - 1] - coords[starts]
    norm = np.hypot(direction[:, 0], direction[:, 1])
    unit = np.where((norm > 1e-12)[:, None], direction / np.where(norm > 1e-12, norm, 1.0)[:, None], [1.0, 0.0])
    half = 0.5 * min_length_m * unit
    sigma_max = np.maximum.reduceat(sigma_m, starts)
    existence_max = np.maximum.reduceat(existence, starts)
    new_counts = np.where(short, 2, counts)
    new_offsets = np.concatenate([[0], np.cumsum(new_counts)]).astype(np.int64)
    long_v = np.repeat(~short, counts)
    long_pos = np.flatnonzero(np.repeat(~short, new_counts))
    out_xy = np.empty((int(new_offsets[-1]), 2))
    out_sigma = np.empty(int(new_offsets[-1]))
    out_exist = np.empty(int(new_offsets[-1]))
    out_xy[long_pos], out_sigma[long_pos], out_exist[long_pos] = coords[long_v], sigma_m[long_v], existence[long_v]
    first = new_offsets[:-1][short]
    for pos, sign in ((first, -1.0), (first + 1, 1.0)):
        out_xy[pos] = centre[short] + sign * half[short]
        out_sigma[pos] = sigma_max[short]
        out_exist[pos] = existence_max[short]
    return out_xy, new_offsets, out_sigma, out_exist


def extract_obstacles(
    prob: NDArray[np.float64],
    spec: GridSpec,
    params: ExtractionParams,
    *,
    first_id: int = 0,
    stamp_ns: int = 0,
) -> Fences:
    """Obstacle polylines of a probability grid, paper Fig. 10 lines 4-7.

    Args:
        prob: ``(rows, cols)`` occupancy probabilities on ``spec`` (row along +y); unknown
            cells must already be 0.5.
        spec: the grid's geometry; output coordinates are metres in ``spec.frame_id``.
        params: threshold ``p_occupied``, ``method``, simplification tolerance, minimum length.
        first_id: ``contour_id`` of the first polyline; the others follow consecutively.
        stamp_ns: stamp of the returned set.

    Returns:
        A ``fused`` Fences set of obstacle polylines (label ``obstacle``, no parent). Closed
        outlines are polylines whose first and last vertex coincide. No polyline is shorter
        than the simplification tolerance (at least half a cell): point obstacles become
        short segments (:func:`_widen_points`).
    """
    band = prob > params.p_occupied
    if not np.any(band):
        return Fences.empty(stamp_ns=stamp_ns, frame_id=spec.frame_id, source="fused")
    dist = cv2.distanceTransform(band.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE).astype(np.float64)
    traced = trace(thin(band))
    pr, pc = traced.pixels[:, 0], traced.pixels[:, 1]
    sigma_cells = np.maximum(dist[pr, pc] - 0.5, 0.5)
    existence = np.clip((prob[pr, pc] - 0.5) / 0.5, 0.0, 1.0)
    points = traced.points
    offsets = traced.offsets
    if params.method == "refined":
        points, sigma_cells, existence, drop = _refine(prob, traced, dist, sigma_cells, existence)
        if np.any(drop):
            keep_v = ~drop
            contour = np.repeat(np.arange(offsets.size - 1), np.diff(offsets))
            offsets = np.concatenate([[0], np.cumsum(np.bincount(contour[keep_v], minlength=offsets.size - 1))])
            points, sigma_cells, existence = points[keep_v], sigma_cells[keep_v], existence[keep_v]

    res = spec.resolution_m
    index, offsets = simplify_ragged(
        points, offsets, np.zeros(traced.ring.size, dtype=bool), params.tolerance_m(res) / res
    )
    coords = spec.from_cell_coords(points[index])
    sigma_m = sigma_cells[index] * res
    existence = existence[index]
    coords, offsets, sigma_m, existence = _widen_points(
        coords, offsets, sigma_m, existence, max(params.tolerance_m(res), 0.5 * res)
    )
    keep = contour_lengths(coords, offsets, np.zeros(offsets.size - 1, dtype=bool)) >= params.min_obstacle_length_m
    counts = np.diff(offsets)
    vmask = np.repeat(keep, counts)
    offsets = np.concatenate([[0], np.cumsum(counts[keep])]).astype(np.int64)
    return fused_polylines(coords[vmask], offsets, sigma_m[vmask], existence[vmask], spec, first_id, stamp_ns)


def fused_polylines(
    coords: NDArray[np.float64],
    offsets: NDArray[np.int64],
    sigma_m: NDArray[np.float64],
    existence: NDArray[np.float64],
    spec: GridSpec,
    first_id: int,
    stamp_ns: int,
) -> Fences:
    """A ``fused`` set of obstacle polylines (label ``obstacle``, ids from ``first_id``) in ``spec``'s frame."""
    k = offsets.size - 1
    return Fences(
        coords=coords,
        offsets=offsets,
        sigma_m=sigma_m,
        existence=existence,
        label=np.full(coords.shape[0], Label.OBSTACLE, dtype=np.int8),
        kind=np.full(k, ContourKind.POLYLINE, dtype=np.int8),
        contour_class=np.full(k, ContourClass.OBSTACLE, dtype=np.int8),
        contour_id=first_id + np.arange(k, dtype=np.int64),
        parent_id=np.full(k, NO_PARENT, dtype=np.int64),
        stamp_ns=stamp_ns,
        frame_id=spec.frame_id,
        source="fused",
    )
