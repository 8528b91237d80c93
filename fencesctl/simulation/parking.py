"""Parking rows of a scene and the free gaps in them (ground truth for the parking-space finder).

A :class:`ParkingRow` is a strip along a *back line* (a kerb face or a wall face) from
``start`` to ``end``, reaching ``depth_m`` towards the aisle, which lies on the *left* of the
direction ``start -> end``. :func:`row_gaps` projects every non-low object that overlaps the
strip onto the row's axis; the stretches that no projection covers, at least
``min_gap_m`` long, are the gaps (see :class:`fencesctl.core.truth.ParkingGaps`). Low objects
(a wheel stop in a bay, the kerb along the back line) never split a gap.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import shapely

from fencesctl.core.errors import FencesValidationError
from fencesctl.core.transforms import SE2
from fencesctl.core.truth import ParkingGaps, ParkingKind
from fencesctl.simulation.world import World


@dataclass(frozen=True)
class ParkingRow:
    """One row of parking places along a back line (map or odom frame).

    Args:
        name: row name (gaps are ``<name>_gap_<i>``).
        kind: parallel (kerb-side) or perpendicular (bays).
        start: first point of the back line, metres.
        end: last point of the back line, metres; the aisle is on the left of ``start -> end``.
        depth_m: distance from the back line to the aisle line (the aisle-side edge of the
            parked cars), metres.
        back_object: name of the kerb or wall along the back line (``""``: none).
        min_gap_m: shortest stretch reported as a gap, metres (the spaces between two parked
            cars' bumpers or flanks are shorter and are not gaps).
    """

    name: str
    kind: ParkingKind
    start: tuple[float, float]
    end: tuple[float, float]
    depth_m: float
    back_object: str = ""
    min_gap_m: float = 2.0

    def __post_init__(self) -> None:
        if math.dist(self.start, self.end) <= 0 or not self.depth_m > 0 or self.min_gap_m < 0:
            msg = f"parking row {self.name!r}: needs start != end, depth_m > 0 and min_gap_m >= 0"
            raise FencesValidationError(msg)

    @property
    def yaw_rad(self) -> float:
        """Direction of the row, radians."""
        return math.atan2(self.end[1] - self.start[1], self.end[0] - self.start[0])

    @property
    def length_m(self) -> float:
        """Length of the back line, metres."""
        return math.dist(self.start, self.end)

    def frame(self) -> SE2:
        """``frame_from_row``: row coordinates (u along the row from ``start``, v towards the aisle)."""
        return SE2(self.start[0], self.start[1], self.yaw_rad)

    def transformed(self, target_from_frame: SE2) -> ParkingRow:
        """The same row with its back line mapped by ``target_from_frame``."""
        a, b = target_from_frame.apply(np.array([self.start, self.end]))
        return ParkingRow(
            self.name,
            self.kind,
            (float(a[0]), float(a[1])),
            (float(b[0]), float(b[1])),
            self.depth_m,
            self.back_object,
            self.min_gap_m,
        )


def row_gaps(row: ParkingRow, world: World) -> ParkingGaps:
    """The free gaps of ``row`` among the objects of ``world`` (same frame).

    Returns:
        The gaps in order along the row, ``observed_fraction`` not computed (NaN).
    """
    frame = row.frame()
    strip = shapely.transform(shapely.box(0.0, 0.0, row.length_m, row.depth_m), frame.apply)
    row_from_frame = frame.inverse()
    spans: list[tuple[float, float, str]] = []
    for obj in world.objects:
        if obj.low or not obj.polygon.intersects(strip):
            continue
        inside = obj.polygon.intersection(strip)
        if inside.area <= 1e-9:  # touching the strip's edge
            continue
        u = row_from_frame.apply(np.asarray(shapely.get_coordinates(inside)))[:, 0]
        spans.append((float(u.min()), float(u.max()), obj.name))
    spans.sort()
    # sweep: free stretches between the running end of the covered spans and the next span
    free: list[tuple[float, float, str, str]] = []
    reach, left_name = 0.0, ""
    for u0, u1, name in spans:
        if u0 > reach:
            free.append((reach, u0, left_name, name))
        if u1 > reach:
            reach, left_name = u1, name
    if reach < row.length_m:
        free.append((reach, row.length_m, left_name, ""))
    free = [f for f in free if f[1] - f[0] >= row.min_gap_m]
    u_mid = np.array([0.5 * (f[0] + f[1]) for f in free])
    centres = frame.apply(np.column_stack([u_mid, np.full(u_mid.size, 0.5 * row.depth_m)])) if free else None
    n = len(free)
    return ParkingGaps(
        names=tuple(f"{row.name}_gap_{i}" for i in range(n)),
        kinds=(row.kind,) * n,
        centre_x_m=centres[:, 0] if centres is not None else np.zeros(0),
        centre_y_m=centres[:, 1] if centres is not None else np.zeros(0),
        yaw_rad=np.full(n, row.yaw_rad),
        length_m=np.array([f[1] - f[0] for f in free]),
        depth_m=np.full(n, row.depth_m),
        start_object=tuple(f[2] for f in free),
        end_object=tuple(f[3] for f in free),
        back_object=(row.back_object,) * n,
    )


def parking_gaps(rows: tuple[ParkingRow, ...], world: World) -> ParkingGaps:
    """The gaps of every row, concatenated in row order."""
    parts = [row_gaps(r, world) for r in rows]
    return ParkingGaps(
        names=tuple(n for p in parts for n in p.names),
        kinds=tuple(k for p in parts for k in p.kinds),
        centre_x_m=np.concatenate([p.centre_x_m for p in parts]) if parts else np.zeros(0),
        centre_y_m=np.concatenate([p.centre_y_m for p in parts]) if parts else np.zeros(0),
        yaw_rad=np.concatenate([p.yaw_rad for p in parts]) if parts else np.zeros(0),
        length_m=np.concatenate([p.length_m for p in parts]) if parts else np.zeros(0),
        depth_m=np.concatenate([p.depth_m for p in parts]) if parts else np.zeros(0),
        start_object=tuple(n for p in parts for n in p.start_object),
        end_object=tuple(n for p in parts for n in p.end_object),
        back_object=tuple(n for p in parts for n in p.back_object),
    )


def with_observed_fraction(gaps: ParkingGaps, observable: object) -> ParkingGaps:
    """``gaps`` with ``observed_fraction`` = area share of each gap inside ``observable`` (shapely)."""
    if not len(gaps):
        return gaps
    boxes = shapely.polygons(gaps.corners_m())
    seen = np.asarray(shapely.area(shapely.intersection(boxes, observable)), dtype=np.float64)
    return dataclasses.replace(gaps, observed_fraction=np.clip(seen / (gaps.length_m * gaps.depth_m), 0.0, 1.0))
