"""The shared contract of every sensor model (paper Fig. 3) and typed model parameters.

Fig. 3 of the paper converts one reading ``m`` into Fences in three steps:

1. ``s <- DetermineFieldOfView(m)``: the region the sensor can see, altered by ``m``
   (free space limited at echoes/hits, obstacles defined);
2. ``u <- DetermineUncertainties(s, m)``: the existential certainty field over ``s``;
3. ``f <- CreateFencesRepresentation(s, u)``: polygons for free space, polylines for
   obstacles, the field sampled at the vertices only.

:class:`SensorModel` exposes those steps as :meth:`~SensorModel.field_of_view`,
:meth:`~SensorModel.existence` (the field ``u`` evaluated at arbitrary points, used by pictures
and tests) and :meth:`~SensorModel.convert` (the whole procedure). Models are pure: a reading
in, a :class:`~fencesctl.core.fences.Fences` set in the sensor frame out
(``frame_id = reading.frame_id``, ``stamp_ns = reading.stamp_ns``).

Parameters are frozen dataclasses whose ``__post_init__`` raises
:class:`~fencesctl.core.errors.PipelineConfigError` with a message that starts with the
field name (``"max_range_m: expected > 0, got -1"``); :func:`params_of_type` builds them from a
plain mapping (YAML) and prefixes the key path.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, TypeVar, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fencesctl.core.config import from_mapping
from fencesctl.core.errors import PipelineConfigError
from fencesctl.core.fences import NO_PARENT, ContourClass, ContourKind, Fences, FencesColumns, Label

ReadingT_contra = TypeVar("ReadingT_contra", contravariant=True)
ParamsT = TypeVar("ParamsT")


@dataclass(frozen=True)
class Conversion:
    """Result of one conversion: the sensor Fences plus counters for the run report.

    Args:
        fences: the sensor Fences in the reading's frame.
        counts: named counters of what the model classified or skipped in this reading,
            e.g. ``{"echoes_beyond_max_range": 1}`` or ``{"invalid_beams": 3}``; the pipeline
            sums them over a log and reports them.
    """

    fences: Fences
    counts: Mapping[str, int]


@runtime_checkable
class SensorModel(Protocol[ReadingT_contra]):
    """A sensor model of paper Fig. 3: one reading in, one Fences set in the sensor frame out."""

    @property
    def name(self) -> str:
        """Registry name of the model (``"lidar"``, ``"ultrasonic"``)."""
        ...

    def field_of_view(self, reading: ReadingT_contra) -> NDArray[np.float64]:
        """Step 1 (Fig. 3): the field of view before the measurement limits it.

        Returns:
            ``(M, 2)`` open ring (first vertex not repeated) of the field-of-view boundary,
            metres, in the sensor frame.
        """
        ...

    def existence(
        self, reading: ReadingT_contra, points_m: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Step 2 (Fig. 3): the existential certainty field ``u`` at arbitrary points.

        Args:
            reading: the reading.
            points_m: ``(P, 2)`` points in the sensor frame, metres.

        Returns:
            ``(free (P,), obstacle (P,))`` certainties in ``[0, 1]``: the certainty that the
            point is free space, and that an obstacle is there. Zero where the reading says
            nothing.
        """
        ...

    def convert_counted(self, reading: ReadingT_contra, *, source: str) -> Conversion:
        """Fig. 3 as a whole, with counters of skipped or special items."""
        ...

    def convert(self, reading: ReadingT_contra, *, source: str) -> Fences:
        """Fig. 3 as a whole: the reading as Fences (``frame_id``/``stamp_ns`` of the reading)."""
        ...


# -- typed parameters from plain mappings -------------------------------------------------


def params_of_type(params_type: type[ParamsT], mapping: Mapping[str, Any], path: str = "") -> ParamsT:
    """Build a frozen parameter dataclass from a plain mapping, validating every key once.

    Supported field types: ``float`` (ints accepted), ``int``, ``bool``, ``str``,
    ``Literal[...]`` and ``X | None``. Missing keys take the dataclass defaults.

    Args:
        params_type: a dataclass type (e.g. :class:`~fencesctl.sensors.lidar.LidarParams`).
        mapping: the keys from the config file.
        path: key path of ``mapping`` in the config (``"sensors./scan"``), used in messages.

    Raises:
        PipelineConfigError: naming ``path.key`` for an unknown key, a value of the wrong type
            or a value the parameters reject.
    """
    if not isinstance(mapping, Mapping):
        msg = f"{path or 'params'}: expected a mapping of parameters, got {type(mapping).__name__}"
        raise PipelineConfigError(msg)
    if not dataclasses.is_dataclass(params_type):
        msg = f"{path or 'params'}: {params_type!r} is not a parameter dataclass"
        raise PipelineConfigError(msg)
    return from_mapping(params_type, mapping, path)


def params_to_mapping(params: Any) -> dict[str, Any]:
    """A parameter dataclass as a plain dict (the inverse of :func:`params_of_type`)."""
    return {f.name: getattr(params, f.name) for f in dataclasses.fields(params) if f.init}


def require(condition: bool, key: str, text: str, value: Any) -> None:
    """Raise :class:`PipelineConfigError` ``"<key>: expected <text>, got <value>"`` unless ``condition``."""
    if not condition:
        msg = f"{key}: expected {text}, got {value!r}"
        raise PipelineConfigError(msg)


# -- the sets of a batched model ------------------------------------------------------------


_POLYGON = int(ContourKind.POLYGON)
_POLYLINE = int(ContourKind.POLYLINE)
_FREE = int(ContourClass.FREE_SPACE)
_OBSTACLE_CLASS = int(ContourClass.OBSTACLE)
_OBSTACLE = int(Label.OBSTACLE)


@dataclass(frozen=True)
class Pool:
    """Contours of a whole batch, ragged: ``offsets`` ``(P + 1,)`` into ``(N,)`` vertex columns."""

    coords: NDArray[np.float64]
    offsets: NDArray[np.int64]
    sigma_m: NDArray[np.float64]
    existence: NDArray[np.float64]
    label: NDArray[np.int8] | None = None
    """``None``: every vertex is labelled obstacle."""


def _ragged_arange(starts: NDArray[np.int64], lengths: NDArray[np.int64]) -> NDArray[np.int64]:
    """``concatenate([arange(s, s + n) for s, n in zip(starts, lengths)])`` without the loop."""
    ends = np.cumsum(lengths)
    out: NDArray[np.int64] = np.arange(int(ends[-1]) if ends.size else 0, dtype=np.int64)
    out += np.repeat(starts - (ends - lengths), lengths)
    return out


def free_and_obstacle_sets(
    free: Pool,
    free_of_set: NDArray[np.int64],
    lines: Pool,
    first_line: NDArray[np.int64],
    end_line: NDArray[np.int64],
    *,
    stamps_ns: Sequence[int],
    frame_ids: Sequence[str],
    sources: Sequence[str],
    extra: Pool | None = None,
    extra_of_set: NDArray[np.int64] | None = None,
) -> list[Fences]:
    """The sets of a batched sensor model: per set one free-space polygon, then its obstacle polylines.

    Set ``s`` is polygon ``free_of_set[s]`` of ``free`` (contour id 0) followed by polylines
    ``first_line[s]:end_line[s]`` of ``lines`` (ids 1, 2, ...; every vertex labelled obstacle),
    then, if ``extra_of_set[s] >= 0``, free polygon ``extra_of_set[s]`` of ``extra`` (the
    ultrasonic model's free space up to its last echo), in the sensor frame with the viewpoint
    at its origin. The columns of every set are gathered in one pass and the sets split off
    with :meth:`Fences.many` (validated once per batch), so a set costs no per-set checks or
    copies; the batched LiDAR and ultrasonic models both build their sets here.
    """
    n_sets = int(free_of_set.size)
    if extra is None or extra_of_set is None:
        extra = Pool(np.zeros((0, 2)), np.zeros(1, dtype=np.int64), np.zeros(0), np.zeros(0), np.zeros(0, np.int8))
        extra_of_set = np.full(n_sets, -1, dtype=np.int64)
    has_extra = extra_of_set >= 0
    n_free = np.diff(free.offsets)[free_of_set]
    n_extra = np.where(
        has_extra, np.diff(extra.offsets)[np.maximum(extra_of_set, 0)] if extra.offsets.size > 1 else 0, 0
    )
    line_counts = np.diff(lines.offsets)
    n_lines = end_line - first_line
    # vertices: the free polygon's, the polylines', the extra polygon's, set after set (three runs per set)
    line_start = lines.offsets[first_line] + free.coords.shape[0]
    extra_start = extra.offsets[np.maximum(extra_of_set, 0)] + free.coords.shape[0] + lines.coords.shape[0]
    n_line_vertices = lines.offsets[end_line] - lines.offsets[first_line]
    run_start = np.column_stack([free.offsets[free_of_set], line_start, extra_start]).reshape(-1)
    run_length = np.column_stack([n_free, n_line_vertices, n_extra]).reshape(-1)
    take = _ragged_arange(run_start, run_length)
    free_label = free.label if free.label is not None else np.full(free.coords.shape[0], _OBSTACLE, np.int8)
    line_label = lines.label if lines.label is not None else np.full(lines.coords.shape[0], _OBSTACLE, np.int8)
    extra_label = extra.label if extra.label is not None else np.full(extra.coords.shape[0], _OBSTACLE, np.int8)
    # contours: the polygon, the polylines, the extra polygon
    per_set = 1 + n_lines + has_extra
    bounds = np.concatenate([[0], np.cumsum(per_set)]).astype(np.int64)
    k = int(bounds[-1])
    counts = np.empty(k, dtype=np.int64)
    is_polygon = np.zeros(k, dtype=bool)
    is_polygon[bounds[:-1]] = True
    last = bounds[1:][has_extra] - 1
    is_polygon[last] = True
    counts[bounds[:-1]] = n_free
    counts[last] = n_extra[has_extra]
    is_line = ~is_polygon
    counts[is_line] = line_counts[_ragged_arange(first_line, n_lines)]
    # np.take, not fancy indexing: it gathers (N, 2) rows ~15x faster (0.2 vs 3.6 ms for 280k rows), same values
    columns = FencesColumns(
        coords=np.take(np.concatenate([free.coords, lines.coords, extra.coords]), take, axis=0),
        offsets=np.concatenate([[0], np.cumsum(counts)]),
        sigma_m=np.take(np.concatenate([free.sigma_m, lines.sigma_m, extra.sigma_m]), take),
        existence=np.take(np.concatenate([free.existence, lines.existence, extra.existence]), take),
        label=np.take(np.concatenate([free_label, line_label, extra_label]), take),
        kind=np.where(is_polygon, _POLYGON, _POLYLINE).astype(np.int8),
        contour_class=np.where(is_polygon, _FREE, _OBSTACLE_CLASS).astype(np.int8),
        contour_id=np.arange(k, dtype=np.int64) - np.repeat(bounds[:-1], per_set),
        parent_id=np.full(k, NO_PARENT, dtype=np.int64),
    )
    origin = (0.0, 0.0, 0.0)
    return Fences.many(
        columns, bounds, stamps_ns=stamps_ns, frame_ids=frame_ids, sources=sources, viewpoints=[origin] * n_sets
    )
