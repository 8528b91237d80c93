"""The functions on Fences wired to files: parking spaces and the corridor of a run's output folder.

Inputs: an output folder of ``run`` (or ``convert`` / ``extract``): its fused sets (or, with
``sensor_only``, its sensor sets in windows of log time) and the driven trajectory, read from
the log the folder was made from (``summary.json`` names it; ``log=`` overrides). Outputs,
written next to the Fences (each to a temporary name, renamed when complete):

* ``parking_spaces.parquet`` - one row per space, WKB ``Polygon`` geometry with GeoParquet
  1.1.0 metadata (``crs: null``: local frame named by ``frame_id``), as ``contours.parquet``;
* ``corridor.parquet`` - one row per station (1 m of path by default);
* ``parking.png`` / ``corridor.png`` - the picture of ``fences.png`` (grid + fused Fences) with
  the spaces / the corridor drawn over it (needs ``grid.npz``);
* ``parking_spaces.mcap`` / ``corridor.mcap`` (``fencesctl_msgs/msg/Fences`` on
  ``/fences/sensor/parking_spaces`` / ``/fences/sensor/corridor``) and their
  ``*.foxglove.mcap`` views (``foxglove.SceneUpdate``): siblings of ``fences.mcap`` (which
  stays as ``run`` wrote it), open them together in Foxglove. One file per function, so that
  running one does not erase the other's.
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import shapely
from numpy.typing import NDArray

from fencesctl.core.errors import LogReadError
from fencesctl.core.fences import Contour, ContourClass, ContourKind, Fences, Label
from fencesctl.core.grid import GridSpec
from fencesctl.core.poses import PoseStatus
from fencesctl.core.truth import GroundTruth
from fencesctl.functions import (
    BOUND_CODES,
    EDGES,
    SIDES,
    Corridor,
    CorridorParams,
    ParkingParams,
    ParkingSpaces,
    SceneGeometry,
    SpaceKind,
    Trajectory,
    driving_corridor,
    find_parking_spaces,
    first_complete,
    suppress_overlaps,
)
from fencesctl.fusion.logodds import expit
from fencesctl.io.fences_files import read_fences
from fencesctl.io.fences_mcap import FUSED_SOURCE, FencesMcapWriter
from fencesctl.io.functions_tables import (
    CORRIDOR_TABLE,
    PARKING_TABLE,
    read_functions_table,
    write_functions_table,
)
from fencesctl.io.grid_files import read_grid
from fencesctl.io.ground_truth import read_ground_truth, read_true_trajectory
from fencesctl.io.png import write_png
from fencesctl.io.pose_source import PoseConfig, load_pose_resolver
from fencesctl.io.reader import open_log
from fencesctl.metrics.functions import LOCAL_PREFIX, corridor_metrics, parking_metrics, placed_without_drift
from fencesctl.pipeline.config import DEFAULT_SEES
from fencesctl.render.grid import MAX_AUTO_SIDE_PX, picture_pixels, render_grid

PARKING_FILE = "parking_spaces.parquet"
CORRIDOR_FILE = "corridor.parquet"
PARKING_PNG = "parking.png"
CORRIDOR_PNG = "corridor.png"
PARKING_MCAP = "parking_spaces.mcap"
CORRIDOR_MCAP = "corridor.mcap"
PARKING_SOURCE = "parking_spaces"
CORRIDOR_SOURCE = "corridor"
TRAJECTORY_STEP_NS = 50_000_000
"""The trajectory is read from the log every 50 ms."""

_GREEN = (40, 200, 60)
_ORANGE = (255, 150, 0)
_BLUE = (40, 90, 255)
_MAGENTA = (220, 40, 220)
_RED = (235, 30, 30)


# -- inputs --------------------------------------------------------------------------------


def log_of(outdir: Path, log: Path | None) -> Path:
    """The log an output folder was made from: ``log`` if given, else ``summary.json``'s ``log``.

    Raises:
        LogReadError: if neither names a log that exists.
    """
    if log is not None:
        return log
    summary = outdir / "summary.json"
    if summary.is_file():
        try:
            named = json.loads(summary.read_text(encoding="utf-8")).get("log")
        except (OSError, ValueError) as err:
            msg = f"{summary}: cannot read: {err}"
            raise LogReadError(msg) from err
        if named and Path(named).exists():
            return Path(named)
        msg = f"{summary}: names the log {named!r}, which is not there; pass --log LOG"
        raise LogReadError(msg)
    msg = f"{outdir}: no summary.json naming the log the Fences came from; pass --log LOG (for the trajectory)"
    raise LogReadError(msg)


def load_trajectory(log_path: Path, frame_id: str, pose: PoseConfig | None = None) -> Trajectory:
    """The vehicle's poses in ``frame_id`` every 50 ms over the log, as the pipeline resolves them.

    Raises:
        LogReadError: if the log has no poses, or its fixed frame is not ``frame_id``.
    """
    with open_log(log_path) as log:
        resolver = load_pose_resolver(log, pose)
        start, end = log.start_ns, log.end_ns
    if resolver is None or start is None or end is None:
        msg = f"{log_path}: no vehicle poses (no TF, odometry or pose topic): the functions need the driven trajectory"
        raise LogReadError(msg)
    if frame_id and resolver.fixed_frame != frame_id:
        msg = f"{log_path}: poses are in frame {resolver.fixed_frame!r}, the Fences in {frame_id!r}"
        raise LogReadError(msg)
    stamps = np.arange(start, end + 1, TRAJECTORY_STEP_NS, dtype=np.int64)
    poses, status = resolver.base_poses(stamps)
    ok = status == PoseStatus.OK
    if not np.any(ok):
        msg = f"{log_path}: no pose could be resolved between {start} and {end} ns"
        raise LogReadError(msg)
    return Trajectory(stamps[ok], poses[ok, 0], poses[ok, 1], poses[ok, 2])


def fused_sets(outdir: Path) -> list[Fences]:
    """The fused sets of ``outdir`` in time order (``run`` writes one every ``extract_every_s``).

    Raises:
        LogReadError: if there is none.
    """
    sets = sorted(read_fences(outdir, [FUSED_SOURCE]), key=lambda f: f.stamp_ns)
    if not sets:
        msg = f"{outdir}: no fused Fences (source 'fused'); run 'fencesctl run' or 'fencesctl extract' first, or use --sensor-only"
        raise LogReadError(msg)
    return sets


def join_sets(sets: Sequence[Fences], *, stamp_ns: int, source: str) -> Fences:
    """Sensor sets of one frame joined into one set; contour ids renumbered so they stay unique."""
    if not sets:
        return Fences.empty(stamp_ns=stamp_ns, source=source)
    moved = []
    base = 0
    for f in sets:
        shift = base - int(f.contour_id.min()) if f.n_contours else 0
        parent = np.where(f.parent_id >= 0, f.parent_id + shift, f.parent_id)
        moved.append(
            Fences(
                f.coords,
                f.offsets,
                f.sigma_m,
                f.existence,
                f.label,
                f.kind,
                f.contour_class,
                f.contour_id + shift,
                parent,
                f.stamp_ns,
                f.frame_id,
                f.source,
            )
        )
        base += int(f.contour_id.max() - f.contour_id.min() + 1) if f.n_contours else 0
    return Fences.concat(moved, stamp_ns=stamp_ns, source=source)


@dataclass(frozen=True)
class Window:
    """Sensor sets of ``[start_ns, end_ns)`` joined into one set, and the two halves it is made of.

    ``halves`` holds ``(start_ns, sets joined)`` of each non-empty half window: consecutive
    windows share a half, so what is computed from a half (its free-space union) is reused.
    """

    start_ns: int
    end_ns: int
    fences: Fences
    n_sets: int
    halves: tuple[tuple[int, Fences], ...] = ()
    half_sets: tuple[tuple[Fences, ...], ...] = ()
    """The sensor sets of each half in ``halves`` (their sources say what each may clear)."""


def _sensor_halves(outdir: Path, step_ns: int) -> Iterator[tuple[int, list[Fences]]]:
    """``(start_ns, sets)`` of every half window ``[start, start + step)`` from the first sensor set on, in time order."""
    t0: int | None = None
    j = 0
    current: list[Fences] = []
    for f in read_fences(outdir):
        if f.source == FUSED_SOURCE or f.n_contours == 0:
            continue
        if t0 is None:
            t0 = f.stamp_ns
        while f.stamp_ns >= t0 + (j + 1) * step_ns:
            yield t0 + j * step_ns, current
            current, j = [], j + 1
        current.append(f)
    if t0 is not None:
        yield t0 + j * step_ns, current


def sensor_windows(outdir: Path, window_s: float) -> Iterator[Window]:
    """Windows of ``window_s`` of log time over the sensor sets, every half window, streaming.

    A window is two consecutive half windows (the last one may be partial; a log shorter than
    half a window gives one window of its one half). Memory holds one window of sets. Windows
    without sets are skipped; a window's stamp is that of its latest set.
    """
    step = max(1, round(window_s * 1e9) // 2)
    previous: tuple[int, list[Fences], Fences] | None = None
    paired = False
    for start, sets in _sensor_halves(outdir, step):
        joined = join_sets(sets, stamp_ns=max((f.stamp_ns for f in sets), default=start), source="window")
        if previous is not None:
            paired = True
            p_start, p_sets, p_joined = previous
            both = [*p_sets, *sets]
            if both:
                parts = ((p_start, p_sets, p_joined), (start, sets, joined))
                halves = tuple((t, fences) for t, members, fences in parts if members)
                members = tuple(tuple(m) for _, m, _ in parts if m)
                stamp = max(f.stamp_ns for f in both)
                joined_both = join_sets(both, stamp_ns=stamp, source="window")
                yield Window(p_start, start + step, joined_both, len(both), halves, members)
        previous = (start, sets, joined)
    if previous is not None and not paired and previous[1]:
        start, sets, joined = previous
        yield Window(start, start + step, joined, len(sets), ((start, joined),), (tuple(sets),))


def clearing_classes(outdir: Path) -> tuple[tuple[str, ...], dict[str, frozenset[str]]] | None:
    """The obstacle classes of the sensors of ``outdir`` and the classes each source's free space clears.

    From ``summary.json``: the fusion plan a ``run`` used (``fusion.layers``,
    ``fusion.sources.<source>.sees`` / ``clears``), else (a ``convert`` folder) each topic's
    model with the default visibility (:data:`~fencesctl.pipeline.config.DEFAULT_SEES`: a
    LiDAR sees tall objects, ultrasonic sensors low and tall). ``None`` when there is one
    class (or the summary says nothing): then every free polygon counts for every class. A
    source the plan does not name clears every class, as fusion treats it.
    """
    try:
        summary = json.loads((outdir / "summary.json").read_text(encoding="utf-8"))
        if "fusion" in summary:
            layers = tuple(str(c) for c in summary["fusion"]["layers"])
            plan = summary["fusion"].get("sources", {})
            sources = {
                str(name): frozenset(str(c) for c in (v.get("sees") or layers))
                if v.get("clears", True)
                else frozenset()
                for name, v in plan.items()
            }
        else:
            models = {str(t["source"]): str(t["model"]) for t in summary["topics"].values()}
            sees = {src: DEFAULT_SEES.get(model) for src, model in models.items()}
            layers = tuple(sorted({c for v in sees.values() if v for c in v}))
            sources = {src: frozenset(v or layers) for src, v in sees.items()}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    if len(layers) < 2:
        return None
    return layers, sources


def layered_parts(sets: Sequence[Fences], classes: tuple[tuple[str, ...], dict[str, frozenset[str]]]) -> list[Fences]:
    """Per obstacle class (in ``classes[0]`` order), ``sets`` whose source clears it, joined."""
    layers, clears = classes
    every = frozenset(layers)
    return [
        join_sets([f for f in sets if c in clears.get(f.source, every)], stamp_ns=0, source="window") for c in layers
    ]


# -- running -------------------------------------------------------------------------------


@dataclass
class ParkingRun:
    """What :func:`find_in_output` found and from what."""

    spaces: ParkingSpaces
    sets_used: int
    mode: str
    trajectory: Trajectory
    final: Fences


def find_in_output(
    outdir: Path,
    params: ParkingParams,
    *,
    log: Path | None = None,
    sensor_only: bool = False,
    window_s: float = 4.0,
    pose: PoseConfig | None = None,
) -> ParkingRun:
    """Parking spaces of an output folder: on each fused set (or sensor window) in time order.

    The spaces are those of the last fused set; each carries the stamp of the first set in
    which it was already found. With ``sensor_only`` every window of sensor sets is searched
    with the trajectory driven in it, and the spaces of all windows are merged (the largest of
    overlapping ones is kept, stamped with the earliest window that held it); a window's free
    space is where every obstacle class was seen free (:func:`clearing_classes`), as in fusion.
    """
    log_path = log_of(outdir, log)
    if sensor_only:
        results: list[ParkingSpaces] = []
        frame = ""
        trajectory: Trajectory | None = None
        last: Fences | None = None
        n = 0
        # each half window's free-space and obstacle unions are made once and shared by the
        # two windows that hold it (the costly part of a window of hundreds of sensor sets)
        held: dict[int, SceneGeometry] = {}
        # free space is where every obstacle class was seen free, as fusion has it: a LiDAR
        # plane's free polygon over a kerb is no free space for the low class
        classes = clearing_classes(outdir)
        for window in sensor_windows(outdir, window_s):
            if trajectory is None:
                frame = window.fences.frame_id
                trajectory = load_trajectory(log_path, frame, pose)
            held = {
                start: held.get(start)
                or SceneGeometry.of(
                    part,
                    sigma_factor=params.sigma_factor,
                    clearance_m=params.clearance_m,
                    layers=layered_parts(members, classes) if classes else None,
                )
                for (start, part), members in zip(window.halves, window.half_sets, strict=True)
            }
            parts = list(held.values())
            geometry = parts[0] if len(parts) == 1 else parts[0].united(parts[1])
            between = trajectory.between(window.start_ns, window.end_ns)
            results.append(find_parking_spaces(window.fences, between, params, geometry=geometry))
            last = window.fences
            n += 1
        if trajectory is None or last is None:
            msg = f"{outdir}: no sensor Fences to search (run 'fencesctl convert' or 'fencesctl run' first)"
            raise LogReadError(msg)
        merged = ParkingSpaces.concat(results)
        keep = suppress_overlaps(merged, params.nms_iou)
        spaces = first_complete(merged.take(keep), results) if keep.size else ParkingSpaces.empty(frame)
        return ParkingRun(spaces, n, "sensor_only", trajectory, last)
    sets = fused_sets(outdir)
    trajectory = load_trajectory(log_path, sets[-1].frame_id, pose)
    results = [find_parking_spaces(f, trajectory.until(f.stamp_ns), params) for f in sets]
    spaces = first_complete(results[-1], results[:-1])
    return ParkingRun(spaces, len(sets), "fused", trajectory, sets[-1])


def corridor_in_output(
    outdir: Path, params: CorridorParams, *, log: Path | None = None, pose: PoseConfig | None = None
) -> tuple[Corridor, Trajectory, Fences]:
    """The corridor along the whole drive in the last fused set of ``outdir``."""
    sets = fused_sets(outdir)
    trajectory = load_trajectory(log_of(outdir, log), sets[-1].frame_id, pose)
    return driving_corridor(sets[-1], trajectory, params), trajectory, sets[-1]


# -- outputs -------------------------------------------------------------------------------


def write_spaces(path: Path, spaces: ParkingSpaces, *, source: str, stamp_ns: int) -> list[dict[str, Any]]:
    """Write ``parking_spaces.parquet`` (one row per space, WKB polygon, GeoParquet) and return its rows without geometry.

    Raises:
        OutputError: if the file cannot be written.
    """
    c = spaces.corners
    n = spaces.size
    centre = c.mean(axis=1) if n else np.zeros((0, 2))
    axis = c[:, 1] - c[:, 0] if n else np.zeros((0, 2))
    columns: dict[str, Any] = {
        "space_id": np.arange(n, dtype=np.int64),
        "kind": [k.value for k in spaces.kind],
        "side": [SIDES[int(v)] for v in spaces.side],
        "source": [source] * n,
        "frame_id": [spaces.frame_id] * n,
        "stamp_ns": np.full(n, stamp_ns, dtype=np.int64),
        "first_complete_ns": spaces.first_complete_ns,
        "centre_x_m": centre[:, 0],
        "centre_y_m": centre[:, 1],
        "yaw_rad": np.arctan2(axis[:, 1], axis[:, 0]),
        "length_m": spaces.length_m,
        "depth_m": spaces.depth_m,
        "width_available_m": spaces.width_available_m,
        "min_existence": spaces.min_existence,
        **{f"bound_{e}": spaces.bound_text(e) for e in EDGES},
        "station_s_m": spaces.station_s_m,
    }
    geometry = list(shapely.to_wkb(spaces.polygons, output_dimension=2, byte_order=1)) if n else []
    write_functions_table(path, PARKING_TABLE, {**columns, "geometry": geometry})
    plain = {k: (v.tolist() if isinstance(v, np.ndarray) else list(v)) for k, v in columns.items()}
    return [{k: plain[k][i] for k in plain} for i in range(n)]


def write_corridor(path: Path, corridor: Corridor) -> None:
    """Write ``corridor.parquet`` (one row per station).

    Raises:
        OutputError: if the file cannot be written.
    """
    n = corridor.size
    write_functions_table(
        path,
        CORRIDOR_TABLE,
        {
            "s_m": corridor.s_m,
            "stamp_ns": corridor.stamp_ns,
            "frame_id": [corridor.frame_id] * n,
            "x_m": corridor.points[:, 0],
            "y_m": corridor.points[:, 1],
            "yaw_rad": corridor.yaw_rad,
            "left_m": corridor.left_m,
            "right_m": corridor.right_m,
            "left_free_m": corridor.left_free_m,
            "right_free_m": corridor.right_free_m,
            "left_bound": [BOUND_CODES[int(b)] for b in corridor.left_bound],
            "right_bound": [BOUND_CODES[int(b)] for b in corridor.right_bound],
            "left_sigma_m": corridor.left_sigma_m,
            "right_sigma_m": corridor.right_sigma_m,
            "width_m": corridor.width_m,
            "usable_width_m": corridor.usable_width_m,
            "narrow": corridor.narrow,
        },
    )


def spaces_as_fences(spaces: ParkingSpaces, stamp_ns: int) -> Fences:
    """The spaces as free-space polygons (existence = their minimum; far corners labelled by the far bound)."""
    far = EDGES.index("far")
    contours = []
    for i in range(spaces.size):
        far_label = (
            Label.FIELD_OF_VIEW if BOUND_CODES[int(spaces.bounds[i, far])] == "field_of_view" else Label.OBSTACLE
        )
        labels = [Label.FIELD_OF_VIEW, Label.FIELD_OF_VIEW, far_label, far_label]
        contours.append(
            Contour(
                spaces.corners[i],
                ContourKind.POLYGON,
                ContourClass.FREE_SPACE,
                0.0,
                float(spaces.min_existence[i]),
                labels,
            )
        )
    return Fences.from_contours(contours, stamp_ns=stamp_ns, frame_id=spaces.frame_id, source=PARKING_SOURCE)


def corridor_as_fences(corridor: Corridor, stamp_ns: int) -> Fences:
    """The corridor's boundary polylines as obstacle polylines (sigma of the bounding obstacle)."""
    contours = []
    for side in ("left", "right"):
        pts = corridor.boundary_points(side)
        sigma = corridor.left_sigma_m if side == "left" else corridor.right_sigma_m
        bound = corridor.left_bound if side == "left" else corridor.right_bound
        valid = np.isfinite(pts).all(axis=1)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], valid.astype(np.int8), [0]])))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            if b - a >= 2:
                labels = np.where(bound[a:b] == 0, Label.OBSTACLE, Label.FIELD_OF_VIEW)
                contours.append(Contour(pts[a:b], ContourKind.POLYLINE, ContourClass.OBSTACLE, sigma[a:b], 1.0, labels))
    return Fences.from_contours(contours, stamp_ns=stamp_ns, frame_id=corridor.frame_id, source=CORRIDOR_SOURCE)


def write_mcap(path: Path, sets: Sequence[Fences]) -> list[Path]:
    """``path`` + its ``.foxglove.mcap`` views holding ``sets`` (rewritten whole)."""
    writer = FencesMcapWriter(path, foxglove=True)
    with writer:
        for f in sets:
            writer.write(f)
    return [writer.path, writer.foxglove_path]


def _base_picture(outdir: Path, fused: Fences) -> tuple[NDArray[np.uint8], GridSpec, int] | None:
    grid = outdir / "grid.npz"
    if not grid.is_file():
        return None
    logodds, spec, observed, _ = read_grid(grid)
    scale = max(1, MAX_AUTO_SIDE_PX // max(spec.rows, spec.cols, 1))
    image = render_grid(expit(logodds).astype(np.float32), spec, fused, observed=observed, scale=scale)
    return image, spec, scale


def _poly_px(spec: GridSpec, scale: int, pts: NDArray[np.float64]) -> NDArray[np.int32]:
    return np.rint(picture_pixels(spec, scale, pts) * 16).astype(np.int32)


def write_parking_png(path: Path, outdir: Path, run: ParkingRun) -> bool:
    """The fused picture with the trajectory (blue) and the spaces: green when an obstacle bounds the far side, orange for the field of view."""
    base = _base_picture(outdir, run.final if run.mode == "fused" else fused_or_empty(outdir))
    if base is None:
        return False
    image, spec, scale = base
    _draw_path(image, spec, scale, run.trajectory)
    far = EDGES.index("far")
    for i in range(run.spaces.size):
        colour = _GREEN if run.spaces.bounds[i, far] == 0 else _ORANGE
        cv2.polylines(image, [_poly_px(spec, scale, run.spaces.corners[i])], True, colour, 2, cv2.LINE_AA, shift=4)
    write_png(path, image)
    return True


def fused_or_empty(outdir: Path) -> Fences:
    """The last fused set, or an empty set when there is none (sensor-only pictures)."""
    sets = sorted(read_fences(outdir, [FUSED_SOURCE]), key=lambda f: f.stamp_ns)
    return sets[-1] if sets else Fences.empty()


def _draw_path(image: NDArray[np.uint8], spec: GridSpec, scale: int, trajectory: Trajectory) -> None:
    if trajectory.size >= 2:
        cv2.polylines(image, [_poly_px(spec, scale, trajectory.points)], False, _BLUE, 1, cv2.LINE_AA, shift=4)


def write_corridor_png(path: Path, outdir: Path, corridor: Corridor, trajectory: Trajectory, fused: Fences) -> bool:
    """The fused picture with the path (blue), the corridor boundaries (magenta) and narrow stations (red)."""
    base = _base_picture(outdir, fused)
    if base is None:
        return False
    image, spec, scale = base
    _draw_path(image, spec, scale, trajectory)
    for side in ("left", "right"):
        for line in corridor.boundary_lines(side):
            cv2.polylines(image, [_poly_px(spec, scale, line)], False, _MAGENTA, 2, cv2.LINE_AA, shift=4)
    narrow = corridor.points[corridor.narrow]
    if narrow.size:
        px = np.rint(picture_pixels(spec, scale, narrow)).astype(np.int32)
        for x, y in px.tolist():  # one marker per narrow station (a few), not per cell
            cv2.circle(image, (x, y), 3, _RED, -1)
    write_png(path, image)
    return True


# -- reading back and scoring --------------------------------------------------------------


def read_spaces(path: Path) -> tuple[NDArray[np.object_], list[str]]:
    """Polygons and kinds of ``parking_spaces.parquet``.

    Raises:
        LogReadError: if the file is missing or not a parking-spaces table.
    """
    col = read_functions_table(path, PARKING_TABLE, ("kind", "geometry"))
    polygons = shapely.from_wkb(col["geometry"]) if col["geometry"].size else np.zeros(0, dtype=object)
    return np.asarray(polygons, dtype=object), [str(k) for k in col["kind"]]


def read_corridor_points(path: Path) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Boundary points of ``corridor.parquet`` (both sides) and whether an obstacle bounds each."""
    names = ("x_m", "y_m", "yaw_rad", "left_m", "right_m", "left_bound", "right_bound")
    col = read_functions_table(path, CORRIDOR_TABLE, names)
    xy = np.column_stack([col["x_m"], col["y_m"]]).astype(np.float64)
    yaw = col["yaw_rad"].astype(np.float64)
    left = np.column_stack([-np.sin(yaw), np.cos(yaw)])
    pts = np.vstack([xy + left * col["left_m"][:, None], xy - left * col["right_m"][:, None]])
    obstacle = np.concatenate([col["left_bound"] == "obstacle", col["right_bound"] == "obstacle"]).astype(bool)
    ok = np.isfinite(pts).all(axis=1)
    return pts[ok], obstacle[ok]


def _placed_without_drift(
    parking_path: Path, polygons: NDArray[np.object_], truth_log: Path, frame_id: str
) -> NDArray[np.object_] | None:
    """The spaces moved by the odometry error when each was found, or None if the log has no true trajectory."""
    true = read_true_trajectory(truth_log)
    if true.stamp_ns.size < 2:
        return None
    estimated = load_trajectory(truth_log, frame_id)
    stamps = read_functions_table(parking_path, PARKING_TABLE, ("first_complete_ns",))["first_complete_ns"]
    return placed_without_drift(
        polygons,
        np.asarray(stamps, dtype=np.int64),
        (estimated.stamp_ns, np.column_stack([estimated.x_m, estimated.y_m, estimated.yaw_rad])),
        (true.stamp_ns, np.column_stack([true.x_m, true.y_m, true.yaw_rad])),
    )


def functions_report(outdir: Path, truth_log: Path, params: ParkingParams | None = None) -> dict[str, Any]:
    """Parking precision / recall and corridor boundary error of ``outdir`` against a simulated log's truth.

    Scores whichever of ``parking_spaces.parquet`` and ``corridor.parquet`` exist (at least one).
    """
    truth: GroundTruth = read_ground_truth(truth_log)
    params = params or ParkingParams()
    out: dict[str, Any] = {"outdir": str(outdir), "truth": str(truth_log), "world": truth.world}
    parking_path, corridor_path = outdir / PARKING_FILE, outdir / CORRIDOR_FILE
    if not parking_path.is_file() and not corridor_path.is_file():
        msg = f"{outdir}: neither {PARKING_FILE} nor {CORRIDOR_FILE}; run 'fencesctl functions parking|corridor' first"
        raise LogReadError(msg)
    if parking_path.is_file():
        polygons, kinds = read_spaces(parking_path)
        sizes = {k.value: v for k, v in params.sizes.items()}
        out.update(parking_metrics(polygons, kinds, truth, sizes).as_dict())
        local = _placed_without_drift(parking_path, polygons, truth_log, truth.frame_id)
        if local is not None:
            scores = parking_metrics(local, kinds, truth, sizes).as_dict()
            out.update({LOCAL_PREFIX + k: v for k, v in scores.items()})
    if corridor_path.is_file():
        pts, obstacle = read_corridor_points(corridor_path)
        out.update(corridor_metrics(pts, obstacle, truth).as_dict())
    return out


__all__ = [
    "CORRIDOR_FILE",
    "PARKING_FILE",
    "ParkingRun",
    "SpaceKind",
    "corridor_in_output",
    "find_in_output",
    "functions_report",
]
