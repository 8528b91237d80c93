"""Metrics as a one-row Parquet table, so CI jobs can collect runs with pandas/DuckDB."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from fencesctl.core.errors import OutputError
from fencesctl.io.atomic import atomic_path

METRICS_SCHEMA_VERSION = 1


def write_metrics_row(path: Path | str, row: Mapping[str, Any]) -> None:
    """Write ``row`` (str -> number | str | bool | None) as a one-row Parquet file, atomically.

    Numbers become float64 columns (NaN/inf kept), strings string columns; the schema version
    is stored in the key-value metadata as ``fencesctl.metrics_schema_version``.

    Raises:
        OutputError: on a value that is not a scalar, or a write failure.
    """
    columns: dict[str, pa.Array] = {}
    for key, value in row.items():
        if isinstance(value, bool):
            columns[key] = pa.array([value], type=pa.bool_())
        elif isinstance(value, int | float):
            columns[key] = pa.array([float(value)], type=pa.float64())
        elif value is None:
            columns[key] = pa.array([math.nan], type=pa.float64())
        elif isinstance(value, str):
            columns[key] = pa.array([value], type=pa.string())
        else:
            msg = f"{path}: metric {key!r} is {type(value).__name__}, expected a number or a string"
            raise OutputError(msg)
    table = pa.table(columns).replace_schema_metadata({"fencesctl.metrics_schema_version": str(METRICS_SCHEMA_VERSION)})
    try:
        with atomic_path(Path(path)) as tmp:
            pq.write_table(table, tmp)
    except OSError as err:
        msg = f"{path}: cannot write metrics table: {err}"
        raise OutputError(msg) from err
