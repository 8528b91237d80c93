"""Decoding ROS messages into typed readings: round trips, REP-117 ranges, invalid classes."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fencesctl.core.errors import ReadingError
from fencesctl.core.readings import BeamStatus, LaserScanReading, UltrasonicReading
from fencesctl.io.decode import (
    DecodeError,
    DecodeStats,
    decode_laser_scan,
    decode_multi_echo_range,
    decode_range,
    iter_readings,
    role_of,
    stamp_ns,
)
from fencesctl.io.reader import open_log
from fencesctl.io.schemas import MULTI_ECHO_MSGTYPE
from fencesctl.testing_logs import (
    LASER_SCAN,
    RANGE,
    Entry,
    header,
    laser_scan,
    multi_echo_range,
    range_msg,
    write_log,
)

T0 = 1_600_000_000_123_456_789
SCAN_RANGES = np.array([1.5, np.inf, np.nan, -np.inf, 0.0, 0.05, 31.0, 29.5], dtype=np.float32)


@pytest.mark.parametrize(
    ("fmt", "name"), [("mcap", "a.mcap"), ("ros1", "a.bag"), ("ros2", "a_db"), ("ros2-mcap", "a_mc")]
)
def test_round_trip_readings_over_all_formats(tmp_path: Path, fmt: str, name: str) -> None:
    written: list[Entry] = [
        ("/scan", LASER_SCAN, T0, laser_scan(T0, SCAN_RANGES, range_min_m=0.1, range_max_m=30.0)),
        ("/us", RANGE, T0 + 10, range_msg(T0 + 10, 1.25)),
        ("/us", RANGE, T0 + 20, range_msg(T0 + 20, math.inf)),
        ("/us", RANGE, T0 + 30, range_msg(T0 + 30, math.nan)),  # invalid: counted, skipped
        ("/me", MULTI_ECHO_MSGTYPE, T0 + 40, multi_echo_range(T0 + 40, [2.5, 0.75, math.inf], amplitudes=[1, 2, 3])),
    ]
    path = write_log(tmp_path / name, fmt, written)
    stats = DecodeStats()
    with open_log(path) as log:
        readings = list(iter_readings(log, stats=stats))
    assert [type(r) for r in readings] == [LaserScanReading, UltrasonicReading, UltrasonicReading, UltrasonicReading]
    scan = readings[0]
    assert isinstance(scan, LaserScanReading)
    assert scan.stamp_ns == T0
    assert scan.frame_id == "laser"
    assert scan.ranges_m.dtype == np.float64
    np.testing.assert_array_equal(scan.ranges_m, SCAN_RANGES.astype(np.float64))  # NaN == NaN here
    assert scan.status.tolist() == [
        BeamStatus.HIT,
        BeamStatus.NO_RETURN,
        BeamStatus.INVALID,
        BeamStatus.INVALID,
        BeamStatus.INVALID,
        BeamStatus.INVALID,
        BeamStatus.NO_RETURN,
        BeamStatus.HIT,
    ]
    assert scan.angle_min_rad == pytest.approx(-math.pi / 2)
    assert scan.angle_increment_rad == pytest.approx(math.pi / 7, rel=1e-6)
    assert (scan.topic, scan.index) == ("/scan", 0)
    one, none, multi = readings[1:]
    assert isinstance(one, UltrasonicReading)
    assert one.echoes_m.tolist() == [1.25]
    assert (one.stamp_ns, one.frame_id, one.index) == (T0 + 10, "us_front", 0)
    assert one.field_of_view_rad == pytest.approx(1.0)
    assert (one.min_range_m, one.max_range_m) == pytest.approx((0.2, 4.0))
    assert isinstance(none, UltrasonicReading)
    assert none.echoes_m.size == 0
    assert isinstance(multi, UltrasonicReading)
    assert multi.echoes_m.tolist() == [0.75, 2.5]
    assert multi.frame_id == "us_rear"
    assert stats.decoded == {"/scan": 1, "/us": 2, "/me": 1}
    assert stats.skipped == {("/us", "invalid_range"): 1}
    assert "topic '/us' message 2" in stats.as_dict()["/us"]["example"]


@pytest.mark.parametrize(
    ("value", "echoes"),
    [(0.2, [0.2]), (4.0, [4.0]), (2.0, [2.0]), (math.inf, []), (4.5, [])],
)
def test_range_echo_or_no_echo(value: float, echoes: list[float]) -> None:
    r = decode_range(range_msg(T0, value, min_range_m=0.2, max_range_m=4.0), topic="/us", index=3)
    assert r.echoes_m.tolist() == pytest.approx(echoes)


@pytest.mark.parametrize("value", [math.nan, -math.inf, 0.1, 0.0, -1.0])
def test_range_invalid_values(value: float) -> None:
    msg = range_msg(T0, value, min_range_m=0.2, max_range_m=4.0)
    with pytest.raises(DecodeError, match=r"topic '/us' message 7: field 'range'") as info:
        decode_range(msg, topic="/us", index=7)
    assert info.value.reason == "invalid_range"


def test_range_infrared_is_not_ultrasound() -> None:
    with pytest.raises(DecodeError, match=r"field 'radiation_type' is 1") as info:
        decode_range(range_msg(T0, 1.0, radiation_type=1), topic="/ir", index=0)
    assert info.value.reason == "not_ultrasound"


@settings(deadline=None)  # shared CI machines: no per-example time limit
@given(
    r=st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=32), st.sampled_from([0.2, 4.0])),
)
def test_range_classification_property(r: float) -> None:
    lo, hi = 0.2, 4.0
    lo32, hi32 = float(np.float32(lo)), float(np.float32(hi))
    msg = range_msg(T0, r, min_range_m=lo, max_range_m=hi)
    msg.min_range, msg.max_range = lo32, hi32  # as read back from a log (float32)
    if math.isnan(r) or r < lo32:
        with pytest.raises(DecodeError):
            decode_range(msg)
        return
    reading = decode_range(msg)
    assert reading.echoes_m.size == (1 if r <= hi32 else 0)


def test_multi_echo_invalid_classes() -> None:
    with pytest.raises(DecodeError, match=r"field 'ranges' holds \[nan\]") as info:
        decode_multi_echo_range(multi_echo_range(T0, [1.0, math.nan]), topic="/me", index=1)
    assert info.value.reason == "invalid_range"
    with pytest.raises(DecodeError, match="below min_range"):
        decode_multi_echo_range(multi_echo_range(T0, [0.05, 1.0], min_range_m=0.15))
    with pytest.raises(DecodeError, match=r"'amplitudes' has 1 entries for 2 ranges"):
        decode_multi_echo_range(multi_echo_range(T0, [1.0, 2.0], amplitudes=[3.0]))
    with pytest.raises(DecodeError, match="radiation_type"):
        decode_multi_echo_range(multi_echo_range(T0, [1.0], radiation_type=1))
    empty = decode_multi_echo_range(multi_echo_range(T0, []))
    assert empty.echoes_m.size == 0
    beyond = decode_multi_echo_range(multi_echo_range(T0, [5.5, math.inf], max_range_m=5.0))
    assert beyond.echoes_m.size == 0


def test_laser_scan_beam_count_tolerance() -> None:
    inc = 0.1
    ok = laser_scan(T0, np.ones(11), angle_min_rad=0.0, angle_increment_rad=inc, angle_max_rad=1.0)
    assert decode_laser_scan(ok).n_beams == 11
    one_off = laser_scan(T0, np.ones(12), angle_min_rad=0.0, angle_increment_rad=inc, angle_max_rad=1.0)
    assert decode_laser_scan(one_off).n_beams == 12
    two_off = laser_scan(T0, np.ones(13), angle_min_rad=0.0, angle_increment_rad=inc, angle_max_rad=1.0)
    with pytest.raises(DecodeError, match=r"topic '/scan' message 4: field 'ranges' has 13 beams .* imply 11") as info:
        decode_laser_scan(two_off, topic="/scan", index=4)
    assert info.value.reason == "beam_count"
    with pytest.raises(DecodeError, match="empty"):
        decode_laser_scan(laser_scan(T0, np.zeros(0), angle_increment_rad=0.1, angle_max_rad=-math.pi / 2))


def test_laser_scan_bad_limits_are_reading_errors() -> None:
    msg = laser_scan(T0, [1.0, 2.0], range_min_m=5.0, range_max_m=1.0)
    with pytest.raises(ReadingError, match=r"topic '/scan' message 2: fields 'range_min'/'range_max'"):
        decode_laser_scan(msg, topic="/scan", index=2)


def test_zero_header_stamp_falls_back_to_log_time() -> None:
    assert stamp_ns(header(0, "laser"), 42) == 42
    assert stamp_ns(header(3 * 10**9 + 7, "laser"), 42) == 3 * 10**9 + 7
    scan = decode_laser_scan(laser_scan(0, [1.0, 2.0]), log_time_ns=99)
    assert scan.stamp_ns == 99


def test_ros1_leading_slash_is_dropped() -> None:
    msg = laser_scan(T0, [1.0, 2.0], frame_id="/laser")
    assert decode_laser_scan(msg).frame_id == "laser"


def test_roles_and_strict_mode(tmp_path: Path) -> None:
    assert role_of("sensor_msgs/LaserScan") == "lidar"
    assert role_of("nav_msgs/msg/Odometry") == "pose"
    assert role_of("tf2_msgs/msg/TFMessage") == "tf"
    assert role_of(MULTI_ECHO_MSGTYPE) == "ultrasonic"
    assert role_of("std_msgs/msg/String") is None
    path = write_log(tmp_path / "s.mcap", "mcap", [("/us", RANGE, T0, range_msg(T0, math.nan))])
    with open_log(path) as log, pytest.raises(DecodeError, match=r"topic ./us. message 0: field .range."):
        list(iter_readings(log, strict=True))
