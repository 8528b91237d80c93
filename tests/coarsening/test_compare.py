"""compare_coarse: the accuracy side of the curve on hand-computed sets."""

from __future__ import annotations

import numpy as np
import pytest

from fencesctl.coarsening.compare import compare_coarse
from fencesctl.core.fences import Contour, ContourClass, ContourKind, Fences, Label

OB, FV = Label.OBSTACLE, Label.FIELD_OF_VIEW


def square(labels: list[Label]) -> Fences:
    xy = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    ring = Contour(xy, ContourKind.POLYGON, ContourClass.FREE_SPACE, label=np.array(labels, dtype=np.int8))
    line = Contour(np.array([[5.0, 0.0], [6.0, 0.0]]), ContourKind.POLYLINE, ContourClass.OBSTACLE)
    return Fences.from_contours([ring, line], frame_id="map", source="fused")


def test_obstacle_share_of_the_boundary_counts_each_segment_by_its_ends() -> None:
    fine = square([OB, OB, FV, FV])  # segments: O-O 2 m, O-F 2 m (half), F-F 2 m, F-O 2 m (half) -> 4 of 8 m
    coarse = square([OB, OB, OB, FV])  # O-O, O-O, O-F, F-O -> 6 of 8 m
    c = compare_coarse(fine, coarse)
    assert c.fine_boundary_obstacle_share == pytest.approx(0.5)
    assert c.boundary_obstacle_share == pytest.approx(0.75)
    assert (c.obstacle_contours, c.fine_obstacle_contours) == (1, 1)
    assert c.free_lost_m2 == pytest.approx(0.0)
    assert c.obstacle_chamfer_m == pytest.approx(0.0)
