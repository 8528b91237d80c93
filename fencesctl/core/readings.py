"""Typed sensor readings: what the decoders produce and the sensor models consume.

Readings hold arrays, never per-beam objects. Classification of LiDAR ranges follows
REP-117: ``+inf`` and values above ``range_max`` mean *no return* (nothing reflected within
range); ``NaN``, ``-inf``, ``0`` and values below ``range_min`` are *invalid* (the beam says
nothing about the world).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numpy.typing import NDArray

from fencesctl.core.errors import ReadingError


class BeamStatus(IntEnum):
    """Per-beam classification of a LiDAR range."""

    HIT = 0
    NO_RETURN = 1
    INVALID = 2


_FEW_ECHOES = 16
"""Up to this many echoes, finiteness is checked on Python floats (faster than numpy's calls on a tiny array)."""


def _where(topic: str, index: int) -> str:
    return f"topic {topic!r} message {index}" if topic else f"message {index}"


@dataclass(frozen=True, eq=False)
class LaserScanReading:
    """One planar LiDAR scan in its sensor frame (``sensor_msgs/LaserScan``).

    Beam ``i`` points at ``angle_min_rad + i * angle_increment_rad`` (counter-clockwise from
    +x of ``frame_id``) and measured ``ranges_m[i]``.
    """

    stamp_ns: int
    frame_id: str
    angle_min_rad: float
    angle_increment_rad: float
    range_min_m: float
    range_max_m: float
    ranges_m: NDArray[np.float64]
    topic: str = ""
    index: int = 0

    def __post_init__(self) -> None:
        where = _where(self.topic, self.index)
        r = np.asarray(self.ranges_m, dtype=np.float64).reshape(-1)
        r.setflags(write=False)
        object.__setattr__(self, "ranges_m", r)
        for name in ("angle_min_rad", "angle_increment_rad", "range_min_m", "range_max_m"):
            if not math.isfinite(getattr(self, name)):
                msg = f"{where}: field {name!r} is {getattr(self, name)!r}, expected a finite number"
                raise ReadingError(msg)
        if r.size > 1 and self.angle_increment_rad == 0.0:
            msg = f"{where}: field 'angle_increment' is 0 for a scan of {r.size} beams"
            raise ReadingError(msg)
        if r.size > 1 and abs(self.angle_increment_rad) * (r.size - 1) > 2 * math.pi + 1e-6:
            msg = f"{where}: field 'angle_increment' {self.angle_increment_rad} spans more than 360 deg over {r.size} beams"
            raise ReadingError(msg)
        if not (self.range_max_m > 0 and self.range_min_m >= 0 and self.range_max_m > self.range_min_m):
            msg = f"{where}: fields 'range_min'/'range_max' are {self.range_min_m}/{self.range_max_m}, expected 0 <= min < max"
            raise ReadingError(msg)

    @property
    def n_beams(self) -> int:
        """Number of beams."""
        return int(self.ranges_m.size)

    @property
    def angles_rad(self) -> NDArray[np.float64]:
        """``(n,)`` beam angles in the sensor frame, radians."""
        return self.angle_min_rad + self.angle_increment_rad * np.arange(self.n_beams, dtype=np.float64)

    @property
    def status(self) -> NDArray[np.int8]:
        """``(n,)`` :class:`BeamStatus` code of each beam."""
        r = self.ranges_m
        out = np.full(r.shape, BeamStatus.INVALID, dtype=np.int8)
        with np.errstate(invalid="ignore"):
            hit = np.isfinite(r) & (r >= self.range_min_m) & (r <= self.range_max_m) & (r > 0)
            no_return = (r == np.inf) | (np.isfinite(r) & (r > self.range_max_m))
        out[hit] = BeamStatus.HIT
        out[no_return] = BeamStatus.NO_RETURN
        return out


@dataclass(frozen=True, eq=False)
class UltrasonicReading:
    """One ultrasonic measurement with zero or more echoes, in its sensor frame.

    The sensor looks along +x of ``frame_id``. ``echoes_m`` are the distances of the echoes,
    ascending; an empty array means no echo (free up to the field-of-view boundary).
    ``field_of_view_rad`` is the full opening angle reported by the sensor (``sensor_msgs/Range``);
    the sensor model may use its own acoustics instead.
    """

    stamp_ns: int
    frame_id: str
    field_of_view_rad: float
    min_range_m: float
    max_range_m: float
    echoes_m: NDArray[np.float64]
    topic: str = ""
    index: int = 0

    def __post_init__(self) -> None:
        # one reading per message and a handful of echoes (36,000 readings on a 300 s street):
        # checks on plain floats, the message text (naming topic and message) only on failure
        e = self.echoes_m
        if not (isinstance(e, np.ndarray) and e.ndim == 1 and e.dtype == np.float64):
            e = np.asarray(e, dtype=np.float64).reshape(-1)
        e = np.sort(e)  # a copy: the caller's array is neither reordered nor made read-only
        finite = all(map(math.isfinite, e.tolist())) if e.size <= _FEW_ECHOES else bool(np.isfinite(e).all())
        if not finite:
            where = _where(self.topic, self.index)
            msg = f"{where}: field 'ranges' holds non-finite echoes {e[~np.isfinite(e)].tolist()}"
            raise ReadingError(msg)
        e.setflags(write=False)
        object.__setattr__(self, "echoes_m", e)
        hi, lo, fov = self.max_range_m, self.min_range_m, self.field_of_view_rad
        if math.isfinite(hi) and hi > 0 and math.isfinite(lo) and 0 <= lo < hi and math.isfinite(fov) and fov >= 0:
            return
        where = _where(self.topic, self.index)
        if not (math.isfinite(hi) and hi > 0):
            msg = f"{where}: field 'max_range' is {hi!r}, expected finite > 0"
            raise ReadingError(msg)
        if not (math.isfinite(lo) and 0 <= lo < hi):
            msg = f"{where}: field 'min_range' is {lo!r}, expected 0 <= min_range < max_range"
            raise ReadingError(msg)
        msg = f"{where}: field 'field_of_view' is {fov!r}, expected finite >= 0"
        raise ReadingError(msg)


@dataclass(frozen=True)
class StampedPose:
    """A planar pose of ``child_frame`` in ``frame_id`` at ``stamp_ns``."""

    stamp_ns: int
    frame_id: str
    child_frame_id: str
    x_m: float
    y_m: float
    yaw_rad: float
