"""Scores of the functions on Fences against a simulated scene's ground truth (pure functions).

**Parking** (issue #15): a found space *matches* a true gap of its kind when it lies inside
the gap - at least ``inside_share`` (0.9) of its area, the gap being open towards the aisle
(its rectangle extended by ``aisle_m``, 3 m, on the side a car enters from, since a 2.2 m deep
space sticks out of a 1.9 m deep kerb-side gap, as a parked car does) - and its IoU with the
gap's rectangle (the truth stores each gap as its best-fitting rectangle) is at least
``min_iou`` (0.5). Precision = matched spaces / found spaces; recall = gaps with a match / gaps *large
enough* (at least the kind's minimum length, and, where the truth knows it, at least half
observed by the drive). ``spaces_on_obstacles`` counts found spaces that overlap a true
object (car, kerb, wall...) by more than ``overlap_tolerance_m2`` (0.01 m2): the safety count.

**Corridor**: the distance of every obstacle-bounded boundary point of the found corridor to
the true corridor boundary (the truth's left and right boundary polylines, broken where a side
has no obstacle): median, 90th percentile and mean, in metres. Found boundary points ending
at the field of view claim no obstacle and are not scored.

**Room in each gap** (:func:`gap_room`, the diagnosis when a gap is missed): the share of the
gap's rectangle inside the given free space, and the longest rectangle of the kind's depth,
parallel to the row, with its far side inside the gap, that the free space holds (sampled in
0.1 m cells in the gap's frame). A gap whose room is below the kind's minimum length cannot be
found from that free space, whatever the finder does. Both include odometry drift when the
log has it: the Fences and the truth share the frame the drive started in.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, fields

import numpy as np
import shapely
from numpy.typing import NDArray

from fencesctl.core.truth import GroundTruth
from fencesctl.functions.params import SpaceSize
from fencesctl.metrics.geometry import polygon_set_geometry


@dataclass(frozen=True)
class ParkingMetrics:
    """Precision / recall of found parking spaces (see the module docstring)."""

    parking_spaces_found: int
    parking_gaps_true: int
    parking_gaps_large_enough: int
    parking_matched_spaces: int
    parking_found_gaps: int
    parking_precision: float
    parking_recall: float
    spaces_on_obstacles: int
    parking_mean_iou: float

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


def parking_metrics(
    spaces: NDArray[np.object_],
    kinds: Sequence[str],
    truth: GroundTruth,
    sizes: Mapping[str, SpaceSize],
    *,
    min_iou: float = 0.5,
    inside_share: float = 0.9,
    aisle_m: float = 3.0,
    overlap_tolerance_m2: float = 0.01,
) -> ParkingMetrics:
    """Score found spaces (shapely polygons and their kinds) against ``truth.parking_gaps``.

    Args:
        spaces: ``(C,)`` polygons of the found spaces, in the truth's frame.
        kinds: ``(C,)`` kind of each (``parallel`` | ``perpendicular``).
        truth: the scene's truth (gaps and obstacles).
        sizes: minimum size per kind: a gap shorter than its kind's ``along_m`` is not
            expected to be found.
        min_iou: least IoU of a match with the gap's rectangle.
        inside_share: least share of a matching space's area inside the gap.
        aisle_m: how far the gap counts as open towards the aisle for ``inside_share``.
        overlap_tolerance_m2: overlap with true objects up to this area is not counted.
    """
    gaps = truth.parking_gaps
    g = len(gaps)
    c = int(np.asarray(spaces).size)
    corners = gaps.corners_m() if g else np.zeros((0, 4, 2))
    gap_polys = np.asarray(shapely.polygons(corners), dtype=object) if g else np.zeros(0, dtype=object)
    towards_aisle = (corners[:, 3] - corners[:, 0]) / np.maximum(gaps.depth_m, 1e-12)[:, None] if g else corners[:, 0]
    open_corners = corners.copy()
    open_corners[:, 2:] += aisle_m * towards_aisle[:, None, :]
    open_polys = np.asarray(shapely.polygons(open_corners), dtype=object) if g else gap_polys
    gap_kinds = np.array([k.value for k in gaps.kinds], dtype=object)
    found_kinds = np.array(list(kinds), dtype=object)
    min_len = np.array([sizes[k].along_m if k in sizes else np.inf for k in gap_kinds], dtype=np.float64)
    observed = np.nan_to_num(gaps.observed_fraction, nan=1.0) >= 0.5 if g else np.zeros(0, dtype=bool)
    large = (gaps.length_m >= min_len) & observed if g else np.zeros(0, dtype=bool)
    matched_space = np.zeros(c, dtype=bool)
    found_gap = np.zeros(g, dtype=bool)
    ious: list[float] = []
    if c and g:
        si = np.repeat(np.arange(c), g)
        gi = np.tile(np.arange(g), c)
        same = found_kinds[si] == gap_kinds[gi]
        si, gi = si[same], gi[same]
        a, b = np.asarray(spaces, dtype=object)[si], gap_polys[gi]
        share = shapely.area(shapely.intersection(a, open_polys[gi])) / np.maximum(shapely.area(a), 1e-12)
        iou = _iou(a, b)
        good = (share >= inside_share) & (iou >= min_iou)
        matched_space[si[good]] = True
        found_gap[gi[good]] = True
        ious = iou[good].tolist()
    on_obstacles = 0
    if c and truth.obstacles.n_polygons:
        solid = polygon_set_geometry(truth.obstacles)
        overlap = shapely.area(shapely.intersection(np.asarray(spaces, dtype=object), solid))
        on_obstacles = int(np.count_nonzero(overlap > overlap_tolerance_m2))
    n_large = int(large.sum())
    return ParkingMetrics(
        parking_spaces_found=c,
        parking_gaps_true=g,
        parking_gaps_large_enough=n_large,
        parking_matched_spaces=int(matched_space.sum()),
        parking_found_gaps=int((found_gap & large).sum()),
        parking_precision=float(matched_space.mean()) if c else float("nan"),
        parking_recall=float((found_gap & large).sum() / n_large) if n_large else float("nan"),
        spaces_on_obstacles=on_obstacles,
        parking_mean_iou=float(np.mean(ious)) if ious else float("nan"),
    )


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
    aisle_m: float = 3.0,
) -> list[GapRoom]:
    """Per true gap: free share of its rectangle and the longest kind-deep rectangle ``free`` holds in it.

    Args:
        free: where a space may lie (e.g. a scene's safe free space), in the truth's frame.
        truth: the scene's truth (its parking gaps).
        sizes: depth per kind (``depth_m``); a kind not in ``sizes`` is skipped.
        cell_m: sampling cell, metres.
        aisle_m: how far beyond the gap's aisle line the rectangle may reach (a 2.2 m deep
            parallel space sticks out of a 1.9 m deep gap).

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


FUNCTION_METRIC_KEYS: frozenset[str] = frozenset(f.name for f in (*fields(ParkingMetrics), *fields(CorridorMetrics)))
"""Every key ``fencesctl metrics functions`` reports (what ``--fail-if`` may test)."""
