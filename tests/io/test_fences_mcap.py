"""Fences -> MCAP -> back, through our reader, rosbags' AnyReader and mcap's ROS 2 decoder."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from fencesctl.core import ContourClass, ContourKind, Fences, GridSpec, Label, LogReadError, OutputError, StampedPose
from fencesctl.io import foxglove
from fencesctl.io.fences_mcap import (
    FOXGLOVE_GRID_TOPIC,
    GRID_TOPIC,
    TF_TOPIC,
    FencesMcapWriter,
    fences_topic,
    foxglove_views_path,
    occupancy_values,
    read_fences_mcap,
    scene_topic,
)
from fencesctl.io.schemas import FENCES_MSGTYPE, typestore
from fencesctl.testing import assert_fences_equal, fences_sets, sample_fences


def write_sets(path: Path, sets: list[Fences], *, foxglove_views: bool = True) -> None:
    with FencesMcapWriter(path, foxglove=foxglove_views) as out:
        for fences in sets:
            out.write(fences)


def test_topic_rule() -> None:
    assert fences_topic("fused") == "/fences/fused"
    assert fences_topic("lidar_front") == "/fences/sensor/lidar_front"
    assert fences_topic("us-fl 2") == "/fences/sensor/us_fl_2"
    assert scene_topic("fused") == "/fences/fused/scene"
    with pytest.raises(OutputError):
        fences_topic("")


def test_round_trip_in_log_time_order(tmp_path: Path) -> None:
    path = tmp_path / "fences.mcap"
    late = dataclasses.replace(sample_fences(stamp_ns=3_000_000_001, source="lidar"), viewpoint=(1.5, -2.0, 0.25))
    early = sample_fences(stamp_ns=2_500_000_000, source="fused", frame_id="map")
    mid = Fences.empty(stamp_ns=2_700_000_000, frame_id="base_link", source="us_fl")
    write_sets(path, [late, early, mid])
    back = list(read_fences_mcap(path))
    assert [f.stamp_ns for f in back] == [2_500_000_000, 2_700_000_000, 3_000_000_001]
    for got, want in zip(back, [early, mid, late], strict=True):
        assert_fences_equal(got, want)
    only = list(read_fences_mcap(path, sources={"lidar", "us_fl"}))
    assert [f.source for f in only] == ["us_fl", "lidar"]


def test_rosbags_anyreader_reads_every_channel(tmp_path: Path) -> None:
    path = tmp_path / "fences.mcap"
    a = sample_fences(stamp_ns=10, source="lidar")
    b = sample_fences(stamp_ns=20, source="fused")
    spec = GridSpec(-1.0, -2.0, 0.5, 2, 3, "map")
    with FencesMcapWriter(path) as out:
        out.write(a)
        out.write(b)
        out.write_grid(np.full(spec.shape, 0.25), spec, stamp_ns=30)
    with AnyReader([path], default_typestore=typestore()) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        assert topics == {
            "/fences/sensor/lidar": FENCES_MSGTYPE,
            "/fences/fused": FENCES_MSGTYPE,
            GRID_TOPIC: "nav_msgs/msg/OccupancyGrid",
        }
        fences_msgs: list[tuple[int, Any]] = [
            (t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages() if c.msgtype == FENCES_MSGTYPE
        ]
    assert [t for t, _ in fences_msgs] == [10, 20]
    msg = fences_msgs[0][1]
    assert msg.source == "lidar"
    assert msg.header.frame_id == "base_link"
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (0, 10)
    np.testing.assert_array_equal(msg.x_m, a.coords[:, 0])
    np.testing.assert_array_equal(msg.y_m, a.coords[:, 1])
    np.testing.assert_array_equal(msg.contour_offsets, a.offsets)
    np.testing.assert_array_equal(msg.parent_id, a.parent_id)
    assert msg.kind.tolist() == [msg.KIND_POLYGON, msg.KIND_POLYGON, msg.KIND_POLYLINE]


def test_mcap_ros2_decoder_reads_fences_and_grid(tmp_path: Path) -> None:
    path = tmp_path / "fences.mcap"
    a = sample_fences(stamp_ns=1_500_000_000, source="fused")
    spec = GridSpec(2.0, 3.0, 0.25, 2, 3, "map")
    p = np.array([[0.0, 0.5, 1.0], [0.254, 0.9, 0.5]])
    observed = np.array([[True, True, True], [True, True, False]])
    with FencesMcapWriter(path, foxglove=False) as out:
        out.write(a)
        out.write_grid(p, spec, stamp_ns=2_000_000_000, observed=observed)
    assert not foxglove_views_path(path).exists()
    with path.open("rb") as stream:
        decoded = list(make_reader(stream, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    (s1, c1, m1, fences_msg), (s2, c2, m2, grid) = decoded
    assert s1 is not None
    assert s2 is not None
    assert (s1.name, s1.encoding, c1.message_encoding, c1.topic) == (FENCES_MSGTYPE, "ros2msg", "cdr", "/fences/fused")
    assert m1.log_time == 1_500_000_000
    assert list(fences_msg.x_m) == a.coords[:, 0].tolist()
    assert list(fences_msg.existence) == a.existence.tolist()
    assert list(fences_msg.label) == a.label.tolist()
    assert (s2.name, c2.topic, m2.log_time) == ("nav_msgs/msg/OccupancyGrid", GRID_TOPIC, 2_000_000_000)
    assert (grid.info.width, grid.info.height) == (3, 2)
    assert (grid.info.origin.position.x, grid.info.origin.position.y) == (2.0, 3.0)
    assert math.isclose(grid.info.resolution, 0.25)
    # row-major from cell [0, 0]; 0.5 exactly and unobserved cells are unknown
    assert list(grid.data) == [0, -1, 100, 25, 90, -1]


def test_occupancy_values() -> None:
    p = np.array([[0.0, 0.004, 0.006, 0.5, 0.5000001, 1.0, np.nan]])
    assert occupancy_values(p).tolist() == [[0, 0, 1, -1, 50, 100, -1]]
    mask = np.array([[True, False, True, True, True, True, True]])
    assert occupancy_values(p, mask).tolist() == [[0, -1, 1, -1, 50, 100, -1]]


def _views(path: Path) -> dict[str, tuple[Any, Any, Any]]:
    """Every message of a views file decoded by mcap's protobuf decoder from the file's own schemas."""
    from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoderFactory

    with path.open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[ProtobufDecoderFactory()])
        return {c.topic: (s, c, decoded) for s, c, _, decoded in reader.iter_decoded_messages()}


def test_foxglove_views(tmp_path: Path) -> None:
    path = tmp_path / "fences.mcap"
    a = sample_fences(stamp_ns=7, source="lidar")
    spec = GridSpec(0.0, 0.0, 0.5, 2, 2, "map")
    p = np.array([[0.1, 0.5], [0.9, 0.3]])
    with FencesMcapWriter(path) as out:
        out.write(a)
        out.write_grid(p, spec, stamp_ns=8, observed=np.array([[True, True], [True, False]]))
        out.write_poses([StampedPose(9, "map", "base_link", 1.0, 2.0, math.pi / 2)])
    views = foxglove_views_path(path)
    assert views.name == "fences.foxglove.mcap"
    messages = _views(views)
    assert set(messages) == {scene_topic("lidar"), FOXGLOVE_GRID_TOPIC, TF_TOPIC}
    for schema, channel, _ in messages.values():
        assert (schema.encoding, channel.message_encoding) == ("protobuf", "protobuf")
    schema, _, scene = messages[scene_topic("lidar")]
    assert schema.name == foxglove.SCENE_UPDATE
    (entity,) = scene.entities
    assert (entity.id, entity.frame_id) == ("lidar", "base_link")
    assert (entity.timestamp.seconds, entity.timestamp.nanos) == (0, 7)
    outer, hole, line = entity.lines
    loop, strip = 1, 0  # foxglove.LinePrimitive.Type
    assert (outer.type, hole.type, line.type) == (loop, loop, strip)
    assert [(q.x, q.y, q.z) for q in outer.points] == [(-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0)]
    np.testing.assert_allclose([[q.x, q.y] for q in line.points], a.coords[8:], atol=0.5 / 4096)  # view grid
    # free space cyan, field-of-view vertices lighter; obstacles red; alpha = existence
    rgba = [(c.r, c.g, c.b, c.a) for c in (outer.colors[0], hole.colors[0], line.colors[0])]
    alpha = round(0.7 * 256) / 256  # to 1/256
    assert rgba == [(0.5, 1.0, 1.0, alpha), (0.0, 1.0, 1.0, alpha), (1.0, 0.0, 0.0, 0.5)]
    assert len(line.colors) == len(line.points) == 3
    assert line.thickness == pytest.approx(0.1)  # 2 * sigma_m of 0.05
    schema, _, grid = messages[FOXGLOVE_GRID_TOPIC]
    assert schema.name == foxglove.GRID
    assert (grid.column_count, grid.row_stride, grid.cell_stride) == (2, 8, 4)
    assert [(f.name, f.offset, f.type) for f in grid.fields] == [("probability", 0, 7)]  # 7 = FLOAT32
    cells = np.frombuffer(grid.data, dtype="<f4").reshape(2, 2)
    np.testing.assert_array_equal(cells[0], np.array([0.1, 0.5], dtype=np.float32))
    assert cells[1, 0] == np.float32(0.9)
    assert np.isnan(cells[1, 1])
    schema, _, tf = messages[TF_TOPIC]
    assert schema.name == foxglove.FRAME_TRANSFORMS
    (transform,) = tf.transforms
    assert (transform.parent_frame_id, transform.child_frame_id) == ("map", "base_link")
    assert transform.rotation.z == pytest.approx(math.sqrt(0.5))
    assert transform.rotation.w == pytest.approx(math.sqrt(0.5))
    # the views are not Fences channels
    assert list(read_fences_mcap(views)) == []


@settings(max_examples=50, deadline=None)
@given(fences=fences_sets(max_contours=5, coord_limit_m=1e7))
def test_scene_update_carries_every_vertex_on_the_view_grid(
    fences: Fences, tmp_path_factory: pytest.TempPathFactory
) -> None:
    path = tmp_path_factory.mktemp("views") / "f.mcap"
    with FencesMcapWriter(path) as out:
        out.write(fences)
    ((_, _, scene),) = _views(foxglove_views_path(path)).values()
    lines = scene.entities[0].lines
    assert len(lines) == fences.n_contours
    code, alpha = foxglove.vertex_colors(fences)
    for k, line in enumerate(lines):
        sl = fences.contour_slice(k)
        got = np.array([(q.x, q.y) for q in line.points])
        assert np.all(np.abs(got - fences.coords[sl]) <= 0.5 * foxglove.VIEW_GRID_M)
        assert np.array_equal(got / foxglove.VIEW_GRID_M, np.round(got / foxglove.VIEW_GRID_M))
        want = [
            (*foxglove.PALETTE[c], round(a * 256) / 256)
            for c, a in zip(code[sl].tolist(), alpha[sl].tolist(), strict=True)
        ]
        assert [(c.r, c.g, c.b, c.a) for c in line.colors] == want


def test_reader_skips_foreign_channels(tmp_path: Path) -> None:
    from fencesctl.io.logwriter import open_log_writer

    path = tmp_path / "mixed.mcap"
    a = sample_fences(stamp_ns=5, source="fused")
    store = typestore()
    with open_log_writer(path, "mcap") as log:
        log.add_topic("/chatter", "std_msgs/msg/String")
        log.write("/chatter", 1, store.types["std_msgs/msg/String"](data="hi"))
        log.add_topic("/fences/fused", FENCES_MSGTYPE)
        from fencesctl.io.fences_mcap import _to_message

        log.write("/fences/fused", 5, _to_message(a, 0))
    (back,) = read_fences_mcap(path)
    assert_fences_equal(back, a)


def test_bad_stamp_and_outside_with(tmp_path: Path) -> None:
    path = tmp_path / "f.mcap"
    writer = FencesMcapWriter(path)
    with pytest.raises(OutputError, match="outside"):
        writer.write(sample_fences())
    with pytest.raises(OutputError, match="negative"), FencesMcapWriter(path) as out:
        out.write(sample_fences(stamp_ns=-1))
    assert not path.exists()


def test_corrupt_and_truncated_files(tmp_path: Path) -> None:
    good = tmp_path / "good.mcap"
    write_sets(good, [sample_fences(stamp_ns=i) for i in range(3)], foxglove_views=False)
    data = good.read_bytes()
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    with pytest.raises(LogReadError, match=r"junk\.mcap"):
        list(read_fences_mcap(junk))
    truncated = tmp_path / "truncated.mcap"
    truncated.write_bytes(data[: len(data) // 2])
    with pytest.raises(LogReadError, match=r"truncated\.mcap"):
        list(read_fences_mcap(truncated))
    with pytest.raises(LogReadError, match=r"missing\.mcap"):
        list(read_fences_mcap(tmp_path / "missing.mcap"))


def test_invalid_fences_message_is_named(tmp_path: Path) -> None:
    from fencesctl.io.logwriter import open_log_writer

    path = tmp_path / "bad.mcap"
    store = typestore()
    types = store.types
    bad = types[FENCES_MSGTYPE](
        header=types["std_msgs/msg/Header"](stamp=types["builtin_interfaces/msg/Time"](sec=1, nanosec=0), frame_id="m"),
        set_id=0,
        source="lidar",
        viewpoint=np.zeros(0),
        x_m=np.zeros(2),
        y_m=np.zeros(2),
        sigma_m=np.zeros(2),
        existence=np.array([0.5, 1.5]),  # out of range
        label=np.zeros(2, np.uint8),
        contour_offsets=np.array([0, 2]),
        kind=np.array([ContourKind.POLYLINE], np.uint8),
        contour_class=np.array([ContourClass.OBSTACLE], np.uint8),
        contour_id=np.array([4]),
        parent_id=np.array([-1]),
    )
    with open_log_writer(path, "mcap") as log:
        log.add_topic("/fences/sensor/lidar", FENCES_MSGTYPE)
        log.write("/fences/sensor/lidar", 1_000_000_000, bad)
    with pytest.raises(LogReadError, match=r"bad\.mcap: topic /fences/sensor/lidar, message 0.*existence"):
        list(read_fences_mcap(path))


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(sets=st.lists(fences_sets(), min_size=1, max_size=4))
def test_hypothesis_round_trip(tmp_path: Path, sets: list[Fences]) -> None:
    path = tmp_path / "h.mcap"
    write_sets(path, sets)
    back = list(read_fences_mcap(path))
    order = sorted(range(len(sets)), key=lambda i: sets[i].stamp_ns)  # log-time order, stable for ties
    assert len(back) == len(sets)
    by_key: dict[tuple[int, str], list[Fences]] = {}
    for f in back:
        by_key.setdefault((f.stamp_ns, f.source), []).append(f)
    for i in order:
        want = sets[i]
        candidates = by_key[(want.stamp_ns, want.source)]
        assert any(_equal(got, want) for got in candidates)
    assert [f.stamp_ns for f in back] == sorted(f.stamp_ns for f in sets)
    assert all(int(v) in (Label.OBSTACLE, Label.FIELD_OF_VIEW) for f in back for v in f.label)


def _equal(a: Fences, b: Fences) -> bool:
    try:
        assert_fences_equal(a, b)
    except AssertionError:
        return False
    return True


def test_profiles_match_the_channels(tmp_path: Path) -> None:
    path = tmp_path / "fences.mcap"
    with FencesMcapWriter(path) as out:
        out.write(sample_fences())
    for file, profile in ((path, "ros2"), (foxglove_views_path(path), "")):
        with file.open("rb") as stream:
            reader = make_reader(stream)
            assert reader.get_header().profile == profile, file.name
            summary = reader.get_summary()
            assert summary is not None
            encodings = {s.encoding for s in summary.schemas.values()}
        assert encodings == ({"ros2msg"} if profile == "ros2" else {"protobuf"})


def _fences_messages(path: Path) -> list[Any]:
    store = typestore()
    with path.open("rb") as stream:
        return [store.deserialize_cdr(m.data, FENCES_MSGTYPE) for _, _, m in make_reader(stream).iter_messages()]


def test_set_id_numbers_the_messages(tmp_path: Path) -> None:
    path = tmp_path / "fences.mcap"
    fences = sample_fences(stamp_ns=7, source="fused")
    with FencesMcapWriter(path, foxglove=False) as out:
        out.write(fences)
        out.write(fences)  # identical messages stay two sets, told apart by set_id
        out.write(fences, set_id=41)
    assert [msg.set_id for msg in _fences_messages(path)] == [0, 1, 41]
    assert len(list(read_fences_mcap(path))) == 3


def test_outputs_give_a_set_the_same_id_everywhere(tmp_path: Path) -> None:
    from fencesctl.io.fences_files import FencesOutputs

    with FencesOutputs(tmp_path, foxglove=False, table_sources={"fused"}) as out:
        out.write(sample_fences(source="lidar"))
        out.write(sample_fences(source="fused"))
    by_source = {msg.source: msg.set_id for msg in _fences_messages(tmp_path / "fences.mcap")}
    assert by_source == {"lidar": 0, "fused": 1}
    import pandas as pd

    c = pd.read_parquet(tmp_path / "contours.parquet")
    assert set(c["source"]) == {"fused"}
    assert set(c["set_id"]) == {1}


def test_files_of_an_older_definition_stay_readable(tmp_path: Path) -> None:
    # the schema before set_id: decoded by the definition the file carries, not by ours
    from mcap.writer import Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from fencesctl.io.fences_mcap import _to_message
    from fencesctl.io.schemas import message_definitions

    old_text = "\n".join(line for line in message_definitions()[FENCES_MSGTYPE].splitlines() if "set_id" not in line)
    old = get_typestore(Stores.ROS2_HUMBLE)
    old.register(get_types_from_msg(old_text, FENCES_MSGTYPE))
    fences = sample_fences(stamp_ns=3, source="fused")
    new = _to_message(fences, 0)
    fields = {name: getattr(new, name) for name, _ in old.fielddefs[FENCES_MSGTYPE][1]}
    message = old.types[FENCES_MSGTYPE](**fields)
    path = tmp_path / "old.mcap"
    with path.open("wb") as stream:
        writer = Writer(stream)
        writer.start(profile="ros2", library="old fencesctl")
        schema_id = writer.register_schema(
            name=FENCES_MSGTYPE, encoding="ros2msg", data=old.generate_msgdef(FENCES_MSGTYPE, ros_version=2)[0].encode()
        )
        channel = writer.register_channel(topic="/fences/fused", message_encoding="cdr", schema_id=schema_id)
        writer.add_message(channel, log_time=3, publish_time=3, data=bytes(old.serialize_cdr(message, FENCES_MSGTYPE)))
        writer.finish()  # type: ignore[no-untyped-call]
    (back,) = read_fences_mcap(path)
    assert_fences_equal(back, fences)
