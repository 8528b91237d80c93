"""The standard Fences outputs of a run, written together and read back from wherever they are.

An output folder of ``convert`` / ``extract`` / ``run`` holds, by name:

* :data:`MCAP_FILE` (``fences.mcap``): the Fences channels (and grids), for ROS tools;
* :data:`FOXGLOVE_FILE` (``fences.foxglove.mcap``): the Foxglove views (optional);
* ``vertices.parquet`` and ``contours.parquet``: the tables, for pandas / DuckDB / polars.
"""

from __future__ import annotations

import contextlib
from collections.abc import Collection, Iterable, Iterator
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fencesctl.core.errors import LogReadError, OutputError
from fencesctl.core.fences import Fences
from fencesctl.core.grid import GridSpec
from fencesctl.core.readings import StampedPose
from fencesctl.io.atomic import unwind
from fencesctl.io.fences_mcap import FUSED_SOURCE, FencesMcapWriter, foxglove_views_path, read_fences_mcap
from fencesctl.io.fences_parquet import CONTOURS_FILE, VERTICES_FILE, FencesParquetWriter, read_fences_parquet

__all__ = ["CONTOURS_FILE", "FOXGLOVE_FILE", "MCAP_FILE", "VERTICES_FILE", "FencesOutputs", "read_fences"]

MCAP_FILE = "fences.mcap"
FOXGLOVE_FILE = foxglove_views_path(MCAP_FILE).name


def read_fences(path: Path | str, sources: Collection[str] | None = None) -> Iterator[Fences]:
    """Stream the Fences sets stored at ``path``.

    Args:
        path: an output folder (``fences.mcap`` is preferred, else the Parquet pair), an
            ``.mcap`` file, or a folder holding ``vertices.parquet`` + ``contours.parquet``.
        sources: only sets of these sources (e.g. ``["fused"]``); in MCAP the other channels
            are not even decoded. ``None`` reads every set.

    Raises:
        LogReadError: when nothing readable is there (the message lists what was looked for),
            or when the file found is corrupt.
    """
    path = Path(path)
    if path.is_file():
        if path.suffix == ".mcap":
            return read_fences_mcap(path, sources)
        msg = f"{path}: not a Fences output (expected an .mcap file or a folder with {MCAP_FILE} or Parquet tables)"
        raise LogReadError(msg)
    if path.is_dir():
        if (path / MCAP_FILE).is_file():
            return read_fences_mcap(path / MCAP_FILE, sources)
        if (path / VERTICES_FILE).is_file() and (path / CONTOURS_FILE).is_file():
            sets = read_fences_parquet(path)
            return sets if sources is None else (f for f in sets if f.source in set(sources))
        msg = f"{path}: no Fences output in this folder (looked for {MCAP_FILE}, or {VERTICES_FILE} + {CONTOURS_FILE})"
        raise LogReadError(msg)
    msg = f"{path}: no such file or folder"
    raise LogReadError(msg)


class FencesOutputs:
    """Write the standard outputs of a run into ``outdir`` at once.

    ::

        with FencesOutputs(outdir) as out:
            for fences in sets:
                out.write(fences)

    Every file is written to a temporary name and renamed only when the block ends without
    error; on an error or Ctrl-C none of them is left behind.

    Args:
        outdir: output folder (created if needed).
        mcap: write ``fences.mcap``.
        parquet: write ``vertices.parquet`` and ``contours.parquet``.
        foxglove: write the Foxglove views ``fences.foxglove.mcap`` (only with ``mcap``).
        row_group_rows: Parquet rows per row group.
        sensor_geometry: also write the WKB ``geometry`` of sensor sets in ``contours.parquet``
            (fused sets always have it; without it sensor rows have a null geometry and their
            vertices only in ``vertices.parquet``).
        table_sources: write only sets of these sources into the Parquet tables (e.g.
            ``{"fused"}``; the MCAP file still gets every set); ``None``: all sets.

    Every set gets one ``set_id`` (``0, 1, 2, ...`` in write order) that the MCAP message and
    both tables carry alike.

    Raises:
        OutputError: if no output is selected.
    """

    def __init__(
        self,
        outdir: Path | str,
        *,
        mcap: bool = True,
        parquet: bool = True,
        foxglove: bool = True,
        row_group_rows: int | None = None,
        sensor_geometry: bool = True,
        table_sources: Collection[str] | None = None,
    ) -> None:
        if not (mcap or parquet):
            msg = f"{outdir}: no output selected (mcap and parquet are both off)"
            raise OutputError(msg)
        self.outdir = Path(outdir)
        self.mcap: FencesMcapWriter | None = (
            FencesMcapWriter(self.outdir / MCAP_FILE, foxglove=foxglove) if mcap else None
        )
        kwargs: dict[str, Any] = {} if row_group_rows is None else {"row_group_rows": row_group_rows}
        kwargs["geometry_sources"] = None if sensor_geometry else {FUSED_SOURCE}
        self.parquet: FencesParquetWriter | None = FencesParquetWriter(self.outdir, **kwargs) if parquet else None
        self.table_sources = None if table_sources is None else frozenset(table_sources)
        self._stack: contextlib.ExitStack | None = None
        self.sets_written = 0

    @property
    def paths(self) -> list[Path]:
        """The files this writer produces."""
        out: list[Path] = []
        if self.mcap is not None:
            out.append(self.mcap.path)
            if self.mcap.foxglove:
                out.append(self.mcap.foxglove_path)
        if self.parquet is not None:
            out += [self.parquet.vertices_path, self.parquet.contours_path]
        return out

    def __enter__(self) -> FencesOutputs:
        stack = contextlib.ExitStack()
        try:
            for writer in (self.mcap, self.parquet):
                if writer is not None:
                    stack.enter_context(writer)
        except BaseException as err:
            unwind(stack, err)
            raise
        self._stack = stack
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        stack, self._stack = self._stack, None
        if stack is not None:
            stack.__exit__(exc_type, exc, tb)

    def _require(self) -> None:
        if self._stack is None:
            msg = f"{self.outdir}: FencesOutputs used outside its 'with' block"
            raise OutputError(msg)

    def write(self, fences: Fences, *, view: bool = True) -> None:
        """Append one set to every selected output (``view=False``: no Foxglove view of it)."""
        self._require()
        if self.mcap is not None:
            self.mcap.write(fences, view=view, set_id=self.sets_written)
        if self.parquet is not None and (self.table_sources is None or fences.source in self.table_sources):
            self.parquet.write(fences, set_id=self.sets_written)
        self.sets_written += 1

    def write_many(self, sets: Iterable[Fences]) -> int:
        """Append every set of ``sets``; returns how many were written."""
        n = 0
        for fences in sets:
            self.write(fences)
            n += 1
        return n

    def write_grid(
        self,
        probability: NDArray[np.floating[Any]],
        spec: GridSpec,
        *,
        stamp_ns: int,
        observed: NDArray[np.bool_] | None = None,
    ) -> None:
        """Append a grid to the MCAP output (ignored without it); see :meth:`FencesMcapWriter.write_grid`."""
        self._require()
        if self.mcap is not None:
            self.mcap.write_grid(probability, spec, stamp_ns=stamp_ns, observed=observed)

    def write_poses(self, poses: Iterable[StampedPose]) -> None:
        """Append vehicle poses to the Foxglove views (ignored without them)."""
        self._require()
        if self.mcap is not None:
            self.mcap.write_poses(poses)
