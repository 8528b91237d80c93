"""PoseResolver.sensor_and_base_poses_of_frames equals sensor_and_base_poses frame by frame."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fencesctl.io.decode import iter_readings
from fencesctl.io.pose_source import read_pose_data, resolver_from_data
from fencesctl.io.reader import open_log
from fencesctl.pipeline.config import load_config

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"


@pytest.mark.parametrize("log", ["street.mcap", "car_park.bag", "indoor"])
def test_rows_equal_the_per_frame_lookup(log: str) -> None:
    config = load_config(None)
    with open_log(SAMPLES / log) as source:
        data = read_pose_data(source, config.pose)
        resolver = resolver_from_data(source, data, config.pose)
        assert resolver is not None
        readings = list(iter_readings(source))[:600]
    frames = [r.frame_id for r in readings]
    stamps = np.array([r.stamp_ns for r in readings], dtype=np.int64)
    stamps[::7] += 10**12  # some stamps far after the log: rows without a pose
    poses, base, valid, status = resolver.sensor_and_base_poses_of_frames(frames, stamps)
    assert valid.any()
    assert not valid.all()
    for frame in sorted(set(frames)):
        rows = np.array([i for i, f in enumerate(frames) if f == frame])
        want = resolver.sensor_and_base_poses(frame, stamps[rows])
        for got_a, want_a in zip((poses[rows], base[rows], valid[rows], status[rows]), want, strict=True):
            assert np.array_equal(got_a, np.asarray(want_a), equal_nan=got_a.dtype.kind == "f")
