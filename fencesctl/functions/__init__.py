"""Functions on Fences: a parking-space finder and a driving corridor (no I/O, no grid access).

They read Fences only, so they run on fused sets and straight on sensor sets (the paper's
"sensors plugged directly to functions").
"""

from fencesctl.functions.corridor import Corridor, driving_corridor
from fencesctl.functions.params import (
    DEFAULT_SIZES,
    CorridorParams,
    ParkingParams,
    SpaceKind,
    SpaceSize,
    VehicleParams,
)
from fencesctl.functions.parking import (
    EDGES,
    SIDES,
    ParkingSpaces,
    find_parking_spaces,
    first_complete,
    suppress_overlaps,
)
from fencesctl.functions.scene import BOUND_CODES, FencesScene, SceneGeometry
from fencesctl.functions.trajectory import Stations, Trajectory

__all__ = [
    "BOUND_CODES",
    "DEFAULT_SIZES",
    "EDGES",
    "SIDES",
    "Corridor",
    "CorridorParams",
    "FencesScene",
    "ParkingParams",
    "ParkingSpaces",
    "SceneGeometry",
    "SpaceKind",
    "SpaceSize",
    "Stations",
    "Trajectory",
    "VehicleParams",
    "driving_corridor",
    "find_parking_spaces",
    "first_complete",
    "suppress_overlaps",
]
