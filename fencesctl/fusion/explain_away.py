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
* its obstacle evidence is held for ``fusion.explain_away_lag_s`` of log time (2 s), so that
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

Held evidence is fused in stamp order when a later reading reaches its due time, and all of it
by :meth:`~fencesctl.fusion.tiled_grid.TiledGrid.flush` (``run`` and ``fuse`` flush before the
final fused set; the periodic sets of ``run.extract_every_s`` leave out the echoes of the last
``explain_away_lag_s``). Memory holds the patches of that many seconds of readings.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from fencesctl.core.grid import GridSpec
from fencesctl.fusion.evidence import occupied_probability
from fencesctl.fusion.logodds import expit, logit
from fencesctl.fusion.params import FusionParams
from fencesctl.fusion.rasterise import Patch


@dataclass(frozen=True, eq=False)
class HeldEchoes:
    """Obstacle evidence of one reading waiting for its due time.

    Args:
        due_ns: log time from which it is fused, integer nanoseconds.
        stamp_ns: the reading's stamp (decay ages the cells from it).
        patch: the reading's positive increments only (``observed`` where they are > 0).
        planes: indices of the grid layers the sensor sees.
    """

    due_ns: int
    stamp_ns: int
    patch: Patch
    planes: tuple[int, ...]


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
