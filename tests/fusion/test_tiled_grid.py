from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fencesctl.core import SE2, Contour, ContourClass, ContourKind, Fences, FencesValidationError, GridSpec, Label
from fencesctl.fusion.logodds import clamp_bounds
from fencesctl.fusion.params import FusionParams
from fencesctl.fusion.rasterise import rasterise_into
from fencesctl.fusion.tiled_grid import TiledGrid

RES = 0.1


def box(x0: float, y0: float, x1: float, y1: float, existence: float = 0.6, contour_id: int = 0) -> Contour:
    return Contour(
        np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]),
        ContourKind.POLYGON,
        ContourClass.FREE_SPACE,
        existence=existence,
        label=Label.FIELD_OF_VIEW,
        contour_id=contour_id,
    )


def wall(coords: object, sigma_m: float = 0.2, existence: float = 0.8, contour_id: int = 1) -> Contour:
    return Contour(
        np.asarray(coords, dtype=float),
        ContourKind.POLYLINE,
        ContourClass.OBSTACLE,
        sigma_m=sigma_m,
        existence=existence,
        contour_id=contour_id,
    )


def room(x0: float, y0: float, c_free: float = 0.6, c_wall: float = 0.8, stamp_ns: int = 0) -> Fences:
    """Free box [x0, x0 + 3] x [y0, y0 + 2] with a wall along its far edge."""
    return Fences.from_contours(
        [
            box(x0 + 0.02, y0 + 0.02, x0 + 3.02, y0 + 2.02, c_free),
            wall([[x0 + 0.05, y0 + 2.05], [x0 + 3.05, y0 + 2.05]], existence=c_wall),
        ],
        stamp_ns=stamp_ns,
        frame_id="map",
    )


def p_at(grid: TiledGrid, x: float, y: float) -> tuple[float, bool]:
    spec = GridSpec(math.floor(x / RES) * RES, math.floor(y / RES) * RES, RES, 1, 1)
    p, _, observed = grid.probability(spec)
    return float(p[0, 0]), bool(observed[0, 0])


def test_one_reading_gives_free_band_and_unknown() -> None:
    grid = TiledGrid(RES, tile_cells=32, frame_id="map")
    cells = grid.fuse(room(0.0, 0.0))
    assert cells > 0
    assert grid.cells_updated_total == cells
    assert grid.n_fused == 1
    p, observed = p_at(grid, 1.55, 1.05)
    assert observed
    # free c = 0.6: P = 0.5 - (0.5 - 0.4) 0.6 = 0.44; wall c = 0.8: P = 0.5 + (0.9 - 0.5) 0.8 = 0.82
    assert p == pytest.approx(0.44, abs=1e-6)
    p, _ = p_at(grid, 1.55, 2.05)
    assert p == pytest.approx(0.82, abs=1e-6)
    p, _ = p_at(grid, 1.55, 2.05 + 0.2)
    assert p == pytest.approx(0.5 + 0.32 * math.exp(-0.5), abs=1e-6)
    for x, y in [(-2.05, 1.05), (1.55, 4.05), (7.05, 7.05)]:
        p, observed = p_at(grid, x, y)
        assert p == 0.5
        assert not observed


def test_two_readings_fuse_to_the_same_grid_in_either_order() -> None:
    a = room(0.0, 0.0, 0.3, 0.8)
    b = Fences.from_contours(
        [box(1.03, -0.51, 2.53, 2.51, 0.2), wall([[1.0, 1.0], [2.6, 2.4]], existence=0.5)], frame_id="map"
    )
    first = TiledGrid(RES, tile_cells=16)
    first.fuse(a)
    first.fuse(b)
    second = TiledGrid(RES, tile_cells=16)
    second.fuse(b)
    second.fuse(a)
    la, spec_a, oa = first.to_dense()
    lb, spec_b, ob = second.to_dense()
    assert spec_a == spec_b
    np.testing.assert_array_equal(la, lb)
    np.testing.assert_array_equal(oa, ob)
    # and the overlap really holds the sum of both readings' evidence
    p, _ = p_at(first, 1.55, 0.55)
    odds = (0.47 / 0.53) * (0.48 / 0.52)  # free c = 0.3 and 0.2: P = 0.5 - 0.1 c each
    assert p == pytest.approx(odds / (1 + odds), abs=1e-6)


def test_repeated_evidence_saturates_at_the_clamp() -> None:
    params = FusionParams(clamp_min_p=0.12, clamp_max_p=0.97)
    grid = TiledGrid(RES, tile_cells=32, params=params)
    for _ in range(30):
        grid.fuse(room(0.0, 0.0))
    p, _, observed = grid.probability()
    assert p[observed].min() == pytest.approx(0.12, abs=1e-6)
    assert p[observed].max() == pytest.approx(0.97, abs=1e-6)


def test_no_seams_at_tile_borders() -> None:
    # a polygon and a wall over the corner where four 20-cell tiles meet (x = y = 0)
    fences = Fences.from_contours(
        [
            Contour(
                np.array([[-1.23, -0.91], [1.37, -1.18], [0.87, 1.41], [-0.62, 1.09]]),
                ContourKind.POLYGON,
                ContourClass.FREE_SPACE,
                existence=np.array([0.9, 0.1, 0.5, 0.7]),
                contour_id=0,
            ),
            wall([[-1.0, 0.3], [0.2, -0.1], [1.1, 0.9]], sigma_m=0.2, existence=0.7),
        ]
    )
    grid = TiledGrid(RES, tile_cells=20)
    grid.fuse(fences)
    assert grid.tile_keys == [(-1, -1), (-1, 0), (0, -1), (0, 0)]
    spec = GridSpec(-2.0, -2.0, RES, 40, 40)
    logodds, _, observed = grid.to_dense(spec)
    expected, expected_observed = rasterise_into(fences, spec)
    lo, hi = clamp_bounds(grid.params)
    np.testing.assert_array_equal(observed, expected_observed)
    np.testing.assert_allclose(logodds, np.clip(expected, np.float32(lo), np.float32(hi)), atol=1e-5)


def test_a_wall_seen_from_two_poses_lands_on_the_same_cells() -> None:
    wall_world = np.array([[2.0, 5.05], [8.0, 5.05]])
    grids = []
    for pose in (SE2(3.0, 1.0, 0.4), SE2(6.5, 2.0, 2.1)):
        in_sensor = pose.inverse().apply(wall_world)
        # sigma 0.22 m: no cell centre sits on the 3-sigma cutoff, where rounding could decide
        local = Fences.from_contours([wall(in_sensor, sigma_m=0.22)], frame_id="lidar")
        grid = TiledGrid(RES, tile_cells=64, frame_id="map")
        grid.fuse(local.transformed(pose, "map"))
        grids.append(grid)
    spec = GridSpec(1.0, 3.0, RES, 40, 80, "map")
    (p1, _, o1), (p2, _, o2) = (g.probability(spec) for g in grids)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_allclose(p1, p2, atol=1e-5)
    assert np.all(p1.argmax(axis=0)[12:68] == round((5.05 - 3.0) / RES - 0.5))


def test_memory_follows_the_area_seen() -> None:
    grid = TiledGrid(RES, tile_cells=64)
    grid.fuse(room(0.0, 0.0))
    one = grid.n_tiles
    grid.fuse(room(1024.0, 1024.0))  # 160 tiles of 6.4 m away: the same tile pattern
    assert grid.n_tiles == 2 * one
    per_tile = 64 * 64 * (4 + 1)
    assert grid.nbytes == grid.n_tiles * per_tile
    x_min, x_max, y_min, y_max = grid.bounds_m() or (0.0, 0.0, 0.0, 0.0)
    dense_bytes = (x_max - x_min) / RES * (y_max - y_min) / RES * 5
    assert grid.nbytes < dense_bytes / 1000


def test_bounds_cover_exactly_the_observed_cells() -> None:
    grid = TiledGrid(RES, tile_cells=8)
    assert grid.bounds_m() is None
    grid.fuse(Fences.from_contours([box(0.02, 0.02, 1.02, 0.52)]))
    _, spec, observed = grid.to_dense()
    assert observed[0].any()
    assert observed[-1].any()
    assert observed[:, 0].any()
    assert observed[:, -1].any()
    assert grid.bounds_m() == pytest.approx(spec.extent_m)


def test_decay_relaxes_towards_one_half() -> None:
    h = 2.0
    grid = TiledGrid(RES, tile_cells=32, params=FusionParams(decay_half_life_s=h))
    grid.fuse(room(0.0, 0.0, stamp_ns=0))
    spec = GridSpec(1.5, 1.0, RES, 1, 1)  # the cell with centre (1.55, 1.05)
    l0 = float(grid.to_dense(spec, at_ns=0)[0][0, 0])
    assert l0 == pytest.approx(math.log(0.44 / 0.56), rel=1e-6)
    assert float(grid.to_dense(spec, at_ns=2_000_000_000)[0][0, 0]) == pytest.approx(l0 / 2, rel=1e-6)
    grid.fuse(room(0.0, 0.0, stamp_ns=4_000_000_000))
    assert float(grid.to_dense(spec)[0][0, 0]) == pytest.approx(l0 / 4 + l0, rel=1e-6)
    assert grid.nbytes == grid.n_tiles * 32 * 32 * (4 + 1 + 8)


def test_bad_frames_and_regions_are_rejected() -> None:
    grid = TiledGrid(RES, frame_id="map")
    with pytest.raises(FencesValidationError, match="'odom'"):
        grid.fuse(Fences.from_contours([box(0, 0, 1, 1)], frame_id="odom"))
    with pytest.raises(FencesValidationError, match="lattice"):
        grid.to_dense(GridSpec(0.05, 0.0, RES, 2, 2))
    with pytest.raises(FencesValidationError, match="resolution"):
        grid.to_dense(GridSpec(0.0, 0.0, 0.2, 2, 2))
    with pytest.raises(FencesValidationError, match="tile_cells"):
        TiledGrid(RES, tile_cells=0)


readings = st.lists(
    st.tuples(
        st.floats(-5.0, 5.0),
        st.floats(-5.0, 5.0),
        st.floats(0.0, 1.0),
        st.floats(0.0, 1.0),
    ),
    min_size=1,
    max_size=6,
)


@settings(max_examples=25, deadline=None)
@given(readings)
def test_probabilities_stay_within_the_clamp(items: list[tuple[float, float, float, float]]) -> None:
    params = FusionParams(clamp_min_p=0.2, clamp_max_p=0.9)
    grid = TiledGrid(RES, tile_cells=32, params=params)
    for x0, y0, c_free, c_wall in items:
        grid.fuse(room(x0, y0, c_free, c_wall))
    p, _, observed = grid.probability()
    assert p.min() >= np.float32(0.2) - 1e-6
    assert p.max() <= np.float32(0.9) + 1e-6
    assert np.all(p[~observed] == 0.5)


@settings(max_examples=15, deadline=None)
@given(readings)
def test_fusing_the_empty_set_changes_nothing(items: list[tuple[float, float, float, float]]) -> None:
    grid = TiledGrid(RES, tile_cells=32)
    for x0, y0, c_free, c_wall in items:
        grid.fuse(room(x0, y0, c_free, c_wall))
    before, spec, observed = grid.to_dense()
    tiles = grid.n_tiles
    assert grid.fuse(Fences.empty(frame_id="map")) == 0
    after, spec_after, observed_after = grid.to_dense()
    assert spec_after == spec
    assert grid.n_tiles == tiles
    np.testing.assert_array_equal(before, after)
    np.testing.assert_array_equal(observed, observed_after)
