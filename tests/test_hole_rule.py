"""Every consumer of free space applies the one hole rule of :mod:`fencesctl.core.contours`.

Free space is the union over outer rings of *outer minus its holes*: a free island inside a hole
is free, two overlapping outer rings unite, and a ring whose parent is a hole belongs to no
polygon. The metrics' raster, the metrics' shapely geometry, the functions' point test and the
sensor picture's fill must agree on that, cell by cell, away from the outlines.
"""

from __future__ import annotations

import numpy as np
import shapely

from fencesctl.core.fences import Contour, ContourClass, ContourKind, Fences
from fencesctl.core.grid import GridSpec
from fencesctl.functions.scene import FencesScene
from fencesctl.metrics.geometry import free_space_geometry
from fencesctl.metrics.grid import rasterise_free_space
from fencesctl.render.sensor import CYAN, draw_fences


def _free(ring: list[list[float]], contour_id: int, parent_id: int = -1) -> Contour:
    return Contour(
        ring, ContourKind.POLYGON, ContourClass.FREE_SPACE, existence=0.8, contour_id=contour_id, parent_id=parent_id
    )


def _box(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
    return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]


FENCES = Fences.from_contours(
    [
        _free(_box(1, 1, 29, 29), 0),
        _free(_box(6, 6, 24, 24), 1, parent_id=0),  # a hole ...
        _free(_box(10, 10, 20, 20), 2),  # ... with a free island inside it
        _free(_box(12, 12, 18, 18), 3, parent_id=1),  # a hole of a hole: no polygon's ring
        _free(_box(25, 2, 38, 12), 4),  # overlaps the first outer ring
    ]
)
SPEC = GridSpec(0.0, 0.0, 1.0, 40, 40)
EXPECTED = shapely.union_all(
    [
        shapely.Polygon(_box(1, 1, 29, 29), [_box(6, 6, 24, 24)]),
        shapely.Polygon(_box(10, 10, 20, 20)),
        shapely.Polygon(_box(25, 2, 38, 12)),
    ]
)


def _centres() -> tuple[np.ndarray, np.ndarray]:
    rows, cols = np.mgrid[0 : SPEC.rows, 0 : SPEC.cols]
    xy = SPEC.cell_centres(rows.ravel(), cols.ravel())
    # away from every ring (outlines and vertex dots are drawn on all of them)
    rings = shapely.linearrings(FENCES.coords, indices=FENCES.vertex_contour)
    far = shapely.distance(shapely.union_all(rings), shapely.points(xy)) > 1.0
    return xy, far.reshape(SPEC.shape)


def test_the_expected_region_has_every_case() -> None:
    assert shapely.contains_xy(EXPECTED, 15.0, 15.0)  # island, and inside the hole of a hole
    assert not shapely.contains_xy(EXPECTED, 8.0, 8.0)  # the hole
    assert shapely.contains_xy(EXPECTED, 27.0, 5.0)  # the overlap of two outer rings


def test_metrics_raster_and_geometry_follow_the_rule() -> None:
    xy, far = _centres()
    inside = shapely.contains_xy(EXPECTED, xy[:, 0], xy[:, 1]).reshape(SPEC.shape)
    assert np.array_equal(rasterise_free_space(FENCES, SPEC)[far], inside[far])
    assert shapely.equals(free_space_geometry(FENCES), EXPECTED)


def test_functions_point_test_follows_the_rule() -> None:
    xy, far = _centres()
    inside = shapely.contains_xy(EXPECTED, xy[:, 0], xy[:, 1]).reshape(SPEC.shape)
    free = FencesScene(FENCES).existence_at(xy).reshape(SPEC.shape) > 0
    assert np.array_equal(free[far], inside[far])


def test_sensor_picture_fill_follows_the_rule() -> None:
    _, far = _centres()
    black = np.zeros((*SPEC.shape, 3), dtype=np.uint8)
    picture = draw_fences(black, FENCES, SPEC, vertex_radius_px=-1, fill_alpha=1.0)
    # the picture has +y up: picture row rows - 1 - r shows grid row r
    tinted = np.all(picture[::-1] == np.asarray(CYAN, dtype=np.uint8), axis=2)
    xy, _ = _centres()
    inside = shapely.contains_xy(EXPECTED, xy[:, 0], xy[:, 1]).reshape(SPEC.shape)
    assert np.array_equal(tinted[far], inside[far])
