"""coarsening.parquet: round trip, one type per column, one clear error for a bad column."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest

from fencesctl.core.errors import LogReadError, OutputError
from fencesctl.io.coarsening_table import COARSENING_SCHEMA_VERSION, read_curve_table, write_curve_table


def test_rows_round_trip_with_one_type_per_column(tmp_path: Path) -> None:
    rows: list[dict[str, Any]] = [
        {"kind": "tolerance", "max_bytes": None, "met": None, "tolerance_m": 0.0, "nbytes": 100, "x": math.nan},
        {"kind": "budget", "max_bytes": 50, "met": True, "tolerance_m": 0.25, "nbytes": 48, "x": 1.5},
    ]
    path = tmp_path / "coarsening.parquet"
    write_curve_table(path, rows)
    table = pq.read_table(path)
    types = {f.name: str(f.type) for f in table.schema}
    assert types == {
        "kind": "string",
        "max_bytes": "int64",
        "met": "bool",
        "tolerance_m": "double",
        "nbytes": "int64",
        "x": "double",
    }
    assert table.schema.metadata[b"fencesctl.coarsening_schema_version"] == str(COARSENING_SCHEMA_VERSION).encode()
    back = read_curve_table(path)
    assert back[1] == rows[1]
    assert back[0]["max_bytes"] is None
    assert math.isnan(back[0]["x"])


def test_a_column_of_mixed_types_is_one_clear_error_and_writes_nothing(tmp_path: Path) -> None:
    path = tmp_path / "coarsening.parquet"
    with pytest.raises(OutputError, match="'met' mixes"):
        write_curve_table(path, [{"met": True}, {"met": "yes"}])
    assert not path.exists()


def test_reading_a_file_that_is_not_parquet_names_it(tmp_path: Path) -> None:
    path = tmp_path / "coarsening.parquet"
    path.write_bytes(b"not parquet")
    with pytest.raises(LogReadError, match=r"coarsening\.parquet"):
        read_curve_table(path)
