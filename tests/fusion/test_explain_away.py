"""Echo arcs explained away by other readings' free space (fusion/explain_away.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from fencesctl.core import Contour, ContourClass, ContourKind, Fences, GridSpec, Label
from fencesctl.core.errors import PipelineConfigError
from fencesctl.fusion.explain_away import explained, split_patch
from fencesctl.fusion.logodds import clamp_bounds, expit, logit
from fencesctl.fusion.params import FusionParams
from fencesctl.fusion.rasterise import Patch
from fencesctl.fusion.tiled_grid import TiledGrid

RES = 0.1
S = 1_000_000_000
PARAMS = FusionParams()


def patch_of(logodds: list[list[float]], row0: int = 10, col0: int = 20) -> Patch:
    values = np.asarray(logodds, dtype=np.float32)
    spec = GridSpec(col0 * RES, row0 * RES, RES, *values.shape)
    return Patch(spec, row0, col0, values, values != 0)


def test_split_keeps_free_cells_and_crops_the_obstacle_part() -> None:
    patch = patch_of([[-0.4, -0.4, 0.0, -0.2], [-0.4, 1.5, 2.0, -0.2], [0.0, 0.0, 0.7, 0.0]])
    free, obstacle = split_patch(patch)
    np.testing.assert_array_equal(free.logodds, np.minimum(patch.logodds, 0))
    np.testing.assert_array_equal(free.observed, patch.observed)  # band cells stay observed, with 0
    assert obstacle is not None
    assert (obstacle.row0, obstacle.col0) == (11, 21)
    np.testing.assert_array_equal(obstacle.logodds, np.array([[1.5, 2.0], [0.0, 0.7]], dtype=np.float32))
    np.testing.assert_array_equal(obstacle.observed, [[True, True], [False, True]])
    assert obstacle.spec.origin_x_m == pytest.approx(21 * RES)
    assert obstacle.spec.origin_y_m == pytest.approx(11 * RES)


def test_split_of_a_free_only_patch_has_no_obstacle_part() -> None:
    _, obstacle = split_patch(patch_of([[-0.4, 0.0], [-0.1, -0.4]]))
    assert obstacle is None


def arc_patch(strengths: list[float]) -> Patch:
    p = 0.5 + (PARAMS.hit_p - 0.5) * np.asarray(strengths)
    return patch_of([list(logit(p))])


def strengths_of(patch: Patch) -> np.ndarray:
    return (expit(patch.logodds[0]) - 0.5) / (PARAMS.hit_p - 0.5)


def test_arc_over_unknown_or_occupied_cells_keeps_its_strength() -> None:
    arc = arc_patch([0.8, 0.5, 0.16])
    for belief in ([0.0, 0.0, 0.0], [3.48, 0.0, 1.0]):
        out = explained(arc, np.array([belief], dtype=np.float32), PARAMS)
        np.testing.assert_allclose(strengths_of(out), [0.8, 0.5, 0.16], rtol=1e-5)


def test_cells_seen_free_get_their_belief_over_one_half() -> None:
    low = clamp_bounds(PARAMS)[0]  # saturated free: P = 0.12
    arc = arc_patch([0.8, 0.8, 0.8])
    out = explained(arc, np.array([[low, float(logit(0.3)), 3.0]], dtype=np.float32), PARAMS)
    # by hand: 0.8 * 0.12 / 0.5, 0.8 * 0.3 / 0.5, 0.8
    np.testing.assert_allclose(strengths_of(out), [0.192, 0.48, 0.8], rtol=1e-4)


def test_an_arc_wholly_in_free_space_keeps_full_strength_on_its_least_free_cell() -> None:
    arc = arc_patch([0.9, 0.9, 0.9])
    out = explained(
        arc, np.array([[float(logit(0.12)), float(logit(0.3)), float(logit(0.2))]], dtype=np.float32), PARAMS
    )
    np.testing.assert_allclose(strengths_of(out), [0.9 * 0.12 / 0.3, 0.9, 0.9 * 0.2 / 0.3], rtol=1e-4)


@settings(max_examples=60, deadline=None)
@given(
    hnp.arrays(np.float64, 6, elements=st.floats(0.01, 1.0)),
    hnp.arrays(np.float64, 6, elements=st.floats(-2.0, 3.5)),
)
def test_explaining_away_never_strengthens_and_keeps_one_cell_whole(strength: np.ndarray, belief: np.ndarray) -> None:
    arc = arc_patch(list(strength))
    out = strengths_of(explained(arc, belief[None, :].astype(np.float32), PARAMS))
    assert np.all(out <= strength * (1 + 1e-4) + 1e-6)
    assert np.all(out >= 0)
    top = int(np.argmax(belief))
    assert out[top] == pytest.approx(strength[top], rel=1e-4, abs=1e-6)


def echo(stamp_s: float) -> Fences:
    """A free box below an echo arc along y = 2.05 from x = 0.05 to 3.05 (an ultrasonic reading, schematically)."""
    free = Contour(
        np.array([[0.02, 0.02], [3.02, 0.02], [3.02, 1.82], [0.02, 1.82]]),
        ContourKind.POLYGON,
        ContourClass.FREE_SPACE,
        existence=0.5,
        label=Label.FIELD_OF_VIEW,
        contour_id=0,
    )
    arc = Contour(
        np.array([[0.05, 2.05], [3.05, 2.05]]),
        ContourKind.POLYLINE,
        ContourClass.OBSTACLE,
        sigma_m=0.05,
        existence=0.8,
        contour_id=1,
    )
    return Fences.from_contours([free, arc], stamp_ns=round(stamp_s * S), frame_id="map", source="us")


def clearing(stamp_s: float) -> Fences:
    """Free space of certainty 1 over x in [2.0, 3.2], y in [1.5, 2.6]: another sensor looked through the arc's right part."""
    box = Contour(
        np.array([[2.0, 1.5], [3.2, 1.5], [3.2, 2.6], [2.0, 2.6]]),
        ContourKind.POLYGON,
        ContourClass.FREE_SPACE,
        existence=1.0,
        label=Label.FIELD_OF_VIEW,
        contour_id=0,
    )
    return Fences.from_contours([box], stamp_ns=round(stamp_s * S), frame_id="map", source="us2")


def logodds_at(grid: TiledGrid, x: float, y: float) -> float:
    spec = GridSpec(math.floor(x / RES) * RES, math.floor(y / RES) * RES, RES, 1, 1)
    value, _, _ = grid.to_dense(spec)
    return float(value[0, 0])


def test_grid_holds_the_echo_then_fuses_it_explained_by_later_free_space() -> None:
    grid = TiledGrid(RES, tile_cells=16, frame_id="map")
    plain = TiledGrid(RES, tile_cells=16, frame_id="map")
    grid.fuse(echo(0.0), explains_away=True)
    plain.fuse(echo(0.0))
    assert grid.n_held == 1
    assert logodds_at(grid, 0.55, 2.05) == 0.0  # held: the arc is not in the grid yet
    assert logodds_at(grid, 0.55, 1.05) < 0  # its free space is
    for k in range(5):
        grid.fuse(clearing(0.1 * (k + 1)), explains_away=True)
        plain.fuse(clearing(0.1 * (k + 1)))
    assert grid.n_held == 1  # not due before 6 s
    grid.fuse(clearing(6.5))  # a later reading makes it due
    plain.fuse(clearing(6.5))
    assert grid.n_held == 0
    assert grid.echoes_explained == 1
    lo, _ = clamp_bounds(PARAMS)
    # x = 0.55: nobody saw the arc's left part free, full strength: P = 0.5 + 0.4 * 0.8
    assert logodds_at(grid, 0.55, 2.05) == pytest.approx(float(logit(0.82)), abs=1e-5)
    assert logodds_at(grid, 0.55, 2.05) == pytest.approx(logodds_at(plain, 0.55, 2.05), abs=1e-5)
    # x = 2.55: five free readings saturated it (P = 0.12) before the echo was fused; its
    # strength is scaled by 0.12 / 0.5, and the sixth free reading came after it
    scaled = float(logit(0.5 + 0.4 * 0.8 * 0.12 / 0.5))
    expected = max(lo, lo + scaled + float(logit(0.4)))
    assert logodds_at(grid, 2.55, 2.05) == pytest.approx(expected, abs=1e-4)
    # without explaining away the echo came first and the same six free readings leave more of it
    assert logodds_at(plain, 2.55, 2.05) == pytest.approx(max(lo, float(logit(0.82)) + 6 * float(logit(0.4))), abs=1e-4)
    assert logodds_at(grid, 2.55, 2.05) <= logodds_at(plain, 2.55, 2.05)


def test_free_space_of_a_sensor_that_cannot_see_the_class_explains_nothing_away() -> None:
    grid = TiledGrid(RES, tile_cells=16, frame_id="map", layers=("low", "tall"))
    grid.fuse(echo(0.0), sees=("low", "tall"), explains_away=True)
    for k in range(5):  # a LiDAR-like sensor clears only the tall layer
        grid.fuse(clearing(0.1 * (k + 1)), sees=("tall",))
    grid.flush()
    # the low layer never saw x = 2.55 free: the echo keeps full strength there
    assert logodds_at(grid, 2.55, 2.05) == pytest.approx(float(logit(0.82)), abs=1e-5)


def test_flush_fuses_everything_held_and_an_explained_grid_equals_the_plain_one_without_other_readings() -> None:
    grid = TiledGrid(RES, tile_cells=16, frame_id="map")
    plain = TiledGrid(RES, tile_cells=16, frame_id="map")
    grid.fuse(echo(0.0), explains_away=True)
    plain.fuse(echo(0.0))
    assert grid.flush() == 1
    assert grid.flush() == 0
    a, spec_a, obs_a = grid.to_dense()
    b, spec_b, obs_b = plain.to_dense()
    assert spec_a == spec_b
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_allclose(a, b, atol=1e-5)
    assert grid.n_fused == plain.n_fused == 1


def test_lag_is_validated() -> None:
    with pytest.raises(PipelineConfigError, match=r"fusion\.explain_away_lag_s"):
        FusionParams(explain_away_lag_s=-1.0)
    with pytest.raises(PipelineConfigError, match=r"fusion\.explain_away_lag_s"):
        FusionParams(explain_away_lag_s=math.inf)
