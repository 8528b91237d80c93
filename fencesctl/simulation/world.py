"""Simulated worlds: named solid objects, each a polygon (with holes) in a fixed frame.

Two flags per object say how the sensors see it:

- ``lidar_returns`` False marks a *dark* object (shiny black paint, paper section IV-B): the
  laser light stops at it but nothing comes back, so the LiDAR reports no return (``inf``)
  and sees nothing behind it. Ultrasound echoes from it as from any other object.
- ``low`` marks an object below the LiDAR's scan plane (a kerb, a wheel stop): the LiDAR beams
  pass over it as if it were not there, ultrasound (mounted in the bumpers, wide vertical
  beam) echoes from it and is stopped by it.

Coordinates are metres in the world's frame (REP-103, z up).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from fencesctl.core.errors import FencesValidationError
from fencesctl.core.transforms import SE2
from fencesctl.core.truth import Corridor, GroundTruth, ParkingGaps, PolygonSet


@dataclass(frozen=True)
class WorldObject:
    """One solid object.

    Args:
        name: unique name in its world (``car_03``, ``kerb_south``).
        material: what it is (``car``, ``dark_car``, ``wall``, ``kerb``, ``post``, ``pillar``).
        polygon: its footprint, a valid shapely ``Polygon`` (holes allowed), metres.
        lidar_returns: False for a dark object (stops the laser, returns nothing).
        low: True for an object under the LiDAR plane (ultrasound only).
    """

    name: str
    material: str
    polygon: Any
    lidar_returns: bool = True
    low: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.polygon, Polygon) or self.polygon.is_empty or not self.polygon.is_valid:
            msg = f"world object {self.name!r}: footprint must be a valid non-empty Polygon, got {self.polygon!r}"
            raise FencesValidationError(msg)


@dataclass(frozen=True, eq=False)
class World:
    """A named set of objects; edge arrays for ray casting are built once."""

    name: str
    objects: tuple[WorldObject, ...]
    edges_m: NDArray[np.float64] = field(init=False, repr=False)
    """``(E, 2, 2)`` every polygon edge (exteriors and holes), metres."""
    edge_object: NDArray[np.int64] = field(init=False, repr=False)
    """``(E,)`` index into :attr:`objects` of each edge."""

    def __post_init__(self) -> None:
        names = [o.name for o in self.objects]
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            msg = f"world {self.name!r}: duplicate object names {dup}"
            raise FencesValidationError(msg)
        segs: list[NDArray[np.float64]] = []
        owner: list[NDArray[np.int64]] = []
        for i, obj in enumerate(self.objects):
            for ring in (obj.polygon.exterior, *obj.polygon.interiors):
                c = np.asarray(ring.coords, dtype=np.float64)  # closed: last == first
                segs.append(np.stack([c[:-1], c[1:]], axis=1))
                owner.append(np.full(c.shape[0] - 1, i, dtype=np.int64))
        object.__setattr__(self, "edges_m", np.concatenate(segs) if segs else np.zeros((0, 2, 2)))
        object.__setattr__(self, "edge_object", np.concatenate(owner) if owner else np.zeros(0, dtype=np.int64))

    @property
    def lidar_returns(self) -> NDArray[np.bool_]:
        """``(n_objects,)`` whether each object returns laser light."""
        return np.array([o.lidar_returns for o in self.objects], dtype=bool)

    @property
    def low(self) -> NDArray[np.bool_]:
        """``(n_objects,)`` whether each object lies below the LiDAR plane."""
        return np.array([o.low for o in self.objects], dtype=bool)

    def lidar_edges(self) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """Edges the LiDAR plane meets (all but low objects) and their object indices."""
        keep = ~self.low[self.edge_object] if self.objects else np.zeros(0, dtype=bool)
        return self.edges_m[keep], self.edge_object[keep]

    def transformed(self, target_from_world: SE2) -> World:
        """The same world with every polygon mapped by ``target_from_world``."""

        def move(points: NDArray[np.float64]) -> NDArray[np.float64]:
            return target_from_world.apply(points)

        objs = tuple(
            WorldObject(o.name, o.material, shapely.transform(o.polygon, move), o.lidar_returns, o.low)
            for o in self.objects
        )
        return World(self.name, objs)

    def union(self) -> Any:
        """The union of all footprints (a shapely geometry)."""
        return shapely.union_all([o.polygon for o in self.objects])

    def obstacles(self) -> PolygonSet:
        """Every object as a polygon (exterior counter-clockwise, holes clockwise), named by object."""
        return polygon_set([o.polygon for o in self.objects], [o.name for o in self.objects])


def polygon_set(polygons: list[Any], names: list[str] | None = None) -> PolygonSet:
    """Shapely polygons -> :class:`PolygonSet` (open rings, exterior CCW, holes CW)."""
    rings: list[list[ArrayLike]] = []
    for p in polygons:
        q = orient(p, sign=1.0)
        rings.append([np.asarray(r.coords)[:-1] for r in (q.exterior, *q.interiors)])
    return PolygonSet.from_rings(rings, names)


def polygons_of(geometry: Any) -> list[Any]:
    """The non-empty polygons of a (multi)polygon or geometry collection."""
    parts = shapely.get_parts(geometry)
    return [g for g in parts if isinstance(g, Polygon) and not g.is_empty and g.area > 0]


def observable_region(fans: Any, world: World, *, tolerance_m: float = 0.02) -> Any:
    """Union of field-of-view polygons, minus the obstacles, simplified.

    Args:
        fans: array/list of shapely polygons (one per reading and lobe), in the world frame.
        world: the obstacles to subtract (a LiDAR fan passes over low objects; the truth says
            what was *free and seen*, so obstacle footprints are never observable free space).
        tolerance_m: Douglas-Peucker tolerance of the result, metres.

    Returns:
        A shapely (multi)polygon.
    """
    parts = np.asarray(fans, dtype=object)
    # simplifying each fan first (plain Douglas-Peucker, half the tolerance) makes the union an
    # order of magnitude faster; the rare fan that this (or a degenerate beam) makes invalid is repaired
    parts = shapely.simplify(parts, 0.5 * tolerance_m, preserve_topology=False)
    bad = ~shapely.is_valid(parts)
    if bad.any():
        parts[bad] = shapely.make_valid(parts[bad])
    seen = shapely.union_all(parts)
    if world.objects:
        seen = shapely.difference(seen, world.union())
    return shapely.simplify(seen, tolerance_m, preserve_topology=True)


def ground_truth(
    world: World,
    observable: Any,
    *,
    frame_id: str,
    stamp_ns: int,
    extra: dict[str, str] | None = None,
    observable_low: Any = None,
    parking_gaps: ParkingGaps | None = None,
    corridor: Corridor | None = None,
) -> GroundTruth:
    """The :class:`GroundTruth` of ``world`` with the observable region ``observable``.

    Args:
        world: the objects (their names, materials and flags become the obstacle columns).
        observable: the observable free space, a shapely (multi)polygon.
        frame_id: frame of the coordinates.
        stamp_ns: stamp of the truth.
        extra: free-form key/value pairs.
        observable_low: where low objects could be observed (shapely), ``None``: not computed.
        parking_gaps: the scene's parking gaps (default: none).
        corridor: the corridor along the driven path (default: none).
    """
    return GroundTruth(
        frame_id=frame_id,
        obstacles=world.obstacles(),
        observable=polygon_set(polygons_of(observable)),
        world=world.name,
        stamp_ns=stamp_ns,
        extra=dict(extra or {}),
        materials=tuple(o.material for o in world.objects),
        lidar_returns=world.lidar_returns,
        low=world.low,
        observable_low=None if observable_low is None else polygon_set(polygons_of(observable_low)),
        parking_gaps=parking_gaps if parking_gaps is not None else ParkingGaps(),
        corridor=corridor if corridor is not None else Corridor(),
    )
