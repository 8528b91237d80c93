"""Batched fusion (fusion/batch.py) gives the grid of one TiledGrid.fuse per set, bit for bit."""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from fencesctl.core.contours import fill_rings
from fencesctl.core.fences import Contour, ContourClass, ContourKind, Fences, Label
from fencesctl.fusion import kernels
from fencesctl.fusion.batch import FuseOptions, SetFuseError, _fill_fans
from fencesctl.fusion.params import FusionParams
from fencesctl.fusion.tiled_grid import TiledGrid
from fencesctl.io.reader import open_log
from fencesctl.pipeline.config import PIPELINES_DIR, load_config
from fencesctl.pipeline.sensor_stage import SensorStage
from fencesctl.pipeline.stages import _plan_from_stage
from fencesctl.testing import free_space_with_hole, obstacle_polyline

pytestmark = pytest.mark.skipif(not kernels.available(), reason="numba is not importable")

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"
S = 1_000_000_000
LIDAR = FuseOptions(sees=("tall",))
SONAR = FuseOptions(sees=("low", "tall"), explains_away=True)
Item = tuple[Fences, FuseOptions]


def fan(
    x: float,
    y: float,
    heading: float,
    ranges: Sequence[float] | NDArray[np.float64],
    *,
    span: float = 2.0,
    apex_c: float = 0.7,
    edge_c: float | Sequence[float] = 0.3,
    echo: bool = True,
    stamp_ns: int = 0,
    source: str = "lidar",
) -> Fences:
    """A sensor set: a fan of free space from ``(x, y)`` and, if ``echo``, the obstacle polyline along its far edge."""
    angles = heading + np.linspace(-span / 2, span / 2, len(ranges))
    r = np.asarray(ranges, dtype=np.float64)
    edge = np.column_stack([x + r * np.cos(angles), y + r * np.sin(angles)])
    c = np.broadcast_to(np.asarray(edge_c, dtype=np.float64), r.shape)
    contours = [
        Contour(
            coords=np.vstack([[x, y], edge]),
            kind=ContourKind.POLYGON,
            contour_class=ContourClass.FREE_SPACE,
            sigma_m=0.0,
            existence=np.concatenate([[apex_c], c]),
            label=Label.FIELD_OF_VIEW,
            contour_id=0,
        )
    ]
    if echo:
        contours.append(obstacle_polyline(edge, sigma_m=0.08, existence=0.6, contour_id=1))
    return Fences.from_contours(contours, stamp_ns=stamp_ns, frame_id="map", source=source, viewpoint=(x, y, heading))


def grids(
    items: Sequence[Item], params: FusionParams, layers: tuple[str, ...], batch_sets: int
) -> tuple[TiledGrid, TiledGrid]:
    """``(per set, batched)`` grids of the same items."""
    one = TiledGrid(0.1, 32, params=params, layers=layers)
    for fences, options in items:
        one.fuse(fences, **dataclasses.asdict(options))
    one.flush()
    many = TiledGrid(0.1, 32, params=params, layers=layers)
    many.fuse_many(items, batch_sets=batch_sets)
    many.flush()
    return one, many


def assert_same_grid(one: TiledGrid, many: TiledGrid) -> None:
    """Every layer of every tile, the observed masks and the counters are equal."""
    assert one.tile_keys == many.tile_keys
    for key in one.tile_keys:
        a, b = one._tiles[key], many._tiles[key]
        np.testing.assert_array_equal(a.logodds, b.logodds)
        np.testing.assert_array_equal(a.observed, b.observed)
    assert (one.n_fused, one.cells_updated_total, one.last_stamp_ns) == (
        many.n_fused,
        many.cells_updated_total,
        many.last_stamp_ns,
    )
    assert one.repeat_views == many.repeat_views
    assert one.echoes_explained == many.echoes_explained
    assert one.beyond_cleared == many.beyond_cleared
    assert one.n_held == many.n_held == 0


def drive(n: int, step_ns: int, *, speed_m_s: float = 4.0) -> list[Item]:
    """A LiDAR fan every tenth set and sonar lobes in between, moving along +x."""
    items: list[Item] = []
    for k in range(n):
        t = k * step_ns
        x = speed_m_s * t / S
        if k % 10 == 0:
            ranges = 3.0 + np.abs(np.sin(np.arange(40) * 0.3 + k))
            items.append((fan(x, 0.0, 0.0, ranges, stamp_ns=t, source="lidar"), LIDAR))
        else:
            side = 1.0 if k % 2 else -1.0
            rng = 1.2 + 0.3 * math.sin(k)
            lobe = fan(x, 0.6 * side, side * math.pi / 2, [rng] * 9, span=0.9, stamp_ns=t, source=f"us{k % 4}")
            items.append((lobe, SONAR))
    return items


@pytest.mark.parametrize("batch_sets", [1, 3, 256])
def test_a_drive_with_held_echoes_fuses_to_the_per_set_grid(batch_sets: int) -> None:
    params = FusionParams(explain_away_lag_s=0.3)
    items = drive(120, S // 40)
    one, many = grids(items, params, ("low", "tall"), batch_sets)
    assert one.echoes_explained > 50  # the held echoes were fused between sets, many times
    assert_same_grid(one, many)


def test_holes_clearing_and_marking_only_sensors_and_repeats_fuse_to_the_per_set_grid() -> None:
    holes = Fences.from_contours(
        [*free_space_with_hole(size_m=3.0, hole_m=1.0), obstacle_polyline()], stamp_ns=2 * S, frame_id="map"
    )
    base = fan(0.5, 0.2, 0.3, [2.0, 2.5, 2.2, 1.8], stamp_ns=S)
    items: list[Item] = [
        (base, LIDAR),
        (dataclasses.replace(base, stamp_ns=S + 1), LIDAR),  # the same view again: skipped
        (holes, FuseOptions()),
        (fan(0.0, 0.0, 1.0, [1.5] * 5, stamp_ns=3 * S), FuseOptions(clears=False)),
        (fan(0.2, 0.1, 2.0, [1.5] * 5, stamp_ns=4 * S, source="b"), FuseOptions(marks=False)),
        (Fences.from_contours([], stamp_ns=5 * S, frame_id="map"), FuseOptions()),
        (fan(-0.3, 0.4, -1.0, [1.0, 2.0, 1.0], stamp_ns=6 * S, source="c"), SONAR),
        (fan(-0.3, 0.3, -1.2, [1.0, 2.1, 1.2], stamp_ns=9 * S, source="d"), SONAR),
    ]
    one, many = grids(items, FusionParams(), ("low", "tall"), 256)
    assert one.repeat_views["lidar"] == 1
    assert_same_grid(one, many)
    for key in one.tile_keys:
        assert one._tiles[key].observed.any()


def test_stamps_going_back_keep_the_order_of_the_held_echoes() -> None:
    params = FusionParams(explain_away_lag_s=0.1)
    items = drive(60, S // 50)
    items = items[:30] + [(dataclasses.replace(f, stamp_ns=f.stamp_ns - S // 2), o) for f, o in items[30:]]
    one, many = grids(items, params, ("low", "tall"), 256)
    assert one.echoes_explained > 10
    assert_same_grid(one, many)


@st.composite
def drives(draw: st.DrawFn) -> tuple[list[Item], FusionParams, int]:
    n = draw(st.integers(1, 30))
    items: list[Item] = []
    t = 0
    for _ in range(n):
        t += draw(st.integers(-S // 10, S // 5))
        x, y = draw(st.floats(-4, 4)), draw(st.floats(-4, 4))
        heading = draw(st.floats(-math.pi, math.pi))
        k = draw(st.integers(2, 8))
        ranges = draw(st.lists(st.floats(0.2, 4.0), min_size=k, max_size=k))
        edge_c = draw(st.lists(st.floats(0.0, 1.0), min_size=k, max_size=k))
        span = draw(st.floats(0.1, 1.9 * math.pi))
        source = draw(st.sampled_from(["lidar", "us0", "us1"]))
        options = LIDAR if source == "lidar" else SONAR
        echo = draw(st.booleans())
        items.append(
            (fan(x, y, heading, ranges, span=span, edge_c=edge_c, echo=echo, stamp_ns=t, source=source), options)
        )
    params = FusionParams(
        explain_away_lag_s=draw(st.sampled_from([0.0, 0.1, 0.5])),
        repeat_view_distance_m=draw(st.sampled_from([0.0, 0.05, 1.0])),
    )
    return items, params, draw(st.integers(1, 8))


@settings(max_examples=30, deadline=None)
@given(case=drives())
def test_generated_drives_fuse_to_the_per_set_grid(case: tuple[list[Item], FusionParams, int]) -> None:
    items, params, batch_sets = case
    one, many = grids(items, params, ("low", "tall"), batch_sets)
    assert_same_grid(one, many)


@pytest.mark.parametrize(
    ("log", "pipeline", "n"),
    [("street.mcap", "street", 400), ("car_park.bag", "car_park", 200), ("indoor", "indoor", 200)],
)
def test_sample_log_sets_fuse_to_the_per_set_grid(log: str, pipeline: str, n: int) -> None:
    config = load_config(PIPELINES_DIR / f"{pipeline}.yaml")
    with open_log(SAMPLES / log) as source:
        stage = SensorStage(source, config)
        plan = _plan_from_stage(stage, config)
        sets = list(itertools.islice(stage, n))
    items = [(f, plan.options(f.source)) for f in sets]
    one = TiledGrid(config.grid.resolution_m, config.grid.tile_cells, params=config.fusion, layers=plan.layers)
    for f in sets:
        plan.fuse(one, f)
    one.flush()
    many = TiledGrid(config.grid.resolution_m, config.grid.tile_cells, params=config.fusion, layers=plan.layers)
    many.fuse_many(items)
    many.flush()
    assert one.cells_updated_total > 10_000
    assert_same_grid(one, many)


def test_a_set_in_another_frame_names_its_source_after_fusing_the_sets_before_it() -> None:
    good = fan(0.0, 0.0, 0.0, [2.0, 2.0, 2.0], stamp_ns=S)
    bad = dataclasses.replace(fan(1.0, 0.0, 0.0, [2.0, 2.0], stamp_ns=2 * S, source="us_fl"), frame_id="odom")
    grid = TiledGrid(0.1, 32, layers=("low", "tall"))
    with pytest.raises(SetFuseError, match="frame 'odom'") as err:
        grid.fuse_many([(good, LIDAR), (bad, SONAR)])
    assert err.value.source == "us_fl"
    assert grid.n_fused == 1
    assert grid.cells_updated_total > 100


def test_without_the_kernels_the_batch_is_the_per_set_path() -> None:
    items = drive(30, S // 40)
    previous = kernels.set_enabled(False)
    try:
        one, many = grids(items, FusionParams(explain_away_lag_s=0.3), ("low", "tall"), 4)
    finally:
        kernels.set_enabled(previous)
    assert_same_grid(one, many)
    assert one.echoes_explained > 10


@st.composite
def sonar_drives(draw: st.DrawFn) -> tuple[list[Item], FusionParams, int]:
    """Ultrasonic readings (0-3 echoes) from the real model along a wobbly path: free space beyond
    the first echo, held with its own lag, beside the echo arcs and a LiDAR-like fan now and then."""
    from fencesctl.core.readings import UltrasonicReading
    from fencesctl.core.transforms import SE2
    from fencesctl.sensors.ultrasonic import UltrasonicModel

    model = UltrasonicModel()
    n = draw(st.integers(2, 40))
    items: list[Item] = []
    t = 0
    for k in range(n):
        t += draw(st.integers(-S // 20, S // 5))
        x = 0.25 * k + draw(st.floats(-0.1, 0.1))
        yaw = -math.pi / 2 + draw(st.floats(-0.4, 0.4))
        if draw(st.integers(0, 9)) == 0:
            items.append((fan(x, 0.0, yaw, [3.0, 3.0, 3.0], stamp_ns=t, source="lidar"), LIDAR))
            continue
        echoes = sorted(draw(st.lists(st.floats(0.3, 4.4), max_size=3)))
        reading = UltrasonicReading(
            stamp_ns=t,
            frame_id="us",
            field_of_view_rad=1.0,
            min_range_m=0.2,
            max_range_m=4.5,
            echoes_m=np.array(echoes),
        )
        source = draw(st.sampled_from(["us0", "us1"]))
        local = model.convert(reading, source=source)
        items.append((local.transformed(SE2(x, 0.0, yaw), "map"), SONAR))
    params = FusionParams(
        explain_away_lag_s=draw(st.sampled_from([0.0, 0.3, 1.0])),
        beyond_echo_lag_s=draw(st.sampled_from([0.0, 0.2, 0.5])),
        repeat_view_distance_m=draw(st.sampled_from([0.0, 0.05])),
    )
    return items, params, draw(st.integers(1, 8))


@settings(max_examples=25, deadline=None)
@given(case=sonar_drives())
def test_sonar_drives_with_free_space_beyond_the_first_echo_fuse_to_the_per_set_grid(
    case: tuple[list[Item], FusionParams, int],
) -> None:
    items, params, batch_sets = case
    one, many = grids(items, params, ("low", "tall"), batch_sets)
    assert_same_grid(one, many)


def test_a_sonar_drive_that_clears_beyond_first_echoes_fuses_to_the_per_set_grid() -> None:
    from fencesctl.core.readings import UltrasonicReading
    from fencesctl.core.transforms import SE2
    from fencesctl.sensors.ultrasonic import UltrasonicModel

    model = UltrasonicModel()
    items: list[Item] = []
    for k in range(60):
        echoes = np.array([] if k % 3 else [1.0, 2.6])  # two in three readings see the lobe free
        reading = UltrasonicReading(
            stamp_ns=k * S // 10,
            frame_id="us",
            field_of_view_rad=1.0,
            min_range_m=0.2,
            max_range_m=4.5,
            echoes_m=echoes,
        )
        local = model.convert(reading, source=f"us{k % 2}")
        items.append((local.transformed(SE2(0.1 * k, 0.0, -math.pi / 2), "map"), SONAR))
    params = FusionParams(explain_away_lag_s=1.5, beyond_echo_lag_s=0.5)
    for batch_sets in (1, 7, 256):
        one, many = grids(items, params, ("low", "tall"), batch_sets)
        assert one.beyond_cleared > 5
        assert_same_grid(one, many)


def test_the_tile_pool_grows_and_takes_in_tiles_the_per_set_path_made() -> None:
    """Tiny tiles (hundreds of them, the pool doubles several times), some made first by ``fuse``: the same grid."""
    params = FusionParams(explain_away_lag_s=0.3)
    items = drive(80, S // 40)
    one = TiledGrid(0.1, 4, params=params, layers=("low", "tall"))
    for fences, options in items:
        one.fuse(fences, **dataclasses.asdict(options))
    one.flush()
    many = TiledGrid(0.1, 4, params=params, layers=("low", "tall"))
    for fences, options in items[:15]:  # tiles of the per-set path, moved into the pool later
        many.fuse(fences, **dataclasses.asdict(options))
    first = {key: many._tiles[key].logodds.copy() for key in many.tile_keys}
    many.fuse_many(items[15:40], batch_sets=7)
    many.fuse_many(items[40:], batch_sets=256)
    many.flush()
    assert many._pool_lo is not None
    assert len(many._pool) > 16 * 4  # grown at least three times
    assert set(first) <= set(many.tile_keys)
    assert_same_grid(one, many)
    pooled = [many._tiles[key] for key in many._pool_index if key in many._tiles]
    assert len(pooled) > 16 * 2
    for tile in pooled:  # every kept tile a batch spanned is a view of its slot in the grown pool
        assert np.shares_memory(tile.logodds, many._pool_lo)


@settings(max_examples=40, deadline=None)
@given(
    data=st.data(),
    n=st.integers(1, 12),
    shift=st.sampled_from([0, 4, 8]),
)
def test_rings_filled_on_shared_canvases_are_the_cells_fill_rings_gives(
    data: st.DataObject, n: int, shift: int
) -> None:
    """Windows of many widths stacked on canvases: each ring's cells as its own ``fill_rings`` call (bit for bit).

    Some rings reach past their window (those are filled on their own), some into the rows of the
    next window on the canvas, where no check of the canvas could see them.
    """
    pieces = []
    for _ in range(n):
        rows = data.draw(st.integers(1, 40))
        cols = data.draw(st.integers(1, 300))
        k = data.draw(st.integers(1, 7))
        reach = data.draw(st.sampled_from([0.0, 0.0, 0.0, 3.0]))
        u = data.draw(st.lists(st.floats(-reach, cols - 1 + reach), min_size=k, max_size=k))
        v = data.draw(st.lists(st.floats(-reach, rows - 1 + reach), min_size=k, max_size=k))
        pieces.append(((rows, cols), np.column_stack([u, v])))
    got = _fill_fans(pieces, shift)
    for (shape, ring), flat in zip(pieces, got, strict=True):
        want = np.flatnonzero(fill_rings(shape, ring, np.array([0, ring.shape[0]]), shift=shift))
        np.testing.assert_array_equal(flat, want)


def test_a_ring_past_its_window_does_not_fill_the_next_window_on_the_canvas() -> None:
    """A vertex two rows below its 29-row window lands, on the shared canvas, in the next window's first row.

    Found by Hypothesis: the canvas check saw a cell inside a window and took it for that window's.
    """
    pieces = [
        ((29, 2), np.array([[1.0, 31.0]])),  # outside its window, in the gap rows + 2 = next band's row 0
        ((1, 2), np.array([[0.0, 0.0]])),
    ]
    got = _fill_fans(pieces, 0)
    for (shape, ring), flat in zip(pieces, got, strict=True):
        want = np.flatnonzero(fill_rings(shape, ring, np.array([0, ring.shape[0]]), shift=0))
        np.testing.assert_array_equal(flat, want)
    np.testing.assert_array_equal(got[1], [0])
