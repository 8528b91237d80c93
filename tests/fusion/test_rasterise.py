from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from fencesctl.core import Contour, ContourClass, ContourKind, Fences, GridSpec, Label
from fencesctl.fusion.logodds import expit
from fencesctl.fusion.params import FusionParams
from fencesctl.fusion.rasterise import band_probability, free_certainty, lattice_window, rasterise, rasterise_into

RES = 0.1


def free_polygon(coords: object, existence: object = 0.6, contour_id: int = 0, parent_id: int = -1) -> Contour:
    return Contour(
        np.asarray(coords, dtype=float),
        ContourKind.POLYGON,
        ContourClass.FREE_SPACE,
        existence=existence,  # type: ignore[arg-type]
        label=Label.FIELD_OF_VIEW,
        contour_id=contour_id,
        parent_id=parent_id,
    )


def wall(coords: object, sigma_m: object = 0.2, existence: object = 0.8, contour_id: int = 1) -> Contour:
    return Contour(
        np.asarray(coords, dtype=float),
        ContourKind.POLYLINE,
        ContourClass.OBSTACLE,
        sigma_m=sigma_m,  # type: ignore[arg-type]
        existence=existence,  # type: ignore[arg-type]
        contour_id=contour_id,
    )


def grid(x0: float = -1.0, y0: float = -1.0, rows: int = 80, cols: int = 80) -> GridSpec:
    return GridSpec(x0, y0, RES, rows, cols)


def value_at(array: np.ndarray, spec: GridSpec, x: float, y: float) -> float:
    (row, col), *_ = spec.cell_of([[x, y]])
    return float(array[row, col])


def test_free_polygon_cells_get_the_free_probability() -> None:
    c = 0.6
    fences = Fences.from_contours([free_polygon([[0.02, 0.02], [4.02, 0.02], [4.02, 3.02], [0.02, 3.02]], c)])
    spec = grid(rows=60, cols=70)
    logodds, observed = rasterise_into(fences, spec)
    p = expit(logodds)
    centres = spec.cell_centres(*np.nonzero(np.ones(spec.shape, dtype=bool)))
    inside = ((centres[:, 0] > 0.15) & (centres[:, 0] < 3.9) & (centres[:, 1] > 0.15) & (centres[:, 1] < 2.9)).reshape(
        spec.shape
    )
    # default evidence model: P = 0.5 - (0.5 - miss_p) c with OctoMap's miss_p = 0.4
    np.testing.assert_allclose(p[inside], 0.5 - 0.1 * c, atol=1e-6)
    outside = ~(
        (centres[:, 0] > -0.15) & (centres[:, 0] < 4.2) & (centres[:, 1] > -0.15) & (centres[:, 1] < 3.2)
    ).reshape(spec.shape)
    assert not observed[outside].any()
    assert np.all(logodds[outside] == 0.0)
    assert observed[inside].all()


def test_band_follows_the_gaussian_across_the_polyline() -> None:
    c, sigma = 0.8, 0.2
    y_wall = 2.05  # a row of cell centres
    fences = Fences.from_contours([wall([[0.05, y_wall], [3.05, y_wall]], sigma, c)])
    spec = grid()
    p, reach = band_probability(fences, spec)
    x = 1.55
    assert value_at(p, spec, x, y_wall) == pytest.approx(0.5 + 0.5 * c, abs=1e-9)
    assert value_at(p, spec, x, y_wall + sigma) == pytest.approx(0.5 + 0.5 * c * math.exp(-0.5), abs=1e-9)
    assert value_at(p, spec, x, y_wall - 2 * sigma) == pytest.approx(0.5 + 0.5 * c * math.exp(-2.0), abs=1e-9)
    assert value_at(reach, spec, x, y_wall + 2.5 * sigma) == 1.0
    assert value_at(reach, spec, x, y_wall + 3.6 * sigma) == 0.0
    assert value_at(p, spec, x, y_wall + 3.6 * sigma) == 0.5
    # beyond the end the distance is measured to the end point
    d = math.hypot(0.2, 0.2)
    expected = 0.5 + 0.5 * c * math.exp(-(d**2) / (2 * sigma**2))
    assert value_at(p, spec, 3.25, y_wall + 0.2) == pytest.approx(expected, abs=1e-9)


def test_band_interpolates_certainty_and_sigma_along_the_polyline() -> None:
    y_wall = 2.05
    fences = Fences.from_contours([wall([[0.05, y_wall], [2.05, y_wall]], sigma_m=[0.1, 0.3], existence=[0.2, 1.0])])
    spec = grid()
    p, _ = band_probability(fences, spec)
    # at x = 1.05 (half way) c = 0.6 and sigma = 0.2
    assert value_at(p, spec, 1.05, y_wall) == pytest.approx(0.8, abs=1e-9)
    assert value_at(p, spec, 1.05, y_wall + 0.2) == pytest.approx(0.5 + 0.3 * math.exp(-0.5), abs=1e-9)


def test_sigma_below_half_a_cell_is_raised_to_half_a_cell() -> None:
    c = 1.0
    y_wall = 2.05
    fences = Fences.from_contours([wall([[0.05, y_wall], [3.05, y_wall]], 0.0, c)])
    spec = grid()
    p, reach = band_probability(fences, spec)
    # sigma = 0.05 m: one cell away d = 2 sigma, two cells away beyond the 3-sigma cutoff
    assert value_at(p, spec, 1.55, y_wall + RES) == pytest.approx(0.5 + 0.5 * c * math.exp(-2.0), abs=1e-9)
    assert value_at(reach, spec, 1.55, y_wall + 2 * RES) == 0.0


def test_occupied_evidence_wins_over_free_inside_one_reading() -> None:
    c_free, c_obs, sigma = 0.6, 0.8, 0.1
    fences = Fences.from_contours(
        [
            free_polygon([[0.02, 0.02], [4.02, 0.02], [4.02, 3.02], [0.02, 3.02]], c_free),
            wall([[0.05, 1.55], [3.95, 1.55]], sigma, c_obs),
        ]
    )
    spec = grid(rows=60, cols=70)
    p = expit(rasterise_into(fences, spec)[0])
    # default evidence model: band P = 0.5 + (hit_p - 0.5) s with hit_p = 0.9, free P = 0.5 - 0.1 c
    assert value_at(p, spec, 2.0, 1.55) == pytest.approx(0.5 + 0.4 * c_obs, abs=1e-6)
    assert value_at(p, spec, 2.0, 1.55 + 2 * sigma) == pytest.approx(0.5 + 0.4 * c_obs * math.exp(-2), abs=1e-6)
    assert value_at(p, spec, 2.0, 1.55 + 5 * sigma) == pytest.approx(0.5 - 0.1 * c_free, abs=1e-6)
    # the paper's band (hit_p = 1, miss_p = 0) gives P = 0.5 +/- 0.5 c
    paper = expit(rasterise_into(fences, spec, FusionParams(hit_p=1.0, miss_p=0.0))[0])
    assert value_at(paper, spec, 2.0, 1.55) == pytest.approx(0.5 + 0.5 * c_obs, abs=1e-6)
    assert value_at(paper, spec, 2.0, 1.55 + 5 * sigma) == pytest.approx(0.5 - 0.5 * c_free, abs=1e-6)


def fan(n_beams: int, range_m: np.ndarray, fov_rad: float, c0: float, range_max_m: float) -> Fences:
    angle = np.linspace(-fov_rad / 2, fov_rad / 2, n_beams)
    ends = np.column_stack([range_m * np.cos(angle), range_m * np.sin(angle)])
    hit = range_m < range_max_m
    existence = np.where(hit, c0 * (1 - range_m / range_max_m), 0.0)
    return Fences.from_contours(
        [
            free_polygon(
                np.vstack([[0.05, 0.05], ends + 0.05]),
                existence=np.concatenate([[c0], existence]),
            )
        ]
    )


def test_no_return_beams_still_clear_free_space() -> None:
    c0, r_max = 0.7, 4.0
    fences = fan(61, np.full(61, r_max), math.radians(60), c0, r_max)
    assert np.all(fences.existence[1:] == 0.0)
    spec = grid(-1.0, -3.0, 60, 60)
    p = expit(rasterise_into(fences, spec)[0])
    # along the centre beam the free certainty falls linearly from c0 at the sensor to 0
    for x in (0.55, 1.05, 2.05, 3.05):
        assert value_at(p, spec, x, 0.05) == pytest.approx(0.5 - 0.1 * c0 * (1 - (x - 0.05) / r_max), abs=0.002)
    assert value_at(p, spec, 2.05, 0.05) < 0.5


def test_hole_is_not_free() -> None:
    fences = Fences.from_contours(
        [
            free_polygon([[0.02, 0.02], [4.02, 0.02], [4.02, 4.02], [0.02, 4.02]], 0.6, contour_id=0),
            free_polygon([[1.52, 1.52], [2.52, 1.52], [2.52, 2.52], [1.52, 2.52]], 0.6, contour_id=1, parent_id=0),
        ]
    )
    spec = grid()
    certainty, mask = free_certainty(fences, spec)
    assert value_at(mask, spec, 2.0, 2.0) == 0.0
    assert value_at(certainty, spec, 2.0, 2.0) == 0.0
    assert value_at(mask, spec, 1.0, 2.0) == 1.0
    assert value_at(certainty, spec, 1.0, 2.0) == pytest.approx(0.6)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.tuples(st.floats(0.0, 6.0), st.floats(0.0, 6.0)), min_size=3, max_size=3),
    st.lists(st.floats(0.0, 1.0), min_size=3, max_size=3),
)
def test_affine_certainty_is_reproduced_inside_a_triangle(
    points: list[tuple[float, float]], values: list[float]
) -> None:
    tri = np.array(points)
    (ax, ay), (bx, by) = tri[1] - tri[0], tri[2] - tri[0]
    area = 0.5 * abs(ax * by - ay * bx)
    if area < 0.5:
        return
    fences = Fences.from_contours([free_polygon(tri, np.array(values))])
    spec = grid(-0.5, -0.5, 70, 70)
    certainty, mask = free_certainty(fences, spec)
    rows, cols = np.nonzero(mask)
    centres = spec.cell_centres(rows, cols)
    inside = shapely.contains_xy(shapely.Polygon(tri), centres[:, 0], centres[:, 1])
    # barycentric (affine) value at each centre
    m = np.column_stack([tri, np.ones(3)])
    coef = np.linalg.solve(m, np.array(values))
    expected = centres @ coef[:2] + coef[2]
    np.testing.assert_allclose(certainty[rows, cols][inside], expected[inside], atol=1e-9)
    # and every filled cell stays within the vertex values
    assert certainty[mask].min() >= min(values) - 1e-12
    assert certainty[mask].max() <= max(values) + 1e-12


def test_empty_set_gives_nothing() -> None:
    assert rasterise(Fences.empty(), RES) is None
    logodds, observed = rasterise_into(Fences.empty(), grid())
    assert not observed.any()
    assert np.all(logodds == 0.0)


def test_patch_window_is_on_the_lattice_and_holds_the_whole_band() -> None:
    params = FusionParams()
    fences = Fences.from_contours([wall([[10.03, -3.01], [12.47, -2.2]], 0.3, 0.5)])
    patch = rasterise(fences, RES, params)
    assert patch is not None
    assert patch.spec.origin_x_m == pytest.approx(patch.col0 * RES)
    assert patch.spec.origin_y_m == pytest.approx(patch.row0 * RES)
    assert patch.observed.any()
    border = np.concatenate([patch.observed[0], patch.observed[-1], patch.observed[:, 0], patch.observed[:, -1]])
    assert not border.any()
    window = lattice_window(fences, RES, params)
    assert window is not None
    assert window[2] == patch.spec
    assert patch.cells_observed == int(patch.observed.sum())


def lobe(viewpoint: tuple[float, float, float] | None, c0: float = 0.7, r_b: float = 4.0) -> Fences:
    """An ultrasonic-like lobe along +x: apex at the sensor (c0), boundary ``r_b cos(6 phi)`` at the threshold (0).

    Like a real field of view the boundary closes at the sensor at +/-15 deg, so every row that
    crosses the lobe away from the axis crosses the zero-certainty boundary twice.
    """
    phi = np.radians(np.linspace(-15.0, 15.0, 31))[1:-1]
    r = r_b * np.cos(6.0 * phi)
    ring = np.vstack([[0.0, 0.0], np.column_stack([r * np.cos(phi), r * np.sin(phi)])])
    ex = np.concatenate([[c0], np.zeros(phi.size)])
    return Fences.from_contours([free_polygon(ring + 0.05, ex)], viewpoint=viewpoint)


def test_a_fan_is_interpolated_along_the_sensors_rays() -> None:
    c0, r_b = 0.7, 4.0
    spec = grid(-1.0, -2.0, 40, 60)
    certainty, mask = free_certainty(lobe((0.05, 0.05, 0.0), c0, r_b), spec)
    # along the axis (a boundary vertex at r_b): c0 (1 - rho / r_b)
    for x in (0.55, 1.05, 2.05, 3.05):
        assert value_at(certainty, spec, x, 0.05) == pytest.approx(c0 * (1.0 - (x - 0.05) / r_b), abs=1e-9)
    # off the axis the ray meets a boundary chord: the value by hand for the cell at 7 deg, 2 m
    phi = math.radians(7.0)
    (row, col), *_ = spec.cell_of([[0.05 + 2.0 * math.cos(phi), 0.05 + 2.0 * math.sin(phi)]])
    cx, cy = spec.cell_centres(np.array([row]), np.array([col]))[0]
    rho, theta = math.hypot(cx - 0.05, cy - 0.05), math.atan2(cy - 0.05, cx - 0.05)
    k = math.floor(math.degrees(theta))  # boundary vertices every degree
    a0, a1 = math.radians(k), math.radians(k + 1)
    p0 = r_b * math.cos(6 * a0) * np.array([math.cos(a0), math.sin(a0)])
    p1 = r_b * math.cos(6 * a1) * np.array([math.cos(a1), math.sin(a1)])
    u = np.array([math.cos(theta), math.sin(theta)])
    rho_b = np.linalg.solve(np.column_stack([u, p0 - p1]), p0)[0]
    assert certainty[row, col] == pytest.approx(c0 * (1.0 - rho / rho_b), abs=1e-9)
    # without a viewpoint each row is interpolated between its two boundary crossings
    # (certainty 0): off the axis the lobe would carry almost no free certainty
    rows, row_mask = free_certainty(lobe(None, c0, r_b), spec)
    assert value_at(certainty, spec, 1.55, 0.2) > 0.3
    assert value_at(rows, spec, 1.55, 0.2) < 0.1 * value_at(certainty, spec, 1.55, 0.2)
    np.testing.assert_array_equal(mask, row_mask)


def test_a_lidar_sector_is_exact_along_each_beam() -> None:
    from fencesctl.core.readings import LaserScanReading
    from fencesctl.sensors.lidar import LidarModel, LidarParams

    r = np.full(41, 8.0)
    r[10:20] = 5.0
    rd = LaserScanReading(0, "l", -math.radians(40), math.radians(2), 0.1, 30.0, r)
    f = LidarModel(LidarParams(vanish_range_m=20.0)).convert(rd, source="l")
    assert f.viewpoint == (0.0, 0.0, 0.0)
    spec = GridSpec(-1.0, -7.0, RES, 140, 100)
    certainty, _ = free_certainty(f, spec)
    # c = 0.7 (1 - rho / 20) along every beam; between two beams the boundary is their chord,
    # nearer than the range by at most 1 - cos(1 deg) = 1.5e-4 of it, hence the tolerance
    rows, cols = np.nonzero(certainty > 0)
    centres = spec.cell_centres(rows, cols)
    rho = np.hypot(centres[:, 0], centres[:, 1])
    inner = rho < 4.5  # well inside the polygon, away from the boundary cells the fill also takes
    expected = 0.7 * (1.0 - rho[inner] / 20.0)
    np.testing.assert_allclose(certainty[rows, cols][inner], expected, rtol=2e-4)
    assert np.max(np.abs(certainty[rows, cols][inner] - expected)) > 0  # the chord is there
