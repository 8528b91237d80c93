"""FencesScene: existence inside free space as fusion rasterises it, and boundary labels."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from fencesctl.core.errors import FencesValidationError
from fencesctl.core.fences import NO_PARENT, Contour, ContourClass, ContourKind, Fences, Label
from fencesctl.functions.scene import BOUND_CODES, FencesScene, SceneGeometry
from tests.functions.scenes import box, build

SQUARE = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
HOLE = np.array([[4.0, 4.0], [6.0, 4.0], [6.0, 6.0], [4.0, 6.0]])


def affine(xy: NDArray[np.float64], a: float, b: float, c: float) -> NDArray[np.float64]:
    return a + b * xy[:, 0] + c * xy[:, 1]


@settings(max_examples=25, deadline=None)
@given(
    a=st.floats(0.3, 0.5),
    b=st.floats(-0.01, 0.01),  # over the 10 m square the field stays in [0.1, 0.7], a valid existence
    c=st.floats(-0.01, 0.01),
    pts=st.lists(st.tuples(st.floats(0.01, 9.99), st.floats(0.01, 9.99)), min_size=1, max_size=20),
)
def test_affine_existence_is_reproduced_exactly_and_holes_are_not_free(
    a: float, b: float, c: float, pts: list[tuple[float, float]]
) -> None:
    # scanline interpolation reproduces any affine field (fusion/rasterise.py's promise)
    contours = [
        Contour(
            SQUARE, ContourKind.POLYGON, ContourClass.FREE_SPACE, 0.0, affine(SQUARE, a, b, c), Label.FIELD_OF_VIEW, 0
        ),
        Contour(HOLE, ContourKind.POLYGON, ContourClass.FREE_SPACE, 0.0, affine(HOLE, a, b, c), Label.OBSTACLE, 1, 0),
    ]
    scene = FencesScene(Fences.from_contours(contours))
    xy = np.asarray(pts)
    got = scene.existence_at(xy)
    in_hole = (np.abs(xy - 5.0) < 1.0).all(axis=1)
    on_hole_edge = (np.abs(np.abs(xy - 5.0) - 1.0) < 1e-6).any(axis=1)
    ok = ~on_hole_edge
    expect = np.where(in_hole, 0.0, affine(xy, a, b, c))
    np.testing.assert_allclose(got[ok], expect[ok], atol=1e-9)


def test_overlapping_polygons_take_the_most_certain_and_outside_is_zero() -> None:
    left = SQUARE.copy()
    right = SQUARE + np.array([5.0, 0.0])
    contours = [
        Contour(left, ContourKind.POLYGON, ContourClass.FREE_SPACE, 0.0, 0.4, Label.FIELD_OF_VIEW, 0, NO_PARENT),
        Contour(right, ContourKind.POLYGON, ContourClass.FREE_SPACE, 0.0, 0.7, Label.FIELD_OF_VIEW, 1, NO_PARENT),
    ]
    scene = FencesScene(Fences.from_contours(contours))
    got = scene.existence_at([[2.0, 5.0], [7.0, 5.0], [12.0, 5.0], [20.0, 5.0]])
    np.testing.assert_allclose(got, [0.4, 0.7, 0.7, 0.0])


def test_boundary_label_follows_the_vertex_labels_and_obstacle_lines() -> None:
    labels = np.array([Label.OBSTACLE, Label.OBSTACLE, Label.FIELD_OF_VIEW, Label.FIELD_OF_VIEW])
    contours = [
        Contour(SQUARE, ContourKind.POLYGON, ContourClass.FREE_SPACE, 0.0, 0.9, labels, 0),
        Contour([[-1.0, 12.0], [11.0, 12.0]], ContourKind.POLYLINE, ContourClass.OBSTACLE, 0.1, 0.8, Label.OBSTACLE, 1),
    ]
    scene = FencesScene(Fences.from_contours(contours), sigma_factor=1.0, clearance_m=0.0)
    # bottom edge: two obstacle vertices; right edge: obstacle -> fov, so field of view;
    # top edge: fov, but a wall runs 2 m above it (out of reach 0.3) ; far away: open
    codes = scene.boundary_label([[5.0, -0.1], [10.1, 5.0], [5.0, 10.1], [5.0, 11.9], [50.0, 50.0]], 0.3)
    assert [BOUND_CODES[c] for c in codes] == ["obstacle", "field_of_view", "field_of_view", "obstacle", "open"]
    assert scene.safe.area == pytest.approx(100.0)


def test_free_space_of_sensors_seeing_different_classes_is_where_every_class_was_seen_free() -> None:
    # a LiDAR set (tall class only) sees x 0..10 free; ultrasonic sets (low and tall) see
    # x 0..4 in one half window and x 6..8 in the next
    lidar = build(box(0.0, 0.0, 10.0, 2.0), [[(0.0, 0.0), (10.0, 0.0)]], source="lidar")
    us_a = build(box(0.0, 0.0, 4.0, 2.0), source="us")
    us_b = build(box(6.0, 0.0, 8.0, 2.0), source="us")
    # layers in the order (low, tall): low is cleared by ultrasound only, tall by both
    a = SceneGeometry.of(lidar, layers=[us_a, lidar])
    assert a.free.area == pytest.approx(box(0.0, 0.0, 4.0, 2.0).area)
    assert a.zone.area > 0  # the obstacles of every set
    b = SceneGeometry.of(us_b, layers=[us_b, us_b])
    joined = a.united(b)
    # each class's free space is united over the halves before they are intersected
    assert joined.free.area == pytest.approx(box(0.0, 0.0, 4.0, 2.0).area + box(6.0, 0.0, 8.0, 2.0).area)
    assert SceneGeometry.of(lidar).free.area == pytest.approx(20.0)  # one class: every polygon counts
    with pytest.raises(FencesValidationError, match="obstacle classes"):
        a.united(SceneGeometry.of(us_b))
