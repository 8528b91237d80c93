"""Fences in MCAP: the ``fencesctl_msgs/msg/Fences`` channels, optional Foxglove views, a grid channel.

Layout of the files written by :class:`FencesMcapWriter`. The ROS 2 channels go to the main
file (``fences.mcap``, profile ``ros2``); the Foxglove views (protobuf, built with the
``foxglove-sdk`` message types, see :mod:`fencesctl.io.foxglove`) go to a companion file
(``fences.foxglove.mcap``, no profile since none of its channels is ROS). They stay apart
because the main file must stay readable by every ROS tool: rosbags 0.11 fails to open an
MCAP file holding a protobuf schema (it decodes every schema as text: ``UnicodeDecodeError``),
as it did for JSON-schema channels, and ``mcap``'s ``iter_decoded_messages`` with only the
ROS 2 decoder stops at the first protobuf message (``DecoderNotFoundError``):

=====  =========================  ================================  ==============  =====
file   topic                      schema                            schema enc.     enc.
=====  =========================  ================================  ==============  =====
main   ``/fences/sensor/<src>``   ``fencesctl_msgs/msg/Fences``     ``ros2msg``     cdr
main   ``/fences/fused``          ``fencesctl_msgs/msg/Fences``     ``ros2msg``     cdr
main   ``/fences/grid``           ``nav_msgs/msg/OccupancyGrid``    ``ros2msg``     cdr
views  ``<fences topic>/scene``   ``foxglove.SceneUpdate``          ``protobuf``    protobuf
views  ``/fences/grid/foxglove``  ``foxglove.Grid``                 ``protobuf``    protobuf
views  ``/fences/tf``             ``foxglove.FrameTransforms``      ``protobuf``    protobuf
=====  =========================  ================================  ==============  =====

Log time and publish time of every message are its stamp (``Fences.stamp_ns``). Each file
is written to a temporary path beside the target and renamed when the ``with`` block ends
without error, so an error or Ctrl-C leaves neither a partial file nor the temporary one.
"""

from __future__ import annotations

import contextlib
import re
from collections.abc import Collection, Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np
from mcap.reader import make_reader
from mcap.writer import Writer
from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory
from numpy.typing import NDArray

from fencesctl.core.errors import FencesValidationError, LogReadError, OutputError
from fencesctl.core.fences import Fences
from fencesctl.core.grid import GridSpec
from fencesctl.core.readings import StampedPose
from fencesctl.io import foxglove
from fencesctl.io.atomic import atomic_path, join_writer_thread, unwind
from fencesctl.io.fences_cdr import fences_cdr, ros_time
from fencesctl.io.schemas import FENCES_MSGTYPE, typestore

__all__ = [
    "FOXGLOVE_GRID_TOPIC",
    "FUSED_SOURCE",
    "GRID_TOPIC",
    "OCCUPANCY_GRID_MSGTYPE",
    "TF_TOPIC",
    "FencesMcapWriter",
    "fences_topic",
    "foxglove_views_path",
    "occupancy_values",
    "read_fences_mcap",
    "scene_topic",
]

FUSED_SOURCE = "fused"
GRID_TOPIC = "/fences/grid"
FOXGLOVE_GRID_TOPIC = "/fences/grid/foxglove"
TF_TOPIC = "/fences/tf"
OCCUPANCY_GRID_MSGTYPE = "nav_msgs/msg/OccupancyGrid"
ROS2_PROFILE = "ros2"
"""MCAP profile of ``fences.mcap``: every channel is a ROS 2 message (``ros2msg`` schema, CDR)."""
VIEWS_PROFILE = ""
"""MCAP profile of the Foxglove views: none of the spec's well-known profiles fits their channels."""
_NS = 1_000_000_000
_TOPIC_UNSAFE = re.compile(r"[^A-Za-z0-9_]")


def fences_topic(source: str) -> str:
    """The MCAP topic of a source's Fences channel (the one place this rule lives).

    ``"fused"`` -> ``/fences/fused``; any other source ``s`` -> ``/fences/sensor/<s>``, where
    characters that are not allowed in a ROS topic name token (anything but letters, digits
    and ``_``) are replaced by ``_``. The exact source name is kept in the message's
    ``source`` field, which is what readers use.

    Raises:
        OutputError: for an empty source name.
    """
    if not source:
        msg = "Fences set without a source name cannot be given a topic"
        raise OutputError(msg)
    if source == FUSED_SOURCE:
        return "/fences/fused"
    return f"/fences/sensor/{_TOPIC_UNSAFE.sub('_', source)}"


def scene_topic(source: str) -> str:
    """Topic of the ``foxglove.SceneUpdate`` view of a source: ``fences_topic(source) + "/scene"``."""
    return fences_topic(source) + "/scene"


def occupancy_values(
    probability: NDArray[np.floating[Any]], observed: NDArray[np.bool_] | None = None
) -> NDArray[np.int8]:
    """ROS ``OccupancyGrid`` cell values: ``round(100 p)`` in ``0..100``, ``-1`` for unknown.

    A cell is unknown where ``p == 0.5`` exactly (the prior, never updated), where ``p`` is
    NaN, or where ``observed`` is False.

    Args:
        probability: ``(rows, cols)`` occupancy probability.
        observed: optional ``(rows, cols)`` mask of observed cells.
    """
    p = np.asarray(probability, dtype=np.float64)
    unknown = ~np.isfinite(p) | (p == 0.5)
    if observed is not None:
        unknown |= ~np.asarray(observed, dtype=bool)
    values = np.rint(np.clip(np.nan_to_num(p, nan=0.5), 0.0, 1.0) * 100.0).astype(np.int8)
    values[unknown] = -1
    return values


def _ros_time(stamp_ns: int, what: str) -> Any:
    sec, nanosec = ros_time(stamp_ns, what)
    return typestore().types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)


def _to_message(fences: Fences, set_id: int) -> Any:
    types = typestore().types
    header = types["std_msgs/msg/Header"](
        stamp=_ros_time(fences.stamp_ns, f"Fences (source {fences.source!r})"), frame_id=fences.frame_id
    )
    return types[FENCES_MSGTYPE](
        header=header,
        source=fences.source,
        viewpoint=np.asarray(fences.viewpoint if fences.viewpoint is not None else [], dtype=np.float64),
        set_id=set_id,
        x_m=np.ascontiguousarray(fences.coords[:, 0]),
        y_m=np.ascontiguousarray(fences.coords[:, 1]),
        sigma_m=fences.sigma_m,
        existence=fences.existence,
        label=fences.label.astype(np.uint8),
        contour_offsets=fences.offsets,
        kind=fences.kind.astype(np.uint8),
        contour_class=fences.contour_class.astype(np.uint8),
        contour_id=fences.contour_id,
        parent_id=fences.parent_id,
    )


def _codes(values: Any) -> NDArray[np.int8]:
    """A ``uint8[]`` field as int8 codes (rosbags gives an array, mcap_ros2 ``bytes``)."""
    if isinstance(values, bytes | bytearray):
        return np.frombuffer(values, dtype=np.uint8).astype(np.int8)
    return np.asarray(values).astype(np.int8)


def _from_message(msg: Any) -> Fences:
    stamp = msg.header.stamp
    return Fences(
        coords=np.column_stack([msg.x_m, msg.y_m]) if len(msg.x_m) else np.zeros((0, 2)),
        offsets=msg.contour_offsets,
        sigma_m=msg.sigma_m,
        existence=msg.existence,
        label=_codes(msg.label),
        kind=_codes(msg.kind),
        contour_class=_codes(msg.contour_class),
        contour_id=msg.contour_id,
        parent_id=msg.parent_id,
        stamp_ns=int(stamp.sec) * _NS + int(stamp.nanosec),
        frame_id=msg.header.frame_id,
        source=msg.source,
        viewpoint=_viewpoint(msg),
    )


def _viewpoint(msg: Any) -> tuple[float, float, float] | None:
    view = getattr(msg, "viewpoint", None)  # absent in files written before the field existed
    if view is None or len(view) != 3:
        return None
    return float(view[0]), float(view[1]), float(view[2])


class _McapFile:
    """One MCAP file being written: schemas and channels registered on first use.

    Messages are handed to the mcap writer in batches of :data:`_BATCH_MESSAGES` on one writer
    thread, in the order they were added, so that the chunks' zstd compression (which releases
    the GIL) runs beside the caller's next sets: the file is the one direct ``add_message``
    calls write, byte for byte. At most one batch is in flight; its error, if any, is raised
    by the next hand-over or by :meth:`finish`. Schemas and channels are registered only once
    the batch in flight is written (they are records of the same stream).

    A message may be added as the :class:`Fences` set it shows: its ``foxglove.SceneUpdate`` is
    encoded when its batch is handed over, with the batch's other sets in one
    :func:`foxglove.scene_updates` call (the same bytes as one :func:`foxglove.scene_update`
    per set, at the same place in the file).
    """

    def __init__(self, stream: IO[bytes], chunk_size: int, profile: str) -> None:
        self.writer = Writer(stream, chunk_size=chunk_size)
        self.writer.start(profile=profile, library="fencesctl")
        self._schemas: dict[tuple[str, str], int] = {}
        self._channels: dict[str, int] = {}
        self.messages = 0
        self._pending: list[tuple[int, int, bytes | Fences, int]] = []
        self._thread = ThreadPoolExecutor(max_workers=1, thread_name_prefix="fencesctl-mcap")
        self._in_flight: Future[None] | None = None

    def channel(self, topic: str, schema: str, encoding: str) -> int:
        if topic not in self._channels:
            self._drain()
            key = (schema, encoding)
            if key not in self._schemas:
                if encoding == "ros2msg":
                    text, _ = typestore().generate_msgdef(schema, ros_version=2)
                    data = text.encode()
                else:
                    encoding, data = foxglove.schema(schema)
                self._schemas[key] = self.writer.register_schema(name=schema, encoding=encoding, data=data)
            message_encoding = "cdr" if encoding == "ros2msg" else foxglove.ENCODING
            self._channels[topic] = self.writer.register_channel(
                topic=topic, message_encoding=message_encoding, schema_id=self._schemas[key]
            )
        return self._channels[topic]

    def add(self, channel_id: int, stamp_ns: int, data: bytes | Fences) -> None:
        self._pending.append((channel_id, stamp_ns, data, self.messages))
        self.messages += 1
        if len(self._pending) >= _BATCH_MESSAGES:
            self._hand_over()

    @staticmethod
    def _encoded(batch: list[tuple[int, int, bytes | Fences, int]]) -> list[tuple[int, int, bytes, int]]:
        """``batch`` with each set's scene update encoded, all sets of the batch in one call."""
        views = iter(foxglove.scene_updates([d for _, _, d, _ in batch if isinstance(d, Fences)]))
        return [(c, t, next(views) if isinstance(d, Fences) else d, q) for c, t, d, q in batch]

    def _write(self, batch: list[tuple[int, int, bytes, int]]) -> None:
        add = self.writer.add_message
        for channel_id, stamp_ns, data, sequence in batch:
            add(channel_id=channel_id, log_time=stamp_ns, publish_time=stamp_ns, data=data, sequence=sequence)

    def _wait(self) -> None:
        job, self._in_flight = self._in_flight, None
        if job is not None:
            job.result()

    def _hand_over(self) -> None:
        batch, self._pending = self._pending, []
        encoded = self._encoded(batch)  # on the caller's thread, while the previous batch is written
        self._wait()
        self._in_flight = self._thread.submit(self._write, encoded)

    def _drain(self) -> None:
        """Write every message added so far (the caller's thread waits)."""
        batch, self._pending = self._pending, []
        encoded = self._encoded(batch)
        self._wait()
        self._write(encoded)

    def finish(self) -> None:
        """Write what is pending and the summary; the file is complete."""
        self._drain()
        self.writer.finish()  # type: ignore[no-untyped-call]

    def close(self) -> None:
        """Join the writer thread, even when Ctrl-C or SIGTERM interrupts the wait (raised once it is done).

        Called on every exit, so that no batch is still being written into the stream when the
        caller closes it and removes the temporary file.
        """
        interrupted = join_writer_thread(self._thread)
        if interrupted is not None:
            raise interrupted


_BATCH_MESSAGES = 256
"""Messages per hand-over to an MCAP file's writer thread."""


def foxglove_views_path(path: Path | str) -> Path:
    """Where the Foxglove views of ``path`` go: ``fences.mcap`` -> ``fences.foxglove.mcap``."""
    path = Path(path)
    return path.with_name(f"{path.stem}.foxglove.mcap")


class FencesMcapWriter:
    """Write Fences sets, grids and poses into a new MCAP file, with optional Foxglove views.

    The main file holds only ROS 2 channels (``ros2msg`` schemas, CDR), so ROS tools, rosbags'
    ``AnyReader`` and the ``mcap_ros2`` decoder read all of it. The Foxglove views
    (protobuf channels, which rosbags cannot open) go to a companion file,
    :func:`foxglove_views_path` by default; open both files together in Foxglove. Use as a
    context manager; the files appear only when the block ends without error::

        with FencesMcapWriter(outdir / "fences.mcap") as out:
            for fences in sets:
                out.write(fences)

    Args:
        path: target file.
        foxglove: also write the Foxglove views: a ``foxglove.SceneUpdate`` per set on
            :func:`scene_topic`, a ``foxglove.Grid`` per grid and ``foxglove.FrameTransforms``.
        foxglove_path: file for the views (default :func:`foxglove_views_path` of ``path``).
        chunk_size: MCAP chunk size in bytes (zstd-compressed chunks).
    """

    def __init__(
        self,
        path: Path | str,
        *,
        foxglove: bool = True,
        foxglove_path: Path | str | None = None,
        chunk_size: int = 1 << 20,
    ) -> None:
        self.path = Path(path)
        self.foxglove_path = foxglove_views_path(self.path) if foxglove_path is None else Path(foxglove_path)
        self.foxglove = foxglove
        self._chunk_size = chunk_size
        self._stack: contextlib.ExitStack | None = None
        self._main: _McapFile | None = None
        self._views: _McapFile | None = None
        self.sets_written = 0

    @property
    def messages_written(self) -> int:
        """Messages written so far to the main file."""
        return 0 if self._main is None else self._main.messages

    # -- lifecycle --------------------------------------------------------------------------

    def _open(self, stack: contextlib.ExitStack, path: Path, profile: str) -> _McapFile:
        try:
            tmp = stack.enter_context(atomic_path(path))
            stream = stack.enter_context(tmp.open("wb"))
        except OSError as err:
            msg = f"{path}: cannot create MCAP output: {err}"
            raise OutputError(msg) from err
        return _McapFile(stream, self._chunk_size, profile)

    def __enter__(self) -> FencesMcapWriter:
        if self.foxglove and self.foxglove_path.resolve() == self.path.resolve():
            msg = f"{self.path}: the Foxglove views need a file of their own"
            raise OutputError(msg)
        stack = contextlib.ExitStack()
        try:
            self._main = self._open(stack, self.path, ROS2_PROFILE)
            # the views hold no ROS 2 channel, so they declare no profile (the MCAP spec's "")
            self._views = self._open(stack, self.foxglove_path, VIEWS_PROFILE) if self.foxglove else None
        except BaseException as err:
            unwind(stack, err)
            self._main = self._views = None
            raise
        self._stack = stack
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        stack, files = self._stack, [f for f in (self._main, self._views) if f is not None]
        self._stack = None
        self._main = self._views = None
        if stack is None:
            return
        try:
            if exc_type is None:
                for file in files:
                    file.finish()
        except BaseException as err:
            try:
                self._close_all(files)
            finally:
                stack.__exit__(type(err), err, err.__traceback__)
            raise
        try:
            self._close_all(files)
        finally:
            stack.__exit__(exc_type, exc, tb)

    @staticmethod
    def _close_all(files: list[_McapFile]) -> None:
        """Join every file's writer thread before the streams close; an interruption is raised after all joined."""
        interrupted: BaseException | None = None
        for file in files:
            try:
                file.close()
            except BaseException as err:
                interrupted = interrupted or err
        if interrupted is not None:
            raise interrupted

    def _require(self) -> _McapFile:
        if self._main is None:
            msg = f"{self.path}: FencesMcapWriter used outside its 'with' block"
            raise OutputError(msg)
        return self._main

    # -- messages -----------------------------------------------------------------------------

    def write(self, fences: Fences, *, view: bool = True, set_id: int | None = None) -> None:
        """Append one set on its source's channel (and its SceneUpdate view if ``foxglove`` and ``view``).

        ``set_id`` goes into the message's ``set_id`` field; by default the writer numbers
        the sets it is given ``0, 1, 2, ...`` (pass it to keep the MCAP and Parquet outputs
        of a run in agreement).

        Raises:
            OutputError: outside the ``with`` block, for an empty source or a stamp that is
                negative or beyond the ROS time range.
        """
        main = self._require()
        topic = fences_topic(fences.source)
        number = self.sets_written if set_id is None else int(set_id)
        data = fences_cdr(fences, number)  # equals typestore().serialize_cdr(_to_message(fences, number), ...)
        self.sets_written += 1
        main.add(main.channel(topic, FENCES_MSGTYPE, "ros2msg"), fences.stamp_ns, data)
        if self._views is not None and view:
            channel = self._views.channel(scene_topic(fences.source), foxglove.SCENE_UPDATE, foxglove.ENCODING)
            self._views.add(channel, fences.stamp_ns, fences)  # encoded with its batch (see _McapFile)

    def write_grid(
        self,
        probability: NDArray[np.floating[Any]],
        spec: GridSpec,
        *,
        stamp_ns: int,
        observed: NDArray[np.bool_] | None = None,
    ) -> None:
        """Append an occupancy grid: ``nav_msgs/msg/OccupancyGrid`` on :data:`GRID_TOPIC`.

        Cell values follow :func:`occupancy_values`. The map origin is the outer corner of
        cell ``[0, 0]`` and data are row-major with rows along +y, as ROS maps are (the
        resolution is stored as float32 there, as the message defines it). With Foxglove
        views on, a ``foxglove.Grid`` with the float32 probability (NaN = unknown) goes on
        :data:`FOXGLOVE_GRID_TOPIC` of the views file.

        Args:
            probability: ``(rows, cols)`` occupancy probability on ``spec``.
            spec: grid placement and frame.
            stamp_ns: log time, ns.
            observed: optional ``(rows, cols)`` mask; False cells are written as unknown.

        Raises:
            OutputError: if the array shapes do not match ``spec``.
        """
        main = self._require()
        p = np.asarray(probability)
        if p.shape != spec.shape or (observed is not None and np.shape(observed) != spec.shape):
            msg = (
                f"{self.path}: grid of shape {p.shape} (observed {None if observed is None else np.shape(observed)}) "
                f"does not match GridSpec {spec.shape}"
            )
            raise OutputError(msg)
        types = typestore().types
        stamp = _ros_time(stamp_ns, f"{self.path}: grid")
        pose = types["geometry_msgs/msg/Pose"](
            position=types["geometry_msgs/msg/Point"](x=spec.origin_x_m, y=spec.origin_y_m, z=0.0),
            orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        )
        message = types[OCCUPANCY_GRID_MSGTYPE](
            header=types["std_msgs/msg/Header"](stamp=stamp, frame_id=spec.frame_id),
            info=types["nav_msgs/msg/MapMetaData"](
                map_load_time=stamp, resolution=spec.resolution_m, width=spec.cols, height=spec.rows, origin=pose
            ),
            data=occupancy_values(p, observed).reshape(-1),
        )
        data = typestore().serialize_cdr(message, OCCUPANCY_GRID_MSGTYPE)
        main.add(main.channel(GRID_TOPIC, OCCUPANCY_GRID_MSGTYPE, "ros2msg"), stamp_ns, bytes(data))
        if self._views is not None:
            shown = np.asarray(p, dtype=np.float32).copy()
            if observed is not None:
                shown[~np.asarray(observed, dtype=bool)] = np.nan
            channel = self._views.channel(FOXGLOVE_GRID_TOPIC, foxglove.GRID, foxglove.ENCODING)
            self._views.add(channel, stamp_ns, foxglove.grid_message(shown, spec, stamp_ns=stamp_ns))

    def write_poses(self, poses: Iterable[StampedPose]) -> None:
        """Append each pose as a one-transform ``foxglove.FrameTransforms`` on :data:`TF_TOPIC` (views file).

        Does nothing when Foxglove views are off.

        Raises:
            OutputError: outside the ``with`` block or for a negative stamp.
        """
        self._require()
        if self._views is None:
            return
        channel = self._views.channel(TF_TOPIC, foxglove.FRAME_TRANSFORMS, foxglove.ENCODING)
        for pose in poses:
            ros_time(pose.stamp_ns, f"{self.foxglove_path}: pose of {pose.child_frame_id!r}")  # checked, not built
            self._views.add(channel, pose.stamp_ns, foxglove.frame_transforms([pose]))


def read_fences_mcap(path: Path | str, sources: Collection[str] | None = None) -> Iterator[Fences]:
    """Stream the Fences sets of an MCAP file in log-time order.

    Channels whose schema is not ``fencesctl_msgs/msg/Fences`` are skipped, so files from
    other tools (or the Foxglove views) are fine. A Fences channel whose definition differs from
    this version's (an older file, e.g. without ``set_id``) is decoded by the definition the
    file carries (``mcap_ros2``), so older outputs stay readable.

    Args:
        path: an ``.mcap`` file.
        sources: keep only sets whose ``source`` is in this collection (``None``: all).

    Yields:
        One :class:`Fences` per message.

    Raises:
        LogReadError: if the file cannot be opened, is not MCAP, is truncated or corrupt, or
            a message is not a valid Fences set (the message names file, topic and index).
    """
    path = Path(path)
    store = typestore()
    current = typestore().generate_msgdef(FENCES_MSGTYPE, ros_version=2)[0].encode()
    older: dict[int, Any] = {}  # schema id -> decoder of a Fences definition other than ours
    wanted = None if sources is None else set(sources)
    topics = None if wanted is None else sorted({fences_topic(s) for s in wanted if s})
    try:
        stream = path.open("rb")
    except OSError as err:
        msg = f"{path}: cannot open MCAP file: {err}"
        raise LogReadError(msg) from err
    index = -1
    topic = ""
    with stream:
        try:
            reader = make_reader(stream)
            for schema, channel, message in reader.iter_messages(topics=topics, log_time_order=True):
                index += 1
                topic = channel.topic
                if schema is None or schema.name != FENCES_MSGTYPE or channel.message_encoding != "cdr":
                    continue
                decoded: Any
                if schema.data == current:
                    decoded = store.deserialize_cdr(message.data, FENCES_MSGTYPE)
                else:  # a file of another fencesctl version: decode it by the definition it carries
                    if schema.id not in older:
                        older[schema.id] = Ros2DecoderFactory().decoder_for("cdr", schema)
                    decoded = older[schema.id](message.data)
                if wanted is not None and decoded.source not in wanted:
                    continue
                yield _from_message(decoded)
        except FencesValidationError as err:
            msg = f"{path}: topic {topic}, message {index}: not a valid Fences set: {err}"
            raise LogReadError(msg) from err
        except Exception as err:  # corrupt input raises McapError, struct, zstd, lz4, CDR errors: all wrapped here
            where = f"topic {topic}, message {index}" if index >= 0 else "header/summary"
            msg = f"{path}: cannot read MCAP ({where}): {type(err).__name__}: {err}"
            raise LogReadError(msg) from err
