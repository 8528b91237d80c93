"""Core model: Fences, grids, transforms, readings, the contour kernel (numpy; OpenCV, shapely there)."""

from fencesctl.core.errors import (
    FencesError,
    FencesValidationError,
    LogReadError,
    OutputError,
    PipelineConfigError,
    ReadingError,
    SchemaError,
)
from fencesctl.core.fences import NO_PARENT, Contour, ContourClass, ContourKind, Fences, Label
from fencesctl.core.grid import GridSpec
from fencesctl.core.interpolation import interpolate, resample, segments
from fencesctl.core.readings import BeamStatus, LaserScanReading, StampedPose, UltrasonicReading
from fencesctl.core.transforms import SE2, interpolate_poses, interpolate_se2, wrap_angle, yaw_from_quaternion

__all__ = [
    "NO_PARENT",
    "SE2",
    "BeamStatus",
    "Contour",
    "ContourClass",
    "ContourKind",
    "Fences",
    "FencesError",
    "FencesValidationError",
    "GridSpec",
    "Label",
    "LaserScanReading",
    "LogReadError",
    "OutputError",
    "PipelineConfigError",
    "ReadingError",
    "SchemaError",
    "StampedPose",
    "UltrasonicReading",
    "interpolate",
    "interpolate_poses",
    "interpolate_se2",
    "resample",
    "segments",
    "wrap_angle",
    "yaw_from_quaternion",
]
