"""Parameters of grid fusion: one frozen record, validated once at construction.

Defaults follow common occupancy-grid practice (OctoMap and ROS costmaps clamp the fused
probability to ``[0.12, 0.97]``; OctoMap's miss 0.4) and the mapping of DESIGN.md
"Grid fusion"; :mod:`fencesctl.fusion.evidence` explains the evidence model.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from fencesctl.core.errors import PipelineConfigError


@dataclass(frozen=True)
class FusionParams:
    """How Fences become evidence and how evidence accumulates.

    Args:
        clamp_min_p: lower bound of the fused occupancy probability; the accumulated
            log-odds are clipped to ``logit(clamp_min_p)`` after every update (keeps a cell
            able to change its mind, Matthies & Elfes style grids with peer defaults).
        clamp_max_p: upper bound of the fused occupancy probability.
        hit_p: occupancy probability one reading gives a cell on an obstacle polyline of
            certainty 1 (0.9; :mod:`fencesctl.fusion.evidence` says why).
        miss_p: occupancy probability one reading gives a cell of free certainty 1 (0.4,
            OctoMap's miss): a free observation is weaker evidence than a hit.
        reading_min_p: smallest probability one reading may assign to a cell; a free-space
            certainty of 1 maps to ``P(occ) = 0`` whose log-odds are infinite, so the
            inverse sensor model is clipped to ``[reading_min_p, reading_max_p]`` first.
        reading_max_p: largest probability one reading may assign to a cell.
        band_cutoff_sigmas: obstacle bands end at this many (floored) standard deviations
            from the polyline; beyond it the Gaussian is below ``e^-4.5`` (0.6 %) of its peak
            for the default 3 and the cell gets no evidence from that band.
        min_sigma_cells: floor of the band's standard deviation in cells (default half a
            cell), so that a band is never thinner than the grid can represent.
        decay_half_life_s: if set, the log-odds of a cell relax towards 0 (``P = 0.5``)
            with this half-life while the cell is not observed; ``None`` disables decay.
        polygon_shift_bits: fractional bits of the sub-pixel vertex coordinates handed to
            ``cv2.fillPoly`` (its ``shift`` argument, 0..16).
        repeat_view_distance_m: a set whose sensor viewpoint moved less than this since the
            last fused set of the same source, and turned less than ``repeat_view_angle_deg``,
            repeats that view and is not fused (counted per source). 0.05 m; 0 fuses every set.
        repeat_view_angle_deg: see ``repeat_view_distance_m`` (1 degree).
        free_needs_every_class: with several visibility layers (sensors that see different
            obstacle classes), a cell is free only where every class was seen free (default);
            ``false``: where any sensor saw it free and no class holds obstacle evidence.
        explain_away_lag_s: log time for which the obstacle evidence of a sensor that
            ``explains_away`` (``sensors.visibility``; default: ultrasonic) is held before it is
            fused, scaled by what the readings of that time saw
            (:mod:`fencesctl.fusion.explain_away`). 6 s: at walking pace (1 m/s) a front corner
            sensor sees a bumper about 4 m ahead, 4 s before the side sensors pass the ground
            behind it, whose free space beyond the first echo then waits ``beyond_echo_lag_s``
            (2 s); 0 scales by what was seen before the echo only.
        beyond_echo_shell_m: depth behind an ultrasonic reading's first echo in which its
            unknown reflector may lie; the reading's free space beyond the first echo is fused
            only along rays that the fused map shows free through this shell and not blocked
            after it (:mod:`fencesctl.fusion.explain_away`). 0.3 m.
        beyond_echo_lag_s: log time for which that free space is held before the map is asked
            (2 s: the readings around it have seen the shell; shorter than
            ``explain_away_lag_s``, so that it explains the arcs of the same place away).

    Raises:
        PipelineConfigError: naming the ``fusion.<field>`` and the bad value.
    """

    clamp_min_p: float = 0.12
    clamp_max_p: float = 0.97
    hit_p: float = 0.9
    miss_p: float = 0.4
    reading_min_p: float = 0.01
    reading_max_p: float = 0.99
    band_cutoff_sigmas: float = 3.0
    min_sigma_cells: float = 0.5
    decay_half_life_s: float | None = None
    polygon_shift_bits: int = 8
    repeat_view_distance_m: float = 0.05
    repeat_view_angle_deg: float = 1.0
    free_needs_every_class: bool = True
    explain_away_lag_s: float = 6.0
    beyond_echo_shell_m: float = 0.3
    beyond_echo_lag_s: float = 2.0

    def __post_init__(self) -> None:
        def fail(name: str, value: object, want: str) -> None:
            msg = f"fusion.{name}: got {value!r}, expected {want}"
            raise PipelineConfigError(msg)

        for name in ("clamp_min_p", "clamp_max_p", "reading_min_p", "reading_max_p"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and 0.0 < value < 1.0):
                fail(name, value, "a probability strictly between 0 and 1")
        for name in ("hit_p", "miss_p"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and 0.0 <= value <= 1.0):
                fail(name, value, "a probability in [0, 1]")
        for name in ("clamp_min_p", "miss_p", "reading_min_p"):
            if not getattr(self, name) < 0.5:
                fail(name, getattr(self, name), "a probability below 0.5")
        for name in ("clamp_max_p", "hit_p", "reading_max_p"):
            if not getattr(self, name) > 0.5:
                fail(name, getattr(self, name), "a probability above 0.5")
        if not (math.isfinite(self.band_cutoff_sigmas) and self.band_cutoff_sigmas > 0):
            fail("band_cutoff_sigmas", self.band_cutoff_sigmas, "a finite number > 0")
        if not (math.isfinite(self.min_sigma_cells) and self.min_sigma_cells > 0):
            fail("min_sigma_cells", self.min_sigma_cells, "a finite number > 0")
        if self.decay_half_life_s is not None and not (
            math.isfinite(self.decay_half_life_s) and self.decay_half_life_s > 0
        ):
            fail("decay_half_life_s", self.decay_half_life_s, "None or a finite number of seconds > 0")
        self._check_repeat_view(fail)
        self._check_held(fail)
        if not (isinstance(self.polygon_shift_bits, int) and 0 <= self.polygon_shift_bits <= 16):
            fail("polygon_shift_bits", self.polygon_shift_bits, "an integer in 0..16")

    def _check_held(self, fail: Callable[[str, object, str], None]) -> None:
        for name in ("explain_away_lag_s", "beyond_echo_lag_s"):
            lag = getattr(self, name)
            if not (isinstance(lag, int | float) and math.isfinite(lag) and 0 <= lag <= 3600):
                fail(name, lag, "a number of seconds in [0, 3600]")
        shell = self.beyond_echo_shell_m
        if not (isinstance(shell, int | float) and math.isfinite(shell) and 0 <= shell <= 100):
            fail("beyond_echo_shell_m", shell, "a number of metres in [0, 100]")

    def _check_repeat_view(self, fail: Callable[[str, object, str], None]) -> None:
        for name in ("repeat_view_distance_m", "repeat_view_angle_deg"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                fail(name, value, "a finite number >= 0 (0 fuses every reading)")
