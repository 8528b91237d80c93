"""``UltrasonicModel.convert_many`` gives the sets and counters of ``convert_counted`` reading by reading."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fencesctl.core import Fences, ReadingError, UltrasonicReading
from fencesctl.io.decode import iter_readings
from fencesctl.io.reader import open_log
from fencesctl.sensors import UltrasonicModel, UltrasonicParams
from fencesctl.sensors.ultrasonic_batch import _convert_group
from fencesctl.testing import assert_fences_equal

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"


def reading(*echoes: float, stamp: int = 7, max_range: float = 5.0, index: int = 3) -> UltrasonicReading:
    return UltrasonicReading(
        stamp_ns=stamp, frame_id="us_front", field_of_view_rad=0.5, min_range_m=0.0, max_range_m=max_range,
        echoes_m=np.array(echoes, dtype=float), topic="/us", index=index,
    )  # fmt: skip


def assert_same(a: Fences, b: Fences) -> None:
    assert_fences_equal(a, b, atol=1e-12)


def check(model: UltrasonicModel, readings: list[UltrasonicReading]) -> None:
    batched = model.convert_many(readings, source="us")
    assert len(batched) == len(readings)
    for got, r in zip(batched, readings, strict=True):
        want = model.convert_counted(r, source="us")
        assert dict(got.counts) == dict(want.counts)
        assert_same(got.fences, want.fences)


@pytest.mark.parametrize("log", ["street.mcap", "car_park.bag"])
def test_sample_log_readings(log: str) -> None:
    with open_log(SAMPLES / log) as source:
        topics = [t.name for t in source.topics if "ultrasonic" in t.name or t.msgtype.endswith("Range")]
        readings = [r for r in itertools.islice(iter_readings(source, topics), 240) if isinstance(r, UltrasonicReading)]
    assert len(readings) > 100
    assert sum(r.echoes_m.size > 0 for r in readings) > 10  # echoes and free readings both
    assert sum(r.echoes_m.size == 0 for r in readings) > 10
    check(UltrasonicModel(), readings)


def test_hand_built_readings_of_every_kind() -> None:
    readings = [
        reading(),  # no echo: free to the field-of-view boundary
        reading(2.0),  # one echo on the lobe
        reading(0.005),  # an echo in the near field: the cut is the axis, no side
        reading(1.0, 2.5, 4.0),  # several echoes, one arc each, and free space of low existence to the last
        reading(4.999),  # the echo at the edge of the range: the cut reaches the field-of-view edge
        reading(5.0, 7.0, -1.0, 0.0),  # beyond the range and not positive: counted, none used
        reading(1.5, max_range=3.0),  # a second geometry in the same batch
        reading(max_range=3.0),
        reading(max_range=0.01),  # maximum range in the near field: empty field of view
    ]
    model = UltrasonicModel()
    check(model, readings)
    got = model.convert_many(readings, source="us")
    assert got[5].counts == {"echoes": 0, "echoes_beyond_max_range": 2, "echoes_not_positive": 2}
    assert got[8].counts["empty_field_of_view"] == 1
    assert [c.fences.n_contours for c in got] == [1, 2, 2, 5, 2, 1, 2, 1, 0]  # 3 arcs + free to the last echo
    for params in (
        UltrasonicParams(max_chord_error_m=0.05),
        UltrasonicParams(angle_step_deg=7.0, normalisation="linear", arc_weighting="pressure"),
        UltrasonicParams(max_range_m=4.0),
    ):
        check(UltrasonicModel(params), readings[:8])


def test_the_group_path_runs_for_the_common_case() -> None:
    model = UltrasonicModel()
    rs = [reading(), reading(2.0)]
    g = model._geometry(rs[0])
    assert len(_convert_group(model, rs, g, ["us", "us2"])) == 2


def test_a_reading_below_the_reference_range_fails_like_the_reference() -> None:
    model = UltrasonicModel(UltrasonicParams(reference_range_m=4.0))
    rs = [reading(2.0, index=1), reading(max_range=3.0, index=9), reading(max_range=2.0, index=12)]
    with pytest.raises(ReadingError, match=r"topic '/us' message 9: field 'max_range'"):
        model.convert_many(rs, source="us")


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.lists(st.floats(-1.0, 9.0, allow_nan=False), max_size=4),
            st.sampled_from([2.0, 5.0, 8.5]),
        ),
        min_size=1,
        max_size=12,
    ),
    st.sampled_from([0.5, 1.0, 3.0]),
)
def test_any_batch_equals_the_reference(specs: list[tuple[list[float], float]], step_deg: float) -> None:
    readings = [reading(*echoes, stamp=i, max_range=m, index=i) for i, (echoes, m) in enumerate(specs)]
    check(UltrasonicModel(UltrasonicParams(angle_step_deg=step_deg)), readings)


def test_one_source_name_per_reading() -> None:
    model = UltrasonicModel()
    readings = [reading(2.0, stamp=1), reading(stamp=2), reading(1.0, 3.0, stamp=3)]
    names = ["/us/front", "/us/left", "/us/front"]
    got = model.convert_many(readings, source=names)
    for conversion, r, name in zip(got, readings, names, strict=True):
        assert_same(conversion.fences, model.convert(r, source=name))
    with pytest.raises(ValueError, match="2 source names for 3 readings"):
        model.convert_many(readings, source=names[:2])


def test_geometries_are_memoised_per_maximum_range_and_equal_a_fresh_model() -> None:
    model = UltrasonicModel()
    first = model._geometry(reading(1.0, max_range=5.0))
    assert model._geometry(reading(2.0, max_range=5.0, index=8)) is first  # one computation per maximum range
    for max_range in (5.0, 3.5, 5.0, 4.0):
        assert model._geometry(reading(max_range=max_range)) == UltrasonicModel()._geometry(
            reading(max_range=max_range)
        )
    assert sorted(model._geometries) == [3.5, 4.0, 5.0]


def test_a_rejected_maximum_range_is_not_memoised_and_names_each_reading() -> None:
    model = UltrasonicModel(UltrasonicParams(reference_range_m=3.0))
    for index in (4, 9):
        with pytest.raises(ReadingError, match=rf"topic '/us' message {index}: field 'max_range'"):
            model._geometry(reading(1.0, max_range=2.5, index=index))
    assert 2.5 not in model._geometries


def test_the_memo_starts_over_when_full() -> None:
    model = UltrasonicModel()
    for i in range(70):
        model._geometry(reading(max_range=3.0 + 0.01 * i))
        model._free_template(model._geometry(reading(max_range=3.0 + 0.01 * i)))
    assert 0 < len(model._geometries) <= 64
    assert 0 < len(model._templates) <= 64


def test_the_free_template_is_the_echo_free_polygon_read_only() -> None:
    model = UltrasonicModel()
    g = model._geometry(reading(max_range=5.0))
    template = model._free_template(g)
    assert model._free_template(g) is template
    pairs: list[tuple[np.ndarray, np.ndarray]] = list(zip(template, model._free_polygon(np.zeros(0), g), strict=True))
    for got, want in pairs:
        assert got.tobytes() == want.tobytes()
        assert got.dtype == want.dtype
        assert not got.flags.writeable
