"""``LidarModel.convert_many`` gives the sets and counters of ``convert_counted`` scan by scan."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fencesctl.core import Fences, LaserScanReading
from fencesctl.io.decode import iter_readings
from fencesctl.io.reader import open_log
from fencesctl.sensors import LidarModel, LidarParams
from fencesctl.sensors.lidar_batch import _convert_group, _line_vertices

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"
INF, NAN = math.inf, math.nan


def assert_same(a: Fences, b: Fences) -> None:
    assert (a.stamp_ns, a.frame_id, a.source, a.viewpoint) == (b.stamp_ns, b.frame_id, b.source, b.viewpoint)
    np.testing.assert_array_equal(a.offsets, b.offsets)
    np.testing.assert_allclose(a.coords, b.coords, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.sigma_m, b.sigma_m, rtol=0, atol=1e-15)
    np.testing.assert_allclose(a.existence, b.existence, rtol=0, atol=1e-15)
    for name in ("label", "kind", "contour_class", "contour_id", "parent_id"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def check(model: LidarModel, readings: list[LaserScanReading]) -> None:
    batched = model.convert_many(readings, source="lidar")
    assert len(batched) == len(readings)
    for got, reading in zip(batched, readings, strict=True):
        want = model.convert_counted(reading, source="lidar")
        assert dict(got.counts) == dict(want.counts)
        assert_same(got.fences, want.fences)


@pytest.mark.parametrize("log", ["street.mcap", "car_park.bag", "indoor"])
def test_sample_log_scans(log: str) -> None:
    with open_log(SAMPLES / log) as source:
        topics = [t.name for t in source.topics if t.msgtype.endswith("LaserScan")]
        readings = [r for r in itertools.islice(iter_readings(source, topics), 80) if isinstance(r, LaserScanReading)]
    assert len(readings) > 10
    model = LidarModel()
    check(model, readings)
    # the common case really goes through the batched path
    assert all(c is not None for c in _convert_group(model, readings[:5], "lidar"))


def scan(ranges: list[float], stamp: int, span_deg: float = 90.0, range_max: float = 30.0) -> LaserScanReading:
    r = np.asarray(ranges, dtype=float)
    full = span_deg >= 360.0
    inc = math.radians(span_deg) / (r.size if full else max(r.size - 1, 1))
    return LaserScanReading(
        stamp_ns=stamp, frame_id="laser", angle_min_rad=-math.radians(span_deg) / 2, angle_increment_rad=inc,
        range_min_m=0.1, range_max_m=range_max, ranges_m=r,
    )  # fmt: skip


RANGE = st.one_of(
    st.floats(0.2, 29.0), st.floats(29.0, 40.0), st.just(INF), st.just(NAN), st.just(0.0), st.floats(1.0, 1.05)
)


@settings(max_examples=60, deadline=None)
@given(
    data=st.data(),
    n=st.integers(1, 30),
    scans=st.integers(1, 6),
    span=st.sampled_from([10.0, 90.0, 180.0, 360.0]),
    params=st.sampled_from(
        [LidarParams(), LidarParams(max_range_m=25.0, min_no_return_beams=1), LidarParams(no_return_range_m=None)]
    ),
)
def test_random_batches(data: st.DataObject, n: int, scans: int, span: float, params: LidarParams) -> None:
    readings = [scan(data.draw(st.lists(RANGE, min_size=n, max_size=n)), 10 * i, span) for i in range(scans)]
    check(LidarModel(params), readings)


def test_mixed_geometries_keep_their_order() -> None:
    readings = [
        scan([3.0] * 10 + [9.0] * 5 + [3.0] * 10, 1),
        scan([4.0] * 12, 2, span_deg=45.0),
        scan([3.0] * 12 + [INF] * 2 + [3.1] * 11, 3),
        scan([5.0] * 12, 4, span_deg=45.0),
        scan([2.0] * 20 + [NAN] + [2.0] * 4, 5),
    ]
    check(LidarModel(), readings)
    check(LidarModel(LidarParams(max_error_m=0.05)), readings)


def reference_line_vertices(
    hr: np.ndarray, hj: np.ndarray, angles: np.ndarray, hs: np.ndarray, v_hit: np.ndarray, single: np.ndarray,
    copies: np.ndarray, half: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """The per-vertex rule as ``lidar._obstacle_polylines`` writes it: trigonometry on every vertex."""
    first_copy = np.repeat(np.cumsum(copies) - copies, copies)
    side = np.where(np.repeat(single, copies), np.where(np.arange(v_hit.size) == first_copy, -half, half), 0.0)
    phi = angles[hj[v_hit]] + side
    along = hr[v_hit] / np.cos(side)
    return along * np.cos(phi), along * np.sin(phi), hs[v_hit]


@settings(max_examples=80, deadline=None)
@given(
    n=st.integers(1, 40),
    data=st.data(),
    start=st.sampled_from([-0.0, 0.0, -1.3, -math.pi]),
    half=st.floats(1e-4, 0.05),
)
def test_line_vertices_equal_the_per_vertex_rule_bit_for_bit(
    n: int, data: st.DataObject, start: float, half: float
) -> None:
    angles = start + math.radians(0.5) * np.arange(n)
    angles[0] = start  # -0.0 + 0.0 would be +0.0
    hj = np.array(sorted(data.draw(st.sets(st.integers(0, n - 1), min_size=1))), dtype=np.intp)
    hr = np.asarray(data.draw(st.lists(st.floats(0.1, 80.0), min_size=hj.size, max_size=hj.size)))
    hs = np.asarray(data.draw(st.lists(st.floats(0.0, 1.0), min_size=hj.size, max_size=hj.size)))
    cuts = sorted(data.draw(st.sets(st.integers(1, max(hj.size - 1, 1)), max_size=hj.size)))
    offsets = np.unique(np.concatenate([[0], [c for c in cuts if c < hj.size], [hj.size]])).astype(np.int64)
    sizes = np.diff(offsets)
    single = np.repeat(sizes == 1, sizes)
    copies = np.where(single, 2, 1)
    v_hit = np.repeat(np.arange(hj.size), copies)
    got = _line_vertices(hr, hj, angles, hs, v_hit, single, copies, half)
    want = reference_line_vertices(hr, hj, angles, hs, v_hit, single, copies, half)
    for g, w in zip(got, want, strict=True):
        assert g.tobytes() == w.tobytes()  # same bits, signs of zero included
