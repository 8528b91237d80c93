"""``fencesctl_msgs/msg/Fences`` as CDR bytes straight from a set's columns.

The Fences message is a header, two strings, one int64 and eleven arrays of fixed-size
numbers (``schemas/fencesctl_msgs/msg/Fences.msg``), so its CDR encoding (little-endian,
XCDR1 as ROS 2 writes it) is fixed by the schema: each array is a ``uint32`` length aligned
to 4 followed by its elements aligned to their size, each string a ``uint32`` length
(terminating NUL included), its UTF-8 bytes and the NUL. Building it from the columns needs
one ``tobytes`` per column instead of a rosbags message object per set and rosbags' generic
serialiser; the bytes equal ``typestore().serialize_cdr`` of the same message (tested on
every set of the sample logs, on hand-built sets and on Hypothesis sets).
"""

from __future__ import annotations

import struct
import sys
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fencesctl.core.errors import OutputError
from fencesctl.core.fences import Fences

__all__ = ["fences_cdr", "ros_time"]

_NS = 1_000_000_000
_HEADER = b"\x00\x01\x00\x00"  # CDR_LE encapsulation
_ZEROS = bytes(8)
_U32 = struct.Struct("<I")
_TIME = struct.Struct("<iI")
_I64 = struct.Struct("<q")
_NATIVE_LE = sys.byteorder == "little"


class _Buffer:
    """CDR pieces and the position after them (alignment counts from the end of the encapsulation header)."""

    __slots__ = ("parts", "pos")

    def __init__(self) -> None:
        self.parts: list[bytes] = [_HEADER]
        self.pos = 0

    def align(self, size: int) -> None:
        pad = -self.pos % size
        if pad:
            self.parts.append(_ZEROS[:pad])
            self.pos += pad

    def raw(self, data: bytes) -> None:
        self.parts.append(data)
        self.pos += len(data)

    def string(self, text: str) -> None:
        data = text.encode() + b"\x00"
        self.align(4)
        self.raw(_U32.pack(len(data)))
        self.raw(data)

    def array(self, values: NDArray[Any], size: int) -> None:
        """A sequence of ``size``-byte numbers (the Fences columns' dtypes: float64, int64, int8 codes)."""
        n = values.size
        pad = -self.pos % 4
        self.parts.append(_ZEROS[:pad] + _U32.pack(n) if pad else _U32.pack(n))
        self.pos += pad + 4
        if n:  # an empty sequence has no elements to align
            self.align(size)
            data = values.tobytes() if _NATIVE_LE else values.astype(values.dtype.newbyteorder("<")).tobytes()
            self.parts.append(data)
            self.pos += n * size


def ros_time(stamp_ns: int, what: str) -> tuple[int, int]:
    """``(sec, nanosec)`` of a ``builtin_interfaces/Time`` for ``stamp_ns``.

    Raises:
        OutputError: naming ``what``, for a negative stamp or one beyond int32 seconds.
    """
    if stamp_ns < 0:
        msg = f"{what}: stamp_ns {stamp_ns} is negative; MCAP log times are unsigned"
        raise OutputError(msg)
    sec, nanosec = divmod(int(stamp_ns), _NS)
    if sec >= 2**31:
        msg = f"{what}: stamp_ns {stamp_ns} does not fit a ROS builtin_interfaces/Time (int32 seconds)"
        raise OutputError(msg)
    return sec, nanosec


def fences_cdr(fences: Fences, set_id: int) -> bytes:
    """The CDR payload of ``fences`` as a ``fencesctl_msgs/msg/Fences`` message with ``set_id``.

    Raises:
        OutputError: for a stamp that is negative or beyond the ROS time range (int32 seconds).
    """
    b = _Buffer()
    b.raw(_TIME.pack(*ros_time(fences.stamp_ns, f"Fences (source {fences.source!r})")))
    b.string(fences.frame_id)
    b.string(fences.source)
    view = fences.viewpoint
    b.array(np.asarray(view if view is not None else (), dtype=np.float64), 8)
    b.align(8)
    b.raw(_I64.pack(int(set_id)))
    coords = (
        fences.coords
    )  # float64 and int64 columns as they are; the int8 codes are 0..2, so their bytes are the uint8 fields'
    b.array(coords[:, 0], 8)
    b.array(coords[:, 1], 8)
    b.array(fences.sigma_m, 8)
    b.array(fences.existence, 8)
    b.array(fences.label, 1)
    b.array(fences.offsets, 8)
    b.array(fences.kind, 1)
    b.array(fences.contour_class, 1)
    b.array(fences.contour_id, 8)
    b.array(fences.parent_id, 8)
    return b"".join(b.parts)
