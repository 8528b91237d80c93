"""The Fences model: free-space polygons and obstacle polylines with attributed vertices.

A :class:`Fences` set stores all its contours column-wise, the ragged *coords + offsets*
layout that maps one-to-one onto Arrow list columns (paper section III-B and IV, DESIGN.md
"The Fences model"):

* ``coords`` ``(N, 2)`` float64 vertex positions ``(x_m, y_m)`` in ``frame_id``;
* ``offsets`` ``(K + 1,)`` int64, contour ``k`` owns vertices ``offsets[k]:offsets[k + 1]``;
* per vertex: ``sigma_m`` (symmetric positional uncertainty, metres), ``existence``
  (existential certainty in ``[0, 1]``) and ``label`` (:class:`Label`);
* per contour: ``kind`` (:class:`ContourKind`), ``contour_class`` (:class:`ContourClass`),
  ``contour_id`` (stable id, unique in the set) and ``parent_id`` (the ``contour_id`` of the
  outer polygon a hole belongs to, :data:`NO_PARENT` otherwise).

Polygon rings are stored *open*: the first vertex is not repeated at the end; the closing
segment from the last vertex back to the first is implied. Outer rings and holes may have any
orientation; a polygon whose ``parent_id`` names another polygon is a hole in it.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from enum import IntEnum
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fencesctl.core.errors import FencesValidationError
from fencesctl.core.transforms import wrap_angle

if TYPE_CHECKING:
    from fencesctl.core.transforms import SE2

NO_PARENT = -1
"""``parent_id`` of a contour that is not a hole."""


class Label(IntEnum):
    """What a vertex stands for: an obstacle, or the end of the field of view."""

    OBSTACLE = 0
    FIELD_OF_VIEW = 1

    @property
    def text(self) -> str:
        """Name used in tables and configs (``obstacle`` | ``field_of_view``)."""
        return self.name.lower()


class ContourKind(IntEnum):
    """Topology of a contour: closed polygon or open polyline."""

    POLYGON = 0
    POLYLINE = 1

    @property
    def text(self) -> str:
        """Name used in tables (``polygon`` | ``polyline``)."""
        return self.name.lower()


class ContourClass(IntEnum):
    """What a contour describes: free space or an obstacle."""

    FREE_SPACE = 0
    OBSTACLE = 1

    @property
    def text(self) -> str:
        """Name used in tables (``free_space`` | ``obstacle``)."""
        return self.name.lower()


MIN_VERTICES = {ContourKind.POLYGON: 3, ContourKind.POLYLINE: 2}
_POLYGON_CODE = int(ContourKind.POLYGON)


def _frozen(values: ArrayLike, dtype: type[Any], name: str, shape_tail: tuple[int, ...] = ()) -> NDArray[Any]:
    try:
        array: NDArray[Any] = np.array(values, dtype=dtype, copy=True)
    except (TypeError, ValueError) as err:
        msg = f"Fences field {name!r}: cannot convert to {np.dtype(dtype).name}: {err}"
        raise FencesValidationError(msg) from err
    if array.ndim == 0 and not shape_tail:
        array = array.reshape(1)
    if shape_tail and array.size == 0:
        array = array.reshape((0, *shape_tail))
    if array.ndim != 1 + len(shape_tail) or array.shape[1:] != shape_tail:
        want = "(n" + "".join(f", {d}" for d in shape_tail) + ")"
        msg = f"Fences field {name!r}: expected shape {want}, got {array.shape}"
        raise FencesValidationError(msg)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False, repr=False)
class Fences:
    """A set of contours, stored column-wise and validated at construction.

    Args:
        coords: ``(N, 2)`` vertex positions in metres, ``frame_id`` frame.
        offsets: ``(K + 1,)`` contour start indices into ``coords``; ``offsets[0] == 0`` and
            ``offsets[-1] == N``.
        sigma_m: ``(N,)`` positional standard deviation per vertex, metres, ``>= 0``.
        existence: ``(N,)`` existential certainty per vertex in ``[0, 1]``.
        label: ``(N,)`` :class:`Label` codes.
        kind: ``(K,)`` :class:`ContourKind` codes.
        contour_class: ``(K,)`` :class:`ContourClass` codes.
        contour_id: ``(K,)`` ids, unique in the set.
        parent_id: ``(K,)`` id of the outer polygon for holes, :data:`NO_PARENT` otherwise.
        stamp_ns: time of validity, integer nanoseconds.
        frame_id: frame of ``coords``.
        source: sensor name, or ``"fused"`` for sets extracted from a grid.
        viewpoint: pose ``(x_m, y_m, yaw_rad)`` in ``frame_id`` of the sensor that produced the
            set, or ``None`` for sets that have no single viewpoint (fused sets). Fusion uses it
            to interpolate a fan's certainty along the sensor's rays and to recognise readings
            that repeat the same view.

    Raises:
        FencesValidationError: if any invariant is violated; the message names the field.
    """

    coords: NDArray[np.float64]
    offsets: NDArray[np.int64]
    sigma_m: NDArray[np.float64]
    existence: NDArray[np.float64]
    label: NDArray[np.int8]
    kind: NDArray[np.int8]
    contour_class: NDArray[np.int8]
    contour_id: NDArray[np.int64]
    parent_id: NDArray[np.int64]
    stamp_ns: int = 0
    frame_id: str = ""
    source: str = ""
    viewpoint: tuple[float, float, float] | None = None
    _vertex_contour: NDArray[np.int64] = field(init=False, compare=False)

    def __post_init__(self) -> None:
        put = object.__setattr__
        put(self, "coords", _frozen(self.coords, np.float64, "coords", (2,)))
        put(self, "offsets", _frozen(self.offsets, np.int64, "offsets"))
        columns: tuple[tuple[str, type[Any]], ...] = (
            ("sigma_m", np.float64),
            ("existence", np.float64),
            ("label", np.int8),
            ("kind", np.int8),
            ("contour_class", np.int8),
            ("contour_id", np.int64),
            ("parent_id", np.int64),
        )
        for name, dtype in columns:
            put(self, name, _frozen(getattr(self, name), dtype, name))
        put(self, "stamp_ns", int(self.stamp_ns))
        if self.viewpoint is not None:
            view = tuple(float(v) for v in self.viewpoint)
            if len(view) != 3 or not all(math.isfinite(v) for v in view):
                msg = f"Fences (source {self.source!r}): field 'viewpoint' is {self.viewpoint!r}, expected (x_m, y_m, yaw_rad) finite or None"
                raise FencesValidationError(msg)
            put(self, "viewpoint", view)
        self._validate()
        counts = np.diff(self.offsets)
        vertex_contour = np.repeat(np.arange(counts.size, dtype=np.int64), counts)
        vertex_contour.setflags(write=False)
        put(self, "_vertex_contour", vertex_contour)

    def _validate(self) -> None:  # noqa: C901  (one check per invariant reads best flat)
        n = self.coords.shape[0]
        k = self.offsets.size - 1

        def fail(text: str) -> None:
            raise FencesValidationError(f"Fences (source {self.source!r}): {text}")

        if k < 0:
            fail("offsets must have at least one entry (0)")
        if self.offsets[0] != 0 or self.offsets[-1] != n:
            fail(f"offsets must start at 0 and end at the vertex count {n}, got {self.offsets[0]}..{self.offsets[-1]}")
        counts = np.diff(self.offsets)
        if counts.size and counts.min() < 0:
            fail("offsets must be non-decreasing")
        for name in ("sigma_m", "existence", "label"):
            if getattr(self, name).shape[0] != n:
                fail(f"field {name!r} has {getattr(self, name).shape[0]} values for {n} vertices")
        for name in ("kind", "contour_class", "contour_id", "parent_id"):
            if getattr(self, name).shape[0] != k:
                fail(f"field {name!r} has {getattr(self, name).shape[0]} values for {k} contours")
        if not np.isfinite(self.coords).all():
            bad = int(np.flatnonzero(~np.isfinite(self.coords).all(axis=1))[0])
            fail(f"field 'coords': vertex {bad} is not finite: {self.coords[bad].tolist()}")
        # one pass each: NaN fails both comparisons
        if not ((self.sigma_m >= 0) & (self.sigma_m < np.inf)).all():
            bad = int(np.flatnonzero(~(self.sigma_m >= 0) | ~np.isfinite(self.sigma_m))[0])
            fail(f"field 'sigma_m': vertex {bad} has {self.sigma_m[bad]!r}, expected finite >= 0")
        ok = (self.existence >= 0.0) & (self.existence <= 1.0)
        if not ok.all():
            bad = int(np.flatnonzero(~ok)[0])
            fail(f"field 'existence': vertex {bad} has {self.existence[bad]!r}, expected in [0, 1]")
        # the enums are 0..n-1, so a range check is a membership check (and much cheaper); the
        # codes are int8, so one unsigned view tests both ends
        for name, enum_type in (("label", Label), ("kind", ContourKind), ("contour_class", ContourClass)):
            codes = getattr(self, name)
            if codes.size and int(codes.view(np.uint8).max()) >= len(enum_type):
                unknown = sorted(set(codes.tolist()) - {int(v) for v in enum_type})
                fail(f"field {name!r}: unknown codes {unknown}")
        need = 2 + (self.kind == _POLYGON_CODE)
        if k and (counts < need).any():
            bad = int(np.flatnonzero(counts < need)[0])
            what = ContourKind(int(self.kind[bad])).text
            fail(
                f"contour {int(self.contour_id[bad])}: a {what} needs >= {int(need[bad])} vertices, has {int(counts[bad])}"
            )
        ids = self.contour_id
        # ids in increasing order (every producer numbers its contours) are unique without a sort
        if k > 1 and not (ids[1:] > ids[:-1]).all() and np.unique(ids).size != k:
            fail("field 'contour_id': ids must be unique")
        holes = self.parent_id != NO_PARENT
        if np.any(holes):
            ids = self.contour_id
            polygons = set(ids[self.kind == ContourKind.POLYGON].tolist())
            for i in np.flatnonzero(holes):
                if self.kind[i] != ContourKind.POLYGON or int(self.parent_id[i]) not in polygons:
                    fail(f"contour {int(ids[i])}: parent_id {int(self.parent_id[i])} is not a polygon of this set")
                if int(self.parent_id[i]) == int(ids[i]):
                    fail(f"contour {int(ids[i])}: a contour cannot be its own parent")

    # -- sizes and access ------------------------------------------------------------------

    @property
    def n_vertices(self) -> int:
        """Number of vertices N."""
        return int(self.coords.shape[0])

    @property
    def n_contours(self) -> int:
        """Number of contours K."""
        return int(self.offsets.size - 1)

    @property
    def vertex_contour(self) -> NDArray[np.int64]:
        """``(N,)`` index (0..K-1, not the id) of the contour each vertex belongs to."""
        return self._vertex_contour

    def contour_slice(self, index: int) -> slice:
        """Vertex slice of contour ``index`` (position 0..K-1, not the id)."""
        return slice(int(self.offsets[index]), int(self.offsets[index + 1]))

    def select(self, mask: ArrayLike) -> Fences:
        """Subset of contours selected by a ``(K,)`` boolean mask; holes keep their parent.

        A hole whose parent is dropped is dropped as well.
        """
        keep = np.asarray(mask, dtype=bool).copy()
        if keep.shape != (self.n_contours,):
            msg = f"select: mask of shape {keep.shape} for {self.n_contours} contours"
            raise FencesValidationError(msg)
        kept_ids = set(self.contour_id[keep].tolist())
        orphan = (self.parent_id != NO_PARENT) & ~np.isin(self.parent_id, list(kept_ids))
        keep &= ~orphan
        vmask = keep[self._vertex_contour]
        counts = np.diff(self.offsets)[keep]
        return Fences(
            coords=self.coords[vmask],
            offsets=np.concatenate([[0], np.cumsum(counts)]),
            sigma_m=self.sigma_m[vmask],
            existence=self.existence[vmask],
            label=self.label[vmask],
            kind=self.kind[keep],
            contour_class=self.contour_class[keep],
            contour_id=self.contour_id[keep],
            parent_id=self.parent_id[keep],
            stamp_ns=self.stamp_ns,
            frame_id=self.frame_id,
            source=self.source,
            viewpoint=self.viewpoint,
        )

    def transformed(self, target_from_frame: SE2, frame_id: str) -> Fences:
        """The whole set moved by one SE(2) transform into frame ``frame_id``.

        Args:
            target_from_frame: pose of this set's frame expressed in the target frame.
            frame_id: name of the target frame.
        """
        coords = target_from_frame.apply(self.coords)
        view = None
        if self.viewpoint is not None:
            x, y, yaw = self.viewpoint
            ((vx, vy),) = target_from_frame.apply(np.array([[x, y]]))
            view = (float(vx), float(vy), float(wrap_angle(yaw + target_from_frame.yaw_rad)))
        return self._moved(coords, frame_id, view)

    @staticmethod
    def transformed_many(sets: Sequence[Fences], poses: ArrayLike, frame_id: str) -> list[Fences]:
        """``[f.transformed(SE2(*pose), frame_id) for f, pose in zip(sets, poses)]`` in one pass over all vertices.

        The arithmetic of :meth:`SE2.apply <fencesctl.core.transforms.SE2.apply>` (``math.cos`` /
        ``math.sin`` of each yaw, ``c x - s y + x0``, ``s x + c y + y0``, the heading wrapped), so
        the sets equal :meth:`transformed`'s to the bit.

        Raises:
            FencesValidationError: if a pose has a non-finite component (as ``SE2`` refuses it).
        """
        if not sets:
            return []
        counts = np.fromiter((f.n_vertices for f in sets), dtype=np.int64, count=len(sets))
        pose_rows = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
        if not np.isfinite(pose_rows).all():
            bad = pose_rows[~np.isfinite(pose_rows).all(axis=1)][0].tolist()
            msg = f"a pose in frame {frame_id!r} has a non-finite component: {bad}"
            raise FencesValidationError(msg)
        yaws = pose_rows[:, 2].tolist()
        cos = np.array([math.cos(a) for a in yaws])
        sin = np.array([math.sin(a) for a in yaws])
        coords = np.concatenate([f.coords for f in sets])
        c, s_ = np.repeat(cos, counts), np.repeat(sin, counts)
        x0, y0 = np.repeat(pose_rows[:, 0], counts), np.repeat(pose_rows[:, 1], counts)
        out = np.empty_like(coords)
        out[:, 0] = c * coords[:, 0] - s_ * coords[:, 1] + x0
        out[:, 1] = s_ * coords[:, 0] + c * coords[:, 1] + y0
        views = np.array([f.viewpoint if f.viewpoint is not None else (0.0, 0.0, 0.0) for f in sets], dtype=np.float64)
        vx = cos * views[:, 0] - sin * views[:, 1] + pose_rows[:, 0]
        vy = sin * views[:, 0] + cos * views[:, 1] + pose_rows[:, 1]
        heading = wrap_angle(views[:, 2] + pose_rows[:, 2])
        starts = np.concatenate([[0], np.cumsum(counts)]).tolist()
        return [
            f._moved(
                out[starts[k] : starts[k + 1]],
                frame_id,
                None if f.viewpoint is None else (float(vx[k]), float(vy[k]), float(heading[k])),
            )
            for k, f in enumerate(sets)
        ]

    def _moved(
        self, coords: NDArray[np.float64], frame_id: str, viewpoint: tuple[float, float, float] | None
    ) -> Fences:
        """A copy with its coordinates, frame and viewpoint swapped.

        A rigid move of finite points is finite and changes no other field, so the moved set
        needs no re-validation.
        """
        moved = copy.copy(self)
        coords.setflags(write=False)
        object.__setattr__(moved, "coords", coords)
        object.__setattr__(moved, "frame_id", frame_id)
        if viewpoint is not None:
            object.__setattr__(moved, "viewpoint", viewpoint)
        return moved

    def __repr__(self) -> str:
        return (
            f"Fences(source={self.source!r}, frame_id={self.frame_id!r}, stamp_ns={self.stamp_ns}, "
            f"contours={self.n_contours}, vertices={self.n_vertices})"
        )

    # -- construction helpers --------------------------------------------------------------

    @classmethod
    def empty(
        cls,
        *,
        stamp_ns: int = 0,
        frame_id: str = "",
        source: str = "",
        viewpoint: tuple[float, float, float] | None = None,
    ) -> Fences:
        """A set without contours."""
        return cls(
            coords=np.zeros((0, 2)),
            offsets=np.zeros(1, dtype=np.int64),
            sigma_m=np.zeros(0),
            existence=np.zeros(0),
            label=np.zeros(0, dtype=np.int8),
            kind=np.zeros(0, dtype=np.int8),
            contour_class=np.zeros(0, dtype=np.int8),
            contour_id=np.zeros(0, dtype=np.int64),
            parent_id=np.zeros(0, dtype=np.int64),
            stamp_ns=stamp_ns,
            frame_id=frame_id,
            source=source,
            viewpoint=viewpoint,
        )

    @classmethod
    def from_contours(
        cls,
        contours: Iterable[Contour],
        *,
        stamp_ns: int = 0,
        frame_id: str = "",
        source: str = "",
        viewpoint: tuple[float, float, float] | None = None,
    ) -> Fences:
        """Build a set from a few :class:`Contour` records (tests, small sensor sets).

        Contours without an id get ``0, 1, 2, ...`` in order.
        """
        items = list(contours)
        if not items:
            return cls.empty(stamp_ns=stamp_ns, frame_id=frame_id, source=source, viewpoint=viewpoint)
        coords = [np.asarray(c.coords, dtype=np.float64).reshape(-1, 2) for c in items]
        counts = [len(c) for c in coords]

        def per_vertex(values: ArrayLike, n: int) -> NDArray[np.float64]:
            return np.broadcast_to(np.asarray(values, dtype=np.float64), (n,))

        return cls(
            coords=np.concatenate(coords),
            offsets=np.concatenate([[0], np.cumsum(counts)]),
            sigma_m=np.concatenate([per_vertex(c.sigma_m, n) for c, n in zip(items, counts, strict=True)]),
            existence=np.concatenate([per_vertex(c.existence, n) for c, n in zip(items, counts, strict=True)]),
            label=np.concatenate([per_vertex(c.label, n) for c, n in zip(items, counts, strict=True)]),
            kind=np.array([int(c.kind) for c in items], dtype=np.int8),
            contour_class=np.array([int(c.contour_class) for c in items], dtype=np.int8),
            contour_id=np.array(
                [i if c.contour_id is None else c.contour_id for i, c in enumerate(items)], dtype=np.int64
            ),
            parent_id=np.array([c.parent_id for c in items], dtype=np.int64),
            stamp_ns=stamp_ns,
            frame_id=frame_id,
            source=source,
            viewpoint=viewpoint,
        )

    @staticmethod
    def concat(sets: Sequence[Fences], *, stamp_ns: int | None = None, source: str | None = None) -> Fences:
        """Join sets of one frame; contour ids must stay unique across them.

        The result keeps the viewpoint only if every set has the same one.

        Raises:
            FencesValidationError: on mixed frames or duplicate ids.
        """
        if not sets:
            return Fences.empty()
        frames = {s.frame_id for s in sets}
        if len(frames) > 1:
            msg = f"concat: sets in different frames {sorted(frames)}"
            raise FencesValidationError(msg)
        counts = np.concatenate([np.diff(s.offsets) for s in sets])
        first = sets[0]
        return Fences(
            coords=np.concatenate([s.coords for s in sets]),
            offsets=np.concatenate([[0], np.cumsum(counts)]),
            sigma_m=np.concatenate([s.sigma_m for s in sets]),
            existence=np.concatenate([s.existence for s in sets]),
            label=np.concatenate([s.label for s in sets]),
            kind=np.concatenate([s.kind for s in sets]),
            contour_class=np.concatenate([s.contour_class for s in sets]),
            contour_id=np.concatenate([s.contour_id for s in sets]),
            parent_id=np.concatenate([s.parent_id for s in sets]),
            stamp_ns=first.stamp_ns if stamp_ns is None else stamp_ns,
            frame_id=first.frame_id,
            source=first.source if source is None else source,
            viewpoint=first.viewpoint if all(s.viewpoint == first.viewpoint for s in sets) else None,
        )


@dataclass(frozen=True)
class Contour:
    """One contour as a plain record, for :meth:`Fences.from_contours`.

    Scalars in ``sigma_m``, ``existence`` and ``label`` apply to every vertex.
    """

    coords: ArrayLike
    kind: ContourKind
    contour_class: ContourClass
    sigma_m: ArrayLike = 0.0
    existence: ArrayLike = 1.0
    label: ArrayLike = Label.OBSTACLE
    contour_id: int | None = None
    parent_id: int = NO_PARENT
