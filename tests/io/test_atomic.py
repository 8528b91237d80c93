"""Interrupted writes leave nothing behind: neither the output nor a temporary file."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from fencesctl.core import GridSpec, OutputError
from fencesctl.io.atomic import atomic_path
from fencesctl.io.fences_files import FencesOutputs
from fencesctl.io.fences_mcap import FencesMcapWriter
from fencesctl.io.fences_parquet import FencesParquetWriter
from fencesctl.io.grid_files import write_grid
from fencesctl.testing import sample_fences


class BoomError(Exception):
    pass


def interrupt(kind: type[BaseException]) -> None:
    raise kind("stop")


def write_mcap(directory: Path, fail: Callable[[], None]) -> None:
    with FencesMcapWriter(directory / "fences.mcap") as out:
        out.write(sample_fences())
        spec = GridSpec(0.0, 0.0, 0.1, 2, 2, "map")
        out.write_grid(np.full((2, 2), 0.3), spec, stamp_ns=1)
        fail()


def write_parquet(directory: Path, fail: Callable[[], None]) -> None:
    with FencesParquetWriter(directory, row_group_rows=4) as out:
        for i in range(5):  # more than one row group already on disk when it fails
            out.write(sample_fences(stamp_ns=i))
        fail()


def write_outputs(directory: Path, fail: Callable[[], None]) -> None:
    with FencesOutputs(directory, row_group_rows=4) as out:
        for i in range(5):
            out.write(sample_fences(stamp_ns=i))
        fail()


WRITERS = {"mcap": write_mcap, "parquet": write_parquet, "outputs": write_outputs}
EXPECTED = {
    "mcap": {"fences.mcap", "fences.foxglove.mcap"},
    "parquet": {"vertices.parquet", "contours.parquet"},
    "outputs": {"fences.mcap", "fences.foxglove.mcap", "vertices.parquet", "contours.parquet"},
}


@pytest.mark.parametrize("name", sorted(WRITERS))
@pytest.mark.parametrize("kind", [BoomError, KeyboardInterrupt])
def test_interrupted_write_leaves_nothing(tmp_path: Path, name: str, kind: type[BaseException]) -> None:
    with pytest.raises(kind):
        WRITERS[name](tmp_path, lambda: interrupt(kind))
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", sorted(WRITERS))
def test_successful_write_leaves_only_outputs(tmp_path: Path, name: str) -> None:
    WRITERS[name](tmp_path, lambda: None)
    assert {p.name for p in tmp_path.iterdir()} == EXPECTED[name]


def test_failed_rewrite_keeps_previous_output(tmp_path: Path) -> None:
    write_mcap(tmp_path, lambda: None)
    before = (tmp_path / "fences.mcap").read_bytes()
    with pytest.raises(KeyboardInterrupt):
        write_mcap(tmp_path, lambda: interrupt(KeyboardInterrupt))
    assert (tmp_path / "fences.mcap").read_bytes() == before
    assert {p.name for p in tmp_path.iterdir()} == EXPECTED["mcap"]


def test_grid_file_write_error_leaves_nothing(tmp_path: Path) -> None:
    spec = GridSpec(0.0, 0.0, 1.0, 2, 2)
    with pytest.raises(OutputError, match="JSON"):
        write_grid(tmp_path / "grid.npz", np.zeros((2, 2), np.float32), spec, None, {"bad": object()})
    assert list(tmp_path.iterdir()) == []


def test_atomic_path_renames_only_on_success(tmp_path: Path) -> None:
    target = tmp_path / "out.bin"
    with atomic_path(target) as tmp:
        assert tmp.parent == tmp_path
        assert tmp != target
        tmp.write_bytes(b"abc")
        assert not target.exists()
    assert target.read_bytes() == b"abc"

    def fail_midway() -> None:
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"partial")
            raise BoomError

    with pytest.raises(BoomError):
        fail_midway()
    assert target.read_bytes() == b"abc"
    assert [p.name for p in tmp_path.iterdir()] == ["out.bin"]
