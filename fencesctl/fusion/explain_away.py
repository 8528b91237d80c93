"""Echoes explained away by what other readings saw: the obstacle evidence of wide-beam sensors.

An ultrasonic echo at range ``r`` says that *some* reflector lies on the arc of radius ``r``
across the lobe, not where on it (the sensor model weights the arc by the two-way directivity,
:mod:`fencesctl.sensors.ultrasonic`). Laid into the grid as it is, every echo from a parked
car's corner paints the whole arc, and its ends reach far into a parking gap that the
readings facing the gap saw free: the gap's edges stay occupied and a parking space no longer
fits. Sonar occupancy mappers answer with *explaining away*, the free space of other readings
carving the arc: the echo came from one reflector, and a cell that other readings saw free is
a less likely source than one believed occupied or not yet seen.

The rule used here, for a sensor configured with ``explains_away`` (default: ultrasonic):

* the reading's free space is fused at once, as for any sensor (its own arc's band stays out of
  it, as always);
* its obstacle evidence is held for ``fusion.explain_away_lag_s`` of log time (6 s), so that
  the readings that pass the gap next have cleared it, and then fused with each cell's
  strength ``s`` scaled by ``min(1, P_i / min(0.5, max_j P_j))``: ``P`` the fused occupancy
  probability of the cells the arc reaches, read from the layers the sensor sees, just
  before the update.

If the echo comes from one cell with a chance proportional to the cell's belief ``P_i`` times
the sensor's own weighting (which the arc's existence already carries), the scale is that
chance relative to a cell nobody has seen (``P = 0.5``). So an arc over unknown or occupied
cells keeps its strength, and a first sighting of an obstacle is not weakened; the cells of an
arc that cross free space seen by other readings get ``P_i / 0.5`` of it (0.24 where the free
space is saturated at ``clamp_min_p`` 0.12); and an arc lying wholly in free space puts its
full strength on its least free cell, so an obstacle that free readings missed is not erased
by them. Free space from a sensor that cannot see a class explains nothing away for that
class: ``P_i`` is the largest of the sensor's layers, so a LiDAR's free space over a kerb does
not weaken the ultrasonic echo from it.

A stronger rule, ``P_i / max_j P_j`` (every cell relative to the most likely one), carved the
parking gaps 1-2 % further but took obstacle evidence from bumpers and car sides seen at
grazing angles, whose arcs touch them at one point and otherwise cross free space: the car
park's completeness fell from 0.901 to 0.893 and the parked cars' observed ends from 0.64 to
0.47 of their outline in the ultrasonic-only drive (``benchmarks/bench_evidence.py``, the parking
scene with its earlier 1.9 m lane).

**Free space beyond the first echo.** A lobe's free space ends at its first echo, so the ground
between a parked car's bumper and the kerb behind a gap, whose lobes always hold the nearer
bumper, was never cleared. A reading with two or more echoes also carries free space of low
existence up to its last echo (:mod:`fencesctl.sensors.ultrasonic`): the sound went that far,
but the first echo's reflector, in a direction the reading does not know, shadows part of it.
The map knows where that reflector is not. That free space is held for
``fusion.beyond_echo_lag_s`` (2 s, so that the readings around it have looked) and then each of
its cells beyond the first echo is fused, with the reading's own free certainty (the polygon's
existence scaled up to that of the reading's own free space at the sensor), only if along the
ray from the sensor (samples every half cell) every echo's *shell*, from one cell before the
echo's range to ``fusion.beyond_echo_shell_m`` (0.3 m) behind it, where that echo's reflector
lies, is believed free (``P <= miss_p``, 0.4: at least one full free reading's worth), and no
cell after the first echo is believed occupied (``P > 0.5``: the side of a car, which a sonar
sees only where it faces the sensor, stops the ray before the car's inside). Unknown cells
after the shells do not stop it: they are what this clears. The echo arcs wait longer (6 s)
than this free space (2 s), so that the arcs of a bumper seen obliquely, whose ends cross the
ground behind the gap's ends, are explained away by it rather than blocking it.

Held evidence is fused in stamp order when a later reading reaches its due time, and all of it
by :meth:`~fencesctl.fusion.tiled_grid.TiledGrid.flush` (``run`` and ``fuse`` flush before the
final fused set; the periodic sets of ``run.extract_every_s`` leave out the echoes of the last
``explain_away_lag_s``). Memory holds the patches of that many seconds of readings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from fencesctl.core.fences import NO_PARENT, ContourClass, ContourKind, Fences
from fencesctl.core.grid import GridSpec
from fencesctl.fusion.evidence import occupied_probability
from fencesctl.fusion.logodds import expit, logit
from fencesctl.fusion.params import FusionParams
from fencesctl.fusion.rasterise import Patch


@dataclass(frozen=True, eq=False)
class Beyond:
    """Free evidence of one reading beyond its first echo, waiting with its echoes.

    Args:
        patch: the negative increments of the reading's free polygons that do not start at
            the sensor (``observed`` where they are < 0).
        origin_xy: the sensor's position in the grid frame, metres.
        echoes_m: ranges from the sensor of the reading's echoes before the region's far end
            (its arcs but the last), ascending: the reflectors whose direction is unknown.
    """

    patch: Patch
    origin_xy: tuple[float, float]
    echoes_m: tuple[float, ...]


@dataclass(frozen=True, eq=False)
class HeldEchoes:
    """Held evidence of one reading waiting for its due time: its echo arcs or its free space beyond the first echo.

    Args:
        due_ns: log time from which it is fused, integer nanoseconds.
        stamp_ns: the reading's stamp (decay ages the cells from it).
        patch: the reading's positive increments only (``observed`` where they are > 0);
            ``None`` if it has none.
        planes: indices of the grid layers the sensor sees.
        beyond: its free space beyond the first echo, if any.
    """

    due_ns: int
    stamp_ns: int
    patch: Patch | None
    planes: tuple[int, ...]
    beyond: Beyond | None = None


_REACH_TOLERANCE_M = 1e-6


_POLYGON = int(ContourKind.POLYGON)
_FREE = int(ContourClass.FREE_SPACE)
_OBSTACLE = int(ContourClass.OBSTACLE)
"""Plain ints of the enum members: an enum attribute costs a microsecond, and this runs for every reading."""


def beyond_contours(fences: Fences) -> NDArray[np.bool_]:
    """``(K,)`` mask of the free polygons reaching beyond the set's nearest echo.

    An ultrasonic reading's own free space ends at its first echo; a free polygon of the set
    that reaches further is its free space of low existence up to its last echo
    (:mod:`fencesctl.sensors.ultrasonic`). Nothing without a viewpoint or an echo arc.
    """
    k = fences.n_contours
    out = np.zeros(k, dtype=bool)
    if fences.viewpoint is None or k < 3:  # two free polygons and an arc at least
        return out
    klass = fences.contour_class
    free = (fences.kind == _POLYGON) & (klass == _FREE) & (fences.parent_id == NO_PARENT)
    arcs = klass == _OBSTACLE
    if np.count_nonzero(free) < 2 or not arcs.any():
        return out
    d = np.hypot(*(fences.coords - np.asarray(fences.viewpoint[:2])).T)
    # contours are contiguous runs of vertices: the nearest and farthest vertex of each by reduceat
    starts = fences.offsets[:-1]
    filled = starts < fences.offsets[1:]
    nearest = np.full(k, np.inf)
    farthest = np.zeros(k)
    nearest[filled] = np.minimum.reduceat(d, starts[filled])
    farthest[filled] = np.maximum.reduceat(d, starts[filled])
    first = float(nearest[arcs].min())
    out[free] = farthest[free] > first + _REACH_TOLERANCE_M
    return out


def beyond_cleared(beyond: Beyond, belief_logodds: NDArray[np.float32], params: FusionParams) -> Patch | None:
    """The cells of ``beyond`` whose ray from the sensor no reflector blocks, by the fused map.

    A cell is kept if, along the ray from the sensor to it, no sample from one cell before the
    first echo on is believed occupied (``P > 0.5``), and every sample in the shell of each
    echo before it (one cell before the echo's range to ``fusion.beyond_echo_shell_m`` after
    it: where that echo's reflector lies) is believed free (``P <= fusion.miss_p``).
    ``belief_logodds`` is the fused log-odds of the patch's window (the largest over the
    sensor's layers); samples outside it count as unknown.
    """
    patch = beyond.patch
    cells = np.flatnonzero(patch.observed)
    if cells.size == 0:
        return None
    res = patch.spec.resolution_m
    rows, cols = patch.logodds.shape
    r, c = np.divmod(cells, cols)
    ox, oy = beyond.origin_xy
    dx = (patch.col0 + c + 0.5) * res - ox
    dy = (patch.row0 + r + 0.5) * res - oy
    rho = np.hypot(dx, dy)
    step = 0.5 * res
    echoes = np.asarray(beyond.echoes_m, dtype=np.float64)
    start = float(echoes[0]) - res
    k = math.ceil((float(rho.max()) - start) / step) + 1
    s = start + step * np.arange(max(k, 1))
    ux, uy = dx / np.maximum(rho, 1e-12), dy / np.maximum(rho, 1e-12)
    sc = np.floor((ox + ux[:, None] * s[None, :]) / res).astype(np.int64) - patch.col0
    sr = np.floor((oy + uy[:, None] * s[None, :]) / res).astype(np.int64) - patch.row0
    inside = (sc >= 0) & (sc < cols) & (sr >= 0) & (sr < rows)
    lo = np.where(inside, belief_logodds[np.clip(sr, 0, rows - 1), np.clip(sc, 0, cols - 1)], np.float32(0.0))
    valid = s[None, :] <= rho[:, None]
    # the reading's own free space covers everything before its first echo
    before = np.asarray(rho < float(echoes[0]), dtype=bool)
    near_echo = (s[:, None] >= echoes[None, :] - res) & (s[:, None] <= echoes[None, :] + params.beyond_echo_shell_m)
    shell = np.asarray(near_echo.any(axis=1), dtype=bool)
    free_lo = float(logit(params.miss_p))
    blocked = before | (valid & ((lo > 0.0) | (shell[None, :] & (lo > free_lo)))).any(axis=1)
    keep = cells[~blocked]
    if keep.size == 0:
        return None
    observed = np.zeros_like(patch.observed)
    observed.reshape(-1)[keep] = True
    logodds = np.where(observed, patch.logodds, np.float32(0.0)).astype(np.float32)
    return Patch(patch.spec, patch.row0, patch.col0, logodds, observed)


def free_part(patch: Patch) -> Patch | None:
    """The negative increments of ``patch`` (``observed`` where < 0), ``None`` if there are none."""
    negative = patch.logodds < 0
    if not negative.any():
        return None
    return Patch(patch.spec, patch.row0, patch.col0, np.where(negative, patch.logodds, np.float32(0.0)), negative)


def split_patch(patch: Patch) -> tuple[Patch, Patch | None]:
    """``(free part, obstacle part)`` of a reading's patch; the obstacle part is ``None`` if empty.

    The free part keeps the reading's ``observed`` mask with its positive increments set to 0
    (those cells are the arc's band, which the reading's own free space never clears); the
    obstacle part is cropped to the bounding box of the positive increments.
    """
    positive = patch.logodds > 0
    free = Patch(patch.spec, patch.row0, patch.col0, np.minimum(patch.logodds, np.float32(0.0)), patch.observed)
    if not positive.any():
        return free, None
    rows = np.flatnonzero(positive.any(axis=1))
    cols = np.flatnonzero(positive.any(axis=0))
    r0, r1, c0, c1 = int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
    res = patch.spec.resolution_m
    row0, col0 = patch.row0 + r0, patch.col0 + c0
    spec = GridSpec(col0 * res, row0 * res, res, r1 - r0, c1 - c0, patch.spec.frame_id)
    window = (slice(r0, r1), slice(c0, c1))
    logodds = np.where(positive[window], patch.logodds[window], np.float32(0.0)).astype(np.float32)
    return free, Patch(spec, row0, col0, logodds, positive[window].copy())


def explained(obstacle: Patch, belief_logodds: NDArray[np.float32], params: FusionParams) -> Patch:
    """The obstacle patch with each cell's strength scaled by ``min(1, P_i / min(0.5, max_j P_j))`` (module doc).

    Args:
        obstacle: positive increments of one reading (from :func:`split_patch`).
        belief_logodds: the fused log-odds of the same window just before the update, the
            largest over the layers the sensor sees.
        params: fusion parameters (``hit_p``, ``reading_max_p``) that made the increments.
    """
    cells = obstacle.observed
    if not cells.any():
        return obstacle
    belief = expit(belief_logodds[cells])
    scale = np.minimum(1.0, belief / min(0.5, float(belief.max())))
    # invert P(occ) = 0.5 + (hit_p - 0.5) s: below reading_max_p the increment was not clipped
    p = expit(obstacle.logodds[cells])
    strength = (p - 0.5) / (params.hit_p - 0.5)
    p_new = np.clip(occupied_probability(strength * scale, params), 0.5, params.reading_max_p)
    logodds = np.zeros_like(obstacle.logodds)
    logodds[cells] = logit(p_new).astype(np.float32)
    return Patch(obstacle.spec, obstacle.row0, obstacle.col0, logodds, cells)
