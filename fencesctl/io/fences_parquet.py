"""Fences as tidy Parquet tables: ``vertices.parquet`` (one row per vertex) and ``contours.parquet``.

The column lists, types, nullability and docs come from ``schemas/tables/*.json`` (loaded with
:func:`fencesctl.io.schemas.table_definition`); nothing here repeats them. Each file stores
``fencesctl.schema_version`` and ``fencesctl.table`` in its key-value metadata; the contours
file is also GeoParquet 1.1.0: ``geo`` metadata with primary column ``geometry``, encoding
WKB, geometry types ``["Polygon", "LineString"]``, a ``bbox`` covering column and ``crs:
null`` (GeoParquet's "undefined CRS"): Fences coordinates live in the log's local frames
(``base_link``, ``odom``, ``map``) named by the ``frame_id`` column, not in a geodetic CRS.

Sets: every set written gets a ``set_id`` (``0, 1, 2, ...`` in write order, or the number the
caller passes, e.g. :class:`fencesctl.io.fences_files.FencesOutputs` so that the MCAP message
carries the same number). Both tables carry it, so ``(set_id, contour_id)`` is a unique key
of a contour and ``(set_id, contour_id, vertex_index)`` of a vertex, and the reader splits
sets where ``set_id`` changes, never by guessing from ``(stamp_ns, source, frame_id)``.

Holes: a hole row has ``class = hole`` (when its class is its parent's, which is always the
case for the free-space holes extraction produces), ``parent_id`` = its outer polygon and its
own ring as geometry; the outer polygon's geometry carries its holes as interior rings and its
``area_m2`` is net of them. (An island inside a hole, nesting depth 2, is ``free_space`` again,
and the hole's geometry has it as an interior ring.) So the obvious query is right: the union of the geometries of the
``class == 'free_space'`` rows is the free area, and ``sum(area_m2)`` over those rows is its
size when the polygons do not overlap. Reading gives a hole back its parent's class.

Geometry per contour row: a polyline is a ``LineString``; a polygon is a ``Polygon`` (shell
closed by repeating the first vertex). ``length_m`` is the own ring's perimeter / the
polyline's length; ``area_m2`` the polygon's area net of its holes (a hole row: the hole's
area; polylines: 0). ``geometry`` may be null when the writer is asked to keep it only for
fused sets (``geometry_sources``): the vertex table holds every coordinate anyway, and the
WKB repeats all of them (it was 97 % of the contour file); ``bbox`` is always written.

pandas reads the tables as-is (``pandas.read_parquet``): int64/int32/float64 columns keep their
dtype, strings become ``str``/``object``, ``geometry`` is ``bytes``; nullable integer
columns (``parent_id``) come back as pandas' nullable ``Int64`` (``<NA>`` for "no parent")
thanks to a small ``pandas`` entry in the key-value metadata derived from the JSON.

Storage: columns whose JSON definition says ``"encoding": "byte_stream_split"`` (the vertex
positions ``x_m``, ``y_m``) use that Parquet encoding: their exponent and high mantissa bytes
then compress under zstd (measured 15 % fewer bytes than PLAIN on the street sample, 5 % on
FR079), while ``sigma_m`` / ``existence``, which take few distinct values along a scan, compress
better PLAIN. Strings are dictionary encoded, nothing else is. Order: rows are written set by
set in write order, contours in set order, vertices in contour order. A set without contours
has no rows (its ``set_id`` is simply absent; the MCAP output keeps it). Writing streams: rows
are buffered and written as row groups of ``row_group_rows`` rows, so memory stays bounded
whatever the log length.
"""

from __future__ import annotations

import contextlib
import itertools
import json
from collections.abc import Collection, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import shapely
from numpy.typing import NDArray

from fencesctl.core.errors import FencesValidationError, LogReadError, OutputError, SchemaError
from fencesctl.core.fences import NO_PARENT, ContourClass, ContourKind, Fences, Label
from fencesctl.io.arrow_columns import binary_array, numpy_array, string_array
from fencesctl.io.atomic import atomic_path, join_writer_thread, unwind
from fencesctl.io.schemas import table_definition

__all__ = [
    "CONTOURS_FILE",
    "DEFAULT_ROW_GROUP_ROWS",
    "VERTICES_FILE",
    "FencesParquetWriter",
    "arrow_schema",
    "contour_geometry",
    "geo_metadata",
    "read_fences_parquet",
]

VERTICES_FILE = "vertices.parquet"
CONTOURS_FILE = "contours.parquet"
DEFAULT_ROW_GROUP_ROWS = 262_144

VIEWPOINT_COLUMNS = ("viewpoint_x_m", "viewpoint_y_m", "viewpoint_yaw_rad")
"""Contour-table columns of the set's sensor viewpoint (null: none), from schema version 3."""

_OLDER_VERSIONS: dict[str, dict[bytes, set[str]]] = {"contours": {b"2": set(VIEWPOINT_COLUMNS)}}
"""Older table versions the reader still reads, with the columns they lack."""

HOLE_CLASS = "hole"
"""Table value of ``class`` for a hole (a polygon with ``parent_id`` of its own class)."""
BBOX_FIELDS = ("xmin", "ymin", "xmax", "ymax")
SCHEMA_VERSION_KEY = b"fencesctl.schema_version"
TABLE_KEY = b"fencesctl.table"

_ARROW_TYPES: dict[str, pa.DataType] = {
    "int64": pa.int64(),
    "int32": pa.int32(),
    "float64": pa.float64(),
    "bool": pa.bool_(),
    "string": pa.string(),
    "binary": pa.binary(),
    "bbox": pa.struct([pa.field(name, pa.float64(), nullable=False) for name in BBOX_FIELDS]),
}


def geo_metadata() -> dict[str, Any]:
    """The GeoParquet 1.1.0 ``geo`` metadata of ``contours.parquet``."""
    return {
        "version": "1.1.0",
        "primary_column": "geometry",
        "columns": {
            "geometry": {
                "encoding": "WKB",
                "geometry_types": ["Polygon", "LineString"],
                "crs": None,
                "edges": "planar",
                "covering": {"bbox": {name: ["bbox", name] for name in BBOX_FIELDS}},
            }
        },
    }


def table_fields(table: str, definition: dict[str, Any]) -> list[pa.Field]:
    """The Arrow fields of a ``schemas/tables`` JSON definition (type, nullability, doc, encoding).

    Raises:
        SchemaError: for a column type without an Arrow type here.
    """
    fields = []
    for column in definition["columns"]:
        try:
            arrow_type = _ARROW_TYPES[column["type"]]
        except KeyError as err:
            msg = f"schemas/tables/{table}.json: column {column.get('name')!r} has unsupported type {column.get('type')!r}"
            raise SchemaError(msg) from err
        meta = {"doc": str(column.get("doc", ""))}
        if "encoding" in column:
            meta["encoding"] = str(column["encoding"])
        fields.append(pa.field(column["name"], arrow_type, nullable=bool(column["nullable"]), metadata=meta))
    return fields


def arrow_schema(table: str) -> pa.Schema:
    """The Arrow schema of table ``table`` (``vertices`` | ``contours``), built from its JSON.

    Raises:
        SchemaError: for an unknown table or column type.
    """
    definition = table_definition(table)
    fields = table_fields(table, definition)
    metadata = {SCHEMA_VERSION_KEY: str(definition["schema_version"]).encode(), TABLE_KEY: table.encode()}
    nullable_ints = [
        {
            "name": c["name"],
            "field_name": c["name"],
            "pandas_type": c["type"],
            "numpy_type": c["type"].capitalize(),
            "metadata": None,
        }
        for c in definition["columns"]
        if c["nullable"] and c["type"] in {"int64", "int32"}
    ]
    if nullable_ints:  # pandas restores these as its nullable Int64/Int32 instead of float64 with NaN
        metadata[b"pandas"] = json.dumps({"index_columns": [], "column_indexes": [], "columns": nullable_ints}).encode()
    if table == "contours":
        metadata[b"geo"] = json.dumps(geo_metadata()).encode()
    return pa.schema(fields, metadata=metadata)


_CodeEnum = type[Label] | type[ContourKind] | type[ContourClass]


def _members(enum: _CodeEnum) -> list[tuple[int, str]]:
    """``(code, text)`` of an enum's members, by code."""
    return sorted((int(member), member.text) for member in enum)


def _codes_to_text(codes: NDArray[Any], enum: _CodeEnum) -> pa.Array:
    names = string_array([text for _, text in _members(enum)])
    position = {code: i for i, (code, _) in enumerate(_members(enum))}
    lookup = np.full(max(position) + 1, -1, dtype=np.int32)
    lookup[list(position)] = list(position.values())
    return pc.take(names, numpy_array(lookup[codes.astype(np.intp)]))


def _text_to_codes(column: pa.ChunkedArray | pa.Array, enum: _CodeEnum, where: str) -> NDArray[np.int8]:
    members = _members(enum)
    index = pc.index_in(column, value_set=string_array([text for _, text in members]))
    if index.null_count:
        bad = pc.filter(column, pc.is_null(index))[0].as_py()
        msg = f"{where}: unknown value {bad!r}; expected one of {[text for _, text in members]}"
        raise LogReadError(msg)
    codes = np.array([code for code, _ in members], dtype=np.int8)
    return codes[np.asarray(index.to_numpy(zero_copy_only=False), dtype=np.intp)]


def contour_geometry(
    coords: NDArray[np.float64],
    offsets: NDArray[np.int64],
    kind: NDArray[np.int8],
    parent_index: NDArray[np.int64],
) -> tuple[NDArray[np.object_], NDArray[np.float64], NDArray[np.float64]]:
    """Shapely geometry, length and area of every contour, vectorised over ragged arrays.

    Args:
        coords: ``(N, 2)`` vertices, metres.
        offsets: ``(K + 1,)`` contour offsets into ``coords``.
        kind: ``(K,)`` :class:`ContourKind` codes.
        parent_index: ``(K,)`` position (``0..K-1``) of the parent polygon of a hole, ``-1``
            for contours that are not holes.

    Returns:
        ``(K,)`` geometries (``Polygon`` with holes as interior rings, or ``LineString``; a hole
        is the ``Polygon`` of its own ring), ``(K,)`` ``length_m`` (own ring perimeter /
        polyline length) and ``(K,)`` ``area_m2`` (area of the geometry: an outer polygon's net
        of its holes, a hole's own; 0 for polylines).
    """
    k = kind.size
    geometry = np.empty(k, dtype=object)
    length_m = np.zeros(k)
    area_m2 = np.zeros(k)
    if k == 0:
        return geometry, length_m, area_m2
    counts = np.diff(offsets)
    vertex_contour = np.repeat(np.arange(k), counts)
    is_polygon = kind == ContourKind.POLYGON
    position = np.cumsum(is_polygon) - 1  # polygon number of each polygon contour
    polygons = np.flatnonzero(is_polygon)
    if polygons.size:
        on_ring = is_polygon[vertex_contour]
        ring_xy = coords[on_ring]
        ring_of = position[vertex_contour[on_ring]]
        ends = np.cumsum(counts[polygons])
        closed_xy = np.insert(ring_xy, ends, coords[offsets[polygons]], axis=0)  # repeat first vertex
        closed_of = np.insert(ring_of, ends, np.arange(polygons.size))
        rings = shapely.linearrings(closed_xy, indices=closed_of)
        holes = polygons[parent_index[polygons] >= 0]
        target = np.concatenate([np.arange(polygons.size), position[parent_index[holes]]])
        ring = np.concatenate([np.arange(polygons.size), position[holes]])
        is_hole = np.concatenate([np.zeros(polygons.size, dtype=np.int8), np.ones(holes.size, dtype=np.int8)])
        order = np.lexsort((ring, is_hole, target))  # shell first, then holes in contour order
        geometry[polygons] = shapely.polygons(rings[ring[order]], indices=target[order])
        length_m[polygons] = shapely.length(rings)
        area_m2[polygons] = shapely.area(geometry[polygons])
    lines = np.flatnonzero(~is_polygon)
    if lines.size:
        on_line = ~is_polygon[vertex_contour]
        line_of = (np.cumsum(~is_polygon) - 1)[vertex_contour[on_line]]
        strings = shapely.linestrings(coords[on_line], indices=line_of)
        geometry[lines] = strings
        length_m[lines] = shapely.length(strings)
    return geometry, length_m, area_m2


def _parent_index(fences: Fences) -> NDArray[np.int64]:
    out = np.full(fences.n_contours, -1, dtype=np.int64)
    holes = np.flatnonzero(fences.parent_id != NO_PARENT)
    if holes.size:
        order = np.argsort(fences.contour_id, kind="stable")
        found = np.searchsorted(fences.contour_id[order], fences.parent_id[holes])
        out[holes] = order[found]
    return out


def _depth(parent_index: NDArray[np.int64]) -> NDArray[np.int64]:
    """Nesting depth of every contour: 0 outer, 1 hole, 2 island in a hole, ... (cycles stop at K)."""
    depth = np.zeros(parent_index.size, dtype=np.int64)
    up = parent_index.copy()
    for _ in range(parent_index.size):
        inside = up >= 0
        if not inside.any():
            break
        depth += inside
        up = np.where(inside, parent_index[np.maximum(up, 0)], -1)
    return depth


def _bbox(coords: NDArray[np.float64], offsets: NDArray[np.int64]) -> pa.StructArray:
    """GeoParquet ``bbox`` covering struct of every contour (each has >= 2 vertices)."""
    starts = offsets[:-1]
    lo = np.minimum.reduceat(coords, starts, axis=0) if starts.size else np.zeros((0, 2))
    hi = np.maximum.reduceat(coords, starts, axis=0) if starts.size else np.zeros((0, 2))
    arrays = [numpy_array(lo[:, 0]), numpy_array(lo[:, 1]), numpy_array(hi[:, 0]), numpy_array(hi[:, 1])]
    return pa.StructArray.from_arrays(arrays, fields=list(_ARROW_TYPES["bbox"]))


def _repeat_text(values: list[str], counts: NDArray[np.int64]) -> pa.Array:
    """One string per set repeated ``counts`` times, as a dictionary take (no per-row Python)."""
    return pc.take(string_array(values), numpy_array(np.repeat(np.arange(len(values)), counts)))


class _TableFile:
    """One Parquet file being written in row groups of exactly ``rows`` (the last may be shorter).

    Row groups are encoded and compressed on one writer thread (pyarrow releases the GIL
    there), in the order they are handed over, while the caller converts the next sets: the
    file is the one a direct ``write_table`` per row group writes. At most one row group is in
    flight; its error, if any, is raised by the next flush.
    """

    def __init__(self, path: Path, schema: pa.Schema, rows: int, compression: str) -> None:
        self.schema = schema
        self.rows = rows
        split = [f.name for f in schema if (f.metadata or {}).get(b"encoding") == b"byte_stream_split"]
        self.writer = pq.ParquetWriter(
            path,
            schema,
            compression=compression,
            use_byte_stream_split=split or False,
            # only strings are dictionary encoded: a float dictionary overflows and falls back
            # to PLAIN after costing more than PLAIN would (measured: street x_m 3.31 vs 2.66 MB)
            use_dictionary=[f.name for f in schema if f.type == pa.string()],
            write_statistics=True,
        )
        self.pending: list[pa.Table] = []
        self.pending_rows = 0
        self.rows_written = 0
        self._thread = ThreadPoolExecutor(max_workers=1, thread_name_prefix="fencesctl-parquet")
        self._in_flight: Future[None] | None = None

    def _wait(self) -> None:
        """Wait for the row group in flight; re-raise its error."""
        job, self._in_flight = self._in_flight, None
        if job is not None:
            job.result()

    def close(self) -> None:
        """Finish the row group in flight (its error was or will be raised by a flush), then close the file.

        The writer thread is joined even when Ctrl-C or SIGTERM interrupts the wait (the
        interruption is raised once the thread is done), so no row group is still being
        written into the file when the caller removes it or its staging folder.
        """
        interrupted = join_writer_thread(self._thread)
        try:
            self.writer.close()
        finally:
            if interrupted is not None:
                raise interrupted

    def append(self, table: pa.Table) -> None:
        self.pending.append(table)
        self.pending_rows += table.num_rows
        if self.pending_rows >= self.rows:
            self.flush(final=False)

    def flush(self, *, final: bool) -> None:
        """Hand the full row groups pending to the writer thread; ``final``: all rows, and wait until written."""
        if self.pending:
            table = pa.concat_tables(self.pending)
            full = table.num_rows if final else (table.num_rows // self.rows) * self.rows
            if full:
                self._wait()
                self._in_flight = self._thread.submit(
                    self.writer.write_table, table.slice(0, full), row_group_size=self.rows
                )
                self.rows_written += full
            rest = table.slice(full)
            self.pending = [rest] if rest.num_rows else []
            self.pending_rows = rest.num_rows
        if final:
            self._wait()


class FencesParquetWriter:
    """Stream Fences sets into ``vertices.parquet`` and ``contours.parquet``.

    Use as a context manager; both files appear (each renamed from a temporary file) only
    when the block ends without error::

        with FencesParquetWriter(outdir) as out:
            for fences in sets:
                out.write(fences)

    Args:
        dir_or_paths: an output folder (files :data:`VERTICES_FILE` and :data:`CONTOURS_FILE`
            in it) or a ``(vertices_path, contours_path)`` pair.
        row_group_rows: rows per row group; sets are buffered until this many rows are
            pending, so memory is bounded by about one row group per table.
        compression: Parquet compression codec.
        geometry_sources: write WKB ``geometry`` only for sets of these sources (e.g.
            ``{"fused"}``; the others get a null geometry, their vertices stay in the vertex
            table); ``None`` writes it for every set.
    """

    def __init__(
        self,
        dir_or_paths: Path | str | tuple[Path | str, Path | str],
        *,
        row_group_rows: int = DEFAULT_ROW_GROUP_ROWS,
        compression: str = "zstd",
        geometry_sources: Collection[str] | None = None,
    ) -> None:
        if isinstance(dir_or_paths, tuple):
            self.vertices_path, self.contours_path = Path(dir_or_paths[0]), Path(dir_or_paths[1])
        else:
            self.vertices_path = Path(dir_or_paths) / VERTICES_FILE
            self.contours_path = Path(dir_or_paths) / CONTOURS_FILE
        if row_group_rows < 1:
            msg = f"row_group_rows must be >= 1, got {row_group_rows}"
            raise OutputError(msg)
        self.row_group_rows = row_group_rows
        self.compression = compression
        self.geometry_sources = None if geometry_sources is None else frozenset(geometry_sources)
        self._stack: contextlib.ExitStack | None = None
        self._vertices: _TableFile | None = None
        self._contours: _TableFile | None = None
        self._buffer: list[tuple[Fences, int]] = []
        self._buffer_rows = 0
        self.sets_written = 0
        self._last_set_id = -1

    def __enter__(self) -> FencesParquetWriter:
        stack = contextlib.ExitStack()
        try:
            tmp_v = stack.enter_context(atomic_path(self.vertices_path))
            tmp_c = stack.enter_context(atomic_path(self.contours_path))
            self._vertices = _TableFile(tmp_v, arrow_schema("vertices"), self.row_group_rows, self.compression)
            stack.callback(self._vertices.close)
            self._contours = _TableFile(tmp_c, arrow_schema("contours"), self.row_group_rows, self.compression)
            stack.callback(self._contours.close)
        except OSError as err:
            unwind(stack, err)
            msg = f"{self.vertices_path.parent}: cannot create Parquet output: {err}"
            raise OutputError(msg) from err
        except BaseException as err:
            unwind(stack, err)
            raise
        self._stack = stack
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        stack = self._stack
        self._stack = None
        if stack is None:
            return
        if exc_type is None:
            try:
                self._convert()
                for file in (self._vertices, self._contours):
                    if file is not None:
                        file.flush(final=True)
            except BaseException as err:
                stack.__exit__(type(err), err, err.__traceback__)
                raise
        stack.__exit__(exc_type, exc, tb)
        self._vertices = self._contours = None

    def write(self, fences: Fences, *, set_id: int | None = None) -> None:
        """Buffer one set; full row groups are written as the buffer fills.

        Args:
            fences: the set.
            set_id: its ``set_id`` (default: the number of sets written before it). Ids must
                be unique within the file; a repeated one is an error.

        Raises:
            OutputError: outside the ``with`` block, or for a ``set_id`` not larger than the
                previous one (ids increase, which keeps them unique and the reader streaming).
        """
        if self._stack is None:
            msg = f"{self.vertices_path.parent}: FencesParquetWriter used outside its 'with' block"
            raise OutputError(msg)
        number = self.sets_written if set_id is None else int(set_id)
        if number <= self._last_set_id:
            msg = f"{self.contours_path}: set_id {number} does not increase (previous {self._last_set_id})"
            raise OutputError(msg)
        self._last_set_id = number
        self.sets_written += 1
        if fences.n_contours == 0:
            return
        self._buffer.append((fences, number))
        self._buffer_rows += fences.n_vertices
        if self._buffer_rows >= self.row_group_rows:  # vertices outnumber contours
            self._convert()

    def _convert(self) -> None:
        """Turn the buffered sets into one Arrow table per file (all sets at once)."""
        buffered, self._buffer, self._buffer_rows = self._buffer, [], 0
        if not buffered or self._vertices is None or self._contours is None:
            return
        sets = [fences for fences, _ in buffered]
        set_ids = np.array([number for _, number in buffered], dtype=np.int64)
        n_v = np.array([s.n_vertices for s in sets], dtype=np.int64)
        n_c = np.array([s.n_contours for s in sets], dtype=np.int64)
        stamps = np.array([s.stamp_ns for s in sets], dtype=np.int64)
        sources = [s.source for s in sets]
        frames = [s.frame_id for s in sets]
        coords = np.concatenate([s.coords for s in sets])
        # every set's offsets end to end: the differences within a set are its contour sizes
        set_offsets = np.concatenate([s.offsets for s in sets])
        within = np.ones(set_offsets.size - 1, dtype=bool)
        within[(np.cumsum(n_c + 1) - 1)[:-1]] = False  # from a set's last offset to the next set's first
        counts = np.diff(set_offsets)[within]
        offsets = np.concatenate([[0], np.cumsum(counts)])
        contour_id = np.concatenate([s.contour_id for s in sets])
        parent_id = np.concatenate([s.parent_id for s in sets])
        kind = np.concatenate([s.kind for s in sets])
        contour_class = np.concatenate([s.contour_class for s in sets])
        parent_index = np.full(kind.size, -1, dtype=np.int64)
        first_contour = np.cumsum(n_c) - n_c
        with_holes = np.unique(np.repeat(np.arange(len(sets)), n_c)[parent_id != NO_PARENT])
        for i in with_holes.tolist():  # only sets with holes need the id -> position look-up
            local = _parent_index(sets[i])
            parent_index[first_contour[i] : first_contour[i] + n_c[i]] = np.where(
                local >= 0, local + first_contour[i], -1
            )
        vertex_contour = np.repeat(np.arange(counts.size), counts)

        columns_v = {
            "set_id": numpy_array(np.repeat(set_ids, n_v)),
            "stamp_ns": numpy_array(np.repeat(stamps, n_v)),
            "source": _repeat_text(sources, n_v),
            "frame_id": _repeat_text(frames, n_v),
            "contour_id": numpy_array(contour_id[vertex_contour]),
            "vertex_index": numpy_array((np.arange(offsets[-1]) - offsets[vertex_contour]).astype(np.int32)),
            "x_m": numpy_array(coords[:, 0]),
            "y_m": numpy_array(coords[:, 1]),
            "sigma_m": numpy_array(np.concatenate([s.sigma_m for s in sets])),
            "existence": numpy_array(np.concatenate([s.existence for s in sets])),
            "label": _codes_to_text(np.concatenate([s.label for s in sets]), Label),
        }
        self._vertices.append(self._table(self._vertices.schema, columns_v))

        with_geometry = np.repeat(
            np.array([self.geometry_sources is None or s.source in self.geometry_sources for s in sets]), n_c
        )
        geometry, length_m, area_m2 = contour_geometry(coords, offsets, kind, parent_index)
        wkb = np.full(kind.size, None, dtype=object)
        if np.any(with_geometry):
            wkb[with_geometry] = shapely.to_wkb(geometry[with_geometry], output_dimension=2, byte_order=1)
        # a hole (odd nesting depth: a hole, not an island inside a hole) of its parent's class
        # is tagged 'hole', so that class == 'free_space' selects the polygons whose geometry
        # (holes as interior rings) is the free area
        is_hole = (_depth(parent_index) % 2 == 1) & (parent_index >= 0)
        same_class = is_hole & (contour_class == contour_class[np.maximum(parent_index, 0)])
        hole = string_array([HOLE_CLASS])[0]  # an Arrow scalar: a Python str would be converted by pa.scalar
        class_text = pc.if_else(numpy_array(same_class), hole, _codes_to_text(contour_class, ContourClass))
        viewpoints = np.array(
            [s.viewpoint if s.viewpoint is not None else (np.nan,) * 3 for s in sets], dtype=np.float64
        )
        per_contour = np.repeat(viewpoints.reshape(-1, 3), n_c, axis=0)
        columns_c = {
            "set_id": numpy_array(np.repeat(set_ids, n_c)),
            "stamp_ns": numpy_array(np.repeat(stamps, n_c)),
            "source": _repeat_text(sources, n_c),
            "frame_id": _repeat_text(frames, n_c),
            **{
                name: numpy_array(per_contour[:, k], mask=np.isnan(per_contour[:, k]))
                for k, name in enumerate(VIEWPOINT_COLUMNS)
            },
            "contour_id": numpy_array(contour_id),
            "kind": _codes_to_text(kind, ContourKind),
            "class": class_text,
            "parent_id": numpy_array(parent_id, mask=parent_id == NO_PARENT),
            "n_vertices": numpy_array(counts.astype(np.int32)),
            "length_m": numpy_array(length_m),
            "area_m2": numpy_array(area_m2),
            "bbox": _bbox(coords, offsets),
            "geometry": binary_array(wkb.tolist()),
        }
        self._contours.append(self._table(self._contours.schema, columns_c))

    @staticmethod
    def _table(schema: pa.Schema, columns: dict[str, pa.Array]) -> pa.Table:
        missing = set(schema.names) ^ set(columns)
        if missing:  # the JSON schema changed without this writer following
            msg = f"Parquet writer and schemas/tables disagree on columns {sorted(missing)}"
            raise SchemaError(msg)
        return pa.Table.from_arrays(
            [columns[name].cast(schema.field(name).type) for name in schema.names], schema=schema
        )


# -- reading ------------------------------------------------------------------------------


def _open_table(path: Path, table: str) -> pq.ParquetFile:
    try:
        file = pq.ParquetFile(path)
    except FileNotFoundError as err:
        msg = f"{path}: no such Parquet file"
        raise LogReadError(msg) from err
    except (OSError, pa.ArrowException) as err:
        msg = f"{path}: cannot read Parquet: {err}"
        raise LogReadError(msg) from err
    metadata = file.schema_arrow.metadata or {}
    version = metadata.get(SCHEMA_VERSION_KEY)
    expected = str(table_definition(table)["schema_version"]).encode()
    older = _OLDER_VERSIONS.get(table, {})
    if version != expected and version not in older:
        got = None if version is None else version.decode(errors="replace")
        readable = " or ".join(repr(v.decode()) for v in [expected, *older])
        msg = f"{path}: fencesctl.schema_version is {got!r}, this reader reads {readable}"
        raise SchemaError(msg)
    missing = set(arrow_schema(table).names) - set(file.schema_arrow.names) - older.get(version or b"", set())
    if missing:
        msg = f"{path}: missing columns {sorted(missing)}"
        raise SchemaError(msg)
    return file


class _VertexStream:
    """Hands out exactly ``n`` vertex rows at a time from the batches of ``vertices.parquet``."""

    _COLUMNS = ("set_id", "contour_id", "vertex_index", "x_m", "y_m", "sigma_m", "existence", "label")

    def __init__(self, file: pq.ParquetFile, path: Path, batch_rows: int) -> None:
        self._batches = file.iter_batches(batch_size=batch_rows, columns=list(self._COLUMNS))
        self._path = path
        self._chunks: list[dict[str, NDArray[Any]]] = []
        self._available = 0
        self.row = 0

    def _pull(self) -> bool:
        batch = next(self._batches, None)
        if batch is None:
            return False
        where = f"{self._path}, column 'label'"
        chunk = {name: batch.column(name).to_numpy(zero_copy_only=False) for name in self._COLUMNS if name != "label"}
        chunk["label"] = _text_to_codes(batch.column("label"), Label, where)
        self._chunks.append(chunk)
        self._available += batch.num_rows
        return True

    def take(self, n: int) -> dict[str, NDArray[Any]]:
        while self._available < n:
            if not self._pull():
                msg = f"{self._path}: ends at row {self.row + self._available}, contours.parquet needs {n - self._available} more vertices"
                raise LogReadError(msg)
        joined = {name: np.concatenate([c[name] for c in self._chunks]) for name in self._COLUMNS}
        out = {name: values[:n] for name, values in joined.items()}
        rest = {name: values[n:] for name, values in joined.items()}
        self._available -= n
        self._chunks = [rest] if self._available else []
        self.row += n
        return out

    def exhausted(self) -> bool:
        return self._available == 0 and not self._pull()


def _class_codes(column: pa.ChunkedArray | pa.Array, where: str) -> tuple[NDArray[np.int8], NDArray[np.bool_]]:
    """``contour_class`` codes of a ``class`` column and where it says ``hole`` (code -1 there)."""
    hole = pc.equal(column, HOLE_CLASS).to_numpy(zero_copy_only=False)
    named = pc.if_else(pc.equal(column, HOLE_CLASS), ContourClass.FREE_SPACE.text, column)
    codes = _text_to_codes(named, ContourClass, where)
    codes[hole] = -1
    return codes, hole


def _contour_columns(batch: pa.RecordBatch, path: Path) -> dict[str, NDArray[Any]]:
    out: dict[str, NDArray[Any]] = {
        name: batch.column(name).to_numpy(zero_copy_only=False)
        for name in ("set_id", "stamp_ns", "source", "frame_id", "contour_id", "n_vertices")
    }
    names = batch.schema.names
    for name in VIEWPOINT_COLUMNS:  # absent from schema version 2 tables: no viewpoint
        column = pc.fill_null(batch.column(name), np.nan) if name in names else None
        out[name] = np.full(batch.num_rows, np.nan) if column is None else column.to_numpy(zero_copy_only=False)
    out["parent_id"] = pc.fill_null(batch.column("parent_id"), NO_PARENT).to_numpy(zero_copy_only=False)
    out["kind"] = _text_to_codes(batch.column("kind"), ContourKind, f"{path}, column 'kind'")
    out["class"], hole = _class_codes(batch.column("class"), f"{path}, column 'class'")
    bad = hole & (out["parent_id"] == NO_PARENT)
    if np.any(bad):
        msg = f"{path}: row {int(np.flatnonzero(bad)[0])} of a batch has class 'hole' but no parent_id"
        raise LogReadError(msg)
    # a new set starts where set_id changes from the previous row
    n = batch.num_rows
    change = np.zeros(n, dtype=bool)
    if n > 1:
        change[1:] = out["set_id"][1:] != out["set_id"][:-1]
    out["change"] = change
    return out


def read_fences_parquet(directory: Path | str, *, batch_rows: int = DEFAULT_ROW_GROUP_ROWS) -> Iterator[Fences]:
    """Stream the Fences sets stored in ``vertices.parquet`` + ``contours.parquet`` of a folder.

    Consecutive contour rows with the same ``set_id`` form one set, in file order; their
    vertices are the next ``sum(n_vertices)`` vertex rows (checked: same ``set_id``,
    ``contour_id`` and ``vertex_index``). A ``hole`` row gets its parent's class back. Reading is by
    batches, so memory is bounded by a batch plus the largest set.

    Args:
        directory: folder holding both files.
        batch_rows: rows read per batch.

    Yields:
        The sets, equal to what :class:`FencesParquetWriter` was given (sets without contours
        are not stored).

    Raises:
        LogReadError: if a file is missing, unreadable or the two tables disagree.
        SchemaError: if a file has another ``fencesctl.schema_version`` or lacks columns.
    """
    directory = Path(directory)
    v_path, c_path = directory / VERTICES_FILE, directory / CONTOURS_FILE
    contours = _open_table(c_path, "contours")
    vertices = _VertexStream(_open_table(v_path, "vertices"), v_path, batch_rows)
    carry: dict[str, NDArray[Any]] | None = None
    contour_row = 0
    try:
        for batch in contours.iter_batches(batch_size=batch_rows):
            cols = _contour_columns(batch, c_path)
            if carry is not None:
                if batch.num_rows:
                    cols["change"][0] = carry["set_id"][-1] != cols["set_id"][0]
                cols = {name: np.concatenate([carry[name], cols[name]]) for name in cols}
            starts = np.flatnonzero(cols["change"])
            starts = np.concatenate([[0], starts[starts > 0]])
            for lo, hi in itertools.pairwise(starts):
                yield _assemble(cols, int(lo), int(hi), vertices, c_path, contour_row)
                contour_row += int(hi - lo)
            last = int(starts[-1]) if cols["stamp_ns"].size else 0
            carry = {name: values[last:] for name, values in cols.items()} if cols["stamp_ns"].size else None
            if carry is not None:
                carry["change"] = carry["change"].copy()
                carry["change"][0] = True
        if carry is not None and carry["stamp_ns"].size:
            yield _assemble(carry, 0, int(carry["stamp_ns"].size), vertices, c_path, contour_row)
    except (OSError, pa.ArrowException) as err:
        msg = f"{directory}: cannot read Parquet tables: {err}"
        raise LogReadError(msg) from err
    if not vertices.exhausted():
        msg = f"{v_path}: has vertex rows beyond row {vertices.row} that no contour in {c_path} owns"
        raise LogReadError(msg)


def _assemble(
    cols: dict[str, NDArray[Any]], lo: int, hi: int, vertices: _VertexStream, c_path: Path, contour_row: int
) -> Fences:
    counts = cols["n_vertices"][lo:hi].astype(np.int64)
    if np.any(counts < 0):
        msg = f"{c_path}: negative n_vertices near row {contour_row}"
        raise LogReadError(msg)
    first_vertex_row = vertices.row
    v = vertices.take(int(counts.sum()))
    contour_id = cols["contour_id"][lo:hi].astype(np.int64)
    offsets = np.concatenate([[0], np.cumsum(counts)])
    owner = np.repeat(np.arange(counts.size), counts)
    expected_index = np.arange(offsets[-1]) - offsets[owner]
    set_id = int(cols["set_id"][lo])
    bad = (v["set_id"] != set_id) | (v["contour_id"] != contour_id[owner]) | (v["vertex_index"] != expected_index)
    if np.any(bad):
        row = first_vertex_row + int(np.flatnonzero(bad)[0])
        msg = f"vertices.parquet row {row} does not match contours.parquet (contour rows from {contour_row}): set_id/contour_id/vertex_index out of order"
        raise LogReadError(msg)
    parent_id = cols["parent_id"][lo:hi].astype(np.int64)
    contour_class = cols["class"][lo:hi].copy()
    holes = np.flatnonzero(contour_class < 0)
    if holes.size:  # a 'hole' row has its parent's class
        order = np.argsort(contour_id, kind="stable")
        found = np.searchsorted(contour_id[order], parent_id[holes]).clip(0, contour_id.size - 1)
        parent = order[found]
        if np.any(contour_id[parent] != parent_id[holes]):
            msg = f"{c_path}: set_id {set_id}: a 'hole' row names a parent_id that is not in its set"
            raise LogReadError(msg)
        contour_class[holes] = contour_class[parent]
        if np.any(contour_class[holes] < 0):
            msg = f"{c_path}: set_id {set_id}: a 'hole' row's parent is itself a hole"
            raise LogReadError(msg)
    source = str(cols["source"][lo])
    view = tuple(float(cols[name][lo]) for name in VIEWPOINT_COLUMNS)
    viewpoint = None if any(np.isnan(view)) else (view[0], view[1], view[2])
    try:
        return Fences(
            coords=np.column_stack([v["x_m"], v["y_m"]]),
            offsets=offsets,
            sigma_m=v["sigma_m"],
            existence=v["existence"],
            label=v["label"],
            kind=cols["kind"][lo:hi],
            contour_class=contour_class,
            contour_id=contour_id,
            parent_id=parent_id,
            stamp_ns=int(cols["stamp_ns"][lo]),
            frame_id=str(cols["frame_id"][lo]),
            source=source,
            viewpoint=viewpoint,
        )
    except FencesValidationError as err:
        msg = (
            f"{c_path}: rows {contour_row}..{contour_row + hi - lo - 1} (source {source!r}) are not a valid set: {err}"
        )
        raise LogReadError(msg) from err
