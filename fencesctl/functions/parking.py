"""The parking-space finder on Fences (the paper's motivating function, section I).

"Parking assistants require regions near the vehicle that are shaped like a parking lot ...
fully contain free space and may be limited by obstacles, road markings or the field of
view ... connected to the vehicle by free space." :func:`find_parking_spaces` reads one
Fences set (fused, or sensor sets of a window joined) and the driven trajectory:

1. **Strips**: the path is cut into straight stretches (bending less than
   ``max_curvature_per_m``; nobody parks beside a tight turn), each extended ``lookahead_m``
   beyond both ends along its end heading (a gap ahead of the vehicle, or one running past
   where the path turns). Beside each stretch, on both sides, stations every
   ``lateral_step_m`` measure the *free reach*: how many cells of ``lateral_step_m`` outwards
   from the lane edge (``width/2 + min_lateral_m``) lie in the *safe* free space (free space
   minus obstacles grown by their sigma, :class:`~fencesctl.functions.scene.FencesScene`). A
   cell counts when its centre lies in the safe space shrunk by half the cell diagonal, so the
   whole cell is safe.
2. **Gaps**: a run of consecutive stations whose reach holds the kind's depth and ends
   within ``max_lateral_m`` + depth (something bounds it), split where the reach jumps by
   more than 3 cells between neighbours (a car's end: the lane beside a row of cars is not
   merged into the gap after it), at least the kind's length long. Its rectangle is pushed
   against what bounds the gap: its far side at the deepest reach that the stations of at
   least the kind's length hold side by side, its length all the consecutive stations that
   reach that deep (the largest that fits along the path at that depth). Not the run's
   smallest reach: where free space shallows out towards an end seen only at the field of
   view, that would pull the whole space out of the gap into the aisle.
3. **Exact refinement**: each end and the far side grow by up to 1.5 cells while the
   rectangle stays in the safe free space (shapely); then the rectangle is turned onto the
   obstacle boundary beyond its far side when that is within ``align_max_deg`` (turned about
   the middle of its far side, pushed out and shortened as needed, kept only if it still fits
   at the kind's length, then grown again exactly as above); a turn under 1 deg is not made,
   nor one onto a boundary whose segments disagree in direction (a jagged LiDAR wall).
4. **Checks**: every point of the space (a 0.25 m lattice and the corners) has free-space
   existence >= ``min_existence``; the space is reachable: the space shrunk by half the
   vehicle width meets the component of the safe free space shrunk by half the vehicle width
   that the trajectory runs through (free space wide enough for the vehicle; the ground the
   vehicle drove over counts as free, as body-mounted sensors do not see it).
5. **Bounds** from the vertex labels: nine probes per side find what lies just beyond it
   (``bound_probe_m``): an obstacle (line or grown zone), else the label of the nearest
   free-space edge (``obstacle`` / ``field_of_view``), else nothing (``open``); an obstacle
   polyline within ``obstacle_reach_m`` straight out also bounds the side (fused free space
   stops short of a car by its uncertain band), and an end is bounded by an obstacle beside
   the row within ``obstacle_reach_m`` beyond it wherever across the end it lies (a car whose
   end face the map lacks, its flank or corner mapped, still closes the gap). A space lies in a *gap*: no outer side (far,
   front, back) open, and ``obstacle_sides`` (default 2) of them bounded by an obstacle: two
   cars, or the kerb (wall) behind it and one car, the other end at the field of view. Free
   ground beside the end car of a row with nothing seen behind it, the lane in front of parked
   cars, a stretch of kerb that only the field of view delimits are not gaps.
   **In line with the row** (the paper's "shaped like a parking lot"): the near (aisle) side
   may lie at most ``max_protrusion_m`` beyond the aisle side of the obstacles just beyond
   its ends (the clearance kept from a kerb or wall the far side is pressed against not
   counted). Where free space stops short of the kerb (the field of view, a pocket a sensor
   did not see into), the far side stops there and the space is pulled out of the row into
   the aisle; a car parked in it would block the lane, so it is no parking space.
6. Overlapping candidates of one kind (the path may pass a gap twice) are merged: the larger
   space wins, others overlapping it by IoU > ``nms_iou`` are dropped.

Vectorised: one ``contains_xy`` over all stations x cells of a stretch and side, run
detection with numpy; shapely tests only the few candidate rectangles. The Python loops run
per straight stretch, per side, per candidate, never per cell or vertex.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray

from fencesctl.core.fences import Fences
from fencesctl.core.transforms import wrap_angle
from fencesctl.functions.params import ParkingParams, SpaceKind
from fencesctl.functions.scene import BOUND_CODES, FencesScene, SceneGeometry
from fencesctl.functions.trajectory import Stations, Trajectory

SIDES = ("left", "right")
"""Side code ``i`` is ``SIDES[i]`` (left of the driving direction = REP-103 +y)."""
EDGES = ("near", "far", "front", "back")
"""The four sides of a space: towards the lane, away from it, ahead (driving direction), behind."""
_EXISTENCE_STEP_M = 0.25
_MAX_JUMP_CELLS = 3
"""A far bound moving by more than 3 cells between neighbouring stations (a slope of 72 deg) ends a run."""
_LABEL_STEP_M = 0.1
_EDGE_INSET_M = 0.01
_MIN_TURN_RAD = math.radians(1.0)
"""Turns below 1 deg are not made: they move a 5.5 m space's corners by < 0.1 m (one search cell)."""
_MAX_TURN_SPREAD_RAD = math.radians(3.0)
"""The boundary directions beyond a far side must agree this well for a turn (median absolute deviation)."""
_ROW_BIN_M = 0.25
"""Bins along the row in which a neighbour's aisle side is sampled (:func:`_aisle_line`)."""
_OPEN = BOUND_CODES.index("open")
_OBSTACLE = BOUND_CODES.index("obstacle")


@dataclass(frozen=True, eq=False)
class ParkingSpaces:
    """Parking spaces, column-wise (C spaces).

    Args:
        corners: ``(C, 4, 2)`` corners, metres, in ``frame_id``: back-near, front-near,
            front-far, back-far (counter-clockwise for a space on the right, clockwise on the left).
        kind: ``(C,)`` :class:`SpaceKind` values.
        side: ``(C,)`` 0 left / 1 right of the path (:data:`SIDES`).
        length_m: ``(C,)`` length along the axis, the largest that fits (>= the kind's minimum).
        depth_m: ``(C,)`` depth of the reported rectangle (the kind's depth), metres.
        width_available_m: ``(C,)`` free depth from the far bound towards the lane, metres.
        min_existence: ``(C,)`` smallest free-space existence inside the space.
        bounds: ``(C, 4)`` codes into :data:`~fencesctl.functions.scene.BOUND_CODES` for the
            sides in :data:`EDGES` order.
        station_s_m: ``(C,)`` arc length of the station the space was found from.
        first_complete_ns: ``(C,)`` stamp of the first set in which the space was found.
        frame_id: frame of ``corners``.
    """

    corners: NDArray[np.float64]
    kind: tuple[SpaceKind, ...]
    side: NDArray[np.int8]
    length_m: NDArray[np.float64]
    depth_m: NDArray[np.float64]
    width_available_m: NDArray[np.float64]
    min_existence: NDArray[np.float64]
    bounds: NDArray[np.int8]
    station_s_m: NDArray[np.float64]
    first_complete_ns: NDArray[np.int64]
    frame_id: str = ""

    @property
    def size(self) -> int:
        """Number of spaces C."""
        return int(self.corners.shape[0])

    @property
    def polygons(self) -> NDArray[np.object_]:
        """``(C,)`` shapely polygons of the spaces."""
        if self.size == 0:
            return np.zeros(0, dtype=object)
        return np.asarray(shapely.polygons(self.corners), dtype=object)

    def bound_text(self, edge: str) -> list[str]:
        """What bounds side ``edge`` (one of :data:`EDGES`) of every space, as text."""
        j = EDGES.index(edge)
        return [BOUND_CODES[int(c)] for c in self.bounds[:, j]]

    def take(self, index: NDArray[np.int64]) -> ParkingSpaces:
        """The spaces at ``index``, in that order."""
        idx = np.asarray(index, dtype=np.int64)
        return ParkingSpaces(
            self.corners[idx],
            tuple(self.kind[i] for i in idx.tolist()),
            self.side[idx],
            self.length_m[idx],
            self.depth_m[idx],
            self.width_available_m[idx],
            self.min_existence[idx],
            self.bounds[idx],
            self.station_s_m[idx],
            self.first_complete_ns[idx],
            self.frame_id,
        )

    @classmethod
    def empty(cls, frame_id: str = "") -> ParkingSpaces:
        """No space."""
        z = np.zeros(0)
        return cls(
            np.zeros((0, 4, 2)), (), np.zeros(0, dtype=np.int8), z, z, z, z,
            np.zeros((0, 4), dtype=np.int8), z, np.zeros(0, dtype=np.int64), frame_id,
        )  # fmt: skip

    @staticmethod
    def concat(parts: list[ParkingSpaces]) -> ParkingSpaces:
        """Join several results (same frame)."""
        parts = [p for p in parts if p.size]
        if not parts:
            return ParkingSpaces.empty()
        return ParkingSpaces(
            np.concatenate([p.corners for p in parts]),
            tuple(k for p in parts for k in p.kind),
            np.concatenate([p.side for p in parts]),
            np.concatenate([p.length_m for p in parts]),
            np.concatenate([p.depth_m for p in parts]),
            np.concatenate([p.width_available_m for p in parts]),
            np.concatenate([p.min_existence for p in parts]),
            np.concatenate([p.bounds for p in parts]),
            np.concatenate([p.station_s_m for p in parts]),
            np.concatenate([p.first_complete_ns for p in parts]),
            parts[0].frame_id,
        )


def _rect_corners(
    origin: NDArray[np.float64],
    u: NDArray[np.float64],
    n: NDArray[np.float64],
    a0: NDArray[np.float64],
    a1: NDArray[np.float64],
    d0: NDArray[np.float64],
    d1: NDArray[np.float64],
) -> NDArray[np.float64]:
    """``(..., 4, 2)`` corners ``origin + a u + d n`` for ``a in [a0, a1]``, ``d in [d0, d1]`` (broadcast)."""
    o, uu, nn = origin[..., None, :], u[..., None, :], n[..., None, :]
    a = np.stack(np.broadcast_arrays(a0, a1, a1, a0), axis=-1)[..., None]
    d = np.stack(np.broadcast_arrays(d0, d0, d1, d1), axis=-1)[..., None]
    return np.asarray(o + a * uu + d * nn, dtype=np.float64)


def _fits(scene: FencesScene, corners: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Whether each rectangle of ``(..., 4, 2)`` corners lies inside the safe free space."""
    shape = corners.shape[:-2]
    flat = corners.reshape(-1, 4, 2)
    if flat.shape[0] == 0:
        return np.zeros(shape, dtype=bool)
    return np.asarray(shapely.contains(scene.safe, shapely.polygons(flat)), dtype=bool).reshape(shape)


def _lattice(corners: NDArray[np.float64], step_m: float) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Points on a lattice of about ``step_m`` inside each rectangle, corners included, and their rectangle."""
    p0, p1, p3 = corners[:, 0], corners[:, 1], corners[:, 3]
    la = np.hypot(*(p1 - p0).T)
    ld = np.hypot(*(p3 - p0).T)
    na = np.maximum(1, np.ceil(la / step_m)).astype(np.int64) + 1
    nd = np.maximum(1, np.ceil(ld / step_m)).astype(np.int64) + 1
    count = na * nd
    owner = np.repeat(np.arange(corners.shape[0]), count)
    local = np.arange(owner.size) - np.repeat(np.cumsum(count) - count, count)
    ia, idd = local % na[owner], local // na[owner]
    ta = ia / (na[owner] - 1)
    td = idd / (nd[owner] - 1)
    pts = p0[owner] + ta[:, None] * (p1 - p0)[owner] + td[:, None] * (p3 - p0)[owner]
    return pts, owner


def _reachable_region(scene: FencesScene, trajectory: Trajectory, half_width_m: float) -> shapely.Geometry:
    """Parts of the safe free space, shrunk by half the vehicle width, that the trajectory runs through.

    The ground the vehicle drove over counts as free (it was there): sensors mounted on the
    body (ultrasonic sensors in the bumpers) do not see the vehicle's own footprint.
    """
    if trajectory.size == 0 or scene.safe.is_empty:
        return shapely.Polygon()
    pts = trajectory.points
    path = shapely.linestrings(pts) if trajectory.size > 1 else shapely.points(pts[0])
    driven = shapely.buffer(path, half_width_m + 0.05, quad_segs=4)
    eroded = shapely.buffer(shapely.union(scene.safe, driven), -half_width_m, quad_segs=4)
    parts = shapely.get_parts(eroded)
    if parts.size == 0:
        return shapely.Polygon()
    touched = shapely.intersects(parts, path)
    region = shapely.union_all(parts[touched]) if np.any(touched) else shapely.Polygon()
    shapely.prepare(region)
    return region


def _iou(a: NDArray[np.object_], b: NDArray[np.object_]) -> NDArray[np.float64]:
    inter = shapely.area(shapely.intersection(a, b))
    union = shapely.area(a) + shapely.area(b) - inter
    return np.asarray(np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0), dtype=np.float64)


def _suppress(polygons: NDArray[np.object_], score: NDArray[np.float64], max_iou: float) -> NDArray[np.int64]:
    """Greedy merge: indices of kept polygons, largest score first; a polygon overlapping a kept one by IoU > max_iou is dropped."""
    order = np.argsort(-score, kind="stable")
    if order.size == 0:
        return order.astype(np.int64)
    tree = shapely.STRtree(polygons)
    left, right = tree.query(polygons, predicate="intersects")
    pair = left != right
    left, right = left[pair], right[pair]
    iou = _iou(polygons[left], polygons[right])
    heavy = iou > max_iou
    neighbours: dict[int, list[int]] = {}
    for i, j in zip(left[heavy].tolist(), right[heavy].tolist(), strict=True):
        neighbours.setdefault(i, []).append(j)
    dropped = np.zeros(polygons.size, dtype=bool)
    kept: list[int] = []
    for i in order.tolist():  # one iteration per surviving candidate, not per vertex
        if dropped[i]:
            continue
        kept.append(i)
        dropped[neighbours.get(i, [])] = True
    return np.asarray(kept, dtype=np.int64)


def _bounds(
    scene: FencesScene, corners: NDArray[np.float64], probe_m: float, obstacle_reach_m: float
) -> NDArray[np.int8]:
    """``(C, 4)`` bound codes of the sides in :data:`EDGES` order, by probing beyond each side.

    Nine probes along each side: what lies within ``probe_m`` beyond it (an obstacle, else the
    label of the free-space edge there, else nothing: open), and whether an obstacle polyline
    lies within ``obstacle_reach_m`` straight out (fused free space stops short of an obstacle
    by its uncertain band). The side takes the majority of the probes that found something.
    """
    c = corners.shape[0]
    out = np.full((c, 4), 2, dtype=np.int8)
    if c == 0:
        return out
    # side j runs between these corners; its outward normal points away from the centre
    ends = {"near": (0, 1), "far": (3, 2), "front": (1, 2), "back": (0, 3)}
    centre = corners.mean(axis=1)
    t = np.linspace(0.1, 0.9, 9)
    for j, edge in enumerate(EDGES):  # four sides, each vectorised over all spaces
        a, b = corners[:, ends[edge][0]], corners[:, ends[edge][1]]
        mid = 0.5 * (a + b)
        normal = mid - centre
        normal /= np.maximum(np.hypot(*normal.T), 1e-12)[:, None]
        # halfway out, reaching a whole probe: finds what lies from the side itself to 1.5 probes beyond
        pts = a[:, None, :] + t[None, :, None] * (b - a)[:, None, :] + 0.5 * probe_m * normal[:, None, :]
        codes = scene.boundary_label(pts.reshape(-1, 2), probe_m).reshape(c, t.size)
        if obstacle_reach_m > 0:
            r = np.arange(0.0, obstacle_reach_m + 1e-9, _LABEL_STEP_M)
            ray = pts[:, :, None, :] + r[None, None, :, None] * normal[:, None, None, :]
            dist, _ = scene.nearest_obstacle(ray.reshape(-1, 2))
            beyond = (dist.reshape(c, t.size, r.size) <= _LABEL_STEP_M).any(axis=2)
            codes = np.where(beyond, 0, codes).astype(np.int8)
        n_obstacle = (codes == 0).sum(axis=1)
        n_fov = (codes == 1).sum(axis=1)
        out[:, j] = np.where((n_obstacle == 0) & (n_fov == 0), 2, np.where(n_obstacle >= n_fov, 0, 1))
    return out


@dataclass(frozen=True)
class _Neighbours:
    """The obstacles just beyond the two ends of each of C spaces (see :func:`_neighbours`).

    Args:
        front: ``(C,)`` whether an obstacle lies within ``obstacle_reach_m`` beyond the front end.
        back: ``(C,)`` the same beyond the back end.
        protrusion_m: ``(C,)`` how far the near side lies beyond their aisle-side boundary (NaN: none).
    """

    front: NDArray[np.bool_]
    back: NDArray[np.bool_]
    protrusion_m: NDArray[np.float64]


def _neighbours(
    scene: FencesScene,
    corners: NDArray[np.float64],
    o: NDArray[np.float64],
    u: NDArray[np.float64],
    n: NDArray[np.float64],
    a0: NDArray[np.float64],
    a1: NDArray[np.float64],
    d_far: NDArray[np.float64],
    depth_m: float,
    lane_m: float,
    params: ParkingParams,
) -> _Neighbours:
    """The neighbours at each space's ends, and how far its near side sticks out beyond them.

    A neighbour is an obstacle beside the space's row just beyond an end: samples of obstacle
    contours beyond the end along the axis, between the lane (``lane_m`` from the path, the
    vehicle's own flank) and 0.3 m short of the far side (a kerb or wall behind the space is
    no neighbour). Within ``obstacle_reach_m`` it *bounds* that end, wherever across the end
    it lies: a car whose end face fusion left unmapped (seen only by an oblique ultrasonic
    arc) but whose flank or corner is mapped still closes the gap.

    Protrusion: the aisle-side boundary of a neighbour is its samples' shallowest depth per
    0.25 m bin along the row, up to ``obstacle_reach_m`` + 1 m beyond the end, the median over
    the bins (:func:`_aisle_line`: robust to an echo arc at a car's corner reaching towards the
    lane); of the two ends the one lying farther out counts (the lenient choice). When the far side is pressed against an obstacle's grown zone (most of
    nine probes along it within 1.5 search cells of the zone), the clearance the finder keeps
    there (``sigma_factor * sigma + clearance_m``, the median over those probes) is not
    counted against the space: it is as deep as the row lets it be. A far side that stops
    short of the kerb (where free space ends at the field of view) gets no allowance.
    Positive: the space sticks out into the aisle by that much.
    """
    c = o.shape[0]
    front = np.zeros(c, dtype=bool)
    back = np.zeros(c, dtype=bool)
    out = np.full(c, np.nan)
    if c == 0:
        return _Neighbours(front, back, out)
    reach = params.obstacle_reach_m
    zone_m = reach + 1.0
    # the kept clearance at the far side (back-far corner 3 to front-far corner 2)
    t = np.linspace(0.1, 0.9, 9)
    far_pts = corners[:, 3, None, :] + t[None, :, None] * (corners[:, 2] - corners[:, 3])[:, None, :]
    dist, sigma = scene.nearest_obstacle(far_pts.reshape(-1, 2))
    grow = (params.sigma_factor * sigma + params.clearance_m).reshape(c, t.size)
    slack = dist.reshape(c, t.size) - grow
    # pressed against the grown obstacle: within the refinement's reach (1.5 cells) of its zone
    tight = slack <= 1.5 * params.lateral_step_m
    allowance = np.zeros(c)
    most = tight.sum(axis=1) * 2 > t.size
    if np.any(most):
        allowance[most] = np.nanmedian(np.where(tight, grow, np.nan)[most], axis=1)
    for i in range(c):  # few candidates; each one KD-tree query
        half = 0.5 * (a1[i] - a0[i]) + zone_m
        centre = o[i] + 0.5 * (a0[i] + a1[i]) * u[i] + 0.5 * (lane_m + d_far[i]) * n[i]
        pts = scene.obstacle_points_near(centre, math.hypot(half, 0.5 * (d_far[i] - lane_m)) + 1e-6)
        if pts.shape[0] == 0:
            continue
        rel = pts - o[i]
        a = rel @ u[i]
        d = rel @ n[i]
        beside = (d >= lane_m) & (d <= d_far[i] - 0.3)
        ahead = beside & (a >= a1[i]) & (a <= a1[i] + zone_m)
        behind = beside & (a <= a0[i]) & (a >= a0[i] - zone_m)
        front[i] = bool(np.any(ahead & (a <= a1[i] + reach)))
        back[i] = bool(np.any(behind & (a >= a0[i] - reach)))
        lines = [_aisle_line(a[m] - a1[i], d[m]) for m in (ahead, behind) if np.any(m)]
        if lines:
            out[i] = min(lines) - (d_far[i] - depth_m) - allowance[i]
    return _Neighbours(front, back, out)


def _aisle_line(along_m: NDArray[np.float64], depth_m: NDArray[np.float64]) -> float:
    """The depth of a neighbour's aisle side from its obstacle samples: the median over 0.25 m bins along the row of each bin's shallowest sample.

    A car's flank runs along the row; the bins' minima follow it, and the median ignores the
    few bins where an echo arc at its corner reaches out towards the lane.
    """
    bins = np.floor(np.asarray(along_m) / _ROW_BIN_M).astype(np.int64)
    _, inverse = np.unique(bins, return_inverse=True)
    shallowest = np.full(int(inverse.max()) + 1, np.inf)
    np.minimum.at(shallowest, inverse, depth_m)
    return float(np.median(shallowest))


def _runs(ok: NDArray[np.bool_], cut: NDArray[np.bool_]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """First and last index of every run of True in ``ok`` (1-D), also split where ``cut[i]`` (between i and i + 1)."""
    prev_ok = np.concatenate([[False], ok[:-1] & ~cut])
    next_ok = np.concatenate([ok[1:] & ~cut, [False]])
    return np.flatnonzero(ok & ~prev_ok).astype(np.int64), np.flatnonzero(ok & ~next_ok).astype(np.int64)


def _longest_true(mask: NDArray[np.bool_]) -> tuple[int, int]:
    """First index and length of the longest run of True in ``mask`` (1-D); ``(0, 0)`` if none."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    if edges.size == 0:
        return 0, 0
    lengths = edges[1::2] - edges[::2]
    k = int(np.argmax(lengths))
    return int(edges[2 * k]), int(lengths[k])


def _deepest_span(reach: NDArray[np.int64], min_cells: int, min_stations: int) -> tuple[int, int, int]:
    """The deepest level of ``reach`` (cells) held by at least ``min_stations`` consecutive stations.

    ``reach`` is one run (every value >= ``min_cells``, at least ``min_stations`` long), so the
    level ``min_cells`` always qualifies; a level qualifies if any deeper one does, so a binary
    search over levels finds the deepest. Returns the first and last station (inclusive) of the
    longest stretch at that level, and the level.
    """
    lo, hi = min_cells, int(reach.max())
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if _longest_true(reach >= mid)[1] >= min_stations:
            lo = mid
        else:
            hi = mid - 1
    start, length = _longest_true(reach >= lo)
    return start, start + length - 1, lo


def _extended(st: Stations, lookahead_m: float, step_m: float) -> Stations:
    """``st`` with stations ``lookahead_m`` beyond both ends, straight along the end headings.

    A space ahead of the vehicle (seen by a forward sensor) or behind where the drive began
    lies beside these stations; reachability is still checked from the driven path itself.
    """
    k = round(lookahead_m / step_m)
    if k == 0 or st.size == 0:
        return st
    d = np.arange(1, k + 1) * step_m
    head = st.heading
    before = st.points[0] - d[::-1, None] * head[0]
    after = st.points[-1] + d[:, None] * head[-1]
    return Stations(
        np.concatenate([st.s_m[0] - d[::-1], st.s_m, st.s_m[-1] + d]),
        np.vstack([before, st.points, after]),
        np.concatenate([np.full(k, st.yaw_rad[0]), st.yaw_rad, np.full(k, st.yaw_rad[-1])]),
        np.concatenate([np.full(k, st.stamp_ns[0]), st.stamp_ns, np.full(k, st.stamp_ns[-1])]),
    )


def _take(st: Stations, i0: int, i1: int) -> Stations:
    """Stations ``i0..i1`` (inclusive)."""
    sl = slice(i0, i1 + 1)
    return Stations(st.s_m[sl], st.points[sl], st.yaw_rad[sl], st.stamp_ns[sl])


def _straight(st: Stations, max_curvature_per_m: float) -> NDArray[np.bool_]:
    """Stations where the path bends less than ``max_curvature_per_m`` (heading change per metre)."""
    if st.size < 2:
        return np.ones(st.size, dtype=bool)
    turn = np.abs(wrap_angle(np.diff(st.yaw_rad))) / np.maximum(np.diff(st.s_m), 1e-9)
    bend = np.maximum(np.concatenate([[0.0], turn]), np.concatenate([turn, [0.0]]))
    return np.asarray(bend <= max_curvature_per_m, dtype=bool)


def _free_reach(
    scene: FencesScene, st: Stations, sign: float, d_first: float, n_lateral: int, step: float
) -> NDArray[np.int64]:
    """``(S,)`` cells of safe free space outwards from the lane at each station (``n_lateral``: no end in reach).

    The cells are ``step`` wide, from ``d_first`` out along the side's normal; a cell counts as
    free when its centre lies in the safe free space shrunk by half the cell diagonal, so the
    whole cell lies in the safe free space.
    """
    inset = scene.safe_inset(step * math.sqrt(0.5))
    d = d_first + (np.arange(n_lateral) + 0.5) * step
    normal = st.left * sign
    pts = st.points[:, None, :] + d[None, :, None] * normal[:, None, :]
    free = np.asarray(shapely.contains_xy(inset, pts[..., 0], pts[..., 1]), dtype=bool).reshape(st.size, n_lateral)
    blocked = ~free
    return np.where(blocked.any(axis=1), np.argmax(blocked, axis=1), n_lateral).astype(np.int64)


def _refine(
    scene: FencesScene,
    o: NDArray[np.float64],
    u: NDArray[np.float64],
    n: NDArray[np.float64],
    a0: NDArray[np.float64],
    a1: NDArray[np.float64],
    d_far: NDArray[np.float64],
    depth_m: float,
    shifts: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Grow each end and push the far side outwards by the largest of ``shifts`` that still fits (exact test)."""
    k = shifts.size
    ones = np.ones(k)
    for which in ("front", "back", "far"):
        lo = a0[:, None] - (shifts if which == "back" else 0.0 * ones)
        hi = a1[:, None] + (shifts if which == "front" else 0.0 * ones)
        far = d_far[:, None] + (shifts if which == "far" else 0.0 * ones)
        fits = _fits(scene, _rect_corners(o[:, None], u[:, None], n[:, None], lo, hi, far - depth_m, far))
        best = np.where(fits.any(axis=1), k - 1 - np.argmax(fits[:, ::-1], axis=1), -1)
        got = np.where(best >= 0, shifts[np.maximum(best, 0)], 0.0)
        if which == "back":
            a0 = a0 - got
        elif which == "front":
            a1 = a1 + got
        else:
            d_far = d_far + got
    return a0, a1, d_far


def _boundary_turn(turn_rad: NDArray[np.float64]) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Whether the boundary beyond each space's far side gives it a direction, and the turn to it.

    ``turn_rad`` is ``(C, K)``: per space, the angle (modulo 90 deg, in [-45, 45) deg) from its
    axis to the obstacle segment nearest each of K probes (NaN: none within reach). The turn is
    their median; it counts only when at least 3 probes found a segment and they agree (median
    absolute deviation <= 3 deg): a boundary of short jagged segments, such as a wall a LiDAR
    hit at grazing incidence from afar, has no direction to turn onto.
    """
    found = np.isfinite(turn_rad)
    seen = found.sum(axis=1) >= 3
    med = np.zeros(turn_rad.shape[0])
    spread = np.full(turn_rad.shape[0], np.inf)
    if np.any(seen):
        med[seen] = np.nanmedian(turn_rad[seen], axis=1)
        spread[seen] = np.nanmedian(np.abs(turn_rad[seen] - med[seen, None]), axis=1)
    return seen & (spread <= _MAX_TURN_SPREAD_RAD), med


def _align(
    scene: FencesScene,
    o: NDArray[np.float64],
    u: NDArray[np.float64],
    n: NDArray[np.float64],
    a0: NDArray[np.float64],
    a1: NDArray[np.float64],
    d_far: NDArray[np.float64],
    depth_m: float,
    min_length_m: float,
    params: ParkingParams,
) -> tuple[NDArray[np.float64], ...]:
    """Turn each space onto the obstacle boundary beyond its far side when that is within ``align_max_deg``.

    The boundary's direction is the median (modulo 90 deg) of the obstacle segments nearest to
    points beyond the far side. A turned space is pushed out against the bound and shortened
    as needed (steps of ``lateral_step_m``); it replaces the straight one only if it still fits
    at the kind's minimum length.
    """
    c = o.shape[0]
    if c == 0 or params.align_max_deg == 0:
        return o, u, n, a0, a1, d_far
    t = np.linspace(0.1, 0.9, 9)
    along = a0[:, None] + t[None, :] * (a1 - a0)[:, None]
    probe = o[:, None, :] + along[..., None] * u[:, None, :] + (d_far[:, None, None] + 0.3) * n[:, None, :]
    direction = scene.obstacle_direction(probe.reshape(-1, 2), 1.0).reshape(c, t.size)
    yaw = np.arctan2(u[:, 1], u[:, 0])
    quarter = 0.5 * math.pi
    turn = (direction - yaw[:, None] + 0.5 * quarter) % quarter - 0.5 * quarter
    agreed, med = _boundary_turn(turn)
    limit = math.radians(params.align_max_deg)
    todo = np.flatnonzero(agreed & (np.abs(med) >= _MIN_TURN_RAD) & (np.abs(med) <= limit))
    if todo.size == 0:
        return o, u, n, a0, a1, d_far
    o, u, n, a0, a1, d_far = o.copy(), u.copy(), n.copy(), a0.copy(), a1.copy(), d_far.copy()
    step = params.lateral_step_m
    pushes = np.arange(-5, 11) * step  # the far side of the turned space: 0.5 m in to 1 m out
    for i in todo.tolist():  # few candidates; each tried at every push and length at once
        side = 1.0 if (n[i, 0] * -u[i, 1] + n[i, 1] * u[i, 0]) > 0 else -1.0
        cos, sin = math.cos(med[i]), math.sin(med[i])
        ui = np.array([cos * u[i, 0] - sin * u[i, 1], sin * u[i, 0] + cos * u[i, 1]])
        ni = np.array([-ui[1], ui[0]]) * side
        # turn about the middle of the far side, which stays against the bound
        far_mid = o[i] + 0.5 * (a0[i] + a1[i]) * u[i] + d_far[i] * n[i]
        centre = far_mid - d_far[i] * ni
        full = a1[i] - a0[i]
        lengths = np.arange(full, min_length_m - 1e-9, -2 * step)
        if lengths.size == 0:
            continue
        far = (d_far[i] + pushes)[None, :]
        half = 0.5 * lengths[:, None]
        corners = _rect_corners(
            centre[None, None, :], ui[None, None, :], ni[None, None, :],
            -half, half, far - depth_m, np.broadcast_to(far, (lengths.size, pushes.size)),
        )  # fmt: skip
        fits = _fits(scene, corners)
        if not fits.any():
            continue
        li = int(np.argmax(fits.any(axis=1)))  # the longest length that fits somewhere
        pi = int(pushes.size - 1 - np.argmax(fits[li, ::-1]))  # pushed out as far as it fits
        o[i], u[i], n[i] = centre, ui, ni
        a0[i], a1[i] = -0.5 * lengths[li], 0.5 * lengths[li]
        d_far[i] = d_far[i] + pushes[pi]
    return o, u, n, a0, a1, d_far


def _candidates(
    scene: FencesScene,
    trajectory: Trajectory,
    kind: SpaceKind,
    params: ParkingParams,
    region: shapely.Geometry,
    stamp_ns: int,
    frame_id: str,
) -> ParkingSpaces:
    size = params.sizes[kind]
    half_w = 0.5 * params.vehicle.width_m
    step = params.lateral_step_m
    every = trajectory.stations(step)
    d_first = half_w + params.min_lateral_m
    n_lateral = math.ceil((params.max_lateral_m + size.depth_m - d_first) / step)
    n_depth = math.ceil(size.depth_m / step - 1e-9)
    n_length = math.ceil(size.along_m / step - 1e-9) - 2  # the exact refinement adds up to 2 steps
    if every.size < 2 or n_lateral <= n_depth:
        return ParkingSpaces.empty(frame_id)
    parts: list[tuple[NDArray[np.float64], ...]] = []
    # each straight stretch of the path on its own, extended beyond both ends: a gap that goes
    # on past where the path turns is searched from the stretch that led to it
    s_first, s_last = _runs(_straight(every, params.max_curvature_per_m), np.zeros(every.size - 1, dtype=bool))
    for j0, j1 in zip(s_first.tolist(), s_last.tolist(), strict=True):
        if j1 - j0 < 1:
            continue
        st = _extended(_take(every, j0, j1), params.lookahead_m, step)
        for side_code, sign in ((0, 1.0), (1, -1.0)):
            reach = _free_reach(scene, st, sign, d_first, n_lateral, step)
            # 2. a gap: consecutive stations whose free reach holds the depth and ends within
            # reach, split where the far bound jumps (a car's end), so each run has one far
            # bound: the lane beside a row of cars is not merged into the gap after it
            ok = (reach >= n_depth) & (reach < n_lateral)
            first, last = _runs(ok, np.abs(np.diff(reach)) > _MAX_JUMP_CELLS)
            long_run = (last - first + 1) >= n_length
            for r0, r1 in zip(first[long_run].tolist(), last[long_run].tolist(), strict=True):
                k0, k1, far_cells = _deepest_span(reach[r0 : r1 + 1], n_depth, n_length)
                i0, i1 = r0 + k0, r0 + k1
                p0, p1 = st.points[i0], st.points[i1]
                chord = p1 - p0
                u = chord / max(float(np.hypot(*chord)), 1e-12)
                n = np.array([-u[1], u[0]]) * sign
                half_len = 0.5 * ((i1 - i0 + 1) * step)
                parts.append((
                    0.5 * (p0 + p1), u, n, np.array([-half_len, half_len]), np.array([d_first + far_cells * step]),
                    np.array([d_first]), np.array([float(side_code)]), np.array([float(st.s_m[(i0 + i1) // 2])]),
                ))  # fmt: skip
    if not parts:
        return ParkingSpaces.empty(frame_id)
    o = np.array([q[0] for q in parts])
    uu = np.array([q[1] for q in parts])
    nn = np.array([q[2] for q in parts])
    a0 = np.array([q[3][0] for q in parts])
    a1 = np.array([q[3][1] for q in parts])
    d_far = np.array([q[4][0] for q in parts])
    d_free = np.array([q[5][0] for q in parts])
    s_side = np.array([q[6][0] for q in parts]).astype(np.int8)
    s_station = np.array([q[7][0] for q in parts])
    # 3. exact: grow the ends and push the far side to the bound (the cells are conservative)
    shifts = np.arange(1, 4, dtype=np.float64) * (0.5 * step)
    a0, a1, d_far = _refine(scene, o, uu, nn, a0, a1, d_far, size.depth_m, shifts)
    turned = _align(scene, o, uu, nn, a0, a1, d_far, size.depth_m, size.along_m, params)
    moved = np.flatnonzero(np.any(turned[1] != uu, axis=1))
    o, uu, nn, a0, a1, d_far = turned
    if moved.size:  # a turned space was pushed and shortened in whole steps: grow it back exactly
        a0[moved], a1[moved], d_far[moved] = _refine(
            scene, o[moved], uu[moved], nn[moved], a0[moved], a1[moved], d_far[moved], size.depth_m, shifts
        )
    final = _rect_corners(o, uu, nn, a0, a1, d_far - size.depth_m, d_far)
    length = a1 - a0
    keep = _fits(scene, final) & (length >= size.along_m - 1e-9)
    # reachable: the space, shrunk by half the vehicle width, meets the driven component
    core = shapely.buffer(shapely.polygons(final), -(half_w - 1e-3), quad_segs=1, join_style="mitre")
    keep &= ~shapely.is_empty(core) & shapely.intersects(region, core)
    width_available = d_far - d_free
    # 5. bounds: a gap is delimited on its far side and both ends (obstacle or field of view),
    # by obstacles on at least obstacle_sides of them
    bounds = _bounds(scene, final, params.bound_probe_m, params.obstacle_reach_m)
    # an end is bounded by the neighbour beside the row beyond it, however little of it is mapped
    beside = _neighbours(scene, final, o, uu, nn, a0, a1, d_far, size.depth_m, half_w, params)
    bounds[beside.front, EDGES.index("front")] = _OBSTACLE
    bounds[beside.back, EDGES.index("back")] = _OBSTACLE
    outer = bounds[:, [EDGES.index("far"), EDGES.index("front"), EDGES.index("back")]]
    keep &= (outer != _OPEN).all(axis=1) & ((outer == _OBSTACLE).sum(axis=1) >= params.obstacle_sides)
    # shaped like a parking lot: in line with the neighbours, not sticking out into the aisle
    # (the far side stops where free space does: short of a kerb the sensors did not see
    # clear, it pulls the space out of the row)
    keep &= ~(beside.protrusion_m > params.max_protrusion_m + 1e-9)
    # 4. existence, on the survivors only (the costly check)
    min_ex = np.full(final.shape[0], -np.inf)
    if np.any(keep):
        # 1 cm inside: a side lying on the free-space edge (where the refinement stops) is
        # valued as the limit from inside, not by the scanline's parity on the edge itself
        e = _EDGE_INSET_M
        inner = _rect_corners(o, uu, nn, a0 + e, a1 - e, d_far - size.depth_m + e, d_far - e)
        pts, owner = _lattice(inner[keep], _EXISTENCE_STEP_M)
        ex = scene.existence_at(pts)
        lowest = np.full(int(keep.sum()), np.inf)
        np.minimum.at(lowest, owner, ex)
        min_ex[keep] = lowest
    keep &= min_ex >= params.min_existence
    if not np.any(keep):
        return ParkingSpaces.empty(frame_id)
    idx = np.flatnonzero(keep)
    # 6. the path may pass a gap twice: the larger of overlapping spaces wins
    polygons = np.asarray(shapely.polygons(final[idx]), dtype=object)
    kept = idx[_suppress(polygons, (length * width_available)[idx], params.nms_iou)]
    return ParkingSpaces(
        corners=final[kept],
        kind=(kind,) * kept.size,
        side=s_side[kept],
        length_m=length[kept],
        depth_m=np.full(kept.size, size.depth_m),
        width_available_m=width_available[kept],
        min_existence=min_ex[kept],
        bounds=bounds[kept],
        station_s_m=s_station[kept],
        first_complete_ns=np.full(kept.size, stamp_ns, dtype=np.int64),
        frame_id=frame_id,
    )


def find_parking_spaces(
    fences: Fences,
    trajectory: Trajectory,
    params: ParkingParams | None = None,
    *,
    geometry: SceneGeometry | None = None,
) -> ParkingSpaces:
    """Parking spaces in one Fences set, reachable from the driven trajectory (see the module docstring).

    Args:
        fences: a fused set, or sensor sets of a time window joined into one set; all in the
            trajectory's frame.
        trajectory: the driven ``base_link`` poses in ``fences.frame_id``.
        params: sizes, thresholds and search steps (defaults :class:`ParkingParams`).
        geometry: the free space and grown obstacles of ``fences`` made with ``params``'
            ``sigma_factor`` and ``clearance_m`` (:meth:`SceneGeometry.of`), when the caller
            has them already; computed here otherwise.

    Returns:
        The spaces whose far side is bounded (by an obstacle or the field of view), with
        ``first_complete_ns = fences.stamp_ns`` (see :func:`first_complete` for a series of sets).
    """
    params = params or ParkingParams()
    scene = FencesScene(fences, sigma_factor=params.sigma_factor, clearance_m=params.clearance_m, geometry=geometry)
    region = _reachable_region(scene, trajectory, 0.5 * params.vehicle.width_m)
    parts = [
        _candidates(scene, trajectory, kind, params, region, fences.stamp_ns, fences.frame_id) for kind in params.kinds
    ]
    out = ParkingSpaces.concat(parts)
    return out if out.size else ParkingSpaces.empty(fences.frame_id)


def first_complete(final: ParkingSpaces, earlier: list[ParkingSpaces], *, min_iou: float = 0.5) -> ParkingSpaces:
    """``final`` with ``first_complete_ns`` set to the earliest set in which each space was already found.

    A space counts as found in an earlier result when a space of the same kind there overlaps
    it with IoU >= ``min_iou``; results are taken in the order given (oldest first).
    """
    if final.size == 0:
        return final
    first = final.first_complete_ns.copy()
    polys = final.polygons
    for result in earlier:
        if result.size == 0:
            continue
        other = result.polygons
        tree = shapely.STRtree(other)
        i, j = tree.query(polys, predicate="intersects")
        same = np.array(
            [final.kind[a] == result.kind[b] for a, b in zip(i.tolist(), j.tolist(), strict=True)], dtype=bool
        )
        i, j = i[same] if same.size else i, j[same] if same.size else j
        good = _iou(polys[i], other[j]) >= min_iou
        np.minimum.at(first, i[good], result.first_complete_ns[j[good]])
    return ParkingSpaces(
        final.corners, final.kind, final.side, final.length_m, final.depth_m, final.width_available_m,
        final.min_existence, final.bounds, final.station_s_m, first, final.frame_id,
    )  # fmt: skip


def suppress_overlaps(spaces: ParkingSpaces, max_iou: float) -> NDArray[np.int64]:
    """Indices of the spaces kept when overlapping spaces of one kind are merged (largest area wins)."""
    if spaces.size == 0:
        return np.zeros(0, dtype=np.int64)
    polygons = spaces.polygons
    area = spaces.length_m * spaces.width_available_m
    kept: list[NDArray[np.int64]] = []
    kinds = np.array([k.value for k in spaces.kind])
    for kind in np.unique(kinds):
        idx = np.flatnonzero(kinds == kind)
        kept.append(idx[_suppress(polygons[idx], area[idx], max_iou)])
    return np.sort(np.concatenate(kept))
