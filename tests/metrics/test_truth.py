"""Tests of fencesctl.metrics.truth against hand-computed and analytic values."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import ArrayLike

from fencesctl.core.errors import FencesValidationError
from fencesctl.core.fences import Contour, ContourClass, ContourKind, Fences
from fencesctl.core.transforms import SE2
from fencesctl.core.truth import GroundTruth, PolygonSet
from fencesctl.metrics.truth import truth_metrics


def box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64)


def free(coords: np.ndarray, contour_id: int | None = None, parent_id: int = -1) -> Contour:
    return Contour(coords, ContourKind.POLYGON, ContourClass.FREE_SPACE, contour_id=contour_id, parent_id=parent_id)


def wall(
    coords: np.ndarray | list[list[float]], sigma_m: float | list[float] = 0.0, contour_id: int | None = None
) -> Contour:
    return Contour(coords, ContourKind.POLYLINE, ContourClass.OBSTACLE, sigma_m=sigma_m, contour_id=contour_id)


def outline(coords: np.ndarray, sigma_m: float = 0.0, contour_id: int | None = None) -> Contour:
    return Contour(coords, ContourKind.POLYGON, ContourClass.OBSTACLE, sigma_m=sigma_m, contour_id=contour_id)


def world(obstacles: list[np.ndarray], observable: list[list[np.ndarray]]) -> GroundTruth:
    solid: list[list[ArrayLike]] = [[o] for o in obstacles]
    seen: list[list[ArrayLike]] = [list(p) for p in observable]
    return GroundTruth(
        frame_id="odom",
        obstacles=PolygonSet.from_rings(solid),
        observable=PolygonSet.from_rings(seen),
        world="test",
    )


UNIT = box(0.0, 0.0, 1.0, 1.0)
AROUND_UNIT = [[box(-5.0, -5.0, 5.0, 5.0), UNIT]]  # everything around the unit square, seen up to its surface


def test_free_square_against_shifted_square() -> None:
    # extracted free [0,2]x[0,2], truly free [0.5,2.5]x[0,2]: overlap 1.5*2 = 3, union 4 + 4 - 3 = 5
    truth = world([], [[box(0.5, 0.0, 2.5, 2.0)]])
    m = truth_metrics(Fences.from_contours([free(box(0.0, 0.0, 2.0, 2.0))], frame_id="odom"), truth)
    assert m.free_iou == pytest.approx(3.0 / 5.0)
    assert m.free_precision == pytest.approx(3.0 / 4.0)
    assert m.free_recall == pytest.approx(3.0 / 4.0)
    assert m.extracted_free_m2 == pytest.approx(4.0)
    assert m.truly_free_m2 == pytest.approx(4.0)
    assert m.false_free_m2 == 0.0
    assert m.false_free_ratio == 0.0
    assert m.n_free_polygons == 1
    assert math.isnan(m.chamfer_m)  # no obstacles anywhere


def test_truly_free_space_excludes_obstacles_inside_the_observable_region() -> None:
    # observable [0,4]x[0,1] wrongly overlapping an obstacle [3,4]x[0,1]: truly free = 3 m2
    truth = world([box(3.0, 0.0, 4.0, 1.0)], [[box(0.0, 0.0, 4.0, 1.0)]])
    m = truth_metrics(Fences.from_contours([free(box(0.0, 0.0, 3.0, 1.0))]), truth)
    assert m.truly_free_m2 == pytest.approx(3.0)
    assert m.free_iou == pytest.approx(1.0)


def test_false_free_area_is_the_overlap_with_obstacles() -> None:
    # free [0,2]x[0,2] reaches into the obstacle [1.5,3]x[0.5,1] by 0.5 x 0.5
    obstacle = box(1.5, 0.5, 3.0, 1.0)
    truth = world([obstacle], [[box(-5.0, -5.0, 5.0, 5.0), obstacle]])
    m = truth_metrics(Fences.from_contours([free(box(0.0, 0.0, 2.0, 2.0))]), truth, tolerance_m=0.2)
    assert m.false_free_m2 == pytest.approx(0.25)
    # observed occupied = the 0.2 m skin of the 1.5 x 0.5 obstacle: 0.75 - 1.1 * 0.1
    assert m.observed_occupied_m2 == pytest.approx(0.75 - 0.11)
    assert m.false_free_ratio == pytest.approx(0.25 / 0.64)
    assert m.free_precision == pytest.approx((4.0 - 0.25) / 4.0)


def test_false_free_counts_unobserved_obstacles_and_is_inf_without_observed_occupancy() -> None:
    # the obstacle lies outside the observable region entirely
    truth = world([box(10.0, 0.0, 11.0, 1.0)], [[box(0.0, 0.0, 1.0, 1.0)]])
    m = truth_metrics(Fences.from_contours([free(box(0.0, 0.0, 10.5, 1.0))]), truth)
    assert m.false_free_m2 == pytest.approx(0.5)
    assert m.observed_occupied_m2 == 0.0
    assert m.false_free_ratio == math.inf


def test_a_hole_around_the_obstacle_removes_the_false_free_space() -> None:
    obstacle = box(1.0, 1.0, 2.0, 2.0)
    truth = world([obstacle], [[box(0.0, 0.0, 3.0, 3.0), obstacle]])
    fences = Fences.from_contours([free(box(0.0, 0.0, 3.0, 3.0), contour_id=1), free(obstacle, 2, parent_id=1)])
    m = truth_metrics(fences, truth)
    assert m.false_free_m2 == pytest.approx(0.0, abs=1e-12)
    assert m.free_iou == pytest.approx(1.0)
    assert m.n_free_polygons == 1


def test_chamfer_and_hausdorff_of_a_unit_square_shifted_by_d() -> None:
    # Extracted outline = unit square shifted by d along x (d < 1/2). Distances from the
    # extracted outline to the true one, integrated along it:
    #   bottom and top: 0 on [d, 1], x - 1 on [1, 1 + d]          -> d^2/2 each
    #   left edge x = d inside the square: min(d, y, 1 - y)        -> d - d^2
    #   right edge x = 1 + d outside: d                            -> d
    # total 2d over a perimeter of 4: mean d/2; by the mirror symmetry x -> 1 + d - x the
    # other direction is the same, so chamfer = d/2. The farthest points are a whole edge
    # at distance d: Hausdorff = d.
    d = 0.3
    truth = world([UNIT], AROUND_UNIT)
    m = truth_metrics(Fences.from_contours([outline(UNIT + np.array([d, 0.0]))]), truth, sample_step_m=0.05)
    assert m.chamfer_m == pytest.approx(d / 2.0, abs=1e-3)
    assert m.hausdorff_m == pytest.approx(d, abs=1e-9)
    assert m.observed_boundary_m == pytest.approx(4.0)
    assert m.extracted_obstacle_m == pytest.approx(4.0)
    assert m.n_obstacle_polylines == 1


@settings(max_examples=15, deadline=None)
@given(st.floats(0.02, 0.45))
def test_chamfer_is_half_the_shift_for_any_small_shift(d: float) -> None:
    truth = world([UNIT], AROUND_UNIT)
    m = truth_metrics(Fences.from_contours([outline(UNIT + np.array([d, 0.0]))]), truth, sample_step_m=0.02)
    assert m.chamfer_m == pytest.approx(d / 2.0, abs=2e-3)
    assert m.hausdorff_m == pytest.approx(d, abs=1e-9)


def test_completeness_is_one_within_tolerance() -> None:
    truth = world([UNIT], AROUND_UNIT)
    # every true boundary point is within 0.1 of the outline shifted by 0.1
    m = truth_metrics(Fences.from_contours([outline(UNIT + np.array([0.1, 0.0]))]), truth, tolerance_m=0.2)
    assert m.completeness == pytest.approx(1.0)


def test_completeness_with_half_of_the_boundary_missing() -> None:
    truth = world([UNIT], AROUND_UNIT)
    # the bottom and right edges are extracted; of the top and left edges only the first
    # tolerance_m next to the extracted corners (1,1) and (0,0) is close enough
    half = wall([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    m = truth_metrics(Fences.from_contours([half]), truth, tolerance_m=0.2, sample_step_m=0.01)
    # two transitions along the boundary, each off by at most half a sample piece
    assert m.completeness == pytest.approx((2.0 + 2 * 0.2) / 4.0, abs=2 * 0.01 / 4.0)
    tight = truth_metrics(Fences.from_contours([half]), truth, tolerance_m=1e-6, sample_step_m=0.01)
    assert tight.completeness == pytest.approx(0.5, abs=2 * 0.01 / 4.0)
    # extracted -> true distance is 0 everywhere, but the chamfer counts the missing half
    assert tight.hausdorff_m == pytest.approx(1.0)


def test_observed_boundary_leaves_out_the_unseen_faces() -> None:
    # a wall [-10,10]x[-1,0] seen from above only: its top face (20 m) is the observed
    # boundary, plus observed_margin_m of each side face
    truth = world([box(-10.0, -1.0, 10.0, 0.0)], [[box(-10.0, 0.0, 10.0, 5.0)]])
    m = truth_metrics(Fences.from_contours([wall([[-10.0, 0.0], [10.0, 0.0]])]), truth, observed_margin_m=0.05)
    assert m.observed_boundary_m == pytest.approx(20.0 + 2 * 0.05, abs=1e-6)
    assert m.completeness == pytest.approx(1.0)


def calibration_world() -> GroundTruth:
    return world([box(-10.0, -1.0, 10.0, 0.0)], [[box(-10.0, 0.0, 10.0, 5.0)]])


def test_sigma_calibration_shares_for_known_offsets() -> None:
    # three 4 m polylines over the face y = 0 at offsets 0.1, 0.3, 0.5 with sigma 0.2:
    # within 1 sigma only the first, within 2 sigma (0.4) the first two
    fences = Fences.from_contours(
        [wall([[-2.0, off], [2.0, off]], sigma_m=0.2, contour_id=i) for i, off in enumerate((0.1, 0.3, 0.5))]
    )
    m = truth_metrics(fences, calibration_world())
    assert m.sigma_within_1 == pytest.approx(1.0 / 3.0)
    assert m.sigma_within_2 == pytest.approx(2.0 / 3.0)


def test_sigma_calibration_uses_the_interpolated_sigma() -> None:
    # offset 0.3 everywhere, sigma rising linearly 0 -> 0.6 over 4 m: 1 sigma >= 0.3 from x = 2,
    # 2 sigma >= 0.3 from x = 1
    fences = Fences.from_contours([wall([[0.0, 0.3], [4.0, 0.3]], sigma_m=[0.0, 0.6])])
    m = truth_metrics(fences, calibration_world(), sample_step_m=0.01)
    assert m.sigma_within_1 == pytest.approx(0.5, abs=0.01 / 4.0)
    assert m.sigma_within_2 == pytest.approx(0.75, abs=0.01 / 4.0)


def test_nothing_extracted() -> None:
    truth = world([UNIT], AROUND_UNIT)
    m = truth_metrics(Fences.empty(), truth)
    assert m.completeness == 0.0
    assert math.isnan(m.chamfer_m)
    assert math.isnan(m.free_precision)
    assert m.free_iou == 0.0
    assert m.free_recall == 0.0
    assert m.fences_vertices == 0
    assert m.fences_bytes == 8


def test_sizes_in_the_metrics() -> None:
    fences = Fences.from_contours([free(box(0.0, 0.0, 2.0, 2.0)), wall([[0, 0], [1, 0], [2, 0]], contour_id=5)])
    m = truth_metrics(fences, world([], [[box(0.0, 0.0, 2.0, 2.0)]]), grid_cells=1000)
    assert m.fences_vertices == 7
    assert m.fences_bytes == 33 * 7 + 26 * 2 + 8
    assert m.grid_bytes == 4000
    d = m.as_dict()
    assert d["size_ratio"] == pytest.approx(m.fences_bytes / 4000)
    assert "grid_bytes" not in truth_metrics(fences, world([], [[UNIT]])).as_dict()


def test_as_dict_has_the_documented_keys() -> None:
    keys = truth_metrics(Fences.empty(), world([UNIT], AROUND_UNIT)).as_dict().keys()
    for key in (
        "free_iou",
        "free_precision",
        "free_recall",
        "false_free_m2",
        "false_free_ratio",
        "chamfer_m",
        "hausdorff_m",
        "completeness",
        "sigma_within_1",
        "sigma_within_2",
        "n_free_polygons",
        "n_obstacle_polylines",
        "fences_vertices",
        "fences_bytes",
    ):
        assert key in keys


def test_frame_mismatch_and_bad_parameters_are_errors() -> None:
    truth = world([UNIT], AROUND_UNIT)
    with pytest.raises(FencesValidationError, match=r"'base_link'.*'odom'"):
        truth_metrics(Fences.empty(frame_id="base_link"), truth)
    with pytest.raises(FencesValidationError, match="tolerance_m"):
        truth_metrics(Fences.empty(), truth, tolerance_m=0.0)
    with pytest.raises(FencesValidationError, match="sample_step_m"):
        truth_metrics(Fences.empty(), truth, sample_step_m=float("nan"))
    with pytest.raises(FencesValidationError, match="observed_margin_m"):
        truth_metrics(Fences.empty(), truth, observed_margin_m=-1.0)


rect = st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(0.2, 4), st.floats(0.2, 4))


def rect_ring(r: tuple[float, float, float, float]) -> np.ndarray:
    x, y, w, h = r
    return box(x, y, x + w, y + h)


@settings(max_examples=30, deadline=None)
@given(rect, rect)
def test_free_iou_is_symmetric_and_in_unit_interval(a: tuple[float, ...], b: tuple[float, ...]) -> None:
    ra, rb = rect_ring(a), rect_ring(b)  # type: ignore[arg-type]
    ab = truth_metrics(Fences.from_contours([free(ra)]), world([], [[rb]]))
    ba = truth_metrics(Fences.from_contours([free(rb)]), world([], [[ra]]))
    assert 0.0 <= ab.free_iou <= 1.0
    assert ab.free_iou == pytest.approx(ba.free_iou, abs=1e-12)
    assert ab.free_precision == pytest.approx(ba.free_recall, abs=1e-12)
    assert ab.free_iou <= min(ab.free_precision, ab.free_recall) + 1e-12


def shifted(truth: GroundTruth, offset: np.ndarray) -> GroundTruth:
    def move(p: PolygonSet) -> PolygonSet:
        return PolygonSet(p.coords + offset, p.offsets, p.ring_polygon, p.ring_is_hole, p.names)

    return GroundTruth(truth.frame_id, move(truth.obstacles), move(truth.observable), truth.world)


@settings(max_examples=15, deadline=None)
@given(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3))
def test_translating_truth_and_fences_leaves_metrics_unchanged(tx: float, ty: float) -> None:
    obstacle = box(1.5, 0.5, 3.0, 1.0)
    truth = world([obstacle], [[box(-2.0, -2.0, 4.0, 4.0), obstacle]])
    fences = Fences.from_contours(
        [
            free(box(-1.0, -1.0, 2.0, 2.0), contour_id=1),
            free(box(0.0, 0.0, 0.5, 0.5), contour_id=2, parent_id=1),
            wall([[1.4, 0.3], [3.2, 0.45], [3.1, 1.2]], sigma_m=[0.05, 0.1, 0.2], contour_id=3),
        ]
    )
    offset = np.array([tx, ty])
    here = truth_metrics(fences, truth).as_dict()
    there = truth_metrics(fences.transformed(SE2(tx, ty, 0.0), ""), shifted(truth, offset)).as_dict()
    assert here.keys() == there.keys()
    # shares are length integrals of an indicator: round-off at a sample lying exactly on a
    # crossing may move that sample's weight (at most one 0.05 m piece of the path)
    shares = {"completeness": here["observed_boundary_m"], "sigma_within_1": here["extracted_obstacle_m"]}
    shares["sigma_within_2"] = shares["sigma_within_1"]
    # the chamfer is a quadrature over the samples; an edge whose length is a multiple of the
    # step may get one piece more after round-off, which moves the sum by ~ step^2
    slacks = {"chamfer_m": 0.05**2}
    for key, value in here.items():
        slack = 2 * 0.05 / shares[key] if key in shares else slacks.get(key, 1e-6)
        if isinstance(value, float) and math.isnan(value):
            assert math.isnan(there[key]), key
            continue
        assert there[key] == pytest.approx(value, rel=1e-6, abs=slack), key


def test_dark_false_free_and_low_completeness_by_hand() -> None:
    # two obstacles: a dark car [1.5,3]x[0.5,1] (no laser return) and a low kerb [0,4]x[3,3.1]
    dark, kerb = box(1.5, 0.5, 3.0, 1.0), box(0.0, 3.0, 4.0, 3.1)
    truth = dataclasses.replace(
        world([dark, kerb], [[box(-5.0, -5.0, 5.0, 5.0), dark, kerb]]),
        lidar_returns=np.array([False, True]),
        low=np.array([False, True]),
        observable_low=PolygonSet.from_rings([[box(0.0, 2.0, 2.0, 4.0)]]),  # the lobes saw x in [0, 2]
    )
    # free [0,2]x[0,2] reaches 0.5 x 0.5 into the dark car; one wall found along the kerb's
    # lower edge from x = 0 to 1. The kerb's boundary seen by ultrasound (the lobes grown by the
    # 0.05 m margin: x in [0, 2.05] on both long edges, plus the 0.1 m end at x = 0) is 4.2 m;
    # within 0.05 m of the wall lie the lower edge up to x = 1.05 and 0.05 m of the end: 1.1 m
    fences = Fences.from_contours([free(box(0.0, 0.0, 2.0, 2.0)), wall([[0.0, 3.0], [1.0, 3.0]])], frame_id="odom")
    m = truth_metrics(fences, truth, tolerance_m=0.05)
    assert m.dark_false_free_m2 == pytest.approx(0.25)
    assert m.false_free_m2 == pytest.approx(0.25)
    # shares are accurate to half a 0.05 m sample piece per change of the condition (two here)
    assert m.low_completeness == pytest.approx(1.1 / 4.2, abs=0.05 / 4.2)
    # without low obstacles the share is undefined; without dark ones the area is 0
    plain = truth_metrics(fences, world([dark], [[box(-5.0, -5.0, 5.0, 5.0), dark]]))
    assert math.isnan(plain.low_completeness)
    assert plain.dark_false_free_m2 == 0.0
