"""free_and_obstacle_sets: the one per-set builder of the batched LiDAR and ultrasonic models."""

from __future__ import annotations

import numpy as np

from fencesctl.core.fences import NO_PARENT, Fences
from fencesctl.sensors.base import Pool, free_and_obstacle_sets


def test_a_hand_built_batch() -> None:
    # two free polygons (3 and 4 vertices) and three polylines (2, 3, 2 vertices)
    free = Pool(
        coords=np.arange(14, dtype=np.float64).reshape(7, 2),
        offsets=np.array([0, 3, 7]),
        sigma_m=np.zeros(7),
        existence=np.linspace(0.1, 0.7, 7),
        label=np.array([1, 0, 1, 1, 1, 0, 1], dtype=np.int8),
    )
    lines = Pool(
        coords=100.0 + np.arange(14, dtype=np.float64).reshape(7, 2),
        offsets=np.array([0, 2, 5, 7]),
        sigma_m=np.full(7, 0.05),
        existence=np.full(7, 0.9),
    )
    # set 0: polygon 1 and polylines 0..1; set 1: polygon 0 alone; set 2: polygon 1 and polyline 2
    sets = free_and_obstacle_sets(
        free,
        np.array([1, 0, 1]),
        lines,
        np.array([0, 2, 2]),
        np.array([2, 2, 3]),
        stamps_ns=[5, 6, 7],
        frame_ids=["us", "us", "lidar"],
        sources=["a", "b", "c"],
    )
    a, b, c = sets
    assert a.offsets.tolist() == [0, 4, 6, 9]
    assert a.coords[:4].tolist() == free.coords[3:7].tolist()
    assert a.coords[4:].tolist() == lines.coords[0:5].tolist()
    assert a.label.tolist() == [1, 1, 0, 1, 0, 0, 0, 0, 0]
    assert a.kind.tolist() == [0, 1, 1]
    assert a.contour_class.tolist() == [0, 1, 1]
    assert a.contour_id.tolist() == [0, 1, 2]
    assert a.parent_id.tolist() == [NO_PARENT] * 3
    assert a.existence.tolist() == [*free.existence[3:7].tolist(), *[0.9] * 5]
    assert b.offsets.tolist() == [0, 3]
    assert b.sigma_m.tolist() == [0.0] * 3
    assert c.coords[4:].tolist() == lines.coords[5:7].tolist()
    assert c.contour_id.tolist() == [0, 1]
    assert [(f.stamp_ns, f.frame_id, f.source, f.viewpoint) for f in sets] == [
        (5, "us", "a", (0.0, 0.0, 0.0)),
        (6, "us", "b", (0.0, 0.0, 0.0)),
        (7, "lidar", "c", (0.0, 0.0, 0.0)),
    ]
    for f in sets:  # each equals the set the validating constructor builds from its own columns
        again = Fences(
            coords=f.coords,
            offsets=f.offsets,
            sigma_m=f.sigma_m,
            existence=f.existence,
            label=f.label,
            kind=f.kind,
            contour_class=f.contour_class,
            contour_id=f.contour_id,
            parent_id=f.parent_id,
        )
        assert again.vertex_contour.tolist() == f.vertex_contour.tolist()


def test_no_sets() -> None:
    empty = Pool(np.zeros((0, 2)), np.zeros(1, dtype=np.int64), np.zeros(0), np.zeros(0))
    assert (
        free_and_obstacle_sets(
            empty,
            np.zeros(0, dtype=np.int64),
            empty,
            np.zeros(0, dtype=np.int64),
            np.zeros(0, dtype=np.int64),
            stamps_ns=[],
            frame_ids=[],
            sources=[],
        )
        == []
    )
