"""Scenario simulator with ground truth (numpy, scipy, shapely only; no I/O).

Worlds are polygons (:mod:`~fencesctl.simulation.world`), scenarios put a vehicle on a closed
path through them (:mod:`~fencesctl.simulation.scenarios`, :mod:`~fencesctl.simulation.vehicle`),
the ground truth names the parking gaps (:mod:`~fencesctl.simulation.parking`) and the
corridor along the path (:mod:`~fencesctl.simulation.corridor`), and the sensors are simulated by exact ray casting (:mod:`~fencesctl.simulation.raycast`) with
the piston-radiator echo model for ultrasound (:mod:`~fencesctl.simulation.ultrasonic_echo`,
:mod:`~fencesctl.simulation.sensors`). Writing logs is :mod:`fencesctl.pipeline.simulate`'s job.
"""

from fencesctl.simulation.corridor import corridor
from fencesctl.simulation.parking import ParkingRow, parking_gaps, row_gaps, with_observed_fraction
from fencesctl.simulation.raycast import NO_EDGE, cast_fans, cast_rays
from fencesctl.simulation.scenarios import SCENARIOS, Scenario, car_park, indoor, parking, scenario, street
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
from fencesctl.simulation.world import (
    ObservedRegion,
    World,
    WorldObject,
    ground_truth,
    observable_region,
    polygon_set,
)

__all__ = [
    "NO_EDGE",
    "SCENARIOS",
    "Drive",
    "LidarScans",
    "LidarSpec",
    "ObservedRegion",
    "OdometryDrift",
    "ParkingRow",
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
    "corridor",
    "echoes_at",
    "fan_polygons",
    "fov_range_m",
    "ground_truth",
    "indoor",
    "lidar_fans",
    "line",
    "observable_region",
    "odometry",
    "parking",
    "parking_gaps",
    "polygon_set",
    "row_gaps",
    "scenario",
    "select_echoes",
    "sensor_poses",
    "simulate_lidar",
    "simulate_ultrasonic",
    "street",
    "threshold_pa",
    "ultrasonic_fans",
    "vehicle_rig",
    "with_observed_fraction",
]
