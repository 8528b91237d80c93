"""Bytes of a run's outputs under each storage choice of the Parquet tables (issue 13, "Sizes").

Usage: ``.venv/bin/python benchmarks/bench_output_sizes.py OUT`` where ``OUT`` is the output
folder of ``fencesctl run`` (its ``fences.mcap`` holds every sensor and fused set, whatever the
tables hold). The sets are read back from ``fences.mcap`` and the two tables are written again,
in the same process, with each choice added in turn:

1. ``v1 layout``: every set in the tables, WKB geometry for every contour, pyarrow's default
   encodings (dictionary tried on every column, PLAIN floats), zstd - the layout before issue 13
   (plus the new ``set_id`` and ``bbox`` columns);
2. ``+ byte_stream_split``: floats BYTE_STREAM_SPLIT, dictionaries only for strings;
3. ``+ geometry fused only``: sensor rows get a null geometry (their vertices stay in
   ``vertices.parquet``; ``outputs.sensor_geometry: true`` brings it back);
4. ``+ sensor sets in fences.mcap only``: the default (``outputs.sensor_tables: false``).

The other files of ``OUT`` (MCAP, Foxglove views, grid, pictures, summary) are counted as they
are. Printed: bytes of the tables, of all outputs, and each total's ratio to the v1 total.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import pyarrow.parquet as pq

from fencesctl.io.fences_files import FencesOutputs
from fencesctl.io.fences_mcap import FUSED_SOURCE, read_fences_mcap
from fencesctl.io.fences_parquet import CONTOURS_FILE, VERTICES_FILE


def tables_bytes(out: Path, *, sensor_geometry: bool, sensor_tables: bool, mcap: Path) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        target = Path(tmp)
        tables = None if sensor_tables else {FUSED_SOURCE}
        with FencesOutputs(target, mcap=False, sensor_geometry=sensor_geometry, table_sources=tables) as writer:
            for fences in read_fences_mcap(mcap):
                writer.write(fences)
        return sum((target / name).stat().st_size for name in (VERTICES_FILE, CONTOURS_FILE))


def v1_bytes(mcap: Path) -> int:
    """The tables with every set and geometry, re-encoded with pyarrow's defaults."""
    with tempfile.TemporaryDirectory() as tmp:
        target = Path(tmp)
        with FencesOutputs(target, mcap=False, sensor_geometry=True) as writer:
            for fences in read_fences_mcap(mcap):
                writer.write(fences)
        total = 0
        for name in (VERTICES_FILE, CONTOURS_FILE):
            table = pq.read_table(target / name)
            pq.write_table(table, target / f"v1_{name}", compression="zstd", row_group_size=65_536)
            total += (target / f"v1_{name}").stat().st_size
        return total


def main() -> None:
    out = Path(sys.argv[1])
    mcap = out / "fences.mcap"
    others = sum(
        p.stat().st_size for p in out.iterdir() if p.is_file() and p.name not in (VERTICES_FILE, CONTOURS_FILE)
    )
    rows = [("v1 layout", v1_bytes(mcap))]
    rows.append(("+ byte_stream_split", tables_bytes(out, sensor_geometry=True, sensor_tables=True, mcap=mcap)))
    rows.append(("+ geometry fused only", tables_bytes(out, sensor_geometry=False, sensor_tables=True, mcap=mcap)))
    rows.append(
        ("+ sensor sets in fences.mcap only", tables_bytes(out, sensor_geometry=False, sensor_tables=False, mcap=mcap))
    )
    base = rows[0][1] + others
    print(f"{out}: other outputs {others / 1e6:.2f} MB")
    print(f"{'choice':36s} {'tables MB':>10s} {'all MB':>8s} {'ratio':>6s}")
    for name, size in rows:
        print(f"{name:36s} {size / 1e6:10.2f} {(size + others) / 1e6:8.2f} {(size + others) / base:6.2f}")


if __name__ == "__main__":
    main()
