"""The simulator streams window by window: the readings do not depend on the window length."""

from __future__ import annotations

import numpy as np
import pytest

from fencesctl.core.truth import PolygonSet
from fencesctl.metrics.geometry import polygon_set_geometry
from fencesctl.pipeline.simulate import (
    SimulationConfig,
    SimulationWindow,
    TruthAccumulator,
    plan_simulation,
    simulate_windows,
)


def _concat(windows: list[SimulationWindow], what: str) -> np.ndarray:
    return np.concatenate([getattr(w, what) for w in windows])


def _area(polygons: PolygonSet | None) -> float:
    assert polygons is not None
    return float(polygon_set_geometry(polygons).area)


@pytest.mark.parametrize("sensors", [("lidar", "ultrasonic"), ("ultrasonic",)])
def test_windows_partition_the_stamps_and_give_the_same_readings(sensors: tuple[str, ...]) -> None:
    plan = plan_simulation(SimulationConfig("street", seed=7, duration_s=1.3, lidar_beams=31, sensors=sensors))
    long = list(simulate_windows(plan, window_s=10.0))
    short = list(simulate_windows(plan, window_s=0.17))
    assert len(long) == 1
    assert len(short) == 8  # 1.3 s (and the last stamp) in 0.17 s windows
    for windows in (long, short):
        np.testing.assert_array_equal(_concat(windows, "odom_index"), np.arange(plan.odom_stamps_ns.size))
        np.testing.assert_array_equal(_concat(windows, "lidar_index"), np.arange(plan.lidar_stamps_ns.size))
        for k, stamps in enumerate(plan.ultrasonic_stamps_ns):
            got = np.concatenate([w.ultrasonic_index[k] for w in windows])
            np.testing.assert_array_equal(got, np.arange(stamps.size))
        for w in windows:  # each window holds only its own stamps
            assert np.all(
                (plan.odom_stamps_ns[w.odom_index] >= w.start_ns) & (plan.odom_stamps_ns[w.odom_index] < w.end_ns)
            )
    a = np.concatenate([w.lidar.ranges_m for w in long])
    b = np.concatenate([w.lidar.ranges_m for w in short])
    np.testing.assert_array_equal(a, b)
    for k in range(len(plan.ultrasonic_specs)):
        ea = np.concatenate([w.ultrasonic[k].echoes_m for w in long])
        eb = np.concatenate([w.ultrasonic[k].echoes_m for w in short])
        np.testing.assert_array_equal(ea, eb)


def test_truth_from_short_windows_matches_one_window() -> None:
    plan = plan_simulation(SimulationConfig("parking", seed=1, duration_s=2.0, lidar_beams=41))
    areas = []
    for window_s in (10.0, 0.3):
        acc = TruthAccumulator(plan)
        for w in simulate_windows(plan, window_s=window_s):
            acc.add(w)
        truth, trajectory = acc.result()
        assert trajectory.stamp_ns.size == 21
        areas.append((_area(truth.observable), _area(truth.observable_low)))
    assert areas[0][0] == pytest.approx(areas[1][0], rel=1e-3)
    assert areas[0][1] == pytest.approx(areas[1][1], rel=1e-3)
    assert 0 < areas[0][1] < areas[0][0]  # the ultrasonic lobes see part of what the LiDAR sees
