"""The reader checks what a log claims: MCAP summary CRC (issue 17 item 1), ROS 2 metadata counts (item 2)."""

from __future__ import annotations

import struct
from pathlib import Path

import pytest
import yaml

from fencesctl.io.reader import open_log
from fencesctl.testing_logs import LASER_SCAN, ODOMETRY, Entry, laser_scan, odometry, write_log

T0 = 1_700_000_000 * 10**9
MS = 1_000_000
STATISTICS = 0x0B
CHANNEL = 0x04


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


def summary_records(data: bytes) -> list[tuple[int, int, int]]:
    """``(opcode, content offset, content length)`` of the summary section's records (MCAP spec layout)."""
    summary_start = struct.unpack_from("<Q", data, len(data) - 8 - 29 + 9)[0]
    out = []
    pos = summary_start
    while pos < len(data) - 8 - 29:
        opcode = data[pos]
        length = struct.unpack_from("<Q", data, pos + 1)[0]
        out.append((opcode, pos + 9, length))
        pos += 9 + length
    return out


def flipped(src: Path, dst: Path, where: str) -> Path:
    """A copy of ``src`` with one bit flipped in the summary section: a topic name, a count or the start time."""
    data = bytearray(src.read_bytes())
    records = summary_records(bytes(data))
    if where == "topic":
        _, start, _length = next(
            r for r in records if r[0] == CHANNEL and b"/lidar_front/scan" in data[r[1] : r[1] + r[2]]
        )
        at = data.index(b"/lidar_front/scan", start) + len("/lidar_front/s")
    else:
        _, start, _ = next(r for r in records if r[0] == STATISTICS)
        # Statistics: message_count u64, schema u16, channel u32, attachment u32, metadata u32, chunk u32,
        # message_start_time u64, message_end_time u64, channel_message_counts (u32 length, then u16 id + u64 count)
        offsets = {"start_time": 26 + 4, "end_time": 34 + 4, "channel_count": 42 + 4 + 2 + 4}  # byte 4: +2^32
        at = start + offsets[where]
    data[at] ^= 0x01
    dst.write_bytes(bytes(data))
    return dst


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
    bad = flipped(good, tmp_path / "bad.mcap", where)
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


def inflate_metadata(bag: Path, topic: str, claim: int) -> None:
    meta = bag / "metadata.yaml"
    doc = yaml.safe_load(meta.read_text(encoding="utf-8"))
    info = doc["rosbag2_bagfile_information"]
    for entry in info["topics_with_message_count"]:
        if entry["topic_metadata"]["name"] == topic:
            entry["message_count"] = claim
    info["message_count"] += claim
    meta.write_text(yaml.safe_dump(doc), encoding="utf-8")


@pytest.mark.parametrize("fmt", ["ros2", "ros2-mcap"])
def test_ros2_metadata_counts_are_counted_not_trusted(tmp_path: Path, fmt: str) -> None:
    bag = small_log(tmp_path / "bag", fmt)
    with open_log(bag) as log:
        assert not log.findings
        assert log.figures_from == "counted in the storage files (metadata.yaml agrees)"
    inflate_metadata(bag, "/odom", 999_251)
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
