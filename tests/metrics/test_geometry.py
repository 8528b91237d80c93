"""Tests of fencesctl.metrics.geometry: Fences/truth -> shapely, path sampling and distances."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from fencesctl.core.fences import Contour, ContourClass, ContourKind, Fences
from fencesctl.core.truth import PolygonSet
from fencesctl.metrics.geometry import (
    PathSamples,
    free_space_geometry,
    free_space_polygons,
    line_samples,
    obstacle_samples,
    path_distance,
    polygon_set_geometry,
    weighted_mean,
)


def box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64)


def free(coords: np.ndarray, contour_id: int | None = None, parent_id: int = -1) -> Contour:
    return Contour(coords, ContourKind.POLYGON, ContourClass.FREE_SPACE, contour_id=contour_id, parent_id=parent_id)


def test_free_space_with_hole_and_island_has_the_enclosed_area() -> None:
    fences = Fences.from_contours(
        [
            free(box(0, 0, 10, 10), contour_id=7),
            free(box(2, 2, 6, 6)[::-1], contour_id=3, parent_id=7),  # hole, opposite orientation
            free(box(3, 3, 4, 4), contour_id=9),  # island inside the hole
            Contour(box(20, 20, 30, 30), ContourKind.POLYGON, ContourClass.OBSTACLE, contour_id=1),  # not free
        ]
    )
    polygons = free_space_polygons(fences)
    assert polygons.size == 2
    assert sorted(shapely.area(polygons).tolist()) == pytest.approx([1.0, 100.0 - 16.0])
    assert shapely.area(free_space_geometry(fences)) == pytest.approx(100.0 - 16.0 + 1.0)
    assert not shapely.contains_xy(free_space_geometry(fences), 5.0, 5.0)
    assert shapely.contains_xy(free_space_geometry(fences), 3.5, 3.5)


def test_free_space_of_a_set_without_polygons_is_empty() -> None:
    line = Contour([[0, 0], [1, 0]], ContourKind.POLYLINE, ContourClass.OBSTACLE)
    assert free_space_polygons(Fences.from_contours([line])).size == 0
    assert shapely.area(free_space_geometry(Fences.empty())) == 0.0


def test_self_intersecting_free_polygon_is_repaired_to_its_enclosed_area() -> None:
    bowtie = np.array([[0, 0], [2, 2], [2, 0], [0, 2]], dtype=np.float64)  # two triangles of area 1
    geometry = free_space_geometry(Fences.from_contours([free(bowtie)]))
    assert shapely.is_valid(geometry)
    assert shapely.area(geometry) == pytest.approx(2.0)


def test_polygon_set_geometry_cuts_holes() -> None:
    truth = PolygonSet.from_rings([[box(0, 0, 4, 4), box(1, 1, 2, 3)], [box(10, 0, 11, 1)]])
    assert shapely.area(polygon_set_geometry(truth)) == pytest.approx(16.0 - 2.0 + 1.0)
    assert shapely.area(polygon_set_geometry(PolygonSet.from_rings([]))) == 0.0


def test_obstacle_samples_cover_each_contour_with_interpolated_sigma() -> None:
    fences = Fences.from_contours(
        [
            Contour([[0, 0], [1, 0], [1, 2]], ContourKind.POLYLINE, ContourClass.OBSTACLE, sigma_m=[0.0, 0.3, 0.9]),
            Contour(box(5, 5, 6, 6), ContourKind.POLYGON, ContourClass.OBSTACLE, sigma_m=0.1),
            free(box(-9, -9, 9, 9)),
        ]
    )
    samples = obstacle_samples(fences, 0.07)
    assert samples.length_m == pytest.approx(3.0 + 4.0)
    # path order: every sample's successor is at most one step away
    has_next = samples.next_index >= 0
    gaps = np.hypot(*(samples.points[samples.next_index[has_next]] - samples.points[has_next]).T)
    assert gaps.max() <= 0.07 + 1e-12
    # the polyline has one start and one end, the closed outline none
    assert np.count_nonzero(samples.next_index < 0) == 1
    assert np.count_nonzero(samples.prev_index < 0) == 1
    on_first_leg = (samples.points[:, 1] == 0.0) & (samples.points[:, 0] <= 1.0)
    assert samples.sigma_m[on_first_leg] == pytest.approx(0.3 * samples.points[on_first_leg, 0])
    on_square = samples.points[:, 0] >= 5.0
    assert samples.sigma_m[on_square] == pytest.approx(0.1)
    assert obstacle_samples(Fences.empty(), 0.1).size == 0


def test_line_samples_of_lines_in_a_collection() -> None:
    lines = shapely.GeometryCollection(
        [shapely.MultiLineString([[(0, 0), (3, 0)], [(0, 1), (0, 2), (1, 2)]]), shapely.Point(5, 5)]
    )
    samples = line_samples(lines, 0.1)
    assert samples.length_m == pytest.approx(5.0)
    assert np.count_nonzero(samples.next_index < 0) == 2
    assert line_samples(shapely.Point(0, 0), 0.1).size == 0
    with pytest.raises(ValueError, match="step_m"):
        line_samples(lines, 0.0)


def test_path_distance_is_the_distance_to_the_pieces_not_to_the_samples() -> None:
    # one long piece sampled only at its ends
    path = line_samples(shapely.LineString([(0, 0), (10, 0)]), 100.0)
    assert path.size == 2
    distance, nearest = path_distance(np.array([[5.0, 0.5], [-3.0, 4.0]]), path)
    assert distance == pytest.approx([0.5, 5.0])
    assert nearest.shape == (2, 2)
    nowhere, _ = path_distance(np.zeros((3, 2)), PathSamples.empty())
    assert np.all(np.isinf(nowhere))


coordinate = st.floats(-5.0, 5.0, allow_nan=False)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.tuples(coordinate, coordinate), min_size=2, max_size=8),
    st.lists(st.tuples(coordinate, coordinate), min_size=1, max_size=20),
    st.floats(0.05, 2.0),
)
def test_path_distance_is_the_exact_distance_to_the_line(
    vertices: list[tuple[float, float]], queries: list[tuple[float, float]], step_m: float
) -> None:
    line = shapely.LineString(vertices)
    assume(line.length > 1e-6)
    path = line_samples(line, step_m)
    q = np.array(queries, dtype=np.float64)
    distance, _ = path_distance(q, path)
    exact = shapely.distance(shapely.points(q), line)
    to_samples = np.hypot(*(q[:, None, :] - path.points[None, :, :]).transpose(2, 0, 1)).min(axis=1)
    assert distance == pytest.approx(exact, abs=1e-9)
    assert np.all(distance <= to_samples + 1e-9)
    assert path.length_m == pytest.approx(line.length)


def test_weighted_mean_falls_back_to_plain_mean_for_zero_weights() -> None:
    assert weighted_mean(np.array([1.0, 3.0]), np.array([3.0, 1.0])) == pytest.approx(1.5)
    assert weighted_mean(np.array([1.0, 3.0]), np.zeros(2)) == pytest.approx(2.0)
    assert np.isnan(weighted_mean(np.zeros(0), np.zeros(0)))
    assert PathSamples.empty().length_m == 0.0
