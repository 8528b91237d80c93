"""Fixtures: a tiny synthetic log of a robot in a 10 m x 8 m room with a 360 deg LiDAR, odometry and TF."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from fencesctl.testing_logs import LASER_SCAN, ODOMETRY, TF_MESSAGE, laser_scan, odometry, tf_message

HALF_X = 5.0
HALF_Y = 4.0
N_BEAMS = 360


def room_ranges(x: float, y: float, yaw: float, angles: NDArray[np.float64]) -> NDArray[np.float64]:
    """Exact ranges from (x, y, yaw) to the walls of the axis-aligned room, per beam angle."""
    a = angles + yaw
    c, s = np.cos(a), np.sin(a)
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(c > 0, (HALF_X - x) / c, np.where(c < 0, (-HALF_X - x) / c, np.inf))
        ty = np.where(s > 0, (HALF_Y - y) / s, np.where(s < 0, (-HALF_Y - y) / s, np.inf))
    return np.minimum(tx, ty)


def write_room_log(
    path: Path, fmt: str = "mcap", *, n_scans: int = 20, span_rad: float = 2 * math.pi, pause_s: float = 0.0
) -> Path:
    """Robot drives along x from -2 to 2 m at 10 Hz; odometry at 20 Hz; base->laser static.

    ``span_rad`` < 2 pi makes a sector scanner looking along +x; ``pause_s`` keeps the robot
    standing at x = -2 m for that long before it drives (its scans repeat one view).
    """
    angle_min = -math.pi if span_rad >= 2 * math.pi else -span_rad / 2
    inc = span_rad / N_BEAMS if span_rad >= 2 * math.pi else span_rad / (N_BEAMS - 1)
    angles = angle_min + inc * np.arange(N_BEAMS, dtype=np.float64)
    entries = [("/tf_static", TF_MESSAGE, 0, tf_message([(0, "base_link", "laser", 0.0, 0.0, 0.0)]))]
    t0 = 1_000_000_000
    dur = n_scans * 100_000_000
    pause = round(pause_s * 1e9)

    def x_at(t: int) -> float:
        return -2.0 + 4.0 * min(max(t - t0 - pause, -100_000_000 if not pause else 0), dur) / dur

    for k in range(2 * n_scans + 3 + 2 * round(pause_s * 10)):
        t = t0 - 100_000_000 + k * 50_000_000
        x = x_at(t)
        entries.append(("/odom", ODOMETRY, t, odometry(t, x, 0.0, 0.0)))
        entries.append(("/tf", TF_MESSAGE, t, tf_message([(t, "odom", "base_link", x, 0.0, 0.0)])))
    for i in range(n_scans + round(pause_s * 10)):
        t = t0 + i * 100_000_000
        x = x_at(t)
        r = room_ranges(x, 0.0, 0.0, angles)
        msg = laser_scan(t, r, angle_min_rad=angle_min, angle_increment_rad=inc, range_max_m=20.0)
        entries.append(("/scan", LASER_SCAN, t + 1, msg))
    entries.sort(key=lambda e: e[2])
    from fencesctl.testing_logs import write_log

    return write_log(path, fmt, entries)


@pytest.fixture(scope="module")
def room(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The room log as an MCAP file."""
    return write_room_log(tmp_path_factory.mktemp("room") / "room.mcap")


@pytest.fixture(scope="module")
def room_half_size() -> tuple[float, float]:
    """Half the room's size along x and y, metres."""
    return HALF_X, HALF_Y
