"""Row groups written on the writer thread: same files, errors raised, nothing half-written."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest

from fencesctl.io.fences_parquet import FencesParquetWriter, read_fences_parquet
from fencesctl.testing import assert_fences_equal, sample_fences


def _sets(n: int) -> list[Any]:
    return [sample_fences(stamp_ns=10**9 + i, source=f"s{i % 3}") for i in range(n)]


def _write(folder: Path, sets: list[Any]) -> None:
    with FencesParquetWriter(folder, row_group_rows=25) as out:
        for fences in sets:
            out.write(fences)


def test_many_row_groups_round_trip(tmp_path: Path) -> None:
    sets = _sets(40)
    _write(tmp_path, sets)
    assert pq.ParquetFile(tmp_path / "vertices.parquet").metadata.num_row_groups == 18  # 440 rows / 25
    back = list(read_fences_parquet(tmp_path))
    assert len(back) == len(sets)
    for got, want in zip(back, sets, strict=True):
        assert_fences_equal(got, want)


@pytest.mark.parametrize("fail_at", [1, 3])
def test_an_error_on_the_writer_thread_is_raised_and_leaves_no_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, fail_at: int
) -> None:
    calls = {"n": 0}
    real = pq.ParquetWriter.write_table

    def flaky(self: pq.ParquetWriter, table: Any, row_group_size: int | None = None) -> None:
        calls["n"] += 1
        if calls["n"] == fail_at:
            msg = "disk full"
            raise OSError(msg)
        real(self, table, row_group_size=row_group_size)

    monkeypatch.setattr(pq.ParquetWriter, "write_table", flaky)
    with pytest.raises(OSError, match="disk full"):
        _write(tmp_path, _sets(40))
    assert not (tmp_path / "vertices.parquet").exists()
    assert not (tmp_path / "contours.parquet").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == []
