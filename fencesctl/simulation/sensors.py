"""Simulated sensor rigs: a front LiDAR and a ring of ultrasonic sensors on a vehicle.

Mounting poses are ``base_link_from_sensor`` (REP-103: base_link at the rear axle, x forward,
y left). Each ``simulate_*`` function takes the *true* base_link poses in the world frame at
the reading stamps and returns arrays, one row per reading; the random generator is the only
source of noise, so the same seed gives the same readings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely
from numpy.typing import NDArray

from fencesctl.core.errors import FencesValidationError
from fencesctl.core.transforms import SE2, wrap_angle
from fencesctl.sensors.acoustics import PistonRadiator
from fencesctl.simulation.raycast import cast_fans
from fencesctl.simulation.ultrasonic_echo import (
    echoes_at,
    fov_range_m,
    lobes,
    ray_fan_rad,
    select_echoes,
    threshold_pa,
)
from fencesctl.simulation.world import World


@dataclass(frozen=True)
class LidarSpec:
    """A planar scanning LiDAR (paper section IV-B defaults: 160 deg, 75 m).

    Args:
        name: sensor name; also its frame id.
        mount: ``base_link_from_sensor``.
        opening_angle_rad: full opening angle, centred on +x of the sensor.
        n_beams: beams per scan (first at ``-opening/2``, last at ``+opening/2``).
        range_min_m: minimum range, metres.
        range_max_m: maximum range, metres; no surface within it gives ``inf``.
        range_noise_m: standard deviation of the Gaussian range noise of a hit, metres.
        rate_hz: scans per second.
    """

    name: str = "lidar_front"
    mount: SE2 = field(default_factory=SE2)
    opening_angle_rad: float = math.radians(160.0)
    n_beams: int = 321
    range_min_m: float = 0.1
    range_max_m: float = 75.0
    range_noise_m: float = 0.02
    rate_hz: float = 10.0

    def __post_init__(self) -> None:
        if self.n_beams < 2:
            msg = f"lidar {self.name!r}: n_beams is {self.n_beams}, expected >= 2"
            raise FencesValidationError(msg)
        if not (0 < self.opening_angle_rad <= 2 * math.pi):
            msg = f"lidar {self.name!r}: opening_angle_rad {self.opening_angle_rad!r} not in (0, 2 pi]"
            raise FencesValidationError(msg)
        if not (0 <= self.range_min_m < self.range_max_m) or self.range_noise_m < 0 or self.rate_hz <= 0:
            msg = f"lidar {self.name!r}: bad range_min_m/range_max_m/range_noise_m/rate_hz {self!r}"
            raise FencesValidationError(msg)

    @property
    def frame_id(self) -> str:
        """The sensor's frame id."""
        return self.name

    @property
    def topic(self) -> str:
        """Topic of its ``sensor_msgs/msg/LaserScan``."""
        return f"/{self.name}/scan"

    @property
    def angle_increment_rad(self) -> float:
        """Angle between consecutive beams, radians."""
        return self.opening_angle_rad / (self.n_beams - 1)

    @property
    def angles_rad(self) -> NDArray[np.float64]:
        """``(n_beams,)`` beam angles in the sensor frame, radians."""
        return -0.5 * self.opening_angle_rad + self.angle_increment_rad * np.arange(self.n_beams, dtype=np.float64)


@dataclass(frozen=True)
class UltrasonicSpec:
    """One ultrasonic transducer (paper section IV-A).

    Args:
        name: sensor name (frame ``us_<name>``, topics ``/ultrasonic/<name>/...``).
        mount: ``base_link_from_sensor``; the sensor looks along its +x.
        radiator: membrane radius and frequency (eq. 1-3).
        min_range_m: blind zone, metres.
        max_range_m: maximum range on the axis; sets the detection threshold.
        rate_hz: readings per second.
        phase_s: time of the first reading after the start (sensors fire in turn).
        max_echoes: echoes reported per reading at most.
        echo_gap_m: minimum separation of reported echoes, metres.
        range_noise_m: standard deviation of the Gaussian noise of an echo range, metres.
        ray_step_rad: angular spacing of the simulation's ray fan.
    """

    name: str
    mount: SE2
    radiator: PistonRadiator = field(default_factory=PistonRadiator)
    min_range_m: float = 0.15
    max_range_m: float = 4.5
    rate_hz: float = 10.0
    phase_s: float = 0.0
    max_echoes: int = 3
    echo_gap_m: float = 0.3
    range_noise_m: float = 0.01
    ray_step_rad: float = math.radians(0.5)

    def __post_init__(self) -> None:
        ok = (
            0 <= self.min_range_m < self.max_range_m
            and self.rate_hz > 0
            and self.max_echoes >= 1
            and self.echo_gap_m >= 0
            and self.range_noise_m >= 0
            and 0 < self.ray_step_rad <= math.radians(10)
        )
        if not ok:
            msg = f"ultrasonic {self.name!r}: bad parameters {self!r}"
            raise FencesValidationError(msg)

    @property
    def frame_id(self) -> str:
        """The sensor's frame id."""
        return f"us_{self.name}"

    @property
    def echo_topic(self) -> str:
        """Topic of its ``fencesctl_msgs/msg/MultiEchoRange``."""
        return f"/ultrasonic/{self.name}/echoes"

    @property
    def range_topic(self) -> str:
        """Topic of its ``sensor_msgs/msg/Range`` (first echo)."""
        return f"/ultrasonic/{self.name}/range"

    @property
    def field_of_view_rad(self) -> float:
        """Full opening angle of the main lobe (twice the first null of eq. 2)."""
        return 2.0 * self.radiator.first_null_rad

    def fan(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The ray fan: ``(n,)`` angles and ``(n,)`` field-of-view boundary range of each ray."""
        angles = ray_fan_rad(self.ray_step_rad)
        return angles, fov_range_m(self.radiator, self.max_range_m, angles)


@dataclass(frozen=True)
class SensorRig:
    """The vehicle body and the sensors on it.

    Args:
        lidar: the front LiDAR.
        ultrasonics: the ultrasonic ring.
        length_m: body length, metres.
        width_m: body width, metres.
        rear_overhang_m: rear bumper behind base_link, metres.
    """

    lidar: LidarSpec
    ultrasonics: tuple[UltrasonicSpec, ...]
    length_m: float
    width_m: float
    rear_overhang_m: float

    def footprint(self) -> shapely.Polygon:
        """The body as a rectangle in base_link, metres."""
        x0, x1 = -self.rear_overhang_m, self.length_m - self.rear_overhang_m
        return shapely.box(x0, -0.5 * self.width_m, x1, 0.5 * self.width_m)


def vehicle_rig(
    *,
    length_m: float = 4.6,
    width_m: float = 1.85,
    rear_overhang_m: float = 1.0,
    lidar_beams: int = 321,
    lidar_noise_m: float = 0.02,
    lidar_range_m: float = 75.0,
    radiator: PistonRadiator | None = None,
    ultrasonic_range_m: float = 4.5,
    ultrasonic_noise_m: float = 0.01,
) -> SensorRig:
    """A LiDAR in the front bumper and 12 ultrasonic sensors: 4 front, 4 rear, 2 per side.

    Front and rear sensors sit on the bumper, the outer ones on the corners turned 60 deg
    outwards, the inner ones 15 deg; side sensors look straight sideways at 25 % and 75 % of
    the body length. The sensors of the ring fire one after the other within each 0.1 s cycle.
    """
    rad = radiator or PistonRadiator()
    front = length_m - rear_overhang_m
    rear = -rear_overhang_m
    half = 0.5 * width_m
    inner = 0.3 * half
    outer = 0.85 * half
    d60, d15 = math.radians(60.0), math.radians(15.0)
    mounts = [
        ("front_left_corner", SE2(front - 0.15, outer, d60)),
        ("front_left", SE2(front, inner, d15)),
        ("front_right", SE2(front, -inner, -d15)),
        ("front_right_corner", SE2(front - 0.15, -outer, -d60)),
        ("rear_left_corner", SE2(rear + 0.15, outer, math.pi - d60)),
        ("rear_left", SE2(rear, inner, math.pi - d15)),
        ("rear_right", SE2(rear, -inner, d15 - math.pi)),
        ("rear_right_corner", SE2(rear + 0.15, -outer, d60 - math.pi)),
        ("left_front", SE2(rear + 0.75 * length_m, half, math.pi / 2)),
        ("left_rear", SE2(rear + 0.25 * length_m, half, math.pi / 2)),
        ("right_front", SE2(rear + 0.75 * length_m, -half, -math.pi / 2)),
        ("right_rear", SE2(rear + 0.25 * length_m, -half, -math.pi / 2)),
    ]
    n = len(mounts)
    ultrasonics = tuple(
        UltrasonicSpec(
            name=name,
            mount=mount,
            radiator=rad,
            max_range_m=ultrasonic_range_m,
            range_noise_m=ultrasonic_noise_m,
            phase_s=i * 0.1 / n,
        )
        for i, (name, mount) in enumerate(mounts)
    )
    lidar = LidarSpec(
        mount=SE2(front, 0.0, 0.0), n_beams=lidar_beams, range_noise_m=lidar_noise_m, range_max_m=lidar_range_m
    )
    return SensorRig(lidar, ultrasonics, length_m, width_m, rear_overhang_m)


def sensor_poses(base_poses: NDArray[np.float64], mount: SE2) -> NDArray[np.float64]:
    """``(n, 3)`` world poses of a sensor mounted at ``mount`` for ``(n, 3)`` base_link poses."""
    p = np.asarray(base_poses, dtype=np.float64).reshape(-1, 3)
    c, s = np.cos(p[:, 2]), np.sin(p[:, 2])
    return np.column_stack(
        [
            p[:, 0] + c * mount.x_m - s * mount.y_m,
            p[:, 1] + s * mount.x_m + c * mount.y_m,
            wrap_angle(p[:, 2] + mount.yaw_rad),
        ]
    )


@dataclass(frozen=True, eq=False)
class LidarScans:
    """Simulated scans of one LiDAR.

    Args:
        ranges_m: ``(n, n_beams)`` measured ranges (noise, dark objects and beyond range = ``inf``).
        true_m: ``(n, n_beams)`` noise-free distance to the first surface in the scan plane,
            dark or not, capped at ``range_max_m`` (the exact field of view).
        sensor_poses: ``(n, 3)`` true sensor poses in the world frame.
    """

    ranges_m: NDArray[np.float64]
    true_m: NDArray[np.float64]
    sensor_poses: NDArray[np.float64]
    true_object: NDArray[np.int64] = field(default_factory=lambda: np.zeros((0, 0), dtype=np.int64))
    """``(n, n_beams)`` index of the object each beam really meets (``-1``: none within range)."""


def simulate_lidar(
    spec: LidarSpec, world: World, base_poses: NDArray[np.float64], rng: np.random.Generator
) -> LidarScans:
    """Ray-cast every beam of every scan against the world (low objects excluded).

    Args:
        spec: the LiDAR.
        world: the world, in the frame of ``base_poses``.
        base_poses: ``(n, 3)`` true base_link poses at the scan stamps.
        rng: noise source; always draws ``(n, n_beams)`` normals, so output depends on the seed only.

    Returns:
        The scans.
    """
    poses = sensor_poses(base_poses, spec.mount)
    n, b = poses.shape[0], spec.n_beams
    edges, owner = world.lidar_edges()
    dist, hit = cast_fans(
        poses[:, :2],
        poses[:, 2],
        -0.5 * spec.opening_angle_rad,
        spec.angle_increment_rad,
        b,
        edges,
        max_range_m=spec.range_max_m,
    )
    returns = np.zeros(hit.shape, dtype=bool)
    found = hit >= 0
    returns[found] = world.lidar_returns[owner[hit[found]]]
    noise = rng.normal(0.0, 1.0, size=(n, b)) * spec.range_noise_m
    measured = np.where(returns, np.maximum(dist + noise, spec.range_min_m), np.inf)
    measured = np.where(measured > spec.range_max_m, np.inf, measured)
    true_object = np.where(found, owner[np.maximum(hit, 0)], -1) if owner.size else np.full(hit.shape, -1)
    return LidarScans(measured, np.minimum(dist, spec.range_max_m), poses, true_object)


def lidar_fans(spec: LidarSpec, scans: LidarScans) -> NDArray[np.object_]:
    """``(n,)`` shapely polygons: each scan's exact field of view, cut at the first surface.

    The sensor origin followed by one vertex per beam at its true distance. Consecutive beams
    on the same surface are joined by a straight edge (exact on straight walls); where they meet
    different objects (or nothing), the boundary steps at the nearer range, so the shadow behind
    an object's edge is never counted as seen.
    """
    jump = scans.true_object[:, 1:] != scans.true_object[:, :-1]
    return fan_polygons(scans.sensor_poses, spec.angles_rad, scans.true_m, jump)


def fan_polygons(
    poses: NDArray[np.float64], angles_rad: NDArray[np.float64], ranges_m: NDArray[np.float64], jump: NDArray[np.bool_]
) -> NDArray[np.object_]:
    """``(n,)`` star-shaped polygons from fans of rays (vectorised over fans and rays).

    Args:
        poses: ``(n, 3)`` fan origins and headings in the world frame.
        angles_rad: ``(b,)`` ray angles relative to the heading, ascending.
        ranges_m: ``(n, b)`` visible range of each ray, metres (finite).
        jump: ``(n, b - 1)`` True where rays ``i`` and ``i + 1`` must not be joined by a chord;
            the boundary then runs along ray ``i`` or ``i + 1`` at the nearer of the two ranges.

    Returns:
        Polygons with ring: origin, ray 0, (step), ray 1, ..., ray b-1.
    """
    n, b = ranges_m.shape
    r0, r1 = ranges_m[:, :-1], ranges_m[:, 1:]
    a0 = np.broadcast_to(angles_rad[None, :-1], r0.shape)
    a1 = np.broadcast_to(angles_rad[None, 1:], r0.shape)
    # extra vertex between rays i and i+1: the step, or a repeat of ray i (removed by simplify)
    step_a = np.where(jump, np.where(r0 < r1, a1, a0), a0)
    step_r = np.where(jump, np.minimum(r0, r1), r0)
    ang = np.empty((n, 2 * b - 1))
    rng = np.empty((n, 2 * b - 1))
    ang[:, 0::2], rng[:, 0::2] = angles_rad[None, :], ranges_m
    ang[:, 1::2], rng[:, 1::2] = step_a, step_r
    a = poses[:, 2:3] + ang
    x = poses[:, 0:1] + rng * np.cos(a)
    y = poses[:, 1:2] + rng * np.sin(a)
    ring = np.stack([np.hstack([poses[:, 0:1], x]), np.hstack([poses[:, 1:2], y])], axis=-1)
    return np.asarray(shapely.polygons(ring), dtype=object)


@dataclass(frozen=True, eq=False)
class UltrasonicEchoes:
    """Simulated readings of one ultrasonic sensor.

    Args:
        echoes_m: ``(n, max_echoes)`` measured echo ranges ascending, ``NaN``-padded.
        amplitudes: ``(n, max_echoes)`` pressure at the echoing point over the threshold (>= 1), ``NaN``-padded.
        visible_m: ``(n, n_rays)`` noise-free field of view per fan ray: the first surface or
            the field-of-view boundary, whichever is nearer (0 outside every lobe).
        sensor_poses: ``(n, 3)`` true sensor poses in the world frame.
    """

    echoes_m: NDArray[np.float64]
    amplitudes: NDArray[np.float64]
    visible_m: NDArray[np.float64]
    sensor_poses: NDArray[np.float64]


def simulate_ultrasonic(
    spec: UltrasonicSpec, world: World, base_poses: NDArray[np.float64], rng: np.random.Generator
) -> UltrasonicEchoes:
    """Echoes of one ultrasonic sensor at each base pose (every object counts, low and dark too).

    Rays of the fan where the field of view is shorter than the blind zone are not cast. Noise
    is added to the selected echoes; always draws ``(n, max_echoes)`` normals.
    """
    poses = sensor_poses(base_poses, spec.mount)
    angles, fov = spec.fan()
    active = fov >= spec.min_range_m
    dist, _ = cast_fans(
        poses[:, :2],
        poses[:, 2],
        float(angles[0]),
        spec.ray_step_rad,
        angles.size,
        world.edges_m,
        max_range_m=spec.max_range_m,
    )
    dist = np.where(active[None, :], dist, np.inf)
    loud = echoes_at(spec.radiator, spec.max_range_m, dist, angles[None, :], min_range_m=spec.min_range_m)
    echo_range = np.where(loud, dist, np.inf)
    echoes, ray = select_echoes(echo_range, max_echoes=spec.max_echoes, gap_m=spec.echo_gap_m)
    has = ray >= 0
    amp = np.full(echoes.shape, np.nan)
    ray_angle = angles[np.maximum(ray, 0)]
    amp[has] = spec.radiator.pressure(echoes[has], ray_angle[has]) / threshold_pa(spec.radiator, spec.max_range_m)
    noise = rng.normal(0.0, 1.0, size=echoes.shape) * spec.range_noise_m
    measured = np.where(has, np.maximum(echoes + noise, spec.min_range_m), np.nan)
    order = np.argsort(measured, axis=1, kind="stable")  # NaN sorts last
    measured = np.take_along_axis(measured, order, axis=1)
    amp = np.take_along_axis(amp, order, axis=1)
    visible = np.where(active[None, :], np.minimum(dist, fov[None, :]), 0.0)
    return UltrasonicEchoes(measured, amp, visible, poses)


def ultrasonic_fans(
    spec: UltrasonicSpec, readings: UltrasonicEchoes, *, side_lobes: bool = False, jump_m: float = 0.1
) -> list[NDArray[np.object_]]:
    """Per lobe of the fan, ``(n,)`` shapely polygons of each reading's exact field of view.

    By default only the main lobe (the one containing the axis): side lobes reach a fraction
    of the range (under 0.6 m for R = 1 cm, f = 40 kHz, 4.5 m) and their thin wedges make the
    union over a drive several times slower, so the observable region leaves them out.
    Neighbouring rays whose visible ranges differ by more than ``jump_m`` are joined by a step
    at the nearer range (see :func:`fan_polygons`).
    """
    angles, fov = spec.fan()
    p = readings.sensor_poses
    axis = int(np.argmin(np.abs(angles)))
    out: list[NDArray[np.object_]] = []
    for idx in lobes(fov >= spec.min_range_m):  # main lobe and side lobes: a few
        if idx.size < 2 or not (side_lobes or idx[0] <= axis <= idx[-1]):
            continue
        r = readings.visible_m[:, idx]
        jump = np.abs(np.diff(r, axis=1)) > jump_m
        out.append(fan_polygons(p, angles[idx], r, jump))
    return out
