"""``fencesctl simulate``: run a scenario and write a ROS log with its ground truth.

:func:`run_simulation` computes everything as arrays (true and dead-reckoned poses, LiDAR
scans, ultrasonic echoes, the ground truth) from the pure functions of
:mod:`fencesctl.simulation`; :func:`write_simulation` turns them into ROS 2 messages in
log-time order and writes them with :func:`fencesctl.io.logwriter.open_log_writer` (temp
file + rename). The same configuration and seed give the same messages; the MCAP and ROS 1
writers add no wall-clock time, so they give the same bytes.

Topics (stamps in int ns from ``start_ns``):

- ``/tf_static`` (``tf2_msgs/msg/TFMessage``): base_link -> every sensor frame, once at the start.
- ``/odom`` (``nav_msgs/msg/Odometry``, odom -> base_link) and ``/tf`` (the same transform), 50 Hz,
  dead-reckoned with the configured drift.
- ``/lidar_front/scan`` (``sensor_msgs/msg/LaserScan``, frame ``lidar_front``), 10 Hz.
- ``/ultrasonic/<name>/echoes`` (``fencesctl_msgs/msg/MultiEchoRange``) and, unless disabled,
  ``/ultrasonic/<name>/range`` (``sensor_msgs/msg/Range``, first echo or ``+inf``), 10 Hz each,
  the sensors of the ring firing in turn.
- ``/ground_truth`` (``fencesctl_msgs/msg/GroundTruth``), once, at the last stamp: obstacles,
  the observable free space (and its part where low objects are seen: the ultrasonic lobes),
  the parking gaps, the corridor along the driven path and the true trajectory, in ``odom`` of
  the *true* trajectory.

``SimulationConfig.sensors`` selects the sensor kinds (``lidar``, ``ultrasonic``); a kind left
out has no topics and no ``/tf_static`` entry, and the observable region is what the remaining
sensors see. The noise streams do not depend on the selection, so the readings of a kind are
the same with or without the other.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from fencesctl.core.errors import FencesValidationError
from fencesctl.core.truth import GroundTruth
from fencesctl.io.ground_truth import TRUTH_TOPIC, TrueTrajectory, ground_truth_to_message, stamp_msg
from fencesctl.io.logwriter import LogFormat, open_log_writer
from fencesctl.io.schemas import GROUND_TRUTH_MSGTYPE, MULTI_ECHO_MSGTYPE, typestore
from fencesctl.simulation.corridor import corridor
from fencesctl.simulation.parking import with_observed_fraction
from fencesctl.simulation.scenarios import Scenario, scenario
from fencesctl.simulation.sensors import (
    LidarScans,
    UltrasonicEchoes,
    UltrasonicSpec,
    lidar_fans,
    simulate_lidar,
    simulate_ultrasonic,
    ultrasonic_fans,
)
from fencesctl.simulation.vehicle import OdometryDrift, odometry
from fencesctl.simulation.world import World, ground_truth, observable_region

ODOM_TOPIC = "/odom"
TF_TOPIC = "/tf"
TF_STATIC_TOPIC = "/tf_static"
ODOM_FRAME = "odom"
BASE_FRAME = "base_link"
SENSOR_KINDS = ("lidar", "ultrasonic")
"""Sensor kinds a simulation can include (``SimulationConfig.sensors``)."""
DEFAULT_START_NS = 1_700_000_000_000_000_000
"""Stamp of the first message (2023-11-14T22:13:20Z): fixed, so logs are reproducible."""

ProgressFn = Callable[[str, int, int], None]
"""``progress(stage, done, total)``."""


@dataclass(frozen=True)
class SimulationConfig:
    """What to simulate.

    Args:
        scenario: scenario name (``street``, ``car_park``, ``indoor``).
        seed: seed of every noise source.
        duration_s: seconds to drive (closed paths loop); ``None`` = the scenario's default.
        lidar_beams: beams per LiDAR scan.
        drift: odometry drift on (the default small drift) or off (odometry = truth).
        publish_range: also publish ``sensor_msgs/msg/Range`` per ultrasonic sensor.
        odom_rate_hz: odometry and ``/tf`` rate.
        start_ns: stamp of the first message.
        truth_tolerance_m: simplification tolerance of the observable region.
        truth_trajectory_rate_hz: rate of the true trajectory stored with the truth.
        sensors: the sensor kinds to simulate, a non-empty subset of :data:`SENSOR_KINDS`.
        corridor_step_m: arc-length spacing of the corridor ground truth, metres.
        corridor_max_m: how far the corridor ground truth looks to each side, metres.
    """

    scenario: str = "street"
    seed: int = 0
    duration_s: float | None = None
    lidar_beams: int = 321
    drift: bool = True
    publish_range: bool = True
    odom_rate_hz: float = 50.0
    start_ns: int = DEFAULT_START_NS
    truth_tolerance_m: float = 0.02
    truth_trajectory_rate_hz: float = 10.0
    sensors: tuple[str, ...] = SENSOR_KINDS
    corridor_step_m: float = 0.5
    corridor_max_m: float = 20.0

    def __post_init__(self) -> None:
        kinds = tuple(dict.fromkeys(str(k).strip() for k in self.sensors))
        if not kinds or any(k not in SENSOR_KINDS for k in kinds):
            msg = f"sensors must be a non-empty list of {', '.join(SENSOR_KINDS)}, got {','.join(self.sensors)!r}"
            raise FencesValidationError(msg)
        object.__setattr__(self, "sensors", tuple(k for k in SENSOR_KINDS if k in kinds))
        if self.duration_s is not None and not (math.isfinite(self.duration_s) and 0 < self.duration_s <= 3600):
            msg = f"duration must be in (0, 3600] seconds, got {self.duration_s!r}"
            raise FencesValidationError(msg)
        if not 2 <= self.lidar_beams <= 10_000:
            msg = f"lidar beams must be in [2, 10000], got {self.lidar_beams!r}"
            raise FencesValidationError(msg)
        if self.seed < 0:
            msg = f"seed must be >= 0, got {self.seed!r}"
            raise FencesValidationError(msg)
        if not (
            self.odom_rate_hz > 0
            and self.truth_trajectory_rate_hz > 0
            and self.truth_tolerance_m >= 0
            and self.corridor_step_m > 0
            and self.corridor_max_m > 0
        ):
            msg = f"bad rates or tolerance in {self!r}"
            raise FencesValidationError(msg)


@dataclass(frozen=True, eq=False)
class UltrasonicStream:
    """One ultrasonic sensor's readings: ``(n,)`` stamps and the echoes."""

    spec: UltrasonicSpec
    stamps_ns: NDArray[np.int64]
    readings: UltrasonicEchoes


@dataclass(frozen=True, eq=False)
class SimulatedDrive:
    """Everything a simulation produced, as arrays (all poses in ``odom``)."""

    config: SimulationConfig
    scenario: Scenario
    world: World
    odom_stamps_ns: NDArray[np.int64]
    true_poses: NDArray[np.float64]
    odom_poses: NDArray[np.float64]
    odom_velocities: NDArray[np.float64]
    lidar_stamps_ns: NDArray[np.int64]
    lidar: LidarScans
    ultrasonics: tuple[UltrasonicStream, ...]
    truth: GroundTruth
    trajectory: TrueTrajectory


@dataclass(frozen=True)
class SimulationSummary:
    """What was written."""

    path: str
    format: str
    scenario: str
    seed: int
    duration_s: float
    bytes: int
    messages: int
    topics: dict[str, int] = field(default_factory=dict)
    sensors: tuple[str, ...] = SENSOR_KINDS
    parking_gaps: int = 0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        return {
            "path": self.path,
            "format": self.format,
            "scenario": self.scenario,
            "seed": self.seed,
            "duration_s": self.duration_s,
            "bytes": self.bytes,
            "messages": self.messages,
            "topics": dict(self.topics),
            "sensors": list(self.sensors),
            "parking_gaps": self.parking_gaps,
        }


def _stamps(start_ns: int, phase_ns: int, period_ns: int, duration_ns: int) -> NDArray[np.int64]:
    n = (duration_ns - phase_ns) // period_ns + 1 if duration_ns >= phase_ns else 0
    return np.asarray(start_ns + phase_ns + period_ns * np.arange(n, dtype=np.int64), dtype=np.int64)


def run_simulation(config: SimulationConfig, progress: ProgressFn | None = None) -> SimulatedDrive:
    """Simulate ``config`` (pure computation, no files).

    Raises:
        FencesValidationError: for an unknown scenario or bad parameters.
    """
    scen = scenario(config.scenario, lidar_beams=config.lidar_beams)
    world, drive = scen.in_odom()
    duration_s = config.duration_s if config.duration_s is not None else scen.default_duration_s
    duration_ns = round(duration_s * 1e9)
    t0 = config.start_ns
    n_steps = 3 + (len(scen.rig.ultrasonics) if "ultrasonic" in config.sensors else 0)
    step = 0

    def tick() -> None:
        nonlocal step
        step += 1
        if progress is not None:
            progress("simulating", step, n_steps)

    streams = np.random.SeedSequence(config.seed).spawn(1 + len(scen.rig.ultrasonics))
    odom_stamps = _stamps(t0, 0, round(1e9 / config.odom_rate_hz), duration_ns)
    t_odom = (odom_stamps - t0) / 1e9
    true_poses = drive.poses_at(t_odom)
    drift = OdometryDrift() if config.drift else OdometryDrift.none()
    est, vel = odometry(t_odom, true_poses, drift)
    tick()

    lidar_spec = scen.rig.lidar
    with_lidar = "lidar" in config.sensors
    lidar_stamps = (
        _stamps(t0, 0, round(1e9 / lidar_spec.rate_hz), duration_ns) if with_lidar else np.zeros(0, dtype=np.int64)
    )
    scans = simulate_lidar(
        lidar_spec, world, drive.poses_at((lidar_stamps - t0) / 1e9), np.random.default_rng(streams[0])
    )
    lidar_seen = observable_region(list(lidar_fans(lidar_spec, scans)), world, tolerance_m=config.truth_tolerance_m)
    tick()
    us: list[UltrasonicStream] = []
    us_fans: list[Any] = []
    specs = scen.rig.ultrasonics if "ultrasonic" in config.sensors else ()
    for spec, ss in zip(specs, streams[1:], strict=False):
        stamps = _stamps(t0, round(spec.phase_s * 1e9), round(1e9 / spec.rate_hz), duration_ns)
        readings = simulate_ultrasonic(spec, world, drive.poses_at((stamps - t0) / 1e9), np.random.default_rng(ss))
        us.append(UltrasonicStream(spec, stamps, readings))
        for lobe in ultrasonic_fans(spec, readings):
            us_fans.extend(lobe)
        tick()

    # low objects (under the LiDAR plane) are observed only where the ultrasonic lobes reach
    low_seen = observable_region(us_fans, world, tolerance_m=config.truth_tolerance_m)
    seen = shapely.union(lidar_seen, low_seen)
    last_ns = int(odom_stamps[-1])
    for s in us:
        if s.stamps_ns.size:
            last_ns = max(last_ns, int(s.stamps_ns[-1]))
    start = scen.map_from_odom
    extra = {
        "seed": str(config.seed),
        "description": scen.description,
        "map_from_odom": f"{start.x_m!r} {start.y_m!r} {start.yaw_rad!r}",
        "duration_s": repr(duration_s),
        "speed_m_s": repr(scen.speed_m_s),
        "odometry_drift": (
            f"distance_scale={drift.distance_scale!r} yaw_scale={drift.yaw_scale!r} "
            f"yaw_rate_bias_rad_s={drift.yaw_rate_bias_rad_s!r}"
        ),
    }
    extra["sensors"] = ",".join(config.sensors)
    gaps = with_observed_fraction(scen.parking_gaps_in_odom(world), seen)
    lane = corridor(
        drive.path, world, scen.speed_m_s * duration_s, step_m=config.corridor_step_m, max_m=config.corridor_max_m
    )
    truth = ground_truth(
        world,
        seen,
        frame_id=ODOM_FRAME,
        stamp_ns=last_ns,
        extra=extra,
        observable_low=low_seen,
        parking_gaps=gaps,
        corridor=lane,
    )
    every = max(1, round(config.odom_rate_hz / config.truth_trajectory_rate_hz))
    trajectory = TrueTrajectory(
        odom_stamps[::every].copy(),
        true_poses[::every, 0].copy(),
        true_poses[::every, 1].copy(),
        true_poses[::every, 2].copy(),
    )
    tick()
    return SimulatedDrive(
        config, scen, world, odom_stamps, true_poses, est, vel, lidar_stamps, scans, tuple(us), truth, trajectory
    )


class _Messages:
    """Builds the ROS 2 message objects (rosbags classes of the shared typestore)."""

    def __init__(self) -> None:
        t = typestore().types
        self.t = t

    def header(self, stamp_ns: int, frame_id: str) -> Any:
        return self.t["std_msgs/msg/Header"](stamp=stamp_msg(stamp_ns), frame_id=frame_id)

    def transform(self, stamp_ns: int, parent: str, child: str, x: float, y: float, yaw: float) -> Any:
        t = self.t
        return t["geometry_msgs/msg/TransformStamped"](
            header=self.header(stamp_ns, parent),
            child_frame_id=child,
            transform=t["geometry_msgs/msg/Transform"](
                translation=t["geometry_msgs/msg/Vector3"](x=x, y=y, z=0.0), rotation=self.quaternion(yaw)
            ),
        )

    def quaternion(self, yaw: float) -> Any:
        return self.t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))

    def tf(self, transforms: list[Any]) -> Any:
        return self.t["tf2_msgs/msg/TFMessage"](transforms=transforms)

    def odometry(self, stamp_ns: int, pose: NDArray[np.float64], vel: NDArray[np.float64]) -> Any:
        t = self.t
        pose_cov = np.diag([0.01, 0.01, 1e6, 1e6, 1e6, 0.001]).reshape(-1)
        twist_cov = np.diag([0.001, 0.001, 1e6, 1e6, 1e6, 0.0001]).reshape(-1)
        return t["nav_msgs/msg/Odometry"](
            header=self.header(stamp_ns, ODOM_FRAME),
            child_frame_id=BASE_FRAME,
            pose=t["geometry_msgs/msg/PoseWithCovariance"](
                pose=t["geometry_msgs/msg/Pose"](
                    position=t["geometry_msgs/msg/Point"](x=float(pose[0]), y=float(pose[1]), z=0.0),
                    orientation=self.quaternion(float(pose[2])),
                ),
                covariance=pose_cov,
            ),
            twist=t["geometry_msgs/msg/TwistWithCovariance"](
                twist=t["geometry_msgs/msg/Twist"](
                    linear=t["geometry_msgs/msg/Vector3"](x=float(vel[0]), y=float(vel[1]), z=0.0),
                    angular=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=float(vel[2])),
                ),
                covariance=twist_cov,
            ),
        )


def write_simulation(
    sim: SimulatedDrive, path: Path | str, fmt: LogFormat | str, progress: ProgressFn | None = None
) -> SimulationSummary:
    """Write ``sim`` as a log at ``path`` in format ``fmt``; return what was written.

    Raises:
        OutputError: for an unknown format or a failed write (nothing is left at ``path``).
    """
    fmt = LogFormat(fmt) if fmt in {f.value for f in LogFormat} else fmt
    m = _Messages()
    t = m.t
    lidar = sim.scenario.rig.lidar
    us = sim.ultrasonics
    # events: (stamp, topic order, stream, index); sorted once, written in log-time order
    stamps = [sim.odom_stamps_ns, sim.lidar_stamps_ns, *[s.stamps_ns for s in us]]
    kind = [np.full(a.size, k, dtype=np.int64) for k, a in enumerate(stamps)]
    index = [np.arange(a.size, dtype=np.int64) for a in stamps]
    all_stamps = np.concatenate(stamps)
    all_kind = np.concatenate(kind)
    all_index = np.concatenate(index)
    order = np.lexsort((all_index, all_kind, all_stamps))
    counts: Counter[str] = Counter()
    total = int(order.size) + 2
    report_every = max(1, total // 100)
    t0 = int(sim.odom_stamps_ns[0])
    with open_log_writer(path, fmt) as log:
        log.add_topic(TF_STATIC_TOPIC, "tf2_msgs/msg/TFMessage")
        log.add_topic(ODOM_TOPIC, "nav_msgs/msg/Odometry")
        log.add_topic(TF_TOPIC, "tf2_msgs/msg/TFMessage")
        if "lidar" in sim.config.sensors:
            log.add_topic(lidar.topic, "sensor_msgs/msg/LaserScan")
        for s in us:
            log.add_topic(s.spec.echo_topic, MULTI_ECHO_MSGTYPE)
            if sim.config.publish_range:
                log.add_topic(s.spec.range_topic, "sensor_msgs/msg/Range")
        log.add_topic(TRUTH_TOPIC, GROUND_TRUTH_MSGTYPE)

        def put(topic: str, stamp: int, msg: Any) -> None:
            log.write(topic, stamp, msg)
            counts[topic] += 1

        mounts = [(lidar.frame_id, lidar.mount)] if "lidar" in sim.config.sensors else []
        mounts += [(s.spec.frame_id, s.spec.mount) for s in us]
        put(
            TF_STATIC_TOPIC,
            t0,
            m.tf([m.transform(t0, BASE_FRAME, name, mt.x_m, mt.y_m, mt.yaw_rad) for name, mt in mounts]),
        )
        scan_cls = t["sensor_msgs/msg/LaserScan"]
        echo_cls = t[MULTI_ECHO_MSGTYPE]
        range_cls = t["sensor_msgs/msg/Range"]
        fov = [s.spec.field_of_view_rad for s in us]  # scipy root finding: once per sensor
        ranges32 = sim.lidar.ranges_m.astype(np.float32)
        empty32 = np.zeros(0, dtype=np.float32)
        for done, ev in enumerate(order, start=1):
            stamp, k, i = int(all_stamps[ev]), int(all_kind[ev]), int(all_index[ev])
            if k == 0:
                pose = sim.odom_poses[i]
                put(ODOM_TOPIC, stamp, m.odometry(stamp, pose, sim.odom_velocities[i]))
                put(TF_TOPIC, stamp, m.tf([m.transform(stamp, ODOM_FRAME, BASE_FRAME, *map(float, pose))]))
            elif k == 1:
                put(
                    lidar.topic,
                    stamp,
                    scan_cls(
                        header=m.header(stamp, lidar.frame_id),
                        angle_min=-0.5 * lidar.opening_angle_rad,
                        angle_max=0.5 * lidar.opening_angle_rad,
                        angle_increment=lidar.angle_increment_rad,
                        time_increment=0.0,
                        scan_time=1.0 / lidar.rate_hz,
                        range_min=lidar.range_min_m,
                        range_max=lidar.range_max_m,
                        ranges=ranges32[i],
                        intensities=empty32,
                    ),
                )
            else:
                s = us[k - 2]
                spec = s.spec
                row = s.readings.echoes_m[i]
                ok = np.isfinite(row)
                echoes = row[ok].astype(np.float32)
                amps = s.readings.amplitudes[i][ok].astype(np.float32)
                header = m.header(stamp, spec.frame_id)
                put(
                    spec.echo_topic,
                    stamp,
                    echo_cls(
                        header=header,
                        radiation_type=0,
                        field_of_view=fov[k - 2],
                        min_range=spec.min_range_m,
                        max_range=spec.max_range_m,
                        ranges=echoes,
                        amplitudes=amps,
                        membrane_radius=spec.radiator.radius_m,
                        frequency=spec.radiator.frequency_hz,
                    ),
                )
                if sim.config.publish_range:
                    put(
                        spec.range_topic,
                        stamp,
                        range_cls(
                            header=header,
                            radiation_type=0,
                            field_of_view=fov[k - 2],
                            min_range=spec.min_range_m,
                            max_range=spec.max_range_m,
                            range=float(echoes[0]) if echoes.size else math.inf,
                        ),
                    )
            if progress is not None and done % report_every == 0:
                progress("writing", done, total)
        put(TRUTH_TOPIC, sim.truth.stamp_ns, ground_truth_to_message(sim.truth, sim.trajectory))
    if progress is not None:
        progress("writing", total, total)
    target = Path(path)
    size = sum(p.stat().st_size for p in target.rglob("*") if p.is_file()) if target.is_dir() else target.stat().st_size
    end = int(max(all_stamps.max(), sim.truth.stamp_ns))
    return SimulationSummary(
        path=str(target),
        format=LogFormat(fmt).value,
        scenario=sim.scenario.name,
        seed=sim.config.seed,
        duration_s=(end - t0) / 1e9,
        bytes=int(size),
        messages=int(sum(counts.values())),
        topics=dict(sorted(counts.items())),
        sensors=sim.config.sensors,
        parking_gaps=len(sim.truth.parking_gaps),
    )


def format_for(path: Path | str) -> LogFormat:
    """The log format implied by a path: ``.mcap`` -> MCAP, ``.bag`` -> ROS 1, otherwise a ROS 2 bag folder."""
    suffix = Path(path).suffix.lower()
    if suffix == ".mcap":
        return LogFormat.MCAP
    if suffix == ".bag":
        return LogFormat.ROS1
    return LogFormat.ROS2


def simulate_log(
    config: SimulationConfig,
    path: Path | str,
    fmt: LogFormat | str | None = None,
    progress: ProgressFn | None = None,
) -> SimulationSummary:
    """Simulate ``config`` and write the log at ``path`` (format from the suffix if ``fmt`` is None)."""
    sim = run_simulation(config, progress)
    return write_simulation(sim, path, fmt if fmt is not None else format_for(path), progress)
