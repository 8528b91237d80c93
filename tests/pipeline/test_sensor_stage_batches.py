"""The batched sensor stage gives the sets of the per-reading path it replaced (the oracle below)."""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from fencesctl.core.errors import FencesValidationError
from fencesctl.core.fences import Fences
from fencesctl.core.transforms import SE2
from fencesctl.io.decode import iter_readings
from fencesctl.io.reader import open_log
from fencesctl.pipeline.config import PIPELINES_DIR, PipelineConfig, load_config
from fencesctl.pipeline.sensor_stage import SensorStage

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"


N_SETS = 40
"""Sets compared per log (keeps the test fast)."""


def per_reading(stage: SensorStage, limit: int) -> list[tuple[Fences, Any]]:
    """The previous stage: convert one reading, look its pose up alone, move it."""
    out: list[tuple[Fences, Any]] = []
    topics = [p.topic for p in stage.plans]
    for reading in iter_readings(stage.log, topics, limits=stage.config.limits):
        conversion = stage.models[reading.topic].convert_counted(reading, source=stage.sources[reading.topic])
        fences = conversion.fences
        if fences.n_vertices > stage.config.limits.max_vertices_per_set:
            continue
        assert stage.resolver is not None
        poses, base, valid, _ = stage.resolver.sensor_and_base_poses(reading.frame_id, [reading.stamp_ns])
        if not valid[0]:
            continue
        x, y, yaw = (float(v) for v in poses[0])
        out.append((fences.transformed(SE2(x, y, yaw), stage.resolver.fixed_frame), base[0]))
        if len(out) >= limit:
            break
    return out


def assert_same_set(a: Fences, b: Fences) -> None:
    assert (a.source, a.stamp_ns, a.frame_id) == (b.source, b.stamp_ns, b.frame_id)
    np.testing.assert_array_equal(a.offsets, b.offsets)
    np.testing.assert_allclose(a.coords, b.coords, rtol=0, atol=1e-9)
    for name in ("sigma_m", "existence"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-12, atol=1e-12)
    for name in ("label", "kind", "contour_class", "contour_id", "parent_id"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.viewpoint is not None
    assert b.viewpoint is not None
    np.testing.assert_allclose(a.viewpoint, b.viewpoint, rtol=0, atol=1e-9)


@pytest.mark.parametrize(
    ("log", "pipeline"),
    [("street.mcap", "street"), ("car_park.bag", "car_park"), ("indoor", "indoor")],
)
@pytest.mark.parametrize("size", [1, 7])
def test_batches_equal_per_reading_path(log: str, pipeline: str, size: int) -> None:
    config = load_config(PIPELINES_DIR / f"{pipeline}.yaml")
    with open_log(SAMPLES / log) as source:
        stage = SensorStage(source, config)
        batched: list[Any] = []
        for batch in stage.batches(size):
            batched.extend(batch)
            if len(batched) >= N_SETS:
                break
        batched = batched[:N_SETS]
        reference = per_reading(stage, N_SETS)
    assert len(batched) == len(reference) == N_SETS
    for (got, pose), (want, base) in zip(batched, reference, strict=True):
        assert_same_set(got, want)
        if np.all(np.isfinite(base)):
            assert pose is not None
            np.testing.assert_allclose([pose.x_m, pose.y_m, pose.yaw_rad], base, rtol=0, atol=1e-9)
            assert pose.stamp_ns == got.stamp_ns
        else:
            assert pose is None
    assert stage.first_stamp_ns == batched[0][0].stamp_ns


def test_whole_log_counts_and_stamps() -> None:
    with open_log(SAMPLES / "indoor") as source:
        stage = SensorStage(source, load_config(PIPELINES_DIR / "indoor.yaml"))
        sets = list(stage)
    assert sum(stage.converted.values()) == len(sets) > 0
    assert stage.last_stamp_ns == sets[-1].stamp_ns


def test_iteration_sets_the_vehicle_pose_of_each_set() -> None:
    with open_log(SAMPLES / "street.mcap") as source:
        stage = SensorStage(source, PipelineConfig())
        seen = 0
        for fences in stage:
            pose = stage.vehicle_pose(fences.stamp_ns)
            if pose is not None:
                assert pose.stamp_ns == fences.stamp_ns
                seen += 1
            if seen >= 20:
                break
    assert seen == 20


def fused_grid(stage: SensorStage, sets: list[Fences]) -> tuple[Any, Any]:
    from fencesctl.pipeline.stages import _grid_for, _plan_from_stage

    plan = _plan_from_stage(stage, stage.config)
    grid = _grid_for(stage.log.path, stage.config, stage.frame_id or "", plan.layers)
    for fences in sets:
        plan.fuse(grid, fences)
    logodds, spec, observed = grid.to_dense()
    return (logodds, observed), spec


def test_grid_and_fused_fences_equal_the_reference_path() -> None:
    """Whole chain on a sample log: batched stage + compiled kernels against per-reading + numpy."""
    from fencesctl.extraction.extractor import extract_fences
    from fencesctl.fusion import kernels
    from fencesctl.fusion.logodds import expit

    config = load_config(PIPELINES_DIR / "indoor.yaml")
    with open_log(SAMPLES / "indoor") as source:
        stage = SensorStage(source, config)
        fast_sets = list(itertools.islice(stage, 150))
        (fast, fast_seen), fast_spec = fused_grid(stage, fast_sets)
        previous = kernels.set_enabled(False)
        try:
            ref_sets = [f for f, _ in per_reading(stage, 150)]
            (ref, ref_seen), ref_spec = fused_grid(stage, ref_sets)
        finally:
            kernels.set_enabled(previous)
    assert len(fast_sets) == len(ref_sets) == 150
    assert fast_spec == ref_spec
    np.testing.assert_array_equal(fast_seen, ref_seen)
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-5)
    fused = [extract_fences(expit(g), fast_spec, config.extraction, observed=fast_seen) for g in (fast, ref)]
    assert fused[0].n_contours == fused[1].n_contours > 0
    np.testing.assert_array_equal(fused[0].offsets, fused[1].offsets)
    np.testing.assert_allclose(fused[0].coords, fused[1].coords, rtol=0, atol=1e-6)
    np.testing.assert_allclose(fused[0].existence, fused[1].existence, rtol=0, atol=1e-5)


def test_sets_are_moved_exactly_as_one_at_a_time() -> None:
    """``Fences.transformed_many`` gives ``Fences.transformed`` bit for bit, viewpoint and frame included."""
    config = load_config(PIPELINES_DIR / "street.yaml")
    with open_log(SAMPLES / "street.mcap") as source:
        stage = SensorStage(source, config)
        readings = list(itertools.islice(iter_readings(source, [p.topic for p in stage.plans]), 30))
        sets = [stage.models[r.topic].convert(r, source=stage.sources[r.topic]) for r in readings]
    rng = np.random.default_rng(5)
    poses = np.column_stack(
        [rng.uniform(-500, 500, len(sets)), rng.uniform(-500, 500, len(sets)), rng.uniform(-7, 7, len(sets))]
    )
    moved = Fences.transformed_many(sets, poses, "map")
    for got, fences, (x, y, yaw) in zip(moved, sets, poses.tolist(), strict=True):
        want = fences.transformed(SE2(x, y, yaw), "map")
        np.testing.assert_array_equal(got.coords, want.coords)
        assert got.viewpoint == want.viewpoint
        assert (got.frame_id, got.stamp_ns, got.source) == (want.frame_id, want.stamp_ns, want.source)
        assert not got.coords.flags.writeable
    with pytest.raises(FencesValidationError, match="non-finite"):
        Fences.transformed_many(sets[:2], np.array([[0.0, 0.0, 0.0], [np.nan, 1.0, 0.0]]), "map")
