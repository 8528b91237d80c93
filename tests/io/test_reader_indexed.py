"""The indexed MCAP path (rosbags' storage reader) yields what mcap's own reader yields, or is not used."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import IndexType, Writer

from fencesctl.io.reader import _McapSource, open_log
from fencesctl.io.schemas import typestore
from fencesctl.testing_logs import LASER_SCAN, RANGE, laser_scan, range_msg

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"
T0 = 1_700_000_000_000_000_000


def _by_mcap(path: Path, topics: set[str]) -> list[tuple[str, int, bytes]]:
    with path.open("rb") as f:
        return [(c.topic, m.log_time, m.data) for _, c, m in make_reader(f).iter_messages(topics=sorted(topics))]


def _by_source(source: _McapSource, topics: set[str]) -> list[tuple[str, int, bytes]]:
    return [(ch.topic, t, bytes(data)) for ch, t, data in source._raw(topics)]


@pytest.mark.parametrize("pick", ["all", "readings", "poses"])
def test_street_sample_equals_mcap(pick: str) -> None:
    path = SAMPLES / "street.mcap"
    with open_log(path) as log:
        assert isinstance(log, _McapSource)
        names = {t.name for t in log.topics if t.decodable}
        topics = {
            "all": names,
            "readings": {n for n in names if "echoes" in n or "scan" in n},
            "poses": {n for n in names if n in ("/tf", "/odom", "/tf_static")},
        }[pick]
        assert log._indexed_reader(topics) is not None  # the fast path is the one under test
        assert _by_source(log, topics) == _by_mcap(path, topics)


def _scans_and_ranges(path: Path, *, index_types: IndexType, chunk_size: int = 600) -> None:
    """Interleaved scans and ranges over several chunks, two of them with equal log times."""
    store = typestore()
    with path.open("wb") as f:
        w = Writer(f, chunk_size=chunk_size, index_types=index_types)
        w.start(profile="ros2", library="test")
        ids = {}
        for topic, msgtype in (("/scan", LASER_SCAN), ("/us", RANGE)):
            text, _ = store.generate_msgdef(msgtype, ros_version=2)
            sid = w.register_schema(name=msgtype, encoding="ros2msg", data=text.encode())
            ids[topic] = w.register_channel(topic=topic, message_encoding="cdr", schema_id=sid)
        for i in range(40):
            t = T0 + (i // 2) * 1000  # pairs share a log time
            scan = bytes(store.serialize_cdr(laser_scan(t, np.arange(8.0) + i), LASER_SCAN))
            w.add_message(channel_id=ids["/scan"], log_time=t, publish_time=t, data=scan)
            echo = bytes(store.serialize_cdr(range_msg(t, 0.5 + i / 100), RANGE))
            w.add_message(channel_id=ids["/us"], log_time=t, publish_time=t, data=echo)
        w.finish()  # type: ignore[no-untyped-call]


def test_ties_and_chunks_keep_mcaps_order(tmp_path: Path) -> None:
    path = tmp_path / "ties.mcap"
    _scans_and_ranges(path, index_types=IndexType.ALL)
    with open_log(path) as log:
        assert isinstance(log, _McapSource)
        for topics in ({"/scan", "/us"}, {"/us"}):
            assert log._indexed_reader(topics) is not None
            assert _by_source(log, topics) == _by_mcap(path, topics)


def test_without_message_indexes_mcap_reads_everything(tmp_path: Path) -> None:
    path = tmp_path / "no_message_index.mcap"
    _scans_and_ranges(path, index_types=IndexType.CHUNK)  # chunk indexes, no message indexes
    with open_log(path) as log:
        assert isinstance(log, _McapSource)
        assert log._indexed_reader({"/scan"}) is None
        got = _by_source(log, {"/scan", "/us"})
    assert got == _by_mcap(path, {"/scan", "/us"})
    assert len(got) == 80
