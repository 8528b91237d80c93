"""Ground-truth world geometry, as written by ``fencesctl simulate`` and read by the metrics.

Polygons are stored as rings in the ragged layout of :class:`~fencesctl.core.fences.Fences`:
``coords (N, 2)``, ``offsets (R + 1,)``, and per ring the index of the polygon it belongs to
and whether it is a hole. Rings are open (the first vertex is not repeated).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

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
    """

    frame_id: str
    obstacles: PolygonSet
    observable: PolygonSet
    world: str = ""
    stamp_ns: int = 0
    extra: dict[str, str] = field(default_factory=dict)
