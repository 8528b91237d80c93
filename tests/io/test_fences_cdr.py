"""fences_cdr equals rosbags' CDR serialiser of the same Fences message, byte for byte."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fencesctl.core import Fences, OutputError
from fencesctl.io.fences_cdr import fences_cdr
from fencesctl.io.fences_mcap import _to_message
from fencesctl.io.reader import open_log
from fencesctl.io.schemas import FENCES_MSGTYPE, typestore
from fencesctl.pipeline.config import load_config
from fencesctl.pipeline.sensor_stage import SensorStage
from fencesctl.testing import fences_sets, sample_fences

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"


def _reference(fences: Fences, set_id: int) -> bytes:
    return bytes(typestore().serialize_cdr(_to_message(fences, set_id), FENCES_MSGTYPE))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(fences_sets(), st.integers(0, 2**62), st.sampled_from([None, (1.5, -2.0, 3.0)]), st.text(max_size=5))
def test_any_set_equals_rosbags(
    fences: Fences, set_id: int, view: tuple[float, float, float] | None, name: str
) -> None:
    fences = Fences(
        **{f: getattr(fences, f) for f in ("coords", "offsets", "sigma_m", "existence", "label", "kind")},
        contour_class=fences.contour_class,
        contour_id=fences.contour_id,
        parent_id=fences.parent_id,
        stamp_ns=fences.stamp_ns,
        frame_id=fences.frame_id + name,  # odd string lengths move every later alignment
        source=name or fences.source,
        viewpoint=view,
    )
    assert fences_cdr(fences, set_id) == _reference(fences, set_id)


def test_empty_and_small_sets() -> None:
    for fences in (Fences.empty(), Fences.empty(stamp_ns=7, frame_id="a", source="xyz", viewpoint=(0, 0, 0))):
        assert fences_cdr(fences, 3) == _reference(fences, 3)
    assert fences_cdr(sample_fences(), 0) == _reference(sample_fences(), 0)


@pytest.mark.parametrize("log", ["street.mcap", "car_park.bag"])
def test_every_sensor_set_of_a_sample_log(log: str) -> None:
    with open_log(SAMPLES / log) as source:
        for i, fences in enumerate(itertools.islice(SensorStage(source, load_config(None)), 400)):
            assert fences_cdr(fences, i) == _reference(fences, i), (log, i)


@pytest.mark.parametrize("stamp_ns", [-1, 2**31 * 10**9])
def test_stamps_outside_ros_time_are_refused(stamp_ns: int) -> None:
    with pytest.raises(OutputError, match="stamp_ns"):
        fences_cdr(Fences.empty(stamp_ns=stamp_ns, source="lidar"), 0)
