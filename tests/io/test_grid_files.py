"""Grid files round-trip bit for bit; corrupt files are named in the error."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from fencesctl.core import GridSpec, LogReadError, OutputError
from fencesctl.io.grid_files import read_grid, write_grid


def test_round_trip_bit_exact(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    logodds = rng.normal(size=(7, 5)).astype(np.float32)
    logodds[0, 0] = np.float32(-0.0)
    logodds[1, 1] = np.nextafter(np.float32(1.0), np.float32(2.0))
    spec = GridSpec(-12.345678901234567, 0.1 + 0.2, 0.05, 7, 5, "odom")
    observed = rng.random((7, 5)) > 0.3
    meta = {"sources": ["lidar_front", "us_fl"], "clamp": [-2.0, 3.5], "n": 3}
    path = tmp_path / "grid.npz"
    write_grid(path, logodds, spec, observed, meta)
    got, got_spec, got_observed, got_meta = read_grid(path)
    assert got.dtype == np.float32
    assert got.tobytes() == logodds.tobytes()
    assert got_spec == spec
    assert got_observed is not None
    np.testing.assert_array_equal(got_observed, observed)
    assert got_meta == meta
    assert [p.name for p in tmp_path.iterdir()] == ["grid.npz"]


def test_without_mask_and_metadata(tmp_path: Path) -> None:
    path = tmp_path / "g.npz"
    spec = GridSpec(0.0, 0.0, 1.0, 1, 3)
    write_grid(path, np.array([[np.inf, -np.inf, np.nan]], np.float32), spec)
    got, _, observed, meta = read_grid(path)
    assert observed is None
    assert meta == {}
    assert got.tobytes() == np.array([[np.inf, -np.inf, np.nan]], np.float32).tobytes()


def test_rejects_bad_inputs(tmp_path: Path) -> None:
    spec = GridSpec(0.0, 0.0, 1.0, 2, 2)
    with pytest.raises(OutputError, match="float32"):
        write_grid(tmp_path / "a.npz", np.zeros((2, 2)), spec)  # type: ignore[arg-type]
    with pytest.raises(OutputError, match="shape"):
        write_grid(tmp_path / "a.npz", np.zeros((2, 3), np.float32), spec)
    with pytest.raises(OutputError, match="observed"):
        write_grid(tmp_path / "a.npz", np.zeros((2, 2), np.float32), spec, np.ones((2, 2), np.uint8))
    assert list(tmp_path.iterdir()) == []


def test_corrupt_files_raise_log_read_error(tmp_path: Path) -> None:
    spec = GridSpec(0.0, 0.0, 1.0, 2, 2)
    good = tmp_path / "good.npz"
    write_grid(good, np.zeros((2, 2), np.float32), spec)
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[:40])
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"\x00" * 100)
    for bad in (truncated, garbage, tmp_path / "missing.npz"):
        with pytest.raises(LogReadError, match=bad.name.replace(".", r"\.")):
            read_grid(bad)
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, logodds=np.zeros((2, 2), np.float32))
    with pytest.raises(LogReadError, match=r"foreign\.npz: not a fencesctl grid"):
        read_grid(foreign)
    lying = tmp_path / "lying.npz"
    header = json.dumps({"format": "fencesctl.grid", "version": 1, "spec": {**vars(spec), "rows": 3}, "metadata": {}})
    np.savez(lying, logodds=np.zeros((2, 2), np.float32), header=np.array(header))
    with pytest.raises(LogReadError, match=r"lying\.npz: logodds"):
        read_grid(lying)
    newer = tmp_path / "newer.npz"
    np.savez(
        newer, logodds=np.zeros((2, 2), np.float32), header=np.array(header.replace('"version": 1', '"version": 2'))
    )
    with pytest.raises(LogReadError, match="version 2"):
        read_grid(newer)
    assert zipfile.is_zipfile(good)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    grid=hnp.arrays(np.float32, hnp.array_shapes(min_dims=2, max_dims=2, max_side=9), elements=st.floats(width=32)),
    resolution=st.floats(1e-3, 10.0),
    ox=st.floats(-1e6, 1e6),
)
def test_hypothesis_round_trip(tmp_path: Path, grid: np.ndarray, resolution: float, ox: float) -> None:
    spec = GridSpec(ox, -ox / 3.0, resolution, grid.shape[0], grid.shape[1], "map")
    path = tmp_path / "h.npz"
    write_grid(path, grid, spec, np.isfinite(grid), {"k": resolution})
    got, got_spec, observed, meta = read_grid(path)
    assert got.tobytes() == grid.tobytes()
    assert got_spec == spec
    assert observed is not None
    assert observed.tolist() == np.isfinite(grid).tolist()
    assert meta == {"k": resolution}
