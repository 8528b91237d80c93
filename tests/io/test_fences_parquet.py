"""Fences -> Parquet -> back; pandas dtypes, GeoParquet metadata, WKB geometry, read_fences."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fencesctl.core import (
    NO_PARENT,
    Contour,
    ContourClass,
    ContourKind,
    Fences,
    Label,
    LogReadError,
    OutputError,
    SchemaError,
)
from fencesctl.io.fences_files import FencesOutputs, read_fences
from fencesctl.io.fences_parquet import (
    CONTOURS_FILE,
    VERTICES_FILE,
    FencesParquetWriter,
    arrow_schema,
    contour_geometry,
    read_fences_parquet,
)
from fencesctl.io.schemas import table_definition
from fencesctl.testing import assert_fences_equal, fences_sets, free_space_with_hole, obstacle_polyline, sample_fences


def write_sets(directory: Path, sets: list[Fences], rows: int = 65_536) -> None:
    with FencesParquetWriter(directory, row_group_rows=rows) as out:
        for fences in sets:
            out.write(fences)


def test_schema_follows_json() -> None:
    for table in ("vertices", "contours"):
        definition = table_definition(table)
        schema = arrow_schema(table)
        assert schema.names == [c["name"] for c in definition["columns"]]
        for column in definition["columns"]:
            field = schema.field(column["name"])
            assert field.nullable == column["nullable"]
            want = {"int64": pa.int64(), "int32": pa.int32(), "float64": pa.float64(), "string": pa.string()}
            bbox = pa.struct([pa.field(n, pa.float64(), nullable=False) for n in ("xmin", "ymin", "xmax", "ymax")])
            assert field.type == {**want, "binary": pa.binary(), "bbox": bbox}[column["type"]]
        assert schema.metadata[b"fencesctl.schema_version"] == str(definition["schema_version"]).encode()


def test_round_trip_many_sets_small_row_groups(tmp_path: Path) -> None:
    sets = [sample_fences(stamp_ns=10 * i, source=s) for i in range(6) for s in ("lidar", "fused")]
    sets.insert(3, Fences.empty(stamp_ns=15, source="lidar"))  # not stored: no rows
    write_sets(tmp_path, sets, rows=5)
    stored = [s for s in sets if s.n_contours]
    for batch_rows in (3, 7, 1000):
        back = list(read_fences_parquet(tmp_path, batch_rows=batch_rows))
        assert len(back) == len(stored)
        for got, want in zip(back, stored, strict=True):
            assert_fences_equal(got, want)
    vertices = pq.ParquetFile(tmp_path / VERTICES_FILE)
    sizes = [vertices.metadata.row_group(i).num_rows for i in range(vertices.metadata.num_row_groups)]
    total = sum(s.n_vertices for s in stored)
    assert sum(sizes) == total
    assert sizes == [5] * (total // 5) + ([total % 5] if total % 5 else [])


def test_pandas_dtypes_and_values(tmp_path: Path) -> None:
    fences = sample_fences(stamp_ns=123, source="lidar", frame_id="base_link")
    write_sets(tmp_path, [fences])
    v = pd.read_parquet(tmp_path / VERTICES_FILE)
    c = pd.read_parquet(tmp_path / CONTOURS_FILE)
    want_v = {"stamp_ns": "int64", "contour_id": "int64", "vertex_index": "int32"}
    want_v |= dict.fromkeys(("x_m", "y_m", "sigma_m", "existence"), "float64")
    for name, dtype in want_v.items():
        assert str(v[name].dtype) == dtype, name
    for name in ("source", "frame_id", "label"):
        assert pd.api.types.is_string_dtype(v[name]) or v[name].dtype == object, name
    assert v["label"].tolist()[:5] == ["field_of_view"] * 4 + ["obstacle"]
    assert v["vertex_index"].tolist() == [0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2]
    assert v["contour_id"].tolist() == [0] * 4 + [1] * 4 + [2] * 3
    np.testing.assert_array_equal(v[["x_m", "y_m"]].to_numpy(), fences.coords)
    assert str(c["n_vertices"].dtype) == "int32"
    assert str(c["parent_id"].dtype) == "Int64"
    assert c["parent_id"].isna().tolist() == [True, False, True]
    assert int(c["parent_id"][1]) == 0
    assert c["kind"].tolist() == ["polygon", "polygon", "polyline"]
    assert c["class"].tolist() == ["free_space", "hole", "obstacle"]
    # outer 4 x 4 square, hole 1 x 1, polyline (0, 1) + (0.2, 1); the outer's area is net of its hole
    np.testing.assert_allclose(c["length_m"], [16.0, 4.0, 1.0 + np.hypot(0.2, 1.0)])
    np.testing.assert_allclose(c["area_m2"], [15.0, 1.0, 0.0])


def test_geoparquet_metadata_and_wkb(tmp_path: Path) -> None:
    write_sets(tmp_path, [sample_fences()])
    schema = pq.read_schema(tmp_path / CONTOURS_FILE)
    geo = json.loads(schema.metadata[b"geo"])
    assert geo["version"] == "1.1.0"
    assert geo["primary_column"] == "geometry"
    column = geo["columns"]["geometry"]
    assert column["encoding"] == "WKB"
    assert column["geometry_types"] == ["Polygon", "LineString"]
    assert column["crs"] is None
    geoms = shapely.from_wkb(pq.read_table(tmp_path / CONTOURS_FILE).column("geometry").to_pylist())
    outer, hole, line = geoms
    expected_outer = shapely.Polygon(
        [(-2, -2), (2, -2), (2, 2), (-2, 2)], holes=[[(-0.5, -0.5), (-0.5, 0.5), (0.5, 0.5), (0.5, -0.5)]]
    )
    assert shapely.equals_exact(outer, expected_outer, tolerance=0.0)
    assert len(outer.interiors) == 1
    assert outer.area == pytest.approx(15.0)
    assert shapely.equals_exact(
        hole, shapely.Polygon([(-0.5, -0.5), (-0.5, 0.5), (0.5, 0.5), (0.5, -0.5)]), tolerance=0.0
    )
    assert shapely.equals_exact(line, shapely.LineString([(3, -1), (3, 0), (3.2, 1)]), tolerance=0.0)


def test_contour_geometry_two_holes_and_island() -> None:
    outer, hole = free_space_with_hole(size_m=10.0, hole_m=4.0)
    second = Contour(
        coords=[(3.0, 3.0), (4.0, 3.0), (4.0, 4.0)],
        kind=ContourKind.POLYGON,
        contour_class=ContourClass.FREE_SPACE,
        contour_id=7,
        parent_id=0,
    )
    island = Contour(
        coords=[(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)],
        kind=ContourKind.POLYGON,
        contour_class=ContourClass.FREE_SPACE,
        contour_id=9,
        parent_id=1,  # free space inside the hole
    )
    fences = Fences.from_contours([obstacle_polyline(contour_id=5), second, outer, hole, island])
    parent = np.array([-1, 2, -1, 2, 3])
    geoms, length_m, area_m2 = contour_geometry(fences.coords, fences.offsets, fences.kind, parent)
    assert geoms[0].geom_type == "LineString"
    assert [len(g.interiors) for g in geoms[1:]] == [0, 2, 1, 0]
    assert geoms[2].area == pytest.approx(100.0 - 16.0 - 0.5)
    # areas of the geometries: the outer net of both holes, the hole net of its island
    np.testing.assert_allclose(area_m2, [0.0, 0.5, 100.0 - 16.0 - 0.5, 16.0 - 1.0, 1.0])
    np.testing.assert_allclose(length_m[2:], [40.0, 16.0, 4.0])


def test_read_fences_finds_outputs(tmp_path: Path) -> None:
    a = sample_fences(stamp_ns=1, source="lidar")
    b = sample_fences(stamp_ns=2, source="fused")
    both = tmp_path / "both"
    with FencesOutputs(both) as out:
        out.write(a)
        out.write(b)
    assert sorted(p.name for p in both.iterdir()) == sorted(
        ["fences.mcap", "fences.foxglove.mcap", VERTICES_FILE, CONTOURS_FILE]
    )
    for source in (both, both / "fences.mcap"):
        got = list(read_fences(source))
        assert len(got) == 2
        assert_fences_equal(got[0], a)
        assert_fences_equal(got[1], b)
    (both / "fences.mcap").unlink()
    got = list(read_fences(both))  # falls back to Parquet
    assert_fences_equal(got[1], b)
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(LogReadError, match=r"no Fences output.*fences\.mcap"):
        read_fences(empty)
    with pytest.raises(LogReadError, match="no such"):
        read_fences(tmp_path / "nowhere")
    with pytest.raises(LogReadError, match="not a Fences output"):
        read_fences(both / VERTICES_FILE)


def test_corrupt_and_mismatched_tables(tmp_path: Path) -> None:
    write_sets(tmp_path, [sample_fences()])
    (tmp_path / VERTICES_FILE).write_bytes(b"PAR1 garbage")
    with pytest.raises(LogReadError, match=VERTICES_FILE):
        list(read_fences_parquet(tmp_path))
    other = tmp_path / "other"
    write_sets(other, [sample_fences()])
    table = pq.read_table(other / CONTOURS_FILE)
    pq.write_table(table.replace_schema_metadata({b"fencesctl.schema_version": b"99"}), other / CONTOURS_FILE)
    with pytest.raises(SchemaError, match="99"):
        list(read_fences_parquet(other))
    third = tmp_path / "third"
    write_sets(third, [sample_fences()])
    v = pq.read_table(third / VERTICES_FILE)
    pq.write_table(v.slice(0, v.num_rows - 1).replace_schema_metadata(v.schema.metadata), third / VERTICES_FILE)
    with pytest.raises(LogReadError, match="needs 1 more vertices"):
        list(read_fences_parquet(third))
    fourth = tmp_path / "fourth"
    write_sets(fourth, [sample_fences()])
    c = pq.read_table(fourth / CONTOURS_FILE)
    kinds = pa.array(["polygon", "triangle", "polyline"])
    c = c.set_column(c.schema.get_field_index("kind"), c.schema.field("kind"), kinds)
    pq.write_table(c, fourth / CONTOURS_FILE)
    with pytest.raises(LogReadError, match="triangle"):
        list(read_fences_parquet(fourth))


def test_parent_id_null_and_labels(tmp_path: Path) -> None:
    fences = Fences.from_contours(
        [
            Contour(
                [(0, 0), (1, 0), (0, 1)], ContourKind.POLYGON, ContourClass.FREE_SPACE, label=[0, 1, 0], contour_id=-3
            ),
            Contour(
                [(0.1, 0.1), (0.2, 0.1), (0.1, 0.2)],
                ContourKind.POLYGON,
                ContourClass.FREE_SPACE,
                contour_id=8,
                parent_id=-3,
            ),
        ],
        source="us_fl",
    )
    write_sets(tmp_path, [fences])
    c = pq.read_table(tmp_path / CONTOURS_FILE)
    assert c.column("parent_id").to_pylist() == [None, -3]
    (back,) = read_fences_parquet(tmp_path)
    assert back.parent_id.tolist() == [NO_PARENT, -3]
    assert back.label.tolist()[:3] == [Label.OBSTACLE, Label.FIELD_OF_VIEW, Label.OBSTACLE]


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(sets=st.lists(fences_sets(), min_size=1, max_size=5), rows=st.integers(1, 40))
def test_hypothesis_round_trip(tmp_path: Path, sets: list[Fences], rows: int) -> None:
    directory = tmp_path / "h"
    write_sets(directory, sets, rows=rows)
    # every set with contours comes back on its own (the reader splits where set_id changes),
    # even consecutive sets with the same stamp, source and frame
    stored = [s for s in sets if s.n_contours]
    expected = stored
    back = list(read_fences_parquet(directory, batch_rows=max(1, rows // 2)))
    assert len(back) == len(expected)
    for got, want in zip(back, expected, strict=True):
        assert_fences_equal(got, want)
    geoms = shapely.from_wkb(pq.read_table(directory / CONTOURS_FILE).column("geometry").to_pylist()) if stored else []
    kinds = np.concatenate([s.kind for s in stored]) if stored else np.zeros(0)
    assert [g.geom_type for g in geoms] == ["Polygon" if k == ContourKind.POLYGON else "LineString" for k in kinds]


def test_identical_consecutive_sets_stay_apart(tmp_path: Path) -> None:
    # the same set written twice (same stamp, source and frame): before set_id the reader merged
    # them into one set with every contour twice
    fences = sample_fences(stamp_ns=5, source="fused")
    write_sets(tmp_path, [fences, fences, sample_fences(stamp_ns=5, source="lidar")])
    back = list(read_fences_parquet(tmp_path, batch_rows=4))
    assert len(back) == 3
    for got in back[:2]:
        assert_fences_equal(got, fences)
    c = pd.read_parquet(tmp_path / CONTOURS_FILE)
    v = pd.read_parquet(tmp_path / VERTICES_FILE)
    assert c["set_id"].tolist() == [0] * 3 + [1] * 3 + [2] * 3
    assert not c.duplicated(["set_id", "contour_id"]).any()
    assert not v.duplicated(["set_id", "contour_id", "vertex_index"]).any()
    assert str(c["set_id"].dtype) == "int64"


def test_set_ids_given_by_the_caller_must_increase(tmp_path: Path) -> None:
    with FencesParquetWriter(tmp_path) as out:
        out.write(sample_fences(), set_id=4)
        out.write(Fences.empty(), set_id=7)  # no rows, but the id is used
        out.write(sample_fences(), set_id=9)
        with pytest.raises(OutputError, match="set_id 9 does not increase"):
            out.write(sample_fences(), set_id=9)
    assert sorted(set(pd.read_parquet(tmp_path / CONTOURS_FILE)["set_id"])) == [4, 9]


def test_free_space_rows_union_to_the_free_area(tmp_path: Path) -> None:
    # outer 4 x 4 with a 1 x 1 hole: the free area is 15 m^2
    write_sets(tmp_path, [sample_fences(source="fused")])
    c = pd.read_parquet(tmp_path / CONTOURS_FILE)
    free = c[c["class"] == "free_space"]
    union = shapely.union_all(shapely.from_wkb(free["geometry"].to_numpy()))
    assert union.area == pytest.approx(15.0)
    assert free["area_m2"].sum() == pytest.approx(15.0)
    hole = c[c["class"] == "hole"]
    assert hole["parent_id"].tolist() == [0]
    assert shapely.from_wkb(hole["geometry"].iloc[0]).area == pytest.approx(1.0)
    # read back, the hole is a free-space polygon with its parent again
    (back,) = read_fences_parquet(tmp_path)
    assert back.contour_class.tolist() == [ContourClass.FREE_SPACE, ContourClass.FREE_SPACE, ContourClass.OBSTACLE]
    assert back.parent_id.tolist() == [NO_PARENT, 0, NO_PARENT]


def test_island_in_a_hole_is_free_space_again(tmp_path: Path) -> None:
    outer, hole = free_space_with_hole(size_m=10.0, hole_m=4.0)
    assert hole.contour_id is not None
    island = Contour(
        coords=[(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)],
        kind=ContourKind.POLYGON,
        contour_class=ContourClass.FREE_SPACE,
        contour_id=9,
        parent_id=hole.contour_id,
    )
    fences = Fences.from_contours([outer, hole, island], source="fused")
    write_sets(tmp_path, [fences])
    c = pd.read_parquet(tmp_path / CONTOURS_FILE)
    assert c["class"].tolist() == ["free_space", "hole", "free_space"]
    free = shapely.union_all(shapely.from_wkb(c.loc[c["class"] == "free_space", "geometry"].to_numpy()))
    assert free.area == pytest.approx(100.0 - 16.0 + 1.0)
    assert_fences_equal(next(read_fences_parquet(tmp_path)), fences)


def test_hole_row_without_parent_is_an_error(tmp_path: Path) -> None:
    write_sets(tmp_path, [sample_fences()])
    table = pq.read_table(tmp_path / CONTOURS_FILE)
    broken = table.set_column(table.schema.get_field_index("parent_id"), "parent_id", pa.nulls(3, pa.int64()))
    pq.write_table(broken, tmp_path / CONTOURS_FILE)
    with pytest.raises(LogReadError, match="class 'hole' but no parent_id"):
        list(read_fences_parquet(tmp_path))


def test_geometry_only_for_chosen_sources_and_bbox_always(tmp_path: Path) -> None:
    with FencesParquetWriter(tmp_path, geometry_sources={"fused"}) as out:
        out.write(sample_fences(source="lidar"))
        out.write(sample_fences(source="fused"))
    c = pd.read_parquet(tmp_path / CONTOURS_FILE)
    assert c.loc[c["source"] == "lidar", "geometry"].isna().all()
    assert c.loc[c["source"] == "fused", "geometry"].notna().all()
    # the outer square spans -2..2, the polyline (3, -1) (3, 0) (3.2, 1)
    assert c["bbox"].iloc[0] == {"xmin": -2.0, "ymin": -2.0, "xmax": 2.0, "ymax": 2.0}
    assert c["bbox"].iloc[2] == {"xmin": 3.0, "ymin": -1.0, "xmax": 3.2, "ymax": 1.0}
    # lengths and areas do not need the geometry
    np.testing.assert_allclose(c["area_m2"].iloc[:3], [15.0, 1.0, 0.0])
    back = list(read_fences_parquet(tmp_path))
    assert_fences_equal(back[0], sample_fences(source="lidar"))


def test_geoparquet_covering_and_float_encoding(tmp_path: Path) -> None:
    write_sets(tmp_path, [sample_fences()])
    geo = json.loads(pq.read_schema(tmp_path / CONTOURS_FILE).metadata[b"geo"])
    covering = geo["columns"]["geometry"]["covering"]["bbox"]
    assert covering == {
        "xmin": ["bbox", "xmin"],
        "ymin": ["bbox", "ymin"],
        "xmax": ["bbox", "xmax"],
        "ymax": ["bbox", "ymax"],
    }
    meta = pq.ParquetFile(tmp_path / VERTICES_FILE).metadata.row_group(0)
    encodings = {meta.column(i).path_in_schema: meta.column(i).encodings for i in range(meta.num_columns)}
    for name in ("x_m", "y_m"):
        assert "BYTE_STREAM_SPLIT" in encodings[name], name
    for name in ("sigma_m", "existence"):
        assert "BYTE_STREAM_SPLIT" not in encodings[name], name
        assert not any("DICT" in e for e in encodings[name]), name
    assert any("DICT" in e for e in encodings["source"])


def test_viewpoint_round_trip_and_null_without(tmp_path: Path) -> None:
    # a sensor set keeps its viewpoint (x, y, yaw) in three nullable columns, a fused set has none
    sensor = dataclasses.replace(sample_fences(), viewpoint=(1.5, -2.0, 0.25))
    fused = sample_fences(stamp_ns=2_000_000_000, source="fused")
    write_sets(tmp_path, [sensor, fused])
    c = pq.read_table(tmp_path / CONTOURS_FILE)
    n = sensor.n_contours
    assert c.column("viewpoint_x_m").to_pylist() == [1.5] * n + [None] * fused.n_contours
    assert c.column("viewpoint_yaw_rad").to_pylist()[:n] == [0.25] * n
    back = list(read_fences_parquet(tmp_path))
    assert back[0].viewpoint == (1.5, -2.0, 0.25)
    assert back[1].viewpoint is None


def test_schema_version_2_contours_read_without_viewpoint(tmp_path: Path) -> None:
    # tables written before the viewpoint columns (schema version 2) still read: no viewpoint
    write_sets(tmp_path, [dataclasses.replace(sample_fences(), viewpoint=(1.0, 2.0, 3.0))])
    table = pq.read_table(tmp_path / CONTOURS_FILE)
    old = table.drop_columns(["viewpoint_x_m", "viewpoint_y_m", "viewpoint_yaw_rad"])
    meta = dict(old.schema.metadata)
    meta[b"fencesctl.schema_version"] = b"2"
    pq.write_table(old.replace_schema_metadata(meta), tmp_path / CONTOURS_FILE)
    (back,) = read_fences_parquet(tmp_path)
    assert back.viewpoint is None
    assert back.n_contours == table.num_rows
    # a version this reader does not know is still refused, naming both it reads
    meta[b"fencesctl.schema_version"] = b"1"
    pq.write_table(old.replace_schema_metadata(meta), tmp_path / CONTOURS_FILE)
    with pytest.raises(SchemaError, match="reads '3' or '2'"):
        list(read_fences_parquet(tmp_path))
