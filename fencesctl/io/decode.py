"""ROS messages -> typed readings (:mod:`fencesctl.core.readings`).

Works on the rosbags message objects of :class:`fencesctl.io.reader.Message`, ROS 2 and ROS 1
alike (ROS 1 headers carry an extra ``seq``, which is ignored).

Rules:

- **Stamp**: the header stamp as int ns (``sec * 10**9 + nanosec``); a zero header stamp
  (drivers that do not fill it) falls back to the message's log time.
- ``sensor_msgs/LaserScan`` -> :class:`LaserScanReading`; ranges become float64 with
  ``inf``/``NaN`` kept as they are (their meaning is ``LaserScanReading.status``, REP-117).
  The number of beams must equal ``round((angle_max - angle_min) / angle_increment) + 1``;
  drivers that round ``angle_max`` differently are tolerated by **one** beam. A larger
  mismatch is a :class:`DecodeError` naming topic, message index and field.
- ``sensor_msgs/Range`` (``radiation_type`` ULTRASOUND) -> :class:`UltrasonicReading` with
  one echo when ``min_range <= range <= max_range``, no echo when ``range`` is ``+inf`` or
  above ``max_range`` (REP-117: nothing within range); ``NaN``, ``-inf`` and values below
  ``min_range`` say nothing usable (``-inf`` = "too close to measure") and raise
  :class:`DecodeError` with reason ``invalid_range``. Other radiation types raise with
  reason ``not_ultrasound``.
- ``fencesctl_msgs/MultiEchoRange`` -> :class:`UltrasonicReading` with every echo in
  ``[min_range, max_range]``; ``+inf`` / above ``max_range`` entries are dropped (no echo).
  Any ``NaN`` / ``-inf`` / below-minimum entry makes the whole reading invalid (a closer
  object may have been missed, so no free space may be cleared from it).

- **Implausible sensor limits** are a skip, never silently used: ``range_min >= range_max``,
  a negative or non-finite limit (reason ``implausible_limits``, LaserScan, Range and
  MultiEchoRange), and a Range / MultiEchoRange ``field_of_view`` outside ``(0, pi]`` rad
  (reason ``implausible_fov``: a sensor cannot see nothing, nor behind itself).

:func:`iter_readings` streams the readings of a log and turns each :class:`DecodeError` into
a counted skip (``DecodeStats``), or re-raises it with ``strict=True``. It also skips a
reading whose header stamp repeats (``stamp_duplicate``) or precedes (``stamp_backwards``)
the stamp of the previous reading of the same sensor (same topic and frame): such a reading
would be placed at a pose it was not taken at, and of two readings with one stamp the first
is kept. The comparison is with the previous reading, not the latest stamp seen, so a clock
that is reset once costs one reading, not the rest of the log. :meth:`DecodeStats.findings`
turns the skips that mean a broken message into warnings.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Collection, Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from fencesctl.core.errors import PipelineConfigError, ReadingError
from fencesctl.core.findings import Finding, Findings
from fencesctl.core.readings import LaserScanReading, UltrasonicReading
from fencesctl.io.schemas import MULTI_ECHO_MSGTYPE

if TYPE_CHECKING:  # annotations only: the pipeline config imports this module, and needs no log reader
    from fencesctl.io.reader import LogSource, Message

LASER_SCAN_MSGTYPE = "sensor_msgs/msg/LaserScan"
RANGE_MSGTYPE = "sensor_msgs/msg/Range"
ODOMETRY_MSGTYPE = "nav_msgs/msg/Odometry"
POSE_STAMPED_MSGTYPE = "geometry_msgs/msg/PoseStamped"
TF_MSGTYPE = "tf2_msgs/msg/TFMessage"

ULTRASOUND = 0
"""``radiation_type`` value of an ultrasonic sensor (``sensor_msgs/Range``)."""

Role = Literal["lidar", "ultrasonic", "pose", "tf"]
Reading = LaserScanReading | UltrasonicReading

_ROLES: dict[str, Role] = {
    LASER_SCAN_MSGTYPE: "lidar",
    RANGE_MSGTYPE: "ultrasonic",
    MULTI_ECHO_MSGTYPE: "ultrasonic",
    ODOMETRY_MSGTYPE: "pose",
    POSE_STAMPED_MSGTYPE: "pose",
    TF_MSGTYPE: "tf",
}

BEAM_COUNT_TOLERANCE = 1
"""Beams by which ``len(ranges)`` may differ from the count implied by the angles."""

MAX_FIELD_OF_VIEW_RAD = math.pi
"""Widest plausible full opening angle of a Range sensor (``field_of_view`` must be in ``(0, pi]``)."""

WARNING_KINDS: dict[str, str] = {
    "beam_count": "malformed_reading",
    "empty_scan": "malformed_reading",
    "bad_amplitudes": "malformed_reading",
    "invalid_field": "malformed_reading",
    "implausible_fov": "implausible_fov",
    "implausible_limits": "implausible_limits",
    "stamp_duplicate": "stamp_duplicate",
    "stamp_backwards": "stamp_backwards",
}
"""Skip reasons that mean a broken or implausible message -> the finding kind they are reported as.

``invalid_range`` (a sensor saying "nothing measurable", REP-117) and ``not_ultrasound`` (an
infrared Range topic) are ordinary skips, not warnings.
"""


@dataclass(frozen=True)
class ReadingLimits:
    """Largest readings converted; a larger one is skipped and counted, not converted (pipeline key ``limits``).

    A plausible-looking message can be huge (5,000 echoes per ultrasonic reading, a million
    beams per scan): converting it would take unbounded memory and time in the sensor model.

    Attributes:
        max_beams_per_scan: beams of a LaserScan (skip reason ``too_many_beams``); 2-D
            scanners have at most a few thousand.
        max_echoes_per_reading: echoes of an ultrasonic reading (``too_many_echoes``); sensors
            report a handful.
        max_vertices_per_set: vertices of the sensor Fences one reading becomes
            (``too_many_vertices``; checked by the sensor stage after the model).
    """

    max_beams_per_scan: int = 100_000
    max_echoes_per_reading: int = 64
    max_vertices_per_set: int = 500_000

    def __post_init__(self) -> None:
        for name in ("max_beams_per_scan", "max_echoes_per_reading", "max_vertices_per_set"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                msg = f"limits.{name}: got {value!r}, expected an integer >= 1"
                raise PipelineConfigError(msg)


class DecodeError(ReadingError):
    """A message cannot become a reading; ``reason`` is a short code for skip counts."""

    def __init__(self, message: str, reason: str) -> None:
        super().__init__(message)
        self.reason = reason


def role_of(msgtype: str) -> Role | None:
    """What fencesctl uses a message type for, or ``None``.

    ``sensor_msgs/Range`` maps to ``ultrasonic``; whether a topic really is ultrasonic is
    decided per message by ``radiation_type``.
    """
    return _ROLES.get(_normalise_type(msgtype))


def _normalise_type(msgtype: str) -> str:
    # ROS 1 style "pkg/Type" -> "pkg/msg/Type"
    parts = msgtype.split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else msgtype


def stamp_ns(header: Any, fallback_ns: int) -> int:
    """Header stamp as int nanoseconds, or ``fallback_ns`` when the stamp is zero."""
    t = header.stamp
    ns = int(t.sec) * 1_000_000_000 + int(t.nanosec)
    return ns if ns != 0 else int(fallback_ns)


def frame_of(header: Any) -> str:
    """``header.frame_id`` without a ROS 1 style leading ``/``."""
    return str(header.frame_id).lstrip("/")


def _where(topic: str, index: int) -> str:
    return f"topic {topic!r} message {index}" if topic else f"message {index}"


def _check_limits(lo: float, hi: float, where: str, names: tuple[str, str]) -> None:
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi):
        text = f"{where}: fields '{names[0]}'/'{names[1]}' are {lo!r}/{hi!r}, expected finite 0 <= min < max"
        raise DecodeError(text, "implausible_limits")


def _check_fov(fov: float, where: str) -> None:
    if not (0.0 < fov <= MAX_FIELD_OF_VIEW_RAD + 1e-6):  # float32 rounds pi up by 9e-8
        text = f"{where}: field 'field_of_view' is {fov!r} rad, expected 0 < field_of_view <= pi"
        raise DecodeError(text, "implausible_fov")


def decode_laser_scan(msg: Any, *, topic: str = "", index: int = 0, log_time_ns: int = 0) -> LaserScanReading:
    """A ``sensor_msgs/LaserScan`` as a :class:`LaserScanReading` (ranges float64, inf/NaN kept).

    Raises:
        DecodeError: reason ``beam_count`` when ``len(ranges)`` disagrees with the angles by
            more than :data:`BEAM_COUNT_TOLERANCE`, ``empty_scan`` for no beams.
        ReadingError: for non-finite angles or bad range limits (from the reading itself).
    """
    ranges = np.asarray(msg.ranges, dtype=np.float64).reshape(-1)
    where = _where(topic, index)
    n = ranges.size
    if n == 0:
        raise DecodeError(f"{where}: field 'ranges' is empty", "empty_scan")
    _check_limits(float(msg.range_min), float(msg.range_max), where, ("range_min", "range_max"))
    a0, a1, da = float(msg.angle_min), float(msg.angle_max), float(msg.angle_increment)
    if all(math.isfinite(v) for v in (a0, a1, da)) and da != 0.0:
        expected = round((a1 - a0) / da) + 1
        if abs(n - expected) > BEAM_COUNT_TOLERANCE:
            text = (
                f"{where}: field 'ranges' has {n} beams but angle_min {a0:.6g}, angle_max {a1:.6g} and "
                f"angle_increment {da:.6g} rad imply {expected}"
            )
            raise DecodeError(text, "beam_count")
    return LaserScanReading(
        stamp_ns=stamp_ns(msg.header, log_time_ns),
        frame_id=frame_of(msg.header),
        angle_min_rad=a0,
        angle_increment_rad=da,
        range_min_m=float(msg.range_min),
        range_max_m=float(msg.range_max),
        ranges_m=ranges,
        topic=topic,
        index=index,
    )


def _check_ultrasound(msg: Any, where: str) -> None:
    if int(msg.radiation_type) != ULTRASOUND:
        text = f"{where}: field 'radiation_type' is {int(msg.radiation_type)}, expected ULTRASOUND ({ULTRASOUND})"
        raise DecodeError(text, "not_ultrasound")


def decode_range(msg: Any, *, topic: str = "", index: int = 0, log_time_ns: int = 0) -> UltrasonicReading:
    """A ``sensor_msgs/Range`` (ULTRASOUND) as an :class:`UltrasonicReading` with 0 or 1 echo.

    Raises:
        DecodeError: reason ``not_ultrasound`` or ``invalid_range`` (NaN, -inf, below min_range).
    """
    where = _where(topic, index)
    _check_ultrasound(msg, where)
    r, lo, hi = float(msg.range), float(msg.min_range), float(msg.max_range)
    _check_limits(lo, hi, where, ("min_range", "max_range"))
    _check_fov(float(msg.field_of_view), where)
    if math.isnan(r) or r < lo:
        raise DecodeError(f"{where}: field 'range' is {r!r}, below min_range {lo!r} or NaN", "invalid_range")
    echoes = np.asarray([r] if r <= hi else [], dtype=np.float64)
    return UltrasonicReading(
        stamp_ns=stamp_ns(msg.header, log_time_ns),
        frame_id=frame_of(msg.header),
        field_of_view_rad=float(msg.field_of_view),
        min_range_m=lo,
        max_range_m=hi,
        echoes_m=echoes,
        topic=topic,
        index=index,
    )


def decode_multi_echo_range(msg: Any, *, topic: str = "", index: int = 0, log_time_ns: int = 0) -> UltrasonicReading:
    """A ``fencesctl_msgs/MultiEchoRange`` as an :class:`UltrasonicReading` with its echoes.

    Raises:
        DecodeError: reason ``not_ultrasound``, ``invalid_range`` (any NaN / -inf / below
            min_range entry) or ``bad_amplitudes`` (neither empty nor one per range).
    """
    # one reading per message and a handful of echoes: checks on plain floats, the error text
    # (naming topic and message) only built for a message that fails them
    lo, hi, fov = float(msg.min_range), float(msg.max_range), float(msg.field_of_view)
    if (
        int(msg.radiation_type) != ULTRASOUND
        or not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi)
        or not (0.0 < fov <= MAX_FIELD_OF_VIEW_RAD + 1e-6)
    ):
        where = _where(topic, index)
        _check_ultrasound(msg, where)
        _check_limits(lo, hi, where, ("min_range", "max_range"))
        _check_fov(fov, where)
    r = np.asarray(msg.ranges, dtype=np.float64).reshape(-1)
    n_amp = len(msg.amplitudes)
    if n_amp not in (0, r.size):
        text = f"{_where(topic, index)}: field 'amplitudes' has {n_amp} entries for {r.size} ranges"
        raise DecodeError(text, "bad_amplitudes")
    values = r.tolist()
    if any(math.isnan(v) or v < lo for v in values):  # NaN or below the minimum (-inf included)
        bad = np.isnan(r) | (np.nan_to_num(r, nan=np.inf) < lo)
        shown = r[bad][:5].tolist()
        more = f" and {int(bad.sum()) - 5} more" if bad.sum() > 5 else ""
        text = f"{_where(topic, index)}: field 'ranges' holds {shown}{more}, NaN or below min_range {lo!r}"
        raise DecodeError(text, "invalid_range")
    header = msg.header
    stamp = header.stamp
    ns = int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
    return UltrasonicReading(
        stamp_ns=ns if ns != 0 else int(log_time_ns),
        frame_id=str(header.frame_id).lstrip("/"),
        field_of_view_rad=fov,
        min_range_m=lo,
        max_range_m=hi,
        echoes_m=r[r <= hi] if values else r,
        topic=topic,
        index=index,
    )


_DECODERS: dict[str, Callable[..., Reading]] = {
    LASER_SCAN_MSGTYPE: decode_laser_scan,
    RANGE_MSGTYPE: decode_range,
    MULTI_ECHO_MSGTYPE: decode_multi_echo_range,
}


def decode_message(message: Message) -> Reading | None:
    """The reading of one log message, or ``None`` if its type is not a sensor reading.

    Raises:
        DecodeError: the message is a sensor reading that cannot be used (see module doc).
        ReadingError: the reading violates its invariants.
    """
    decoder = _DECODERS.get(_normalise_type(message.msgtype))
    if decoder is None:
        return None
    try:
        return decoder(message.msg, topic=message.topic, index=message.index, log_time_ns=message.log_time_ns)
    except (AttributeError, TypeError) as err:
        # The log's own schema defines the message class: a damaged or foreign schema can lack a field.
        text = f"{_where(message.topic, message.index)}: not a {message.msgtype} as fencesctl knows it: {err}"
        raise DecodeError(text, "bad_schema") from err


def _check_size(reading: Reading, limits: ReadingLimits, message: Message) -> None:
    where = _where(message.topic, message.index)
    if isinstance(reading, LaserScanReading):
        if reading.ranges_m.size > limits.max_beams_per_scan:
            text = f"{where}: field 'ranges' has {reading.ranges_m.size} beams, over limits.max_beams_per_scan {limits.max_beams_per_scan}"
            raise DecodeError(text, "too_many_beams")
    elif reading.echoes_m.size > limits.max_echoes_per_reading:
        text = (
            f"{where}: {reading.echoes_m.size} echoes in range, over limits.max_echoes_per_reading "
            f"{limits.max_echoes_per_reading}"
        )
        raise DecodeError(text, "too_many_echoes")


@dataclass
class DecodeStats:
    """Counts of readings decoded and skipped, per topic (and reason)."""

    decoded: Counter[str] = field(default_factory=Counter)
    skipped: Counter[tuple[str, str]] = field(default_factory=Counter)
    first_error: dict[str, str] = field(default_factory=dict)
    """The first skip message per topic, to show the user an example."""
    first_index: dict[tuple[str, str], int] = field(default_factory=dict)
    """Message index of the first skip per ``(topic, reason)``."""
    first_text: dict[tuple[str, str], str] = field(default_factory=dict)
    """The first skip message per ``(topic, reason)``."""

    def skip(self, topic: str, reason: str, index: int, text: str) -> None:
        """Count one skipped reading."""
        self.skipped[topic, reason] += 1
        self.first_error.setdefault(topic, text)
        self.first_index.setdefault((topic, reason), index)
        self.first_text.setdefault((topic, reason), text)

    def findings(self) -> list[Finding]:
        """The skips that mean a broken or implausible message (:data:`WARNING_KINDS`), as findings."""
        out = Findings()
        for (topic, reason), n in self.skipped.items():
            kind = WARNING_KINDS.get(reason)
            if kind is not None:
                text = f"{n} readings skipped ({reason}), e.g. {self.first_text[topic, reason]}"
                out.add(kind, topic, n, self.first_index[topic, reason], text)
        return list(out)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary ``{topic: {"decoded": n, "skipped": {reason: n}, "example": ...}}``."""
        out: dict[str, Any] = {}
        for topic in sorted(set(self.decoded) | {t for t, _ in self.skipped}):
            skipped = {r: n for (t, r), n in sorted(self.skipped.items()) if t == topic}
            entry: dict[str, Any] = {"decoded": self.decoded[topic], "skipped": skipped}
            if topic in self.first_error:
                entry["example"] = self.first_error[topic]
            out[topic] = entry
        return out


def reading_topics(log: LogSource) -> list[str]:
    """Names of the decodable topics whose type is a sensor reading (LiDAR or ultrasonic)."""
    return [t.name for t in log.topics if t.decodable and role_of(t.msgtype) in ("lidar", "ultrasonic")]


def iter_readings(
    log: LogSource,
    topics: Collection[str] | None = None,
    *,
    stats: DecodeStats | None = None,
    strict: bool = False,
    limits: ReadingLimits | None = None,
) -> Iterator[Reading]:
    """Stream the typed readings of ``log`` in log-time order.

    Args:
        log: an open log.
        topics: topics to read; ``None`` = every LiDAR and ultrasonic topic.
        stats: filled with decoded/skipped counts while iterating.
        strict: re-raise the first unusable reading instead of counting it.
        limits: readings larger than these are counted as skips (default :class:`ReadingLimits`).

    Raises:
        ReadingError: with ``strict=True``, for the first unusable reading.
        LogReadError: from the reader (corrupt log, unknown topic).
    """
    names = reading_topics(log) if topics is None else list(topics)
    st = stats if stats is not None else DecodeStats()
    previous: dict[tuple[str, str], int] = {}  # (topic, frame) -> stamp of the previous reading
    lim = limits if limits is not None else ReadingLimits()
    for message in log.messages(names):
        try:
            reading = decode_message(message)
            if reading is not None:
                _check_stamp(reading, previous)
                _check_size(reading, lim, message)
        except ReadingError as err:
            if strict:
                raise
            reason = err.reason if isinstance(err, DecodeError) else "invalid_field"
            st.skip(message.topic, reason, message.index, str(err))
            continue
        if reading is not None:
            st.decoded[message.topic] += 1
            yield reading


def _check_stamp(reading: Reading, previous: dict[tuple[str, str], int]) -> None:
    """A reading stamped at or before the previous reading of its sensor raises (see the module doc)."""
    key = (reading.topic, reading.frame_id)
    last = previous.get(key)
    previous[key] = reading.stamp_ns
    if last is None or reading.stamp_ns > last:
        return
    where = _where(reading.topic, reading.index)
    if reading.stamp_ns == last:
        text = (
            f"{where}: header stamp {reading.stamp_ns} ns repeats the previous reading's of frame {reading.frame_id!r}"
        )
        raise DecodeError(text, "stamp_duplicate")
    text = (
        f"{where}: header stamp {reading.stamp_ns} ns is {(last - reading.stamp_ns) / 1e9:.6g} s before the previous "
        f"reading's of frame {reading.frame_id!r}"
    )
    raise DecodeError(text, "stamp_backwards")
