"""The pose source checks what a log claims (issue 17): quaternions (item 3), TF loops (4), pose stamps (5), NaN odometry (6)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from fencesctl.io.pose_source import PoseConfig, no_poses_note, read_pose_data, resolver_from_data
from fencesctl.io.reader import open_log
from fencesctl.io.schemas import typestore
from fencesctl.testing_logs import (
    LASER_SCAN,
    ODOMETRY,
    TF_MESSAGE,
    Entry,
    header,
    laser_scan,
    odometry,
    tf_message,
    write_log,
)

S = 1_000_000_000
T0 = 1_000 * S


def _t(name: str) -> Any:
    return typestore().types[name]


def quaternion(x: float, y: float, z: float, w: float) -> Any:
    return _t("geometry_msgs/msg/Quaternion")(x=x, y=y, z=z, w=w)


def odom_with(stamp_ns: int, q: Any, x_m: float = 0.0) -> Any:
    """An odometry message whose orientation is the quaternion ``q`` as given (not built from a yaw)."""
    msg = odometry(stamp_ns, x_m, 0.0, 0.0)
    msg.pose.pose.orientation = q
    return msg


def tf_with(stamp_ns: int, parent: str, child: str, q: Any, x_m: float = 0.0) -> Any:
    msg = tf_message([(stamp_ns, parent, child, x_m, 0.0, 0.0)])
    msg.transforms[0].transform.rotation = q
    return msg


def read(path: Path, config: PoseConfig | None = None) -> Any:
    with open_log(path) as log:
        data = read_pose_data(log, config)
        return data, resolver_from_data(log, data, config)


def kinds(data: Any) -> dict[tuple[str, str], tuple[int, int | None]]:
    return {(f.kind, f.topic): (f.count, f.first_index) for f in data.findings}


# -- item 3: quaternions ------------------------------------------------------------------


def test_odometry_quaternions_not_of_unit_length_are_skipped_and_counted(tmp_path: Path) -> None:
    q_ok = quaternion(0, 0, math.sin(0.25), math.cos(0.25))  # yaw 0.5
    s = 1.004  # |q|^2 = 1.008: within tf2's tolerance, normalised
    q_near = quaternion(0, 0, 0.6 * s, 0.8 * s)
    out: list[Entry] = [
        ("/odom", ODOMETRY, T0, odom_with(T0, q_ok)),
        ("/odom", ODOMETRY, T0 + S, odom_with(T0 + S, quaternion(0, 0, 3, 4), 1.0)),  # |q| = 5: not a rotation
        ("/odom", ODOMETRY, T0 + 2 * S, odom_with(T0 + 2 * S, quaternion(0, 0, 0, 0), 2.0)),  # not the identity
        ("/odom", ODOMETRY, T0 + 3 * S, odom_with(T0 + 3 * S, q_near, 3.0)),
    ]
    data, resolver = read(write_log(tmp_path / "q.mcap", "mcap", out))
    track = data.tracks["/odom"][2]
    assert track.stamps_ns.tolist() == [T0, T0 + 3 * S]
    assert track.yaw_rad[0] == pytest.approx(0.5, abs=1e-12)
    # the near-unit quaternion is normalised: yaw of (0, 0, 0.6, 0.8) = 2 atan2(0.6, 0.8)
    assert track.yaw_rad[1] == pytest.approx(2 * math.atan2(0.6, 0.8), abs=1e-12)
    assert kinds(data)[("bad_quaternion", "/odom")] == (2, 1)
    assert data.rejected["/odom"] == 2
    assert resolver is not None
    assert resolver.source == "odom"


def test_tf_and_static_tf_quaternions_are_checked_alike(tmp_path: Path) -> None:
    out: list[Entry] = [
        # the only mount of the laser has a zero quaternion: no mount, rather than an identity one
        ("/tf_static", TF_MESSAGE, T0, tf_with(T0, "base_link", "laser", quaternion(0, 0, 0, 0), 0.5)),
    ]
    for i in range(4):
        t = T0 + i * S
        q = quaternion(0, 0, 3, 4) if i == 2 else quaternion(0, 0, 0, 1)
        out.append(("/tf", TF_MESSAGE, t, tf_with(t, "odom", "base_link", q, float(i))))
    data, resolver = read(write_log(tmp_path / "tf.mcap", "mcap", out))
    assert "laser" not in data.tree.static
    assert data.tree.dynamic["base_link"][1].stamps_ns.tolist() == [T0, T0 + S, T0 + 3 * S]
    found = kinds(data)
    assert found[("bad_quaternion", "/tf_static")] == (1, 0)
    assert found[("bad_quaternion", "/tf")] == (1, 2)
    assert resolver is not None
    _, valid, _ = resolver.sensor_poses("laser", [T0 + S])
    assert not valid[0]  # no mounting: the laser gets no pose instead of a wrong one


# -- item 4: TF loops -----------------------------------------------------------------------


def loop_log(tmp_path: Path, edges: int) -> Path:
    """odom -> base_link (dynamic, x = t), base_link -> laser (static), closed by a static edge seen later."""
    out: list[Entry] = [("/tf_static", TF_MESSAGE, T0, tf_message([(T0, "base_link", "laser", 0.5, 0.0, math.pi / 2)]))]
    closing = ("base_link", "odom") if edges == 2 else ("laser", "odom")
    out.append(("/tf_static", TF_MESSAGE, T0 + 1, tf_message([(T0 + 1, *closing, 3.0, 0.0, 0.0)])))
    for i in range(5):
        t = T0 + i * S
        out.append(("/tf", TF_MESSAGE, t, tf_message([(t, "odom", "base_link", float(i), 0.0, 0.0)])))
    return write_log(tmp_path / f"loop{edges}.mcap", "mcap", sorted(out, key=lambda e: e[2]))


@pytest.mark.parametrize("edges", [2, 3])
def test_tf_loop_is_reported_and_its_closing_edge_ignored(tmp_path: Path, edges: int) -> None:
    data, resolver = read(loop_log(tmp_path, edges))
    assert resolver is not None
    assert (resolver.source, resolver.fixed_frame, resolver.base_frame) == ("tf", "odom", "base_link")
    assert data.tree.parent("odom") is None
    loops = [f for f in data.findings if f.kind == "tf_loop"]
    assert len(loops) == 1
    assert loops[0].topic == "/tf_static"
    assert loops[0].first_index == 1
    closing = "base_link -> odom" if edges == 2 else "laser -> odom"
    assert f"edge {closing}" in loops[0].detail
    poses, valid, _ = resolver.sensor_poses("laser", [T0 + 2 * S])
    assert valid[0]
    np.testing.assert_allclose(poses[0], [2.5, 0.0, math.pi / 2], atol=1e-9)


def test_a_loop_of_dynamic_edges_drops_the_one_seen_last(tmp_path: Path) -> None:
    out: list[Entry] = []
    for i in range(3):
        t = T0 + i * S
        out.append(("/tf", TF_MESSAGE, t, tf_message([(t, "odom", "base_link", float(i), 0.0, 0.0)])))
        out.append(("/tf", TF_MESSAGE, t + 1, tf_message([(t + 1, "base_link", "odom", 0.0, 0.0, 0.0)])))
    data, _ = read(write_log(tmp_path / "dyn.mcap", "mcap", out))
    loops = [f for f in data.findings if f.kind == "tf_loop"]
    assert len(loops) == 1
    assert "edge base_link -> odom" in loops[0].detail
    assert loops[0].count == 3
    assert data.tree.parent("base_link") == "odom"
    assert data.tree.parent("odom") is None


# -- item 5: pose stamps going backwards or repeated ---------------------------------------


def test_pose_stamps_going_backwards_or_repeated_are_counted_with_the_first_message(tmp_path: Path) -> None:
    stamps = [0, 1, 2, 2, 1.5, 3]  # seconds; message 3 repeats 2 s, message 4 goes back
    out: list[Entry] = [
        ("/odom", ODOMETRY, T0 + i * S, odometry(T0 + round(s * S), float(s), 0.0, 0.0)) for i, s in enumerate(stamps)
    ]
    data, _ = read(write_log(tmp_path / "back.mcap", "mcap", out))
    track = data.tracks["/odom"][2]
    assert track.stamps_ns.tolist() == [T0 + round(s * S) for s in (0, 1, 1.5, 2, 3)]
    found = kinds(data)
    assert found[("pose_stamp_backwards", "/odom")] == (1, 4)
    assert found[("pose_stamp_duplicate", "/odom")] == (1, 2)  # of two samples at 2 s the last (message 3) is kept


# -- item 6: odometry that is all NaN / inf ------------------------------------------------


def test_all_nan_odometry_is_reported_as_invalid_poses_not_as_no_poses(tmp_path: Path) -> None:
    out: list[Entry] = []
    for i in range(6):
        t = T0 + i * S
        out.append(("/odom", ODOMETRY, t, odometry(t, math.nan if i % 2 else math.inf, 0.0, 0.0)))
        out.append(("/scan", LASER_SCAN, t + 1, laser_scan(t + 1, [1.0, 2.0])))
    data, resolver = read(write_log(tmp_path / "nan.mcap", "mcap", out))
    assert resolver is None
    assert kinds(data)[("invalid_pose", "/odom")] == (6, 0)
    note = no_poses_note(data)
    assert "all invalid" in note
    assert "/odom: 6" in note


def test_a_log_without_any_poses_still_says_so(tmp_path: Path) -> None:
    out: list[Entry] = [("/scan", LASER_SCAN, T0, laser_scan(T0, [1.0, 2.0]))]
    data, resolver = read(write_log(tmp_path / "none.mcap", "mcap", out))
    assert resolver is None
    assert not data.findings
    assert no_poses_note(data).startswith("the log has no poses")


def test_header_helper_is_the_one_the_logs_use() -> None:
    # guards the helpers above: odom_with keeps the header that odometry() builds
    msg = odom_with(T0 + 5, quaternion(0, 0, 0, 1))
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (header(T0 + 5, "odom").stamp.sec, 5)


def test_findings_name_the_sample_and_huge_finite_samples_are_kept(tmp_path: Path) -> None:
    # the finite check sums the six numbers first; 1e308 + 1e308 overflows although both are finite
    big = 1e308
    nan = float("nan")
    out: list[Entry] = [
        ("/tf_static", TF_MESSAGE, T0, tf_with(T0, "/base_link", "laser", quaternion(0, 0, 3, 4))),
        ("/tf", TF_MESSAGE, T0, tf_with(T0, "odom", "base_link", quaternion(0, 0, 0, 1), big)),
        ("/tf", TF_MESSAGE, T0 + S, tf_with(T0 + S, "odom", "base_link", quaternion(nan, 0, 0, 1), 1.0)),
        ("/odom", ODOMETRY, T0, odom_with(T0, quaternion(0, 0, 0, 1), big)),
        ("/odom", ODOMETRY, T0 + S, odom_with(T0 + S, quaternion(0, 0, 3, 4), 1.0)),
    ]
    out[3][3].pose.pose.position.y = big
    data, _ = read(write_log(tmp_path / "what.mcap", "mcap", out))
    assert data.tree.dynamic["base_link"][1].x_m.tolist() == [big]
    assert data.tracks["/odom"][2].x_m.tolist() == [big]
    assert data.tracks["/odom"][2].y_m.tolist() == [big]
    details = {(f.kind, f.topic): f.detail for f in data.findings}
    assert details[("bad_quaternion", "/tf_static")] == (
        "static transform base_link -> laser: quaternion (x, y, z, w) = (0.0, 0.0, 3.0, 4.0) has norm 5, not 1; "
        "the sample is skipped"
    )
    assert details[("invalid_pose", "/tf")] == (
        "transform odom -> base_link: position (1.0, 0.0) or orientation (nan, 0.0, 0.0, 1.0) is not finite; "
        "the sample is skipped"
    )
    assert details[("bad_quaternion", "/odom")].startswith("Odometry: quaternion (x, y, z, w) = (0.0, 0.0, 3.0, 4.0)")
