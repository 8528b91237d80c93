"""Free-space polygons: crack boundaries on cell edges, holes, thresholds, labels, existence."""

import itertools

import cv2
import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from scipy.ndimage import gaussian_filter

from fencesctl.core.fences import NO_PARENT, ContourClass, ContourKind, Fences, Label
from fencesctl.core.grid import GridSpec
from fencesctl.extraction.free_space import extract_free_space, trace_free_rings
from fencesctl.extraction.params import ExtractionParams

EXACT = ExtractionParams(simplify_tolerance_m=0.0)


def free_polygons(fences: Fences) -> list[shapely.Polygon]:
    """Outer free polygons with their holes, as shapely geometries."""
    rings = {int(fences.contour_id[k]): fences.coords[fences.contour_slice(k)] for k in range(fences.n_contours)}
    free = fences.contour_class == ContourClass.FREE_SPACE
    out = []
    for k in np.flatnonzero(free & (fences.parent_id == NO_PARENT)):
        cid = int(fences.contour_id[k])
        holes = [rings[int(fences.contour_id[h])] for h in np.flatnonzero(fences.parent_id == cid)]
        out.append(shapely.Polygon(rings[cid], holes))
    return out


def free_area(fences: Fences) -> float:
    return float(sum(shapely.make_valid(p).area for p in free_polygons(fences)))


def cell_centres(spec: GridSpec) -> NDArray[np.float64]:
    rows, cols = np.indices(spec.shape)
    return spec.cell_centres(rows.ravel(), cols.ravel()).reshape(spec.rows, spec.cols, 2)


def inside_mask(fences: Fences, spec: GridSpec) -> NDArray[np.bool_]:
    """Cells whose centre lies strictly inside a free polygon (outer minus holes)."""
    xy = cell_centres(spec).reshape(-1, 2)
    mask = np.zeros(xy.shape[0], dtype=bool)
    for poly in free_polygons(fences):
        mask |= shapely.contains_xy(shapely.make_valid(poly), xy[:, 0], xy[:, 1])
    return mask.reshape(spec.shape)


def random_grid(seed: int, shape: tuple[int, int] = (60, 70)) -> NDArray[np.float64]:
    """Blobby probability field in [0, 1] with free, unknown and occupied regions."""
    rng = np.random.default_rng(seed)
    field = gaussian_filter(rng.normal(size=shape), 3.0)
    field /= np.abs(field).max()
    return np.asarray(np.clip(0.5 + 0.6 * field, 0.0, 1.0), dtype=np.float64)


def test_rectangle_boundary_lies_on_cell_edges() -> None:
    spec = GridSpec(-1.0, 2.0, 0.5, 10, 12)
    prob = np.full(spec.shape, 0.5)
    prob[2:8, 3:10] = 0.1  # rows 2..7, cols 3..9
    fences = extract_free_space(prob, spec, EXACT)
    assert fences.n_contours == 1
    assert fences.source == "fused"
    assert fences.kind[0] == ContourKind.POLYGON
    assert fences.contour_class[0] == ContourClass.FREE_SPACE
    # x from -1 + 3*0.5 to -1 + 10*0.5, y from 2 + 2*0.5 to 2 + 8*0.5: the outer cell edges
    corners = {tuple(v) for v in fences.coords.round(12).tolist()}
    assert corners == {(0.5, 3.0), (4.0, 3.0), (4.0, 6.0), (0.5, 6.0)}
    assert np.all(fences.sigma_m == 0.0)
    assert np.allclose(fences.existence, 0.8)  # (0.5 - 0.1) / 0.5
    assert np.all(fences.label == Label.FIELD_OF_VIEW)


def test_whole_grid_free_reaches_the_grid_edges() -> None:
    spec = GridSpec(0.0, 0.0, 0.25, 4, 6)
    fences = extract_free_space(np.zeros(spec.shape), spec, EXACT)
    x0, x1, y0, y1 = spec.extent_m
    assert {tuple(v) for v in fences.coords.tolist()} == {(x0, y0), (x1, y0), (x1, y1), (x0, y1)}
    assert np.allclose(fences.existence, 1.0)


def test_obstacle_island_becomes_a_hole_with_parent_id() -> None:
    spec = GridSpec(0.0, 0.0, 1.0, 12, 12)
    prob = np.full(spec.shape, 0.5)
    prob[1:11, 1:11] = 0.1
    prob[5:7, 4:8] = 0.9  # occupied island, cells rows 5..6, cols 4..7
    fences = extract_free_space(prob, spec, EXACT)
    assert fences.n_contours == 2
    outer = int(np.flatnonzero(fences.parent_id == NO_PARENT)[0])
    hole = 1 - outer
    assert fences.parent_id[hole] == fences.contour_id[outer]
    hole_xy = {tuple(v) for v in fences.coords[fences.contour_slice(hole)].tolist()}
    assert hole_xy == {(4.0, 5.0), (8.0, 5.0), (8.0, 7.0), (4.0, 7.0)}
    assert np.all(fences.label[fences.contour_slice(hole)] == Label.OBSTACLE)
    assert np.all(fences.label[fences.contour_slice(outer)] == Label.FIELD_OF_VIEW)
    assert free_area(fences) == pytest.approx(100.0 - 8.0)


def test_free_island_inside_a_hole_is_another_outer_polygon() -> None:
    spec = GridSpec(0.0, 0.0, 1.0, 15, 15)
    prob = np.full(spec.shape, 0.1)
    prob[3:12, 3:12] = 0.9
    prob[6:9, 6:9] = 0.1
    fences = extract_free_space(prob, spec, EXACT)
    assert fences.n_contours == 3
    assert int(np.sum(fences.parent_id == NO_PARENT)) == 2
    assert free_area(fences) == pytest.approx(225.0 - 81.0 + 9.0)


def test_concave_corner_and_diagonal_pinch_follow_cell_edges() -> None:
    free = np.zeros((3, 3), dtype=bool)
    free[0, 0] = free[1, 0] = free[1, 1] = True  # an L: the concave corner (1, 1) in cells
    lattice, _, parent = trace_free_rings(free)
    assert parent.tolist() == [-1]
    ring = shapely.Polygon(lattice * 0.5 - 0.5)
    assert ring.area == pytest.approx(3.0)  # exactly the three cells, nothing cut
    diagonal = np.eye(2, dtype=bool)
    lattice, _offsets, parent = trace_free_rings(diagonal)
    assert parent.size == 1  # 8-connected: one region
    points = [tuple(p) for p in lattice.tolist()]
    assert points.count((2, 2)) == 2  # the shared corner is passed twice
    assert abs(shapely.area(shapely.Polygon(lattice * 0.5 - 0.5))) == pytest.approx(2.0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_unsimplified_polygons_cover_exactly_the_free_cells(seed: int) -> None:
    spec = GridSpec(3.0, -2.0, 0.2, 60, 70)
    prob = random_grid(seed)
    fences = extract_free_space(prob, spec, EXACT)
    assert np.array_equal(inside_mask(fences, spec), prob < EXACT.p_free)
    assert free_area(fences) == pytest.approx(np.count_nonzero(prob < EXACT.p_free) * 0.04)


@pytest.mark.parametrize("seed", [3, 4])
def test_simplified_polygons_never_contain_a_non_free_cell_centre(seed: int) -> None:
    spec = GridSpec(0.0, 0.0, 0.1, 60, 70)
    prob = random_grid(seed)
    params = ExtractionParams()  # tolerance half a cell
    fences = extract_free_space(prob, spec, params)
    assert not np.any(inside_mask(fences, spec) & (prob >= params.p_free))
    assert fences.n_vertices < extract_free_space(prob, spec, EXACT).n_vertices


def test_area_grows_monotonically_with_p_free() -> None:
    spec = GridSpec(0.0, 0.0, 0.1, 60, 70)
    prob = random_grid(5)
    areas = [free_area(extract_free_space(prob, spec, ExtractionParams(p_free=p))) for p in (0.1, 0.2, 0.3, 0.4, 0.49)]
    assert all(b > a for a, b in itertools.pairwise(areas))


def rasterise(fences: Fences, spec: GridSpec, supersample: int = 4) -> NDArray[np.bool_]:
    """Cells at least half covered by the free polygons (cv2.fillPoly, even-odd over all rings)."""
    k = supersample
    canvas = np.zeros((spec.rows * k, spec.cols * k), dtype=np.uint8)
    shift = 8
    rings = []
    for i in np.flatnonzero(fences.contour_class == ContourClass.FREE_SPACE):
        cell = spec.to_cell_coords(fences.coords[fences.contour_slice(int(i))])
        # sub-cell pixel centres: cell coordinate u maps to (u + 0.5) * k - 0.5
        rings.append(np.rint(((cell + 0.5) * k - 0.5) * (1 << shift)).astype(np.int32))
    cv2.fillPoly(canvas, rings, 1, lineType=cv2.LINE_8, shift=shift)
    coverage = canvas.reshape(spec.rows, k, spec.cols, k).mean(axis=(1, 3))
    return np.asarray(coverage >= 0.5)


@pytest.mark.parametrize("seed", [6, 7])
def test_rasterised_polygons_agree_with_the_thresholded_grid(seed: int) -> None:
    # fillPoly fills a pixel whose centre lies on an edge, so it is run on a 4x finer raster
    # and a cell counts as filled when at least half of it is: then unsimplified polygons give
    # the mask back exactly, and simplification (<= half a cell) may only flip boundary cells.
    spec = GridSpec(0.0, 0.0, 0.1, 60, 70)
    prob = random_grid(seed)
    truth = prob < 0.3
    exact = rasterise(extract_free_space(prob, spec, EXACT), spec)
    assert np.array_equal(exact, truth)
    simplified = rasterise(extract_free_space(prob, spec, ExtractionParams()), spec)
    iou = np.count_nonzero(simplified & truth) / np.count_nonzero(simplified | truth)
    assert iou > 0.98


def test_label_is_obstacle_only_next_to_occupied_cells() -> None:
    spec = GridSpec(0.0, 0.0, 1.0, 20, 20)
    prob = np.full(spec.shape, 0.5)
    prob[2:12, 2:18] = 0.1
    prob[12, :] = 0.95  # a wall right above the free region's top edge (y = 12)
    fences = extract_free_space(prob, spec, EXACT)
    top = fences.coords[:, 1] == 12.0
    assert top.any()
    assert np.all(fences.label[top] == Label.OBSTACLE)
    assert np.all(fences.label[fences.coords[:, 1] == 2.0] == Label.FIELD_OF_VIEW)
    far = ExtractionParams(simplify_tolerance_m=0.0, obstacle_contact_cells=0)
    prob[12, :] = 0.5
    prob[13, :] = 0.95  # one unknown row in between: only the wider contact radius sees it
    near_only = extract_free_space(prob, spec, far)
    assert np.all(near_only.label == Label.FIELD_OF_VIEW)
    assert np.all(extract_free_space(prob, spec, EXACT).label[top] == Label.OBSTACLE)


def test_existence_is_that_of_the_least_certain_touching_free_cell() -> None:
    spec = GridSpec(0.0, 0.0, 1.0, 10, 10)
    prob = np.full(spec.shape, 0.5)
    prob[2:8, 2:5] = 0.1  # existence 0.8
    prob[2:6, 5:8] = 0.2  # existence 0.6, lower: corners at (5, 6) and (5, 8)
    fences = extract_free_space(prob, spec, EXACT)
    at = {tuple(p): e for p, e in zip(fences.coords.tolist(), fences.existence.tolist(), strict=True)}
    assert at[(2.0, 2.0)] == pytest.approx(0.8)
    assert at[(8.0, 6.0)] == pytest.approx(0.6)
    assert at[(5.0, 8.0)] == pytest.approx(0.8)  # touches one free cell, P = 0.1
    assert at[(5.0, 6.0)] == pytest.approx(0.6)  # touches free cells of both kinds: the smaller


def test_min_free_area_drops_small_outer_polygons_but_keeps_holes() -> None:
    spec = GridSpec(0.0, 0.0, 1.0, 20, 20)
    prob = np.full(spec.shape, 0.5)
    prob[1:15, 1:15] = 0.1
    prob[7, 7] = 0.9  # a one-cell hole
    prob[17, 17] = 0.1  # a one-cell free speck
    fences = extract_free_space(prob, spec, ExtractionParams(min_free_area_m2=2.0, simplify_tolerance_m=0.0))
    assert fences.n_contours == 2  # the big polygon and its hole
    assert free_area(fences) == pytest.approx(14 * 14 - 1)
    assert np.array_equal(np.sort(fences.contour_id), [0, 1])


@settings(max_examples=40, deadline=None)
@given(
    x0=st.floats(0.3, 3.0),
    y0=st.floats(0.3, 3.0),
    w=st.floats(0.5, 4.0),
    h=st.floats(0.5, 4.0),
    res=st.sampled_from([0.1, 0.2, 0.25]),
)
def test_random_rectangles_area_within_one_cell_strip(x0: float, y0: float, w: float, h: float, res: float) -> None:
    spec = GridSpec.covering(0.0, 0.0, 8.0, 8.0, res)
    xy = cell_centres(spec)
    inside = (xy[..., 0] > x0) & (xy[..., 0] < x0 + w) & (xy[..., 1] > y0) & (xy[..., 1] < y0 + h)
    prob = np.where(inside, 0.1, 0.5)
    fences = extract_free_space(prob, spec, ExtractionParams())
    if not inside.any():
        assert fences.n_contours == 0
        return
    strip = 2.0 * (w + h) * res
    assert abs(free_area(fences) - w * h) <= strip
    truth = shapely.box(x0, y0, x0 + w, y0 + h)
    distances = shapely.distance(shapely.points(fences.coords), truth.exterior)
    assert distances.max() <= res + 1e-9
