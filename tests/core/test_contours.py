"""The shared ragged-contour kernel: hand-computed values and properties against shapely."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from fencesctl.core.contours import (
    contour_lengths,
    fill_polygons,
    fill_rings,
    polygon_groups,
    ring_areas,
    segment_distance,
    segment_distance_sq,
    segment_lengths,
    segment_projection,
    segments,
    simplify_keep_mask,
    successors,
)
from fencesctl.core.errors import FencesValidationError

# a ring (unit square, counter-clockwise), a polyline of two vertices, a polyline of three
SQUARE = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
COORDS = np.array([*SQUARE, [0.0, 0.0], [3.0, 4.0], [10.0, 0.0], [10.0, 1.0], [10.0, 3.0]])
OFFSETS = np.array([0, 4, 6, 9])
CLOSED = np.array([True, False, False])

finite = st.floats(-100.0, 100.0, allow_nan=False).map(lambda v: round(v, 6))


def test_successors_close_rings_and_end_polylines() -> None:
    assert successors(OFFSETS, CLOSED).tolist() == [1, 2, 3, 0, 5, -1, 7, 8, -1]


def test_successors_of_empty_and_single_vertex_contours() -> None:
    assert successors(np.array([0, 0, 1, 2]), np.array([True, True, False])).tolist() == [0, -1]


def test_segments_list_every_piece_once_with_its_contour() -> None:
    start, end, contour = segments(OFFSETS, CLOSED)
    assert start.tolist() == [0, 1, 2, 3, 4, 6, 7]
    assert end.tolist() == [1, 2, 3, 0, 5, 7, 8]
    assert contour.tolist() == [0, 0, 0, 0, 1, 2, 2]


def test_lengths() -> None:
    assert segment_lengths(COORDS, OFFSETS, CLOSED).tolist() == [1, 1, 1, 1, 5, 0, 1, 2, 0]
    assert contour_lengths(COORDS, OFFSETS, CLOSED).tolist() == [4.0, 5.0, 3.0]


def test_ring_areas_are_signed_and_exact_far_from_the_origin() -> None:
    square = np.array(SQUARE)
    coords = np.vstack([square, square[::-1], square * 2.0 + 1e7])
    areas = ring_areas(coords, np.array([0, 4, 8, 12]))
    assert areas.tolist() == [1.0, -1.0, 4.0]


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**31), n=st.integers(3, 40))
def test_ring_areas_match_shapely(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    # angles less than pi apart around the centre: a simple, counter-clockwise star
    angle = np.linspace(0, 2 * np.pi, n, endpoint=False) + rng.uniform(0, 0.9 * 2 * np.pi / n, n)
    ring = np.column_stack([np.cos(angle), np.sin(angle)]) * rng.uniform(1, 5, (n, 1)) + rng.uniform(-100, 100, 2)
    expected = shapely.area(shapely.Polygon(ring))
    areas = ring_areas(np.vstack([ring, ring[::-1]]), np.array([0, n, 2 * n]))
    assert areas[0] == pytest.approx(expected, rel=1e-9, abs=1e-9)
    assert areas[1] == pytest.approx(-expected, rel=1e-9, abs=1e-9)


def test_segment_distance_hand_values() -> None:
    a, b = np.array([-1.0, 0.0]), np.array([1.0, 0.0])
    points = np.array([[0.0, 1.0], [3.0, 0.0], [-4.0, 4.0], [0.5, 0.0], [1.0, -2.0]])
    assert segment_distance(points, a, b).tolist() == [1.0, 2.0, 5.0, 0.0, 2.0]
    # a degenerate segment is a point
    assert segment_distance(np.array([[3.0, 4.0]]), np.zeros(2), np.zeros(2)).tolist() == [5.0]


def test_segment_distance_broadcasts_points_against_many_segments() -> None:
    q = np.array([[0.0, 0.0], [0.0, 2.0]])[:, None, :]
    a = np.array([[1.0, -1.0], [-1.0, 1.0], [5.0, 5.0]])
    b = np.array([[1.0, 1.0], [1.0, 1.0], [5.0, 5.0]])
    expected = [[1.0, 1.0, 50.0], [2.0, 1.0, 34.0]]
    assert segment_distance_sq(q, a, b).tolist() == expected


def test_collinear_lattice_points_are_exactly_on_the_segment() -> None:
    # through the reciprocal of |ab|^2, (0, 5) on (0, 0)-(0, 7) comes out 8.9e-16 off the axis
    # (5 - (35 * (1 / 49)) * 7); the cross product makes it exactly 0
    a, b = np.array([0.0, 0.0]), np.array([0.0, 7.0])
    points = np.array([[0.0, 5.0], [0.0, 3.0], [0.0, 1.0]])
    assert segment_distance(points, a, b).tolist() == [0.0, 0.0, 0.0]
    assert segment_distance(points + 1e6, a + 1e6, b + 1e6).tolist() == [0.0, 0.0, 0.0]


@settings(max_examples=200, deadline=None)
@given(p=st.tuples(finite, finite), a=st.tuples(finite, finite), b=st.tuples(finite, finite))
def test_segment_distance_matches_shapely(
    p: tuple[float, float], a: tuple[float, float], b: tuple[float, float]
) -> None:
    reference = shapely.distance(shapely.Point(p), shapely.LineString([a, b]) if a != b else shapely.Point(a))
    got = float(segment_distance(np.array([p]), np.array(a), np.array(b))[0])
    assert got == pytest.approx(reference, rel=1e-9, abs=1e-9)


def test_segment_projection_hand_values() -> None:
    a, b = np.array([0.0, 0.0]), np.array([4.0, 0.0])
    t, d2 = segment_projection(np.array([[1.0, 2.0], [-3.0, 4.0], [6.0, 0.0], [4.0, 1.0]]), a, b)
    assert t.tolist() == [0.25, 0.0, 1.0, 1.0]
    assert d2.tolist() == [4.0, 25.0, 4.0, 1.0]
    t, d2 = segment_projection(np.array([[1.0, 1.0]]), a, a)
    assert t.tolist() == [0.0]
    assert d2.tolist() == [2.0]


@settings(max_examples=200, deadline=None)
@given(p=st.tuples(finite, finite), a=st.tuples(finite, finite), b=st.tuples(finite, finite))
def test_segment_projection_parameter_gives_the_nearest_point(
    p: tuple[float, float], a: tuple[float, float], b: tuple[float, float]
) -> None:
    pa, aa, bb = np.array(p), np.array(a), np.array(b)
    t, d2 = segment_projection(pa[None], aa, bb)
    assert 0.0 <= t[0] <= 1.0
    nearest = aa + t[0] * (bb - aa)
    assert float(np.sum((pa - nearest) ** 2)) == pytest.approx(float(d2[0]), rel=1e-7, abs=1e-7)


# -- simplification ---------------------------------------------------------------------------


def _replacing_segment_error(
    coords: NDArray[np.float64], offsets: NDArray[np.int64], closed: NDArray[np.bool_], keep: NDArray[np.bool_]
) -> float:
    """Largest distance of a removed vertex from the kept segment that replaces it (shapely)."""
    worst = 0.0
    for k in range(offsets.size - 1):
        idx = np.arange(offsets[k], offsets[k + 1])
        kept = idx[keep[idx]]
        for v in idx[~keep[idx]]:
            after = kept[kept > v]
            before = kept[kept < v]
            a = before[-1] if before.size else kept[-1]  # a ring wraps around
            b = after[0] if after.size else kept[0]
            assert closed[k] or (before.size and after.size)
            segment = shapely.LineString([coords[a], coords[b]]) if a != b else shapely.Point(coords[a])
            worst = max(worst, float(shapely.distance(shapely.Point(coords[v]), segment)))
    return worst


def test_zero_tolerance_drops_only_collinear_vertices() -> None:
    square = [[0, 0], [1, 0], [2, 0], [2, 1], [2, 2], [1, 2], [0, 2], [0, 1]]
    line = [[5, 5], [6, 5], [7, 5], [7, 6]]
    coords = np.array(square + line, dtype=float)
    keep = simplify_keep_mask(coords, np.array([0, 8, 12]), np.array([True, False]), 0.0)
    # the ring's first vertex is a corner; the far corner (2, 2) is kept; the line keeps its ends
    assert np.flatnonzero(keep).tolist() == [0, 2, 4, 6, 8, 10, 11]


def test_douglas_peucker_hand_case_splits_at_the_farthest_vertex() -> None:
    # distances from the chord (0,0)-(10,0): 1, 3, 2; tolerance 1.5 keeps the 3 first, then the
    # span (0,0)-(4,3) holds (2,1) at 0.4 and the span (4,3)-(10,0) holds (7,2) at 0.447
    coords = np.array([[0.0, 0.0], [2.0, 1.0], [4.0, 3.0], [7.0, 2.0], [10.0, 0.0]])
    keep = simplify_keep_mask(coords, np.array([0, 5]), np.array([False]), 1.5)
    assert keep.tolist() == [True, False, True, False, True]
    keep = simplify_keep_mask(coords, np.array([0, 5]), np.array([False]), 0.42)
    assert keep.tolist() == [True, False, True, True, True]
    keep = simplify_keep_mask(coords, np.array([0, 5]), np.array([False]), 0.3)
    assert keep.tolist() == [True, True, True, True, True]


def test_a_vertex_beyond_a_span_end_is_measured_to_the_segment() -> None:
    # (14, 0.5) is 0.5 from the line through (0,0)-(10,0) but 4.03 from the segment
    coords = np.array([[0.0, 0.0], [14.0, 0.5], [10.0, 0.0]])
    keep = simplify_keep_mask(coords, np.array([0, 3]), np.array([False]), 1.0)
    assert keep.tolist() == [True, True, True]


def test_fixed_vertices_stay_and_short_contours_are_kept() -> None:
    coords = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0], [0.0, 5.0], [1.0, 5.0], [9.0, 9.0]])
    fixed = np.array([False, True, False, False, False, False, False])
    keep = simplify_keep_mask(coords, np.array([0, 4, 6, 7]), np.array([False, False, False]), 10.0, fixed)
    assert keep.tolist() == [True, True, False, True, True, True, True]


def test_a_spike_ring_keeps_its_vertices() -> None:
    spike = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [1.0, 0.0]])
    assert simplify_keep_mask(spike, np.array([0, 4]), np.array([True]), 0.5).all()


def test_the_ring_cut_vertices_are_dropped_when_the_bound_allows() -> None:
    # a circle of 16 vertices starting mid-side of an inscribed octagon: with a tolerance
    # above the sagitta of two steps, vertex 0 (the cut) need not stay
    t = np.linspace(0, 2 * np.pi, 17)[:-1] + np.pi / 16
    ring = np.column_stack([np.cos(t), np.sin(t)]) * 10
    tol = 10 * (1 - np.cos(2 * np.pi / 16)) * 1.01
    keep = simplify_keep_mask(ring, np.array([0, 16]), np.array([True]), tol)
    assert 3 <= keep.sum() < 16
    assert _replacing_segment_error(ring, np.array([0, 16]), np.array([True]), keep) <= tol


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**31),
    sizes=st.lists(st.integers(1, 40), min_size=1, max_size=6),
    tol=st.floats(0.0, 3.0),
    lattice=st.booleans(),
)
def test_keep_mask_error_is_within_tolerance(seed: int, sizes: list[int], tol: float, lattice: bool) -> None:
    rng = np.random.default_rng(seed)
    steps = rng.integers(-2, 3, (sum(sizes), 2)) if lattice else rng.normal(size=(sum(sizes), 2))
    coords = np.cumsum(steps, axis=0).astype(np.float64)
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    closed = rng.random(len(sizes)) < 0.5
    fixed = rng.random(coords.shape[0]) < 0.1
    keep = simplify_keep_mask(coords, offsets, closed, tol, fixed)
    assert np.all(keep[fixed])
    size = np.diff(offsets)
    kept = np.add.reduceat(keep.astype(int), offsets[:-1])
    assert np.all(kept >= np.minimum(size, np.where(closed, 3, 2)))
    open_ = ~closed
    assert np.all(keep[offsets[:-1][open_]])
    assert np.all(keep[offsets[1:][open_] - 1])
    assert _replacing_segment_error(coords, offsets, closed, keep) <= tol + 1e-9


def test_negative_tolerance_is_an_error() -> None:
    with pytest.raises(ValueError, match="tolerance"):
        simplify_keep_mask(np.zeros((3, 2)), np.array([0, 3]), np.array([False]), -1.0)


# -- filling ----------------------------------------------------------------------------------


def test_polygon_groups_follow_the_hole_rule() -> None:
    ids = np.array([10, 11, 12, 13, 14])
    parent = np.array([-1, 10, 11, -1, 99])  # 12 is a hole of a hole, 14 names no ring
    group, is_hole = polygon_groups(ids, parent, -1)
    assert group.tolist() == [0, 0, -1, 3, -1]
    assert is_hole.tolist() == [False, True, True, False, True]


def _box(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
    return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]


def test_island_in_a_hole_is_filled_and_overlaps_unite() -> None:
    # outer 0..20 with hole 5..15 holding an island 8..12 (its own outer ring), and a second
    # outer 18..26 overlapping the first: even-odd over all rings would cancel the overlap
    rings = [_box(0, 0, 20, 20), _box(5, 5, 15, 15), _box(8, 8, 12, 12), _box(18, 0, 26, 4)]
    coords = np.array([p for r in rings for p in r])
    offsets = np.array([0, 4, 8, 12, 16])
    group, _ = polygon_groups(np.arange(4), np.array([-1, 0, -1, -1]), -1)
    mask = fill_polygons((30, 30), coords, offsets, group, shift=4) > 0
    free = shapely.union_all(
        [shapely.Polygon(rings[0], [rings[1]]), shapely.Polygon(rings[2]), shapely.Polygon(rings[3])]
    )
    rows, cols = np.mgrid[0:30, 0:30]
    inside = shapely.contains_xy(free, cols.ravel(), rows.ravel()).reshape(30, 30)
    outline = shapely.intersects_xy(shapely.boundary(free), cols.ravel(), rows.ravel()).reshape(30, 30)
    # inside cells are filled, outside ones are not; cells on an outline are filled (OpenCV)
    assert np.array_equal(mask, inside | outline)
    assert mask[10, 10]  # the island
    assert not mask[6, 6]  # the hole around it
    assert mask[2, 21]  # where the two outer rings overlap


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_fill_with_holes_matches_shapely_away_from_outlines(seed: int) -> None:
    rng = np.random.default_rng(seed)
    rings, parent = [], []
    for _ in range(int(rng.integers(1, 4))):
        centre = rng.uniform(10, 50, 2)
        n = int(rng.integers(12, 30))
        angle = np.linspace(0, 2 * np.pi, n, endpoint=False) + rng.uniform(0, 0.2, n)
        # a star-shaped ring whose inradius (> 7) leaves room for the hole (reach < 5)
        outer = centre + np.column_stack([np.cos(angle), np.sin(angle)]) * rng.uniform(8, 12, (n, 1))
        rings.append(outer)
        parent.append(-1)
        hole = centre + rng.uniform(-2, 2, 2) + np.array(_box(-2, -2, 2, 2)) * rng.uniform(0.5, 1.5)
        rings.append(hole[::-1] if rng.random() < 0.5 else hole)
        parent.append(len(rings) - 2)
    coords = np.concatenate(rings)
    offsets = np.concatenate([[0], np.cumsum([r.shape[0] for r in rings])])
    group, _ = polygon_groups(np.arange(len(rings)), np.array(parent), -1)
    shift = int(rng.integers(0, 9))
    mask = fill_polygons((64, 64), coords, offsets, group, shift=shift) > 0
    polys = [shapely.Polygon(rings[i], [rings[i + 1]]) for i in range(0, len(rings), 2)]
    free = shapely.union_all(polys)
    rows, cols = np.mgrid[0:64, 0:64]
    x, y = cols.ravel().astype(float), rows.ravel().astype(float)
    inside = shapely.contains_xy(free, x, y).reshape(64, 64)
    # OpenCV paints the outline's pixels (~0.7 px from a straight edge, slightly over 1 px at a
    # sharp vertex: seed 2897 paints a pixel 1.0056 px out) and rounds vertices to 2**-shift
    distance = shapely.distance(shapely.boundary(free), shapely.points(x, y)).reshape(64, 64)
    near = distance <= 1.5 + 2.0**-shift
    assert np.array_equal(mask[~near], inside[~near])
    # OpenCV's scanlines may leave a pixel whose centre is inside by less than half a pixel
    assert np.all(mask[inside & (distance > 0.5)])


def test_fill_rings_is_one_polygon_and_anti_aliasing_grades_edges() -> None:
    coords = np.array(_box(2.3, 2.3, 7.7, 7.7))
    hard = fill_rings((10, 10), coords, np.array([0, 4]), shift=4)
    soft = fill_rings((10, 10), coords, np.array([0, 4]), shift=4, line_type=cv2.LINE_AA)
    assert set(np.unique(hard).tolist()) == {0, 255}
    assert hard[5, 5] == 255
    assert soft[5, 5] == 255
    assert np.any((soft > 0) & (soft < 255))


def test_fill_rejects_vertices_beyond_fixed_point_range() -> None:
    coords = np.array(_box(0, 0, 1e9, 1e9))
    with pytest.raises(FencesValidationError, match="int32"):
        fill_polygons((4, 4), coords, np.array([0, 4]), np.array([0]), shift=4)
