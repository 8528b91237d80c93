"""parking_spaces.parquet / corridor.parquet: the JSON schemas, write -> read round trip, errors."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest
import shapely

from fencesctl.core.errors import LogReadError, SchemaError
from fencesctl.io.functions_tables import (
    CORRIDOR_TABLE,
    PARKING_TABLE,
    functions_schema,
    read_functions_table,
    write_functions_table,
)
from fencesctl.io.schemas import table_definition


def _columns(table: str, n: int) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for column in table_definition(table)["columns"]:
        kind = column["type"]
        if kind == "string":
            out[column["name"]] = [f"{column['name']}_{i}" for i in range(n)]
        elif kind == "binary":
            out[column["name"]] = [shapely.to_wkb(shapely.box(i, 0, i + 1, 2)) for i in range(n)]
        elif kind == "bool":
            out[column["name"]] = np.arange(n) % 2 == 0
        elif kind == "int64":
            out[column["name"]] = np.arange(n, dtype=np.int64) * 10**9
        else:
            out[column["name"]] = np.arange(n, dtype=np.float64) + 0.5
    return out


@pytest.mark.parametrize("table", [PARKING_TABLE, CORRIDOR_TABLE])
def test_every_column_round_trips_with_its_documented_type(tmp_path: Path, table: str) -> None:
    path = tmp_path / f"{table}.parquet"
    columns = _columns(table, 3)
    write_functions_table(path, table, columns)
    schema = pq.read_schema(path)
    definition = table_definition(table)
    assert schema.names == [c["name"] for c in definition["columns"]]
    assert schema.metadata[b"fencesctl.table"] == table.encode()
    assert schema.metadata[b"fencesctl.schema_version"] == str(definition["schema_version"]).encode()
    assert all(schema.field(c["name"]).metadata[b"doc"] for c in definition["columns"])
    back = read_functions_table(path, table, schema.names)
    for name, values in columns.items():
        assert list(back[name]) == list(values), name
    assert (b"geo" in schema.metadata) == (table == PARKING_TABLE)
    if table == PARKING_TABLE:
        geo = json.loads(schema.metadata[b"geo"])
        assert geo["columns"]["geometry"]["geometry_types"] == ["Polygon"]
        assert geo["columns"]["geometry"]["crs"] is None
        assert shapely.from_wkb(back["geometry"][1]).equals(shapely.box(1, 0, 2, 2))


def test_an_empty_table_keeps_its_schema(tmp_path: Path) -> None:
    path = tmp_path / "p.parquet"
    write_functions_table(path, PARKING_TABLE, _columns(PARKING_TABLE, 0))
    assert pq.read_schema(path).names == functions_schema(PARKING_TABLE).names
    assert read_functions_table(path, PARKING_TABLE, ["kind"])["kind"].size == 0


def test_a_writer_out_of_step_with_the_json_is_refused_and_writes_nothing(tmp_path: Path) -> None:
    path = tmp_path / "c.parquet"
    columns = _columns(CORRIDOR_TABLE, 2)
    del columns["narrow"]
    with pytest.raises(SchemaError, match="narrow"):
        write_functions_table(path, CORRIDOR_TABLE, columns)
    assert not path.exists()
    assert list(tmp_path.iterdir()) == []


def test_reading_the_wrong_table_or_a_missing_column_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "c.parquet"
    write_functions_table(path, CORRIDOR_TABLE, _columns(CORRIDOR_TABLE, 2))
    with pytest.raises(LogReadError, match=r"c\.parquet: not a parking_spaces table"):
        read_functions_table(path, PARKING_TABLE, ["kind"])
    with pytest.raises(LogReadError, match="missing columns"):
        read_functions_table(path, CORRIDOR_TABLE, ["no_such_column"])
    with pytest.raises(LogReadError, match="no such file"):
        read_functions_table(tmp_path / "none.parquet", CORRIDOR_TABLE, ["s_m"])
