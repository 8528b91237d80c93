"""Lossless grid files: the exchange between ``fencesctl fuse`` and ``fencesctl extract``.

Format (``grid.npz``, version :data:`FORMAT_VERSION`): a NumPy ``.npz`` archive written
with ``numpy.savez_compressed`` (zip + deflate, lossless), read with ``allow_pickle=False``:

* ``logodds``: ``(rows, cols)`` float32 log-odds of occupancy, ``[row, col]`` indexed with the
  :class:`~fencesctl.core.grid.GridSpec` convention (rows along +y, origin = outer corner of
  cell ``[0, 0]``);
* ``observed`` (optional): ``(rows, cols)`` bool, True where any evidence was fused;
* ``header``: a 0-d unicode array holding JSON
  ``{"format": "fencesctl.grid", "version": 1, "spec": {GridSpec fields}, "metadata": {...}}``.

Floats in the JSON header are written with ``repr`` precision, so the spec round-trips
exactly. The file is written to a temporary path beside the target and renamed.
"""

from __future__ import annotations

import dataclasses
import json
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fencesctl.core.errors import FencesValidationError, LogReadError, OutputError
from fencesctl.core.grid import GridSpec
from fencesctl.io.atomic import atomic_path

__all__ = ["FORMAT_NAME", "FORMAT_VERSION", "read_grid", "write_grid"]

FORMAT_NAME = "fencesctl.grid"
FORMAT_VERSION = 1


def write_grid(
    path: Path | str,
    logodds: NDArray[np.float32],
    spec: GridSpec,
    observed: NDArray[np.bool_] | None = None,
    metadata: dict[str, Any] | None = None,
) -> None:
    """Write a grid file (see the module docstring for the format).

    Args:
        path: target file (conventionally ``grid.npz``).
        logodds: ``(rows, cols)`` float32 log-odds on ``spec``.
        spec: placement of the grid.
        observed: optional ``(rows, cols)`` bool mask of observed cells.
        metadata: JSON-serialisable extras (pipeline config, sources, clamp limits, ...).

    Raises:
        OutputError: on a shape or dtype mismatch, metadata that JSON cannot hold, or a
            write failure.
    """
    path = Path(path)
    grid = np.asarray(logodds)
    if grid.dtype != np.float32 or grid.shape != spec.shape:
        msg = f"{path}: logodds must be float32 of shape {spec.shape}, got {grid.dtype} {grid.shape}"
        raise OutputError(msg)
    arrays: dict[str, NDArray[Any]] = {"logodds": np.ascontiguousarray(grid)}
    if observed is not None:
        mask = np.asarray(observed)
        if mask.dtype != np.bool_ or mask.shape != spec.shape:
            msg = f"{path}: observed must be bool of shape {spec.shape}, got {mask.dtype} {mask.shape}"
            raise OutputError(msg)
        arrays["observed"] = np.ascontiguousarray(mask)
    header = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "spec": dataclasses.asdict(spec),
        "metadata": {} if metadata is None else metadata,
    }
    try:
        text = json.dumps(header, allow_nan=False)
    except (TypeError, ValueError) as err:
        msg = f"{path}: grid metadata is not JSON-serialisable: {err}"
        raise OutputError(msg) from err
    arrays["header"] = np.array(text)
    try:
        with atomic_path(path) as tmp, tmp.open("wb") as stream:
            np.savez_compressed(stream, allow_pickle=False, **arrays)
    except OSError as err:
        msg = f"{path}: cannot write grid file: {err}"
        raise OutputError(msg) from err


def read_grid(path: Path | str) -> tuple[NDArray[np.float32], GridSpec, NDArray[np.bool_] | None, dict[str, Any]]:
    """Read a grid file written by :func:`write_grid`, bit for bit.

    Returns:
        ``(logodds, spec, observed, metadata)``; ``observed`` is None if none was stored.

    Raises:
        LogReadError: if the file is missing, not a grid file, corrupt or of another version;
            the message names the file.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as archive:
            names = set(archive.files)
            if not {"logodds", "header"} <= names:
                msg = f"{path}: not a fencesctl grid file (arrays {sorted(names)})"
                raise LogReadError(msg)
            header = json.loads(str(archive["header"]))
            logodds = archive["logodds"]
            observed = archive["observed"] if "observed" in names else None
    except LogReadError:
        raise
    except FileNotFoundError as err:
        msg = f"{path}: no such grid file"
        raise LogReadError(msg) from err
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error, json.JSONDecodeError) as err:
        msg = f"{path}: corrupt grid file: {type(err).__name__}: {err}"
        raise LogReadError(msg) from err
    if not isinstance(header, dict) or header.get("format") != FORMAT_NAME:
        msg = f"{path}: not a fencesctl grid file (header {str(header)[:80]!r})"
        raise LogReadError(msg)
    if header.get("version") != FORMAT_VERSION:
        msg = f"{path}: grid file version {header.get('version')!r}, this reader reads {FORMAT_VERSION}"
        raise LogReadError(msg)
    try:
        spec = GridSpec(**header["spec"])
    except (TypeError, KeyError, FencesValidationError) as err:
        msg = f"{path}: bad grid spec in header: {err}"
        raise LogReadError(msg) from err
    if logodds.dtype != np.float32 or logodds.shape != spec.shape:
        msg = f"{path}: logodds is {logodds.dtype} {logodds.shape}, header says float32 {spec.shape}"
        raise LogReadError(msg)
    if observed is not None and (observed.dtype != np.bool_ or observed.shape != spec.shape):
        msg = f"{path}: observed is {observed.dtype} {observed.shape}, expected bool {spec.shape}"
        raise LogReadError(msg)
    metadata = header.get("metadata", {})
    if not isinstance(metadata, dict):
        msg = f"{path}: header field 'metadata' must be an object"
        raise LogReadError(msg)
    return logodds, spec, observed, metadata
