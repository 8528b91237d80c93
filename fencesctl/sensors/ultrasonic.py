"""Ultrasonic sensor model (paper section IV-A, Fig. 3, eq. 1-3, figs. 6 and 8 left).

The sensor is a piston radiator (:class:`~fencesctl.sensors.acoustics.PistonRadiator`) looking
along +x of its frame. All pressures below are *normalised levels*
``L(r, phi) = p(r, phi) / (2 rho0 c v0)``; the amplitude cancels in every ratio.

**Field of view** (step 1). The region where the pressure magnitude of eq. 3 reaches the
detection threshold ``L_th = L(max_range, 0)``: the on-axis level at the maximum range
(``max_range_m`` of the parameters, or of the reading). Only the main lobe counts
(``|phi| <`` first null of eq. 2, 31.63 deg for R = 1 cm, f = 40 kHz): side lobes are 17.6 dB
down and would only add thin slivers near the sensor that no echo can be attributed to.
Inside the near field (``r <`` :attr:`~PistonRadiator.near_field_peak_m`, 1.16 cm) eq. 1
oscillates; the model treats it as the peak level, which keeps the field monotone in ``r``.
In polar form the boundary is ``r_fov(phi) = k R^2 / (4 asin(L_th / Gamma(phi)))`` (about
``max_range * Gamma(phi)``), with half opening ``phi_edge`` where ``Gamma(phi_edge) = L_th``.

**Existential certainty** (step 2). Normalised pressure times a base certainty (paper: 0.7
free, 0.5 obstacle). Normalisation ``"db"`` (default) maps the level in decibels linearly from
the threshold (0) to the on-axis level at the reference range (1),
``n = log(L / L_th) / log(L_ref / L_th)`` clipped to ``[0, 1]``: ``n`` is the probability that an
object at that point would have given an echo, rising with the margin of its echo above the
detection threshold. The reference range is ``reference_range_m``, by default ``1/sqrt(2)`` of
the maximum range (``reference_range_fraction`` 0.707): there the level is 3 dB above the
threshold, and the echo, which makes the trip twice, 6 dB, a margin that an object somewhat
weaker than the reference target still exceeds. In the far field ``p ~ 1/r``, so on the axis
``n = log(r_max / r) / log(sqrt 2)``: 1 up to 71 % of the range, 0.83 at three quarters of it,
0.30 at 90 %, 0 at the maximum range; off the axis ``n`` falls with the directivity to 0 at the
field-of-view boundary. The lobe so keeps useful free certainty up to an echo anywhere in its
range, as the paper's Fig. 6 shows for an echo at 15 m; with the reference at a quarter of the
range (0.25, the earlier default) ``n`` was 0.21 at three quarters of the range and a 2.2 m
deep parking gap beside the car stayed unknown. The near-field level at the minimum range is
*not* the reference: it is so much louder that everything beyond a metre would normalise to
almost nothing (0.28 at 2 m of a 0.2-5 m sensor). ``"linear"``, ``n = (L - L_th) / (L_ref - L_th)``,
falls off faster.
**Echo arcs.** The angle of an echo is unknown, so its obstacle polyline is the arc across the
field of view at the echo range. How likely the echo came from the direction ``phi`` is the
sensor's sensitivity there, transmitted and received: the two-way directivity ``Gamma(phi)^2``
(``arc_weighting: directivity``, the default). An arc vertex so carries
``obstacle_certainty * n(L(e, 0)) * Gamma(phi)^2``: the echo's own margin on the axis times
0.66 at 10 deg, 0.38 at 15 deg and 0.16 at 20 deg (R = 1 cm, f = 40 kHz); at the arc's ends,
on the field-of-view boundary, ``Gamma = L_th / L(e, 0)``. The paper weighs each vertex with the
normalised pressure, as for free space (``arc_weighting: pressure``); with a normalisation that
keeps the free space useful that gives nearly the whole arc full certainty, and the arcs' ends,
which lie in front of a flat surface seen from the side, stack up into a band before the surface.
Measured on the simulated scenes without drift (``benchmarks/bench_evidence.py``): street
completeness 0.985 and kerbs 0.959 found with the directivity, 0.981 and 0.943 with the pressure,
0.978 and 0.940 with their product; car park 0.901, 0.896 and 0.896.

Vertices on the field-of-view boundary sit at the threshold (certainty 0); inside, fusion
interpolates along the sensor's rays from the origin (certainty ``free_certainty``), so the
whole lobe up to the first echo carries free certainty (:mod:`fencesctl.fusion.rasterise`).

**Fences** (step 3). One free polygon: the sensor origin, then the field-of-view boundary
sampled every ``angle_step_deg`` or less, always including the axis (or at the angle step
whose chord error at the maximum range is ``max_chord_error_m``) from ``-phi_edge`` to
``+phi_edge``, cut at the first echo ``e1`` (polygon = field of view ∩ disc of radius
``e1``). Vertices on the cut arc are labelled
``obstacle``, those on the field-of-view boundary and the origin ``field_of_view``. One
obstacle polyline per echo: the arc at the echo range across the field of view at that range
(the angle of an echo is unknown), sampled with the same step, an odd count ``>= 3``. Echoes at or
beyond the maximum range (below threshold) or ``<= 0`` are ignored and counted. No echo: free
space up to the field-of-view boundary.

**Beyond the first echo.** With two or more echoes the sound demonstrably travelled to the last
one, but the first echo's reflector (in a direction the reading cannot tell) shadows part of
the lobe behind it. The set's last contour is then the free polygon cut at the *last* echo
instead, its existence times ``beyond_echo_certainty`` (0.25): free space of low existence, as
the paper has for space a sensor only partly vouches for. Fusion keeps only the cells of it
whose ray the fused map shows clear of the reflectors (:mod:`fencesctl.fusion.explain_away`).

``sigma_m``: range accuracy ``range_sigma_m + range_sigma_fraction * r`` (defaults 2 cm + 1 %
of the range) on echo vertices (arc and cut); 0 on field-of-view vertices and the origin,
whose positions are exact by construction.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import special

from fencesctl.core.errors import ReadingError
from fencesctl.core.fences import NO_PARENT, ContourClass, ContourKind, Fences, Label
from fencesctl.core.readings import UltrasonicReading
from fencesctl.sensors.acoustics import SPEED_OF_SOUND_M_S, PistonRadiator
from fencesctl.sensors.base import Conversion, require
from fencesctl.sensors.registry import register_model

__all__ = ["UltrasonicModel", "UltrasonicParams", "directivity_angle_rad"]

_J11 = float(special.jn_zeros(1, 1)[0])
_TABLE_X = np.linspace(0.0, _J11, 4097)
_TABLE_GAMMA = np.where(_TABLE_X == 0, 1.0, 2.0 * special.j1(_TABLE_X) / np.where(_TABLE_X == 0, 1.0, _TABLE_X))


@dataclass(frozen=True)
class UltrasonicParams:
    """Parameters of :class:`UltrasonicModel`; every field has the documented default.

    Args:
        radius_m: membrane radius ``R`` (paper: 0.01 m).
        frequency_hz: carrier frequency ``f`` (paper: 40 kHz).
        speed_of_sound_m_s: ``c`` of the medium (air: 344 m/s).
        max_range_m: range whose on-axis pressure is the detection threshold; ``None`` takes
            the reading's ``max_range``.
        reference_range_m: range whose on-axis level maps to certainty 1; ``None`` takes
            ``reference_range_fraction`` of the maximum range; never below the near-field peak.
        reference_range_fraction: the default reference range as a fraction of the maximum
            range (0.707 = ``1/sqrt(2)``: the level 3 dB above the threshold).
        free_certainty: base certainty of free space (paper: 0.7).
        obstacle_certainty: base certainty of obstacles (paper: 0.5).
        normalisation: ``"db"`` (default) or ``"linear"`` normalisation of the pressure.
        arc_weighting: certainty along an echo's arc: ``"directivity"`` (default: the echo's
            normalised on-axis pressure times the two-way directivity ``Gamma(phi)^2``, how
            likely the echo came from that direction) or ``"pressure"`` (the paper: the
            normalised pressure at each vertex, as for free space).
        angle_step_deg: angular sampling step of the field of view and arcs, degrees.
        max_chord_error_m: if set, replaces ``angle_step_deg`` by the step whose chord deviates
            at most this much from a circle of the maximum range, metres.
        range_sigma_m: constant part of the range accuracy, metres.
        range_sigma_fraction: part of the range accuracy proportional to the range.
        beyond_echo_certainty: factor on the free certainty of the region between the first
            and the second echo (module doc, "Beyond the first echo"); 0 leaves it out.
    """

    radius_m: float = 0.01
    frequency_hz: float = 40_000.0
    speed_of_sound_m_s: float = SPEED_OF_SOUND_M_S
    max_range_m: float | None = None
    reference_range_m: float | None = None
    reference_range_fraction: float = 0.7071
    free_certainty: float = 0.7
    obstacle_certainty: float = 0.5
    normalisation: Literal["db", "linear"] = "db"
    arc_weighting: Literal["pressure", "directivity"] = "directivity"
    angle_step_deg: float = 1.0
    max_chord_error_m: float | None = None
    range_sigma_m: float = 0.02
    range_sigma_fraction: float = 0.01
    beyond_echo_certainty: float = 0.25

    def __post_init__(self) -> None:
        for key in ("radius_m", "frequency_hz", "speed_of_sound_m_s", "angle_step_deg"):
            value = getattr(self, key)
            require(math.isfinite(value) and value > 0, key, "a finite number > 0", value)
        for key in ("max_range_m", "reference_range_m", "max_chord_error_m"):
            value = getattr(self, key)
            require(value is None or (math.isfinite(value) and value > 0), key, "null or a number > 0", value)
        for key in ("free_certainty", "obstacle_certainty", "beyond_echo_certainty"):
            value = getattr(self, key)
            require(0.0 <= value <= 1.0, key, "a certainty in [0, 1]", value)
        require(
            math.isfinite(self.reference_range_fraction) and 0.0 < self.reference_range_fraction < 1.0,
            "reference_range_fraction",
            "a fraction in (0, 1)",
            self.reference_range_fraction,
        )
        for key in ("range_sigma_m", "range_sigma_fraction"):
            value = getattr(self, key)
            require(math.isfinite(value) and value >= 0, key, "a finite number >= 0", value)
        require(self.normalisation in {"db", "linear"}, "normalisation", "one of ['db', 'linear']", self.normalisation)
        require(
            self.arc_weighting in {"pressure", "directivity"},
            "arc_weighting",
            "one of ['pressure', 'directivity']",
            self.arc_weighting,
        )
        require(self.angle_step_deg <= 45.0, "angle_step_deg", "<= 45", self.angle_step_deg)
        if self.max_range_m is not None and self.reference_range_m is not None:
            require(
                self.reference_range_m < self.max_range_m, "reference_range_m", "< max_range_m", self.reference_range_m
            )


def directivity_angle_rad(radiator: PistonRadiator, level: ArrayLike) -> NDArray[np.float64]:
    """Inverse of eq. 2 on the main lobe: the angle where ``Gamma(phi) = level``.

    Args:
        radiator: the piston radiator.
        level: directivity levels; values ``>= 1`` give 0, values ``<= 0`` the first null.

    Returns:
        Angles in ``[0, first_null]``, radians, same shape as ``level`` (12.78 deg for
        ``level = 1/sqrt(2)``, R = 1 cm, f = 40 kHz: the half-power point).
    """
    g = np.clip(np.asarray(level, dtype=np.float64), 0.0, 1.0)
    x = np.interp(-g, -_TABLE_GAMMA, _TABLE_X)
    for _ in range(2):  # Newton on f(x) = 2 J1(x)/x - g, f'(x) = -2 J2(x)/x
        safe = np.where(x > 1e-3, x, 1.0)
        f = 2.0 * special.j1(safe) / safe - g
        df = -2.0 * special.jv(2, safe) / safe
        x = np.where(x > 1e-3, np.clip(x - f / df, 0.0, _J11), x)
    ratio = np.clip(x / radiator.ka, 0.0, 1.0)
    return np.asarray(np.minimum(np.arcsin(ratio), _first_null_rad(radiator)), dtype=np.float64)


def _first_null_rad(radiator: PistonRadiator) -> float:
    """:attr:`PistonRadiator.first_null_rad` without recomputing the Bessel zero."""
    return math.asin(_J11 / radiator.ka) if radiator.ka > _J11 else math.pi / 2


_MEMO_SIZE = 64
"""Geometries (and free-polygon templates) an :class:`UltrasonicModel` keeps; the memo starts over when full."""


@dataclass(frozen=True)
class _Geometry:
    """Per-reading quantities of the sound field (levels normalised by ``2 rho0 c v0``)."""

    max_range_m: float
    level_threshold: float
    level_reference: float
    edge_rad: float
    step_rad: float


class UltrasonicModel:
    """Ultrasonic readings to Fences, paper section IV-A (see the module docstring)."""

    name = "ultrasonic"

    def __init__(self, params: UltrasonicParams | None = None) -> None:
        """Build the model.

        Args:
            params: model parameters; ``None`` for the defaults.
        """
        self.params = params or UltrasonicParams()
        p = self.params
        self.radiator = PistonRadiator(
            radius_m=p.radius_m, frequency_hz=p.frequency_hz, speed_of_sound_m_s=p.speed_of_sound_m_s
        )
        self._null_rad = _first_null_rad(self.radiator)
        # memos: a geometry depends on a reading only through its maximum range (a handful per log)
        self._geometries: dict[float, _Geometry] = {}
        self._templates: dict[
            _Geometry, tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int8], NDArray[np.float64]]
        ] = {}

    # -- the sound field --------------------------------------------------------------------

    def axis_level(self, range_m: ArrayLike) -> NDArray[np.float64]:
        """Normalised on-axis level ``|sin(k R^2 / 4 r)|`` (eq. 1), near field held at its peak."""
        r = np.maximum(np.asarray(range_m, dtype=np.float64), self.radiator.near_field_peak_m)
        return np.asarray(self.radiator.on_axis_pressure(r) / self.radiator.amplitude_pa, dtype=np.float64)

    def level(self, range_m: ArrayLike, angle_rad: ArrayLike) -> NDArray[np.float64]:
        """Normalised pressure magnitude of eq. 3 on the main lobe (0 outside it)."""
        phi = np.abs(np.asarray(angle_rad, dtype=np.float64))
        gamma = np.where(phi < self._null_rad, np.abs(self.radiator.directivity(phi)), 0.0)
        return np.asarray(self.axis_level(range_m) * gamma, dtype=np.float64)

    def normalised(self, level: ArrayLike, geometry: _Geometry) -> NDArray[np.float64]:
        """Normalised pressure in ``[0, 1]``: 0 at the threshold, 1 at the reference level."""
        lv = np.asarray(level, dtype=np.float64)
        th, ref = geometry.level_threshold, geometry.level_reference
        if self.params.normalisation == "db":
            with np.errstate(divide="ignore"):
                out = np.log(np.maximum(lv, 1e-300) / th) / math.log(ref / th)
        else:
            out = (lv - th) / (ref - th)
        return np.asarray(np.clip(out, 0.0, 1.0), dtype=np.float64)

    def arc_weight(self, range_m: ArrayLike, angle_rad: ArrayLike, geometry: _Geometry) -> NDArray[np.float64]:
        """Certainty factor in ``[0, 1]`` of an echo arc at ``range_m`` towards ``angle_rad`` (see ``arc_weighting``)."""
        if self.params.arc_weighting == "pressure":
            return self.normalised(self.level(range_m, angle_rad), geometry)
        phi = np.abs(np.asarray(angle_rad, dtype=np.float64))
        gamma = np.where(phi < self._null_rad, self.radiator.directivity(phi), 0.0)
        return np.asarray(self.normalised(self.axis_level(range_m), geometry) * gamma**2, dtype=np.float64)

    def _geometry(self, reading: UltrasonicReading) -> _Geometry:
        """The sound field's geometry at ``reading``'s maximum range, computed once per maximum range."""
        p = self.params
        max_range = p.max_range_m if p.max_range_m is not None else reading.max_range_m
        g = self._geometries.get(max_range)
        if g is None:
            g = self._new_geometry(reading)  # raises for a maximum range it rejects, which is never memoised
            if len(self._geometries) >= _MEMO_SIZE:
                self._geometries.clear()
            self._geometries[max_range] = g
        return g

    def _free_template(
        self, g: _Geometry
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int8], NDArray[np.float64]]:
        """``_free_polygon`` without echo (the same for every such reading of ``g``), read-only, built once per geometry."""
        t = self._templates.get(g)
        if t is None:
            t = self._free_polygon(np.zeros(0), g)
            for a in t:
                a.setflags(write=False)
            if len(self._templates) >= _MEMO_SIZE:
                self._templates.clear()
            self._templates[g] = t
        return t

    def _new_geometry(self, reading: UltrasonicReading) -> _Geometry:
        p = self.params
        where = f"topic {reading.topic!r} message {reading.index}" if reading.topic else f"message {reading.index}"
        max_range = p.max_range_m if p.max_range_m is not None else reading.max_range_m
        ref_range = p.reference_range_m if p.reference_range_m is not None else p.reference_range_fraction * max_range
        ref_range = max(ref_range, self.radiator.near_field_peak_m)
        if max_range <= self.radiator.near_field_peak_m:
            # the threshold is the peak level: the field of view is empty
            return _Geometry(max_range, 1.0, 1.0, 0.0, math.radians(p.angle_step_deg))
        if ref_range >= max_range:
            msg = (
                f"{where}: field 'max_range' ({max_range} m) must be above the reference range "
                f"{ref_range} m of the ultrasonic model (reference_range_m)"
            )
            raise ReadingError(msg)
        threshold = float(self.axis_level(max_range))
        reference = float(self.axis_level(ref_range))
        edge = float(directivity_angle_rad(self.radiator, threshold))
        if p.max_chord_error_m is not None:
            step = 2.0 * math.acos(max(-1.0, 1.0 - p.max_chord_error_m / max_range))
        else:
            step = math.radians(p.angle_step_deg)
        return _Geometry(max_range, threshold, reference, edge, step)

    def boundary_range_m(self, angle_rad: ArrayLike, geometry: _Geometry) -> NDArray[np.float64]:
        """``r_fov(phi)``: range of the field-of-view boundary at ``angle_rad`` (0 outside the FoV)."""
        phi = np.abs(np.asarray(angle_rad, dtype=np.float64))
        gamma = np.where(phi < self._null_rad, np.abs(self.radiator.directivity(phi)), 0.0)
        inside = phi <= geometry.edge_rad * (1.0 + 1e-12)
        safe = np.where(gamma > 0, gamma, 1.0)
        ratio = np.where(inside & (gamma > 0), geometry.level_threshold / safe, 1.0)
        k = self.radiator.wavenumber_rad_m
        r = k * self.radiator.radius_m**2 / (4.0 * np.arcsin(np.clip(ratio, 0.0, 1.0)))
        return np.asarray(np.where(inside, r, 0.0), dtype=np.float64)

    def _cut_angle_rad(self, echoes_m: NDArray[np.float64], geometry: _Geometry) -> NDArray[np.float64]:
        """Half angle of the field of view at each echo range (where ``r_fov(phi) = e``)."""
        return directivity_angle_rad(self.radiator, geometry.level_threshold / self.axis_level(echoes_m))

    # -- Fig. 3 -----------------------------------------------------------------------------

    def field_of_view(self, reading: UltrasonicReading) -> NDArray[np.float64]:
        """Step 1: the field-of-view ring (origin, then the boundary from ``-phi_edge`` to ``+phi_edge``).

        Returns:
            ``(M, 2)`` open ring in the sensor frame, metres; empty when the field of view is.
        """
        g = self._geometry(reading)
        if g.edge_rad <= 0.0:
            return np.zeros((0, 2))
        phi = _linspace_steps(-g.edge_rad, g.edge_rad, g.step_rad, odd=True)
        r = self.boundary_range_m(phi, g)
        ring = np.column_stack([r * np.cos(phi), r * np.sin(phi)])
        return np.concatenate([np.zeros((1, 2)), ring])

    def existence(
        self, reading: UltrasonicReading, points_m: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Step 2: free and obstacle certainty at points of the sensor frame.

        Free: ``free_certainty * n(L(r, phi))`` inside the field of view and before the first
        echo. Obstacle: for each echo ``e`` within the field of view at that range,
        ``obstacle_certainty * w(e, phi) * exp(-(r - e)^2 / (2 sigma(e)^2))`` (maximum over
        the echoes), ``w`` the :meth:`arc_weight`: the arc spread by its range accuracy.

        Args:
            reading: the reading.
            points_m: ``(P, 2)`` points, metres.

        Returns:
            ``(free (P,), obstacle (P,))`` in ``[0, 1]``.
        """
        pts = np.asarray(points_m, dtype=np.float64).reshape(-1, 2)
        g = self._geometry(reading)
        if g.edge_rad <= 0.0:
            return np.zeros(pts.shape[0]), np.zeros(pts.shape[0])
        echoes, _ = self._valid_echoes(reading, g)
        r = np.hypot(pts[:, 0], pts[:, 1])
        phi = np.arctan2(pts[:, 1], pts[:, 0])
        n = self.normalised(self.level(r, phi), g)
        limit = echoes[0] if echoes.size else g.max_range_m
        free = np.where((r <= limit) & (n > 0), self.params.free_certainty * n, 0.0)
        obstacle = np.zeros_like(r)
        if echoes.size:
            half = self._cut_angle_rad(echoes, g)
            sigma = self._sigma(echoes)
            n_e = self.arc_weight(np.broadcast_to(echoes[None, :], (phi.size, echoes.size)), phi[:, None], g)
            sig = np.maximum(sigma[None, :], 1e-9)
            bump = np.exp(-0.5 * ((r[:, None] - echoes[None, :]) / sig) ** 2)
            inside = np.abs(phi)[:, None] <= half[None, :]
            obstacle = np.max(np.where(inside, self.params.obstacle_certainty * n_e * bump, 0.0), axis=1)
        return np.asarray(free, dtype=np.float64), np.asarray(obstacle, dtype=np.float64)

    def convert(self, reading: UltrasonicReading, *, source: str) -> Fences:
        """Fig. 3 for one ultrasonic reading: free polygon + one arc per echo (sensor frame)."""
        return self.convert_counted(reading, source=source).fences

    def convert_counted(self, reading: UltrasonicReading, *, source: str) -> Conversion:
        """Like :meth:`convert`, with counters ``echoes``, ``echoes_beyond_max_range``, ``echoes_not_positive``."""
        g = self._geometry(reading)
        echoes, counts = self._valid_echoes(reading, g)
        if g.edge_rad <= 0.0:
            counts["empty_field_of_view"] = 1
            empty = Fences.empty(
                stamp_ns=reading.stamp_ns, frame_id=reading.frame_id, source=source, viewpoint=(0.0, 0.0, 0.0)
            )
            return Conversion(empty, counts)
        free_xy, free_sigma, free_label, free_ex = self._free_polygon(echoes, g)
        arc_xy, arc_offsets, arc_sigma, arc_ex = self._arcs(echoes, g)
        n_arcs = echoes.size
        by_xy, by_sigma, by_label, by_ex = self._beyond_polygon(echoes, g)
        n_by = 1 if by_xy.shape[0] else 0
        n = 1 + n_arcs + n_by
        fences = Fences(
            coords=np.concatenate([free_xy, arc_xy, by_xy]),
            offsets=np.concatenate(
                [[0], free_xy.shape[0] + arc_offsets, [free_xy.shape[0] + arc_xy.shape[0] + by_xy.shape[0]][:n_by]]
            ),
            sigma_m=np.concatenate([free_sigma, arc_sigma, by_sigma]),
            existence=np.concatenate([free_ex, arc_ex, by_ex]),
            label=np.concatenate([free_label, np.full(arc_xy.shape[0], Label.OBSTACLE, dtype=np.int8), by_label]),
            kind=np.array(
                [ContourKind.POLYGON] + [ContourKind.POLYLINE] * n_arcs + [ContourKind.POLYGON] * n_by, dtype=np.int8
            ),
            contour_class=np.array(
                [ContourClass.FREE_SPACE] + [ContourClass.OBSTACLE] * n_arcs + [ContourClass.FREE_SPACE] * n_by,
                dtype=np.int8,
            ),
            contour_id=np.arange(n, dtype=np.int64),
            parent_id=np.full(n, NO_PARENT, dtype=np.int64),
            stamp_ns=reading.stamp_ns,
            frame_id=reading.frame_id,
            source=source,
            viewpoint=(0.0, 0.0, 0.0),
        )
        return Conversion(fences, counts)

    def convert_many(self, readings: Sequence[UltrasonicReading], *, source: str | Sequence[str]) -> list[Conversion]:
        """:meth:`convert_counted` of every reading, the acoustics vectorised over all of them.

        Same sets and counters as one reading at a time (:mod:`fencesctl.sensors.ultrasonic_batch`);
        ``source`` is one name, or one per reading (sensors that share this model's parameters).
        """
        from fencesctl.sensors.ultrasonic_batch import convert_readings

        return convert_readings(self, readings, source=source)

    # -- pieces -----------------------------------------------------------------------------

    def _sigma(self, range_m: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.asarray(self.params.range_sigma_m + self.params.range_sigma_fraction * range_m, dtype=np.float64)

    def _valid_echoes(self, reading: UltrasonicReading, g: _Geometry) -> tuple[NDArray[np.float64], dict[str, int]]:
        e = reading.echoes_m
        beyond = e >= g.max_range_m
        not_positive = e <= 0.0
        keep = ~beyond & ~not_positive
        counts = {
            "echoes": int(np.count_nonzero(keep)),
            "echoes_beyond_max_range": int(np.count_nonzero(beyond)),
            "echoes_not_positive": int(np.count_nonzero(not_positive)),
        }
        return np.asarray(e[keep], dtype=np.float64), counts

    def _free_polygon(
        self, echoes: NDArray[np.float64], g: _Geometry
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int8], NDArray[np.float64]]:
        """Origin + FoV boundary cut at the first echo: coords, sigma, label, existence."""
        if echoes.size:
            e1 = float(echoes[0])
            cut = float(self._cut_angle_rad(echoes[:1], g)[0])
            # the boundary beyond the cut (cut excluded); none if the echo is inside the near field
            side = _linspace_steps(cut, g.edge_rad, g.step_rad)[1:] if cut < g.edge_rad else np.zeros(0)
            arc = _linspace_steps(-cut, cut, g.step_rad, odd=True)
            phi = np.concatenate([-side[::-1], arc, side])
            on_arc = np.concatenate([np.zeros(side.size, bool), np.ones(arc.size, bool), np.zeros(side.size, bool)])
            r = np.where(on_arc, e1, self.boundary_range_m(phi, g))
        else:
            phi = _linspace_steps(-g.edge_rad, g.edge_rad, g.step_rad, odd=True)
            on_arc = np.zeros(phi.size, dtype=bool)
            r = self.boundary_range_m(phi, g)
        xy = np.concatenate([np.zeros((1, 2)), np.column_stack([r * np.cos(phi), r * np.sin(phi)])])
        sigma = np.concatenate([[0.0], np.where(on_arc, self._sigma(r), 0.0)])
        label = np.concatenate([[Label.FIELD_OF_VIEW], np.where(on_arc, Label.OBSTACLE, Label.FIELD_OF_VIEW)])
        # vertices on the FoV boundary sit at the threshold by definition (certainty 0)
        n = np.where(on_arc, self.normalised(self.level(r, phi), g), 0.0)
        existence = np.concatenate([[self.params.free_certainty], self.params.free_certainty * n])
        return xy, sigma, label.astype(np.int8), existence

    def _arcs(
        self, echoes: NDArray[np.float64], g: _Geometry
    ) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
        """One arc per echo across the FoV at its range: coords, offsets (E+1,), sigma, existence."""
        if echoes.size == 0:
            return np.zeros((0, 2)), np.zeros(1, dtype=np.int64), np.zeros(0), np.zeros(0)
        half = self._cut_angle_rad(echoes, g)
        counts = np.maximum(2, np.ceil(2.0 * half / g.step_rad - 1e-9).astype(np.int64) + 1)
        counts += 1 - counts % 2  # odd: the axis is a vertex
        offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        which = np.repeat(np.arange(echoes.size), counts)
        t = (np.arange(offsets[-1]) - offsets[:-1][which]) / (counts[which] - 1)
        phi = -half[which] + 2.0 * half[which] * t
        r = echoes[which]
        xy = np.column_stack([r * np.cos(phi), r * np.sin(phi)])
        existence = self.params.obstacle_certainty * self.arc_weight(r, phi, g)
        return xy, offsets, self._sigma(r), existence

    def _beyond_polygon(
        self, echoes: NDArray[np.float64], g: _Geometry
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int8], NDArray[np.float64]]:
        """Free space of low existence up to the last echo (module doc): coords, sigma, label, existence.

        The free polygon of :meth:`_free_polygon` cut at the last echo instead of the first,
        its existence times ``beyond_echo_certainty``. Empty without a second echo or with
        ``beyond_echo_certainty`` 0.
        """
        f = self.params.beyond_echo_certainty
        if echoes.size < 2 or f <= 0.0 or not echoes[-1] > echoes[0]:
            return np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=np.int8), np.zeros(0)
        xy, sigma, label, existence = self._free_polygon(echoes[-1:], g)
        return xy, sigma, label, f * existence


def _linspace_steps(start: float, stop: float, step: float, *, odd: bool = False) -> NDArray[np.float64]:
    """``start..stop`` inclusive in equal steps of at most ``step`` (at least the two ends).

    ``odd`` makes the count odd, so that a range symmetric about the axis samples the axis.
    """
    count = max(2, math.ceil(abs(stop - start) / step - 1e-9) + 1)
    if odd and count % 2 == 0:
        count += 1
    return np.linspace(start, stop, count)


def _factory(params: UltrasonicParams) -> UltrasonicModel:
    return UltrasonicModel(params)


register_model("ultrasonic", _factory, UltrasonicParams)
