"""Functions on Fences: a parking-space finder and a driving corridor (no I/O, no grid access).

They read Fences only, so they run on fused sets and straight on sensor sets (the paper's
"sensors plugged directly to functions").
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from fencesctl.core.lazy import lazy_attributes

if TYPE_CHECKING:  # names load their module on first use (PEP 562): a command's --help stays light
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

_LAZY: dict[str, str] = {
    "Corridor": "corridor",
    "driving_corridor": "corridor",
    "DEFAULT_SIZES": "params",
    "CorridorParams": "params",
    "ParkingParams": "params",
    "SpaceKind": "params",
    "SpaceSize": "params",
    "VehicleParams": "params",
    "EDGES": "parking",
    "SIDES": "parking",
    "ParkingSpaces": "parking",
    "find_parking_spaces": "parking",
    "first_complete": "parking",
    "suppress_overlaps": "parking",
    "BOUND_CODES": "scene",
    "FencesScene": "scene",
    "SceneGeometry": "scene",
    "Stations": "trajectory",
    "Trajectory": "trajectory",
}


__getattr__ = lazy_attributes(__name__, _LAZY)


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
