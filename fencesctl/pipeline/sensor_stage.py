"""Stage 1: a log's readings -> sensor Fences in the fixed frame (paper Fig. 3 per reading).

Poses are read in a first streaming pass (they are small: three numbers per stamp), then the
readings are streamed once, in batches of :data:`BATCH_READINGS`: each reading is converted by
its topic's sensor model, and the batch is moved into the fixed frame with one base pose
interpolation for all sensors with a static mount and one vectorised move of all its sets (no
fixed cost per reading or per sensor for the poses). Readings without a pose are skipped
and counted by reason; when the log has no poses at all the sets stay in their sensor frames
and the summary says so.
"""

from __future__ import annotations

import itertools
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fencesctl.core.errors import PipelineConfigError
from fencesctl.core.fences import Fences
from fencesctl.core.findings import Findings
from fencesctl.core.poses import PoseStatus
from fencesctl.core.readings import StampedPose
from fencesctl.io.decode import ULTRASOUND, DecodeStats, iter_readings, role_of
from fencesctl.io.pose_source import PoseData, PoseResolver, no_poses_note, read_pose_data, resolver_from_data
from fencesctl.io.reader import LogSource
from fencesctl.pipeline.config import PipelineConfig
from fencesctl.sensors import get_model
from fencesctl.sensors.base import SensorModel
from fencesctl.sensors.ultrasonic import UltrasonicModel

BATCH_READINGS = 256
"""Readings decoded, converted and placed together (one pose interpolation per batch)."""


@dataclass(frozen=True)
class TopicPlan:
    """What happens to one topic: its model and the source name of its Fences."""

    topic: str
    msgtype: str
    model: str
    source: str
    count: int


@dataclass
class StageClock:
    """Seconds spent per named step (decode, poses, models, ...)."""

    seconds: dict[str, float] = field(default_factory=dict)

    def add(self, name: str, start: float) -> float:
        """Add the time since ``start`` to ``name``; returns now."""
        now = time.perf_counter()
        self.seconds[name] = self.seconds.get(name, 0.0) + now - start
        return now

    def as_dict(self) -> dict[str, float]:
        """Rounded seconds per step."""
        return {k: round(v, 4) for k, v in sorted(self.seconds.items())}


def plan_topics(log: LogSource, config: PipelineConfig, ignored: dict[str, str] | None = None) -> list[TopicPlan]:
    """Decide the model of every reading topic of ``log`` (zero configuration on standard logs).

    The one place that decides which topics are used: ``run``, ``convert``, ``render`` and
    ``info`` all call it. Of the topics chosen automatically (not named in the config), a
    ``sensor_msgs/Range`` topic whose first message is not ULTRASOUND, and one whose sensor
    also publishes a MultiEchoRange topic (same frame), are left out and, if given, recorded in
    ``ignored`` as ``{topic: reason}``.

    Raises:
        PipelineConfigError: a configured topic is not in the log, or has no model.
    """
    known = {t.name: t for t in log.topics}
    for topic in config.sensors.topics:
        if topic not in known:
            msg = f"sensors.topics.{topic}: topic not in {log.path} (topics: {sorted(known)})"
            raise PipelineConfigError(msg)
    plans: list[TopicPlan] = []
    for info in log.topics:
        tc = config.sensors.topics.get(info.name)
        if tc is not None and not tc.enabled:
            continue
        role = role_of(info.msgtype) if info.decodable else None
        model = tc.model if tc is not None and tc.model is not None else None
        if model is None and (config.sensors.auto or tc is not None) and role in ("lidar", "ultrasonic"):
            model = role
        if model is None:
            if tc is not None:
                msg = f"sensors.topics.{info.name}: no sensor model for type {info.msgtype!r}; set 'model'"
                raise PipelineConfigError(msg)
            continue
        plans.append(TopicPlan(info.name, info.msgtype, model, config.source_name(info.name), info.count))
    ignored = {} if ignored is None else ignored
    ranges = [p.topic for p in plans if p.model == "ultrasonic" and p.msgtype.endswith("/Range")]
    multi = [p.topic for p in plans if p.model == "ultrasonic" and p.msgtype.endswith("MultiEchoRange")]
    first = _first_messages(log, ranges + multi) if ranges else {}
    # an empty topic has nothing to contradict its type; a topic named in the config is always used
    # a damaged schema may lack the field: such a topic is not ultrasonic either
    kinds = {t: getattr(first[t], "radiation_type", None) for t in ranges if t in first}
    other = {
        t: kind
        for t, kind in kinds.items()
        if t not in config.sensors.topics and not (isinstance(kind, int) and int(kind) == ULTRASOUND)
    }
    ignored.update(
        {t: f"sensor_msgs/Range with radiation_type {r}, not ULTRASOUND ({ULTRASOUND})" for t, r in other.items()}
    )
    plans = [p for p in plans if p.topic not in other]
    return _drop_duplicate_ranges(config, plans, first, ignored)


def _first_messages(log: LogSource, topics: list[str]) -> dict[str, Any]:
    """The first decoded message of each topic, in one pass that stops when all are seen."""
    found: dict[str, Any] = {}
    for message in log.messages(topics):
        if message.topic not in found:
            found[message.topic] = message.msg
            if len(found) == len(topics):
                break
    return found


def _frame_of(msg: Any) -> str | None:
    header = getattr(msg, "header", None)
    return str(getattr(header, "frame_id", "")).lstrip("/") or None


def duplicate_range_topics(plans: list[TopicPlan], first: dict[str, Any]) -> dict[str, str]:
    """``{Range topic: MultiEchoRange topic}`` where both come from one sensor (same frame).

    A sensor that publishes all its echoes (MultiEchoRange) and its first echo
    (``sensor_msgs/Range``) would otherwise be fused twice. ``first`` holds the first message
    of the ultrasonic topics (:func:`_first_messages`).
    """
    multi = [p.topic for p in plans if p.model == "ultrasonic" and p.msgtype.endswith("MultiEchoRange")]
    ranges = [p.topic for p in plans if p.model == "ultrasonic" and p.msgtype.endswith("/Range")]
    if not multi or not ranges:
        return {}
    frames = {t: _frame_of(first[t]) for t in multi + ranges if t in first}
    multi_frames = {frames.get(t): t for t in multi}
    out: dict[str, str] = {}
    for topic in ranges:
        frame = frames.get(topic)
        if frame is not None and frame in multi_frames:
            out[topic] = multi_frames[frame]
    return out


def _drop_duplicate_ranges(
    config: PipelineConfig, plans: list[TopicPlan], first: dict[str, Any], ignored: dict[str, str]
) -> list[TopicPlan]:
    # Only automatic choices are dropped: a topic named in the config is always used.
    dupes = {t: m for t, m in duplicate_range_topics(plans, first).items() if t not in config.sensors.topics}
    ignored.update({t: f"first echo of {m}, which is used instead" for t, m in dupes.items()})
    return [p for p in plans if p.topic not in dupes]


class SensorStage:
    """Streams sensor Fences of a log, in the fixed frame when the log has poses."""

    def __init__(self, log: LogSource, config: PipelineConfig) -> None:
        self.log = log
        self.config = config
        self.clock = StageClock()
        start = time.perf_counter()
        self.ignored_topics: dict[str, str] = {}
        self.plans = plan_topics(log, config, self.ignored_topics)
        self.models: dict[str, SensorModel[Any]] = {
            p.topic: get_model(p.model, config.model_params(p.topic, p.model), path=f"sensors.topics.{p.topic}")
            for p in self.plans
        }
        self.sources = {p.topic: p.source for p in self.plans}
        self.pose_data: PoseData | None = read_pose_data(log, config.pose) if self.plans else None
        self.resolver: PoseResolver | None = (
            resolver_from_data(log, self.pose_data, config.pose) if self.pose_data is not None else None
        )
        self.clock.add("poses", start)
        self.decode_stats = DecodeStats()
        self.pose_skips: Counter[tuple[str, str]] = Counter()
        self.size_skips: Counter[str] = Counter()
        """Sets over ``limits.max_vertices_per_set``, per topic."""
        self.model_counts: Counter[tuple[str, str]] = Counter()
        self.converted: Counter[str] = Counter()
        self.frames: set[str] = set()
        self.first_stamp_ns: int | None = None
        self.last_stamp_ns: int | None = None
        self._last_base_ns: int | None = None
        self._base: StampedPose | None = None

    def vehicle_pose(self, stamp_ns: int) -> StampedPose | None:
        """The base frame's pose at the last reading if it has ``stamp_ns`` (for viewers), once per stamp."""
        pose = self._base
        if pose is None or pose.stamp_ns != stamp_ns or stamp_ns == self._last_base_ns:
            return None
        self._last_base_ns = stamp_ns
        return pose

    @property
    def expected_readings(self) -> int:
        """Messages on the planned topics: what a progress bar counts to."""
        return sum(p.count for p in self.plans)

    @property
    def frame_id(self) -> str | None:
        """Frame of the sets: the fixed frame, or ``None`` while there are no poses."""
        return self.resolver.fixed_frame if self.resolver is not None else None

    def __iter__(self) -> Iterator[Fences]:
        for batch in self.batches():
            for fences, base in batch:
                self._base = base
                yield fences

    def batches(self, size: int = BATCH_READINGS) -> Iterator[list[tuple[Fences, StampedPose | None]]]:
        """Sets in log order, ``size`` readings at a time, each with the base frame's pose at its stamp.

        Each batch is decoded, converted by the sensor models and then placed with one pose
        interpolation for the batch (not one per reading or sensor); sets without a pose are skipped
        and counted. Memory stays flat: one batch of readings is held at a time.
        """
        topics = [p.topic for p in self.plans]
        if not topics:
            return
        readings = iter_readings(self.log, topics, stats=self.decode_stats, limits=self.config.limits)
        while True:
            t = time.perf_counter()
            chunk = list(itertools.islice(readings, size))
            t = self.clock.add("read_decode", t)
            if not chunk:
                return
            converted: list[tuple[str, str, int, Fences]] = []
            for reading, fences in zip(chunk, self._convert_batch(chunk), strict=True):
                if fences.n_vertices > self.config.limits.max_vertices_per_set:
                    self.size_skips[reading.topic] += 1
                    continue
                converted.append((reading.topic, reading.frame_id, reading.stamp_ns, fences))
            t = self.clock.add("models", t)
            placed = self._place(converted)
            for topic, fences, _ in placed:
                self.converted[topic] += 1
                self.frames.add(fences.frame_id)
                self.first_stamp_ns = fences.stamp_ns if self.first_stamp_ns is None else self.first_stamp_ns
                self.last_stamp_ns = fences.stamp_ns
            self.clock.add("poses", t)
            yield [(fences, pose) for _, fences, pose in placed]

    def _place(self, converted: list[tuple[str, str, int, Fences]]) -> list[tuple[str, Fences, StampedPose | None]]:
        """Move converted sets into the fixed frame: one base pose interpolation for the batch, one vectorised move."""
        resolver = self.resolver
        if resolver is None:
            return [(topic, f, None) for topic, _, _, f in converted]
        stamps = np.fromiter((c[2] for c in converted), dtype=np.int64, count=len(converted))
        poses, base, valid, status = resolver.sensor_and_base_poses_of_frames([c[1] for c in converted], stamps)
        for i in np.flatnonzero(~valid).tolist():
            self.pose_skips[converted[i][0], PoseStatus(int(status[i])).name.lower()] += 1
        ok = np.flatnonzero(valid)
        fixed = resolver.fixed_frame
        moved = Fences.transformed_many([converted[i][3] for i in ok.tolist()], poses[ok], fixed)
        base_ok = np.all(np.isfinite(base), axis=1).tolist()
        base_rows = base.tolist()
        placed: list[tuple[str, Fences, StampedPose | None] | None] = [None] * len(converted)
        for i, fences in zip(ok.tolist(), moved, strict=True):
            topic, _, stamp_ns, _ = converted[i]
            pose = None
            if base_ok[i]:
                bx, by, byaw = base_rows[i]
                pose = StampedPose(stamp_ns, fixed, resolver.base_frame, bx, by, byaw)
            placed[i] = (topic, fences, pose)
        return [p for p in placed if p is not None]

    def _group_key(self, topic: str) -> Any:
        """Topics converted together: ultrasonic sensors with equal parameters share one call, others go by topic."""
        model = self.models[topic]
        return ("ultrasonic", model.params) if isinstance(model, UltrasonicModel) else topic

    def _convert_batch(self, chunk: list[Any]) -> list[Fences]:
        """The sets of ``chunk`` in order; a model with ``convert_many`` converts its readings together.

        A topic's readings form one call; the readings of all ultrasonic topics whose models
        have equal parameters form one call as well (each set keeps its topic's source name).
        """
        keys = {topic: self._group_key(topic) for topic in self.models}
        groups: dict[Any, list[int]] = {}
        for i, reading in enumerate(chunk):
            groups.setdefault(keys[reading.topic], []).append(i)
        out: list[Fences | None] = [None] * len(chunk)
        for key, rows in groups.items():
            model = self.models[chunk[rows[0]].topic]
            many = getattr(model, "convert_many", None)
            if many is not None and len(rows) > 1:
                names = [self.sources[chunk[i].topic] for i in rows]
                conversions = many([chunk[i] for i in rows], source=names if isinstance(key, tuple) else names[0])
            else:
                conversions = [model.convert_counted(chunk[i], source=self.sources[chunk[i].topic]) for i in rows]
            for i, conversion in zip(rows, conversions, strict=True):
                for name, n in conversion.counts.items():
                    if n:
                        self.model_counts[chunk[i].topic, name] += int(n)
                out[i] = conversion.fences
        return [f for f in out if f is not None]

    def summary(self) -> dict[str, Any]:
        """JSON-ready per-topic counts (read, converted, skipped by reason), poses and timings."""
        decode = self.decode_stats.as_dict()
        topics: dict[str, Any] = {}
        for p in self.plans:
            skipped = dict(decode.get(p.topic, {}).get("skipped", {}))
            for (topic, reason), n in self.pose_skips.items():
                if topic == p.topic:
                    skipped[f"no_pose_{reason}"] = n
            if self.size_skips[p.topic]:
                skipped["too_many_vertices"] = self.size_skips[p.topic]
            entry: dict[str, Any] = {
                "model": p.model,
                "source": p.source,
                "messages": p.count,
                "decoded": decode.get(p.topic, {}).get("decoded", 0),
                "converted": self.converted[p.topic],
                "skipped": skipped,
                "model_counts": {r: n for (t, r), n in sorted(self.model_counts.items()) if t == p.topic},
            }
            if "example" in decode.get(p.topic, {}):
                entry["example_skip"] = decode[p.topic]["example"]
            topics[p.topic] = entry
        poses: dict[str, Any] = (
            self.resolver.describe()
            if self.resolver is not None
            else {"source": None, "note": no_poses_note(self.pose_data)}
        )
        return {
            "log": str(self.log.path),
            "format": self.log.format,
            "frame_id": self.frame_id,
            "frames": sorted(self.frames),
            "topics": topics,
            "ignored_topics": self.ignored_topics,
            "poses": poses,
            "warnings": self.warnings(),
            "seconds": self.clock.as_dict(),
        }

    def warnings(self) -> list[dict[str, Any]]:
        """What the log claims that did not check out: reader, poses, readings (JSON-ready findings)."""
        found = Findings(self.log.findings)
        found.extend(self.pose_data.findings if self.pose_data is not None else ())
        found.extend(self.decode_stats.findings())
        return found.as_list()
