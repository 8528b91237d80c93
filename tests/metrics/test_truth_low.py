"""metrics truth: low obstacles (kerbs) count as observed only inside the ultrasonic lobes."""

from __future__ import annotations

import numpy as np
import pytest

from fencesctl.core.fences import Contour, ContourClass, ContourKind, Fences
from fencesctl.core.truth import GroundTruth, PolygonSet
from fencesctl.metrics.truth import truth_metrics


def box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64)


def line(*points: tuple[float, float]) -> Contour:
    return Contour(np.array(points), ContourKind.POLYLINE, ContourClass.OBSTACLE, sigma_m=0.1)


# a wall above and a kerb below the observed strip [0, 10] x [-1, 2]; both reach beyond it in x
WALL, KERB = box(-5.0, 2.0, 15.0, 2.2), box(-5.0, -1.15, 15.0, -1.0)
SEEN = box(0.0, -1.0, 10.0, 2.0)
LOBES = box(0.0, -1.0, 4.0, 0.0)  # the ultrasonic lobes only covered x 0..4 next to the kerb


def truth(*, low_region: np.ndarray | None, low: bool = True) -> GroundTruth:
    return GroundTruth(
        frame_id="odom",
        obstacles=PolygonSet.from_rings([[WALL], [KERB]], ["wall", "kerb"]),
        observable=PolygonSet.from_rings([[SEEN]]),
        low=np.array([False, low]),
        observable_low=None if low_region is None else PolygonSet.from_rings([[low_region]]),
    )


WALL_ONLY = Fences.from_contours([line((0.0, 2.0), (10.0, 2.0))], frame_id="odom")
WALL_AND_SEEN_KERB = Fences.from_contours(
    [line((0.0, 2.0), (10.0, 2.0)), line((0.0, -1.0), (4.0, -1.0))], frame_id="odom"
)


def test_without_the_low_region_every_outline_in_view_counts() -> None:
    # B = wall face and kerb face, each over x -0.05 .. 10.05 (margin 0.05): 20.2 m, half of it found
    m = truth_metrics(WALL_ONLY, truth(low_region=None))
    assert m.observed_boundary_m == pytest.approx(20.2, abs=1e-6)
    assert m.completeness == pytest.approx(0.5, abs=1e-3)


def test_a_kerb_counts_only_where_the_ultrasonic_lobes_reached() -> None:
    # the kerb's part of B shrinks to x -0.05 .. 4.05 (4.1 m): 10.1 + 4.1 m observed, 10.1 m found
    m = truth_metrics(WALL_ONLY, truth(low_region=LOBES))
    assert m.observed_boundary_m == pytest.approx(14.2, abs=1e-6)
    assert m.completeness == pytest.approx(10.1 / 14.2, abs=1e-3)
    # the kerb seen by the lobes, found as well: complete
    assert truth_metrics(WALL_AND_SEEN_KERB, truth(low_region=LOBES)).completeness == pytest.approx(1.0, abs=1e-3)


def test_observed_occupied_and_false_free_space_ignore_the_lobes() -> None:
    # free space over the whole kerb: false free wherever it lies, against the same observed skin
    over_kerb = Fences.from_contours(
        [Contour(box(0.0, -1.15, 10.0, -1.0), ContourKind.POLYGON, ContourClass.FREE_SPACE)], frame_id="odom"
    )
    before = truth_metrics(over_kerb, truth(low_region=None))
    after = truth_metrics(over_kerb, truth(low_region=LOBES))
    assert after.false_free_m2 == pytest.approx(1.5)
    assert after.observed_occupied_m2 == pytest.approx(before.observed_occupied_m2)
    assert after.false_free_ratio == pytest.approx(before.false_free_ratio)


def test_no_low_flags_or_no_lobes_region_keeps_the_old_definition() -> None:
    plain = truth_metrics(WALL_ONLY, truth(low_region=None))
    unflagged = truth_metrics(WALL_ONLY, truth(low_region=LOBES, low=False))
    assert unflagged.observed_boundary_m == pytest.approx(plain.observed_boundary_m)
    assert unflagged.observed_occupied_m2 == pytest.approx(plain.observed_occupied_m2)
    # an empty low region (a LiDAR-only log): no kerb outline is observed at all
    lidar_only = GroundTruth(
        "odom",
        PolygonSet.from_rings([[WALL], [KERB]]),
        PolygonSet.from_rings([[SEEN]]),
        low=np.array([False, True]),
        observable_low=PolygonSet.from_rings([]),
    )
    m = truth_metrics(WALL_ONLY, lidar_only)
    assert m.observed_boundary_m == pytest.approx(10.1, abs=1e-6)
    assert m.completeness == pytest.approx(1.0, abs=1e-3)


def test_a_dark_object_counts_only_where_the_ultrasonic_lobes_reached() -> None:
    # the same strip with a dark (non-returning) wall instead of a kerb below it: the LiDAR saw
    # nothing of it, so its face counts over x -0.05 .. 4.05 only, like the kerb's; it is not low
    dark_truth = GroundTruth(
        frame_id="odom",
        obstacles=PolygonSet.from_rings([[WALL], [KERB]], ["wall", "dark_car"]),
        observable=PolygonSet.from_rings([[SEEN]]),
        low=np.array([False, False]),
        lidar_returns=np.array([True, False]),
        observable_low=PolygonSet.from_rings([[LOBES]]),
    )
    m = truth_metrics(WALL_ONLY, dark_truth)
    assert m.observed_boundary_m == pytest.approx(14.2, abs=1e-6)
    assert m.completeness == pytest.approx(10.1 / 14.2, abs=1e-3)
    assert np.isnan(m.low_completeness)  # no low obstacle: the kerb figure is not the dark object's
    assert truth_metrics(WALL_AND_SEEN_KERB, dark_truth).completeness == pytest.approx(1.0, abs=1e-3)
