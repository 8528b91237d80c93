"""Pose source from logs: TF chains, odometry, PoseStamped, automatic choice, skips with reasons."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from fencesctl.core.errors import LogReadError, PipelineConfigError
from fencesctl.core.poses import PoseStatus
from fencesctl.core.transforms import SE2
from fencesctl.io.pose_source import PoseConfig, load_pose_resolver, read_pose_data
from fencesctl.io.reader import open_log
from fencesctl.testing_logs import (
    LASER_SCAN,
    ODOMETRY,
    POSE_STAMPED,
    TF_MESSAGE,
    Entry,
    laser_scan,
    odometry,
    pose_stamped,
    tf_message,
    write_log,
)

S = 1_000_000_000
T0 = 1_000 * S


def tf_chain_log(tmp_path: Path, fmt: str = "mcap", name: str = "tf.mcap", slash: str = "") -> Path:
    """map -> odom (dynamic, fixed value), odom -> base_link (moving +x at 1 m/s), base_link -> laser (static)."""
    out: list[Entry] = [
        (
            "/tf_static",
            TF_MESSAGE,
            T0,
            tf_message([(T0, f"{slash}base_link", f"{slash}laser", 0.5, 0.0, math.pi)]),
        )
    ]
    for i in range(11):  # 0..10 s at 1 Hz
        t = T0 + i * S
        out.append(
            (
                "/tf",
                TF_MESSAGE,
                t,
                tf_message(
                    [
                        (t, f"{slash}map", f"{slash}odom", 10.0, 0.0, math.pi / 2),
                        (t, "odom", "base_link", float(i), 0.0, 0.0),
                    ]
                ),
            )
        )
    out.append(("/scan", LASER_SCAN, T0 + S, laser_scan(T0 + S, [1.0, 2.0])))
    return write_log(tmp_path / name, fmt, sorted(out, key=lambda e: e[2]))


@pytest.mark.parametrize(("fmt", "name"), [("mcap", "tf.mcap"), ("ros1", "tf.bag"), ("ros2", "tf_db")])
def test_tf_chain_auto(tmp_path: Path, fmt: str, name: str) -> None:
    path = tf_chain_log(tmp_path, fmt, name, slash="/" if fmt == "ros1" else "")
    with open_log(path) as log:
        resolver = load_pose_resolver(log, PoseConfig(max_gap_s=1.0))  # poses at 1 Hz
    assert resolver is not None
    assert (resolver.source, resolver.fixed_frame, resolver.base_frame) == ("tf", "map", "base_link")
    stamps = np.array([T0 + S // 2, T0 + 3 * S, T0 - 1, T0 + 11 * S])
    poses, valid, status = resolver.sensor_poses("laser", stamps)
    # at 0.5 s: laser at (0.5 + 0.5, 0, pi) in odom -> (10, 1.0, -pi/2) in map
    np.testing.assert_allclose(poses[0, :2], [10.0, 1.0], atol=1e-12)
    assert math.remainder(poses[0, 2] + math.pi / 2, 2 * math.pi) == pytest.approx(0, abs=1e-12)
    np.testing.assert_allclose(poses[1, :2], [10.0, 3.5], atol=1e-12)
    assert valid.tolist() == [True, True, False, False]
    assert status.tolist() == [PoseStatus.OK, PoseStatus.OK, PoseStatus.BEFORE_FIRST, PoseStatus.AFTER_LAST]
    d = resolver.describe()
    assert d["chain"] == ["map", "odom", "base_link"]
    assert d["mounts"]["laser"]["parent"] == "base_link"


def test_fixed_frame_can_be_chosen(tmp_path: Path) -> None:
    path = tf_chain_log(tmp_path)
    with open_log(path) as log:
        resolver = load_pose_resolver(log, PoseConfig(fixed_frame="odom", max_gap_s=1.0))
        assert resolver is not None
        poses, valid, _ = resolver.sensor_poses("laser", [T0 + 2 * S])
        np.testing.assert_allclose(poses[0], [2.5, 0.0, -math.pi], atol=1e-12)
        assert valid.all()
        with pytest.raises(PipelineConfigError, match="'tf' needs a time-varying TF chain"):
            load_pose_resolver(log, PoseConfig(source="tf", fixed_frame="laser"))


def odom_log(
    tmp_path: Path, stamps_s: list[float], name: str = "odom.mcap", *, extra: list[Entry] | None = None
) -> Path:
    out: list[Entry] = [("/tf_static", TF_MESSAGE, T0, tf_message([(T0, "base_link", "laser", 0.0, 1.0, 0.0)]))]
    for k, s in enumerate(stamps_s):
        t = T0 + round(s * S)
        out.append(("/odom", ODOMETRY, T0 + k, odometry(t, s, 0.0, 0.1 * s)))
    out += extra or []
    return write_log(tmp_path / name, "mcap", out)


def test_odometry_with_static_mount_and_gap_statuses(tmp_path: Path) -> None:
    path = odom_log(tmp_path, [0, 1, 2, 5, 6])
    with open_log(path) as log:
        resolver = load_pose_resolver(log, PoseConfig(max_gap_s=1.5))
    assert resolver is not None
    assert (resolver.source, resolver.fixed_frame, resolver.base_frame, resolver.topic) == (
        "odom",
        "odom",
        "base_link",
        "/odom",
    )
    q = np.array([T0 + S // 2, T0 + 3 * S, T0 - S, T0 + 7 * S, T0 + 5 * S])
    poses, valid, status = resolver.sensor_poses("laser", q)
    yaw = 0.05
    np.testing.assert_allclose(poses[0], [0.5 - math.sin(yaw), math.cos(yaw), yaw], atol=1e-12)
    assert status.tolist() == [
        PoseStatus.OK,
        PoseStatus.IN_GAP,
        PoseStatus.BEFORE_FIRST,
        PoseStatus.AFTER_LAST,
        PoseStatus.OK,
    ]
    assert valid.tolist() == [True, False, False, False, True]
    _, _, st_base = resolver.sensor_poses("base_link", q)
    np.testing.assert_array_equal(st_base, status)
    _, valid_unknown, st_unknown = resolver.sensor_poses("camera", q[:1])
    assert not valid_unknown.any()
    assert st_unknown.tolist() == [PoseStatus.NO_TRANSFORM]


def test_configured_mount_overrides_tf(tmp_path: Path) -> None:
    path = odom_log(tmp_path, [0, 1])
    cfg = PoseConfig(mounts={"camera": SE2(2.0, 0.0, 0.0), "laser": SE2(0.0, 0.0, math.pi / 2)})
    with open_log(path) as log:
        resolver = load_pose_resolver(log, cfg)
    assert resolver is not None
    poses, valid, _ = resolver.sensor_poses("camera", [T0])
    np.testing.assert_allclose(poses[0], [2.0, 0.0, 0.0])
    poses, valid, _ = resolver.sensor_poses("/laser", [T0])
    np.testing.assert_allclose(poses[0], [0.0, 0.0, math.pi / 2])
    assert valid.all()


def test_time_going_backwards_is_sorted_and_counted(tmp_path: Path) -> None:
    path = odom_log(tmp_path, [0, 2, 1, 3, 3])  # one step back, one duplicate stamp
    with open_log(path) as log:
        resolver = load_pose_resolver(log, PoseConfig(max_gap_s=1.0))
    assert resolver is not None
    d = resolver.describe()
    assert (d["poses"], d["backwards"], d["duplicates"]) == (4, 1, 1)
    poses, valid, _ = resolver.sensor_poses("base_link", [T0 + 3 * S // 2])
    assert valid.all()
    assert poses[0, 0] == pytest.approx(1.5)


def test_pose_stamped_source(tmp_path: Path) -> None:
    out: list[Entry] = [
        ("/pose", POSE_STAMPED, T0 + i * S, pose_stamped(T0 + i * S, 2.0 * i, 0.0, 0.0)) for i in range(3)
    ]
    path = write_log(tmp_path / "pose.mcap", "mcap", out)
    with open_log(path) as log:
        resolver = load_pose_resolver(log, PoseConfig(max_gap_s=1.0))
    assert resolver is not None
    assert (resolver.source, resolver.fixed_frame, resolver.base_frame) == ("pose", "map", "base_link")
    poses, valid, _ = resolver.sensor_poses("base_link", [T0 + S // 4])
    np.testing.assert_allclose(poses[0], [0.5, 0.0, 0.0])
    assert valid.all()


def test_no_poses_gives_none(tmp_path: Path) -> None:
    path = write_log(tmp_path / "scan.mcap", "mcap", [("/scan", LASER_SCAN, T0, laser_scan(T0, [1.0]))])
    with open_log(path) as log:
        assert load_pose_resolver(log) is None
        with pytest.raises(PipelineConfigError, match="no usable odom topic"):
            load_pose_resolver(log, PoseConfig(source="odom"))


def test_ambiguous_odometry_needs_a_topic(tmp_path: Path) -> None:
    extra: list[Entry] = [("/odom2", ODOMETRY, T0 + i, odometry(T0 + i * S, 5.0, 0.0, 0.0)) for i in range(2)]
    path = odom_log(tmp_path, [0, 1], extra=extra)
    with open_log(path) as log:
        with pytest.raises(PipelineConfigError, match=r"several nav_msgs/msg/Odometry topics \['/odom', '/odom2'\]"):
            load_pose_resolver(log)
        resolver = load_pose_resolver(log, PoseConfig(topic="/odom2"))
        assert resolver is not None
        assert resolver.topic == "/odom2"
        with pytest.raises(LogReadError, match="no topic '/nope'"):
            load_pose_resolver(log, PoseConfig(topic="/nope"))


def test_tf_is_preferred_and_edges_are_listed(tmp_path: Path) -> None:
    path = tf_chain_log(tmp_path)
    with open_log(path) as log:
        data = read_pose_data(log)
    edges = {(e.parent, e.child): (e.static, e.count) for e in data.edges}
    assert edges == {
        ("base_link", "laser"): (True, 1),
        ("map", "odom"): (False, 11),
        ("odom", "base_link"): (False, 11),
    }


def test_default_gap_limit_rejects_sparse_poses(tmp_path: Path) -> None:
    path = odom_log(tmp_path, [0, 1])
    with open_log(path) as log:
        resolver = load_pose_resolver(log)  # default max_gap_s 0.5 < 1 s between poses
    assert resolver is not None
    _, valid, status = resolver.sensor_poses("laser", [T0 + S // 2, T0 + S])
    assert valid.tolist() == [False, True]
    assert status[0] == PoseStatus.IN_GAP


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"source": "gps"}, r"pose\.source: 'gps'"),
        ({"max_gap_s": 0.0}, r"pose\.max_gap_s"),
        ({"max_gap_s": math.nan}, "max_gap_s"),
    ],
)
def test_bad_config(kwargs: dict[str, object], pattern: str) -> None:
    with pytest.raises(PipelineConfigError, match=pattern):
        PoseConfig(**kwargs)  # type: ignore[arg-type]
