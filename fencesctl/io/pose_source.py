"""Sensor poses from a log: TF (``/tf``, ``/tf_static``), ``nav_msgs/Odometry`` or ``geometry_msgs/PoseStamped``.

Two passes. A reading may need a pose stamped *after* it, so :func:`load_pose_resolver`
first streams only the pose topics (TF, odometry, pose) of the log into compact arrays (a
few numbers per pose, tiny next to the scans) and builds a :class:`PoseResolver`; the caller
then streams the readings and asks :meth:`PoseResolver.sensor_poses` for their stamps.

The pose of a sensor in the fixed frame is ``fixed_from_base(t) @ base_from_sensor(t)``:

- ``source="tf"``: both through the TF tree (chains of any depth, static and dynamic edges
  mixed, e.g. ``map -> odom -> base_link -> laser``).
- ``source="odom"`` / ``"pose"``: ``fixed_from_base`` from the odometry / pose topic (the base
  frame is the odometry's ``child_frame_id``, or ``base_frame`` for PoseStamped) and the
  mounting ``base_from_sensor`` from the TF tree (normally ``/tf_static``).
- A mounting given in :attr:`PoseConfig.mounts` for a sensor frame overrides TF.

``source="auto"`` picks TF when it holds a time-varying chain from a root down to the base
frame, else the only odometry topic, else the only PoseStamped topic; with several candidates
it raises :class:`~fencesctl.core.errors.PipelineConfigError` asking for ``topic``. A log with
no poses at all gives ``None`` (callers then work in the sensor frame).

Poses are interpolated linearly in x, y and along the shortest arc in yaw; a reading before
the first pose, after the last, or inside a gap longer than ``max_gap_s`` gets no pose and a
:class:`~fencesctl.core.poses.PoseStatus` saying why. Samples whose time goes backwards are
sorted, duplicates of one stamp keep the last, and both are counted in :meth:`describe`.
Frame names lose a ROS 1 style leading ``/``.

What the log claims is checked (each a :class:`~fencesctl.core.findings.Finding` in
:attr:`PoseData.findings`, with topic, count and first message index):

- TF, static TF, odometry and pose samples with a NaN/inf component are skipped
  (``invalid_pose``); so are those whose quaternion is not of unit length within
  :data:`~fencesctl.core.poses.QUATERNION_NORM_TOLERANCE` (``bad_quaternion``; closer ones are
  normalised). A log whose poses are all skipped has no pose source, and
  :func:`no_poses_note` says why rather than "no poses".
- Samples stamped before the previous one on their topic and edge (``pose_stamp_backwards``)
  or with a stamp seen before (``pose_stamp_duplicate``) are sorted / de-duplicated as above.
- TF edges that form a loop (``tf_loop``): in each loop the static edge seen last in the log
  is ignored (a loop of dynamic edges only: the dynamic edge seen last), and the pose source is
  chosen from the tree without it. Without this, a 3-edge loop made the sensor frame the root.
"""

from __future__ import annotations

import math
from array import array
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fencesctl.core.errors import PipelineConfigError
from fencesctl.core.findings import Finding, Findings
from fencesctl.core.poses import Poses, PoseStatus, PoseTrack, TransformTree, compose, find_loops, planar_yaw, se2_row
from fencesctl.core.transforms import SE2
from fencesctl.io.decode import ODOMETRY_MSGTYPE, POSE_STAMPED_MSGTYPE, role_of, stamp_ns

if TYPE_CHECKING:  # annotations only: the pipeline config imports PoseConfig from here, and needs no log reader
    from fencesctl.io.reader import LogSource

PoseSourceName = Literal["auto", "tf", "odom", "pose"]
_SOURCES = ("auto", "tf", "odom", "pose")
BASE_FRAME_NAMES = ("base_link", "base_footprint", "base")
"""Frame names taken as the vehicle base when TF alone must tell."""


@dataclass(frozen=True)
class PoseConfig:
    """How to find sensor poses in a log (all optional).

    Attributes:
        source: ``auto`` | ``tf`` | ``odom`` | ``pose``.
        fixed_frame: world frame of the output; default: the root of the TF tree (``tf``) or
            the odometry/pose ``header.frame_id``.
        base_frame: vehicle frame; default: odometry ``child_frame_id``, else one of
            :data:`BASE_FRAME_NAMES`, else the only leaf of the time-varying TF edges.
        topic: odometry / PoseStamped topic when several exist.
        max_gap_s: longest gap between two poses that is still interpolated, seconds.
        mounts: ``{sensor frame: base_from_sensor}`` overriding TF.
        tf_topics: topics with time-varying transforms.
        tf_static_topics: topics with static transforms.
    """

    source: PoseSourceName = "auto"
    fixed_frame: str | None = None
    base_frame: str | None = None
    topic: str | None = None
    max_gap_s: float = 0.5
    mounts: Mapping[str, SE2] = field(default_factory=dict)
    tf_topics: tuple[str, ...] = ("/tf",)
    tf_static_topics: tuple[str, ...] = ("/tf_static",)

    def __post_init__(self) -> None:
        if self.source not in _SOURCES:
            msg = f"pose.source: {self.source!r} is not one of {list(_SOURCES)}"
            raise PipelineConfigError(msg)
        if not (math.isfinite(self.max_gap_s) and self.max_gap_s > 0):
            msg = f"pose.max_gap_s: {self.max_gap_s!r}, expected a finite number > 0"
            raise PipelineConfigError(msg)
        object.__setattr__(self, "mounts", MappingProxyType({k.lstrip("/"): v for k, v in self.mounts.items()}))

    @property
    def max_gap_ns(self) -> int:
        """:attr:`max_gap_s` in int nanoseconds."""
        return round(self.max_gap_s * 1e9)


class _Samples:
    """Growing columns ``stamp_ns, x, y, yaw`` and message index (``array`` keeps them compact)."""

    def __init__(self, topic: str) -> None:
        self.topic = topic
        self.stamps = array("q")
        self.xyz = array("d")
        self.index = array("q")

    def add(self, stamp: int, x: float, y: float, yaw: float, index: int) -> None:
        self.stamps.append(stamp)
        self.xyz.extend((x, y, yaw))
        self.index.append(index)

    def track(self, findings: Findings | None = None, what: str = "") -> PoseTrack:
        """The sorted, de-duplicated track; stamps going backwards or repeated become findings."""
        s = np.frombuffer(self.stamps, dtype=np.int64) if len(self.stamps) else np.zeros(0, np.int64)
        v = np.frombuffer(self.xyz, dtype=np.float64).reshape(-1, 3) if len(self.xyz) else np.zeros((0, 3))
        track = PoseTrack.from_samples(s, v[:, 0], v[:, 1], v[:, 2])
        if findings is not None and (track.n_backwards or track.n_duplicates):
            idx = np.frombuffer(self.index, dtype=np.int64)
            if track.n_backwards:
                first = int(idx[1:][np.diff(s) < 0].min())
                detail = f"{what}: {track.n_backwards} samples stamped before the previous one; sorted by stamp"
                findings.add("pose_stamp_backwards", self.topic, track.n_backwards, first, detail)
            if track.n_duplicates:
                order = np.argsort(s, kind="stable")
                ss = s[order]
                dropped = order[:-1][ss[1:] == ss[:-1]]
                detail = f"{what}: {track.n_duplicates} samples repeat another's stamp; the last in the log is kept"
                findings.add("pose_stamp_duplicate", self.topic, track.n_duplicates, int(idx[dropped].min()), detail)
        return track


@dataclass(frozen=True)
class TfEdge:
    """One TF edge as seen in the log."""

    parent: str
    child: str
    static: bool
    count: int


@dataclass(frozen=True)
class PoseData:
    """Everything pose-related read in the first pass.

    Attributes:
        tree: the TF tree.
        edges: every TF edge seen, with counts (including edges that lost a conflict).
        tracks: ``{topic: (frame_id, child_frame_id, track)}`` of odometry / pose topics
            (``child_frame_id`` is ``""`` for PoseStamped).
        types: ``{topic: msgtype}`` of those topics.
        findings: what did not check out (see the module doc), in the order found.
        rejected: ``{topic: samples skipped}`` (non-finite or bad quaternion), for
            :func:`no_poses_note`.
    """

    tree: TransformTree
    edges: tuple[TfEdge, ...]
    tracks: Mapping[str, tuple[str, str, PoseTrack]]
    types: Mapping[str, str]
    findings: tuple[Finding, ...] = ()
    rejected: Mapping[str, int] = field(default_factory=dict)


def _frame(name: Any) -> str:
    return str(name).lstrip("/")


class _Checker:
    """Turns message fields into ``(x, y, yaw)`` or a counted rejection."""

    def __init__(self, findings: Findings) -> None:
        self.findings = findings
        self.rejected: Counter[str] = Counter()

    def planar(
        self, position: Any, q: Any, topic: str, index: int, what: str, *what_args: str
    ) -> tuple[float, float, float] | None:
        """``(x, y, yaw)`` of a sample, or ``None`` (counted, a finding) if it is unusable.

        ``what`` names the sample in a finding; with ``what_args`` it is a ``str.format``
        pattern filled only when there is a finding (a log has tens of thousands of samples).
        """
        x, y = float(position.x), float(position.y)
        qx, qy, qz, qw = float(q.x), float(q.y), float(q.z), float(q.w)
        # a sum is finite only if every term is (the exact test runs only when it is not)
        if not math.isfinite(x + y + qx + qy + qz + qw) and not all(math.isfinite(v) for v in (x, y, qx, qy, qz, qw)):
            qv = (qx, qy, qz, qw)
            what = what.format(*what_args) if what_args else what
            detail = f"{what}: position ({x}, {y}) or orientation {qv} is not finite; the sample is skipped"
            self.findings.add("invalid_pose", topic, 1, index, detail)
            self.rejected[topic] += 1
            return None
        yaw = planar_yaw(qx, qy, qz, qw)
        if yaw is None:
            qv = (qx, qy, qz, qw)
            norm = math.sqrt(sum(v * v for v in qv))
            what = what.format(*what_args) if what_args else what
            detail = f"{what}: quaternion (x, y, z, w) = {qv} has norm {norm:.6g}, not 1; the sample is skipped"
            self.findings.add("bad_quaternion", topic, 1, index, detail)
            self.rejected[topic] += 1
            return None
        return x, y, yaw


def pose_topics(log: LogSource) -> dict[str, str]:
    """``{topic: msgtype}`` of the decodable odometry / PoseStamped topics of ``log``."""
    return {t.name: t.msgtype for t in log.topics if t.decodable and role_of(t.msgtype) == "pose"}


def read_pose_data(log: LogSource, config: PoseConfig | None = None) -> PoseData:
    """Stream the TF and pose topics of ``log`` once into a :class:`PoseData`.

    Raises:
        LogReadError: from the reader.
    """
    cfg = config if config is not None else PoseConfig()
    names = {t.name for t in log.topics if t.decodable}
    static_topics = {t for t in cfg.tf_static_topics if t in names}
    tf_topics = {t for t in cfg.tf_topics if t in names} | static_topics
    tf_topics = {t for t in tf_topics if role_of(log.topic(t).msgtype) == "tf"}
    ptypes = pose_topics(log)
    if cfg.topic is not None:
        log.topic(cfg.topic)  # unknown topic -> LogReadError naming it
    static: dict[str, tuple[str, SE2]] = {}
    static_count: Counter[tuple[str, str]] = Counter()
    dynamic: dict[tuple[str, str], _Samples] = {}
    samples: dict[str, _Samples] = {}
    frames: dict[str, tuple[str, str]] = {}
    first_seen: dict[tuple[str, str, bool], tuple[int, str, int]] = {}  # edge -> (order, topic, message index)
    findings = Findings()
    check = _Checker(findings)
    stripped: dict[Any, str] = {}  # frame name as in the log -> without a leading "/"
    # per message and transform only what the result needs: a set-up object (a _Samples, a
    # finding's text) is built when first needed, not per sample (tens of thousands per log)
    for m in log.messages(sorted(tf_topics | set(ptypes))):
        msg = m.msg
        if m.topic in tf_topics:
            is_static = m.topic in static_topics
            for tr in msg.transforms:
                parent = stripped.get(tr.header.frame_id)
                if parent is None:
                    parent = stripped[tr.header.frame_id] = _frame(tr.header.frame_id)
                child = stripped.get(tr.child_frame_id)
                if child is None:
                    child = stripped[tr.child_frame_id] = _frame(tr.child_frame_id)
                t = tr.transform
                planar = check.planar(
                    t.translation, t.rotation, m.topic, m.index, "{}transform {} -> {}",
                    "static " if is_static else "", parent, child,
                )  # fmt: skip
                if planar is None:
                    continue
                edge = (parent, child, is_static)
                if edge not in first_seen:
                    first_seen[edge] = (len(first_seen), m.topic, m.index)
                if is_static:
                    static[child] = (parent, SE2(*planar))
                    static_count[parent, child] += 1
                else:
                    edge_samples = dynamic.get((parent, child))
                    if edge_samples is None:
                        edge_samples = dynamic[parent, child] = _Samples(m.topic)
                    edge_samples.add(stamp_ns(tr.header, m.log_time_ns), *planar, m.index)
            continue
        pose = msg.pose.pose if m.msgtype.endswith("Odometry") else msg.pose
        if m.topic not in frames:
            child = _frame(msg.child_frame_id) if m.msgtype.endswith("Odometry") else ""
            frames[m.topic] = (_frame(msg.header.frame_id), child)
        planar = check.planar(pose.position, pose.orientation, m.topic, m.index, m.msgtype.rsplit("/", 1)[-1])
        topic_samples = samples.get(m.topic)
        if topic_samples is None:
            topic_samples = samples[m.topic] = _Samples(m.topic)
        if planar is not None:
            topic_samples.add(stamp_ns(msg.header, m.log_time_ns), *planar, m.index)
    # one parent per child: a dynamic edge beats a static one, the most sampled dynamic edge wins
    dyn_tree: dict[str, tuple[str, PoseTrack]] = {}
    for (parent, child), s in sorted(dynamic.items(), key=lambda kv: len(kv[1].stamps)):
        dyn_tree[child] = (parent, s.track(findings, f"transform {parent} -> {child}"))
    static_tree = {c: v for c, v in static.items() if c not in dyn_tree}
    _break_loops(static_tree, dyn_tree, first_seen, static_count, dynamic, findings)
    edges = [TfEdge(p, c, True, n) for (p, c), n in sorted(static_count.items())]
    edges += [TfEdge(p, c, False, len(s.stamps)) for (p, c), s in sorted(dynamic.items())]
    tracks = {
        topic: (*frames[topic], s.track(findings, f"pose of {frames[topic][1] or topic}"))
        for topic, s in samples.items()
    }
    return PoseData(
        TransformTree(static_tree, dyn_tree),
        tuple(edges),
        MappingProxyType(tracks),
        MappingProxyType({t: ptypes[t] for t in tracks}),
        tuple(findings),
        MappingProxyType(dict(check.rejected)),
    )


def _break_loops(
    static_tree: dict[str, tuple[str, SE2]],
    dyn_tree: dict[str, tuple[str, PoseTrack]],
    first_seen: Mapping[tuple[str, str, bool], tuple[int, str, int]],
    static_count: Mapping[tuple[str, str], int],
    dynamic: Mapping[tuple[str, str], _Samples],
    findings: Findings,
) -> None:
    """Remove, from each TF loop, its static edge seen last (else its dynamic edge seen last), in place."""
    while True:
        parents = {c: p for c, (p, _) in static_tree.items()} | {c: p for c, (p, _) in dyn_tree.items()}
        loops = find_loops(parents)
        if not loops:
            return
        for loop in loops:
            members = [(parents[c], c, c not in dyn_tree) for c in loop]

            def rank(edge: tuple[str, str, bool]) -> tuple[bool, int]:
                return edge[2], first_seen.get(edge, (-1, "", 0))[0]

            parent, child, is_static = max(members, key=rank)
            _, topic, index = first_seen.get((parent, child, is_static), (0, "", 0))
            count = static_count.get((parent, child), 0) if is_static else len(dynamic[parent, child].stamps)
            ring = " -> ".join([*reversed(loop), loop[-1]])
            detail = (
                f"TF frames form a loop {ring}; the {'static' if is_static else 'dynamic'} edge {parent} -> {child} "
                "(seen last) is ignored"
            )
            findings.add("tf_loop", topic, count, index, detail)
            (static_tree if is_static else dyn_tree).pop(child)


class PoseResolver:
    """Sensor poses in :attr:`fixed_frame` at reading stamps (see the module doc)."""

    def __init__(
        self,
        *,
        source: Literal["tf", "odom", "pose"],
        fixed_frame: str,
        base_frame: str,
        tree: TransformTree,
        config: PoseConfig,
        topic: str | None = None,
        track: PoseTrack | None = None,
        track_frame: str | None = None,
        reason: str = "",
    ) -> None:
        self.source = source
        self.fixed_frame = fixed_frame
        self.base_frame = base_frame
        self.tree = tree
        self.config = config
        self.topic = topic
        self.track = track
        self.track_frame = track_frame
        self.reason = reason
        """Why this source was chosen (for summaries)."""
        self._mounts: dict[str, Poses | None] = {}

    def base_poses(self, stamps_ns: ArrayLike) -> tuple[Poses, NDArray[np.int8]]:
        """``fixed_from_base`` at ``(Q,)`` stamps: ``(Q, 3)`` poses and :class:`PoseStatus` codes."""
        q = np.asarray(stamps_ns, dtype=np.int64).reshape(-1)
        gap = self.config.max_gap_ns
        if self.track is None:
            edge = self.tree.dynamic.get(self.base_frame)
            if edge is not None and edge[0] == self.fixed_frame:
                # the usual odom -> base_link: one time-varying edge, no chain to walk
                poses, status = edge[1].at(q, gap)
                poses[status != PoseStatus.OK] = np.nan
                return poses, status
            return self.tree.lookup(self.fixed_frame, self.base_frame, q, max_gap_ns=gap)
        poses, status = self.track.at(q, gap)
        if self.track_frame is not None and self.track_frame != self.fixed_frame:
            above, st = self.tree.lookup(self.fixed_frame, self.track_frame, q, max_gap_ns=gap)
            poses = compose(above, poses)
            status = np.where(status != PoseStatus.OK, status, st).astype(np.int8)
        return poses, status

    def _static_mount(self, frame: str) -> Poses | None:
        """``base_from_sensor`` as a ``(1, 3)`` row when it cannot change over time, else ``None`` (cached)."""
        if frame not in self._mounts:
            mount = self.config.mounts.get(frame)
            if mount is not None:
                self._mounts[frame] = se2_row(mount)
            elif self.base_frame in self.tree.ancestors(frame) and not self.tree.is_dynamic_path(
                self.base_frame, frame
            ):
                row, st = self.tree.lookup(self.base_frame, frame, np.zeros(1, dtype=np.int64))
                self._mounts[frame] = row if st[0] == PoseStatus.OK else None
            else:
                self._mounts[frame] = None
        return self._mounts[frame]

    def sensor_and_base_poses(
        self, frame_id: str, stamps_ns: ArrayLike
    ) -> tuple[Poses, Poses, NDArray[np.bool_], NDArray[np.int8]]:
        """Like :meth:`sensor_poses`, with ``fixed_from_base`` at the same stamps as well.

        A sensor whose mounting is static (the usual case) costs one base lookup: the mount is
        looked up once per frame and cached.
        """
        frame = frame_id.lstrip("/")
        mount = self._static_mount(frame)
        base, status = self.base_poses(stamps_ns)
        if mount is None:
            poses, valid, status = self.sensor_poses(frame, stamps_ns)
            base[~valid] = np.nan
            return poses, base, valid, status
        poses = compose(base, np.broadcast_to(mount, base.shape))
        valid = status == PoseStatus.OK
        poses[~valid] = np.nan
        base[~valid] = np.nan
        return poses, base, valid, status

    def sensor_and_base_poses_of_frames(
        self, frame_ids: Sequence[str], stamps_ns: ArrayLike
    ) -> tuple[Poses, Poses, NDArray[np.bool_], NDArray[np.int8]]:
        """:meth:`sensor_and_base_poses` of ``(Q,)`` readings of several sensor frames, row ``i`` in ``frame_ids[i]``.

        One base lookup serves every reading whose sensor has a static mount (a batch of
        readings of a dozen sensors costs one interpolation, not one per sensor); the rows of
        other frames are looked up frame by frame. Row for row the same values as
        :meth:`sensor_and_base_poses` (the arithmetic is element-wise).
        """
        q = np.asarray(stamps_ns, dtype=np.int64).reshape(-1)
        frames = [f.lstrip("/") for f in frame_ids]
        rows_of: dict[str, list[int]] = {}
        for i, frame in enumerate(frames):
            rows_of.setdefault(frame, []).append(i)
        mounts = {frame: self._static_mount(frame) for frame in rows_of}
        poses = np.full((q.size, 3), np.nan)
        base = np.full((q.size, 3), np.nan)
        status = np.zeros(q.size, dtype=np.int8)
        static = {frame: mount for frame, mount in mounts.items() if mount is not None}
        if static:
            table = {frame: k for k, frame in enumerate(static)}
            which = np.array([table.get(frame, -1) for frame in frames], dtype=np.int64)
            rows = np.flatnonzero(which >= 0)
            b, st = self.base_poses(q[rows])
            p = compose(b, np.concatenate(list(static.values()))[which[rows]])
            ok = st == PoseStatus.OK
            p[~ok] = np.nan
            b[~ok] = np.nan
            poses[rows], base[rows], status[rows] = p, b, st
        for frame, rows_list in rows_of.items():
            if mounts[frame] is None:
                rows = np.array(rows_list, dtype=np.int64)
                poses[rows], base[rows], _, status[rows] = self.sensor_and_base_poses(frame, q[rows])
        return poses, base, status == PoseStatus.OK, status

    def sensor_poses(self, frame_id: str, stamps_ns: ArrayLike) -> tuple[Poses, NDArray[np.bool_], NDArray[np.int8]]:
        """Pose of sensor frame ``frame_id`` in :attr:`fixed_frame` at ``(Q,)`` stamps (int ns).

        Returns:
            ``(Q, 3)`` ``(x_m, y_m, yaw_rad)`` (NaN rows where invalid), a ``(Q,)`` validity
            mask and ``(Q,)`` :class:`~fencesctl.core.poses.PoseStatus` codes.
        """
        frame = frame_id.lstrip("/")
        q = np.asarray(stamps_ns, dtype=np.int64).reshape(-1)
        gap = self.config.max_gap_ns
        mount = self.config.mounts.get(frame)
        if self.source == "tf" and mount is None:
            poses, status = self.tree.lookup(self.fixed_frame, frame, q, max_gap_ns=gap)
        else:
            base, status = self.base_poses(q)
            if mount is not None:
                m, st = se2_row(mount), np.zeros(q.size, dtype=np.int8)
            else:
                m, st = self.tree.lookup(self.base_frame, frame, q, max_gap_ns=gap)
            poses = compose(base, m)
            status = np.where(status != PoseStatus.OK, status, st).astype(np.int8)
        valid = status == PoseStatus.OK
        poses[~valid] = np.nan
        return poses, valid, status

    def describe(self) -> dict[str, Any]:
        """JSON-ready summary: source, frames, topic, pose count, span, gaps, reordered samples."""
        out: dict[str, Any] = {
            "source": self.source,
            "reason": self.reason,
            "fixed_frame": self.fixed_frame,
            "base_frame": self.base_frame,
            "topic": self.topic,
            "max_gap_s": self.config.max_gap_s,
        }
        tracks = [self.track] if self.track is not None else []
        if self.track is None:
            chain = self.tree.ancestors(self.base_frame)
            chain = chain[: chain.index(self.fixed_frame) + 1] if self.fixed_frame in chain else chain
            out["chain"] = list(reversed(chain))
            tracks = [self.tree.dynamic[f][1] for f in chain if f in self.tree.dynamic]
        if tracks:
            main = max(tracks, key=lambda t: t.size)
            out["poses"] = main.size
            out["first_ns"] = int(main.stamps_ns[0]) if main.size else None
            out["last_ns"] = int(main.stamps_ns[-1]) if main.size else None
            gaps = np.diff(main.stamps_ns)
            out["largest_gap_s"] = float(gaps.max()) / 1e9 if gaps.size else 0.0
            out["backwards"] = sum(t.n_backwards for t in tracks)
            out["duplicates"] = sum(t.n_duplicates for t in tracks)
        out["mounts"] = {
            f: {"parent": p, "x_m": t.x_m, "y_m": t.y_m, "yaw_rad": t.yaw_rad}
            for f, (p, t) in sorted(self.tree.static.items())
        }
        out["configured_mounts"] = {f: [t.x_m, t.y_m, t.yaw_rad] for f, t in sorted(self.config.mounts.items())}
        return out


def _tf_base(data: PoseData, cfg: PoseConfig) -> str | None:
    """The base frame TF alone suggests, or ``None`` when it cannot tell."""
    tree = data.tree
    if cfg.base_frame is not None:
        return cfg.base_frame.lstrip("/")
    frames = set(tree.frames)
    odom_children = {c for _, c, _ in data.tracks.values() if c and c in frames}
    if len(odom_children) == 1:
        return odom_children.pop()
    for name in BASE_FRAME_NAMES:
        if name in tree.dynamic:
            return name
    # leaves of the time-varying part: dynamic children with no dynamic descendant
    inner = {f for c in tree.dynamic for f in tree.ancestors(c)[1:]}
    leaves = [c for c in tree.dynamic if c not in inner]
    return leaves[0] if len(leaves) == 1 else None


def _choose_tf(data: PoseData, cfg: PoseConfig) -> PoseResolver | None:
    base = _tf_base(data, cfg)
    if base is None:
        return None
    fixed = cfg.fixed_frame.lstrip("/") if cfg.fixed_frame else data.tree.root(base)
    if not data.tree.is_dynamic_path(fixed, base):
        return None
    return PoseResolver(
        source="tf",
        fixed_frame=fixed,
        base_frame=base,
        tree=data.tree,
        config=cfg,
        reason=f"TF has a time-varying chain {fixed} -> {base}",
    )


def _choose_track(data: PoseData, cfg: PoseConfig, kind: str, log: LogSource) -> PoseResolver | None:
    msgtype = ODOMETRY_MSGTYPE if kind == "odom" else POSE_STAMPED_MSGTYPE
    if cfg.topic is not None:
        if cfg.topic not in data.tracks or data.types[cfg.topic] != msgtype:
            msg = f"{log.path}: pose.topic {cfg.topic!r} has no {msgtype} messages"
            raise PipelineConfigError(msg)
        candidates = [cfg.topic]
    else:
        candidates = sorted(t for t, ty in data.types.items() if ty == msgtype and data.tracks[t][2].size)
    if not candidates:
        return None
    if len(candidates) > 1:
        msg = f"{log.path}: several {msgtype} topics {candidates}; choose one with pose.topic"
        raise PipelineConfigError(msg)
    topic = candidates[0]
    frame, child, track = data.tracks[topic]
    # the track is the pose of the odometry's child frame; PoseStamped names none
    base = child or (cfg.base_frame.lstrip("/") if cfg.base_frame else BASE_FRAME_NAMES[0])
    fixed = cfg.fixed_frame.lstrip("/") if cfg.fixed_frame else frame
    return PoseResolver(
        source="odom" if kind == "odom" else "pose",
        fixed_frame=fixed,
        base_frame=base,
        tree=data.tree,
        config=cfg,
        topic=topic,
        track=track,
        track_frame=frame,
        reason=f"{msgtype} on {topic} ({frame} -> {base})",
    )


def resolver_from_data(log: LogSource, data: PoseData, config: PoseConfig | None = None) -> PoseResolver | None:
    """Pick the pose source from already-read :class:`PoseData` (see :func:`load_pose_resolver`)."""
    cfg = config if config is not None else PoseConfig()
    if cfg.source in ("auto", "tf"):
        chosen = _choose_tf(data, cfg)
        if chosen is not None:
            return chosen
        if cfg.source == "tf":
            msg = (
                f"{log.path}: pose.source 'tf' needs a time-varying TF chain from the fixed frame to the base frame; "
                f"frames seen: {data.tree.frames} (set pose.fixed_frame / pose.base_frame)"
            )
            raise PipelineConfigError(msg)
    for kind in ("odom", "pose"):
        if cfg.source in ("auto", kind):
            chosen = _choose_track(data, cfg, kind, log)
            if chosen is not None:
                return chosen
            if cfg.source == kind:
                msg = f"{log.path}: pose.source {kind!r} but the log has no usable {kind} topic"
                raise PipelineConfigError(msg)
    return None


def no_poses_note(data: PoseData | None) -> str:
    """Why there is no pose source, for summaries: no poses at all, or poses that were all invalid."""
    base = "Fences stay in their sensor frames"
    rejected = {t: n for t, n in (data.rejected if data is not None else {}).items() if n}
    if not rejected:
        return f"the log has no poses: {base}"
    parts = ", ".join(f"{t}: {n}" for t, n in sorted(rejected.items()))
    return f"the log's poses are all invalid (samples skipped for NaN/inf or a non-unit quaternion: {parts}): {base}"


def load_pose_resolver(log: LogSource, config: PoseConfig | None = None) -> PoseResolver | None:
    """First pass over ``log``: read its poses and choose the pose source.

    Returns:
        A :class:`PoseResolver`, or ``None`` when the log has no poses at all (no
        time-varying TF, no odometry, no PoseStamped).

    Raises:
        PipelineConfigError: the configured source is missing, or ``auto`` is ambiguous.
        LogReadError: from the reader.
    """
    return resolver_from_data(log, read_pose_data(log, config), config)
