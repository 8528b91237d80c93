"""SE(2) algebra and pose interpolation against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fencesctl.core import (
    SE2,
    FencesValidationError,
    interpolate_poses,
    interpolate_se2,
    wrap_angle,
    yaw_from_quaternion,
)

angles = st.floats(-10.0, 10.0)
coords = st.floats(-100.0, 100.0)


def test_compose_by_hand() -> None:
    a = SE2(1.0, 0.0, math.pi / 2)
    b = SE2(2.0, 0.0, 0.0)
    c = a @ b
    assert (c.x_m, c.y_m) == pytest.approx((1.0, 2.0))
    assert c.yaw_rad == pytest.approx(math.pi / 2)


@given(coords, coords, angles, coords, coords)
def test_inverse_round_trip(x: float, y: float, yaw: float, px: float, py: float) -> None:
    t = SE2(x, y, yaw)
    p = np.array([[px, py]])
    np.testing.assert_allclose(t.inverse().apply(t.apply(p)), p, atol=1e-7)
    ident = t @ t.inverse()
    assert abs(ident.x_m) < 1e-7
    assert abs(ident.y_m) < 1e-7


def test_non_finite_rejected() -> None:
    with pytest.raises(FencesValidationError):
        SE2(math.nan, 0.0, 0.0)


def test_interpolate_shortest_arc() -> None:
    a = SE2(0.0, 0.0, math.radians(170))
    b = SE2(2.0, 4.0, math.radians(-170))
    m = interpolate_se2(a, b, 0.5)
    assert (m.x_m, m.y_m) == pytest.approx((1.0, 2.0))
    assert abs(float(wrap_angle(m.yaw_rad - math.pi))) < 1e-12  # through 180 deg, not through 0


def test_yaw_from_quaternion() -> None:
    half = math.radians(30) / 2
    assert yaw_from_quaternion(0.0, 0.0, math.sin(half), math.cos(half)) == pytest.approx(math.radians(30))


def test_interpolate_poses_by_hand() -> None:
    stamps = np.array([0, 1_000_000_000, 3_000_000_000], dtype=np.int64)
    x = np.array([0.0, 1.0, 3.0])
    y = np.array([0.0, 0.0, 2.0])
    yaw = np.array([0.0, 1.0, 3.0])
    q = np.array([-1, 0, 500_000_000, 2_000_000_000, 3_000_000_000, 3_000_000_001], dtype=np.int64)
    out, valid = interpolate_poses(stamps, x, y, yaw, q)
    assert valid.tolist() == [False, True, True, True, True, False]
    np.testing.assert_allclose(out[1], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(out[2], [0.5, 0.0, 0.5])
    np.testing.assert_allclose(out[3], [2.0, 1.0, 2.0])
    np.testing.assert_allclose(out[4], [3.0, 2.0, 3.0])
    assert np.isnan(out[0]).all()


def test_interpolate_poses_gap_limit() -> None:
    stamps = np.array([0, 10, 1000], dtype=np.int64)
    z = np.zeros(3)
    _, valid = interpolate_poses(stamps, z, z, z, np.array([5, 500, 1000]), max_gap_ns=100)
    assert valid.tolist() == [True, False, True]


@given(st.floats(0.0, 1.0), angles, angles)
def test_interpolated_yaw_between_neighbours(t: float, y0: float, y1: float) -> None:
    stamps = np.array([0, 1000], dtype=np.int64)
    z = np.zeros(2)
    out, _ = interpolate_poses(stamps, z, z, np.array([y0, y1]), np.array([round(t * 1000)]))
    d_total = abs(float(wrap_angle(y1 - y0)))
    d0 = abs(float(wrap_angle(out[0, 2] - y0)))
    d1 = abs(float(wrap_angle(y1 - out[0, 2])))
    assert d0 + d1 == pytest.approx(d_total, abs=1e-9)
