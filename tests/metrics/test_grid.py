"""Tests of fencesctl.metrics.grid: Fences against their grid, and sizes."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from fencesctl.core.errors import FencesValidationError, PipelineConfigError
from fencesctl.core.fences import NO_PARENT, Contour, ContourClass, ContourKind, Fences
from fencesctl.core.grid import GridSpec
from fencesctl.metrics.grid import fences_nbytes, grid_metrics, grid_nbytes, rasterise_free_space

SPEC = GridSpec(origin_x_m=1.0, origin_y_m=-2.0, resolution_m=0.1, rows=20, cols=30, frame_id="odom")


def cells_to_m(spec: GridSpec, col_row: list[list[float]] | np.ndarray) -> np.ndarray:
    return spec.from_cell_coords(np.asarray(col_row, dtype=np.float64))


def free(coords: np.ndarray, contour_id: int, parent_id: int = NO_PARENT) -> Contour:
    return Contour(coords, ContourKind.POLYGON, ContourClass.FREE_SPACE, contour_id=contour_id, parent_id=parent_id)


def block_grid() -> np.ndarray:
    """Free block rows 3..12 x cols 4..20 with an occupied 3 x 4 obstacle rows 6..8, cols 10..13."""
    p = np.full(SPEC.shape, 0.5)
    p[3:13, 4:21] = 0.1
    p[6:9, 10:14] = 0.9
    return p


def fences_from_mask(mask: np.ndarray, spec: GridSpec) -> Fences:
    """Free-space Fences traced with cv2.findContours (two-level hierarchy), in metres."""
    contours, hierarchy = cv2.findContours(mask.astype(np.uint8), cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    items = []
    for i, c in enumerate(contours):
        parent = int(hierarchy[0][i][3])
        items.append(free(cells_to_m(spec, c.reshape(-1, 2)), contour_id=i, parent_id=parent))
    return Fences.from_contours(items, frame_id=spec.frame_id)


def test_hand_traced_fences_through_boundary_cell_centres_refill_exactly() -> None:
    p = block_grid()
    # outer ring through the centres of the corner cells of the free block, the hole ring
    # through the centres of the free cells around the obstacle (cv2.findContours convention)
    outer = cells_to_m(SPEC, [[4, 3], [20, 3], [20, 12], [4, 12]])
    hole = cells_to_m(SPEC, [[9, 5], [14, 5], [14, 9], [9, 9]])
    fences = Fences.from_contours([free(outer, 1), free(hole, 2, parent_id=1)], frame_id="odom")
    m = grid_metrics(fences, p, SPEC, p_free=0.3, p_occupied=0.7)
    assert m.n_cells_free == 10 * 17 - 3 * 4
    assert m.n_cells_occupied == 3 * 4
    assert m.free_iou_vs_grid == 1.0
    assert m.free_precision_vs_grid == 1.0
    assert m.free_recall_vs_grid == 1.0
    assert np.array_equal(rasterise_free_space(fences, SPEC), p < 0.3)


def test_fences_along_cell_edges_agree_within_one_cell_of_the_outline() -> None:
    p = block_grid()
    outer = cells_to_m(SPEC, [[3.5, 2.5], [20.5, 2.5], [20.5, 12.5], [3.5, 12.5]])
    hole = cells_to_m(SPEC, [[9.5, 5.5], [13.5, 5.5], [13.5, 8.5], [9.5, 8.5]])
    fences = Fences.from_contours([free(outer, 1), free(hole, 2, parent_id=1)], frame_id="odom")
    m = grid_metrics(fences, p, SPEC, p_free=0.3, p_occupied=0.7)
    refilled = rasterise_free_space(fences, SPEC)
    wrong = np.count_nonzero(refilled != (p < 0.3))
    outline_cells = 2 * (17 + 10) + 2 * (4 + 3) + 8  # both outlines, one cell wide
    assert 0 < wrong <= outline_cells
    assert m.free_recall_vs_grid == 1.0  # OpenCV fills every cell the outline passes through
    assert m.free_iou_vs_grid >= 1.0 - outline_cells / m.n_cells_free


@settings(max_examples=25, deadline=None)
@given(
    st.lists(
        st.tuples(st.integers(0, 25), st.integers(0, 15), st.integers(3, 12), st.integers(3, 10)),
        min_size=1,
        max_size=4,
    ),
    st.lists(st.tuples(st.integers(0, 28), st.integers(0, 18), st.integers(1, 4), st.integers(1, 4)), max_size=3),
)
def test_findcontours_output_refills_to_the_same_cells(
    blobs: list[tuple[int, int, int, int]], holes: list[tuple[int, int, int, int]]
) -> None:
    mask = np.zeros(SPEC.shape, dtype=bool)
    for c, r, w, h in blobs:
        mask[r : r + h, c : c + w] = True
    for c, r, w, h in holes:
        mask[r : r + h, c : c + w] = False
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    assume(all(len(c) >= 3 for c in contours))
    fences = fences_from_mask(mask, SPEC)
    assert np.array_equal(rasterise_free_space(fences, SPEC), mask)
    p = np.where(mask, 0.1, 0.5)
    m = grid_metrics(fences, p, SPEC, p_free=0.2, p_occupied=0.8)
    if mask.any():
        assert m.free_iou_vs_grid == 1.0


def test_overlapping_free_polygons_do_not_cancel_out() -> None:
    a = cells_to_m(SPEC, [[2, 2], [10, 2], [10, 8], [2, 8]])
    b = cells_to_m(SPEC, [[6, 4], [14, 4], [14, 10], [6, 10]])
    refilled = rasterise_free_space(Fences.from_contours([free(a, 1), free(b, 2)]), SPEC)
    expected = np.zeros(SPEC.shape, dtype=bool)
    expected[2:9, 2:11] = True
    expected[4:11, 6:15] = True
    assert np.array_equal(refilled, expected)


def test_polygons_partly_outside_the_grid_are_clipped() -> None:
    ring = cells_to_m(SPEC, [[-10, -10], [5, -10], [5, 40], [-10, 40]])
    refilled = rasterise_free_space(Fences.from_contours([free(ring, 1)]), SPEC)
    expected = np.zeros(SPEC.shape, dtype=bool)
    expected[:, :6] = True
    assert np.array_equal(refilled, expected)


def occupied_row_grid(cols: slice) -> np.ndarray:
    p = np.full(SPEC.shape, 0.5)
    p[10, cols] = 0.95
    return p


def obstacle(col_row: list[list[float]], sigma_m: float) -> Fences:
    return Fences.from_contours(
        [Contour(cells_to_m(SPEC, col_row), ContourKind.POLYLINE, ContourClass.OBSTACLE, sigma_m=sigma_m)],
        frame_id="odom",
    )


def test_polyline_through_occupied_cell_centres() -> None:
    # cells -> line: 0. line -> cells: a sawtooth 0 .. res/2 .. 0 along the line, mean res/4
    # (the half-cell samples make the trapezoid mean exact). chamfer = (res/4 + 0) / 2.
    res = SPEC.resolution_m
    m = grid_metrics(
        obstacle([[5, 10], [25, 10]], 0.0), occupied_row_grid(slice(5, 26)), SPEC, p_free=0.2, p_occupied=0.8
    )
    assert m.n_cells_occupied == 21
    assert m.obstacle_chamfer_vs_grid_m == pytest.approx(res / 8.0)
    assert m.obstacle_hausdorff_vs_grid_m == pytest.approx(res / 2.0)
    assert m.obstacle_coverage_vs_grid == 1.0
    assert math.isnan(m.free_iou_vs_grid)  # neither grid nor Fences hold free space


def test_coverage_depends_on_sigma() -> None:
    res = SPEC.resolution_m
    p = occupied_row_grid(slice(5, 26))
    # the line runs two cells above the occupied row
    far = grid_metrics(obstacle([[5, 12], [25, 12]], 0.0), p, SPEC, p_free=0.2, p_occupied=0.8)
    assert far.obstacle_coverage_vs_grid == 0.0
    assert far.obstacle_hausdorff_vs_grid_m == pytest.approx(math.hypot(2 * res, 0.5 * res))
    wide = grid_metrics(obstacle([[5, 12], [25, 12]], 1.5 * res), p, SPEC, p_free=0.2, p_occupied=0.8)
    assert wide.obstacle_coverage_vs_grid == 1.0
    # a line over the left half of the row (cells 5..15) with sigma half a cell reaches
    # 1.5 cells: cell 16 (one cell beyond its end) is covered, cell 17 is not
    half = grid_metrics(obstacle([[5, 10], [15, 10]], 0.5 * res), p, SPEC, p_free=0.2, p_occupied=0.8)
    assert half.obstacle_coverage_vs_grid == pytest.approx(12 / 21)
    assert half.n_cells_occupied == 21


def test_observed_mask_leaves_cells_out() -> None:
    p = block_grid()
    observed = np.ones(SPEC.shape, dtype=bool)
    observed[:, 12:] = False
    m = grid_metrics(fences_from_mask(p < 0.3, SPEC), p, SPEC, p_free=0.3, p_occupied=0.7, observed=observed)
    free_cells = (p < 0.3) & observed
    assert m.n_cells_free == int(np.count_nonzero(free_cells))
    assert m.n_cells_occupied == 3 * 2  # cols 10, 11 of the obstacle are observed
    assert m.free_iou_vs_grid == 1.0


def test_no_obstacles_and_empty_fences() -> None:
    m = grid_metrics(Fences.empty(frame_id="odom"), block_grid(), SPEC, p_free=0.3, p_occupied=0.7)
    assert m.obstacle_coverage_vs_grid == 0.0
    assert math.isnan(m.obstacle_chamfer_vs_grid_m)
    assert m.free_iou_vs_grid == 0.0
    assert math.isnan(m.free_precision_vs_grid)


def test_bad_inputs_are_errors() -> None:
    fences = Fences.empty(frame_id="odom")
    with pytest.raises(FencesValidationError, match=r"\(20, 30\)"):
        grid_metrics(fences, np.zeros((3, 3)), SPEC, p_free=0.3, p_occupied=0.7)
    with pytest.raises(FencesValidationError, match="observed"):
        grid_metrics(fences, block_grid(), SPEC, p_free=0.3, p_occupied=0.7, observed=np.ones((2, 2)))
    with pytest.raises(PipelineConfigError, match=r"p_free.*0\.6"):
        grid_metrics(fences, block_grid(), SPEC, p_free=0.6, p_occupied=0.7)
    with pytest.raises(PipelineConfigError, match=r"p_occupied.*0\.5"):
        grid_metrics(fences, block_grid(), SPEC, p_free=0.3, p_occupied=0.5)
    with pytest.raises(FencesValidationError, match="'map'"):
        grid_metrics(Fences.empty(frame_id="map"), block_grid(), SPEC, p_free=0.3, p_occupied=0.7)


def test_sizes() -> None:
    fences = Fences.from_contours(
        [
            free(cells_to_m(SPEC, [[0, 0], [4, 0], [4, 4], [0, 4]]), 1),
            Contour([[0, 0], [1, 1], [2, 1]], ContourKind.POLYLINE, ContourClass.OBSTACLE, contour_id=2),
        ]
    )
    # 7 vertices x (4 float64 + 1 label byte) + 2 contours x (2 int64 ids + 2 code bytes) + 3 int64 offsets
    assert fences_nbytes(fences) == 7 * 33 + 2 * 18 + 3 * 8
    assert fences_nbytes(Fences.empty()) == 8
    assert grid_nbytes((10, 20)) == 800
    assert grid_nbytes(200, dtype_bytes=1) == 200
    m = grid_metrics(
        fences, block_grid().astype(np.float32), GridSpec(1.0, -2.0, 0.1, 20, 30), p_free=0.3, p_occupied=0.7
    )
    assert m.grid_bytes == 20 * 30 * 4
    assert m.fences_bytes == fences_nbytes(fences)
    assert m.size_ratio == pytest.approx(m.fences_bytes / m.grid_bytes)
    assert set(m.as_dict()) >= {"free_iou_vs_grid", "obstacle_coverage_vs_grid", "n_cells_free", "grid_bytes"}
