"""The reader checks what a log claims: MCAP summary CRC (issue 17 item 1), ROS 2 metadata counts (item 2)."""

from __future__ import annotations

import struct
from pathlib import Path

import pytest

from fencesctl.io.reader import open_log
from fencesctl.testing_logs import (
    LASER_SCAN,
    ODOMETRY,
    Entry,
    flip_summary_bit,
    inflate_ros2_count,
    laser_scan,
    odometry,
    write_log,
)

T0 = 1_700_000_000 * 10**9
MS = 1_000_000


def small_log(path: Path, fmt: str = "mcap") -> Path:
    """12 odometry messages and 7 scans on ``/lidar_front/scan`` over 1.1 s."""
    out: list[Entry] = [
        ("/odom", ODOMETRY, T0 + i * 100 * MS, odometry(T0 + i * 100 * MS, 0.1 * i, 0, 0)) for i in range(12)
    ]
    out += [
        ("/lidar_front/scan", LASER_SCAN, T0 + i * 150 * MS, laser_scan(T0 + i * 150 * MS, [1.0, 2.0]))
        for i in range(7)
    ]
    return write_log(path, fmt, sorted(out, key=lambda e: e[2]))


def figures(path: Path) -> tuple[list[tuple[str, int]], int, int | None, int | None]:
    with open_log(path) as log:
        return [(t.name, t.count) for t in log.topics], log.message_count, log.start_ns, log.end_ns


def test_intact_summary_is_verified_and_used(tmp_path: Path) -> None:
    path = small_log(tmp_path / "ok.mcap")
    with open_log(path) as log:
        assert [(t.name, t.count) for t in log.topics] == [("/lidar_front/scan", 7), ("/odom", 12)]
        assert log.figures_from == "the summary section (CRC verified)"
        assert not log.findings


@pytest.mark.parametrize("where", ["topic", "start_time", "end_time", "channel_count"])
def test_flipped_summary_byte_gives_the_true_figures_and_says_so(tmp_path: Path, where: str) -> None:
    good = small_log(tmp_path / "good.mcap")
    bad = flip_summary_bit(good, tmp_path / "bad.mcap", where, "/lidar_front/scan")
    assert bad.read_bytes() != good.read_bytes()
    assert figures(bad) == figures(good) == ([("/lidar_front/scan", 7), ("/odom", 12)], 19, T0, T0 + 1100 * MS)
    with open_log(bad) as log:
        assert "data section" in log.figures_from
        kinds = [(f.kind, f.topic, f.count) for f in log.findings]
        assert kinds == [("summary_crc", "", 1)]
        assert "CRC" in next(iter(log.findings)).detail
        # the messages themselves are read from the data section, all of them, once
        assert sum(1 for _ in log.messages()) == 19


def test_footer_pointing_outside_the_file_falls_back_too(tmp_path: Path) -> None:
    good = small_log(tmp_path / "good.mcap")
    data = bytearray(good.read_bytes())
    struct.pack_into("<Q", data, len(data) - 8 - 29 + 9, len(data) + 1000)  # summary_start beyond the end
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    assert figures(bad) == figures(good)
    with open_log(bad) as log:
        assert [f.kind for f in log.findings] == ["summary_crc"]
        assert "outside the file" in next(iter(log.findings)).detail


@pytest.mark.parametrize("fmt", ["ros2", "ros2-mcap"])
def test_ros2_metadata_counts_are_counted_not_trusted(tmp_path: Path, fmt: str) -> None:
    bag = small_log(tmp_path / "bag", fmt)
    with open_log(bag) as log:
        assert not log.findings
        assert log.figures_from == "counted in the storage files (metadata.yaml agrees)"
    inflate_ros2_count(bag, "/odom", 999_251)
    with open_log(bag) as log:
        odom = log.topic("/odom")
        assert (odom.count, odom.claimed_count) == (12, 999_251)
        assert log.topic("/lidar_front/scan").claimed_count is None
        assert log.message_count == 19
        assert (log.start_ns, log.end_ns) == (T0, T0 + 1100 * MS)
        assert "metadata.yaml claims otherwise" in log.figures_from
        found = {(f.kind, f.topic) for f in log.findings}
        assert ("metadata_count", "/odom") in found
        assert ("metadata_count", "/lidar_front/scan") not in found
        assert sum(1 for m in log.messages(["/odom"])) == 12
