"""Parameters of the functions on Fences (parking-space finder, driving corridor).

Frozen dataclasses validated at construction; every default is documented here and is what
``fencesctl functions ... --help`` prints. Lengths are metres, angles radians unless the
field name says ``_deg``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

from fencesctl.core.errors import PipelineConfigError


class SpaceKind(StrEnum):
    """Kind of parking space: along the driving direction (parallel) or across it."""

    PARALLEL = "parallel"
    PERPENDICULAR = "perpendicular"


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0):
        msg = f"{name}: expected a number > 0, got {value!r}"
        raise PipelineConfigError(msg)


def _non_negative(name: str, value: float) -> None:
    if not (math.isfinite(value) and value >= 0):
        msg = f"{name}: expected a number >= 0, got {value!r}"
        raise PipelineConfigError(msg)


@dataclass(frozen=True)
class SpaceSize:
    """Minimum size of one kind of space.

    Args:
        along_m: extent along the road (the driving direction), metres.
        depth_m: extent across the road, from the lane towards the kerb, metres.
    """

    along_m: float
    depth_m: float

    def __post_init__(self) -> None:
        _positive("along_m", self.along_m)
        _positive("depth_m", self.depth_m)


DEFAULT_SIZES = {
    SpaceKind.PARALLEL: SpaceSize(along_m=5.5, depth_m=2.2),
    SpaceKind.PERPENDICULAR: SpaceSize(along_m=2.5, depth_m=5.0),
}
"""Parallel 5.5 m x 2.2 m, perpendicular 2.5 m wide x 5.0 m deep (issue #15)."""


@dataclass(frozen=True)
class VehicleParams:
    """The vehicle the functions plan for.

    Args:
        width_m: vehicle width, metres; free space narrower than this does not connect a
            space to the path, and the corridor reports where it narrows below it.
    """

    width_m: float = 1.9

    def __post_init__(self) -> None:
        _positive("vehicle.width_m", self.width_m)


@dataclass(frozen=True)
class ParkingParams:
    """Parameters of :func:`~fencesctl.functions.parking.find_parking_spaces`.

    Args:
        kinds: kinds of space to look for.
        sizes: minimum size per kind (defaults :data:`DEFAULT_SIZES`).
        vehicle: the vehicle (its width decides reachability).
        min_existence: every point of a space must lie in free space whose existential
            certainty is at least this (default 0.3).
        sigma_factor: obstacles are grown by ``sigma_factor * sigma_m`` plus ``clearance_m``
            before a space may touch them (default 1 sigma + 0.1 m).
        clearance_m: see ``sigma_factor``.
        lateral_step_m: size of the cells of the search (0.1 m): the free reach outwards from
            the lane is measured at stations this far apart along the path, in cells this
            wide; the exact refinement then grows each end and the far side in half steps.
        min_lateral_m: nearest offset of a space's near side from the path, beyond the
            vehicle's half width (0.2 m): a space on the driven lane is no space.
        max_lateral_m: farthest offset of a space's near side from the path (6 m).
        lookahead_m: the search strip goes on this far beyond both ends of the trajectory,
            straight along the end headings (8 m): a gap ahead of the vehicle that a forward
            sensor already saw whole is found before the vehicle passes it.
        max_curvature_per_m: spaces are sought only beside stretches of the path that bend
            less than this (0.05 rad/m, radius 20 m): nobody parks beside a tight turn, and
            there the side strips of the stations fan out and are not rectangles.
        align_max_deg: a space is turned onto the obstacle boundary beyond its far side if that
            boundary is within this angle of the driving direction (20 deg, modulo 90 deg),
            else it follows the path.
        bound_probe_m: a side counts as bounded by what lies within this distance beyond it (0.3 m).
        obstacle_reach_m: a side also counts as bounded by an obstacle when an obstacle
            polyline lies within this distance straight beyond it (1.0 m): fused free space
            stops short of a car's end by the obstacle's uncertain band (about 0.8 m on the
            simulated parking scene), so the car that delimits a gap lies beyond the free edge.
        obstacle_sides: how many of a space's three outer sides (far, front, back) must be
            bounded by an obstacle (2); none may be open. A gap is delimited by objects: two
            cars (whatever bounds the far side), or the kerb or wall behind it and one car (the
            other end at the field of view: its length is then what was seen, which is free
            all the same). With 2, free ground beside the last car of a row with nothing seen
            behind it, a stretch of kerb between two ends the sensors did not see, and the lane
            beside parked cars are no gaps; 3 asks for the far side and both ends.
        max_protrusion_m: how far a space's near (aisle) side may lie beyond the aisle-side
            boundary of the obstacles that bound its ends (0.3 m); a space farther out is not
            "shaped like a parking lot" in its row and is dropped: a parking lot is the slot
            between its neighbours, in line with them, and a car parked in a space that sticks
            out of the row blocks the aisle. 0.3 m is the room a 2.2 m deep parallel space
            leaves beside the vehicle the functions plan for (``vehicle.width_m``, 1.9 m): that
            vehicle, parked against the far side of a space within the tolerance, stands in
            line with its neighbours. The
            neighbours' boundary is the obstacle sample nearest to the lane just beyond either
            end (up to ``obstacle_reach_m`` + 1 m along the row, 0.3 m or more shallower than
            the far side); an end with no obstacle there (the field of view) gives no line, and
            the clearance kept from a kerb or wall the far side is pressed against is not
            counted (such a space is as deep as the row allows).
        nms_iou: spaces of one kind overlapping a larger one by more than this IoU are merged (0.2).
    """

    kinds: tuple[SpaceKind, ...] = (SpaceKind.PARALLEL, SpaceKind.PERPENDICULAR)
    sizes: dict[SpaceKind, SpaceSize] = field(default_factory=lambda: dict(DEFAULT_SIZES))
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    min_existence: float = 0.3
    sigma_factor: float = 1.0
    clearance_m: float = 0.1
    lateral_step_m: float = 0.1
    min_lateral_m: float = 0.2
    max_lateral_m: float = 6.0
    lookahead_m: float = 8.0
    max_curvature_per_m: float = 0.05
    align_max_deg: float = 20.0
    bound_probe_m: float = 0.3
    obstacle_reach_m: float = 1.0
    obstacle_sides: int = 2
    max_protrusion_m: float = 0.3
    nms_iou: float = 0.2

    def __post_init__(self) -> None:
        if not self.kinds:
            msg = "kinds: at least one kind of space is needed"
            raise PipelineConfigError(msg)
        for kind in self.kinds:
            if kind not in self.sizes:
                msg = f"sizes: no size for kind {kind.value!r}"
                raise PipelineConfigError(msg)
        if not (0.0 <= self.min_existence <= 1.0):
            msg = f"min_existence: expected a number in [0, 1], got {self.min_existence!r}"
            raise PipelineConfigError(msg)
        for name in ("lateral_step_m", "max_lateral_m", "bound_probe_m", "max_curvature_per_m"):
            _positive(name, getattr(self, name))
        for name in (
            "sigma_factor",
            "clearance_m",
            "min_lateral_m",
            "align_max_deg",
            "lookahead_m",
            "obstacle_reach_m",
            "max_protrusion_m",
        ):
            _non_negative(name, getattr(self, name))
        if self.obstacle_sides not in (0, 1, 2, 3):
            msg = f"obstacle_sides: expected 0, 1, 2 or 3, got {self.obstacle_sides!r}"
            raise PipelineConfigError(msg)
        if not (0.0 < self.nms_iou < 1.0):
            msg = f"nms_iou: expected a number in (0, 1), got {self.nms_iou!r}"
            raise PipelineConfigError(msg)


@dataclass(frozen=True)
class CorridorParams:
    """Parameters of :func:`~fencesctl.functions.corridor.driving_corridor`.

    Args:
        vehicle: the vehicle (the corridor reports where it is narrower than its width).
        station_step_m: spacing of the stations along the path (1 m: the per-metre table).
        max_lateral_m: how far to each side a boundary is looked for (15 m); beyond it the
            side is open.
        sigma_factor: the usable width keeps ``sigma_factor * sigma_m`` off each obstacle (1).
        obstacle_reach_m: an obstacle polyline at most this far beyond where free space ends
            bounds the corridor there (1.5 m): the band between the last free cell and an
            obstacle is the obstacle's uncertain edge, which fusion leaves neither free nor
            occupied (an ultrasonic echo's arc spreads its evidence along it). Farther, the
            free space ends at the field of view.
    """

    vehicle: VehicleParams = field(default_factory=VehicleParams)
    station_step_m: float = 1.0
    max_lateral_m: float = 15.0
    sigma_factor: float = 1.0
    obstacle_reach_m: float = 1.5

    def __post_init__(self) -> None:
        for name in ("station_step_m", "max_lateral_m"):
            _positive(name, getattr(self, name))
        for name in ("sigma_factor", "obstacle_reach_m"):
            _non_negative(name, getattr(self, name))
