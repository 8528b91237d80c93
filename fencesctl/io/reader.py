"""Reading ROS logs: single MCAP files, ROS 1 ``.bag`` files and ROS 2 bag folders.

:func:`open_log` returns a :class:`LogSource` that lists the topics of a log and streams its
messages in log-time order, deserialised into rosbags message objects. Memory does not grow
with the length of the log: at most one chunk of the container (plus its small index) is held
at a time.

Container and CDR work is done by dependencies, never by hand:

- single MCAP files: the ``mcap`` reader for the container (any profile, any channel
  encoding; chunk CRCs are checked) and the rosbags typestore for ``cdr`` (``ros2msg`` /
  ``ros2idl`` schemas) and ``ros1`` channels. Channels in other encodings (JSON, protobuf, ...)
  are listed with ``decodable=False`` and never deserialised.
- ROS 1 bags and ROS 2 bag folders (sqlite3 or mcap storage): rosbags' ``AnyReader``.

The default typestore is :func:`fencesctl.io.schemas.typestore`, so ``fencesctl_msgs`` types
decode even when a log carries no definitions.

**Truncated MCAP files.** An MCAP file whose footer is missing or unreadable (a recording that
was cut off) raises :class:`~fencesctl.core.errors.LogReadError` by default, naming the file.
With ``open_log(path, recover=True)`` it is read linearly instead, up to the last complete
record; :attr:`LogSource.problems` then says where reading stopped. A complete MCAP file
without a summary section (unindexed) is always read linearly. Linear reading yields messages
in file order; messages whose log time goes backwards are counted in
:attr:`LogSource.out_of_order` (writers append in time order, so this is rare).

**What a log claims is checked, not trusted** (:attr:`LogSource.findings`,
:attr:`LogSource.figures_from`):

- MCAP: the summary section (topic names, counts, time span) is used only when the footer's
  summary CRC matches (the ``mcap`` reader checks chunk CRCs but not this one; a CRC of 0 means
  the writer did not compute it, and the summary is then used unverified). When it does not
  match, the summary is ignored and the data section is scanned instead (up to its DataEnd
  record, whose CRC the ``mcap`` stream reader does check), with a ``summary_crc`` finding.
- ROS 2 bags: ``metadata.yaml``'s message counts and times are the bag's claim; the storage is
  counted (sqlite3: one ``COUNT`` query; mcap: the files' verified summaries) and the counted
  figures are used, with a ``metadata_count`` finding per topic whose claim differs. Compressed
  storage is not counted, and the figures are labelled as the claim.
- ROS 1 bags: counts come from the bag's index records.
"""

from __future__ import annotations

import abc
import io
import sqlite3
import zlib
from collections import Counter
from collections.abc import Callable, Collection, Iterator
from dataclasses import dataclass
from pathlib import Path, PurePath
from types import TracebackType
from typing import Any, BinaryIO, Literal, TypeVar

import yaml
from mcap.reader import FOOTER_SIZE, SeekingReader
from mcap.records import Channel, DataEnd, Footer, Schema
from mcap.records import Message as McapMessage
from mcap.stream_reader import MAGIC_SIZE, StreamReader
from rosbags.highlevel import AnyReader
from rosbags.rosbag2.storage_mcap import McapReader as RosbagsMcapReader
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from fencesctl.core.errors import FencesError, LogReadError
from fencesctl.core.findings import Findings
from fencesctl.io.schemas import ros1_typestore, typestore

T = TypeVar("T")

FormatName = Literal["mcap", "ros1", "ros2-sqlite3", "ros2-mcap"]

MCAP_MAGIC = b"\x89MCAP0\r\n"
ROS1_MAGIC = b"#ROSBAG V2.0\n"
SQLITE_MAGIC = b"SQLite format 3\x00"

_CDR_SCHEMAS = {"ros2msg", "ros2idl"}


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a log.

    Attributes:
        name: topic name, e.g. ``/scan``.
        msgtype: ROS 2 style type name, e.g. ``sensor_msgs/msg/LaserScan`` ("" if unknown).
        count: number of messages on the topic (see :attr:`LogSource.figures_from`).
        encoding: message encoding (``cdr``, ``ros1``, ``json``, ...).
        decodable: whether :meth:`LogSource.messages` can deserialise it.
        claimed_count: what the log's own metadata claims when that differs from ``count``
            (ROS 2 ``metadata.yaml``), else ``None``.
    """

    name: str
    msgtype: str
    count: int
    encoding: str
    decodable: bool = True
    claimed_count: int | None = None


@dataclass(frozen=True)
class Message:
    """One deserialised message.

    Attributes:
        topic: topic name.
        msgtype: type name (``sensor_msgs/msg/LaserScan``).
        log_time_ns: log (receive) time, int nanoseconds.
        index: position of the message within its topic (0-based), for error messages.
        msg: the rosbags message object (ROS 1 types keep ``header.seq``).
    """

    topic: str
    msgtype: str
    log_time_ns: int
    index: int
    msg: Any


class LogSource(abc.ABC):
    """An open log; use as a context manager (``with open_log(p) as log:``)."""

    path: Path
    format: FormatName

    def __init__(self, path: Path, fmt: FormatName) -> None:
        self.path = path
        self.format = fmt
        self.problems: list[str] = []
        """Problems met while reading that did not stop it (e.g. where a recovered file ends)."""
        self.out_of_order = 0
        """Messages whose log time went backwards (only possible when reading linearly)."""
        self.findings = Findings()
        """What the log claims that did not check out (summary CRC, metadata counts, a cut)."""
        self.figures_from = ""
        """Where :attr:`topics` counts and the time span come from, for a person."""

    # -- metadata -------------------------------------------------------------------------
    @property
    @abc.abstractmethod
    def topics(self) -> list[TopicInfo]:
        """All topics, sorted by name."""

    @property
    def message_count(self) -> int:
        """Total number of messages."""
        return sum(t.count for t in self.topics)

    @property
    @abc.abstractmethod
    def start_ns(self) -> int | None:
        """Log time of the first message, int ns (``None`` for an empty log)."""

    @property
    @abc.abstractmethod
    def end_ns(self) -> int | None:
        """Log time of the last message, int ns (``None`` for an empty log)."""

    @property
    def duration_ns(self) -> int:
        """``end_ns - start_ns`` (0 for an empty log)."""
        if self.start_ns is None or self.end_ns is None:
            return 0
        return self.end_ns - self.start_ns

    def topic(self, name: str) -> TopicInfo:
        """The :class:`TopicInfo` of ``name``.

        Raises:
            LogReadError: if the log has no such topic.
        """
        for t in self.topics:
            if t.name == name:
                return t
        msg = f"{self.path}: no topic {name!r}; topics are {[t.name for t in self.topics]}"
        raise LogReadError(msg)

    # -- messages -------------------------------------------------------------------------
    def messages(self, topics: Collection[str] | None = None) -> Iterator[Message]:
        """Stream messages in log-time order.

        Args:
            topics: names of the topics to read; ``None`` reads every decodable topic.

        Raises:
            LogReadError: for an unknown or undecodable topic, or a corrupt message/container
                (naming the file, topic and message index).
        """
        if topics is None:
            wanted = [t for t in self.topics if t.decodable]
        else:
            wanted = [self.topic(name) for name in topics]
            bad = [t for t in wanted if not t.decodable]
            if bad:
                t = bad[0]
                msg = (
                    f"{self.path}: topic {t.name!r} ({t.msgtype or 'no schema'}, encoding {t.encoding!r}) "
                    "cannot be decoded; fencesctl decodes ROS messages in cdr or ros1 encoding"
                )
                raise LogReadError(msg)
        if not wanted:
            return iter(())
        return self._messages({t.name for t in wanted})

    @abc.abstractmethod
    def _messages(self, topics: set[str]) -> Iterator[Message]:
        """Messages of ``topics`` in log-time order (the container-specific part)."""

    @abc.abstractmethod
    def close(self) -> None:
        """Release the file handles."""

    def __enter__(self) -> LogSource:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


# ---------------------------------------------------------------------------------------
# rosbags AnyReader: ROS 1 bags, ROS 2 bag folders
# ---------------------------------------------------------------------------------------


class _BagSource(LogSource):
    def __init__(self, path: Path, fmt: FormatName, default_store: Typestore) -> None:
        super().__init__(path, fmt)
        self._what = "ROS 1 bag" if fmt == "ros1" else "ROS 2 bag"
        try:
            self._reader = AnyReader([path], default_typestore=default_store)
            self._reader.open()
        except FencesError:
            raise
        except Exception as err:  # rosbags raises several error types on corrupt input
            msg = f"{path}: cannot read {self._what}: {_describe(err)}"
            raise LogReadError(msg) from err
        encoding = "ros1" if fmt == "ros1" else "cdr"
        self._topics = sorted(
            (
                TopicInfo(name, info.msgtype or "", int(info.msgcount), encoding)
                for name, info in self._reader.topics.items()
            ),
            key=lambda t: t.name,
        )
        self._count = int(self._reader.message_count)
        self._start = int(self._reader.start_time) if self._count else None
        self._end = int(self._reader.end_time) - 1 if self._count else None
        self.figures_from = "the bag's index records" if fmt == "ros1" else "metadata.yaml (the bag's claim)"
        if fmt != "ros1":
            try:
                counted = _count_ros2_storage(path, fmt, default_store)
            except BaseException:
                self.close()
                raise
            if counted is not None:
                self._use_counted(*counted)
            else:
                self.figures_from = "metadata.yaml (the bag's claim; compressed storage is not counted)"

    def _use_counted(self, counts: dict[str, int], start: int | None, end: int | None, found: Findings) -> None:
        """Replace metadata.yaml's claims by what the storage holds; a finding per claim that differs."""
        topics: list[TopicInfo] = []
        for t in self._topics:
            n = counts.get(t.name, 0)
            if n != t.count:
                detail = f"metadata.yaml claims {t.count} messages, the storage holds {n}; the counted figure is used"
                self.findings.add("metadata_count", t.name, 1, None, detail)
            topics.append(TopicInfo(t.name, t.msgtype, n, t.encoding, t.decodable, t.count if n != t.count else None))
        differs = bool(self.findings)
        claimed = (self._count, self._start, self._end)
        self._topics = topics
        self._count = sum(t.count for t in topics)
        self._start, self._end = (start, end) if self._count else (None, None)
        if claimed != (self._count, self._start, self._end):
            detail = (
                f"metadata.yaml claims {claimed[0]} messages from {claimed[1]} to {claimed[2]} ns, the storage holds "
                f"{self._count} from {self._start} to {self._end} ns; the counted figures are used"
            )
            self.findings.add("metadata_count", "", 1, None, detail)
        differs = differs or bool(self.findings)
        self.findings.extend(found)
        agree = "claims otherwise" if differs else "agrees"
        self.figures_from = f"counted in the storage files (metadata.yaml {agree})"

    @property
    def topics(self) -> list[TopicInfo]:
        return list(self._topics)

    @property
    def message_count(self) -> int:
        return self._count

    @property
    def start_ns(self) -> int | None:
        return self._start

    @property
    def end_ns(self) -> int | None:
        return self._end

    def _messages(self, topics: set[str]) -> Iterator[Message]:
        reader = self._reader
        conns = [c for c in reader.connections if c.topic in topics]
        counts: Counter[str] = Counter()
        raw = _guarded(
            reader.messages(connections=conns),
            lambda n, err: f"{self.path}: {self._what} is truncated or corrupt after {n} messages: {_describe(err)}",
        )
        for conn, stamp_ns, data in raw:
            topic = conn.topic
            index = counts[topic]
            counts[topic] += 1
            try:
                obj = reader.deserialize(data, conn.msgtype)
            except Exception as err:
                msg = (
                    f"{self.path}: topic {topic!r} message {index}: cannot deserialise {conn.msgtype}: {_describe(err)}"
                )
                raise LogReadError(msg) from err
            yield Message(topic, conn.msgtype, int(stamp_ns), index, obj)

    def close(self) -> None:
        if self._reader.stack is not None:
            self._reader.close()


# ---------------------------------------------------------------------------------------
# mcap reader: single MCAP files
# ---------------------------------------------------------------------------------------


class _McapSource(LogSource):
    def __init__(self, path: Path, default_store: Typestore, *, recover: bool) -> None:
        super().__init__(path, "mcap")
        self._default = default_store
        self._stream: BinaryIO = path.open("rb")
        try:
            self._open(recover=recover)
        except BaseException:
            self._stream.close()
            raise

    def _open(self, *, recover: bool) -> None:
        try:
            self._reader = SeekingReader(self._stream, validate_crcs=True)
            self._header_profile = self._reader.get_header().profile
        except Exception as err:
            msg = f"{self.path}: not a readable MCAP file: {_describe(err)}"
            raise LogReadError(msg) from err
        summary = self._verified_summary(recover=recover)
        self._linear = summary is None or not summary.chunk_indexes or summary.statistics is None
        counts: Counter[int] = Counter()
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        if self._linear:
            self._scan(counts)
        else:
            self._schemas = dict(summary.schemas)
            self._channels = dict(summary.channels)
            stats = summary.statistics
            counts.update(stats.channel_message_counts)
            self._counts = dict(stats.channel_message_counts)
            self._start = int(stats.message_start_time) if stats.message_count else None
            self._end = int(stats.message_end_time) if stats.message_count else None
        self._build_types()
        by_topic: dict[str, TopicInfo] = {}
        for cid, ch in sorted(self._channels.items()):
            name = self._msgtype(ch)
            prev = by_topic.get(ch.topic)
            n = counts.get(cid, 0) + (prev.count if prev else 0)
            by_topic[ch.topic] = TopicInfo(ch.topic, name, n, ch.message_encoding, cid in self._decoders)
        self._topics = sorted(by_topic.values(), key=lambda t: t.name)

    def _verified_summary(self, *, recover: bool) -> Any:
        """The summary section if its CRC checks out, else ``None`` (and a finding); sets :attr:`figures_from`."""
        self._recovering = False
        try:
            footer = self._footer()
            bad = self._summary_crc_problem(footer) if footer.summary_start != 0 else None
            summary = self._reader.get_summary() if bad is None else None
        except Exception as err:
            if not recover:
                msg = (
                    f"{self.path}: truncated or corrupt MCAP file (no valid footer/summary: {_describe(err)}); "
                    "it can be read up to the cut with recover=True (fencesctl info --recover)"
                )
                raise LogReadError(msg) from err
            self._recovering = True
            self.figures_from = "a scan of the data section up to the cut (recovered file)"
            return None
        if bad is not None:
            self.figures_from = "a scan of the data section (the summary section fails its CRC)"
            detail = f"{bad}; the summary is ignored and every figure comes from a scan of the data section"
            self.findings.add("summary_crc", "", 1, None, detail)
        elif summary is None or not summary.chunk_indexes or summary.statistics is None:
            self.figures_from = "a scan of the data section (the file has no summary index)"
        elif footer.summary_crc == 0:
            self.figures_from = "the summary section (written without a CRC, so not verified)"
        else:
            self.figures_from = "the summary section (CRC verified)"
        return summary

    def _scan(self, counts: Counter[int]) -> None:
        """No usable index: one streaming pass over the data section to learn channels, counts and times."""
        self._schemas = {}
        self._channels = {}
        first: int | None = None
        last: int | None = None
        for record in self._records():
            if isinstance(record, Schema):
                self._schemas[record.id] = record
            elif isinstance(record, Channel):
                self._channels[record.id] = record
            elif isinstance(record, McapMessage):
                counts[record.channel_id] += 1
                if last is not None and record.log_time < last:
                    self.out_of_order += 1
                first = record.log_time if first is None else min(first, record.log_time)
                last = record.log_time if last is None else max(last, record.log_time)
        self._start, self._end = first, last
        if self._recovering and not self.problems:
            self.problems.append(
                "the data section is complete; the summary section or footer after it is cut or corrupt"
            )
        for note in self.problems:
            self.findings.add("truncated", "", 1, None, note)
        if self.out_of_order:
            detail = f"{self.out_of_order} messages have a log time before an earlier message's; used in file order"
            self.findings.add("out_of_order", "", self.out_of_order, None, detail)

    def _footer(self) -> Footer:
        """The footer record (the ``mcap`` reader reads it but does not expose it)."""
        self._stream.seek(-(FOOTER_SIZE + MAGIC_SIZE), io.SEEK_END)
        record = next(StreamReader(self._stream, skip_magic=True).records)
        if not isinstance(record, Footer):
            msg = f"expected a footer record at the end of the file, found {type(record).__name__}"
            raise LogReadError(msg)
        return record

    def _summary_crc_problem(self, footer: Footer) -> str | None:
        """Why the summary section cannot be trusted, or ``None`` (CRC matches, or the writer wrote none).

        The CRC covers the summary section and the footer up to its ``summary_crc`` field (MCAP spec).
        """
        size = self._stream.seek(0, io.SEEK_END)
        end = size - MAGIC_SIZE - 4
        if not 0 < footer.summary_start < end:
            return f"the footer's summary_start {footer.summary_start} points outside the file ({size} bytes)"
        if footer.summary_crc == 0:
            return None
        self._stream.seek(footer.summary_start, io.SEEK_SET)
        crc, left = 0, end - footer.summary_start
        while left > 0:
            block = self._stream.read(min(left, 1 << 20))
            if not block:
                break
            crc = zlib.crc32(block, crc)
            left -= len(block)
        if crc != footer.summary_crc:
            return f"the summary section's CRC is {crc:#010x}, the footer says {footer.summary_crc:#010x}"
        return None

    def _records(self) -> Iterator[Any]:
        """All records of the data section, linearly; stops at a cut when recovering.

        The summary section after the DataEnd record only repeats schemas and channels (and
        may be the corrupt part), so reading stops there.
        """
        self._stream.seek(0, io.SEEK_SET)
        records = StreamReader(self._stream, skip_magic=False, validate_crcs=True).records
        n = 0
        while True:
            try:
                record = next(records)
            except StopIteration:
                return
            except Exception as err:
                if not self._recovering:
                    msg = f"{self.path}: corrupt MCAP record after {n} records: {_describe(err)}"
                    raise LogReadError(msg) from err
                note = f"read {n} complete records; the file is cut or corrupt after them ({_describe(err)})"
                if note not in self.problems:
                    self.problems.append(note)
                return
            n += 1
            if isinstance(record, DataEnd):
                return
            yield record

    def _msgtype(self, ch: Channel) -> str:
        schema = self._schemas.get(ch.schema_id)
        return schema.name if schema is not None else ""

    def _build_types(self) -> None:
        """One typestore per encoding, from the schemas the file carries (default as fallback)."""
        self._decoders: dict[int, tuple[Typestore, str, bool]] = {}
        typs: dict[str, dict[str, Any]] = {"cdr": {}, "ros1": {}}
        candidates: dict[str, list[int]] = {"cdr": [], "ros1": []}
        for cid, ch in self._channels.items():
            enc = ch.message_encoding
            schema = self._schemas.get(ch.schema_id)
            if enc not in typs or schema is None:
                continue
            text = schema.data.decode("utf-8", errors="replace")
            try:
                if enc == "cdr" and schema.encoding == "ros2idl":
                    typs[enc].update(get_types_from_idl(text))
                elif (enc == "cdr" and schema.encoding == "ros2msg") or (
                    enc == "ros1" and schema.encoding == "ros1msg"
                ):
                    if text.strip():  # an empty definition: the default typestore may know the type
                        typs[enc].update(get_types_from_msg(text, schema.name))
                else:
                    continue
            except Exception as err:
                msg = f"{self.path}: channel {ch.topic!r}: schema {schema.name!r} does not parse: {_describe(err)}"
                raise LogReadError(msg) from err
            candidates[enc].append(cid)
        for enc, parsed in typs.items():
            if not candidates[enc]:
                continue
            store = get_typestore(Stores.EMPTY)
            try:
                store.register(parsed)
            except Exception as err:
                msg = f"{self.path}: conflicting message definitions in the file: {_describe(err)}"
                raise LogReadError(msg) from err
            # the default store only for a type the file does not define: the ROS 1 store takes
            # 0.14 s to build, and a ROS 2 log whose schemas define every type never needs it
            default: Typestore | None = None
            for cid in candidates[enc]:
                name = self._msgtype(self._channels[cid])
                if name in store.fielddefs:
                    self._decoders[cid] = (store, name, enc == "ros1")
                    continue
                if default is None:
                    default = self._default if enc == "cdr" else ros1_typestore()
                if name in default.fielddefs:
                    self._decoders[cid] = (default, name, enc == "ros1")

    @property
    def topics(self) -> list[TopicInfo]:
        return list(self._topics)

    @property
    def start_ns(self) -> int | None:
        return self._start

    @property
    def end_ns(self) -> int | None:
        return self._end

    def _raw(self, topics: set[str]) -> Iterator[tuple[Channel, int, bytes]]:
        """``(channel, log time, CDR/ROS 1 payload)`` of the messages of ``topics`` in log-time order."""
        if self._linear:
            wanted = {cid for cid, ch in self._channels.items() if ch.topic in topics}
            for record in self._records():  # out-of-order log times were counted when opening
                if isinstance(record, McapMessage) and record.channel_id in wanted:
                    yield self._channels[record.channel_id], record.log_time, record.data
            return
        fast = self._indexed_reader(topics)
        if fast is not None:
            reader, conns = fast
            try:
                rows = _guarded(
                    reader.messages(connections=conns),
                    lambda n, err: f"{self.path}: corrupt MCAP chunk after {n} messages: {_describe(err)}",
                )
                seen: Counter[int] = Counter()
                for conn, log_time, data in rows:
                    seen[conn.id] += 1
                    yield self._channels[conn.id], log_time, data
            finally:
                reader.close()
            # rosbags keeps a chunk's messages within the chunk's indexed time range: any left out is an error
            missing = {
                self._channels[c.id].topic: self._counts[c.id] - seen[c.id]
                for c in conns
                if seen[c.id] != self._counts[c.id]
            }
            if missing:
                msg = f"{self.path}: messages outside their chunk's indexed time range were not read: {missing}"
                raise LogReadError(msg)
            return
        it = _guarded(
            self._reader.iter_messages(topics=sorted(topics), log_time_order=True),
            lambda n, err: f"{self.path}: corrupt MCAP chunk after {n} messages: {_describe(err)}",
        )
        for _, ch, record in it:
            yield ch, record.log_time, record.data

    def _indexed_reader(self, topics: set[str]) -> tuple[RosbagsMcapReader, list[Any]] | None:
        """The MCAP storage reader of rosbags for ``topics``, where it yields exactly what ``mcap``'s reader would.

        rosbags reads a chunk's records without building an object per record and skips the
        channels not asked for (measured: the reading topics of the 300 s street in 0.63 s
        against 2.2 s for ``mcap``'s ``iter_messages``). Its order is ``mcap``'s: log time,
        then position in the file. It finds a channel's messages through the chunks' message
        indexes, which the MCAP format makes optional, so it is used only when the indexes
        account for every message the verified summary counts on each wanted channel (and
        the file has the ``ros2`` profile and schema encodings rosbags reads); otherwise, or if
        rosbags cannot open the file, ``None`` (the ``mcap`` reader is used).
        """
        wanted = {cid for cid, ch in self._channels.items() if ch.topic in topics}
        if self._header_profile != "ros2" or any(
            self._schemas[ch.schema_id].encoding not in ("ros2msg", "ros2idl")
            for cid, ch in self._channels.items()
            if ch.schema_id in self._schemas
        ):
            return None
        reader = RosbagsMcapReader(self.path)
        try:
            reader.open()
            indexed: Counter[int] = Counter()
            for chunk in reader.chunks:
                indexed.update(chunk.channel_count)
            conns = [c for c in reader.connections if c.id in wanted]
            usable = (
                {c.id for c in conns} == wanted
                and all(indexed[cid] == self._counts.get(cid, 0) for cid in wanted)
                and all(c.topic == self._channels[c.id].topic for c in conns)
            )
        except Exception:  # any failure to open means: read with mcap instead
            usable = False
            conns = []
        if not usable:
            if reader.bio is not None:
                reader.close()
            return None
        return reader, conns

    def _messages(self, topics: set[str]) -> Iterator[Message]:
        counts: Counter[str] = Counter()
        for ch, log_time, data in self._raw(topics):
            index = counts[ch.topic]
            counts[ch.topic] += 1
            store, name, ros1 = self._decoders[ch.id]
            try:
                obj = store.deserialize_ros1(data, name) if ros1 else store.deserialize_cdr(data, name)
            except Exception as err:
                msg = f"{self.path}: topic {ch.topic!r} message {index}: cannot deserialise {name}: {_describe(err)}"
                raise LogReadError(msg) from err
            yield Message(ch.topic, name, int(log_time), index, obj)

    def close(self) -> None:
        self._stream.close()


# ---------------------------------------------------------------------------------------


def _guarded(items: Iterator[T], failure: Callable[[int, Exception], str]) -> Iterator[T]:
    """Yield from a third-party iterator; its exception becomes one LogReadError saying how far it got."""
    n = 0
    while True:
        try:
            item = next(items)
        except StopIteration:
            return
        except Exception as err:  # any reader error is wrapped once, here at the I/O boundary
            raise LogReadError(failure(n, err)) from err
        n += 1
        yield item


def _describe(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    return f"{type(err).__name__}: {text[0]}" if text else type(err).__name__


def _count_ros2_storage(
    path: Path, fmt: FormatName, store: Typestore
) -> tuple[dict[str, int], int | None, int | None, Findings] | None:
    """``(counts per topic, first, last log time, findings)`` of a ROS 2 bag's storage files.

    ``None`` for compressed storage, which is not counted. sqlite3: one ``COUNT`` query per
    file; mcap: each file's summary, CRC-checked by :class:`_McapSource` (a cut file is counted up to the cut).

    Raises:
        LogReadError: naming the storage file that cannot be counted.
    """
    meta = path / "metadata.yaml"
    try:
        info = yaml.safe_load(meta.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
        compressed = str(info.get("compression_mode") or "").lower() not in ("", "none")
        files = [path / PurePath(str(x)).name for x in info["relative_file_paths"]]
    except Exception as err:
        msg = f"{meta}: not a readable ROS 2 bag metadata file: {_describe(err)}"
        raise LogReadError(msg) from err
    if compressed:
        return None
    counts: Counter[str] = Counter()
    stamps: list[int] = []
    found = Findings()
    for file in files:
        if fmt == "ros2-mcap":
            with _McapSource(file, store, recover=True) as src:  # a cut storage file is counted to the cut
                counts.update({t.name: t.count for t in src.topics})
                stamps += [v for v in (src.start_ns, src.end_ns) if v is not None]
                found.extend(src.findings)
            continue
        query = (
            "SELECT t.name, COUNT(m.id), MIN(m.timestamp), MAX(m.timestamp) "
            "FROM topics t LEFT JOIN messages m ON m.topic_id = t.id GROUP BY t.name"
        )
        try:
            con = sqlite3.connect(f"{file.resolve().as_uri()}?mode=ro", uri=True)
            try:
                rows = con.execute(query).fetchall()
            finally:
                con.close()
        except sqlite3.Error as err:
            msg = f"{file}: cannot count the messages of the ROS 2 bag: {_describe(err)}"
            raise LogReadError(msg) from err
        for name, n, lo, hi in rows:
            counts[str(name)] += int(n)
            stamps += [int(v) for v in (lo, hi) if v is not None]
    return dict(counts), (min(stamps) if stamps else None), (max(stamps) if stamps else None), found


def detect_format(path: Path | str) -> FormatName:
    """Which container ``path`` is, from its magic bytes (files) or ``metadata.yaml`` (folders).

    Raises:
        LogReadError: for a missing path, an empty file, or something that is not a log.
    """
    p = Path(path)
    if not p.exists():
        msg = f"{p}: no such file or folder"
        raise LogReadError(msg)
    if p.is_dir():
        meta = p / "metadata.yaml"
        if not meta.is_file():
            msg = f"{p}: folder is not a ROS 2 bag (no metadata.yaml)"
            raise LogReadError(msg)
        try:
            doc = yaml.safe_load(meta.read_text(encoding="utf-8"))
            storage = str(doc["rosbag2_bagfile_information"]["storage_identifier"])
        except Exception as err:
            msg = f"{meta}: not a readable ROS 2 bag metadata file: {_describe(err)}"
            raise LogReadError(msg) from err
        if storage == "sqlite3":
            return "ros2-sqlite3"
        if storage == "mcap":
            return "ros2-mcap"
        msg = f"{meta}: storage_identifier {storage!r} is not supported (expected 'sqlite3' or 'mcap')"
        raise LogReadError(msg)
    with p.open("rb") as f:
        head = f.read(16)
    if not head:
        msg = f"{p}: empty file, not a log"
        raise LogReadError(msg)
    if head.startswith(MCAP_MAGIC):
        return "mcap"
    if head.startswith(ROS1_MAGIC):
        if p.suffix != ".bag":
            msg = f"{p}: a ROS 1 bag must be named *.bag to be read"
            raise LogReadError(msg)
        return "ros1"
    msg = f"{p}: not a log (expected an MCAP file, a ROS 1 .bag or a ROS 2 bag folder; starts with {head[:8]!r})"
    raise LogReadError(msg)


def open_log(path: Path | str, *, default_typestore: Typestore | None = None, recover: bool = False) -> LogSource:
    """Open a log for streaming.

    Args:
        path: an ``.mcap`` file, a ROS 1 ``.bag`` file or a ROS 2 bag folder.
        default_typestore: types used when the log carries no definitions; defaults to
            :func:`fencesctl.io.schemas.typestore` (ROS 2 Humble + ``fencesctl_msgs``).
        recover: read a truncated MCAP file linearly up to the cut instead of failing.

    Returns:
        An open :class:`LogSource` (a context manager that closes it).

    Raises:
        LogReadError: naming the file and the problem, for a missing path, a file that is no
            log, or a truncated or corrupt log.
    """
    p = Path(path)
    fmt = detect_format(p)
    store = default_typestore if default_typestore is not None else typestore()
    if fmt == "mcap":
        return _McapSource(p, store, recover=recover)
    return _BagSource(p, fmt, store)
