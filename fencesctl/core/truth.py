"""Ground-truth world geometry, as written by ``fencesctl simulate`` and read by the metrics.

Polygons are stored as rings in the ragged layout of :class:`~fencesctl.core.fences.Fences`:
``coords (N, 2)``, ``offsets (R + 1,)``, and per ring the index of the polygon it belongs to
and whether it is a hole. Rings are open (the first vertex is not repeated).

Besides the obstacles and the observable region, the truth names what the functions on Fences
(parking-space finder, driving corridor) should find: the free parking gaps of the scene
(:class:`ParkingGaps`) and the drivable corridor along the driven path (:class:`Corridor`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fencesctl.core.errors import FencesValidationError


@dataclass(frozen=True, eq=False)
class PolygonSet:
    """Polygons with holes, column-wise.

    Args:
        coords: ``(N, 2)`` ring vertices, metres.
        offsets: ``(R + 1,)`` ring start indices.
        ring_polygon: ``(R,)`` polygon index (0..P-1) of each ring; outer ring first.
        ring_is_hole: ``(R,)`` whether the ring is a hole of its polygon.
        names: ``(P,)`` a name or material per polygon (e.g. ``car``, ``wall``, ``dark_car``).
    """

    coords: NDArray[np.float64]
    offsets: NDArray[np.int64]
    ring_polygon: NDArray[np.int64]
    ring_is_hole: NDArray[np.bool_]
    names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        put = object.__setattr__
        put(self, "coords", np.asarray(self.coords, dtype=np.float64).reshape(-1, 2))
        put(self, "offsets", np.asarray(self.offsets, dtype=np.int64).reshape(-1))
        put(self, "ring_polygon", np.asarray(self.ring_polygon, dtype=np.int64).reshape(-1))
        put(self, "ring_is_hole", np.asarray(self.ring_is_hole, dtype=bool).reshape(-1))
        put(self, "names", tuple(self.names))
        r = self.offsets.size - 1
        if (
            r < 0
            or self.offsets[0] != 0
            or self.offsets[-1] != self.coords.shape[0]
            or np.any(np.diff(self.offsets) < 3)
        ):
            msg = "PolygonSet: offsets must run from 0 to the vertex count with >= 3 vertices per ring"
            raise FencesValidationError(msg)
        if self.ring_polygon.size != r or self.ring_is_hole.size != r:
            msg = f"PolygonSet: {r} rings but {self.ring_polygon.size} ring_polygon / {self.ring_is_hole.size} ring_is_hole values"
            raise FencesValidationError(msg)
        if not np.all(np.isfinite(self.coords)):
            msg = "PolygonSet: coordinates must be finite"
            raise FencesValidationError(msg)
        n_polygons = int(self.ring_polygon.max()) + 1 if r else 0
        if self.names and len(self.names) != n_polygons:
            msg = f"PolygonSet: {len(self.names)} names for {n_polygons} polygons"
            raise FencesValidationError(msg)

    @property
    def n_polygons(self) -> int:
        """Number of polygons P."""
        return int(self.ring_polygon.max()) + 1 if self.ring_polygon.size else 0

    @classmethod
    def from_rings(cls, polygons: Sequence[Sequence[ArrayLike]], names: Sequence[str] | None = None) -> PolygonSet:
        """Build from ``[[outer, hole, ...], ...]`` lists of ``(n, 2)`` rings."""
        rings: list[NDArray[np.float64]] = []
        ring_polygon: list[int] = []
        ring_is_hole: list[bool] = []
        for p, polygon in enumerate(polygons):
            for i, ring in enumerate(polygon):
                rings.append(np.asarray(ring, dtype=np.float64).reshape(-1, 2))
                ring_polygon.append(p)
                ring_is_hole.append(i > 0)
        counts = [len(r) for r in rings]
        return cls(
            coords=np.concatenate(rings) if rings else np.zeros((0, 2)),
            offsets=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
            ring_polygon=np.array(ring_polygon, dtype=np.int64),
            ring_is_hole=np.array(ring_is_hole, dtype=bool),
            names=tuple(names or ()),
        )


class ParkingKind(StrEnum):
    """How cars stand in a row: parallel to the aisle (kerb-side) or perpendicular to it (bays)."""

    PARALLEL = "parallel"
    PERPENDICULAR = "perpendicular"


def _floats(value: ArrayLike, n: int, name: str, owner: str) -> NDArray[np.float64]:
    a = np.asarray(value, dtype=np.float64).reshape(-1)
    if a.size != n:
        msg = f"{owner}: {name} has {a.size} values, expected {n}"
        raise FencesValidationError(msg)
    return a


@dataclass(frozen=True, eq=False)
class ParkingGaps:
    """The free rectangles of the parking rows of a scene, column-wise (G gaps).

    A parking row is a strip between its *back line* (a kerb face or a wall face) and its
    *aisle line* (the aisle-side edge of the parked cars: their flanks for a parallel row, their
    bumpers for a perpendicular one). A gap is a stretch of that strip that no (non-low) object
    covers, cut where the neighbouring objects' footprints begin: bumper to bumper in a parallel
    row, flank to flank in a perpendicular one. Low objects inside a gap (a wheel stop) do not
    split it. Each gap is the rectangle in its own frame: origin at the centre, ``x`` along the
    row (``yaw_rad``), ``+y`` towards the aisle (the side a car enters from).

    Args:
        names: ``(G,)`` unique names (``<row>_gap_<i>``).
        kinds: ``(G,)`` parallel or perpendicular.
        centre_x_m: ``(G,)`` centre x, metres, in the truth's frame.
        centre_y_m: ``(G,)`` centre y, metres.
        yaw_rad: ``(G,)`` direction of the row (the gap's x axis), radians.
        length_m: ``(G,)`` extent along the row, metres (parallel: the bumper-to-bumper length).
        depth_m: ``(G,)`` extent from the back line to the aisle line, metres.
        start_object: ``(G,)`` name of the object bounding the gap at its ``-x`` end (``""``: the
            row ends there, e.g. at the end of the kerb).
        end_object: ``(G,)`` name of the object bounding the gap at its ``+x`` end (``""``: row end).
        back_object: ``(G,)`` name of the kerb or wall along the back line (``""``: none).
        observed_fraction: ``(G,)`` share of the gap's area inside the observable region of
            the drive (NaN: not computed). A gap the sensors never saw cannot be found.
    """

    names: tuple[str, ...] = ()
    kinds: tuple[ParkingKind, ...] = ()
    centre_x_m: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    centre_y_m: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    yaw_rad: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    length_m: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    depth_m: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    start_object: tuple[str, ...] = ()
    end_object: tuple[str, ...] = ()
    back_object: tuple[str, ...] = ()
    observed_fraction: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        put = object.__setattr__
        n = len(self.names)
        put(self, "names", tuple(str(v) for v in self.names))
        try:
            put(self, "kinds", tuple(ParkingKind(v) for v in self.kinds))
        except ValueError as err:
            msg = f"ParkingGaps: kind must be one of {[k.value for k in ParkingKind]}: {err}"
            raise FencesValidationError(msg) from None
        for name in ("centre_x_m", "centre_y_m", "yaw_rad", "length_m", "depth_m"):
            put(self, name, _floats(getattr(self, name), n, name, "ParkingGaps"))
        fraction = self.observed_fraction if np.size(self.observed_fraction) else np.full(n, np.nan)
        put(self, "observed_fraction", _floats(fraction, n, "observed_fraction", "ParkingGaps"))
        for name in ("kinds", "start_object", "end_object", "back_object"):
            values = tuple(getattr(self, name))
            if name != "kinds" and not values:
                values = ("",) * n
            put(self, name, values)
            if len(values) != n:
                msg = f"ParkingGaps: {name} has {len(values)} values, expected {n}"
                raise FencesValidationError(msg)
        if len(set(self.names)) != n:
            msg = f"ParkingGaps: names must be unique, got {list(self.names)}"
            raise FencesValidationError(msg)
        coords = (self.centre_x_m, self.centre_y_m, self.yaw_rad, self.length_m, self.depth_m)
        if not all(np.all(np.isfinite(a)) for a in coords) or np.any(self.length_m <= 0) or np.any(self.depth_m <= 0):
            msg = "ParkingGaps: centres and yaws must be finite, lengths and depths > 0"
            raise FencesValidationError(msg)

    def __len__(self) -> int:
        """Number of gaps G."""
        return len(self.names)

    def corners_m(self) -> NDArray[np.float64]:
        """``(G, 4, 2)`` corners, counter-clockwise: back-start, back-end, aisle-end, aisle-start."""
        c, s = np.cos(self.yaw_rad), np.sin(self.yaw_rad)
        u = np.array([-0.5, 0.5, 0.5, -0.5])[None, :] * self.length_m[:, None]
        v = np.array([-0.5, -0.5, 0.5, 0.5])[None, :] * self.depth_m[:, None]
        x = self.centre_x_m[:, None] + c[:, None] * u - s[:, None] * v
        y = self.centre_y_m[:, None] + s[:, None] * u + c[:, None] * v
        return np.stack([x, y], axis=-1)

    def select(self, keep: ArrayLike) -> ParkingGaps:
        """The gaps where the boolean mask ``keep`` is True."""
        k = np.asarray(keep, dtype=bool).reshape(-1)
        idx = np.flatnonzero(k)

        def pick(values: tuple[str, ...]) -> tuple[str, ...]:
            return tuple(values[i] for i in idx)

        return ParkingGaps(
            names=pick(self.names),
            kinds=tuple(self.kinds[i] for i in idx),
            centre_x_m=self.centre_x_m[k],
            centre_y_m=self.centre_y_m[k],
            yaw_rad=self.yaw_rad[k],
            length_m=self.length_m[k],
            depth_m=self.depth_m[k],
            start_object=pick(self.start_object),
            end_object=pick(self.end_object),
            back_object=pick(self.back_object),
            observed_fraction=self.observed_fraction[k],
        )


@dataclass(frozen=True, eq=False)
class Corridor:
    """The drivable corridor along the true driven path, sampled by arc length (M samples).

    At each sample of the path, ``left_m`` / ``right_m`` are the distances along the left /
    right normal of the heading (REP-103: left = +y of base_link) to the first obstacle surface
    (any object, low ones included: a kerb bounds the corridor), NaN where nothing lies within
    ``max_m``. The left and right boundary polylines are :meth:`left_points` /
    :meth:`right_points`; their distance apart is the true corridor width at that sample.

    Args:
        s_m: ``(M,)`` arc length along the path from its start, metres (one lap at most).
        x_m: ``(M,)`` path point x (base_link), metres, in the truth's frame.
        y_m: ``(M,)`` path point y, metres.
        yaw_rad: ``(M,)`` heading, radians.
        left_m: ``(M,)`` distance to the first obstacle on the left, metres (NaN: none).
        right_m: ``(M,)`` distance to the first obstacle on the right, metres (NaN: none).
        max_m: the search distance of each side, metres.
    """

    s_m: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    x_m: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    y_m: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    yaw_rad: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    left_m: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    right_m: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    max_m: float = 0.0

    def __post_init__(self) -> None:
        put = object.__setattr__
        n = np.asarray(self.s_m).size
        for name in ("s_m", "x_m", "y_m", "yaw_rad", "left_m", "right_m"):
            put(self, name, _floats(getattr(self, name), n, name, "Corridor"))
        if not all(np.all(np.isfinite(getattr(self, k))) for k in ("s_m", "x_m", "y_m", "yaw_rad")):
            msg = "Corridor: path samples must be finite"
            raise FencesValidationError(msg)
        for side in (self.left_m, self.right_m):
            ok = np.isnan(side) | (side >= 0)
            if not np.all(ok):
                msg = "Corridor: side distances must be >= 0 or NaN"
                raise FencesValidationError(msg)

    def __len__(self) -> int:
        """Number of samples M."""
        return int(self.s_m.size)

    def _side(self, distance_m: NDArray[np.float64], sign: float) -> NDArray[np.float64]:
        nx, ny = -np.sin(self.yaw_rad) * sign, np.cos(self.yaw_rad) * sign
        return np.column_stack([self.x_m + distance_m * nx, self.y_m + distance_m * ny])

    def left_points(self) -> NDArray[np.float64]:
        """``(M, 2)`` the left boundary, metres (NaN rows where there is none)."""
        return self._side(self.left_m, 1.0)

    def right_points(self) -> NDArray[np.float64]:
        """``(M, 2)`` the right boundary, metres (NaN rows where there is none)."""
        return self._side(self.right_m, -1.0)

    def width_m(self) -> NDArray[np.float64]:
        """``(M,)`` corridor width, ``left_m + right_m`` (NaN where a side is open)."""
        return np.asarray(self.left_m + self.right_m, dtype=np.float64)


@dataclass(frozen=True, eq=False)
class GroundTruth:
    """What a simulated world really is, in ``frame_id`` (the log's fixed frame).

    Args:
        frame_id: frame of all coordinates (the fixed frame, e.g. ``odom``/``map``).
        obstacles: every solid object as a polygon (cars, walls, posts, kerbs, pillars).
        observable: the region the sensors could really observe over the whole log (union of
            the exact, noise-free fields of view, cut at the first true surface), polygons with holes.
        world: scenario name.
        stamp_ns: time the truth refers to.
        extra: free-form key/value pairs (seed, simulator parameters).
        materials: ``(P,)`` per obstacle polygon: ``car``, ``dark_car``, ``wall``, ``kerb``, ...
            (empty: unknown).
        lidar_returns: ``(P,)`` per obstacle polygon: whether the LiDAR gets a return from it
            (False: a dark object). Empty: unknown (taken as True).
        low: ``(P,)`` per obstacle polygon: whether it lies below the LiDAR plane (a kerb, a
            wheel stop; only ultrasound sees it). Empty: unknown (taken as False).
        observable_low: the region in which *low* objects could be observed: the part of the
            observable region covered by sensors that see low objects (the ultrasonic lobes;
            the LiDAR plane passes over them). ``None``: not given (older logs), low objects
            then count as observed wherever ``observable`` reaches them.
        parking_gaps: the free parking gaps of the scene (empty where the scene has none).
        corridor: the drivable corridor along the driven path (empty: not computed).
    """

    frame_id: str
    obstacles: PolygonSet
    observable: PolygonSet
    world: str = ""
    stamp_ns: int = 0
    extra: dict[str, str] = field(default_factory=dict)
    materials: tuple[str, ...] = ()
    lidar_returns: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    low: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    observable_low: PolygonSet | None = None
    parking_gaps: ParkingGaps = field(default_factory=ParkingGaps)
    corridor: Corridor = field(default_factory=Corridor)

    def __post_init__(self) -> None:
        put = object.__setattr__
        put(self, "materials", tuple(str(m) for m in self.materials))
        put(self, "lidar_returns", np.asarray(self.lidar_returns, dtype=bool).reshape(-1))
        put(self, "low", np.asarray(self.low, dtype=bool).reshape(-1))
        p = self.obstacles.n_polygons
        for name in ("materials", "lidar_returns", "low"):
            count = len(getattr(self, name))
            if count not in (0, p):
                msg = f"GroundTruth: {name} has {count} entries for {p} obstacle polygons"
                raise FencesValidationError(msg)

    def low_mask(self) -> NDArray[np.bool_]:
        """``(P,)`` whether each obstacle polygon is low (all False when unknown)."""
        return self.low.copy() if self.low.size else np.zeros(self.obstacles.n_polygons, dtype=bool)

    def lidar_returns_mask(self) -> NDArray[np.bool_]:
        """``(P,)`` whether each obstacle polygon returns laser light (all True when unknown)."""
        if self.lidar_returns.size:
            return self.lidar_returns.copy()
        return np.ones(self.obstacles.n_polygons, dtype=bool)
