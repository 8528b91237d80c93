"""The SceneUpdate written from the columns equals the foxglove SDK's own encoding, byte for byte."""

from __future__ import annotations

import dataclasses
import itertools
from pathlib import Path

import numpy as np
import pytest
from foxglove import messages as fm
from google.protobuf import descriptor_pb2, descriptor_pool  # type: ignore[import-untyped]
from hypothesis import given, settings
from hypothesis import strategies as st

from fencesctl.core import ContourClass, ContourKind, Fences, Label
from fencesctl.io import foxglove, scene_wire
from fencesctl.testing import fences_sets, sample_fences

ROOT = Path(__file__).resolve().parents[2]


def _variants(fences: Fences) -> list[bytes]:
    out = [foxglove.scene_update(fences, compiled=False)]
    if scene_wire.kernel_available():
        out.append(foxglove.scene_update(fences, compiled=True))
    return out


def _assert_sdk_bytes(fences: Fences) -> None:
    want = foxglove.scene_update_sdk(fences)
    for got in _variants(fences):
        assert got == want


def test_tags_are_the_sdk_schema_field_numbers() -> None:
    pool = descriptor_pool.DescriptorPool()
    for f in descriptor_pb2.FileDescriptorSet.FromString(bytes(fm.SceneUpdate.get_schema().data)).file:
        pool.Add(f)
    wire = {1: 1, 11: 2}  # TYPE_DOUBLE -> 64-bit, TYPE_MESSAGE -> length-delimited
    for name, tag in scene_wire.TAGS.items():
        message, field = name.rsplit(".", 1)
        fd = pool.FindMessageTypeByName(f"foxglove.{message}").fields_by_name[field]
        assert tag == fd.number << 3 | wire[fd.type], name


def test_varint() -> None:
    assert [scene_wire.varint(v) for v in (0, 1, 127, 128, 300, 2**21)] == [
        b"\x00",
        b"\x01",
        b"\x7f",
        b"\x80\x01",
        b"\xac\x02",
        b"\x80\x80\x80\x01",
    ]


def test_hand_built_sets_with_zeros_equal_the_sdk() -> None:
    base = sample_fences(stamp_ns=1_500_000_007, source="lidar")
    _assert_sdk_bytes(base)
    coords = base.coords.copy()
    coords[0] = (0.0, 0.0)  # both coordinates left out
    coords[1] = (-0.0, 3.0)  # -0.0 is a default value too
    coords[2, 1] = 1e-5  # rounds to 0 on the view grid
    coords[3, 0] = -1e-5  # rounds to -0.0
    _assert_sdk_bytes(dataclasses.replace(base, coords=coords))
    _assert_sdk_bytes(Fences.empty(stamp_ns=0, frame_id="", source="us"))


def test_long_line_needs_a_multi_byte_length() -> None:
    n = 5000
    angle = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    fences = Fences(
        coords=np.column_stack([np.cos(angle), np.sin(angle)]) * 10.0,
        offsets=np.array([0, n]),
        sigma_m=np.full(n, 0.05),
        existence=np.linspace(0.0, 1.0, n),
        label=np.where(np.arange(n) % 3 == 0, Label.FIELD_OF_VIEW, Label.OBSTACLE).astype(np.int8),
        kind=np.array([ContourKind.POLYGON], dtype=np.int8),
        contour_class=np.array([ContourClass.FREE_SPACE], dtype=np.int8),
        contour_id=np.array([7]),
        parent_id=np.array([-1]),
        stamp_ns=3,
        frame_id="map",
        source="fused",
    )
    _assert_sdk_bytes(fences)


@settings(max_examples=60, deadline=None)
@given(fences=fences_sets(max_contours=6, coord_limit_m=1e7))
def test_hypothesis_sets_equal_the_sdk(fences: Fences) -> None:
    _assert_sdk_bytes(fences)


@pytest.mark.parametrize("log", ["street.mcap", "car_park.bag"])
def test_sample_log_sets_equal_the_sdk(log: str) -> None:
    from fencesctl.io.reader import open_log
    from fencesctl.pipeline.config import load_config
    from fencesctl.pipeline.sensor_stage import SensorStage

    with open_log(ROOT / "sample_logs" / log) as source:
        sets = list(itertools.islice(SensorStage(source, load_config(None)), 600))
    assert len(sets) == 600
    assert {ContourClass.FREE_SPACE, ContourClass.OBSTACLE} <= {int(c) for f in sets for c in f.contour_class}
    for fences in sets[::5]:
        _assert_sdk_bytes(fences)
    assert foxglove.scene_updates(sets) == [foxglove.scene_update_sdk(f) for f in sets]


@settings(max_examples=40, deadline=None)
@given(sets=st.lists(fences_sets(max_contours=4, coord_limit_m=1e7), max_size=6))
def test_scene_updates_of_many_sets_equal_one_update_per_set(sets: list[Fences]) -> None:
    # empty sets among them; the per-contour sums of the pooled columns are the per-set sums
    sets = [*sets, Fences.empty(stamp_ns=5, source="empty")]
    assert foxglove.scene_updates(sets) == [foxglove.scene_update_sdk(f) for f in sets]
    assert foxglove.scene_updates([]) == []


def test_scene_updates_without_kernels_take_the_sdk(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(scene_wire, "kernel_available", lambda: False)
    sets = [sample_fences(), sample_fences(stamp_ns=7, source="other")]
    assert foxglove.scene_updates(sets) == [foxglove.scene_update_sdk(f) for f in sets]
