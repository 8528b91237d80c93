from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from fencesctl.core.errors import FencesValidationError
from fencesctl.core.transforms import SE2
from fencesctl.simulation.world import World, WorldObject, ground_truth, observable_region, polygon_set


def box(name: str, x0: float, y0: float, x1: float, y1: float, **kw: bool) -> WorldObject:
    return WorldObject(name, "box", shapely.box(x0, y0, x1, y1), **kw)


def test_edges_cover_every_ring() -> None:
    ring = WorldObject("ring", "wall", shapely.box(-2, -2, 2, 2).difference(shapely.box(-1, -1, 1, 1)))
    w = World("w", (box("a", 5, 5, 6, 6), ring))
    assert w.edges_m.shape == (12, 2, 2)
    np.testing.assert_array_equal(w.edge_object, [0] * 4 + [1] * 8)
    perimeter = np.hypot(*(w.edges_m[:, 1] - w.edges_m[:, 0]).T).sum()
    assert perimeter == pytest.approx(4 + 16 + 8)


def test_lidar_edges_skip_low_objects() -> None:
    w = World("w", (box("a", 0, 0, 1, 1), box("kerb", 2, 0, 3, 1, low=True)))
    edges, owner = w.lidar_edges()
    assert edges.shape[0] == 4
    assert set(owner.tolist()) == {0}


def test_invalid_objects_and_duplicates_are_rejected() -> None:
    bowtie = shapely.Polygon([(0, 0), (1, 1), (1, 0), (0, 1)])
    with pytest.raises(FencesValidationError, match="bow"):
        WorldObject("bow", "x", bowtie)
    with pytest.raises(FencesValidationError, match="duplicate"):
        World("w", (box("a", 0, 0, 1, 1), box("a", 2, 2, 3, 3)))


def test_transformed_moves_every_polygon() -> None:
    w = World("w", (box("a", 1, 0, 2, 1),))
    moved = w.transformed(SE2(0.0, 0.0, math.pi / 2))
    np.testing.assert_allclose(moved.objects[0].polygon.bounds, (-1, 1, 0, 2), atol=1e-12)


def test_polygon_set_keeps_holes_and_orientation() -> None:
    ring = shapely.box(-2, -2, 2, 2).difference(shapely.box(-1, -1, 1, 1))
    ps = polygon_set([ring, shapely.box(5, 5, 6, 6)], ["ring", "b"])
    assert ps.n_polygons == 2
    np.testing.assert_array_equal(ps.ring_is_hole, [False, True, False])
    np.testing.assert_array_equal(ps.ring_polygon, [0, 0, 1])
    assert ps.names == ("ring", "b")
    outer = ps.coords[ps.offsets[0] : ps.offsets[1]]
    assert shapely.LinearRing(outer).is_ccw


def test_observable_region_is_union_minus_obstacles() -> None:
    fans = [shapely.box(0, 0, 4, 4), shapely.box(2, 0, 6, 4)]
    kerb = box("kerb", 3, 1, 4, 2, low=True)
    seen = observable_region(fans, World("w", (kerb,)), tolerance_m=0.0)
    assert seen.area == pytest.approx(24.0 - 1.0)
    gt = ground_truth(World("w", (kerb,)), seen, frame_id="odom", stamp_ns=5)
    assert gt.observable.ring_is_hole.tolist() == [False, True]
    assert gt.materials == ("box",)
    assert gt.low.tolist() == [True]
    assert gt.lidar_returns.tolist() == [True]
    assert gt.extra == {}
    assert gt.observable_low is None
    assert gt.obstacles.names == ("kerb",)
