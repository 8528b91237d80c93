"""Hand-built Fences for the function tests: free space from shapely geometry, obstacles as polylines."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from fencesctl.core.fences import NO_PARENT, Contour, ContourClass, ContourKind, Fences, Label


def box(x0: float, y0: float, x1: float, y1: float) -> shapely.Polygon:
    return shapely.box(x0, y0, x1, y1)


def build(
    free: shapely.Geometry,
    obstacles: Sequence[ArrayLike] = (),
    *,
    sigma_m: float = 0.05,
    free_existence: float = 0.9,
    obstacle_existence: float = 0.8,
    label_reach_m: float = 0.05,
    vertex_step_m: float = 0.2,
    stamp_ns: int = 0,
    source: str = "fused",
) -> Fences:
    """Fences with the polygons of ``free`` (holes as children) and ``obstacles`` as polylines.

    The free boundary gets a vertex every ``vertex_step_m`` (as dense as a sensor's beams);
    a free-space vertex is labelled obstacle where an obstacle polyline is within
    ``label_reach_m`` of it, field of view elsewhere (as the sensor models label them).
    """
    free = shapely.segmentize(free, vertex_step_m)
    lines = [shapely.linestrings(np.asarray(o, dtype=float)) for o in obstacles]
    walls = shapely.union_all(lines) if lines else shapely.LineString()
    contours: list[Contour] = []
    next_id = 0

    def ring_contour(ring: shapely.LinearRing, parent: int) -> Contour:
        nonlocal next_id
        xy = np.asarray(ring.coords)[:-1]
        near = shapely.dwithin(walls, shapely.points(xy), label_reach_m) if lines else np.zeros(len(xy), bool)
        label = np.where(near, Label.OBSTACLE, Label.FIELD_OF_VIEW)
        c = Contour(xy, ContourKind.POLYGON, ContourClass.FREE_SPACE, 0.0, free_existence, label, next_id, parent)
        next_id += 1
        return c

    for poly in shapely.get_parts(free):
        outer = ring_contour(poly.exterior, NO_PARENT)
        contours.append(outer)
        contours.extend(ring_contour(hole, int(outer.contour_id or 0)) for hole in poly.interiors)
    for o in obstacles:
        xy = np.asarray(o, dtype=float)
        contours.append(
            Contour(
                xy, ContourKind.POLYLINE, ContourClass.OBSTACLE, sigma_m, obstacle_existence, Label.OBSTACLE, next_id
            )
        )
        next_id += 1
    return Fences.from_contours(contours, frame_id="odom", source=source, stamp_ns=stamp_ns)


def outline(poly: shapely.Polygon) -> NDArray[np.float64]:
    """The closed outline of a polygon as a polyline (first vertex repeated)."""
    return np.asarray(poly.exterior.coords)


def street(
    cars_x: Sequence[tuple[float, float]], *, kerb_y: float = -5.0, car_depth_m: float = 2.0, length_m: float = 40.0
) -> tuple[shapely.Geometry, list[ArrayLike]]:
    """A street along +x: free space y in [kerb_y, 5], cars on the right against the kerb, kerb as an obstacle."""
    cars = [box(x0, kerb_y, x1, kerb_y + car_depth_m) for x0, x1 in cars_x]
    area = box(0.0, kerb_y, length_m, 5.0)
    free = shapely.difference(area, shapely.union_all(cars)) if cars else area
    kerb = [(0.0, kerb_y), (length_m, kerb_y)]
    return free, [kerb, *[outline(c) for c in cars]]
