"""Core model: Fences, grids, transforms, readings, the contour kernel (numpy; OpenCV, shapely there).

The errors import with the package; every other name loads its module on first use (PEP 562),
so that a command's ``--help`` and the error types do not pull in numpy, OpenCV and shapely.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from fencesctl.core.errors import (
    FencesError,
    FencesValidationError,
    LogReadError,
    OutputError,
    PipelineConfigError,
    ReadingError,
    SchemaError,
)
from fencesctl.core.lazy import lazy_attributes

if TYPE_CHECKING:
    from fencesctl.core.fences import NO_PARENT, Contour, ContourClass, ContourKind, Fences, Label
    from fencesctl.core.grid import GridSpec
    from fencesctl.core.interpolation import interpolate, resample, segments
    from fencesctl.core.readings import BeamStatus, LaserScanReading, StampedPose, UltrasonicReading
    from fencesctl.core.transforms import SE2, interpolate_poses, interpolate_se2, wrap_angle, yaw_from_quaternion

_LAZY: dict[str, str] = {
    **dict.fromkeys(("NO_PARENT", "Contour", "ContourClass", "ContourKind", "Fences", "Label"), "fences"),
    "GridSpec": "grid",
    **dict.fromkeys(("interpolate", "resample", "segments"), "interpolation"),
    **dict.fromkeys(("BeamStatus", "LaserScanReading", "StampedPose", "UltrasonicReading"), "readings"),
    **dict.fromkeys(("SE2", "interpolate_poses", "interpolate_se2", "wrap_angle", "yaw_from_quaternion"), "transforms"),
}


__getattr__ = lazy_attributes(__name__, _LAZY)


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
