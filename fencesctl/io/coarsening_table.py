"""The error-versus-bytes curve of ``fencesctl coarsen --curve`` as a Parquet table (``coarsening.parquet``).

One row per coarsening of the curve; the columns are those of
:func:`fencesctl.pipeline.coarsen_stage.coarsening_curve`. Each column's type comes from its
values (bool, int64, float64 or string; a column of only nulls is float64), the same for every
row, so pandas / DuckDB read it without guessing. The key-value metadata carries
``fencesctl.coarsening_schema_version``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from fencesctl.core.errors import LogReadError, OutputError
from fencesctl.io.atomic import atomic_path

__all__ = ["COARSENING_SCHEMA_VERSION", "read_curve_table", "write_curve_table"]

COARSENING_SCHEMA_VERSION = 2
"""2: obstacle tolerance, joined / absorbed polylines and the obstacle-labelled boundary share."""


def _type_of(key: str, values: list[Any], path: Path) -> pa.DataType:
    present = [v for v in values if v is not None]
    if not present:
        return pa.float64()
    if all(isinstance(v, bool) for v in present):
        return pa.bool_()
    if all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return pa.int64()
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in present):
        return pa.float64()
    if all(isinstance(v, str) for v in present):
        return pa.string()
    msg = f"{path}: curve column {key!r} mixes {sorted({type(v).__name__ for v in present})}"
    raise OutputError(msg)


def write_curve_table(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    """Write the curve rows to ``path`` atomically (see the module docstring).

    Raises:
        OutputError: for a column of mixed types or a failed write.
    """
    keys = list(dict.fromkeys(k for row in rows for k in row))
    schema = pa.schema([(k, _type_of(k, [row.get(k) for row in rows], path)) for k in keys])
    table = pa.Table.from_pylist([dict(row) for row in rows], schema=schema)
    table = table.replace_schema_metadata({"fencesctl.coarsening_schema_version": str(COARSENING_SCHEMA_VERSION)})
    try:
        with atomic_path(path) as tmp:
            pq.write_table(table, tmp)
    except OSError as err:
        msg = f"{path}: cannot write Parquet: {err}"
        raise OutputError(msg) from err


def read_curve_table(path: Path) -> list[dict[str, Any]]:
    """The rows of a ``coarsening.parquet``.

    Raises:
        LogReadError: if the file cannot be read as Parquet.
    """
    try:
        return list(pq.read_table(path).to_pylist())
    except (OSError, pa.ArrowInvalid) as err:
        msg = f"{path}: cannot read the coarsening curve: {err}"
        raise LogReadError(msg) from err
