"""Pose tracks and planar transform trees (TF), vectorised over query stamps (numpy only).

A pose is ``(x_m, y_m, yaw_rad)`` of a child frame in a parent frame, i.e. the transform
``parent_from_child`` (REP-103, yaw counter-clockwise about +z). Arrays of poses have shape
``(Q, 3)``. Tracks are interpolated linearly in x, y and along the shortest arc in yaw
(:func:`fencesctl.core.transforms.interpolate_poses`); there is no extrapolation.

Every query gets a :class:`PoseStatus`, so callers can skip readings without a pose and
count why.

Orientations arrive as quaternions; :func:`planar_yaw` uses one only when it is of unit
length within :data:`QUATERNION_NORM_TOLERANCE` (normalising it first), so that a quaternion
such as ``(0, 0, 3, 4)`` or ``(0, 0, 0, 0)`` is rejected rather than read as some yaw.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import IntEnum
from types import MappingProxyType

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fencesctl.core.transforms import SE2, interpolate_poses, wrap_angle

Poses = NDArray[np.float64]
"""``(Q, 3)`` array of ``(x_m, y_m, yaw_rad)``."""


class PoseStatus(IntEnum):
    """Why a pose query has (or has not) a pose."""

    OK = 0
    BEFORE_FIRST = 1
    """Earlier than the first pose of a track (no extrapolation)."""
    AFTER_LAST = 2
    """Later than the last pose of a track."""
    IN_GAP = 3
    """Between two poses further apart than the allowed gap."""
    NO_TRANSFORM = 4
    """The frames are not connected (unknown frame or separate trees)."""


QUATERNION_NORM_TOLERANCE = 0.01
"""Largest ``|x^2 + y^2 + z^2 + w^2 - 1|`` of a quaternion that is normalised and used.

The same bound as tf2's ``setTransform``, which refuses a transform whose quaternion is not
normalised; anything further from unit length is a broken message, not rounding.
"""


def planar_yaw(x: float, y: float, z: float, w: float) -> float | None:
    """Yaw (rotation about +z, radians) of a quaternion that is of unit length, else ``None``.

    A quaternion whose squared norm is within :data:`QUATERNION_NORM_TOLERANCE` of 1 is
    normalised first; a non-finite one or one further from unit length gives ``None``.
    """
    n2 = x * x + y * y + z * z + w * w
    if not math.isfinite(n2) or abs(n2 - 1.0) > QUATERNION_NORM_TOLERANCE:
        return None
    n = math.sqrt(n2)
    x, y, z, w = x / n, y / n, z / n, w / n
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def compose(a: ArrayLike, b: ArrayLike) -> Poses:
    """``a @ b`` for ``(Q, 3)`` (or broadcastable ``(3,)``) poses: ``a_from_c = a_from_b @ b_from_c``."""
    pa = np.asarray(a, dtype=np.float64)
    pb = np.asarray(b, dtype=np.float64)
    pa, pb = np.broadcast_arrays(np.atleast_2d(pa), np.atleast_2d(pb))
    c, s = np.cos(pa[:, 2]), np.sin(pa[:, 2])
    out = np.empty(pa.shape, dtype=np.float64)
    out[:, 0] = pa[:, 0] + c * pb[:, 0] - s * pb[:, 1]
    out[:, 1] = pa[:, 1] + s * pb[:, 0] + c * pb[:, 1]
    out[:, 2] = wrap_angle(pa[:, 2] + pb[:, 2])
    return out


def invert(a: ArrayLike) -> Poses:
    """Inverse of ``(Q, 3)`` poses: ``b_from_a`` from ``a_from_b``."""
    p = np.atleast_2d(np.asarray(a, dtype=np.float64))
    c, s = np.cos(p[:, 2]), np.sin(p[:, 2])
    out = np.empty(p.shape, dtype=np.float64)
    out[:, 0] = -(c * p[:, 0] + s * p[:, 1])
    out[:, 1] = s * p[:, 0] - c * p[:, 1]
    out[:, 2] = wrap_angle(-p[:, 2])
    return out


def se2_row(t: SE2) -> Poses:
    """An :class:`SE2` as a ``(1, 3)`` pose array."""
    return np.array([[t.x_m, t.y_m, t.yaw_rad]], dtype=np.float64)


@dataclass(frozen=True, eq=False)
class PoseTrack:
    """Time-stamped poses of one frame in another, strictly increasing in time.

    Build it with :meth:`from_samples`, which sorts and de-duplicates raw samples (time going
    backwards on a topic is counted, never fatal).

    Attributes:
        stamps_ns: ``(M,)`` int64, strictly increasing.
        x_m: ``(M,)`` metres.
        y_m: ``(M,)`` metres.
        yaw_rad: ``(M,)`` radians.
        n_backwards: samples whose stamp was earlier than the sample before them.
        n_duplicates: samples dropped because another sample had the same stamp (the later
            one in the log wins).
    """

    stamps_ns: NDArray[np.int64]
    x_m: NDArray[np.float64]
    y_m: NDArray[np.float64]
    yaw_rad: NDArray[np.float64]
    n_backwards: int = 0
    n_duplicates: int = 0

    def __post_init__(self) -> None:
        s = self.stamps_ns
        if not (s.shape == self.x_m.shape == self.y_m.shape == self.yaw_rad.shape and s.ndim == 1):
            msg = f"PoseTrack: arrays must share shape (M,), got {s.shape}, {self.x_m.shape}, {self.y_m.shape}, {self.yaw_rad.shape}"
            raise ValueError(msg)
        if s.size > 1 and not np.all(np.diff(s) > 0):
            msg = "PoseTrack: stamps_ns must be strictly increasing (use PoseTrack.from_samples)"
            raise ValueError(msg)

    @classmethod
    def from_samples(cls, stamps_ns: ArrayLike, x_m: ArrayLike, y_m: ArrayLike, yaw_rad: ArrayLike) -> PoseTrack:
        """Sort samples by stamp (stable) and keep the last of equal stamps; non-finite samples are dropped."""
        s = np.asarray(stamps_ns, dtype=np.int64).reshape(-1)
        x = np.asarray(x_m, dtype=np.float64).reshape(-1)
        y = np.asarray(y_m, dtype=np.float64).reshape(-1)
        yaw = np.asarray(yaw_rad, dtype=np.float64).reshape(-1)
        finite = np.isfinite(x) & np.isfinite(y) & np.isfinite(yaw)
        s, x, y, yaw = s[finite], x[finite], y[finite], yaw[finite]
        n_back = int(np.count_nonzero(np.diff(s) < 0)) if s.size > 1 else 0
        order = np.argsort(s, kind="stable")
        s, x, y, yaw = s[order], x[order], y[order], yaw[order]
        keep = np.ones(s.size, dtype=bool)
        if s.size > 1:
            keep[:-1] = s[1:] != s[:-1]  # last sample of each stamp
        n_dup = int(s.size - np.count_nonzero(keep))
        return cls(s[keep], x[keep], y[keep], wrap_angle(yaw[keep]), n_back, n_dup)

    @property
    def size(self) -> int:
        """Number of poses."""
        return int(self.stamps_ns.size)

    def at(self, query_ns: ArrayLike, max_gap_ns: int | None = None) -> tuple[Poses, NDArray[np.int8]]:
        """Interpolated poses at ``(Q,)`` stamps, with a :class:`PoseStatus` per query.

        A query equal to a pose stamp is OK whatever the gap; invalid rows are NaN.
        """
        q = np.asarray(query_ns, dtype=np.int64).reshape(-1)
        poses, valid = interpolate_poses(self.stamps_ns, self.x_m, self.y_m, self.yaw_rad, q, max_gap_ns=max_gap_ns)
        status = np.full(q.size, PoseStatus.IN_GAP, dtype=np.int8)
        status[valid] = PoseStatus.OK
        if self.size == 0:
            status[:] = PoseStatus.NO_TRANSFORM
            return poses, status
        status[~valid & (q < self.stamps_ns[0])] = PoseStatus.BEFORE_FIRST
        status[~valid & (q > self.stamps_ns[-1])] = PoseStatus.AFTER_LAST
        return poses, status


def _merge_status(a: NDArray[np.int8], b: NDArray[np.int8]) -> NDArray[np.int8]:
    """Element-wise: the first failure wins."""
    return np.where(a != PoseStatus.OK, a, b).astype(np.int8)


@dataclass(frozen=True)
class TransformTree:
    """A planar TF tree: each child frame has one parent, by a static or a time-varying edge.

    Attributes:
        static: ``{child: (parent, parent_from_child)}`` of time-invariant edges.
        dynamic: ``{child: (parent, track of child in parent)}`` of time-varying edges.
            A child with both a dynamic and a static edge uses the dynamic one.
    """

    static: Mapping[str, tuple[str, SE2]] = field(default_factory=dict)
    dynamic: Mapping[str, tuple[str, PoseTrack]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "static", MappingProxyType(dict(self.static)))
        object.__setattr__(self, "dynamic", MappingProxyType(dict(self.dynamic)))

    def parent(self, frame: str) -> str | None:
        """The parent of ``frame``, or ``None`` for a root or an unknown frame."""
        if frame in self.dynamic:
            return self.dynamic[frame][0]
        if frame in self.static:
            return self.static[frame][0]
        return None

    @property
    def frames(self) -> list[str]:
        """Every frame named by an edge, sorted."""
        names = set(self.static) | set(self.dynamic)
        names |= {p for p, _ in self.static.values()} | {p for p, _ in self.dynamic.values()}
        return sorted(names)

    def ancestors(self, frame: str) -> list[str]:
        """``[frame, parent, grandparent, ..., root]``; stops at a cycle."""
        chain = [frame]
        seen = {frame}
        while (p := self.parent(chain[-1])) is not None and p not in seen:
            chain.append(p)
            seen.add(p)
        return chain

    def root(self, frame: str) -> str:
        """The root of the tree that holds ``frame``."""
        return self.ancestors(frame)[-1]

    def is_dynamic_path(self, ancestor: str, frame: str) -> bool:
        """Whether the chain from ``frame`` up to ``ancestor`` crosses a time-varying edge."""
        chain = self.ancestors(frame)
        if ancestor not in chain:
            return False
        return any(f in self.dynamic for f in chain[: chain.index(ancestor)])

    def _up(self, chain: list[str], q: NDArray[np.int64], max_gap_ns: int | None) -> tuple[Poses, NDArray[np.int8]]:
        """``chain[-1]_from_chain[0]`` at every stamp (chain as from :meth:`ancestors`)."""
        out = np.zeros((q.size, 3), dtype=np.float64)
        status = np.zeros(q.size, dtype=np.int8)
        for child in chain[:-1]:  # one vectorised step per edge, never per stamp
            if child in self.dynamic:
                edge, st = self.dynamic[child][1].at(q, max_gap_ns)
                status = _merge_status(status, st)
            else:
                edge = se2_row(self.static[child][1])
            out = compose(edge, out)
        return out, status

    def lookup(
        self, target: str, source: str, stamps_ns: ArrayLike, *, max_gap_ns: int | None = None
    ) -> tuple[Poses, NDArray[np.int8]]:
        """``target_from_source`` (pose of ``source`` in ``target``) at ``(Q,)`` stamps.

        Returns:
            ``(Q, 3)`` poses (NaN where not OK) and ``(Q,)`` :class:`PoseStatus` codes.
        """
        q = np.asarray(stamps_ns, dtype=np.int64).reshape(-1)
        up_s = self.ancestors(source)
        up_t = self.ancestors(target)
        common = next((f for f in up_s if f in set(up_t)), None)
        if common is None:
            return np.full((q.size, 3), np.nan), np.full(q.size, PoseStatus.NO_TRANSFORM, dtype=np.int8)
        a_from_s, st_s = self._up(up_s[: up_s.index(common) + 1], q, max_gap_ns)
        a_from_t, st_t = self._up(up_t[: up_t.index(common) + 1], q, max_gap_ns)
        out = compose(invert(a_from_t), a_from_s)
        status = _merge_status(st_t, st_s)
        out[status != PoseStatus.OK] = np.nan
        return out, status


def find_loops(parents: Mapping[str, str]) -> list[list[str]]:
    """Every cycle of a child -> parent map, each as ``[frame, parent, ..., last]`` (``last``'s parent is ``frame``).

    Each cycle is reported once, starting at its smallest frame name (deterministic).
    """
    state: dict[str, int] = {}  # 1: on the current walk, 2: done
    loops: list[list[str]] = []
    for start in sorted(parents):
        walk: list[str] = []
        frame: str | None = start
        while frame is not None and state.get(frame, 0) == 0:
            state[frame] = 1
            walk.append(frame)
            frame = parents.get(frame)
        if frame is not None and state.get(frame) == 1:
            cycle = walk[walk.index(frame) :]
            i = cycle.index(min(cycle))
            loops.append(cycle[i:] + cycle[:i])
        for f in walk:
            state[f] = 2
    return loops


def status_counts(status: NDArray[np.int8]) -> dict[str, int]:
    """``{status name (lower case): count}`` of the non-OK codes in ``status``."""
    codes, counts = np.unique(status, return_counts=True)
    return {PoseStatus(int(c)).name.lower(): int(n) for c, n in zip(codes, counts, strict=True) if c != PoseStatus.OK}
