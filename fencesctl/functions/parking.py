"""The parking-space finder on Fences (the paper's motivating function, section I).

"Parking assistants require regions near the vehicle that are shaped like a parking lot ...
fully contain free space and may be limited by obstacles, road markings or the field of
view ... connected to the vehicle by free space." :func:`find_parking_spaces` reads one
Fences set (fused, or sensor sets of a window joined) and the driven trajectory:

1. **Stations** every ``station_step_m`` along the trajectory; at each, on both sides, the
   rectangle's axis follows the driving direction, turned onto the nearest obstacle boundary
   when that boundary is within ``align_max_deg`` of it (modulo 90 deg, so the flank of a car
   in a perpendicular bay aligns too).
2. **Sideways search**: the minimum rectangle of each kind slides outwards from the lane
   (near side from ``width/2 + min_lateral_m`` to ``max_lateral_m``) in ``lateral_step_m``
   steps; the first contiguous run of placements lying inside the *safe* free space (free
   space minus obstacles grown by their sigma, :class:`~fencesctl.functions.scene.FencesScene`)
   is pushed to its outermost placement, against what bounds the gap. A run that reaches
   ``max_lateral_m`` has no far bound and is not a space.
3. **Largest rectangle**: the space grows along its axis at both ends, step by step, while it
   stays in safe free space (at most ``max_extension_m`` per end), and the free depth towards
   the lane is measured (``width_available_m``). The reported corners are the grown length at
   the kind's depth, against the far bound: the part of the free area a car parks in.
4. **Checks**: every point of the space (a 0.25 m lattice and the corners) has free-space
   existence >= ``min_existence``; the space is reachable: the space shrunk by half the
   vehicle width meets the component of the safe free space shrunk by half the vehicle width
   that the trajectory runs through (free space wide enough for the vehicle; the ground the
   vehicle drove over counts as free, as body-mounted sensors do not see it).
5. **Bounds** from the vertex labels: each side probes ``bound_probe_m`` beyond it; an
   obstacle (line or grown zone) or the label of the nearest free-space edge decides
   ``obstacle`` / ``field_of_view``; nothing within reach is ``open``. A space lies in a
   *gap*: its far side and both ends are bounded, at least one end by an obstacle (a car, a
   wall; the other may be the end of what the sensors saw). Free ground that goes on along
   the path (the aisle, the lane in front of a row of parked cars, a kerb with no car in
   sight) is not a gap, nor is a stretch that only the field of view delimits (a window of
   sensor sets ends everywhere at its field of view).
6. Overlapping candidates of one kind from neighbouring stations are merged: the larger space
   wins, others overlapping it by IoU > ``nms_iou`` are dropped.

Everything is vectorised over stations x sides x offsets (shapely 2 predicates on arrays of
rectangles); the only Python loop is the greedy merge over the surviving candidates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray

from fencesctl.core.fences import Fences
from fencesctl.functions.params import ParkingParams, SpaceKind
from fencesctl.functions.scene import BOUND_CODES, FencesScene
from fencesctl.functions.trajectory import Trajectory

SIDES = ("left", "right")
"""Side code ``i`` is ``SIDES[i]`` (left of the driving direction = REP-103 +y)."""
EDGES = ("near", "far", "front", "back")
"""The four sides of a space: towards the lane, away from it, ahead (driving direction), behind."""
_EXISTENCE_STEP_M = 0.25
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


def _first_run(fits: NDArray[np.bool_]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Per row of ``(R, K)``: first True column and the last column of that contiguous run (-1 if none)."""
    any_fit = fits.any(axis=1)
    lo = np.where(any_fit, np.argmax(fits, axis=1), -1)
    k = np.arange(fits.shape[1])
    after = (k[None, :] > lo[:, None]) & ~fits
    # first False after lo ends the run
    end = np.where(after.any(axis=1), np.argmax(after, axis=1), fits.shape[1])
    hi = np.where(any_fit, end - 1, -1)
    return lo.astype(np.int64), hi.astype(np.int64)


def _grow(scene: FencesScene, corners_at: NDArray[np.float64], steps: int) -> NDArray[np.int64]:
    """Number of consecutive fitting steps from the start of each row of ``(C, J, 4, 2)`` corners."""
    if steps == 0 or corners_at.shape[0] == 0:
        return np.zeros(corners_at.shape[0], dtype=np.int64)
    fits = _fits(scene, corners_at)
    stop = ~fits
    return np.where(stop.any(axis=1), np.argmax(stop, axis=1), steps).astype(np.int64)


def _extend(
    scene: FencesScene,
    o: NDArray[np.float64],
    u: NDArray[np.float64],
    n: NDArray[np.float64],
    a0: NDArray[np.float64],
    a1: NDArray[np.float64],
    d0: NDArray[np.float64],
    d1: NDArray[np.float64],
    direction: float,
    params: ParkingParams,
) -> NDArray[np.float64]:
    """How far each rectangle can grow at one end (``+1``: front, ``-1``: back) and stay in safe free space.

    Coarse steps of ``5 * lateral_step_m`` first, then fine steps of ``lateral_step_m`` from the
    last coarse step that fitted (the result is a multiple of ``lateral_step_m``, at most
    ``max_extension_m``).
    """
    fine = params.lateral_step_m
    coarse = 5 * fine
    n_coarse = int(params.max_extension_m // coarse)

    def tried(offsets: NDArray[np.float64]) -> NDArray[np.float64]:
        lo = a0[:, None] + (offsets if direction < 0 else 0.0) * direction
        hi = a1[:, None] + (offsets if direction > 0 else 0.0) * direction
        return _rect_corners(o[:, None], u[:, None], n[:, None], lo, hi, d0[:, None], d1[:, None])

    base = np.zeros(o.shape[0])
    if n_coarse:
        steps = np.arange(1, n_coarse + 1) * coarse
        grid = np.broadcast_to(steps, (o.shape[0], n_coarse)).astype(np.float64)
        base = np.asarray(_grow(scene, tried(grid), n_coarse) * coarse, dtype=np.float64)
    room = np.minimum(4, np.floor((params.max_extension_m - base) / fine + 1e-9)).astype(np.int64)
    n_fine = int(room.max(initial=0))
    if n_fine == 0:
        return base
    fine_steps = np.asarray(base[:, None] + np.arange(1, n_fine + 1)[None, :] * fine, dtype=np.float64)
    grown = _grow(scene, tried(fine_steps), n_fine)
    return np.asarray(base + np.minimum(grown, room) * fine, dtype=np.float64)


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


def _bounds(scene: FencesScene, corners: NDArray[np.float64], probe_m: float) -> NDArray[np.int8]:
    """``(C, 4)`` bound codes of the sides in :data:`EDGES` order, by probing beyond each side."""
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
        pts = a[:, None, :] + t[None, :, None] * (b - a)[:, None, :] + probe_m * normal[:, None, :]
        codes = scene.boundary_label(pts.reshape(-1, 2), probe_m).reshape(c, t.size)
        n_obstacle = (codes == 0).sum(axis=1)
        n_fov = (codes == 1).sum(axis=1)
        out[:, j] = np.where((n_obstacle == 0) & (n_fov == 0), 2, np.where(n_obstacle >= n_fov, 0, 1))
    return out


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
    st = trajectory.stations(params.station_step_m)
    if st.size == 0:
        return ParkingSpaces.empty(frame_id)
    step = params.lateral_step_m
    d_first = half_w + params.min_lateral_m
    offsets = np.arange(d_first, params.max_lateral_m + 1e-9, step)
    if offsets.size < 2:
        return ParkingSpaces.empty(frame_id)
    # rows: station x side
    origin = np.repeat(st.points, 2, axis=0)
    heading = np.repeat(st.heading, 2, axis=0)
    side = np.tile(np.array([0, 1], dtype=np.int8), st.size)
    sign = np.where(side == 0, 1.0, -1.0)
    normal = np.repeat(st.left, 2, axis=0) * sign[:, None]
    yaw = np.arctan2(heading[:, 1], heading[:, 0])
    probe = origin + normal * (d_first + size.depth_m)
    obstacle_dir = scene.obstacle_direction(probe, params.max_lateral_m)
    quarter = 0.5 * math.pi
    turn = (obstacle_dir - yaw + 0.5 * quarter) % quarter - 0.5 * quarter  # into [-45, 45) deg
    align = np.isfinite(turn) & (np.abs(turn) <= math.radians(params.align_max_deg))
    yaw = np.where(align, yaw + np.nan_to_num(turn), yaw)
    u = np.column_stack([np.cos(yaw), np.sin(yaw)])
    normal = np.column_stack([-u[:, 1], u[:, 0]]) * sign[:, None]
    half_len = 0.5 * size.along_m
    a0 = np.full(origin.shape[0], -half_len)
    a1 = np.full(origin.shape[0], half_len)
    # 2. slide outwards: (rows, K) placements
    corners = _rect_corners(
        origin[:, None, :], u[:, None, :], normal[:, None, :],
        a0[:, None], a1[:, None], offsets[None, :], offsets[None, :] + size.depth_m,
    )  # fmt: skip
    lo, hi = _first_run(_fits(scene, corners))
    ok = (lo >= 0) & (hi < offsets.size - 1)  # a run to the end has no far bound
    rows = np.flatnonzero(ok)
    if rows.size == 0:
        return ParkingSpaces.empty(frame_id)
    o, uu, nn, s_side = origin[rows], u[rows], normal[rows], side[rows]
    d_near = offsets[hi[rows]]
    d_far = d_near + size.depth_m
    d_free = offsets[lo[rows]]
    a0, a1 = a0[rows], a1[rows]
    # reachable: the minimum space, shrunk by half the vehicle width, meets the driven component
    minimum = _rect_corners(o, uu, nn, a0, a1, d_near, d_far)
    core = shapely.buffer(shapely.polygons(minimum), -(half_w - 1e-3), quad_segs=1, join_style="mitre")
    reachable = ~shapely.is_empty(core) & shapely.intersects(region, core)
    sel = np.flatnonzero(reachable)
    o, uu, nn, s_side, rows = o[sel], uu[sel], nn[sel], s_side[sel], rows[sel]
    d_near, d_far, d_free, a0, a1, minimum = d_near[sel], d_far[sel], d_free[sel], a0[sel], a1[sel], minimum[sel]
    # 3. grow at the front, then at the back (coarse steps, then fine ones)
    a1 = a1 + _extend(scene, o, uu, nn, a0, a1, d_near, d_far, +1.0, params)
    a0 = a0 - _extend(scene, o, uu, nn, a0, a1, d_near, d_far, -1.0, params)
    final = _rect_corners(o, uu, nn, a0, a1, d_near, d_far)
    # the grown rectangle must still fit (growth was tested per end) and the free depth towards the lane
    deep = _fits(scene, _rect_corners(o, uu, nn, a0, a1, d_free, d_far))
    width_available = np.where(deep, d_far - d_free, size.depth_m)
    still = _fits(scene, final)
    final = np.where(still[:, None, None], final, minimum)
    length = np.where(still, a1 - a0, size.along_m)
    # 5. bounds: a space lies in a gap, bounded at its far side and at both ends; free ground
    # going on along the path is the lane
    bounds = _bounds(scene, final, params.bound_probe_m)
    front, back = bounds[:, EDGES.index("front")], bounds[:, EDGES.index("back")]
    keep = (front != _OPEN) & (back != _OPEN) & ((front == _OBSTACLE) | (back == _OBSTACLE))
    keep &= bounds[:, EDGES.index("far")] != _OPEN
    # 4. existence, on the survivors only (the costly check)
    min_ex = np.full(final.shape[0], -np.inf)
    if np.any(keep):
        pts, owner = _lattice(final[keep], _EXISTENCE_STEP_M)
        ex = scene.existence_at(pts)
        lowest = np.full(int(keep.sum()), np.inf)
        np.minimum.at(lowest, owner, ex)
        min_ex[keep] = lowest
    keep &= min_ex >= params.min_existence
    if not np.any(keep):
        return ParkingSpaces.empty(frame_id)
    idx = np.flatnonzero(keep)
    # 6. merge neighbours: the largest space of a group wins
    polygons = np.asarray(shapely.polygons(final[idx]), dtype=object)
    kept = idx[_suppress(polygons, (length * width_available)[idx], params.nms_iou)]
    chosen = final[kept]
    return ParkingSpaces(
        corners=chosen,
        kind=(kind,) * kept.size,
        side=s_side[kept],
        length_m=length[kept],
        depth_m=np.full(kept.size, size.depth_m),
        width_available_m=width_available[kept],
        min_existence=min_ex[kept],
        bounds=bounds[kept],
        station_s_m=st.s_m[rows[kept] // 2],
        first_complete_ns=np.full(kept.size, stamp_ns, dtype=np.int64),
        frame_id=frame_id,
    )


def find_parking_spaces(fences: Fences, trajectory: Trajectory, params: ParkingParams | None = None) -> ParkingSpaces:
    """Parking spaces in one Fences set, reachable from the driven trajectory (see the module docstring).

    Args:
        fences: a fused set, or sensor sets of a time window joined into one set; all in the
            trajectory's frame.
        trajectory: the driven ``base_link`` poses in ``fences.frame_id``.
        params: sizes, thresholds and search steps (defaults :class:`ParkingParams`).

    Returns:
        The spaces whose far side is bounded (by an obstacle or the field of view), with
        ``first_complete_ns = fences.stamp_ns`` (see :func:`first_complete` for a series of sets).
    """
    params = params or ParkingParams()
    scene = FencesScene(fences, sigma_factor=params.sigma_factor, clearance_m=params.clearance_m)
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
