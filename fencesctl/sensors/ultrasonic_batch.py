"""The ultrasonic model (:mod:`fencesctl.sensors.ultrasonic`) over many readings at once.

:func:`convert_readings` gives, reading for reading, the sets and counters of
:meth:`UltrasonicModel.convert_counted <fencesctl.sensors.ultrasonic.UltrasonicModel.convert_counted>`,
but does the acoustics of a whole batch together. The field-of-view geometry (threshold and
reference levels, the lobe's half opening, the angle step) depends on a reading only through
its maximum range, so it is computed once per distinct maximum range; the free polygon of a
reading without echo is the same for every such reading and is built once; the cut angles of
all first echoes and the arcs of all echoes of the batch are each one vectorised call of the
model's own functions (``_cut_angle_rad``, ``boundary_range_m``, ``normalised``, ``level``,
``arc_weight``). The angle samples repeat ``np.linspace``'s arithmetic (``start + i * step``,
the last sample exactly ``stop``), so the vertices equal the reference's; the physics stays in
:mod:`fencesctl.sensors.ultrasonic` alone. Only the final split into one
:class:`~fencesctl.core.fences.Fences` per reading is per reading.

Readings whose field of view is empty, and any batch in which a reading's range is not above
the model's reference range (an error naming that reading), are converted one at a time by
the reference, which the tests compare this module against.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from fencesctl.core.errors import ReadingError
from fencesctl.core.fences import Label
from fencesctl.core.readings import UltrasonicReading
from fencesctl.sensors.base import Conversion, Pool, free_and_obstacle_sets

if TYPE_CHECKING:
    from fencesctl.sensors.ultrasonic import UltrasonicModel, _Geometry

_OBSTACLE = int(Label.OBSTACLE)
_FOV = int(Label.FIELD_OF_VIEW)


def convert_readings(
    model: UltrasonicModel, readings: Sequence[UltrasonicReading], *, source: str | Sequence[str]
) -> list[Conversion]:
    """``[model.convert_counted(r, source=source) for r in readings]``, the acoustics batched.

    ``source`` is one name for all readings or one per reading (several sensors of one model
    converted together: the per-call set-up is paid once).
    """
    sources = [source] * len(readings) if isinstance(source, str) else list(source)
    if len(sources) != len(readings):
        msg = f"convert_readings: {len(sources)} source names for {len(readings)} readings"
        raise ValueError(msg)
    p = model.params
    groups: dict[float, list[int]] = {}
    for i, r in enumerate(readings):
        groups.setdefault(p.max_range_m if p.max_range_m is not None else r.max_range_m, []).append(i)
    geometries: dict[float, _Geometry] = {}
    try:
        for max_range, rows in groups.items():
            geometries[max_range] = model._geometry(readings[rows[0]])
    except ReadingError:
        # the reference raises for the first such reading in log order
        return [model.convert_counted(r, source=name) for r, name in zip(readings, sources, strict=True)]
    out: list[Conversion | None] = [None] * len(readings)
    for max_range, rows in groups.items():
        g = geometries[max_range]
        if g.edge_rad <= 0.0:
            for i in rows:
                out[i] = model.convert_counted(readings[i], source=sources[i])
            continue
        converted = _convert_group(model, [readings[i] for i in rows], g, [sources[i] for i in rows])
        for i, conversion in zip(rows, converted, strict=True):
            out[i] = conversion
    return [c for c in out if c is not None]


def _samples(
    start: NDArray[np.float64], stop: NDArray[np.float64], count: NDArray[np.int64], local: NDArray[np.int64]
) -> NDArray[np.float64]:
    """Sample ``local`` of ``np.linspace(start, stop, count)``, elementwise, with linspace's arithmetic."""
    step = (stop - start) / np.maximum(count - 1, 1)  # count 1 (an empty side) keeps only ``stop``
    values = local * step + start
    return np.where(local == count - 1, stop, values)


def _step_counts(span: NDArray[np.float64], step: float, *, odd: bool) -> NDArray[np.int64]:
    """``ultrasonic._linspace_steps``'s sample count for each span ``|stop - start|``."""
    count = np.maximum(2, np.ceil(span / step - 1e-9).astype(np.int64) + 1)
    if odd:
        count += 1 - count % 2  # odd: the axis is a sample
    return count


def _cut_polygons(
    model: UltrasonicModel, g: _Geometry, e1: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int8], NDArray[np.float64], NDArray[np.int64]]:
    """``model._free_polygon`` cut at each range of ``e1``, in one ragged pass.

    Returns the concatenated coords, sigma, label and existence, and the ``(len(e1) + 1,)``
    start of each polygon.
    """
    p = model.params
    cut = model._cut_angle_rad(e1, g)
    n_side = np.where(cut < g.edge_rad, _step_counts(np.abs(g.edge_rad - cut), g.step_rad, odd=False) - 1, 0)
    n_arc = _step_counts(cut + cut, g.step_rad, odd=True)
    n_free = 1 + 2 * n_side + n_arc
    free_start = np.concatenate([[0], np.cumsum(n_free)])
    m = int(free_start[-1])
    row = np.repeat(np.arange(e1.size), n_free)
    pos = np.arange(m) - free_start[:-1][row]  # 0 = the origin
    ns, na = n_side[row], n_arc[row]
    left = (pos >= 1) & (pos <= ns)
    on_arc = (pos > ns) & (pos <= ns + na)
    right = pos > ns + na
    edge = np.full(m, g.edge_rad)
    c = cut[row]
    # the side is linspace(cut, edge, ns + 1)[1:]; the left side is its mirror, reversed
    side_local = np.where(left, ns + 1 - pos, pos - ns - na)
    side = _samples(c, edge, ns + 1, np.where(left | right, side_local, 0))
    arc = _samples(-c, c, na, np.where(on_arc, pos - 1 - ns, 0))
    phi = np.where(on_arc, arc, np.where(left, -side, side))
    phi[pos == 0] = 0.0
    r = np.where(on_arc, e1[row], model.boundary_range_m(phi, g))
    xy = np.column_stack([r * np.cos(phi), r * np.sin(phi)])
    xy[pos == 0] = 0.0
    sigma = np.where(on_arc, model._sigma(r), 0.0)
    sigma[pos == 0] = 0.0
    label = np.where(on_arc, _OBSTACLE, _FOV).astype(np.int8)
    existence = p.free_certainty * np.where(on_arc, model.normalised(model.level(r, phi), g), 0.0)
    existence[pos == 0] = p.free_certainty
    return xy, sigma, label, existence, free_start


def _convert_group(
    model: UltrasonicModel, readings: list[UltrasonicReading], g: _Geometry, sources: list[str]
) -> list[Conversion]:
    """Readings of one maximum range (geometry ``g``, a non-empty field of view)."""
    p = model.params
    b = len(readings)
    n_raw = np.fromiter((r.echoes_m.size for r in readings), dtype=np.int64, count=b)
    raw = np.concatenate([np.zeros(0), *(r.echoes_m for r in readings)])
    raw_owner = np.repeat(np.arange(b), n_raw)
    beyond = raw >= g.max_range_m
    not_positive = raw <= 0.0
    keep = ~beyond & ~not_positive
    n_beyond = np.bincount(raw_owner[beyond], minlength=b)
    n_not_positive = np.bincount(raw_owner[not_positive], minlength=b)
    echoes = raw[keep]
    owner = raw_owner[keep]
    n_echoes = np.bincount(owner, minlength=b)
    echo_start = np.concatenate([[0], np.cumsum(n_echoes)])

    # -- free polygons: a template without echo, one ragged pass for the readings with one
    free_template = model._free_template(g)
    with_echo = np.flatnonzero(n_echoes > 0)
    xy, sigma, label, existence, free_start = _cut_polygons(model, g, echoes[echo_start[with_echo]])
    # free space of low existence up to the last echo, for the readings with two or more
    f = p.beyond_echo_certainty
    with_beyond = np.zeros(0, dtype=np.int64)
    last = np.zeros(b)
    if f > 0.0 and echoes.size:
        first_at = np.minimum(echo_start[:-1], echoes.size - 1)  # readings without echoes are masked out
        last = echoes[np.maximum(echo_start[1:] - 1, 0)]
        with_beyond = np.flatnonzero((n_echoes >= 2) & (last > echoes[first_at]))
    b_xy_all, b_sigma_all, b_label_all, b_ex_all, beyond_start = _cut_polygons(model, g, last[with_beyond])
    b_ex_all = f * b_ex_all

    # -- arcs: every echo of the group in one pass
    arc_xy, arc_offsets, arc_sigma, arc_ex = model._arcs(echoes, g)

    # the free polygon of a reading without echo is the template, pooled after the others
    which_free = np.full(b, with_echo.size, dtype=np.int64)
    which_free[with_echo] = np.arange(with_echo.size)
    which_beyond = np.full(b, -1, dtype=np.int64)
    which_beyond[with_beyond] = np.arange(with_beyond.size)
    t_xy, t_sigma, t_label, t_ex = free_template
    free = Pool(
        np.concatenate([xy, t_xy]),
        np.concatenate([free_start, [int(free_start[-1]) + t_xy.shape[0]]]).astype(np.int64),
        np.concatenate([sigma, t_sigma]),
        np.concatenate([existence, t_ex]),
        np.concatenate([label, t_label]).astype(np.int8),
    )
    sets = free_and_obstacle_sets(
        free,
        which_free,
        Pool(arc_xy, arc_offsets, arc_sigma, arc_ex),
        echo_start[:-1],
        echo_start[1:],
        stamps_ns=[rd.stamp_ns for rd in readings],
        frame_ids=[rd.frame_id for rd in readings],
        sources=sources,
        extra=Pool(b_xy_all, beyond_start, b_sigma_all, b_ex_all, b_label_all),
        extra_of_set=which_beyond,
    )
    out: list[Conversion] = []
    for i, fences in enumerate(sets):
        k = int(n_echoes[i])
        counts = {
            "echoes": k,
            "echoes_beyond_max_range": int(n_beyond[i]),
            "echoes_not_positive": int(n_not_positive[i]),
        }
        out.append(Conversion(fences, counts))
    return out
