"""How much one reading's Fences may move a cell: the inverse sensor model's strengths.

A Fences vertex carries an existential certainty ``c`` in ``[0, 1]`` (paper section IV); the
fusion turns it into the occupancy probability one reading assigns to a cell, and so into the
log-odds increment of the Bayesian update (:mod:`fencesctl.fusion.logodds`):

* **Obstacle** of certainty ``c`` at distance ``d`` from its polyline, positional uncertainty
  ``sigma``: strength ``s = c exp(-d^2 / 2 sigma^2)`` (the paper's band, DESIGN.md) and
  ``P(occ) = 0.5 + (hit_p - 0.5) s``.
* **Free space** of certainty ``c``: ``P(occ) = 0.5 - (0.5 - miss_p) c``.

``hit_p`` and ``miss_p`` are the probabilities of one observation at full certainty: defaults
0.9 and 0.4 (a hit moves a cell by ``logit(0.9) = +2.20``, a miss by ``logit(0.4) = -0.41``).
The miss is OctoMap's; the hit is stronger than OctoMap's 0.7 (+0.85), which keeps the ratio of
Cartographer's model (hit 0.55 / miss 0.49: +0.20 / -0.04, about 5 : 1). It was chosen by
measurement (``benchmarks/bench_evidence.py``): with 0.7 the kerbs that only the ultrasonic
echoes report, and the cars' sides seen at grazing angles, stay below ``p_occupied`` in the
simulated street and car park (completeness 0.87 / 0.82 instead of 0.94 / 0.88), while the real
FR079 log is as good or better (hit coverage 0.985 -> 0.99). Why asymmetric, and not ``c``
itself:

* A free observation is weaker evidence than a hit. A beam that passed a cell saw nothing
  there *at its bearing*; a thin wall seen at a grazing angle, a chair leg between two beams
  or a small pose error all make a single beam's "free" wrong far more often than a return
  is wrong. With the defaults a LiDAR wall vertex (``c = 0.9``) adds ``+1.82`` and free space
  next to the sensor (``c = 0.7``) ``-0.28``: six free observations undo one hit, and a wall
  saturated at the clamp (``logit(0.97) = 3.48``) takes a dozen full-strength free readings to
  fall back to unknown, not two (the earlier ``P = 0.5 -/+ 0.5 c`` mapping gave ``-1.73`` per
  free reading against ``+2.94`` per hit, so two free readings erased a wall).
* Weak certainties stay weak: far free space (``c`` near 0) and no-return free space (the
  LiDAR model halves its certainty) add little per reading, and repeated views of the same
  geometry are not fused at all (:mod:`fencesctl.fusion.tiled_grid`), so a far region becomes
  certain free only when many different viewpoints agree.

``hit_p = 1`` and ``miss_p = 0`` give back the band of the paper, ``P = 0.5 +/- 0.5 c``.
Probabilities are clipped to ``[reading_min_p, reading_max_p]`` before the logit.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fencesctl.fusion.params import FusionParams


def occupied_probability(strength: ArrayLike, params: FusionParams) -> NDArray[np.float64]:
    """``P(occ) = 0.5 + (hit_p - 0.5) s`` of obstacle strengths ``s = c exp(-d^2 / 2 sigma^2)`` in ``[0, 1]``."""
    s = np.asarray(strength, dtype=np.float64)
    return np.asarray(0.5 + (params.hit_p - 0.5) * s, dtype=np.float64)


def free_probability(certainty: ArrayLike, params: FusionParams) -> NDArray[np.float64]:
    """``P(occ) = 0.5 - (0.5 - miss_p) c`` of free-space certainties ``c`` in ``[0, 1]``."""
    c = np.asarray(certainty, dtype=np.float64)
    return np.asarray(0.5 - (0.5 - params.miss_p) * c, dtype=np.float64)
