"""Typed readings: REP-117 classification and validation naming topic, index and field."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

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


@given(
    st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), max_size=40),
    st.sampled_from(["list", "float64", "float32", "column"]),
)
def test_ultrasonic_echoes_any_count(values: list[float], form: str) -> None:
    # up to 16 echoes are checked on Python floats, more with numpy: the same rules either way
    given_echoes: object = {
        "list": values,
        "float64": np.array(values, dtype=np.float64),
        "float32": np.array(values, dtype=np.float32),
        "column": np.array(values, dtype=np.float64).reshape(-1, 1),
    }[form]
    expected = np.sort(np.asarray(given_echoes, dtype=np.float64).reshape(-1))
    if not np.isfinite(expected).all():
        with pytest.raises(ReadingError, match=r"'/us' message 5: field 'ranges' holds non-finite echoes"):
            UltrasonicReading(1, "us", 1.0, 0.2, 5.0, given_echoes, topic="/us", index=5)  # type: ignore[arg-type]
        return
    u = UltrasonicReading(1, "us", 1.0, 0.2, 5.0, given_echoes, topic="/us", index=5)  # type: ignore[arg-type]
    assert u.echoes_m.dtype == np.float64
    assert np.array_equal(u.echoes_m, expected)
    assert not u.echoes_m.flags.writeable
    if isinstance(given_echoes, np.ndarray):
        assert given_echoes.flags.writeable  # the caller's array is not frozen or reordered
        assert np.array_equal(given_echoes.reshape(-1), np.asarray(values, dtype=given_echoes.dtype), equal_nan=True)


@pytest.mark.parametrize(
    ("limits", "field"),
    [
        ((1.0, 0.2, math.inf), "max_range"),
        ((1.0, 0.2, -1.0), "max_range"),
        ((1.0, 5.0, 5.0), "min_range"),
        ((1.0, math.nan, 5.0), "min_range"),
        ((-0.1, 0.2, 5.0), "field_of_view"),
        ((math.nan, 0.2, 5.0), "field_of_view"),
    ],
)
def test_ultrasonic_limits_named(limits: tuple[float, float, float], field: str) -> None:
    fov, lo, hi = limits
    with pytest.raises(ReadingError, match=rf"'/us' message 2: field '{field}'"):
        UltrasonicReading(1, "us", fov, lo, hi, np.array([1.0]), topic="/us", index=2)
