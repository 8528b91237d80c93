"""The two-process run (sensor side in a producer process) writes the files of the one-process run."""

from __future__ import annotations

import json
import os
import pickle
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from fencesctl.core.errors import FencesError, LogReadError, NothingUsableError, PipelineConfigError
from fencesctl.core.fences import Fences
from fencesctl.io.reader import MCAP_MAGIC, open_log
from fencesctl.pipeline import producer, stages
from fencesctl.pipeline.config import PIPELINES_DIR, PipelineConfig, load_config, parse_config
from fencesctl.pipeline.run_sink import PeriodicExtraction
from fencesctl.pipeline.sensor_stage import SensorStage

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"


def _run(log: Path, out: Path, config: PipelineConfig, *, parallel: bool, monkeypatch: pytest.MonkeyPatch) -> Any:
    # the two-process path is taken wherever fork exists, also on a one-core CI machine
    monkeypatch.setattr(producer, "available", lambda: parallel)
    return stages.run(log, out, replace(config, run=replace(config.run, parallel=parallel)))


def _without_timings(summary: dict[str, Any]) -> dict[str, Any]:
    """What the run made, without how it ran (its seconds and its processes)."""
    return {k: v for k, v in summary.items() if k not in ("seconds", "processes")}


@pytest.mark.parametrize(
    ("log", "pipeline"),
    [
        ("street.mcap", "street"),  # LiDAR + ultrasonic, a periodic fused set every 5 s, held echo arcs
        ("car_park.bag", None),  # ROS 1 bag, default pipeline: the fused set at the end only
    ],
)
def test_parallel_run_writes_the_files_of_the_sequential_run(
    log: str, pipeline: str | None, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    config = load_config(PIPELINES_DIR / f"{pipeline}.yaml") if pipeline else PipelineConfig()
    one = _run(SAMPLES / log, tmp_path / "one", config, parallel=False, monkeypatch=monkeypatch)
    two = _run(SAMPLES / log, tmp_path / "two", config, parallel=True, monkeypatch=monkeypatch)
    names = sorted(p.name for p in (tmp_path / "one").iterdir())
    assert names == sorted(p.name for p in (tmp_path / "two").iterdir())
    assert "fences.mcap" in names
    assert "vertices.parquet" in names
    for name in names:
        a, b = (tmp_path / side / name for side in ("one", "two"))
        if name == "summary.json":
            assert _without_timings(json.loads(a.read_text())) == _without_timings(json.loads(b.read_text()))
        else:
            assert a.read_bytes() == b.read_bytes(), name
    with np.load(tmp_path / "one" / "grid.npz") as ga, np.load(tmp_path / "two" / "grid.npz") as gb:
        assert sorted(ga.files) == sorted(gb.files)
        for key in ga.files:
            assert np.array_equal(ga[key], gb[key]), key
    assert _without_timings(one) == _without_timings(two)
    assert (one["processes"], two["processes"]) == (1, 2)
    if pipeline == "street":
        assert one["extractions"] > 1  # periodic sets were written between the sensor sets


def test_producer_errors_are_raised_with_their_own_type_and_message(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    bad = tmp_path / "corrupt.mcap"
    bad.write_bytes(MCAP_MAGIC + b"\x01not really an mcap record" * 40)
    errors = []
    for parallel in (False, True):
        out = tmp_path / f"out_{parallel}"
        with pytest.raises(FencesError) as info:
            _run(bad, out, PipelineConfig(), parallel=parallel, monkeypatch=monkeypatch)
        errors.append((type(info.value), str(info.value)))
        assert not out.exists() or not any(out.iterdir())
    assert errors[0] == errors[1]
    assert errors[0][0] is LogReadError


def test_nothing_usable_is_the_same_outcome_in_both_paths(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    config = PipelineConfig()
    config = replace(config, sensors=replace(config.sensors, auto=False))  # no topic is converted
    messages = []
    for parallel in (False, True):
        with pytest.raises(NothingUsableError) as info:
            _run(SAMPLES / "street.mcap", tmp_path / f"o{parallel}", config, parallel=parallel, monkeypatch=monkeypatch)
        messages.append(str(info.value))
    assert messages[0] == messages[1]
    assert "no LiDAR or ultrasonic topic" in messages[0]


def test_packed_sets_give_back_every_field_of_every_set() -> None:
    with open_log(SAMPLES / "street.mcap") as log:
        stage = SensorStage(log, load_config(PIPELINES_DIR / "street.yaml"))
        sets = [f for f, _ in next(stage.batches(64))]
    f64, i8, i64 = np.zeros(0), np.zeros(0, dtype=np.int8), np.zeros(0, dtype=np.int64)
    empty = Fences(np.zeros((0, 2)), np.zeros(1, dtype=np.int64), f64, f64, i8, i8, i8, i64, i64, 7, "odom", "empty")
    sets = [sets[0], empty, *sets[1:]]
    assert {f.source for f in sets} > {"empty"}
    wire = pickle.loads(pickle.dumps(producer.PackedSets.pack(sets), protocol=5))
    back = wire.unpack()
    assert len(back) == len(sets)
    for a, b in zip(sets, back, strict=True):
        assert vars(a).keys() == vars(b).keys()
        for name, value in vars(a).items():
            other = vars(b)[name]
            if isinstance(value, np.ndarray):
                assert value.dtype == other.dtype, name
                assert np.array_equal(value, other), name
                assert not other.flags.writeable, name
            else:
                assert value == other, name
    assert producer.PackedSets.pack([]).unpack() == []


def test_periodic_extraction_waits_for_every_set_of_its_stamp() -> None:
    periodic = PeriodicExtraction(1.0)
    decisions = []
    for stamp in (0, 500_000_000, 1_000_000_000, 1_000_000_000, 1_200_000_000, 3_500_000_000, 3_600_000_000):
        decisions.append(periodic.before(stamp))
        periodic.after(stamp)
    # due at 1.0 s (first stamp >= 0 + 1 s), extracted when 1.2 s arrives; next due at 3.5 s (>= 2 s)
    assert decisions == [None, None, None, None, 1_000_000_000, None, 3_500_000_000]
    assert all(PeriodicExtraction(None).before(s) is None for s in (0, 10**12))


@pytest.mark.parametrize(
    ("setting", "cores", "load", "expected"),
    [
        (True, 2, 3.9, True),  # forced, however busy
        (False, 8, 0.0, False),
        ("auto", 2, 0.4, True),  # a core idle
        ("auto", 2, 1.49, True),
        ("auto", 2, 1.5, False),  # 2 cores less one half: the other core is busy
        ("auto", 2, 3.2, False),
        ("auto", 4, 3.0, True),
        ("auto", 1, 0.0, False),  # one core: never
        (True, 1, 0.0, False),
    ],
)
def test_auto_starts_a_producer_only_with_a_core_idle(
    monkeypatch: pytest.MonkeyPatch, setting: bool | str, cores: int, load: float, expected: bool
) -> None:
    monkeypatch.setattr(os, "sched_getaffinity", lambda _pid: set(range(cores)), raising=False)
    monkeypatch.setattr(os, "getloadavg", lambda: (load, load, load))
    assert producer.wanted(setting) is expected


def test_auto_without_a_load_average_runs_in_one_process(monkeypatch: pytest.MonkeyPatch) -> None:
    def no_load() -> tuple[float, float, float]:
        raise OSError("no load average")

    monkeypatch.setattr(os, "sched_getaffinity", lambda _pid: {0, 1}, raising=False)
    monkeypatch.setattr(os, "getloadavg", no_load)
    assert producer.wanted("auto") is False
    assert producer.wanted(True) is True


@pytest.mark.parametrize(("text", "value"), [("auto", "auto"), ("true", True), ("false", False)])
def test_run_parallel_reads_auto_true_false(text: str, value: bool | str) -> None:
    config = parse_config({"version": 1, "run": {"parallel": yaml.safe_load(text)}})
    assert config.run.parallel == value
    assert PipelineConfig().run.parallel == "auto"


def test_run_parallel_rejects_other_words() -> None:
    with pytest.raises(
        PipelineConfigError,
        match=r"run\.parallel: expected true or false or expected one of \['auto'\], got 'sometimes'$",
    ):
        parse_config({"version": 1, "run": {"parallel": "sometimes"}})


def test_a_batch_task_runs_auto_in_one_process_and_keeps_an_explicit_setting() -> None:
    from fencesctl.pipeline.batch_task import one_process_unless_asked

    base = PipelineConfig()
    assert one_process_unless_asked(base).run.parallel is False
    for forced in (True, False):
        config = replace(base, run=replace(base.run, parallel=forced))
        assert one_process_unless_asked(config).run.parallel is forced
