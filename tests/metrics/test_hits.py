"""Fused Fences against the log's own returns (hand-built sets, then a whole run)."""

from __future__ import annotations

import numpy as np
import pytest

from fencesctl.core import Contour, ContourClass, ContourKind, Fences, Label
from fencesctl.metrics.hits import HitsAccumulator, obstacle_geometry


def square_with_wall() -> Fences:
    return Fences.from_contours(
        [
            Contour(
                np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]]),
                ContourKind.POLYGON,
                ContourClass.FREE_SPACE,
                existence=0.9,
                label=Label.FIELD_OF_VIEW,
            ),
            Contour(np.array([[0.0, 4.1], [4.0, 4.1]]), ContourKind.POLYLINE, ContourClass.OBSTACLE, sigma_m=0.05),
            Contour(np.array([[6.0, 6.0], [6.0, 6.0]]), ContourKind.POLYLINE, ContourClass.OBSTACLE, sigma_m=0.05),
        ],
        frame_id="map",
        source="fused",
    )


def test_shares_by_hand() -> None:
    acc = HitsAccumulator(square_with_wall(), tol_m=0.25)
    # deep in free space (in_free); 0.2 m inside the boundary (neither); on the wall (covered);
    # 0.2 m from the point obstacle (covered); far away (neither); NaN (ignored)
    acc.add_lidar("front", np.array([[2.0, 2.0], [2.0, 3.8], [1.0, 4.1], [6.2, 6.0], [9.0, 9.0], [np.nan, 0.0]]))
    acc.add_lidar("rear", np.array([[1.0, 1.0], [3.0, 4.2]]))
    acc.add_echoes(np.array([[2.0, 4.0]]))
    r = acc.result()
    assert r["hit_points"] == 7
    assert r["hits_in_free"] == pytest.approx(2 / 7)
    assert r["hit_coverage"] == pytest.approx(3 / 7)  # (2, 3.8) is 0.3 m from the wall
    assert r["lidar_front_points"] == 5
    assert r["lidar_front_in_free"] == pytest.approx(1 / 5)
    assert r["lidar_rear_coverage"] == pytest.approx(1 / 2)
    assert r["echo_points"] == 1
    assert r["echo_in_free"] == 0.0
    assert r["echo_coverage"] == 1.0


def test_empty_map_and_bad_tolerance() -> None:
    acc = HitsAccumulator(Fences.empty(frame_id="map", source="fused"))
    acc.add_lidar("l", np.array([[0.0, 0.0]]))
    r = acc.result()
    assert r["hits_in_free"] == 0.0
    assert r["hit_coverage"] == 0.0
    assert np.isnan(HitsAccumulator(Fences.empty()).result()["hits_in_free"])
    assert obstacle_geometry(Fences.empty()).is_empty
    with pytest.raises(ValueError, match="tol_m"):
        HitsAccumulator(Fences.empty(), tol_m=0.0)
