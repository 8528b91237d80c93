"""Ready-made scenarios: a world of polygons, a closed path through it, a speed and a sensor rig.

- ``street``: a straight street with kerbs (low: ultrasound only), cars parked along both kerbs
  with free parking spaces between them (one car dark: no LiDAR return), posts on the
  pavements and building walls behind them; the vehicle drives down the right lane, turns,
  and drives back (the paper's parking and driving-path cases).
- ``car_park``: a walled car park (the wall is one polygon with a hole) with three rows of
  perpendicular bays, some empty with low wheel stops, one dark car, and a line of pillars; the
  vehicle drives the aisle loop.
- ``indoor``: a small robot in a building: rooms along the outer walls and a central block of
  rooms, doors (gaps in walls) to a ring corridor, furniture (a dark cabinet, a low shelf).
- ``parking``: a parking search: a kerb-side row of parallel-parked cars (0.5 m off the kerb,
  in a 2.3 m lane from the kerb to their flanks) with gaps of 7.0 m, 4.0 m (too short) and
  6.0 m on the right, a row of perpendicular bays (one empty bay, one
  double gap, one dark car) on the other side, driven past at 2.5 m/s (9 km/h) about 1.2 m
  from the parked cars' flanks, so that the side ultrasonic sensors see them; the vehicle
  starts against the west wall, drives east past the whole parallel row, turns and drives back
  west along the bays, and stops before the west wall (an open path of 163.4 m, 65.4 s).

Scenarios with parked cars name their parking rows (:class:`~fencesctl.simulation.parking.ParkingRow`);
the free gaps in them are part of the ground truth.

Worlds are laid out in a ``map`` frame; :meth:`Scenario.in_odom` moves everything into the
``odom`` frame, the true start pose of the vehicle (origin at the start, x along its heading).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import shapely
import shapely.affinity
from shapely.geometry import LineString, Point

from fencesctl.core.errors import FencesValidationError
from fencesctl.core.transforms import SE2
from fencesctl.core.truth import ParkingGaps, ParkingKind
from fencesctl.simulation.parking import ParkingRow, parking_gaps
from fencesctl.simulation.sensors import SensorRig, vehicle_rig
from fencesctl.simulation.vehicle import Drive, Path, arc, line
from fencesctl.simulation.world import World, WorldObject

HALF_TURN = math.pi
QUARTER_TURN = math.pi / 2


@dataclass(frozen=True, eq=False)
class Scenario:
    """A world, a closed path through it (both in ``map``), the speed and the rig.

    Args:
        name: scenario name.
        description: one line for summaries.
        world: the objects, in ``map``.
        path: the vehicle's base_link path, in ``map``.
        speed_m_s: constant speed along the path.
        rig: the vehicle and its sensors.
        default_duration_s: duration when none is asked for.
        parking_rows: the rows of parking places (for the parking-gap ground truth), in ``map``.
    """

    name: str
    description: str
    world: World
    path: Path
    speed_m_s: float
    rig: SensorRig
    default_duration_s: float = 30.0
    parking_rows: tuple[ParkingRow, ...] = ()

    @property
    def map_from_odom(self) -> SE2:
        """Pose of the ``odom`` frame in ``map``: the start pose of the path."""
        return self.path.start

    def in_odom(self) -> tuple[World, Drive]:
        """The world and the drive expressed in ``odom`` (the path starts at the origin, yaw 0)."""
        odom_from_map = self.map_from_odom.inverse()
        path = Path(SE2(), self.path.segments, self.path.closed_tolerance_m)
        return self.world.transformed(odom_from_map), Drive(path, self.speed_m_s)

    def parking_gaps_in_odom(self, world_odom: World | None = None) -> ParkingGaps:
        """The free gaps of the parking rows, in ``odom`` (``world_odom``: the world already moved there)."""
        odom_from_map = self.map_from_odom.inverse()
        world = world_odom if world_odom is not None else self.world.transformed(odom_from_map)
        return parking_gaps(tuple(r.transformed(odom_from_map) for r in self.parking_rows), world)


def _car(name: str, x: float, y: float, yaw: float, *, dark: bool = False) -> WorldObject:
    body = shapely.box(-2.05, -0.7, 2.05, 0.7).buffer(0.2, quad_segs=1)  # 4.5 x 1.8 m, chamfered
    placed = shapely.affinity.translate(shapely.affinity.rotate(body, yaw, use_radians=True, origin=(0, 0)), x, y)
    return WorldObject(name, "dark_car" if dark else "car", placed, lidar_returns=not dark)


def _post(name: str, x: float, y: float, radius_m: float = 0.1, material: str = "post") -> WorldObject:
    return WorldObject(name, material, Point(x, y).buffer(radius_m, quad_segs=2))


def _strip(
    name: str,
    a: tuple[float, float],
    b: tuple[float, float],
    thickness_m: float,
    material: str,
    *,
    low: bool = False,
    lidar_returns: bool = True,
) -> WorldObject:
    poly = LineString([a, b]).buffer(0.5 * thickness_m, cap_style="flat", join_style="mitre")
    return WorldObject(name, material, poly, lidar_returns=lidar_returns, low=low)


def _wall_with_doors(
    name: str,
    a: tuple[float, float],
    b: tuple[float, float],
    doors: list[tuple[float, float]],
    thickness_m: float = 0.2,
) -> list[WorldObject]:
    """Wall pieces from ``a`` to ``b`` leaving gaps ``[(from_m, to_m), ...]`` measured along it."""
    length = math.dist(a, b)
    ux, uy = (b[0] - a[0]) / length, (b[1] - a[1]) / length
    cuts = [0.0]
    for d0, d1 in sorted(doors):
        cuts += [d0, d1]
    cuts.append(length)
    out = []
    for i in range(0, len(cuts), 2):
        s0, s1 = cuts[i], cuts[i + 1]
        if s1 - s0 > 1e-6:
            p0 = (a[0] + ux * s0, a[1] + uy * s0)
            p1 = (a[0] + ux * s1, a[1] + uy * s1)
            out.append(_strip(f"{name}_{i // 2}", p0, p1, thickness_m, "wall"))
    return out


def _frame(name: str, x0: float, y0: float, x1: float, y1: float, thickness_m: float) -> WorldObject:
    """A closed wall around a rectangle: one polygon with a hole."""
    outer = shapely.box(x0 - thickness_m, y0 - thickness_m, x1 + thickness_m, y1 + thickness_m)
    return WorldObject(name, "wall", outer.difference(shapely.box(x0, y0, x1, y1)))


def street(*, lidar_beams: int = 321) -> Scenario:
    """A 100 m street with parked cars, parking gaps, kerbs, posts and walls (see module doc)."""
    objs: list[WorldObject] = []
    for side, sgn in (("south", -1.0), ("north", 1.0)):
        objs.append(_strip(f"kerb_{side}", (-8.0, sgn * 7.075), (108.0, sgn * 7.075), 0.15, "kerb", low=True))
        objs.append(_strip(f"wall_{side}", (-8.0, sgn * 10.15), (108.0, sgn * 10.15), 0.3, "wall"))
        objs.extend(_post(f"post_{side}_{i}", 6.0 + 12.0 * i, sgn * 8.0) for i in range(8))
    objs.append(_strip("wall_west", (-8.15, -10.3), (-8.15, 10.3), 0.3, "wall"))
    objs.append(_strip("wall_east", (108.15, -10.3), (108.15, 10.3), 0.3, "wall"))
    # south kerb: cars every 5.5 m, two 6.5 m free parking spaces (x 36.25..42.75 and 58.25..64.75)
    south = [12.0, 17.5, 23.0, 28.5, 34.0, 45.0, 50.5, 56.0, 67.0, 72.5, 78.0]
    objs.extend(_car(f"car_south_{i}", x, -6.0, 0.0) for i, x in enumerate(south))
    north = [14.0, 19.5, 25.0, 36.0, 41.5, 47.0, 52.5, 58.0, 71.0, 76.5]
    dark = {4}
    objs.extend(_car(f"car_north_{i}", x, 6.0, math.pi, dark=i in dark) for i, x in enumerate(north))
    path = Path(
        SE2(5.0, -3.0, 0.0),
        (line(90.0), arc(3.0, HALF_TURN), line(90.0), arc(3.0, HALF_TURN)),
    )
    rows = (
        ParkingRow("south", ParkingKind.PARALLEL, (-8.0, -7.0), (108.0, -7.0), 1.9, "kerb_south"),
        ParkingRow("north", ParkingKind.PARALLEL, (108.0, 7.0), (-8.0, 7.0), 1.9, "kerb_north"),
    )
    return Scenario(
        "street",
        "street with parked cars, two free parking spaces, kerbs, posts and walls",
        World("street", tuple(objs)),
        path,
        4.0,
        vehicle_rig(lidar_beams=lidar_beams),
        parking_rows=rows,
    )


def car_park(*, lidar_beams: int = 321) -> Scenario:
    """A 60 m x 40 m car park: three rows of bays, pillars, a dark car, wheel stops (see module doc)."""
    objs: list[WorldObject] = [_frame("outer_wall", 0.0, 0.0, 60.0, 40.0, 0.5)]
    bays = [8.0 + 2.5 * i + 1.25 for i in range(18)]
    rows = [
        ("south", 3.0, QUARTER_TURN, {3, 9, 10}),
        ("mid_a", 16.0, -QUARTER_TURN, {6, 14}),
        ("mid_b", 24.0, QUARTER_TURN, {1, 12}),
    ]
    rows.append(("north", 37.0, -QUARTER_TURN, {4, 11, 16}))
    for row, y, yaw, empty in rows:
        for i, x in enumerate(bays):
            if i in empty:
                if row == "south":
                    objs.append(
                        _strip(f"wheel_stop_{row}_{i}", (x - 0.9, 1.1), (x + 0.9, 1.1), 0.15, "wheel_stop", low=True)
                    )
                continue
            objs.append(_car(f"car_{row}_{i}", x, y, yaw, dark=(row == "mid_a" and i == 9)))
    objs.extend(
        WorldObject(f"pillar_{i}", "pillar", shapely.box(x - 0.3, 19.7, x + 0.3, 20.3))
        for i, x in enumerate([10.0, 20.0, 30.0, 40.0, 50.0])
    )
    path = Path(
        SE2(8.0, 9.5, 0.0),
        (
            line(44.0),
            arc(4.0, QUARTER_TURN),
            line(13.0),
            arc(4.0, QUARTER_TURN),
            line(44.0),
            arc(4.0, QUARTER_TURN),
            line(13.0),
            arc(4.0, QUARTER_TURN),
        ),
    )
    perpendicular = ParkingKind.PERPENDICULAR
    parking_rows = (  # back lines: the wall's inner face, or the cars' far ends in the middle rows
        ParkingRow("south", perpendicular, (8.0, 0.0), (53.0, 0.0), 5.25, "outer_wall"),
        ParkingRow("mid_a", perpendicular, (53.0, 18.25), (8.0, 18.25), 4.5),
        ParkingRow("mid_b", perpendicular, (8.0, 21.75), (53.0, 21.75), 4.5),
        ParkingRow("north", perpendicular, (53.0, 40.0), (8.0, 40.0), 5.25, "outer_wall"),
    )
    return Scenario(
        "car_park",
        "walled car park with rows of bays, empty bays with wheel stops, pillars and a dark car",
        World("car_park", tuple(objs)),
        path,
        3.0,
        vehicle_rig(lidar_beams=lidar_beams),
        parking_rows=parking_rows,
    )


def indoor(*, lidar_beams: int = 321) -> Scenario:
    """A 30 m x 20 m floor: rooms, doors and a ring corridor driven by a small robot (see module doc)."""
    objs: list[WorldObject] = [_frame("outer_wall", 0.0, 0.0, 30.0, 20.0, 0.2)]
    # rooms along the south and north outer walls; their corridor walls have one door per room
    objs += _wall_with_doors(
        "wall_south_rooms", (0.0, 3.0), (30.0, 3.0), [(4.0, 5.0), (10.0, 11.0), (16.5, 17.5), (24.0, 25.0)]
    )
    objs += _wall_with_doors("wall_north_rooms", (0.0, 17.0), (30.0, 17.0), [(5.0, 6.0), (13.0, 14.0), (22.0, 23.0)])
    for i, x in enumerate([8.0, 14.0, 20.0]):
        objs.append(_strip(f"partition_south_{i}", (x, 0.0), (x, 2.9), 0.1, "wall"))
    for i, x in enumerate([10.0, 18.0]):
        objs.append(_strip(f"partition_north_{i}", (x, 17.1), (x, 20.0), 0.1, "wall"))
    # central block of two rooms, doors facing the corridor
    objs += _wall_with_doors("block_south", (6.0, 6.0), (24.0, 6.0), [(3.0, 4.0), (13.0, 14.0)])
    objs += _wall_with_doors("block_north", (6.0, 14.0), (24.0, 14.0), [(5.0, 6.0)])
    objs += _wall_with_doors("block_west", (6.0, 5.9), (6.0, 14.1), [(3.5, 4.5)])
    objs += _wall_with_doors("block_east", (24.0, 5.9), (24.0, 14.1), [])
    objs.append(_strip("block_partition", (15.0, 6.1), (15.0, 13.9), 0.1, "wall"))
    objs.append(WorldObject("table_0", "table", shapely.box(9.0, 9.0, 11.0, 10.0)))
    objs.append(WorldObject("cabinet_0", "dark_cabinet", shapely.box(19.0, 12.8, 21.0, 13.6), lidar_returns=False))
    objs.append(WorldObject("shelf_0", "low_shelf", shapely.box(16.0, 6.4, 18.0, 6.8), low=True))
    objs.append(_post("column_0", 28.5, 10.0, 0.25, "column"))
    path = Path(
        SE2(6.0, 4.5, 0.0),
        (
            line(18.0),
            arc(1.5, QUARTER_TURN),
            line(8.0),
            arc(1.5, QUARTER_TURN),
            line(18.0),
            arc(1.5, QUARTER_TURN),
            line(8.0),
            arc(1.5, QUARTER_TURN),
        ),
    )
    rig = vehicle_rig(length_m=0.8, width_m=0.6, rear_overhang_m=0.2, lidar_beams=lidar_beams, ultrasonic_range_m=3.0)
    return Scenario(
        "indoor",
        "robot in a building: rooms, doors, ring corridor, furniture (dark cabinet, low shelf)",
        World("indoor", tuple(objs)),
        path,
        1.2,
        rig,
    )


def parking(*, lidar_beams: int = 321) -> Scenario:
    """A parking search past a kerb-side row and a row of bays, at 2.5 m/s (see module doc)."""
    objs: list[WorldObject] = [
        _strip("kerb_south", (-10.0, -4.475), (80.0, -4.475), 0.15, "kerb", low=True),
        _strip("wall_south", (-10.0, -6.15), (80.0, -6.15), 0.3, "wall"),
        _strip("wall_north", (-10.0, 12.9), (80.0, 12.9), 0.3, "wall"),
        _strip("wall_west", (-10.15, -6.3), (-10.15, 13.05), 0.3, "wall"),
        _strip("wall_east", (80.15, -6.3), (80.15, 13.05), 0.3, "wall"),
    ]
    # parallel row, 0.5 m off the kerb (face y = -4.4): a 2.3 m lane from the kerb to the cars'
    # flanks (y = -2.1), deep enough for a 2.2 m space; 1 m between bumpers, gaps of 7.0, 4.0, 6.0 m
    parallel = [5.0, 10.5, 16.0, 27.5, 33.0, 41.5, 47.0, 57.5, 63.0]
    objs.extend(_car(f"car_parallel_{i}", x, -3.0, 0.0) for i, x in enumerate(parallel))
    # perpendicular bays 2.5 m wide from x = 5 to 65, cars' fronts at y = 8 towards the aisle
    empty, dark = {5, 14, 15}, {9}
    objs.extend(
        _car(f"car_bay_{i}", 5.0 + 2.5 * i + 1.25, 10.25, -QUARTER_TURN, dark=i in dark)
        for i in range(24)
        if i not in empty
    )
    # a parking search passes the whole row: it starts against the west wall (rear bumper 0.5 m
    # off it), so the side sensors pass the west end's gap too, and ends facing that wall (front
    # 0.9 m off it) after the bays; no closing turn, which would not fit between the rows and the wall
    path = Path(SE2(-8.5, 0.0, 0.0), (line(78.5), arc(3.0, HALF_TURN), line(75.5)))
    rows = (
        ParkingRow("parallel", ParkingKind.PARALLEL, (-10.0, -4.4), (80.0, -4.4), 2.3, "kerb_south"),
        # the bays' row runs wall to wall like the kerb-side row: the free ground against the
        # north wall beyond the outer bays (x -10..5 and 65..80) is a gap of the row too
        ParkingRow("bays", ParkingKind.PERPENDICULAR, (80.0, 12.75), (-10.0, 12.75), 4.75, "wall_north"),
    )
    return Scenario(
        "parking",
        "parking search past parallel-parked cars (gaps 7.0 / 4.0 / 6.0 m) and perpendicular bays",
        World("parking", tuple(objs)),
        path,
        2.5,
        vehicle_rig(lidar_beams=lidar_beams),
        default_duration_s=65.5,
        parking_rows=rows,
    )


SCENARIOS: dict[str, Callable[..., Scenario]] = {
    "car_park": car_park,
    "indoor": indoor,
    "parking": parking,
    "street": street,
}
"""Scenario factories by name."""


def scenario(name: str, *, lidar_beams: int = 321) -> Scenario:
    """The scenario called ``name``.

    Raises:
        FencesValidationError: for an unknown name (the message lists the known ones).
    """
    try:
        factory = SCENARIOS[name]
    except KeyError:
        msg = f"unknown scenario {name!r}; known scenarios: {', '.join(sorted(SCENARIOS))}"
        raise FencesValidationError(msg) from None
    return factory(lidar_beams=lidar_beams)
