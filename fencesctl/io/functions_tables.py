"""The tables of the functions on Fences: ``parking_spaces.parquet`` and ``corridor.parquet``.

Both tables are defined in ``schemas/tables/parking_spaces.json`` and ``corridor.json``
(column names, types, nullability, docs, ``schema_version``); nothing here repeats them. The
writer takes plain columns (numpy arrays, lists of strings / WKB bytes) keyed by name, checks
that they are exactly the JSON's columns, casts them to the JSON's types and writes the file
atomically (temporary name, then rename). Each file stores ``fencesctl.table`` and
``fencesctl.schema_version`` in its key-value metadata; a table with a ``geometry`` column is
also GeoParquet 1.1.0 (encoding WKB, the geometry types the JSON names, ``crs: null``: the
coordinates are in the log's local frame named by ``frame_id``).

The reader checks the ``fencesctl.table`` key and the columns it needs, and returns numpy
arrays (strings and binaries as object arrays), so the pipeline never touches pyarrow.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from numpy.typing import NDArray

from fencesctl.core.errors import LogReadError, OutputError, SchemaError
from fencesctl.io.atomic import atomic_path
from fencesctl.io.fences_parquet import table_fields
from fencesctl.io.schemas import table_definition

__all__ = ["CORRIDOR_TABLE", "PARKING_TABLE", "functions_schema", "read_functions_table", "write_functions_table"]

PARKING_TABLE = "parking_spaces"
CORRIDOR_TABLE = "corridor"
_TABLES = (PARKING_TABLE, CORRIDOR_TABLE)
_TABLE_KEY = b"fencesctl.table"
_VERSION_KEY = b"fencesctl.schema_version"


def _definition(table: str) -> dict[str, Any]:
    if table not in _TABLES:
        msg = f"unknown functions table {table!r}; known: {', '.join(_TABLES)}"
        raise SchemaError(msg)
    return table_definition(table)


def functions_schema(table: str) -> pa.Schema:
    """The Arrow schema of ``parking_spaces`` or ``corridor``, built from its JSON.

    Raises:
        SchemaError: for an unknown table or column type.
    """
    definition = _definition(table)
    fields = table_fields(table, definition)
    meta = {_TABLE_KEY: table.encode(), _VERSION_KEY: str(definition["schema_version"]).encode()}
    geometry_types = definition.get("geometry_types")
    if geometry_types:
        geo = {
            "version": "1.1.0",
            "primary_column": "geometry",
            "columns": {
                "geometry": {"encoding": "WKB", "geometry_types": list(geometry_types), "crs": None, "edges": "planar"}
            },
        }
        meta[b"geo"] = json.dumps(geo).encode()
    return pa.schema(fields, metadata=meta)


def write_functions_table(path: Path, table: str, columns: Mapping[str, Any]) -> None:
    """Write ``columns`` (name -> values, all of one length) as table ``table`` to ``path``, atomically.

    Raises:
        SchemaError: if the columns are not exactly the table's (a writer that fell behind its JSON).
        OutputError: if the file cannot be written.
    """
    schema = functions_schema(table)
    differ = set(schema.names) ^ set(columns)
    if differ:
        msg = f"{table} writer and schemas/tables/{table}.json disagree on columns {sorted(differ)}"
        raise SchemaError(msg)
    arrays = []
    for name in schema.names:
        field = schema.field(name)
        values = columns[name]
        try:
            arrays.append(
                pa.array(values.tolist() if isinstance(values, np.ndarray) else list(values), type=field.type)
            )
        except (pa.ArrowException, TypeError, ValueError) as err:
            msg = f"{path}: column {name!r}: cannot store as {field.type}: {err}"
            raise SchemaError(msg) from err
    data = pa.Table.from_arrays(arrays, schema=schema)
    try:
        with atomic_path(path) as tmp:
            pq.write_table(data, tmp)
    except (OSError, pa.ArrowException) as err:
        msg = f"{path}: cannot write Parquet: {err}"
        raise OutputError(msg) from err


def read_functions_table(path: Path, table: str, columns: Sequence[str]) -> dict[str, NDArray[Any]]:
    """The ``columns`` of a ``parking_spaces`` / ``corridor`` file as numpy arrays (text and bytes as objects).

    Raises:
        LogReadError: if the file is missing, unreadable, another table, or lacks a column.
    """
    if not path.is_file():
        msg = f"{path}: no such file (run 'fencesctl functions {'parking' if table == PARKING_TABLE else table}' first)"
        raise LogReadError(msg)
    try:
        data = pq.read_table(path)
    except (OSError, pa.ArrowException) as err:
        msg = f"{path}: cannot read Parquet: {err}"
        raise LogReadError(msg) from err
    meta = data.schema.metadata or {}
    if meta.get(_TABLE_KEY) != table.encode():
        msg = f"{path}: not a {table} table (fencesctl.table is {meta.get(_TABLE_KEY)!r})"
        raise LogReadError(msg)
    missing = sorted(set(columns) - set(data.column_names))
    if missing:
        msg = f"{path}: missing columns {missing}"
        raise LogReadError(msg)
    out: dict[str, NDArray[Any]] = {}
    for name in columns:
        column = data.column(name)
        if pa.types.is_string(column.type) or pa.types.is_binary(column.type):
            out[name] = np.asarray(column.to_pylist(), dtype=object)
        else:
            out[name] = np.asarray(column.to_numpy(zero_copy_only=False))
    return out
