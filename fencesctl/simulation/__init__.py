"""Scenario simulator with ground truth (numpy, scipy, shapely only; no I/O).

Worlds are polygons (:mod:`~fencesctl.simulation.world`), scenarios put a vehicle on a closed
path through them (:mod:`~fencesctl.simulation.scenarios`, :mod:`~fencesctl.simulation.vehicle`),
and the sensors are simulated by exact ray casting (:mod:`~fencesctl.simulation.raycast`) with
the piston-radiator echo model for ultrasound (:mod:`~fencesctl.simulation.ultrasonic_echo`,
:mod:`~fencesctl.simulation.sensors`). Writing logs is :mod:`fencesctl.pipeline.simulate`'s job.
"""

from fencesctl.simulation.raycast import NO_EDGE, cast_fans, cast_rays
from fencesctl.simulation.scenarios import SCENARIOS, Scenario, car_park, indoor, scenario, street
from fencesctl.simulation.sensors import (
    LidarScans,
    LidarSpec,
    SensorRig,
    UltrasonicEchoes,
    UltrasonicSpec,
    fan_polygons,
    lidar_fans,
    sensor_poses,
    simulate_lidar,
    simulate_ultrasonic,
    ultrasonic_fans,
    vehicle_rig,
)
from fencesctl.simulation.ultrasonic_echo import echoes_at, fov_range_m, select_echoes, threshold_pa
from fencesctl.simulation.vehicle import Drive, OdometryDrift, Path, Segment, arc, line, odometry
from fencesctl.simulation.world import World, WorldObject, ground_truth, observable_region, polygon_set

__all__ = [
    "NO_EDGE",
    "SCENARIOS",
    "Drive",
    "LidarScans",
    "LidarSpec",
    "OdometryDrift",
    "Path",
    "Scenario",
    "Segment",
    "SensorRig",
    "UltrasonicEchoes",
    "UltrasonicSpec",
    "World",
    "WorldObject",
    "arc",
    "car_park",
    "cast_fans",
    "cast_rays",
    "echoes_at",
    "fan_polygons",
    "fov_range_m",
    "ground_truth",
    "indoor",
    "lidar_fans",
    "line",
    "observable_region",
    "odometry",
    "polygon_set",
    "scenario",
    "select_echoes",
    "sensor_poses",
    "simulate_lidar",
    "simulate_ultrasonic",
    "street",
    "threshold_pa",
    "ultrasonic_fans",
    "vehicle_rig",
]
