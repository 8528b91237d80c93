"""``fencesctl simulate``: run a scenario and write a ROS log with its ground truth.

:func:`plan_simulation` fixes the stamps and the (small) odometry arrays of a drive;
:func:`simulate_windows` then simulates the LiDAR scans and ultrasonic echoes window by window
(``DEFAULT_WINDOW_S`` of drive at a time) from the pure functions of :mod:`fencesctl.simulation`,
and :func:`write_simulation` turns each window into ROS 2 messages in log-time order, writes
them with :func:`fencesctl.io.logwriter.open_log_writer` (temp file + rename) and drops them,
while :class:`TruthAccumulator` unites their exact fields of view into the observable region.
Memory is therefore flat in the drive's length (the running union grows with the area seen).
The same configuration and seed give the same messages, for any window length; the MCAP and
ROS 1 writers add no wall-clock time, so they give the same bytes.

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
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from fencesctl.core.errors import FencesValidationError
from fencesctl.core.truth import GroundTruth
from fencesctl.io.ground_truth import TRUTH_TOPIC, TrueTrajectory, ground_truth_to_message, stamp_msg
from fencesctl.io.logwriter import LogFormat, LogWriter, open_log_writer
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
from fencesctl.simulation.vehicle import Drive, OdometryDrift, odometry
from fencesctl.simulation.world import ObservedRegion, World, ground_truth

ODOM_TOPIC = "/odom"
TF_TOPIC = "/tf"
TF_STATIC_TOPIC = "/tf_static"
ODOM_FRAME = "odom"
BASE_FRAME = "base_link"
SENSOR_KINDS = ("lidar", "ultrasonic")
"""Sensor kinds a simulation can include (``SimulationConfig.sensors``)."""
DEFAULT_START_NS = 1_700_000_000_000_000_000
"""Stamp of the first message (2023-11-14T22:13:20Z): fixed, so logs are reproducible."""

DEFAULT_WINDOW_S = 5.0
"""Seconds of drive simulated, written and dropped at a time."""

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


@dataclass(frozen=True, eq=False)
class SimulationPlan:
    """Everything a simulation fixes before a sensor is simulated: small arrays only.

    The odometry (50 Hz, 3 poses and 3 velocities per sample: under 9 MB for an hour) is
    dead-reckoned over the whole drive at once, as its cumulative sums must be; the readings
    are then simulated window by window by :func:`simulate_windows`.
    """

    config: SimulationConfig
    scenario: Scenario
    world: World
    drive: Drive
    duration_s: float
    odom_stamps_ns: NDArray[np.int64]
    true_poses: NDArray[np.float64]
    odom_poses: NDArray[np.float64]
    odom_velocities: NDArray[np.float64]
    drift: OdometryDrift
    lidar_stamps_ns: NDArray[np.int64]
    ultrasonic_specs: tuple[UltrasonicSpec, ...]
    ultrasonic_stamps_ns: tuple[NDArray[np.int64], ...]

    @property
    def with_lidar(self) -> bool:
        """Whether the LiDAR is simulated."""
        return "lidar" in self.config.sensors

    @property
    def start_ns(self) -> int:
        """Stamp of the first message."""
        return self.config.start_ns

    @property
    def last_ns(self) -> int:
        """Last stamp of any reading."""
        stamps = [self.odom_stamps_ns, self.lidar_stamps_ns, *self.ultrasonic_stamps_ns]
        return max(int(a[-1]) for a in stamps if a.size)


@dataclass(frozen=True, eq=False)
class SimulationWindow:
    """The readings of one time window ``[start_ns, end_ns)``.

    Index arrays point into the plan's stamp arrays; ``lidar`` and ``ultrasonic`` hold one row
    per indexed reading.
    """

    start_ns: int
    end_ns: int
    odom_index: NDArray[np.int64]
    lidar_index: NDArray[np.int64]
    lidar: LidarScans
    ultrasonic_index: tuple[NDArray[np.int64], ...]
    ultrasonic: tuple[UltrasonicEchoes, ...]


def _stamps(start_ns: int, phase_ns: int, period_ns: int, duration_ns: int) -> NDArray[np.int64]:
    n = (duration_ns - phase_ns) // period_ns + 1 if duration_ns >= phase_ns else 0
    return np.asarray(start_ns + phase_ns + period_ns * np.arange(n, dtype=np.int64), dtype=np.int64)


def plan_simulation(config: SimulationConfig) -> SimulationPlan:
    """Scenario, stamps and odometry of ``config`` (pure computation, no files).

    Raises:
        FencesValidationError: for an unknown scenario or bad parameters.
    """
    scen = scenario(config.scenario, lidar_beams=config.lidar_beams)
    world, drive = scen.in_odom()
    duration_s = config.duration_s if config.duration_s is not None else scen.default_duration_s
    duration_ns = round(duration_s * 1e9)
    t0 = config.start_ns
    odom_stamps = _stamps(t0, 0, round(1e9 / config.odom_rate_hz), duration_ns)
    t_odom = (odom_stamps - t0) / 1e9
    true_poses = drive.poses_at(t_odom)
    drift = OdometryDrift() if config.drift else OdometryDrift.none()
    est, vel = odometry(t_odom, true_poses, drift)
    lidar_spec = scen.rig.lidar
    with_lidar = "lidar" in config.sensors
    lidar_stamps = (
        _stamps(t0, 0, round(1e9 / lidar_spec.rate_hz), duration_ns) if with_lidar else np.zeros(0, dtype=np.int64)
    )
    specs = scen.rig.ultrasonics if "ultrasonic" in config.sensors else ()
    us_stamps = tuple(_stamps(t0, round(s.phase_s * 1e9), round(1e9 / s.rate_hz), duration_ns) for s in specs)
    return SimulationPlan(
        config, scen, world, drive, duration_s, odom_stamps, true_poses, est, vel, drift, lidar_stamps, specs, us_stamps
    )


def simulate_windows(plan: SimulationPlan, window_s: float = DEFAULT_WINDOW_S) -> Iterator[SimulationWindow]:
    """Simulate the readings of ``plan`` window by window, in time order.

    Every noise source draws its normals reading by reading in time order, so the readings do
    not depend on ``window_s``: the same seed gives the same readings for any window length.
    """
    scen = plan.scenario
    t0 = plan.start_ns
    window_ns = max(1, round(window_s * 1e9))
    streams = np.random.SeedSequence(plan.config.seed).spawn(1 + len(scen.rig.ultrasonics))
    lidar_rng = np.random.default_rng(streams[0])
    us_rngs = [np.random.default_rng(ss) for ss in streams[1 : 1 + len(plan.ultrasonic_specs)]]
    end = plan.last_ns + 1
    for w0 in range(t0, end, window_ns):
        w1 = min(w0 + window_ns, end)

        def within(stamps: NDArray[np.int64], a: int = w0, b: int = w1) -> NDArray[np.int64]:
            lo, hi = np.searchsorted(stamps, [a, b], side="left")
            return np.arange(lo, hi, dtype=np.int64)

        lidar_index = within(plan.lidar_stamps_ns)
        poses = plan.drive.poses_at((plan.lidar_stamps_ns[lidar_index] - t0) / 1e9)
        scans = simulate_lidar(scen.rig.lidar, plan.world, poses, lidar_rng)
        us_index = tuple(within(st) for st in plan.ultrasonic_stamps_ns)
        us = tuple(
            simulate_ultrasonic(spec, plan.world, plan.drive.poses_at((st[idx] - t0) / 1e9), rng)
            for spec, st, idx, rng in zip(
                plan.ultrasonic_specs, plan.ultrasonic_stamps_ns, us_index, us_rngs, strict=True
            )
        )
        yield SimulationWindow(w0, w1, within(plan.odom_stamps_ns), lidar_index, scans, us_index, us)


class TruthAccumulator:
    """Builds the ground truth of a plan from its windows, keeping only the running unions."""

    def __init__(self, plan: SimulationPlan) -> None:
        self.plan = plan
        tol = plan.config.truth_tolerance_m
        self._lidar = ObservedRegion(tolerance_m=tol)
        self._ultrasonic = ObservedRegion(tolerance_m=tol)

    def add(self, window: SimulationWindow) -> None:
        """Unite the exact fields of view of ``window``'s readings into the observed regions."""
        if self.plan.with_lidar and window.lidar_index.size:
            self._lidar.add(lidar_fans(self.plan.scenario.rig.lidar, window.lidar))
        lobes: list[Any] = []  # one union per window for all sensors: the running union is the costly operand
        for spec, readings in zip(self.plan.ultrasonic_specs, window.ultrasonic, strict=True):
            if readings.sensor_poses.shape[0]:
                for lobe in ultrasonic_fans(spec, readings):
                    lobes.extend(lobe)
        self._ultrasonic.add(lobes)

    def result(self) -> tuple[GroundTruth, TrueTrajectory]:
        """The ground truth and the true trajectory of everything added."""
        plan, config = self.plan, self.plan.config
        world = plan.world
        # low objects (under the LiDAR plane) are observed only where the ultrasonic lobes reach
        low_seen = self._ultrasonic.result(world)
        seen = shapely.union(self._lidar.result(world), low_seen)
        start = plan.scenario.map_from_odom
        drift = plan.drift
        extra = {
            "seed": str(config.seed),
            "description": plan.scenario.description,
            "map_from_odom": f"{start.x_m!r} {start.y_m!r} {start.yaw_rad!r}",
            "duration_s": repr(plan.duration_s),
            "speed_m_s": repr(plan.scenario.speed_m_s),
            "odometry_drift": (
                f"distance_scale={drift.distance_scale!r} yaw_scale={drift.yaw_scale!r} "
                f"yaw_rate_bias_rad_s={drift.yaw_rate_bias_rad_s!r}"
            ),
            "sensors": ",".join(config.sensors),
        }
        gaps = with_observed_fraction(plan.scenario.parking_gaps_in_odom(world), seen)
        driven_m = plan.scenario.speed_m_s * plan.duration_s
        lane = corridor(plan.drive.path, world, driven_m, step_m=config.corridor_step_m, max_m=config.corridor_max_m)
        truth = ground_truth(
            world,
            seen,
            frame_id=ODOM_FRAME,
            stamp_ns=plan.last_ns,
            extra=extra,
            observable_low=low_seen,
            parking_gaps=gaps,
            corridor=lane,
        )
        every = max(1, round(config.odom_rate_hz / config.truth_trajectory_rate_hz))
        trajectory = TrueTrajectory(
            plan.odom_stamps_ns[::every].copy(),
            plan.true_poses[::every, 0].copy(),
            plan.true_poses[::every, 1].copy(),
            plan.true_poses[::every, 2].copy(),
        )
        return truth, trajectory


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


class _WindowWriter:
    """Writes the messages of each window in log-time order (stamp, then topic order, then index)."""

    def __init__(self, log: LogWriter, plan: SimulationPlan) -> None:
        self.log = log
        self.plan = plan
        self.m = _Messages()
        self.counts: Counter[str] = Counter()
        t = self.m.t
        self.scan_cls = t["sensor_msgs/msg/LaserScan"]
        self.echo_cls = t[MULTI_ECHO_MSGTYPE]
        self.range_cls = t["sensor_msgs/msg/Range"]
        self.fov = [s.field_of_view_rad for s in plan.ultrasonic_specs]  # scipy root finding: once per sensor
        self.empty32 = np.zeros(0, dtype=np.float32)

    def put(self, topic: str, stamp: int, msg: Any) -> None:
        self.log.write(topic, stamp, msg)
        self.counts[topic] += 1

    def add_topics(self) -> None:
        plan, log = self.plan, self.log
        lidar = plan.scenario.rig.lidar
        log.add_topic(TF_STATIC_TOPIC, "tf2_msgs/msg/TFMessage")
        log.add_topic(ODOM_TOPIC, "nav_msgs/msg/Odometry")
        log.add_topic(TF_TOPIC, "tf2_msgs/msg/TFMessage")
        if plan.with_lidar:
            log.add_topic(lidar.topic, "sensor_msgs/msg/LaserScan")
        for spec in plan.ultrasonic_specs:
            log.add_topic(spec.echo_topic, MULTI_ECHO_MSGTYPE)
            if plan.config.publish_range:
                log.add_topic(spec.range_topic, "sensor_msgs/msg/Range")
        log.add_topic(TRUTH_TOPIC, GROUND_TRUTH_MSGTYPE)

    def tf_static(self) -> None:
        plan, m = self.plan, self.m
        lidar = plan.scenario.rig.lidar
        t0 = int(plan.odom_stamps_ns[0])
        mounts = [(lidar.frame_id, lidar.mount)] if plan.with_lidar else []
        mounts += [(s.frame_id, s.mount) for s in plan.ultrasonic_specs]
        transforms = [m.transform(t0, BASE_FRAME, name, mt.x_m, mt.y_m, mt.yaw_rad) for name, mt in mounts]
        self.put(TF_STATIC_TOPIC, t0, m.tf(transforms))

    def window(self, w: SimulationWindow) -> None:
        plan = self.plan
        index = [w.odom_index, w.lidar_index, *w.ultrasonic_index]
        stamps = [plan.odom_stamps_ns[w.odom_index], plan.lidar_stamps_ns[w.lidar_index]]
        stamps += [st[idx] for st, idx in zip(plan.ultrasonic_stamps_ns, w.ultrasonic_index, strict=True)]
        all_stamps = np.concatenate(stamps)
        all_kind = np.concatenate([np.full(a.size, k, dtype=np.int64) for k, a in enumerate(stamps)])
        all_index = np.concatenate(index)
        local = np.concatenate([np.arange(a.size, dtype=np.int64) for a in stamps])
        for ev in np.lexsort((all_index, all_kind, all_stamps)):
            stamp, k, i, row = int(all_stamps[ev]), int(all_kind[ev]), int(all_index[ev]), int(local[ev])
            if k == 0:
                self._odometry(stamp, i)
            elif k == 1:
                self._scan(stamp, w.lidar, row)
            else:
                self._echo(stamp, k - 2, w.ultrasonic[k - 2], row)

    def _odometry(self, stamp: int, i: int) -> None:
        m, pose = self.m, self.plan.odom_poses[i]
        self.put(ODOM_TOPIC, stamp, m.odometry(stamp, pose, self.plan.odom_velocities[i]))
        self.put(TF_TOPIC, stamp, m.tf([m.transform(stamp, ODOM_FRAME, BASE_FRAME, *map(float, pose))]))

    def _scan(self, stamp: int, scans: LidarScans, row: int) -> None:
        lidar = self.plan.scenario.rig.lidar
        self.put(
            lidar.topic,
            stamp,
            self.scan_cls(
                header=self.m.header(stamp, lidar.frame_id),
                angle_min=-0.5 * lidar.opening_angle_rad,
                angle_max=0.5 * lidar.opening_angle_rad,
                angle_increment=lidar.angle_increment_rad,
                time_increment=0.0,
                scan_time=1.0 / lidar.rate_hz,
                range_min=lidar.range_min_m,
                range_max=lidar.range_max_m,
                ranges=scans.ranges_m[row].astype(np.float32),
                intensities=self.empty32,
            ),
        )

    def _echo(self, stamp: int, sensor: int, readings: UltrasonicEchoes, row: int) -> None:
        spec = self.plan.ultrasonic_specs[sensor]
        echoes_m = readings.echoes_m[row]
        ok = np.isfinite(echoes_m)
        echoes = echoes_m[ok].astype(np.float32)
        amps = readings.amplitudes[row][ok].astype(np.float32)
        header = self.m.header(stamp, spec.frame_id)
        fov = self.fov[sensor]
        self.put(
            spec.echo_topic,
            stamp,
            self.echo_cls(
                header=header,
                radiation_type=0,
                field_of_view=fov,
                min_range=spec.min_range_m,
                max_range=spec.max_range_m,
                ranges=echoes,
                amplitudes=amps,
                membrane_radius=spec.radiator.radius_m,
                frequency=spec.radiator.frequency_hz,
            ),
        )
        if self.plan.config.publish_range:
            self.put(
                spec.range_topic,
                stamp,
                self.range_cls(
                    header=header,
                    radiation_type=0,
                    field_of_view=fov,
                    min_range=spec.min_range_m,
                    max_range=spec.max_range_m,
                    range=float(echoes[0]) if echoes.size else math.inf,
                ),
            )


def write_simulation(
    plan: SimulationPlan,
    path: Path | str,
    fmt: LogFormat | str,
    progress: ProgressFn | None = None,
    *,
    window_s: float = DEFAULT_WINDOW_S,
) -> SimulationSummary:
    """Simulate ``plan`` window by window and write the log at ``path`` in format ``fmt``.

    Memory stays flat in the drive's length: each window's readings are written and
    dropped; only the running unions of the observed regions (which grow with the area seen)
    and the plan's stamps and odometry are kept.

    Raises:
        OutputError: for an unknown format or a failed write (nothing is left at ``path``).
    """
    fmt = LogFormat(fmt) if fmt in {f.value for f in LogFormat} else fmt
    t0 = plan.start_ns
    end = plan.last_ns + 1
    window_ns = max(1, round(window_s * 1e9))
    n_windows = max(1, -(-(end - t0) // window_ns))
    truth_acc = TruthAccumulator(plan)
    with open_log_writer(path, fmt) as log:
        out = _WindowWriter(log, plan)
        out.add_topics()
        out.tf_static()
        for done, window in enumerate(simulate_windows(plan, window_s), start=1):
            out.window(window)
            truth_acc.add(window)
            if progress is not None:
                progress("simulating", done, n_windows)
        if progress is not None:
            progress("ground truth", 0, 1)
        truth, trajectory = truth_acc.result()
        out.put(TRUTH_TOPIC, truth.stamp_ns, ground_truth_to_message(truth, trajectory))
        if progress is not None:
            progress("ground truth", 1, 1)
    target = Path(path)
    size = sum(p.stat().st_size for p in target.rglob("*") if p.is_file()) if target.is_dir() else target.stat().st_size
    return SimulationSummary(
        path=str(target),
        format=LogFormat(fmt).value,
        scenario=plan.scenario.name,
        seed=plan.config.seed,
        duration_s=(max(plan.last_ns, truth.stamp_ns) - t0) / 1e9,
        bytes=int(size),
        messages=int(sum(out.counts.values())),
        topics=dict(sorted(out.counts.items())),
        sensors=plan.config.sensors,
        parking_gaps=len(truth.parking_gaps),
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
    """Simulate ``config`` and write the log at ``path`` (format from the suffix if ``fmt`` is None).

    Raises:
        FencesValidationError: for an unknown scenario or bad parameters.
        OutputError: for a failed write (nothing is left at ``path``).
    """
    plan = plan_simulation(config)
    return write_simulation(plan, path, fmt if fmt is not None else format_for(path), progress)
