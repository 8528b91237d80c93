"""The evidence model: strengths, repeated views, per-sensor layers (hand-computed values)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fencesctl.core import Contour, ContourClass, ContourKind, Fences, GridSpec, Label
from fencesctl.fusion.evidence import free_probability, occupied_probability
from fencesctl.fusion.logodds import clamp_bounds, logit
from fencesctl.fusion.params import FusionParams
from fencesctl.fusion.tiled_grid import TiledGrid, combine_layers

RES = 0.1


def box(x0: float, y0: float, x1: float, y1: float, c: float) -> Contour:
    return Contour(
        np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]),
        ContourKind.POLYGON,
        ContourClass.FREE_SPACE,
        existence=c,
        label=Label.FIELD_OF_VIEW,
    )


def wall(coords: list[list[float]], c: float = 0.9, sigma: float = 0.05) -> Contour:
    return Contour(np.array(coords), ContourKind.POLYLINE, ContourClass.OBSTACLE, sigma_m=sigma, existence=c)


def logodds_at(grid: TiledGrid, x: float, y: float) -> float:
    spec = GridSpec(math.floor(x / RES) * RES, math.floor(y / RES) * RES, RES, 1, 1)
    return float(grid.to_dense(spec)[0][0, 0])


def test_strengths_of_a_hit_and_a_miss() -> None:
    params = FusionParams()
    assert float(logit(occupied_probability(1.0, params))) == pytest.approx(2.1972, abs=1e-4)
    assert float(logit(free_probability(1.0, params))) == pytest.approx(-0.4055, abs=1e-4)
    # a LiDAR wall vertex (c = 0.9) against free space next to the sensor (c = 0.7)
    assert float(occupied_probability(0.9, params)) == pytest.approx(0.86)
    assert float(free_probability(0.7, params)) == pytest.approx(0.43)
    assert float(free_probability(0.0, params)) == 0.5
    assert float(occupied_probability(0.0, params)) == 0.5


def test_a_saturated_wall_survives_a_handful_of_free_readings() -> None:
    # a wall seen 6 times saturates at logit(0.97) = 3.476; 5 free readings at c = 0.7 each add
    # logit(0.43) = -0.282: the wall stays at 3.476 - 1.410 = 2.066 (P = 0.89, still occupied)
    grid = TiledGrid(RES, tile_cells=32)
    seen = Fences.from_contours([wall([[0.0, 1.05], [3.0, 1.05]])], frame_id="map")
    cleared = Fences.from_contours([box(0.02, 0.02, 3.02, 2.02, 0.7)], frame_id="map")
    for _ in range(6):
        grid.fuse(seen)
    high = clamp_bounds(grid.params)[1]
    assert logodds_at(grid, 1.55, 1.05) == pytest.approx(high, abs=1e-5)
    for _ in range(5):
        grid.fuse(cleared)
    expected = high + 5 * math.log(0.43 / 0.57)
    assert logodds_at(grid, 1.55, 1.05) == pytest.approx(expected, abs=1e-4)
    assert 1.0 / (1.0 + math.exp(-expected)) > 0.85
    # with the paper's band (miss_p = 0: P = 0.5 - 0.5 c, logit(0.15) = -1.735) two such
    # readings bring the saturated wall back to unknown: 3.476 - 3.469 = 0.007
    paper = TiledGrid(RES, tile_cells=32, params=FusionParams(hit_p=1.0, miss_p=0.0))
    for _ in range(6):
        paper.fuse(seen)
    for _ in range(2):
        paper.fuse(cleared)
    assert logodds_at(paper, 1.55, 1.05) == pytest.approx(high + 2 * math.log(0.15 / 0.85), abs=1e-4)
    assert abs(logodds_at(paper, 1.55, 1.05)) < 0.01


def test_a_repeated_view_is_fused_once() -> None:
    # a sensor standing still repeats one view: 1000 copies must not drive a weak region to certain free
    view = Fences.from_contours([box(0.02, 0.02, 3.02, 2.02, 0.1)], frame_id="map", source="s", viewpoint=(0, 0, 0))
    grid = TiledGrid(RES, tile_cells=32)
    for _ in range(1000):
        grid.fuse(view)
    assert grid.repeat_views["s"] == 999
    assert grid.n_fused == 1
    assert logodds_at(grid, 1.55, 1.05) == pytest.approx(math.log(0.49 / 0.51), abs=1e-6)
    # a view that moved 0.06 m (> 0.05 m) or turned 2 degrees (> 1 degree) is new evidence
    moved = Fences.from_contours([box(0.02, 0.02, 3.02, 2.02, 0.1)], frame_id="map", source="s", viewpoint=(0.06, 0, 0))
    turned = Fences.from_contours(
        [box(0.02, 0.02, 3.02, 2.02, 0.1)], frame_id="map", source="s", viewpoint=(0.06, 0, math.radians(2))
    )
    grid.fuse(moved)
    grid.fuse(turned)
    assert grid.n_fused == 3
    # another source at the same viewpoint is its own view; 0 fuses every set
    grid.fuse(Fences.from_contours([box(0.02, 0.02, 3.02, 2.02, 0.1)], frame_id="map", source="t", viewpoint=(0, 0, 0)))
    assert grid.n_fused == 4
    every = TiledGrid(RES, tile_cells=32, params=FusionParams(repeat_view_distance_m=0.0, repeat_view_angle_deg=0.0))
    for _ in range(5):
        every.fuse(view)
    assert every.n_fused == 5


def test_a_lidar_plane_over_a_kerb_does_not_erase_what_the_ultrasound_reported() -> None:
    # the kerb along y = 1.05 is below the LiDAR's plane: only the ultrasonic sensors see it
    grid = TiledGrid(RES, tile_cells=32, layers=("low", "tall"))
    kerb = Fences.from_contours([wall([[0.0, 1.05], [3.0, 1.05]], c=0.5)], frame_id="map", source="us")
    lidar_free = Fences.from_contours([box(0.02, 0.02, 3.02, 2.02, 0.7)], frame_id="map", source="lidar")
    for _ in range(4):
        grid.fuse(kerb, sees=("low", "tall"))
    kerb_l = 4 * math.log(0.7 / 0.3)  # four echoes of strength 0.5: P = 0.5 + 0.4 * 0.5 = 0.7 each
    assert logodds_at(grid, 1.55, 1.05) == pytest.approx(kerb_l, abs=1e-4)
    for _ in range(50):
        grid.fuse(lidar_free, sees=("tall",))
    # the tall layer is cleared to the clamp, the low layer keeps the kerb: the kerb wins
    assert logodds_at(grid, 1.55, 1.05) == pytest.approx(kerb_l, abs=1e-4)
    # where no ultrasound looked the LiDAR alone cannot rule out a kerb: not free (low layer 0) ...
    beyond = Fences.from_contours([box(0.02, 2.52, 3.02, 3.52, 0.7)], frame_id="map", source="lidar")
    for _ in range(10):
        grid.fuse(beyond, sees=("tall",))
    assert logodds_at(grid, 1.55, 3.05) == 0.0
    # ... unless the permissive rule is chosen
    permissive = TiledGrid(
        RES, tile_cells=32, layers=("low", "tall"), params=FusionParams(free_needs_every_class=False)
    )
    for _ in range(10):
        permissive.fuse(beyond, sees=("tall",))
    low = clamp_bounds(grid.params)[0]
    assert logodds_at(permissive, 1.55, 3.05) == pytest.approx(low, abs=1e-5)
    # without layers (one grid for all sensors) the LiDAR erases the kerb
    flat = TiledGrid(RES, tile_cells=32)
    for _ in range(4):
        flat.fuse(kerb)
    for _ in range(50):
        flat.fuse(lidar_free)
    assert logodds_at(flat, 1.55, 1.05) < 0.0
    # free space of a sensor that sees the kerb's class does clear it
    us_free = Fences.from_contours([box(0.02, 0.02, 3.02, 2.02, 0.7)], frame_id="map", source="us")
    for _ in range(15):
        grid.fuse(us_free, sees=("low", "tall"))
    assert logodds_at(grid, 1.55, 1.05) < 0.0


def test_marking_only_and_clearing_only_sensors() -> None:
    room = Fences.from_contours([box(0.02, 0.02, 3.02, 2.02, 0.7), wall([[0.0, 2.05], [3.0, 2.05]])], frame_id="map")
    marking = TiledGrid(RES, tile_cells=32)
    marking.fuse(room, clears=False)
    assert logodds_at(marking, 1.55, 1.05) == 0.0
    assert logodds_at(marking, 1.55, 2.05) == pytest.approx(math.log(0.86 / 0.14), abs=1e-5)
    clearing = TiledGrid(RES, tile_cells=32)
    clearing.fuse(room, marks=False)
    assert logodds_at(clearing, 1.55, 2.05) == 0.0
    assert logodds_at(clearing, 1.55, 1.05) == pytest.approx(math.log(0.43 / 0.57), abs=1e-5)


def test_layers_combine_by_obstacle_evidence_first() -> None:
    planes = np.array([[[-1.0, 0.5, -0.2, 0.0, -1.0]], [[-2.0, -1.0, 0.3, 0.0, 0.0]]], dtype=np.float32)
    # free only where every class is free: the last cell was never seen by the second layer's sensors
    np.testing.assert_array_equal(combine_layers(planes), np.array([[-1.0, 0.5, 0.3, 0.0, 0.0]], dtype=np.float32))
    permissive = combine_layers(planes, every_class=False)
    np.testing.assert_array_equal(permissive, np.array([[-2.0, 0.5, 0.3, 0.0, -1.0]], dtype=np.float32))
    np.testing.assert_array_equal(combine_layers(planes[:1]), planes[0])
    with pytest.raises(Exception, match="layers"):
        TiledGrid(RES, layers=("a", "a"))
    with pytest.raises(Exception, match="not among the grid's layers"):
        TiledGrid(RES, layers=("tall",)).fuse(Fences.from_contours([box(0, 0, 1, 1, 0.5)]), sees=("low",))
