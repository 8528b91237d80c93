"""Typed readings: REP-117 classification and validation naming topic, index and field."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fencesctl.core import BeamStatus, LaserScanReading, ReadingError, UltrasonicReading


def scan(ranges: list[float], **kw: float) -> LaserScanReading:
    args: dict[str, float] = {
        "angle_min_rad": -0.5,
        "angle_increment_rad": 0.25,
        "range_min_m": 0.1,
        "range_max_m": 30.0,
    }
    args.update(kw)
    return LaserScanReading(stamp_ns=1, frame_id="laser", ranges_m=np.array(ranges), topic="/scan", index=4, **args)


def test_status_classes() -> None:
    r = scan([1.0, math.inf, 31.0, math.nan, 0.05, 0.0, -math.inf, 30.0, 0.1])
    expected = [
        BeamStatus.HIT,
        BeamStatus.NO_RETURN,
        BeamStatus.NO_RETURN,
        BeamStatus.INVALID,
        BeamStatus.INVALID,
        BeamStatus.INVALID,
        BeamStatus.INVALID,
        BeamStatus.HIT,
        BeamStatus.HIT,
    ]
    assert r.status.tolist() == [int(e) for e in expected]


def test_angles() -> None:
    np.testing.assert_allclose(scan([1.0, 1.0, 1.0]).angles_rad, [-0.5, -0.25, 0.0])


def test_zero_increment_named() -> None:
    with pytest.raises(ReadingError, match=r"'/scan' message 4: field 'angle_increment'"):
        scan([1.0, 2.0], angle_increment_rad=0.0)


def test_bad_range_limits_named() -> None:
    with pytest.raises(ReadingError, match="range_min"):
        scan([1.0], range_min_m=5.0, range_max_m=1.0)
    with pytest.raises(ReadingError, match="range_max"):
        scan([1.0], range_max_m=math.nan)


def test_ultrasonic_sorted_and_validated() -> None:
    u = UltrasonicReading(1, "us", 1.0, 0.2, 5.0, np.array([3.0, 1.0]), topic="/us", index=2)
    assert u.echoes_m.tolist() == [1.0, 3.0]
    with pytest.raises(ReadingError, match=r"'/us' message 2: field 'ranges'"):
        UltrasonicReading(1, "us", 1.0, 0.2, 5.0, np.array([math.nan]), topic="/us", index=2)
    with pytest.raises(ReadingError, match="max_range"):
        UltrasonicReading(1, "us", 1.0, 0.2, 0.0, np.array([]))
