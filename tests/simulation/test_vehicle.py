from __future__ import annotations

import math

import numpy as np
import pytest

from fencesctl.core.errors import FencesValidationError
from fencesctl.core.transforms import SE2
from fencesctl.simulation.vehicle import Drive, OdometryDrift, Path, arc, line, odometry


def stadium() -> Path:
    return Path(SE2(1.0, 2.0, 0.3), (line(10.0), arc(2.0, math.pi), line(10.0), arc(2.0, math.pi)))


def test_line_then_arc_in_closed_form() -> None:
    p = Path(SE2(), (line(4.0), arc(2.0, math.pi / 2)))
    poses = p.poses_at([0.0, 2.0, 4.0, 4.0 + math.pi, 100.0])
    np.testing.assert_allclose(poses[1], [2.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(poses[2], [4.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(poses[3], [6.0, 2.0, math.pi / 2], atol=1e-12)  # quarter circle, radius 2
    np.testing.assert_allclose(poses[4], poses[3], atol=1e-12)  # clipped at the end
    assert p.length_m == pytest.approx(4.0 + math.pi)
    assert not p.closed


def test_stadium_is_closed_and_loops() -> None:
    p = stadium()
    assert p.closed
    assert p.length_m == pytest.approx(20.0 + 4.0 * math.pi)
    d = Drive(p, 2.0)
    period = p.length_m / 2.0
    np.testing.assert_allclose(d.poses_at([1.3 + period]), d.poses_at([1.3]), atol=1e-9)


def test_path_is_continuous() -> None:
    p = stadium()
    s = np.linspace(0, p.length_m, 20001)
    poses = p.poses_at(s)
    steps = np.hypot(np.diff(poses[:, 0]), np.diff(poses[:, 1]))
    assert steps.max() <= (s[1] - s[0]) * (1 + 1e-9)


def test_velocities_match_speed_and_curvature() -> None:
    d = Drive(stadium(), 3.0)
    v = d.velocities_at([1.0, 10.0 / 3.0 + 0.5])
    np.testing.assert_allclose(v[0], [3.0, 0.0])
    np.testing.assert_allclose(v[1], [3.0, 1.5])  # on the arc: v / r


def test_zero_drift_reproduces_the_true_path() -> None:
    d = Drive(stadium(), 4.0)
    t = np.arange(0, 40.0, 0.02)
    truth = d.poses_at(t)
    est, vel = odometry(t, truth, OdometryDrift.none())
    np.testing.assert_allclose(est[:, :2], truth[:, :2], rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.angle(np.exp(1j * (est[:, 2] - truth[:, 2]))), 0.0, atol=1e-9)
    np.testing.assert_allclose(np.hypot(vel[:, 0], vel[:, 1]), 4.0, rtol=1e-3)


def test_yaw_bias_on_a_straight_line_grows_linearly() -> None:
    p = Path(SE2(), (line(100.0),))
    t = np.arange(0, 10.0, 0.02)
    truth = Drive(p, 5.0).poses_at(t)
    bias = 0.01
    est, _ = odometry(t, truth, OdometryDrift(0.0, 0.0, bias))
    np.testing.assert_allclose(est[:, 2], bias * t, atol=1e-12)
    # x, y follow the rotated heading: an arc of radius v / bias sampled by forward Euler steps
    assert est[-1, 1] > 0.0
    assert est[-1, 1] == pytest.approx(5.0 * bias * t[-1] ** 2 / 2, rel=0.01)


def test_distance_scale_stretches_the_path() -> None:
    p = Path(SE2(), (line(100.0),))
    t = np.arange(0, 10.0, 0.02)
    truth = Drive(p, 5.0).poses_at(t)
    est, _ = odometry(t, truth, OdometryDrift(0.01, 0.0, 0.0))
    np.testing.assert_allclose(est[:, 0], 1.01 * truth[:, 0], atol=1e-9)


def test_bad_segments_are_rejected() -> None:
    with pytest.raises(FencesValidationError):
        line(0.0)
    with pytest.raises(FencesValidationError):
        arc(-1.0, 1.0)
    with pytest.raises(FencesValidationError):
        Drive(stadium(), 0.0)
