"""Fig. 9 picture of a grid with fused Fences: orientation, grey levels, overlay colours."""

import numpy as np
import pytest

from fencesctl.core.errors import OutputError
from fencesctl.core.fences import Contour, ContourClass, ContourKind, Fences, Label
from fencesctl.core.grid import GridSpec
from fencesctl.render.grid import CYAN, RED, UNKNOWN_GREY, YELLOW, nice_length_m, picture_pixels, render_grid

SPEC = GridSpec(0.0, 0.0, 0.5, 8, 10)


def test_grey_levels_and_plus_y_up() -> None:
    prob = np.full(SPEC.shape, 0.5)
    prob[0, 0] = 0.0  # bottom-left cell: white
    prob[7, 9] = 1.0  # top-right cell: black
    observed = np.ones(SPEC.shape, dtype=bool)
    observed[0, 9] = False
    prob[0, 9] = 0.0  # unobserved: grey although free
    image = render_grid(prob, SPEC, observed=observed, scale=3, scale_bar=False)
    assert image.shape == (24, 30, 3)
    assert image.dtype == np.uint8
    assert np.all(image[21:24, 0:3] == 255)  # row 0 is drawn at the bottom
    assert np.all(image[0:3, 27:30] == 0)
    assert np.all(image[21:24, 27:30] == UNKNOWN_GREY)
    assert np.all(image[9:12, 9:12] == 128)


def test_fences_are_drawn_where_they_are() -> None:
    prob = np.full(SPEC.shape, 0.5)
    free = Contour(
        [[1.0, 1.0], [3.0, 1.0], [3.0, 3.0], [1.0, 3.0]],
        ContourKind.POLYGON,
        ContourClass.FREE_SPACE,
        label=Label.FIELD_OF_VIEW,
    )
    wall = Contour([[0.5, 3.5], [4.5, 3.5]], ContourKind.POLYLINE, ContourClass.OBSTACLE, sigma_m=0.25)
    fences = Fences.from_contours([free, wall], source="fused")
    k = 10
    image = render_grid(prob, SPEC, fences, scale=k, scale_bar=False, vertex_radius_px=2)
    # inside the free square: grey blended towards cyan
    inside = picture_pixels(SPEC, k, [[2.0, 2.0]])[0].round().astype(int)
    pixel = image[inside[1], inside[0]].astype(int)
    assert pixel[0] < 128
    assert pixel[1] > 128
    assert pixel[2] > 128
    # on the wall, away from its vertices: red, about 2 sigma = 0.5 m = 10 px wide
    centre = picture_pixels(SPEC, k, [[2.5, 3.5]])[0].round().astype(int)
    assert tuple(image[centre[1], centre[0]]) == RED
    column = image[:, centre[0]]
    red_rows = np.flatnonzero(np.all(column == RED, axis=1))
    assert 8 <= red_rows.size <= 12
    # vertices: yellow dots
    corner = picture_pixels(SPEC, k, [[3.0, 1.0]])[0].round().astype(int)
    assert tuple(image[corner[1], corner[0]]) == YELLOW
    # a cell far from everything keeps its grey
    far = picture_pixels(SPEC, k, [[4.6, 0.4]])[0].round().astype(int)
    assert tuple(image[far[1], far[0]]) == (128, 128, 128)
    assert CYAN[0] == 0


def test_free_island_inside_a_hole_is_filled() -> None:
    spec = GridSpec(0.0, 0.0, 1.0, 20, 20)
    outer = Contour([[1, 1], [19, 1], [19, 19], [1, 19]], ContourKind.POLYGON, ContourClass.FREE_SPACE, contour_id=0)
    hole = Contour(
        [[5, 5], [15, 5], [15, 15], [5, 15]], ContourKind.POLYGON, ContourClass.FREE_SPACE, contour_id=1, parent_id=0
    )
    island = Contour([[8, 8], [12, 8], [12, 12], [8, 12]], ContourKind.POLYGON, ContourClass.FREE_SPACE, contour_id=2)
    fences = Fences.from_contours([outer, hole, island])
    image = render_grid(np.full(spec.shape, 0.5), spec, fences, scale=4, scale_bar=False, vertex_radius_px=0)

    def tinted(x: float, y: float) -> bool:
        px = picture_pixels(spec, 4, [[x, y]])[0].round().astype(int)
        return bool(image[px[1], px[0], 0] < 128)

    assert tinted(3.0, 3.0)  # outer ring
    assert not tinted(6.5, 6.5)  # the hole
    assert tinted(10.0, 10.0)  # the island inside the hole


def test_scale_bar_and_automatic_scale() -> None:
    spec = GridSpec(0.0, 0.0, 0.1, 100, 300)
    image = render_grid(np.full(spec.shape, 0.5), spec)
    assert image.shape == (600, 1800, 3)  # largest integer scale with the long side <= 2048
    bottom_left = image[-30:, :400]
    assert np.any(np.all(bottom_left == 255, axis=2))  # the white bar
    assert nice_length_m(7.3) == 5.0
    assert nice_length_m(0.31) == pytest.approx(0.2)
    assert nice_length_m(1.0) == 1.0


def test_large_grid_renders_at_one_pixel_per_cell() -> None:
    spec = GridSpec(0.0, 0.0, 0.05, 2000, 2000)
    prob = np.random.default_rng(0).random(spec.shape)
    wall = Contour([[10.0, 10.0], [90.0, 80.0]], ContourKind.POLYLINE, ContourClass.OBSTACLE, sigma_m=0.2)
    image = render_grid(prob, spec, Fences.from_contours([wall]))
    assert image.shape == (2000, 2000, 3)


def test_bad_arguments_raise_output_error() -> None:
    with pytest.raises(OutputError, match="shape"):
        render_grid(np.zeros((3, 3)), SPEC)
    with pytest.raises(OutputError, match="scale"):
        render_grid(np.zeros(SPEC.shape), SPEC, scale=0)
    with pytest.raises(OutputError, match="pixels"):
        render_grid(np.zeros(SPEC.shape), SPEC, scale=5000)
