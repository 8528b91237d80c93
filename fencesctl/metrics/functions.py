"""Scores of the functions on Fences against a simulated scene's ground truth (pure functions).

**Parking** (issue #15): a found space *matches* a true gap of its kind when all of these hold:

* it lies *in* the gap: at least ``inside_share`` (0.95) of its area inside the gap's rectangle
  opened by ``aisle_m`` (0.5 m) towards the aisle - the side a car enters from, where nothing
  stands; the ends (the neighbouring cars) and the back line (kerb, wall) are not opened;
* it lies on no true object: its overlap with the truth's objects (cars, kerbs, walls) is at
  most ``overlap_tolerance_m2`` (0.01 m2). A space on a car or a kerb never matches;
* its IoU with the gap's *best-fitting rectangle* is at least ``min_iou`` (0.5).

The best-fitting rectangle is the rectangle a correct space of the found one's size would be in
that gap: axis-aligned in the gap's frame, as long as the found space (capped at the gap's
length) and as deep (capped at the gap's depth), placed inside the gap where it overlaps the
found space most (its centre is the found space's centre clamped to where the rectangle stays
inside the gap; for an axis-aligned space that is the exact optimum, the overlap being a product
of two 1-D overlaps). Why not the gap's whole rectangle: a gap is often longer than one space
(the end of a row, a double gap) and a finder reports the largest rectangle *the map* shows, so
IoU against the whole gap would reject a correct single-car space in any gap longer than about
twice its length, and reward one that sprawls over the neighbouring cars. Against the fitted
rectangle the IoU measures what is left: position across the row (a space pushed out into the
aisle, or half onto the kerb) and orientation (a turned space leaves its rectangle); the two
conditions above catch a space that is too long (it overlaps the cars or leaves the gap).

Precision = matched spaces / found spaces. Recall = gaps with a match / gaps *large enough*:
gaps in which the region the rig could see free **for every obstacle class** holds a rectangle
of the kind's size (:func:`seen_free_region`: the truth's ``observable`` region intersected with
``observable_low``, where low objects such as kerbs could be seen, minus the true objects;
measured by :func:`gap_room`'s own geometry, so that "large enough" and the room a bench reports
agree). That is what "every true gap large enough is found" means for a function on Fences: a
safe map is free only where every class was seen free (fusion's rule: a LiDAR plane over a kerb
proves nothing about the kerb), so no function on any map of that drive can find a gap the rig
never saw free for every class, and counting such gaps measures the rig, not the function.
``parking_recall_all_long_enough`` keeps the older denominator beside it (gaps at least the
kind's length and, where the truth knows it, at least half inside the observable region of
*any* sensor, LiDAR or ultrasound): lower wherever a rig leaves gaps unseen for some class (the
parking scene's bays, whose back wall lies beyond the side ultrasonic sensors' range), so that
nobody reads the new recall as covering them. ``spaces_on_obstacles`` counts found spaces that
overlap a true object by more than ``overlap_tolerance_m2``: the safety count.

**Without drift** (:func:`placed_without_drift`, the ``local_*`` scores of a log with a true
trajectory): each space moved by the odometry error at the time it was found, then scored the
same way: a driver-assistance function works relative to the vehicle, and this separates its
errors from the drift the map accumulated since the start (identical to the plain scores on a
drift-free log).

**Corridor**: the distance of every obstacle-bounded boundary point of the found corridor to
the true corridor boundary (the truth's left and right boundary polylines, broken where a side
has no obstacle): median, 90th percentile and mean, in metres. Found boundary points ending
at the field of view claim no obstacle and are not scored.

**Room in each gap** (:func:`gap_room`, the diagnosis when a gap is missed): the share of the
gap's rectangle inside the given free space, and the longest rectangle of the kind's depth,
parallel to the row, inside the gap opened by ``aisle_m`` towards the aisle (where a matching
space may lie), that the free space holds (sampled in 0.1 m cells in the gap's frame). A gap whose room is below the kind's minimum length cannot be
found from that free space, whatever the finder does. Both include odometry drift when the
log has it: the Fences and the truth share the frame the drive started in.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, fields

import numpy as np
import shapely
from numpy.typing import NDArray

from fencesctl.core.truth import GroundTruth, ParkingGaps
from fencesctl.functions.params import SpaceSize
from fencesctl.metrics.geometry import polygon_set_geometry

MIN_IOU = 0.5
"""Least IoU of a match with the gap's best-fitting rectangle (issue #15)."""
INSIDE_SHARE = 0.95
"""Least share of a matching space inside the gap opened towards the aisle."""
AISLE_OPEN_M = 0.5
"""How far a gap counts as open towards the aisle, metres."""
OVERLAP_TOLERANCE_M2 = 0.01
"""Overlap of a space with true objects not counted, m2."""


@dataclass(frozen=True)
class ParkingMetrics:
    """Precision / recall of found parking spaces (see the module docstring).

    ``parking_gaps_large_enough`` / ``parking_found_gaps`` / ``parking_recall``: over the gaps a
    rectangle of the kind's size fits in where the rig could see free for every obstacle class;
    ``parking_gaps_long_enough`` / ``parking_found_long_enough_gaps`` /
    ``parking_recall_all_long_enough``: over every gap at least the kind's length and half
    observed by any sensor (the older, rig-blind denominator).
    """

    parking_spaces_found: int
    parking_gaps_true: int
    parking_gaps_large_enough: int
    parking_matched_spaces: int
    parking_found_gaps: int
    parking_precision: float
    parking_recall: float
    spaces_on_obstacles: int
    parking_mean_iou: float
    parking_gaps_long_enough: int
    parking_found_long_enough_gaps: int
    parking_recall_all_long_enough: float

    def as_dict(self) -> dict[str, float | int]:
        """Plain data (JSON, Parquet)."""
        return asdict(self)


@dataclass(frozen=True)
class CorridorMetrics:
    """Corridor boundary error against the true corridor (see the module docstring)."""

    corridor_points_scored: int
    corridor_boundary_error_median_m: float
    corridor_boundary_error_p90_m: float
    corridor_boundary_error_mean_m: float

    def as_dict(self) -> dict[str, float | int]:
        """Plain data (JSON, Parquet)."""
        return asdict(self)


def _iou(a: NDArray[np.object_], b: NDArray[np.object_]) -> NDArray[np.float64]:
    inter = shapely.area(shapely.intersection(a, b))
    union = shapely.area(a) + shapely.area(b) - inter
    return np.asarray(np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0), dtype=np.float64)


def _gap_frames(gaps: ParkingGaps) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """``(G, 2)`` back-start corner, unit vector along the row and unit vector towards the aisle."""
    corners = gaps.corners_m()
    along = np.column_stack([np.cos(gaps.yaw_rad), np.sin(gaps.yaw_rad)])
    aisle = np.column_stack([-along[:, 1], along[:, 0]])
    return corners[:, 0], along, aisle


def best_fitting_rectangles(
    spaces: NDArray[np.object_], gaps: ParkingGaps, gap_index: NDArray[np.int64]
) -> NDArray[np.object_]:
    """For each space and the gap ``gap_index`` it is scored against: the gap's best-fitting rectangle.

    The rectangle lies in the gap, axis-aligned in the gap's frame, as long as the space (at
    most the gap's length) and as deep (at most the gap's depth), its centre the space's
    centre clamped to where it stays inside the gap (see the module docstring).

    Args:
        spaces: ``(P,)`` polygons (rectangles; any polygon is measured by its oriented envelope).
        gaps: the true gaps.
        gap_index: ``(P,)`` index of the gap each space is scored against.
    """
    gi = np.asarray(gap_index, dtype=np.int64)
    if gi.size == 0:
        return np.zeros(0, dtype=object)
    origin, along, aisle = _gap_frames(gaps)
    o, u, v = origin[gi], along[gi], aisle[gi]
    env = shapely.oriented_envelope(np.asarray(spaces, dtype=object))
    ring = shapely.get_coordinates(shapely.get_exterior_ring(env)).reshape(gi.size, 5, 2)[:, :4]
    side_a, side_b = ring[:, 1] - ring[:, 0], ring[:, 2] - ring[:, 1]
    # which side of the space runs along the row: the one more parallel to the gap's axis
    a_along = np.abs(np.einsum("ij,ij->i", side_a, u)) >= np.abs(np.einsum("ij,ij->i", side_b, u))
    len_a, len_b = np.hypot(*side_a.T), np.hypot(*side_b.T)
    length = np.minimum(np.where(a_along, len_a, len_b), gaps.length_m[gi])
    depth = np.minimum(np.where(a_along, len_b, len_a), gaps.depth_m[gi])
    rel = ring.mean(axis=1) - o
    cu = np.clip(np.einsum("ij,ij->i", rel, u), 0.5 * length, gaps.length_m[gi] - 0.5 * length)
    cv = np.clip(np.einsum("ij,ij->i", rel, v), 0.5 * depth, gaps.depth_m[gi] - 0.5 * depth)
    su = np.array([-0.5, 0.5, 0.5, -0.5])[None, :] * length[:, None]
    sv = np.array([-0.5, -0.5, 0.5, 0.5])[None, :] * depth[:, None]
    pts = o[:, None, :] + (cu[:, None] + su)[..., None] * u[:, None, :] + (cv[:, None] + sv)[..., None] * v[:, None, :]
    return np.asarray(shapely.polygons(pts), dtype=object)


def open_gap_rectangles(gaps: ParkingGaps, aisle_m: float) -> NDArray[np.object_]:
    """``(G,)`` the gaps' rectangles extended by ``aisle_m`` towards the aisle (where a space may lie)."""
    if not len(gaps):
        return np.zeros(0, dtype=object)
    corners = gaps.corners_m().copy()
    _, _, aisle = _gap_frames(gaps)
    corners[:, 2:] += aisle_m * aisle[:, None, :]
    return np.asarray(shapely.polygons(corners), dtype=object)


@dataclass(frozen=True, eq=False)
class SpaceGapPairs:
    """Every (found space, true gap) pair of the same kind that intersect, scored (P pairs).

    Args:
        space: ``(P,)`` index of the found space.
        gap: ``(P,)`` index of the gap.
        inside_share: ``(P,)`` share of the space's area inside the gap opened towards the aisle.
        iou: ``(P,)`` IoU of the space with the gap's best-fitting rectangle.
        on_object: ``(P,)`` whether the space overlaps a true object beyond the tolerance.
        matched: ``(P,)`` whether the pair is a match (see the module docstring).
    """

    space: NDArray[np.int64]
    gap: NDArray[np.int64]
    inside_share: NDArray[np.float64]
    iou: NDArray[np.float64]
    on_object: NDArray[np.bool_]
    matched: NDArray[np.bool_]


def space_overlap_m2(spaces: NDArray[np.object_], truth: GroundTruth) -> NDArray[np.float64]:
    """``(C,)`` area of each found space on the truth's objects (cars, kerbs, walls), m2."""
    spaces = np.asarray(spaces, dtype=object).reshape(-1)
    if spaces.size == 0 or not truth.obstacles.n_polygons:
        return np.zeros(spaces.size)
    solid = polygon_set_geometry(truth.obstacles)
    return np.asarray(shapely.area(shapely.intersection(spaces, solid)), dtype=np.float64)


def space_gap_pairs(
    spaces: NDArray[np.object_],
    kinds: Sequence[str],
    truth: GroundTruth,
    *,
    min_iou: float = MIN_IOU,
    inside_share: float = INSIDE_SHARE,
    aisle_m: float = AISLE_OPEN_M,
    overlap_tolerance_m2: float = OVERLAP_TOLERANCE_M2,
) -> SpaceGapPairs:
    """Score every same-kind (space, gap) pair that intersect (arguments as :func:`parking_metrics`)."""
    gaps = truth.parking_gaps
    spaces = np.asarray(spaces, dtype=object).reshape(-1)
    c, g = int(spaces.size), len(gaps)
    none = np.zeros(0, dtype=np.int64)
    if not (c and g):
        z = np.zeros(0)
        return SpaceGapPairs(none, none, z, z, np.zeros(0, dtype=bool), np.zeros(0, dtype=bool))
    on_object = space_overlap_m2(spaces, truth) > overlap_tolerance_m2
    gap_polys = np.asarray(shapely.polygons(gaps.corners_m()), dtype=object)
    open_polys = open_gap_rectangles(gaps, aisle_m)
    gap_kinds = np.array([k.value for k in gaps.kinds], dtype=object)
    found_kinds = np.array(list(kinds), dtype=object)
    si = np.repeat(np.arange(c), g)
    gi = np.tile(np.arange(g), c)
    same = found_kinds[si] == gap_kinds[gi]
    si, gi = si[same], gi[same]
    near = np.asarray(shapely.intersects(spaces[si], gap_polys[gi]), dtype=bool)
    si, gi = si[near], gi[near]
    a = spaces[si]
    share = np.asarray(shapely.area(shapely.intersection(a, open_polys[gi])), dtype=np.float64) / np.maximum(
        np.asarray(shapely.area(a), dtype=np.float64), 1e-12
    )
    iou = _iou(a, best_fitting_rectangles(a, gaps, gi))
    matched = (share >= inside_share) & (iou >= min_iou) & ~on_object[si]
    return SpaceGapPairs(si.astype(np.int64), gi.astype(np.int64), share, iou, on_object[si], matched)


def parking_metrics(
    spaces: NDArray[np.object_],
    kinds: Sequence[str],
    truth: GroundTruth,
    sizes: Mapping[str, SpaceSize],
    *,
    min_iou: float = MIN_IOU,
    inside_share: float = INSIDE_SHARE,
    aisle_m: float = AISLE_OPEN_M,
    overlap_tolerance_m2: float = OVERLAP_TOLERANCE_M2,
) -> ParkingMetrics:
    """Score found spaces (shapely polygons and their kinds) against ``truth.parking_gaps``.

    Args:
        spaces: ``(C,)`` polygons of the found spaces, in the truth's frame.
        kinds: ``(C,)`` kind of each (``parallel`` | ``perpendicular``).
        truth: the scene's truth (gaps and obstacles).
        sizes: minimum size per kind: a gap shorter than its kind's ``along_m`` is not
            expected to be found.
        min_iou: least IoU of a match with the gap's best-fitting rectangle.
        inside_share: least share of a matching space's area inside the gap opened towards the aisle.
        aisle_m: how far the gap counts as open towards the aisle, metres.
        overlap_tolerance_m2: overlap with true objects up to this area is not counted.
    """
    gaps = truth.parking_gaps
    g = len(gaps)
    spaces = np.asarray(spaces, dtype=object).reshape(-1)
    c = int(spaces.size)
    gap_kinds = [k.value for k in gaps.kinds]
    min_len = np.array([sizes[k].along_m if k in sizes else np.inf for k in gap_kinds], dtype=np.float64)
    observed = np.nan_to_num(gaps.observed_fraction, nan=1.0) >= 0.5 if g else np.zeros(0, dtype=bool)
    long_enough = (gaps.length_m >= min_len) & observed if g else np.zeros(0, dtype=bool)
    large = gaps_large_enough(truth, sizes, aisle_m=aisle_m)
    on_object = space_overlap_m2(spaces, truth) > overlap_tolerance_m2
    pairs = space_gap_pairs(
        spaces, kinds, truth,
        min_iou=min_iou, inside_share=inside_share, aisle_m=aisle_m, overlap_tolerance_m2=overlap_tolerance_m2,
    )  # fmt: skip
    matched_space = np.zeros(c, dtype=bool)
    found_gap = np.zeros(g, dtype=bool)
    matched_space[pairs.space[pairs.matched]] = True
    found_gap[pairs.gap[pairs.matched]] = True
    ious = pairs.iou[pairs.matched]
    n_large, n_long = int(large.sum()), int(long_enough.sum())
    return ParkingMetrics(
        parking_spaces_found=c,
        parking_gaps_true=g,
        parking_gaps_large_enough=n_large,
        parking_matched_spaces=int(matched_space.sum()),
        parking_found_gaps=int((found_gap & large).sum()),
        parking_precision=float(matched_space.mean()) if c else float("nan"),
        parking_recall=float((found_gap & large).sum() / n_large) if n_large else float("nan"),
        spaces_on_obstacles=int(on_object.sum()),
        parking_mean_iou=float(np.mean(ious)) if ious.size else float("nan"),
        parking_gaps_long_enough=n_long,
        parking_found_long_enough_gaps=int((found_gap & long_enough).sum()),
        parking_recall_all_long_enough=float((found_gap & long_enough).sum() / n_long) if n_long else float("nan"),
    )


def _poses_at(stamp_ns: NDArray[np.int64], xyyaw: NDArray[np.float64], at_ns: NDArray[np.int64]) -> NDArray[np.float64]:
    """``(N, 3)`` poses at ``at_ns``, linear between samples (yaw unwrapped), held beyond the ends."""
    t = (np.asarray(stamp_ns, dtype=np.int64) - int(stamp_ns[0])).astype(np.float64)
    q = (np.asarray(at_ns, dtype=np.int64) - int(stamp_ns[0])).astype(np.float64)
    yaw = np.unwrap(xyyaw[:, 2])
    return np.column_stack([np.interp(q, t, xyyaw[:, 0]), np.interp(q, t, xyyaw[:, 1]), np.interp(q, t, yaw)])


def placed_without_drift(
    spaces: NDArray[np.object_],
    stamps_ns: NDArray[np.int64],
    estimated: tuple[NDArray[np.int64], NDArray[np.float64]],
    true: tuple[NDArray[np.int64], NDArray[np.float64]],
) -> NDArray[np.object_]:
    """Found spaces moved from the drifting odometry frame to where they lie relative to the true vehicle.

    A driver-assistance function works near the vehicle: a space it finds at time ``t`` lies
    relative to the vehicle's *estimated* pose then. Moving it by ``true(t) * estimated(t)^-1``
    keeps that relation and removes the drift accumulated since the start, so the score asks
    whether the function was right about the world around the vehicle, not whether odometry
    was. Approximate where the map near the space was made at other times than ``t`` (a place
    passed twice).

    Args:
        spaces: ``(C,)`` polygons in the estimated (odometry) frame.
        stamps_ns: ``(C,)`` when each space was found (``first_complete_ns``).
        estimated: stamps ``(M,)`` and ``(M, 3)`` poses ``x_m, y_m, yaw_rad`` the Fences were built with.
        true: stamps ``(K,)`` and ``(K, 3)`` true poses in the truth's frame.
    """
    spaces = np.asarray(spaces, dtype=object).reshape(-1)
    if spaces.size == 0:
        return spaces
    at = np.asarray(stamps_ns, dtype=np.int64)
    est = _poses_at(estimated[0], np.asarray(estimated[1], dtype=np.float64), at)
    tru = _poses_at(true[0], np.asarray(true[1], dtype=np.float64), at)
    coords, owner = shapely.get_coordinates(spaces, return_index=True)
    d_yaw = (tru[:, 2] - est[:, 2])[owner]
    rel = coords - est[owner, :2]
    c, s = np.cos(d_yaw), np.sin(d_yaw)
    moved = np.column_stack([c * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + c * rel[:, 1]]) + tru[owner, :2]
    return np.asarray(shapely.set_coordinates(spaces.copy(), moved), dtype=object)


def _true_boundary(truth: GroundTruth) -> shapely.Geometry:
    lines = []
    for pts in (truth.corridor.left_points(), truth.corridor.right_points()):
        valid = np.isfinite(pts).all(axis=1)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], valid.astype(np.int8), [0]])))
        lines += [pts[a:b] for a, b in zip(edges[::2], edges[1::2], strict=True) if b - a >= 2]
    return (
        shapely.multilinestrings([shapely.linestrings(line) for line in lines]) if lines else shapely.MultiLineString()
    )


def corridor_metrics(points: NDArray[np.float64], obstacle: NDArray[np.bool_], truth: GroundTruth) -> CorridorMetrics:
    """Distance of the found obstacle-bounded boundary points ``(P, 2)`` to the true corridor boundary.

    Args:
        points: found boundary points (both sides), metres, in the truth's frame.
        obstacle: ``(P,)`` whether an obstacle bounds each point (the others are not scored).
        truth: the scene's truth; its ``corridor`` must be set.
    """
    boundary = _true_boundary(truth)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)[np.asarray(obstacle, dtype=bool)]
    if boundary.is_empty or pts.shape[0] == 0:
        nan = float("nan")
        return CorridorMetrics(int(pts.shape[0]) if not boundary.is_empty else 0, nan, nan, nan)
    d = shapely.distance(shapely.points(pts), boundary)
    return CorridorMetrics(
        corridor_points_scored=int(d.size),
        corridor_boundary_error_median_m=float(np.median(d)),
        corridor_boundary_error_p90_m=float(np.percentile(d, 90)),
        corridor_boundary_error_mean_m=float(np.mean(d)),
    )


@dataclass(frozen=True)
class GapRoom:
    """Room the free space leaves in one true gap (see the module docstring)."""

    name: str
    kind: str
    length_m: float
    free_share: float
    room_length_m: float
    room_far_side_m: float

    def as_dict(self) -> dict[str, float | str]:
        """Plain data (JSON)."""
        return asdict(self)


def gap_room(
    free: shapely.Geometry,
    truth: GroundTruth,
    sizes: Mapping[str, SpaceSize],
    *,
    cell_m: float = 0.1,
    aisle_m: float = AISLE_OPEN_M,
) -> list[GapRoom]:
    """Per true gap: free share of its rectangle and the longest kind-deep rectangle ``free`` holds in it.

    Args:
        free: where a space may lie (e.g. a scene's safe free space), in the truth's frame.
        truth: the scene's truth (its parking gaps).
        sizes: depth per kind (``depth_m``); a kind not in ``sizes`` is skipped.
        cell_m: sampling cell, metres.
        aisle_m: how far beyond the gap's aisle line the rectangle may reach (as far as a
            matching space may: :func:`parking_metrics`' ``aisle_m``).

    Returns:
        One :class:`GapRoom` per gap; ``room_far_side_m`` is how far from the back line the far
        side of that longest rectangle lies (0: against the kerb or wall; NaN: none fits).
    """
    gaps = truth.parking_gaps
    out: list[GapRoom] = []
    if not len(gaps):
        return out
    corners = gaps.corners_m()
    shares = shapely.area(shapely.intersection(shapely.polygons(corners), free)) / (gaps.length_m * gaps.depth_m)
    prepared = free
    shapely.prepare(prepared)
    for i, name in enumerate(gaps.names):  # one gap at a time, each sampled as one array
        kind = gaps.kinds[i].value
        if kind not in sizes:
            continue
        depth = sizes[kind].depth_m
        u = np.arange(0.5 * cell_m, gaps.length_m[i], cell_m)
        v = np.arange(0.5 * cell_m, gaps.depth_m[i] + aisle_m, cell_m)
        origin, along = corners[i, 0], corners[i, 1] - corners[i, 0]
        along = along / max(float(np.hypot(*along)), 1e-12)
        aisle = np.array([-along[1], along[0]])
        pts = origin + u[:, None, None] * along + v[None, :, None] * aisle
        inside = np.asarray(shapely.contains_xy(prepared, pts[..., 0], pts[..., 1]), dtype=bool)  # (U, V)
        n_depth = max(1, round(depth / cell_m))
        best_len, best_reach = 0.0, float("nan")
        csum = np.concatenate([np.zeros((u.size, 1), dtype=np.int64), np.cumsum(inside, axis=1)], axis=1)
        for j in range(int(np.ceil(gaps.depth_m[i] / cell_m))):  # far side inside the gap
            if j + n_depth > v.size:
                break
            band = (csum[:, j + n_depth] - csum[:, j]) == n_depth
            run = _longest_run(band) * cell_m
            if run > best_len + 1e-9:
                best_len, best_reach = run, j * cell_m
        out.append(GapRoom(name, kind, float(gaps.length_m[i]), float(shares[i]), best_len, best_reach))
    return out


def _longest_run(mask: NDArray[np.bool_]) -> int:
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return int((edges[1::2] - edges[::2]).max(initial=0))


def seen_free_region(truth: GroundTruth) -> shapely.Geometry:
    """Where the rig could see free space for every obstacle class, in the truth's frame.

    The truth's ``observable`` region (every sensor's exact field of view, cut at the first true
    surface) intersected with ``observable_low`` (the part where low objects could be seen: the
    ultrasonic lobes; absent in older logs, then low objects count as seen wherever
    ``observable`` reaches), minus the true objects. A fused cell is free only where every
    class was seen free, so no map of the drive is safely free outside this region.
    """
    seen = polygon_set_geometry(truth.observable)
    if truth.observable_low is not None:
        seen = shapely.intersection(seen, polygon_set_geometry(truth.observable_low))
    if truth.obstacles.n_polygons:
        seen = shapely.difference(seen, polygon_set_geometry(truth.obstacles))
    return seen


def gaps_large_enough(
    truth: GroundTruth, sizes: Mapping[str, SpaceSize], *, aisle_m: float = AISLE_OPEN_M
) -> NDArray[np.bool_]:
    """``(G,)`` whether a rectangle of the gap's kind's size fits in it where the rig saw free for every class.

    :func:`gap_room` on :func:`seen_free_region`: the longest kind-deep rectangle in the gap
    (opened ``aisle_m`` towards the aisle, as a matching space may be) is at least the kind's
    length. A kind not in ``sizes`` is never large enough.
    """
    gaps = truth.parking_gaps
    if not len(gaps):
        return np.zeros(0, dtype=bool)
    rooms = iter(gap_room(seen_free_region(truth), truth, sizes, aisle_m=aisle_m))  # in gap order, sized kinds only
    return np.array(
        [kind.value in sizes and next(rooms).room_length_m >= sizes[kind.value].along_m - 1e-9 for kind in gaps.kinds],
        dtype=bool,
    )


LOCAL_PREFIX = "local_"
"""Prefix of the parking scores of the spaces placed without drift (:func:`placed_without_drift`)."""
FUNCTION_METRIC_KEYS: frozenset[str] = frozenset(
    [
        *(f.name for f in (*fields(ParkingMetrics), *fields(CorridorMetrics))),
        *(LOCAL_PREFIX + f.name for f in fields(ParkingMetrics)),
    ]
)
"""Every key ``fencesctl metrics functions`` reports (what ``--fail-if`` may test)."""
