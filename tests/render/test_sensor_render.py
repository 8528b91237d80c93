"""Pictures of sensor readings: orientation (+y up), colours, Fences overlay, PNG encoding."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from fencesctl.core import Contour, ContourClass, ContourKind, Fences, GridSpec, LaserScanReading, OutputError
from fencesctl.render.sensor import (
    CYAN,
    RED,
    YELLOW,
    add_axes,
    draw_fences,
    encode_png,
    existence_image,
    field_image,
    reading_picture,
    view_grid,
)
from fencesctl.sensors import LidarModel, LidarParams

GRID = GridSpec(origin_x_m=0.0, origin_y_m=0.0, resolution_m=0.1, rows=40, cols=60)


def pixel(grid: GridSpec, x: float, y: float) -> tuple[int, int]:
    """(row, col) of the picture pixel showing point (x, y), +y up."""
    r, c = grid.cell_of([[x, y]])[0]
    return grid.rows - 1 - int(r), int(c)


def test_existence_image_colours_and_orientation() -> None:
    free = np.zeros(GRID.shape)
    obstacle = np.zeros(GRID.shape)
    free[30, 10] = 1.0  # grid row 30 = y 3.0..3.1 m: upper part of the picture
    obstacle[5, 50] = 1.0
    img = existence_image(free, obstacle)
    assert img.shape == (40, 60, 3)
    assert img.dtype == np.uint8
    top = img[pixel(GRID, 1.05, 3.05)]
    assert top[2] == 255
    assert top[0] < 50
    bottom = img[pixel(GRID, 5.05, 0.55)]
    assert bottom[0] == 255
    assert bottom[2] < 50
    assert pixel(GRID, 1.05, 3.05)[0] < pixel(GRID, 5.05, 0.55)[0]


def test_field_image_of_a_lidar_scan_is_blue_inside_and_dark_outside() -> None:
    rd = LaserScanReading(0, "l", -math.pi / 4, math.pi / 40, 0.1, 5.0, np.full(21, 3.0))
    grid = GridSpec(-1.0, -4.0, 0.05, 160, 120)
    img = field_image(LidarModel(LidarParams(min_object_width_m=None)), rd, grid)
    inside = img[pixel(grid, 1.5, 0.0)]
    outside = img[pixel(grid, -0.5, 0.0)]
    assert inside[2] > outside[2] + 100
    on_hit = img[pixel(grid, 3.0, 0.0)]
    assert on_hit[0] > 150  # the obstacle certainty peaks at the hit


def test_draw_fences_fills_polygons_and_draws_lines_and_vertices() -> None:
    square = Contour([[1, 1], [3, 1], [3, 3], [1, 3]], ContourKind.POLYGON, ContourClass.FREE_SPACE)
    line = Contour([[4, 0.5], [4, 3.5]], ContourKind.POLYLINE, ContourClass.OBSTACLE, sigma_m=0.2)
    f = Fences.from_contours([square, line])
    base = np.zeros((*GRID.shape, 3), dtype=np.uint8)
    img = draw_fences(base, f, GRID, fill_alpha=1.0)
    assert not base.any()  # input untouched
    assert tuple(img[pixel(GRID, 2.0, 2.0)]) == CYAN
    assert tuple(img[pixel(GRID, 4.0, 2.0)]) == RED
    assert tuple(img[pixel(GRID, 4.15, 2.0)]) == RED  # 2 sigma = 0.4 m wide
    assert tuple(img[pixel(GRID, 1.0, 1.0)]) == YELLOW
    assert tuple(img[pixel(GRID, 0.5, 2.0)]) == (0, 0, 0)
    with pytest.raises(OutputError, match="picture of shape"):
        draw_fences(np.zeros((5, 5, 3), np.uint8), f, GRID)


def test_axes_png_and_full_picture() -> None:
    img = add_axes(np.zeros((*GRID.shape, 3), np.uint8), GRID, title="t")
    assert img.shape == (40 + 68, 60 + 80, 3)
    rd = LaserScanReading(0, "l", -1.4, 2.8 / 160, 0.1, 20.0, np.linspace(5, 15, 161))
    pic = reading_picture(LidarModel(LidarParams(min_object_width_m=None)), rd, resolution_m=0.2)
    png = encode_png(pic)
    decoded = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    assert decoded is not None
    back = decoded[..., ::-1]
    assert np.array_equal(back, pic)
    with pytest.raises(OutputError):
        encode_png(np.zeros((4, 4), np.uint8))


def test_view_grid_covers_points() -> None:
    g = view_grid([[0, 0], [10, 5]], resolution_m=0.5)
    x0, x1, y0, y1 = g.extent_m
    assert x0 <= 0
    assert x1 >= 10
    assert y0 <= 0
    assert y1 >= 5
    assert g.resolution_m == 0.5
    assert max(view_grid([[0, 0], [10, 5]], max_side_px=200).shape) <= 202
