"""Obstacle polylines from Gaussian occupancy bands around known segments (paper and refined)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from fencesctl.core.fences import ContourClass, ContourKind, Fences, Label
from fencesctl.core.grid import GridSpec
from fencesctl.extraction.obstacles import extract_obstacles
from fencesctl.extraction.params import ExtractionMethod, ExtractionParams
from fencesctl.extraction.skeleton import thin

Segment = tuple[tuple[float, float], tuple[float, float]]
RES = 0.1
AMPLITUDE = 0.45  # P = 0.5 + 0.5 c exp(...) with certainty c = 0.9


def segment_distance(xy: NDArray[np.float64], a: tuple[float, float], b: tuple[float, float]) -> NDArray[np.float64]:
    pa, pb = np.asarray(a), np.asarray(b)
    d = pb - pa
    t = np.clip(((xy - pa) @ d) / (d @ d), 0.0, 1.0)
    return np.asarray(np.hypot(*(xy - pa - t[:, None] * d).T))


def walls(spec: GridSpec, segments: list[Segment], sigma_m: float) -> NDArray[np.float64]:
    """The fusion's band ``0.5 + 0.5 c exp(-d^2 / 2 sigma^2)`` around the union of segments."""
    rows, cols = np.indices(spec.shape)
    xy = spec.cell_centres(rows.ravel(), cols.ravel())
    d = np.min([segment_distance(xy, a, b) for a, b in segments], axis=0)
    return np.asarray(0.5 + AMPLITUDE * np.exp(-(d**2) / (2 * sigma_m**2)), dtype=np.float64).reshape(spec.shape)


def error_cells(fences: Fences, segments: list[Segment]) -> NDArray[np.float64]:
    d = np.min([segment_distance(fences.coords, a, b) for a, b in segments], axis=0)
    return np.asarray(d / RES, dtype=np.float64)


SPEC = GridSpec(0.0, 0.0, RES, 80, 100)
STRAIGHT: list[Segment] = [((1.03, 1.27), (8.57, 1.27))]
SLANTED: list[Segment] = [((1.52, 1.07), (7.04, 6.33))]
STEEP: list[Segment] = [((5.06, 0.93), (5.71, 7.02))]


@pytest.mark.parametrize("segments", [STRAIGHT, SLANTED, STEEP], ids=["straight", "slanted", "steep"])
@pytest.mark.parametrize("tolerance", [0.0, None])
def test_positions_refined_within_half_a_cell_paper_within_one(
    segments: list[Segment], tolerance: float | None
) -> None:
    prob = walls(SPEC, segments, 0.15)
    methods: tuple[tuple[ExtractionMethod, float], ...] = (("paper", 1.0), ("refined", 0.5))
    for method, bound in methods:
        fences = extract_obstacles(prob, SPEC, ExtractionParams(method=method, simplify_tolerance_m=tolerance))
        assert fences.n_contours == 1
        assert fences.kind[0] == ContourKind.POLYLINE
        assert fences.contour_class[0] == ContourClass.OBSTACLE
        assert np.all(fences.label == Label.OBSTACLE)
        assert error_cells(fences, segments).max() <= bound, method
    # the refinement is much better than the bound it has to meet
    refined = extract_obstacles(prob, SPEC, ExtractionParams(simplify_tolerance_m=tolerance))
    assert error_cells(refined, segments).max() < 0.2


def test_refined_ends_land_on_the_segment_ends() -> None:
    prob = walls(SPEC, SLANTED, 0.15)
    fences = extract_obstacles(prob, SPEC, ExtractionParams(method="refined"))
    ends = fences.coords[[0, -1]]
    truth = np.array(SLANTED[0])
    gap = np.minimum(np.hypot(*(ends - truth).T), np.hypot(*(ends - truth[::-1]).T))
    assert gap.max() <= 0.5 * RES


@pytest.mark.parametrize("sigma_cells", [1.0, 1.5, 2.5])
def test_refined_sigma_and_existence_recover_the_band(sigma_cells: float) -> None:
    sigma_m = sigma_cells * RES
    prob = walls(SPEC, SLANTED, sigma_m)
    fences = extract_obstacles(prob, SPEC, ExtractionParams(method="refined", simplify_tolerance_m=0.0))
    # tolerance: 4 % on the median and 10 % on every vertex (bilinear sampling, discrete ends)
    assert np.median(fences.sigma_m) == pytest.approx(sigma_m, rel=0.04)
    assert np.all(np.abs(fences.sigma_m / sigma_m - 1.0) <= 0.10)
    assert np.median(fences.existence) == pytest.approx(2 * AMPLITUDE, abs=0.03)


def test_paper_sigma_is_the_half_width_of_the_thresholded_band() -> None:
    sigma_m = 0.2
    params = ExtractionParams(method="paper", simplify_tolerance_m=0.0)
    prob = walls(SPEC, STRAIGHT, sigma_m)
    fences = extract_obstacles(prob, SPEC, params)
    half_width = sigma_m * math.sqrt(2 * math.log(AMPLITUDE / (params.p_occupied - 0.5)))
    assert np.median(fences.sigma_m) == pytest.approx(half_width, abs=RES)
    assert np.all(fences.existence >= 2 * (0.5 + AMPLITUDE * math.exp(-(0.5**2) / (2 * 2.0**2)) - 0.5) - 1e-9)
    assert np.all(fences.existence <= 2 * AMPLITUDE + 1e-9)


T_WALLS: list[Segment] = [((1.03, 6.04), (8.53, 6.04)), ((4.52, 6.04), (4.52, 1.07))]
L_WALLS: list[Segment] = [((1.03, 6.04), (7.53, 6.04)), ((7.53, 6.04), (7.53, 1.07))]


@pytest.mark.parametrize(("method", "bound", "junction_bound"), [("paper", 1.0, 2.5), ("refined", 0.5, 0.5)])
def test_t_wall_polylines_meet_at_the_junction(method: ExtractionMethod, bound: float, junction_bound: float) -> None:
    # the medial axis of a T band forks about a band half-width (here ~2 cells) inside the
    # stem, so the paper's junction is only that close; the refined one meets the true point
    prob = walls(SPEC, T_WALLS, 0.15)
    fences = extract_obstacles(prob, SPEC, ExtractionParams(method=method))
    assert fences.n_contours == 3
    ends = np.vstack([fences.coords[[fences.offsets[k], fences.offsets[k + 1] - 1]] for k in range(3)])
    junction = np.array([4.52, 6.04])
    at_junction = ends[np.hypot(*(ends - junction).T) <= 3 * RES]
    assert at_junction.shape[0] == 3  # one end of each polyline
    assert np.all(at_junction == at_junction[0])  # they meet in one shared vertex
    assert np.hypot(*(at_junction[0] - junction)) <= junction_bound * RES
    assert error_cells(fences, T_WALLS).max() <= bound


@pytest.mark.parametrize(("method", "bound", "corner_bound"), [("paper", 1.0, 3.0), ("refined", 0.5, 1.5)])
def test_l_wall_is_one_polyline_through_the_corner(method: ExtractionMethod, bound: float, corner_bound: float) -> None:
    # the medial axis cuts the outer corner of an L band (by about a half-width for `paper`;
    # `refined` keeps its vertices on the walls but does not re-fit the corner point itself)
    prob = walls(SPEC, L_WALLS, 0.15)
    fences = extract_obstacles(prob, SPEC, ExtractionParams(method=method))
    assert fences.n_contours == 1
    assert error_cells(fences, L_WALLS).max() <= bound
    corner = np.array([7.53, 6.04])
    assert np.hypot(*(fences.coords - corner).T).min() <= corner_bound * RES


def test_pillar_outline_is_a_closed_polyline() -> None:
    spec = GridSpec(-5.0, -5.0, RES, 100, 100)
    rows, cols = np.indices(spec.shape)
    xy = spec.cell_centres(rows.ravel(), cols.ravel())
    centre, radius = np.array([0.33, -0.21]), 2.03
    d = np.abs(np.hypot(*(xy - centre).T) - radius)
    prob = (0.5 + AMPLITUDE * np.exp(-(d**2) / (2 * 0.12**2))).reshape(spec.shape)
    methods: tuple[tuple[ExtractionMethod, float], ...] = (("paper", 1.0), ("refined", 0.5))
    for method, bound in methods:
        fences = extract_obstacles(prob, spec, ExtractionParams(method=method))
        assert fences.n_contours == 1
        assert np.array_equal(fences.coords[0], fences.coords[-1])
        err = np.abs(np.hypot(*(fences.coords - centre).T) - radius) / RES
        assert err.max() <= bound
        assert fences.n_vertices >= 8


def test_single_occupied_cell_is_a_short_segment_unless_too_short() -> None:
    prob = np.full((10, 10), 0.5)
    prob[4, 6] = 0.9
    spec = GridSpec(0.0, 0.0, 1.0, 10, 10)
    fences = extract_obstacles(prob, spec, ExtractionParams())
    assert fences.n_contours == 1
    # the blob's centre (6.5, 4.5), widened along x to the default tolerance (half a cell)
    assert np.array_equal(fences.coords, [[6.25, 4.5], [6.75, 4.5]])
    assert np.allclose(fences.sigma_m, 0.5)  # half a cell: the band is one cell wide
    assert np.allclose(fences.existence, 0.8)
    wide = extract_obstacles(prob, spec, ExtractionParams(simplify_tolerance_m=2.0))
    assert np.array_equal(wide.coords, [[5.5, 4.5], [7.5, 4.5]])
    assert extract_obstacles(prob, spec, ExtractionParams(min_obstacle_length_m=0.6)).n_contours == 0


def test_threshold_above_the_grid_gives_no_obstacles_and_ids_follow_first_id() -> None:
    prob = walls(SPEC, STRAIGHT + STEEP, 0.15)
    assert extract_obstacles(prob, SPEC, ExtractionParams(p_occupied=0.96)).n_contours == 0
    fences = extract_obstacles(prob, SPEC, ExtractionParams(), first_id=7)
    assert fences.contour_id.tolist() == list(range(7, 7 + fences.n_contours))


@settings(max_examples=12, deadline=None)
@given(
    angle=st.floats(0.0, math.pi),
    offset=st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5)),
    sigma_cells=st.floats(0.9, 2.5),
)
def test_random_walls_refined_within_half_a_cell(angle: float, offset: tuple[float, float], sigma_cells: float) -> None:
    spec = GridSpec(0.0, 0.0, RES, 70, 70)
    centre = np.array([3.5 + offset[0] * RES, 3.5 + offset[1] * RES])
    half = 2.2 * np.array([math.cos(angle), math.sin(angle)])
    segments: list[Segment] = [(tuple(centre - half), tuple(centre + half))]
    prob = walls(spec, segments, sigma_cells * RES)
    fences = extract_obstacles(prob, spec, ExtractionParams(simplify_tolerance_m=0.0))
    assert fences.n_contours == 1
    assert error_cells(fences, segments).max() <= 0.5
    assert np.median(fences.sigma_m) == pytest.approx(sigma_cells * RES, rel=0.06)


@pytest.mark.parametrize("method", ["paper", "refined"])
def test_diagonal_band_two_cells_thick_keeps_its_length(method: ExtractionMethod) -> None:
    # Hypothesis found this wall (136 deg, sigma 1.1 cells): plain Zhang-Suen thinned the
    # 4.4 m band to 3 pixels, so the refined sigma came out 39 % too large
    spec = GridSpec(0.0, 0.0, RES, 70, 70)
    centre = np.array([3.5, 3.5])
    half = 2.2 * np.array([math.cos(2.375), math.sin(2.375)])
    segments: list[Segment] = [(tuple(centre - half), tuple(centre + half))]
    sigma = 1.109375 * RES
    skeleton = thin(walls(spec, segments, sigma) > 0.7)
    assert skeleton.sum() >= 25  # about 4.4 m / (0.1 m * sqrt 2) pixels along the diagonal
    fences = extract_obstacles(
        walls(spec, segments, sigma), spec, ExtractionParams(method=method, simplify_tolerance_m=0.0)
    )
    assert fences.n_contours == 1
    assert error_cells(fences, segments).max() <= (0.5 if method == "refined" else 1.0)
    length = float(np.hypot(*np.diff(fences.coords, axis=0).T).sum())
    assert length > 3.5
    if method == "refined":
        assert np.median(fences.sigma_m) == pytest.approx(sigma, rel=0.06)
