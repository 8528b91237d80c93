"""Sensor models (paper Fig. 3): one reading in, one Fences set in the sensor frame out.

Importing this package registers the built-in models ``"lidar"`` and ``"ultrasonic"``;
:func:`get_model` builds one from a name and a parameter mapping.
"""

from fencesctl.sensors.acoustics import PistonRadiator
from fencesctl.sensors.base import Conversion, SensorModel, params_of_type, params_to_mapping
from fencesctl.sensors.breakpoints import adaptive_breakpoints, breakpoint_distance_m, cluster_offsets
from fencesctl.sensors.lidar import LidarModel, LidarParams
from fencesctl.sensors.registry import (
    ModelEntry,
    default_params,
    get_model,
    model_names,
    params_from_mapping,
    register_model,
    unregister_model,
)
from fencesctl.sensors.ultrasonic import UltrasonicModel, UltrasonicParams, directivity_angle_rad

__all__ = [
    "Conversion",
    "LidarModel",
    "LidarParams",
    "ModelEntry",
    "PistonRadiator",
    "SensorModel",
    "UltrasonicModel",
    "UltrasonicParams",
    "adaptive_breakpoints",
    "breakpoint_distance_m",
    "cluster_offsets",
    "default_params",
    "directivity_angle_rad",
    "get_model",
    "model_names",
    "params_from_mapping",
    "params_of_type",
    "params_to_mapping",
    "register_model",
    "unregister_model",
]
