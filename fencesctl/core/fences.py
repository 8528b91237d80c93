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

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from enum import IntEnum
from typing import TYPE_CHECKING, Any, NamedTuple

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
        coords.setflags(write=False)
        fields = dict(self.__dict__)
        fields["coords"] = coords
        fields["frame_id"] = frame_id
        if viewpoint is not None:
            fields["viewpoint"] = viewpoint
        return Fences._trusted(fields)

    @staticmethod
    def _trusted(fields: dict[str, Any]) -> Fences:
        """A set from fields that already hold every invariant (read-only arrays of the right dtypes).

        Only :meth:`many` and :meth:`_moved` call it, each after checking what the constructor checks.
        """
        out = object.__new__(Fences)
        out.__dict__.update(fields)
        return out

    @staticmethod
    def many(
        columns: FencesColumns,
        set_contours: ArrayLike,
        *,
        stamps_ns: Sequence[int],
        frame_ids: Sequence[str],
        sources: Sequence[str],
        viewpoints: Sequence[tuple[float, float, float] | None],
    ) -> list[Fences]:
        """Many sets from the pooled columns of all of them, validated once for the whole batch.

        The batched sensor models build every set of a batch in one pass; constructing each set
        alone would check and copy every column again per set (0.16 ms for a 107-vertex set).
        Here the constructor's checks run once over the pooled columns, with the constructor's
        own rules; if any fails, every set is built by the constructor, which raises with its
        message naming the set's source, field and vertex. The sets equal the constructor's
        field for field; their arrays are read-only views of the batch's pooled arrays.

        Args:
            columns: the columns of all sets one after the other: ``offsets`` ``(K + 1,)`` into
                the pooled vertices, each set's contours contiguous.
            set_contours: ``(S + 1,)`` set ``s`` owns contours ``set_contours[s]:set_contours[s + 1]``.
            stamps_ns: stamp of each set, ns.
            frame_ids: frame of each set.
            sources: source name of each set.
            viewpoints: viewpoint of each set (or ``None``).

        Raises:
            FencesValidationError: as the constructor does, for the first set that violates an invariant.
        """
        c = columns.checked()
        bounds = np.asarray(set_contours, dtype=np.int64).reshape(-1)
        n_sets = bounds.size - 1
        k = np.asarray(c.kind).size
        if not (
            n_sets >= 0
            and len(stamps_ns) == len(frame_ids) == len(sources) == len(viewpoints) == n_sets
            and bounds[0] == 0
            and bounds[-1] == k
            and (np.diff(bounds) >= 0).all()
        ):
            msg = f"Fences.many: set_contours {bounds.size} entries (0..{k} expected) for {len(sources)} sets"
            raise FencesValidationError(msg)
        if not _batch_valid(c, bounds, viewpoints):
            return [c.set_of(bounds, s, stamps_ns[s], frame_ids[s], sources[s], viewpoints[s]) for s in range(n_sets)]
        coords, offsets, sigma, existence, label = (np.asarray(a) for a in c[:5])
        kind, klass, ids, parents = (np.asarray(a) for a in c[5:])
        first_vertex = offsets[bounds]  # (S + 1,)
        counts = np.diff(offsets)
        per_set = np.diff(bounds)
        contour_set = np.repeat(np.arange(n_sets, dtype=np.int64), per_set)
        vertex_contour = np.repeat(np.arange(k, dtype=np.int64) - bounds[:-1][contour_set], counts)
        # each set's offsets: its K_s + 1 entries, local to its first vertex
        starts = bounds[:-1] + np.arange(n_sets)  # where set s's offsets start in the (K + S,) array
        take = np.arange(k + n_sets) - np.repeat(np.arange(n_sets), per_set + 1)
        local = offsets[take] - np.repeat(first_vertex[:-1], per_set + 1)
        for array in (vertex_contour, local):
            array.setflags(write=False)
        v = first_vertex.tolist()
        b = bounds.tolist()
        o = starts.tolist()
        out: list[Fences] = []
        for s in range(n_sets):
            v0, v1, k0, k1 = v[s], v[s + 1], b[s], b[s + 1]
            view = viewpoints[s]
            fields = {
                "coords": coords[v0:v1],
                "offsets": local[o[s] : o[s] + k1 - k0 + 1],
                "sigma_m": sigma[v0:v1],
                "existence": existence[v0:v1],
                "label": label[v0:v1],
                "kind": kind[k0:k1],
                "contour_class": klass[k0:k1],
                "contour_id": ids[k0:k1],
                "parent_id": parents[k0:k1],
                "stamp_ns": int(stamps_ns[s]),
                "frame_id": frame_ids[s],
                "source": sources[s],
                "viewpoint": None if view is None else (float(view[0]), float(view[1]), float(view[2])),
                "_vertex_contour": vertex_contour[v0:v1],
            }
            out.append(Fences._trusted(fields))
        return out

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


class FencesColumns(NamedTuple):
    """The pooled columns of many sets (see :meth:`Fences.many`): the layout of one set, ``offsets`` over all of them."""

    coords: ArrayLike
    offsets: ArrayLike
    sigma_m: ArrayLike
    existence: ArrayLike
    label: ArrayLike
    kind: ArrayLike
    contour_class: ArrayLike
    contour_id: ArrayLike
    parent_id: ArrayLike

    def checked(self) -> FencesColumns:
        """The columns as read-only arrays of the constructor's dtypes and shapes (copied once)."""
        return FencesColumns(
            coords=_frozen(self.coords, np.float64, "coords", (2,)),
            offsets=_frozen(self.offsets, np.int64, "offsets"),
            sigma_m=_frozen(self.sigma_m, np.float64, "sigma_m"),
            existence=_frozen(self.existence, np.float64, "existence"),
            label=_frozen(self.label, np.int8, "label"),
            kind=_frozen(self.kind, np.int8, "kind"),
            contour_class=_frozen(self.contour_class, np.int8, "contour_class"),
            contour_id=_frozen(self.contour_id, np.int64, "contour_id"),
            parent_id=_frozen(self.parent_id, np.int64, "parent_id"),
        )

    def set_of(
        self,
        bounds: NDArray[np.int64],
        s: int,
        stamp_ns: int,
        frame_id: str,
        source: str,
        viewpoint: tuple[float, float, float] | None,
    ) -> Fences:
        """Set ``s`` through the validating constructor (the fallback of :meth:`Fences.many`)."""
        offsets = np.asarray(self.offsets)
        k0, k1 = int(bounds[s]), int(bounds[s + 1])
        v0, v1 = int(offsets[k0]), int(offsets[k1])

        def vertices(a: ArrayLike) -> NDArray[Any]:
            return np.asarray(a)[v0:v1]

        def contours(a: ArrayLike) -> NDArray[Any]:
            return np.asarray(a)[k0:k1]

        return Fences(
            coords=vertices(self.coords),
            offsets=offsets[k0 : k1 + 1] - v0,
            sigma_m=vertices(self.sigma_m),
            existence=vertices(self.existence),
            label=vertices(self.label),
            kind=contours(self.kind),
            contour_class=contours(self.contour_class),
            contour_id=contours(self.contour_id),
            parent_id=contours(self.parent_id),
            stamp_ns=stamp_ns,
            frame_id=frame_id,
            source=source,
            viewpoint=viewpoint,
        )


def _batch_valid(c: FencesColumns, bounds: NDArray[np.int64], viewpoints: Sequence[Any]) -> bool:
    """Whether every set of the pooled columns holds every invariant :meth:`Fences._validate` checks.

    One vectorised pass per invariant over all sets. Holes (a ``parent_id``) are left to the
    constructor (``False``), as is anything else that fails: the caller then builds each set
    with the constructor, which names what is wrong.
    """
    coords = np.asarray(c.coords)
    offsets = np.asarray(c.offsets)
    n = coords.shape[0]
    k = offsets.size - 1
    kind = np.asarray(c.kind)
    ids = np.asarray(c.contour_id)
    sigma = np.asarray(c.sigma_m)
    existence = np.asarray(c.existence)
    if k < 0 or offsets[0] != 0 or offsets[-1] != n:
        return False
    if any(np.asarray(a).shape[0] != n for a in (c.sigma_m, c.existence, c.label)):
        return False
    if any(np.asarray(a).shape[0] != k for a in (c.kind, c.contour_class, c.contour_id, c.parent_id)):
        return False
    counts = np.diff(offsets)
    if k and (counts < 2 + (kind == _POLYGON_CODE)).any():  # also catches decreasing offsets
        return False
    if not np.isfinite(coords).all() or not ((sigma >= 0) & (sigma < np.inf)).all():
        return False
    if not ((existence >= 0.0) & (existence <= 1.0)).all():
        return False
    for codes, enum_type in ((c.label, Label), (c.kind, ContourKind), (c.contour_class, ContourClass)):
        a = np.asarray(codes)
        if a.size and int(a.view(np.uint8).max()) >= len(enum_type):
            return False
    if (np.asarray(c.parent_id) != NO_PARENT).any():
        return False
    # ids increase within each set (the constructor also accepts other unique orders: those go to it)
    rising = ids[1:] > ids[:-1]
    rising[bounds[1:-1][(bounds[1:-1] > 0) & (bounds[1:-1] < k)] - 1] = True  # a set boundary may fall
    if k > 1 and not rising.all():
        return False
    for view in viewpoints:
        if view is not None and (len(view) != 3 or not all(math.isfinite(float(x)) for x in view)):
            return False
    return True
