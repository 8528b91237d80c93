"""Ranging LiDAR model (paper section IV-B, Fig. 3, figs. 7 and 8 right).

Beam ``i`` of a :class:`~fencesctl.core.readings.LaserScanReading` points at
``angle_min + i * angle_increment`` in the sensor frame; ``reading.status`` classifies it
(REP-117) as HIT, NO_RETURN or INVALID. Hits beyond a configured ``max_range_m`` count as
no return.

**Field of view** (step 1). The circular sector spanned by the beams, radius ``max_range_m``
(``range_max`` of the reading unless configured; paper example 160 deg, 75 m). A scan whose
beams cover 360 deg (``n * |angle_increment| >= 2 pi``) is a full disc.

**Existential certainty** (step 2). Free space: ``c(r) = free_certainty * (1 - r / r_vanish)``,
linear in the range (Weiss et al.) and 0 at ``r_vanish`` (``vanish_range_m``; by default
where the gap between neighbouring beams reaches ``min_object_width_m``, at most the maximum
range), clipped at 0 beyond. Obstacles: ``obstacle_certainty`` lowered towards both
ends of each polyline: a vertex ``d`` vertices from the nearer end gets the factor
``f + (1 - f) * min(d, m) / m`` with ``f = edge_certainty_fraction`` (0.7) and
``m = edge_vertices`` (2), i.e. 70 %, 85 %, then 100 % (Bouzouraa: shiny objects look larger).

**Fences** (step 3).

* Dropouts: a run of fewer than ``min_no_return_beams`` (3) no-return beams between two hits
  is taken for a surface that did not reflect (glass, a dark patch), not a view into the
  distance: its vertices sit at the nearer neighbouring hit's range, label
  ``field_of_view``, existence ``c(r)``. On a real indoor log (Freiburg 079) isolated
  no-return beams otherwise clear a disc of ``r_vanish`` around the building.
* Free polygon: one vertex per beam, consecutive beams connected; where consecutive beams
  break apart (adaptive breakpoint test) a step vertex at the nearer range half-way between
  the two beams keeps the polygon from cutting across the unseen region behind the nearer hit. HIT: at the hit, label
  ``obstacle``, existence ``c(r)``. NO_RETURN: at ``r_vanish``, label ``field_of_view``,
  existence 0 (it still clears free space up to there). A sector scan starts and ends at the
  sensor origin (label ``field_of_view``, existence ``free_certainty``); a 360 deg scan gives a
  closed ring around the sensor without the origin.
* INVALID beams (NaN, ``-inf``, 0, below ``range_min``) claim no free space: the polygon is
  split there, each run of >= 2 consecutive valid beams becomes its own polygon
  ``origin, beams...``. So the wedge between the neighbours of an invalid beam is unknown
  (not free), and no polygon ever touches itself at the origin. Runs of a single valid beam
  span no area and give no polygon.
* Obstacles: consecutive hits are clustered by the adaptive breakpoint detector
  (:mod:`fencesctl.sensors.breakpoints`, ``lambda = breakpoint_lambda_deg``); a no-return beam
  between two hits always separates them, invalid beams are skipped (the detector sees the
  wider angle). A cluster of >= 2 hits is a polyline through its hits; a single hit is a
  2-vertex polyline perpendicular to its beam, ``max(beam_divergence_rad, |angle_increment|)``
  wide, both vertices at the edge factor. A 360 deg scan whose hits all connect gives one
  closed polyline (first vertex repeated at the end) with the full certainty.
* ``sigma_m = sqrt(range_sigma_m^2 + (r * beam_divergence_rad / 2)^2)`` on hit vertices; 0 on
  field-of-view vertices and the origin, whose positions are exact by construction.
* Optional decimation (``max_error_m > 0``): Douglas-Peucker on all contours at once
  (vectorised over contours, iterating over split depth), never removing the ends of a
  contour, the origin, or a vertex where the label changes. Vertices keep their attributes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fencesctl.core.contours import ring_areas, simplify_keep_mask, successors
from fencesctl.core.fences import NO_PARENT, ContourClass, ContourKind, Fences, Label
from fencesctl.core.readings import BeamStatus, LaserScanReading
from fencesctl.sensors.base import Conversion, require
from fencesctl.sensors.breakpoints import adaptive_breakpoints, breakpoint_distance_m, cluster_offsets
from fencesctl.sensors.registry import register_model

__all__ = ["LidarModel", "LidarParams"]

_FULL_TURN = 2.0 * math.pi


@dataclass(frozen=True)
class LidarParams:
    """Parameters of :class:`LidarModel`; every field has the documented default.

    Args:
        max_range_m: maximum range; ``None`` takes the reading's ``range_max``. Hits beyond
            it count as no return.
        vanish_range_m: range where the free certainty reaches 0 and where no-return vertices
            are placed; ``None`` derives it from ``min_object_width_m``.
        min_object_width_m: free certainty falls linearly because small objects can hide
            between diverging beams (Weiss et al., paper IV-B); it vanishes where the gap
            between neighbouring beams reaches this width:
            ``r_vanish = min(max_range, min_object_width_m / |angle_increment|)`` (0.2 m; 23 m
            for a 0.5 deg scanner, 46 m at 0.25 deg). ``None`` puts ``r_vanish`` at the maximum
            range, as in the paper's figure 7. Ignored when ``vanish_range_m`` is set.
        free_certainty: free certainty ``c0`` at the sensor (0.7).
        obstacle_certainty: base obstacle certainty (0.9).
        edge_certainty_fraction: factor at the end vertices of an obstacle polyline (0.7).
        edge_vertices: number of vertices over which the factor rises back to 1 (2).
        breakpoint_lambda_deg: ``lambda`` of the adaptive breakpoint detector, degrees (10).
        range_sigma_m: range noise standard deviation ``sigma_r``, metres (0.03).
        beam_divergence_rad: full beam divergence, radians (0.003).
        max_error_m: decimation tolerance in metres; 0 keeps one vertex per beam.
        min_no_return_beams: a run of fewer consecutive no-return beams with a hit on both
            sides is a *dropout* (a surface that did not reflect: glass, a dark patch, a
            specular spot), not a view into the distance: its beams clear free space only up
            to the nearer of the two neighbouring hits. 1 turns this off (every no-return beam
            clears to ``r_vanish``, as in the paper). Default 3.
        no_return_range_m: a no-return beam (not a dropout) clears free space up to
            ``min(r_vanish, no_return_range_m)``; ``None`` clears up to ``r_vanish`` as in the
            paper. Nothing reflected says less than a return does (glass, black paint and the
            sky all look alike), so peers clear only part of such a ray (Cartographer's
            ``missing_data_ray_length``, 5 m). Default 5 m.
        no_return_certainty_fraction: existence of a no-return vertex as a fraction of
            ``c(r)`` at its range (0.5): free space seen by a beam that returned nothing is
            weaker evidence than free space in front of a hit.
    """

    max_range_m: float | None = None
    vanish_range_m: float | None = None
    min_object_width_m: float | None = 0.2
    free_certainty: float = 0.7
    obstacle_certainty: float = 0.9
    edge_certainty_fraction: float = 0.7
    edge_vertices: int = 2
    breakpoint_lambda_deg: float = 10.0
    range_sigma_m: float = 0.03
    beam_divergence_rad: float = 0.003
    max_error_m: float = 0.0
    min_no_return_beams: int = 3
    no_return_range_m: float | None = 5.0
    no_return_certainty_fraction: float = 0.5

    def __post_init__(self) -> None:
        for key in ("max_range_m", "vanish_range_m", "min_object_width_m", "no_return_range_m"):
            value = getattr(self, key)
            require(value is None or (math.isfinite(value) and value > 0), key, "null or a number > 0", value)
        for key in ("free_certainty", "obstacle_certainty", "edge_certainty_fraction", "no_return_certainty_fraction"):
            value = getattr(self, key)
            require(0.0 <= value <= 1.0, key, "a certainty in [0, 1]", value)
        require(self.edge_vertices >= 1, "edge_vertices", "an integer >= 1", self.edge_vertices)
        require(self.min_no_return_beams >= 1, "min_no_return_beams", "an integer >= 1", self.min_no_return_beams)
        require(
            0.0 < self.breakpoint_lambda_deg <= 90.0,
            "breakpoint_lambda_deg",
            "an angle in (0, 90]",
            self.breakpoint_lambda_deg,
        )
        for key in ("range_sigma_m", "beam_divergence_rad", "max_error_m"):
            value = getattr(self, key)
            require(math.isfinite(value) and value >= 0, key, "a finite number >= 0", value)


@dataclass(frozen=True)
class _Beams:
    """Per-beam classification and free-space vertex of one scan."""

    n: int
    full: bool
    angles_rad: NDArray[np.float64]
    ranges_m: NDArray[np.float64]
    hit: NDArray[np.bool_]
    no_return: NDArray[np.bool_]
    invalid: NDArray[np.bool_]
    max_range_m: float
    vanish_range_m: float
    no_return_range_m: float
    """Range of a no-return beam's vertex: ``min(r_vanish, no_return_range_m)``."""
    dropout: NDArray[np.bool_]
    """No-return beams of a short run between two hits (see ``LidarParams.min_no_return_beams``)."""
    dropout_range_m: NDArray[np.float64]
    """Range up to which a dropout beam clears: the nearer neighbouring hit (NaN elsewhere)."""


def _dropouts(
    hit: NDArray[np.bool_], no_return: NDArray[np.bool_], ranges_m: NDArray[np.float64], shorter_than: int
) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Short runs of no-return beams bounded by hits on both sides, and the range they may clear."""
    n = no_return.size
    dropout = np.zeros(n, dtype=bool)
    clear = np.full(n, np.nan)
    if shorter_than <= 1 or not no_return.any():
        return dropout, clear
    edges = np.diff(np.concatenate([[0], no_return.astype(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1)  # one past the run
    inner = (starts > 0) & (ends < n) & (ends - starts < shorter_than)
    starts, ends = starts[inner], ends[inner]
    bounded = hit[starts - 1] & hit[np.minimum(ends, n - 1)]
    starts, ends = starts[bounded], ends[bounded]
    if starts.size == 0:
        return dropout, clear
    lengths = ends - starts
    idx = np.repeat(starts, lengths) + (
        np.arange(int(lengths.sum())) - np.repeat(np.cumsum(lengths) - lengths, lengths)
    )
    dropout[idx] = True
    clear[idx] = np.repeat(np.minimum(ranges_m[starts - 1], ranges_m[ends]), lengths)
    return dropout, clear


def _wrap(angle: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.asarray((angle + np.pi) % (2.0 * np.pi) - np.pi, dtype=np.float64)


def _chord_range(
    ra: NDArray[np.float64],
    ta: NDArray[np.float64],
    rb: NDArray[np.float64],
    tb: NDArray[np.float64],
    phi: NDArray[np.float64],
    same: NDArray[np.bool_],
) -> NDArray[np.float64]:
    """Range along the ray at ``phi`` of the chord from ``(ra, ta)`` to ``(rb, tb)`` (polar equation of a line)."""
    num = ra * rb * np.sin(tb - ta)
    den = ra * np.sin(phi - ta) + rb * np.sin(tb - phi)
    flat = same | (np.abs(den) < 1e-12)
    return np.asarray(np.where(flat, np.minimum(ra, rb), num / np.where(den == 0, 1.0, den)), dtype=np.float64)


def _insert_after(values: NDArray[Any], at: NDArray[np.intp], new: ArrayLike) -> NDArray[Any]:
    """``np.insert(values, at, new, axis=0)`` for sorted ``at``, as two scatters (no copy per insertion)."""
    n = values.shape[0]
    m = at.size
    out = np.empty((n + m, *values.shape[1:]), dtype=values.dtype)
    out[np.arange(n) + np.searchsorted(at, np.arange(n), side="right")] = values
    out[at + np.arange(m)] = new
    return out


class LidarModel:
    """Ranging LiDAR scans to Fences, paper section IV-B (see the module docstring)."""

    name = "lidar"

    def __init__(self, params: LidarParams | None = None) -> None:
        """Build the model.

        Args:
            params: model parameters; ``None`` for the defaults.
        """
        self.params = params or LidarParams()

    # -- helpers ----------------------------------------------------------------------------

    def sigma_m(self, range_m: ArrayLike) -> NDArray[np.float64]:
        """``sqrt(sigma_r^2 + (r * divergence / 2)^2)`` for hits at ``range_m``, metres."""
        r = np.asarray(range_m, dtype=np.float64)
        p = self.params
        return np.asarray(np.hypot(p.range_sigma_m, r * p.beam_divergence_rad / 2.0), dtype=np.float64)

    def free_certainty(self, range_m: ArrayLike, vanish_range_m: float) -> NDArray[np.float64]:
        """``c(r) = c0 (1 - r / r_vanish)``, clipped to ``[0, c0]``."""
        r = np.asarray(range_m, dtype=np.float64)
        c = self.params.free_certainty * (1.0 - r / vanish_range_m)
        return np.asarray(np.clip(c, 0.0, self.params.free_certainty), dtype=np.float64)

    def _beams(self, reading: LaserScanReading) -> _Beams:
        p = self.params
        max_range = p.max_range_m if p.max_range_m is not None else reading.range_max_m
        inc = abs(reading.angle_increment_rad)
        if p.vanish_range_m is not None:
            vanish = p.vanish_range_m
        elif p.min_object_width_m is not None and inc > 0:
            vanish = min(max_range, p.min_object_width_m / inc)
        else:
            vanish = max_range
        status = reading.status
        r = reading.ranges_m
        with np.errstate(invalid="ignore"):
            far = (status == BeamStatus.HIT) & (r > max_range)
        hit = (status == BeamStatus.HIT) & ~far
        no_return = (status == BeamStatus.NO_RETURN) | far
        n = reading.n_beams
        full = n >= 3 and n * abs(reading.angle_increment_rad) >= _FULL_TURN * (1.0 - 1e-6)
        dropout, dropout_range = _dropouts(hit, no_return, r, p.min_no_return_beams)
        return _Beams(
            n=n,
            full=bool(full),
            angles_rad=reading.angles_rad,
            ranges_m=r,
            hit=hit,
            no_return=no_return,
            invalid=status == BeamStatus.INVALID,
            max_range_m=float(max_range),
            vanish_range_m=float(vanish),
            no_return_range_m=float(vanish if p.no_return_range_m is None else min(vanish, p.no_return_range_m)),
            dropout=dropout,
            dropout_range_m=dropout_range,
        )

    # -- Fig. 3 -----------------------------------------------------------------------------

    def field_of_view(self, reading: LaserScanReading) -> NDArray[np.float64]:
        """Step 1: the sector (or disc) at the maximum range, sampled at most every degree.

        Returns:
            ``(M, 2)`` open ring in the sensor frame, metres: origin first for a sector, a
            circle for a 360 deg scan, empty for a scan without beams.
        """
        b = self._beams(reading)
        if b.n == 0:
            return np.zeros((0, 2))
        if b.full:
            phi = np.linspace(0.0, _FULL_TURN, 361)[:-1]
            return np.asarray(b.max_range_m * np.column_stack([np.cos(phi), np.sin(phi)]), dtype=np.float64)
        first, last = float(b.angles_rad[0]), float(b.angles_rad[-1])
        count = max(2, math.ceil(abs(last - first) / math.radians(1.0)) + 1)
        phi = np.linspace(first, last, count)
        arc = b.max_range_m * np.column_stack([np.cos(phi), np.sin(phi)])
        return np.concatenate([np.zeros((1, 2)), arc])

    def existence(
        self, reading: LaserScanReading, points_m: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Step 2: free and obstacle certainty at points of the sensor frame.

        Free: ``c(r)`` inside the free polygons, with the same boundary as :meth:`convert`'s:
        between two valid beams the straight segment joining their vertices, or, where the
        beams break apart, the two segments through the shadow step vertex; dropouts clear to
        the nearer neighbouring hit; wedges next to invalid beams are not free.
        Obstacle: for the nearest beam, if it is a hit, its polyline certainty times
        ``exp(-(r - r_hit)^2 / (2 sigma^2))``.

        Args:
            reading: the scan.
            points_m: ``(P, 2)`` points, metres.

        Returns:
            ``(free (P,), obstacle (P,))`` in ``[0, 1]``.
        """
        pts = np.asarray(points_m, dtype=np.float64).reshape(-1, 2)
        b = self._beams(reading)
        zeros = np.zeros(pts.shape[0])
        if b.n == 0:
            return zeros, zeros.copy()
        inc = reading.angle_increment_rad
        r = np.hypot(pts[:, 0], pts[:, 1])
        phi = np.arctan2(pts[:, 1], pts[:, 0])
        step = abs(inc) if inc != 0 else 1.0
        rel = np.mod((phi - reading.angle_min_rad) * (1.0 if inc >= 0 else -1.0), _FULL_TURN) / step
        # in a sector, angles just before the first beam come out near 2 pi: make them negative
        wrapped = np.where(rel > b.n - 1 + 0.5, rel - _FULL_TURN / step, rel)
        rel = np.mod(rel, b.n) if b.full else wrapped
        free_r = np.where(b.hit, b.ranges_m, np.where(b.dropout, b.dropout_range_m, b.no_return_range_m))
        valid = ~b.invalid
        j0 = np.floor(rel).astype(np.int64)
        inside = (rel >= 0) & (rel <= b.n - 1) if not b.full else np.ones(rel.shape, dtype=bool)
        j0 = np.clip(j0, 0, b.n - 1)
        j1 = (j0 + 1) % b.n if b.full else np.minimum(j0 + 1, b.n - 1)
        r0, r1 = free_r[j0], free_r[j1]
        t0, t1 = b.angles_rad[j0], b.angles_rad[j1]
        same = j0 == j1
        # where the polygon has a shadow step between the two beams (see _shadow_steps), the ray
        # meets the chord from the beam on its side of the half-way ray to the step vertex
        turn = _wrap(t1 - t0)
        near = np.minimum(r0, r1)
        gap = np.hypot(r1 * np.cos(t1) - r0 * np.cos(t0), r1 * np.sin(t1) - r0 * np.sin(t0))
        dmax = breakpoint_distance_m(
            near,
            np.abs(turn),
            lambda_rad=math.radians(self.params.breakpoint_lambda_deg),
            sigma_r_m=self.params.range_sigma_m,
        )
        step = ~same & (gap > dmax) & (np.abs(r0 - r1) > 1e-9)
        mid = t0 + 0.5 * turn
        before = _wrap(phi - mid) * turn < 0.0
        ra = np.where(step & ~before, near, r0)
        ta = np.where(step & ~before, mid, t0)
        rb = np.where(step & before, near, r1)
        tb = np.where(step & before, mid, t1)
        chord = _chord_range(ra, ta, rb, tb, phi, same)
        free_ok = inside & valid[j0] & valid[j1] & (r <= chord)
        if not b.full and b.n < 2:
            free_ok[:] = False
        free = np.where(free_ok, self.free_certainty(r, b.vanish_range_m), 0.0)
        obstacle = zeros.copy()
        hit_idx = np.flatnonzero(b.hit)
        if hit_idx.size:
            cert = np.zeros(b.n)
            seq, offsets, closed = self._clusters(b, reading.angle_increment_rad)
            factor = self._edge_factor(offsets, closed)
            np.maximum.at(cert, seq, self.params.obstacle_certainty * factor)
            near = np.rint(rel).astype(np.int64)
            near_ok = (near >= 0) & (near < b.n) if not b.full else np.ones(near.shape, dtype=bool)
            near = np.mod(near, b.n)
            rr = b.ranges_m[near]
            sig = np.maximum(self.sigma_m(np.where(b.hit[near], rr, 0.0)), 1e-9)
            with np.errstate(invalid="ignore"):
                bump = np.exp(-0.5 * ((r - np.where(b.hit[near], rr, np.inf)) / sig) ** 2)
            obstacle = np.where(near_ok & b.hit[near], cert[near] * np.nan_to_num(bump), 0.0)
        return np.asarray(free, dtype=np.float64), np.asarray(obstacle, dtype=np.float64)

    def convert(self, reading: LaserScanReading, *, source: str) -> Fences:
        """Fig. 3 for one scan: free polygon(s) + obstacle polylines in the sensor frame."""
        return self.convert_counted(reading, source=source).fences

    def convert_counted(self, reading: LaserScanReading, *, source: str) -> Conversion:
        """Like :meth:`convert`, with counters of hits, no-return and invalid beams and clusters."""
        b = self._beams(reading)
        inc = reading.angle_increment_rad
        poly = self._free_polygons(b)
        lines = self._obstacle_polylines(b, inc)
        n_poly = poly[1].size - 1
        n_line = lines[1].size - 1
        coords = np.concatenate([poly[0], lines[0]])
        offsets = np.concatenate([poly[1], poly[1][-1] + lines[1][1:]]).astype(np.int64)
        sigma = np.concatenate([poly[2], lines[2]])
        existence = np.concatenate([poly[3], lines[3]])
        label = np.concatenate([poly[4], np.full(lines[0].shape[0], Label.OBSTACLE, dtype=np.int8)])
        if self.params.max_error_m > 0 and coords.shape[0]:
            fixed = np.concatenate([poly[5], np.zeros(lines[0].shape[0], dtype=bool)])
            change = label[1:] != label[:-1]
            fixed[1:] |= change
            fixed[:-1] |= change
            # open chains between their ends: a polygon's closing segment joins two kept vertices
            open_chains = np.zeros(offsets.size - 1, dtype=bool)
            keep = simplify_keep_mask(coords, offsets, open_chains, self.params.max_error_m, fixed)
            counts_k = np.add.reduceat(keep.astype(np.int64), offsets[:-1]) if offsets.size > 1 else np.zeros(0)
            offsets = np.concatenate([[0], np.cumsum(counts_k)]).astype(np.int64)
            coords, sigma, existence, label = coords[keep], sigma[keep], existence[keep], label[keep]
        k = n_poly + n_line
        fences = Fences(
            coords=coords,
            offsets=offsets,
            sigma_m=sigma,
            existence=existence,
            label=label,
            kind=np.array([ContourKind.POLYGON] * n_poly + [ContourKind.POLYLINE] * n_line, dtype=np.int8),
            contour_class=np.array(
                [ContourClass.FREE_SPACE] * n_poly + [ContourClass.OBSTACLE] * n_line, dtype=np.int8
            ),
            contour_id=np.arange(k, dtype=np.int64),
            parent_id=np.full(k, NO_PARENT, dtype=np.int64),
            stamp_ns=reading.stamp_ns,
            frame_id=reading.frame_id,
            source=source,
            viewpoint=(0.0, 0.0, 0.0),
        )
        counts = {
            "beams": b.n,
            "hits": int(np.count_nonzero(b.hit)),
            "no_return_beams": int(np.count_nonzero(b.no_return)),
            "dropout_beams": int(np.count_nonzero(b.dropout)),
            "invalid_beams": int(np.count_nonzero(b.invalid)),
            "free_polygons": n_poly,
            "obstacle_polylines": n_line,
        }
        return Conversion(fences, counts)

    def convert_many(self, readings: Sequence[LaserScanReading], *, source: str) -> list[Conversion]:
        """:meth:`convert_counted` of every scan, vectorised over the scans of one beam geometry.

        Same sets and counters as one scan at a time (:mod:`fencesctl.sensors.lidar_batch`).
        """
        from fencesctl.sensors.lidar_batch import convert_scans

        return convert_scans(self, readings, source=source)

    # -- free space -------------------------------------------------------------------------

    def _free_polygons(
        self, b: _Beams
    ) -> tuple[
        NDArray[np.float64],
        NDArray[np.int64],
        NDArray[np.float64],
        NDArray[np.float64],
        NDArray[np.int8],
        NDArray[np.bool_],
    ]:
        """Coords, offsets, sigma, existence, label and origin mask of the free polygons."""
        free_r = np.where(b.hit, b.ranges_m, np.where(b.dropout, b.dropout_range_m, b.no_return_range_m))
        beam_xy = np.column_stack([free_r * np.cos(b.angles_rad), free_r * np.sin(b.angles_rad)])
        beam_sigma = np.where(b.hit, self.sigma_m(np.where(b.hit, b.ranges_m, 0.0)), 0.0)
        c = self.free_certainty(free_r, b.vanish_range_m)
        beam_ex = np.where(b.hit | b.dropout, c, self.params.no_return_certainty_fraction * c)
        beam_label = np.where(b.hit, Label.OBSTACLE, Label.FIELD_OF_VIEW).astype(np.int8)
        valid = ~b.invalid
        if b.full and valid.all():
            seq = np.arange(b.n)
            offsets = np.array([0, b.n], dtype=np.int64)
        else:
            start = int(np.flatnonzero(b.invalid)[0]) if b.full else 0
            order = np.roll(np.arange(b.n), -start)
            v = valid[order]
            edges = np.diff(np.concatenate([[0], v.astype(np.int8), [0]]))
            starts = np.flatnonzero(edges == 1)
            lengths = np.flatnonzero(edges == -1) - starts
            long_run = lengths >= 2
            starts, lengths = starts[long_run], lengths[long_run]
            counts = lengths + 1
            offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
            seq = np.full(int(offsets[-1]), -1, dtype=np.int64)
            within = np.arange(int(lengths.sum())) - np.repeat(np.cumsum(lengths) - lengths, lengths)
            seq[np.repeat(offsets[:-1] + 1, lengths) + within] = order[np.repeat(starts, lengths) + within]
        origin = seq < 0
        s = np.where(origin, 0, seq)
        coords = np.where(origin[:, None], 0.0, beam_xy[s]) if seq.size else np.zeros((0, 2))
        sigma = np.where(origin, 0.0, beam_sigma[s]) if seq.size else np.zeros(0)
        existence = np.where(origin, self.params.free_certainty, beam_ex[s]) if seq.size else np.zeros(0)
        label = (
            np.where(origin, Label.FIELD_OF_VIEW, beam_label[s]).astype(np.int8) if seq.size else np.zeros(0, np.int8)
        )
        coords, offsets, sigma, existence, label, origin = self._shadow_steps(
            np.asarray(coords, dtype=np.float64).reshape(-1, 2), offsets, sigma, existence, label, origin, b
        )
        # drop polygons without area (e.g. two opposite beams): they claim nothing
        if offsets.size > 1:
            good = np.abs(ring_areas(coords, offsets)) > 1e-12
            if not good.all():
                vmask = np.repeat(good, np.diff(offsets))
                offsets = np.concatenate([[0], np.cumsum(np.diff(offsets)[good])]).astype(np.int64)
                coords, sigma, existence, label, origin = (
                    coords[vmask],
                    sigma[vmask],
                    existence[vmask],
                    label[vmask],
                    origin[vmask],
                )
        return (
            np.asarray(coords, dtype=np.float64).reshape(-1, 2),
            offsets,
            np.asarray(sigma, dtype=np.float64),
            np.asarray(existence, dtype=np.float64),
            label,
            origin,
        )

    def _shadow_steps(
        self,
        coords: NDArray[np.float64],
        offsets: NDArray[np.int64],
        sigma: NDArray[np.float64],
        existence: NDArray[np.float64],
        label: NDArray[np.int8],
        origin: NDArray[np.bool_],
        b: _Beams,
    ) -> tuple[
        NDArray[np.float64],
        NDArray[np.int64],
        NDArray[np.float64],
        NDArray[np.float64],
        NDArray[np.int8],
        NDArray[np.bool_],
    ]:
        """Insert a step vertex at every range discontinuity of the free polygon.

        Joining a near hit straight to a far neighbour (a farther hit, or a no-return vertex at
        ``r_vanish``) would draw a chord across the region *behind* the near hit, which the
        scan never saw. Where consecutive beams break apart (the adaptive breakpoint test of
        the clustering), a vertex at the nearer range on the ray half-way between the two
        beams is inserted: each beam claims free space over half the angle to its neighbour,
        the far beam no more (pessimistic free space, paper section IV), and a lone far beam
        between two near ones still clears a sliver of non-zero width, so polygons stay
        valid. The step vertex is labelled ``field_of_view`` (an occlusion edge), with
        ``sigma_m = 0`` and the free certainty of its range.
        """
        n = coords.shape[0]
        if n == 0 or offsets.size < 2:
            return coords, offsets, sigma, existence, label, origin
        nxt = successors(offsets, np.ones(offsets.size - 1, dtype=bool))
        r = np.hypot(coords[:, 0], coords[:, 1])
        ang = np.arctan2(coords[:, 1], coords[:, 0])
        dphi = np.abs((ang[nxt] - ang + np.pi) % (2.0 * np.pi) - np.pi)
        near = np.minimum(r, r[nxt])
        dist = np.hypot(*(coords[nxt] - coords).T)
        dmax = breakpoint_distance_m(
            near,
            dphi,
            lambda_rad=math.radians(self.params.breakpoint_lambda_deg),
            sigma_r_m=self.params.range_sigma_m,
        )
        step = ~origin & ~origin[nxt] & (dist > dmax) & (np.abs(r - r[nxt]) > 1e-9)
        if not step.any():
            return coords, offsets, sigma, existence, label, origin
        k = np.flatnonzero(step)
        mid = ang[k] + 0.5 * ((ang[nxt[k]] - ang[k] + np.pi) % (2.0 * np.pi) - np.pi)
        new_xy = near[k, None] * np.column_stack([np.cos(mid), np.sin(mid)])
        at = k + 1  # after vertex k; for a closing pair this is the end of its ring
        ring = np.searchsorted(offsets, k, side="right") - 1
        added = np.bincount(ring, minlength=offsets.size - 1)
        return (
            _insert_after(coords, at, new_xy),
            np.concatenate([[0], np.cumsum(np.diff(offsets) + added)]).astype(np.int64),
            _insert_after(sigma, at, 0.0),
            _insert_after(existence, at, self.free_certainty(near[k], b.vanish_range_m)),
            _insert_after(label, at, np.int8(Label.FIELD_OF_VIEW)),
            _insert_after(origin, at, False),
        )

    # -- obstacles --------------------------------------------------------------------------

    def _clusters(self, b: _Beams, inc: float) -> tuple[NDArray[np.int64], NDArray[np.int64], bool]:
        """Hit beams in polyline order, cluster offsets, and whether it is one closed ring."""
        h = np.flatnonzero(b.hit)
        m = h.size
        if m == 0:
            return h, np.zeros(1, dtype=np.int64), False
        lam = math.radians(self.params.breakpoint_lambda_deg)
        sig = self.params.range_sigma_m
        r = b.ranges_m[h]
        cum_nr = np.cumsum(b.no_return)
        breaks = adaptive_breakpoints(r, b.angles_rad[h], lambda_rad=lam, sigma_r_m=sig)
        breaks |= (cum_nr[h[1:]] - cum_nr[h[:-1]]) > 0
        if b.full and m >= 2:
            gap = abs(inc) * (h[0] + b.n - h[-1])
            dist = math.sqrt(max(r[-1] ** 2 + r[0] ** 2 - 2.0 * r[-1] * r[0] * math.cos(gap), 0.0))
            dmax = float(breakpoint_distance_m(r[-1], gap, lambda_rad=lam, sigma_r_m=sig))
            wrap_break = dist > dmax or int(cum_nr[-1] - cum_nr[h[-1]] + cum_nr[h[0]]) > 0
            if not wrap_break:
                if not breaks.any():
                    return np.concatenate([h, h[:1]]), np.array([0, m + 1], dtype=np.int64), True
                shift = int(np.flatnonzero(breaks)[0]) + 1
                cyclic = np.roll(np.concatenate([breaks, [False]]), -shift)
                h = np.roll(h, -shift)
                breaks = cyclic[:-1]
        return h, cluster_offsets(breaks, m), False

    def _edge_factor(self, offsets: NDArray[np.int64], closed: bool) -> NDArray[np.float64]:
        """Per hit of the cluster sequence: ``f + (1 - f) min(d, m) / m``, ``d`` from the nearer end."""
        sizes = np.diff(offsets)
        total = int(offsets[-1])
        if closed:
            return np.ones(total)
        which = np.repeat(np.arange(sizes.size), sizes)
        pos = np.arange(total) - offsets[:-1][which]
        d = np.minimum(pos, sizes[which] - 1 - pos)
        f = self.params.edge_certainty_fraction
        m = self.params.edge_vertices
        return np.asarray(f + (1.0 - f) * np.minimum(d, m) / m, dtype=np.float64)

    def _obstacle_polylines(
        self, b: _Beams, inc: float
    ) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
        """Coords, offsets, sigma and existence of the obstacle polylines."""
        seq, offsets, closed = self._clusters(b, inc)
        if seq.size == 0:
            return np.zeros((0, 2)), np.zeros(1, dtype=np.int64), np.zeros(0), np.zeros(0)
        sizes = np.diff(offsets)
        factor = self._edge_factor(offsets, closed)
        single_hit = np.repeat(sizes == 1, sizes)
        copies = np.where(single_hit, 2, 1)
        beam = np.repeat(seq, copies)
        ex = np.repeat(self.params.obstacle_certainty * factor, copies)
        # a single hit spans its beam footprint across the beam: offsets -half, +half
        half = max(self.params.beam_divergence_rad, abs(inc)) / 2.0
        first_copy = np.repeat(np.cumsum(copies) - copies, copies)
        side = np.where(np.repeat(single_hit, copies), np.where(np.arange(beam.size) == first_copy, -half, half), 0.0)
        phi = b.angles_rad[beam] + side
        r = b.ranges_m[beam]
        # the footprint chord is perpendicular to the beam: keep the range along the beam axis
        along = r / np.cos(side)
        xy = np.column_stack([along * np.cos(phi), along * np.sin(phi)])
        vertex_offsets = np.concatenate([[0], np.cumsum(np.where(sizes == 1, 2, sizes))]).astype(np.int64)
        return xy, vertex_offsets, self.sigma_m(r), ex


def _factory(params: LidarParams) -> LidarModel:
    return LidarModel(params)


register_model("lidar", _factory, LidarParams)
