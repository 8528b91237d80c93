"""The decoders check what a reading claims (issue 17): stamps (item 5) and sensor limits (item 7)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from fencesctl.io.decode import DecodeStats, iter_readings
from fencesctl.io.reader import open_log
from fencesctl.io.schemas import MULTI_ECHO_MSGTYPE
from fencesctl.testing_logs import (
    LASER_SCAN,
    RANGE,
    Entry,
    laser_scan,
    multi_echo_range,
    range_msg,
    write_log,
)

T0 = 1_700_000_000 * 10**9
MS = 1_000_000


def decode_all(path: Path) -> tuple[list[tuple[str, int, str]], DecodeStats]:
    stats = DecodeStats()
    with open_log(path) as log:
        readings = [(r.topic, r.stamp_ns, r.frame_id) for r in iter_readings(log, stats=stats)]
    return readings, stats


# -- item 5: reading stamps duplicated or running backwards --------------------------------


def test_reading_stamps_repeated_or_going_backwards_are_skipped_and_counted(tmp_path: Path) -> None:
    header_ms = [0, 100, 100, 50, 200, 300]  # message 2 repeats 100 ms, message 3 goes back to 50 ms
    out: list[Entry] = [
        ("/scan", LASER_SCAN, T0 + i * 100 * MS, laser_scan(T0 + h * MS, [1.0, 2.0])) for i, h in enumerate(header_ms)
    ]
    readings, stats = decode_all(write_log(tmp_path / "s.mcap", "mcap", out))
    assert [s for _, s, _ in readings] == [T0 + h * MS for h in (0, 100, 200, 300)]
    assert stats.skipped == {("/scan", "stamp_duplicate"): 1, ("/scan", "stamp_backwards"): 1}
    found = {(f.kind, f.topic): (f.count, f.first_index) for f in stats.findings()}
    assert found == {("stamp_duplicate", "/scan"): (1, 2), ("stamp_backwards", "/scan"): (1, 3)}


def test_sensors_sharing_a_topic_may_share_a_stamp(tmp_path: Path) -> None:
    # several ultrasonic sensors on one topic fire together: same stamp, different frames
    out: list[Entry] = []
    for i in range(3):
        t = T0 + i * 100 * MS
        out += [("/us", RANGE, t + k, range_msg(t, 1.0, frame_id=f"us_{k}")) for k in range(2)]
    readings, stats = decode_all(write_log(tmp_path / "u.mcap", "mcap", out))
    assert len(readings) == 6
    assert not stats.skipped


# -- item 7: implausible sensor limits -----------------------------------------------------


@pytest.mark.parametrize(
    ("fov_rad", "used"), [(0.0, False), (50.0, False), (-1.0, False), (math.nan, False), (1.0, True), (math.pi, True)]
)
def test_range_field_of_view_outside_zero_to_pi_is_a_counted_skip(tmp_path: Path, fov_rad: float, used: bool) -> None:
    out: list[Entry] = [
        ("/us", RANGE, T0, range_msg(T0, 1.0, field_of_view_rad=fov_rad)),
        ("/us_multi", MULTI_ECHO_MSGTYPE, T0, multi_echo_range(T0, [1.0], field_of_view_rad=fov_rad)),
    ]
    readings, stats = decode_all(write_log(tmp_path / "fov.mcap", "mcap", out))
    assert len(readings) == (2 if used else 0)
    if not used:
        assert stats.skipped == {("/us", "implausible_fov"): 1, ("/us_multi", "implausible_fov"): 1}
        assert {(f.kind, f.topic, f.first_index) for f in stats.findings()} == {
            ("implausible_fov", "/us", 0),
            ("implausible_fov", "/us_multi", 0),
        }
        assert "field_of_view" in stats.first_error["/us"]


@pytest.mark.parametrize(("lo", "hi"), [(4.0, 4.0), (5.0, 4.0), (-0.1, 4.0)])
def test_range_min_not_below_range_max_is_a_counted_skip(tmp_path: Path, lo: float, hi: float) -> None:
    out: list[Entry] = [
        ("/us", RANGE, T0, range_msg(T0, 4.5, min_range_m=lo, max_range_m=hi)),
        ("/us_multi", MULTI_ECHO_MSGTYPE, T0, multi_echo_range(T0, [4.5], min_range_m=lo, max_range_m=hi)),
        ("/scan", LASER_SCAN, T0, laser_scan(T0, [1.0, 2.0], range_min_m=lo, range_max_m=hi)),
        ("/scan", LASER_SCAN, T0 + MS, laser_scan(T0 + MS, [1.0, 2.0])),  # a good one still decodes
    ]
    readings, stats = decode_all(write_log(tmp_path / "lim.mcap", "mcap", out))
    assert readings == [("/scan", T0 + MS, "laser")]
    assert stats.skipped == {(t, "implausible_limits"): 1 for t in ("/us", "/us_multi", "/scan")}
    assert {f.kind for f in stats.findings()} == {"implausible_limits"}
    assert "range_min" in stats.first_error["/scan"]


def test_ordinary_skips_are_not_warnings(tmp_path: Path) -> None:
    # a NaN range (REP-117: nothing measurable) and an infrared Range are skips, not broken messages
    out: list[Entry] = [
        ("/us", RANGE, T0, range_msg(T0, math.nan)),
        ("/ir", RANGE, T0, range_msg(T0, 1.0, radiation_type=1)),
    ]
    _, stats = decode_all(write_log(tmp_path / "ok.mcap", "mcap", out))
    assert sum(stats.skipped.values()) == 2
    assert stats.findings() == []
