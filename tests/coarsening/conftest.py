"""Random Fences for the coarsening property tests: polygons with holes, polylines, mixed labels."""

from __future__ import annotations

from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from fencesctl.core.fences import NO_PARENT, Contour, ContourClass, ContourKind, Fences, Label


def star_ring(
    rng: np.random.Generator, centre: NDArray[np.float64], r_min: float, r_max: float, n: int
) -> NDArray[np.float64]:
    """A simple ring, star-shaped about ``centre`` (distinct sorted angles, radii in ``[r_min, r_max]``)."""
    angle = np.unique(rng.uniform(0.0, 2.0 * np.pi, n))
    radius = rng.uniform(r_min, r_max, angle.size)
    return np.asarray(centre + np.column_stack([radius * np.cos(angle), radius * np.sin(angle)]), dtype=np.float64)


def labels(rng: np.random.Generator, n: int) -> NDArray[np.int8]:
    """Labels in runs, as a free-space boundary has them."""
    flips = rng.random(n) < 0.15
    return (np.cumsum(flips) % 2).astype(np.int8)


def attributes(rng: np.random.Generator, n: int) -> dict[str, Any]:
    return {"sigma_m": rng.uniform(0.0, 0.1, n), "existence": rng.uniform(0.0, 1.0, n), "label": labels(rng, n)}


def star_with_holes(rng: np.random.Generator, n_outer: int, n_holes: int, *, first_id: int = 0) -> list[Contour]:
    """An outer star ring with up to ``n_holes`` disjoint star holes inside its inner disc."""
    centre = rng.uniform(-50.0, 50.0, 2)
    r_min = rng.uniform(2.0, 10.0)
    outer = star_ring(rng, centre, r_min, r_min * rng.uniform(1.0, 3.0), n_outer)
    if rng.random() < 0.5:
        outer = outer[::-1]
    contours = [
        Contour(outer, ContourKind.POLYGON, ContourClass.FREE_SPACE, contour_id=first_id, **attributes(rng, len(outer)))
    ]
    for h in range(n_holes):
        phi = 2.0 * np.pi * h / max(n_holes, 1)
        room = 0.45 * r_min * (np.sin(np.pi / n_holes) if n_holes > 1 else 1.0)
        at = centre + 0.5 * r_min * np.array([np.cos(phi), np.sin(phi)]) if n_holes > 1 else centre
        hole = star_ring(rng, at, 0.3 * room, 0.9 * room, int(rng.integers(3, 12)))
        if len(hole) < 3:
            continue
        if rng.random() < 0.5:
            hole = hole[::-1]
        contours.append(
            Contour(
                hole,
                ContourKind.POLYGON,
                ContourClass.FREE_SPACE,
                contour_id=first_id + 1 + h,
                parent_id=first_id,
                **attributes(rng, len(hole)),
            )
        )
    return contours


def box_union(rng: np.random.Generator, *, first_id: int = 0) -> list[Contour]:
    """Free space like a grid extraction: a union of random boxes (with holes), rotated by a random angle."""
    cells = rng.random((6, 6)) < 0.6
    boxes = [shapely.box(c, r, c + 1, r + 1) for r, c in zip(*np.nonzero(cells), strict=True)]
    if not boxes:
        return []
    union = shapely.union_all(boxes)
    angle = rng.uniform(0.0, 2.0 * np.pi)
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    scale = rng.uniform(0.1, 3.0)
    contours: list[Contour] = []
    next_id = first_id
    for poly in shapely.get_parts(union):
        rings = [poly.exterior, *poly.interiors]
        parent = next_id
        for i, ring in enumerate(rings):
            xy = np.asarray(ring.coords)[:-1] @ rot.T * scale
            contours.append(
                Contour(
                    xy,
                    ContourKind.POLYGON,
                    ContourClass.FREE_SPACE,
                    contour_id=next_id,
                    parent_id=NO_PARENT if i == 0 else parent,
                    **attributes(rng, len(xy)),
                )
            )
            next_id += 1
    return contours


def walk_line(rng: np.random.Generator, n: int, contour_id: int) -> Contour:
    """An obstacle polyline: a random walk (it may cross itself)."""
    xy = np.cumsum(rng.normal(scale=rng.uniform(0.05, 1.0), size=(n, 2)), axis=0)
    attrs = attributes(rng, n)
    attrs["label"] = np.where(rng.random(n) < 0.9, Label.OBSTACLE, Label.FIELD_OF_VIEW).astype(np.int8)
    return Contour(xy, ContourKind.POLYLINE, ContourClass.OBSTACLE, contour_id=contour_id, **attrs)


def random_set(seed: int) -> Fences:
    """A mixed set: star polygons with holes, box unions, obstacle polylines."""
    rng = np.random.default_rng(seed)
    contours: list[Contour] = []
    for _ in range(int(rng.integers(1, 3))):
        contours += star_with_holes(
            rng, int(rng.integers(3, 60)), int(rng.integers(0, 4)), first_id=1000 * len(contours)
        )
    contours += box_union(rng, first_id=10_000)
    if rng.random() < 0.5:  # random points in a box: a ring that often crosses itself (repaired first)
        xy = rng.uniform(-5.0, 5.0, (int(rng.integers(4, 9)), 2)) + rng.uniform(-50.0, 50.0, 2)
        contours.append(
            Contour(xy, ContourKind.POLYGON, ContourClass.FREE_SPACE, contour_id=30_000, **attributes(rng, len(xy)))
        )
    for i in range(int(rng.integers(0, 4))):
        contours.append(walk_line(rng, int(rng.integers(2, 40)), 20_000 + i))
    return Fences.from_contours(contours, frame_id="map", source="test", stamp_ns=1)
