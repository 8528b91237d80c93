"""Log reader: round trips over every container, foreign encodings, bad files, flat memory."""

from __future__ import annotations

import gc
import json
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from mcap.writer import IndexType, Writer
from rosbags.typesys.store import Typestore

from fencesctl.core.errors import LogReadError
from fencesctl.io import reader
from fencesctl.io.reader import detect_format, open_log
from fencesctl.io.schemas import ros1_typestore, typestore
from fencesctl.testing_logs import LASER_SCAN, RANGE, TF_MESSAGE, Entry, laser_scan, range_msg, tf_message, write_log

FORMATS = [
    ("mcap", "log.mcap", "mcap"),
    ("ros1", "log.bag", "ros1"),
    ("ros2", "bag2", "ros2-sqlite3"),
    ("ros2-mcap", "bag2m", "ros2-mcap"),
]
T0 = 1_700_000_000_000_000_000


def entries(n_scans: int = 4, beams: int = 5) -> list[Entry]:
    out: list[Entry] = []
    for i in range(n_scans):
        t = T0 + i * 100_000_000
        out.append(("/scan", LASER_SCAN, t, laser_scan(t, np.full(beams, 1.0 + i))))
        if i % 2 == 0:
            out.append(("/us", RANGE, t + 1, range_msg(t + 1, 0.5 + i)))
    out.append(("/tf", TF_MESSAGE, T0 + 50, tf_message([(T0 + 50, "odom", "base_link", 1.0, 2.0, 0.5)])))
    return sorted(out, key=lambda e: e[2])


@pytest.mark.parametrize(("fmt", "name", "expected"), FORMATS)
def test_round_trip_metadata_and_order(tmp_path: Path, fmt: str, name: str, expected: str) -> None:
    written = entries()
    path = write_log(tmp_path / name, fmt, written)
    assert detect_format(path) == expected
    with open_log(path) as log:
        assert log.format == expected
        assert {t.name: (t.msgtype, t.count) for t in log.topics} == {
            "/scan": (LASER_SCAN, 4),
            "/us": (RANGE, 2),
            "/tf": (TF_MESSAGE, 1),
        }
        assert all(t.decodable for t in log.topics)
        assert log.start_ns == written[0][2]
        assert log.end_ns == written[-1][2]
        assert log.message_count == len(written)
        msgs = list(log.messages())
    assert [m.log_time_ns for m in msgs] == [e[2] for e in written]
    assert [m.topic for m in msgs] == [e[0] for e in written]
    scans = [m for m in msgs if m.topic == "/scan"]
    assert [m.index for m in scans] == [0, 1, 2, 3]
    assert [float(m.msg.ranges[0]) for m in scans] == [1.0, 2.0, 3.0, 4.0]
    tf = next(m for m in msgs if m.topic == "/tf")
    assert tf.msg.transforms[0].child_frame_id == "base_link"


@pytest.mark.parametrize(("fmt", "name", "expected"), FORMATS)
def test_topic_filter_keeps_per_topic_index(tmp_path: Path, fmt: str, name: str, expected: str) -> None:
    path = write_log(tmp_path / name, fmt, entries())
    with open_log(path) as log:
        us = list(log.messages(["/us"]))
        with pytest.raises(LogReadError, match=r"no topic '/nope'"):
            list(log.messages(["/nope"]))
    assert [m.topic for m in us] == ["/us", "/us"]
    assert [m.index for m in us] == [0, 1]
    assert [float(m.msg.range) for m in us] == [0.5, 2.5]


def _mcap_with_json(path: Path, *, indexed: bool = True) -> None:
    store = typestore()
    msgdef, _ = store.generate_msgdef(LASER_SCAN, ros_version=2)
    with path.open("wb") as f:
        kw: dict[str, object] = (
            {} if indexed else {"use_chunking": False, "index_types": IndexType.NONE, "use_summary_offsets": False}
        )
        w = Writer(f, **kw)  # type: ignore[arg-type]
        w.start(profile="", library="test")
        s_cdr = w.register_schema(name=LASER_SCAN, encoding="ros2msg", data=msgdef.encode())
        s_json = w.register_schema(name="foxglove.SceneUpdate", encoding="jsonschema", data=b"{}")
        c_cdr = w.register_channel(topic="/scan", message_encoding="cdr", schema_id=s_cdr)
        c_json = w.register_channel(topic="/viz", message_encoding="json", schema_id=s_json)
        for i in range(3):
            t = T0 + i
            data = bytes(store.serialize_cdr(laser_scan(t, [1.0, 2.0]), LASER_SCAN))
            w.add_message(channel_id=c_cdr, log_time=t, publish_time=t, data=data)
            w.add_message(channel_id=c_json, log_time=t, publish_time=t, data=json.dumps({"i": i}).encode())
        w.finish()  # type: ignore[no-untyped-call]


@pytest.mark.parametrize("indexed", [True, False])
def test_json_channels_are_listed_and_skipped(tmp_path: Path, indexed: bool) -> None:
    path = tmp_path / "viz.mcap"
    _mcap_with_json(path, indexed=indexed)
    with open_log(path) as log:
        topics = {t.name: t for t in log.topics}
        assert topics["/viz"].encoding == "json"
        assert not topics["/viz"].decodable
        assert topics["/viz"].count == 3
        assert topics["/scan"].decodable
        got = list(log.messages())
        with pytest.raises(LogReadError, match=r"'/viz'.*cannot be decoded"):
            list(log.messages(["/viz"]))
    assert [m.topic for m in got] == ["/scan"] * 3
    assert [m.log_time_ns for m in got] == [T0, T0 + 1, T0 + 2]


def _mcap_scans(path: Path, n: int, *, chunk_size: int) -> None:
    store = typestore()
    msgdef, _ = store.generate_msgdef(LASER_SCAN, ros_version=2)
    with path.open("wb") as f:
        w = Writer(f, chunk_size=chunk_size)
        w.start(profile="ros2", library="test")
        sid = w.register_schema(name=LASER_SCAN, encoding="ros2msg", data=msgdef.encode())
        cid = w.register_channel(topic="/scan", message_encoding="cdr", schema_id=sid)
        for i in range(n):
            data = bytes(store.serialize_cdr(laser_scan(T0 + i, np.arange(50.0) + i), LASER_SCAN))
            w.add_message(channel_id=cid, log_time=T0 + i, publish_time=T0 + i, data=data)
        w.finish()  # type: ignore[no-untyped-call]


def test_truncated_mcap_errors_or_recovers(tmp_path: Path) -> None:
    full = tmp_path / "full.mcap"
    _mcap_scans(full, 200, chunk_size=4096)  # many small chunks
    data = full.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(LogReadError, match=r"cut\.mcap: truncated or corrupt MCAP"):
        open_log(cut)
    with open_log(cut, recover=True) as log:
        assert any("cut or corrupt" in p for p in log.problems)
        assert log.topic("/scan").count == sum(1 for _ in log.messages())
        stamps = [m.log_time_ns for m in log.messages()]
    # every complete chunk before the cut is read, in order; the rest is gone
    assert 50 < len(stamps) < 200
    assert stamps == list(range(T0, T0 + len(stamps)))


@pytest.mark.parametrize(
    ("name", "content", "pattern"),
    [
        ("random.mcap", bytes(range(256)) * 8, r"random\.mcap: not a log"),
        ("empty.mcap", b"", r"empty\.mcap: empty file"),
        ("garbage.bag", b"#ROSBAG V2.0\n" + b"\x07" * 300, r"garbage\.bag: cannot read ROS 1 bag"),
        ("magic_only.mcap", b"\x89MCAP0\r\n" + b"\x01" * 40, r"magic_only\.mcap"),
    ],
)
def test_bad_files_raise_log_read_error(tmp_path: Path, name: str, content: bytes, pattern: str) -> None:
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(LogReadError, match=pattern):
        open_log(path)


def test_missing_path_and_plain_folder(tmp_path: Path) -> None:
    with pytest.raises(LogReadError, match=r"no such file or folder"):
        open_log(tmp_path / "missing.mcap")
    with pytest.raises(LogReadError, match=r"no metadata\.yaml"):
        open_log(tmp_path)


def test_corrupt_message_names_topic_and_index(tmp_path: Path) -> None:
    path = tmp_path / "bad.mcap"
    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="test")
        msgdef, _ = typestore().generate_msgdef(LASER_SCAN, ros_version=2)
        sid = w.register_schema(name=LASER_SCAN, encoding="ros2msg", data=msgdef.encode())
        cid = w.register_channel(topic="/scan", message_encoding="cdr", schema_id=sid)
        good = bytes(typestore().serialize_cdr(laser_scan(T0, [1.0]), LASER_SCAN))
        w.add_message(channel_id=cid, log_time=T0, publish_time=T0, data=good)
        w.add_message(channel_id=cid, log_time=T0 + 1, publish_time=T0 + 1, data=b"\x00\x01\x00\x00\xff")
        w.finish()  # type: ignore[no-untyped-call]
    with open_log(path) as log, pytest.raises(LogReadError, match=r"topic '/scan' message 1: cannot deserialise"):
        list(log.messages())


def _peak_bytes_while_reading(path: Path) -> tuple[int, int]:
    gc.collect()
    with open_log(path) as log:
        tracemalloc.start()
        n = 0
        for m in log.messages():
            n += int(m.msg.ranges.size > 0)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    return peak, n


@pytest.mark.parametrize(("fmt", "name"), [("mcap", "m.mcap"), ("ros1", "m.bag"), ("ros2", "m_db")])
def test_memory_stays_flat_for_a_ten_times_longer_log(tmp_path: Path, fmt: str, name: str) -> None:
    beams = 4000  # 16 kB per scan
    ranges = np.linspace(1.0, 9.0, beams)
    short = write_log(
        tmp_path / f"short_{name}", fmt, [("/scan", LASER_SCAN, T0 + i, laser_scan(T0 + i, ranges)) for i in range(100)]
    )
    long = write_log(
        tmp_path / f"long_{name}", fmt, [("/scan", LASER_SCAN, T0 + i, laser_scan(T0 + i, ranges)) for i in range(1000)]
    )
    peak1, n1 = _peak_bytes_while_reading(short)
    peak10, n10 = _peak_bytes_while_reading(long)
    assert (n1, n10) == (100, 1000)
    # the long log holds 16 MB of scans; reading it must not hold them
    assert peak10 < 2 * peak1 + 1_000_000, (peak1, peak10)


def _mcap_one_scan(path: Path, *, encoding: str, schema_text: bytes) -> None:
    """An MCAP file with one LaserScan on ``/scan`` in ``encoding`` (``cdr`` or ``ros1``)."""
    ros1 = encoding == "ros1"
    store = ros1_typestore() if ros1 else typestore()
    message = laser_scan(T0, np.arange(5.0) + 1.0)
    if ros1:
        message = ros1_typestore().types[LASER_SCAN](**{**message.__dict__, "header": _ros1_header(message.header)})
    data = bytes(store.serialize_ros1(message, LASER_SCAN) if ros1 else store.serialize_cdr(message, LASER_SCAN))
    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="ros1" if ros1 else "ros2", library="test")
        sid = w.register_schema(name=LASER_SCAN, encoding="ros1msg" if ros1 else "ros2msg", data=schema_text)
        cid = w.register_channel(topic="/scan", message_encoding=encoding, schema_id=sid)
        w.add_message(channel_id=cid, log_time=T0, publish_time=T0, data=data)
        w.finish()  # type: ignore[no-untyped-call]


def _ros1_header(header: object) -> object:
    types = ros1_typestore().types
    return types["std_msgs/msg/Header"](seq=0, stamp=header.stamp, frame_id=header.frame_id)  # type: ignore[attr-defined]


@pytest.mark.parametrize(
    ("encoding", "own_schema", "ros1_store_built"),
    [("cdr", True, False), ("cdr", False, False), ("ros1", False, True)],
)
def test_the_ros1_store_is_built_only_for_a_ros1_type_the_file_does_not_define(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, encoding: str, own_schema: bool, ros1_store_built: bool
) -> None:
    path = tmp_path / "scan.mcap"
    text = typestore().generate_msgdef(LASER_SCAN, ros_version=2)[0].encode() if own_schema else b""
    _mcap_one_scan(path, encoding=encoding, schema_text=text)
    calls: list[int] = []

    def counted() -> Typestore:
        calls.append(1)
        return ros1_typestore()

    monkeypatch.setattr(reader, "ros1_typestore", counted)
    with open_log(path) as log:
        (message,) = list(log.messages(["/scan"]))
    assert message.msg.ranges.tolist() == [1.0, 2.0, 3.0, 4.0, 5.0]  # decoded by the file's or a default store
    assert bool(calls) == ros1_store_built
