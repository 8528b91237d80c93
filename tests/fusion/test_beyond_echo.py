"""Free space beyond an ultrasonic reading's first echo, confirmed ray by ray by the fused map."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fencesctl.core import GridSpec
from fencesctl.core.errors import PipelineConfigError
from fencesctl.core.readings import UltrasonicReading
from fencesctl.fusion.explain_away import Beyond, beyond_cleared, beyond_contours
from fencesctl.fusion.params import FusionParams
from fencesctl.fusion.rasterise import Patch
from fencesctl.fusion.tiled_grid import TiledGrid
from fencesctl.sensors.ultrasonic import UltrasonicModel, UltrasonicParams

RES = 0.1
PARAMS = FusionParams()
FREE = -2.0  # log-odds of a cell other readings saw free (P 0.12)


def row_patch(cols: int, col0: int = 0) -> Patch:
    """One row of cells on the x axis from ``col0``, every one with free increment -0.4."""
    spec = GridSpec(col0 * RES, -0.5 * RES, RES, 1, cols)
    values = np.full((1, cols), -0.4, dtype=np.float32)
    return Patch(spec, 0, col0, values, np.ones((1, cols), dtype=bool))


def kept(out: Patch | None) -> list[int]:
    return [] if out is None else [int(c) for c in np.flatnonzero(out.observed[0])]


def patch_at_origin_row() -> tuple[Patch, Beyond]:
    # cells 0..29 along +x, centres at 0.05 .. 2.95 m; sensor at the origin; first echo at 1.0 m
    patch = Patch(GridSpec(0.0, -0.05, RES, 1, 30), 0, 0, np.full((1, 30), -0.4, np.float32), np.ones((1, 30), bool))
    return patch, Beyond(patch, (0.0, -0.0), (1.0,))


def test_cells_behind_a_free_shell_are_kept_and_cells_before_the_echo_are_not() -> None:
    _patch, beyond = patch_at_origin_row()
    belief = np.full((1, 30), FREE, dtype=np.float32)
    belief[0, 15:] = 0.0  # the far part is unknown: not what blocks a ray (only the shell must be free)
    out = beyond_cleared(beyond, belief, PARAMS)
    # cells whose centre lies before the echo (0.05..0.95 m) belong to the reading's own free space
    assert kept(out) == list(range(10, 30))
    assert out is not None
    np.testing.assert_array_equal(out.logodds[0, 10:], np.float32(-0.4))
    np.testing.assert_array_equal(out.logodds[0, :10], np.float32(0.0))


def test_an_unknown_shell_blocks_every_ray_through_it() -> None:
    _patch, beyond = patch_at_origin_row()
    belief = np.full((1, 30), FREE, dtype=np.float32)
    belief[0, 11] = 0.0  # 1.1-1.2 m: inside the shell [0.9, 1.3] m, where the echo's reflector may be
    out = beyond_cleared(beyond, belief, PARAMS)
    # the cell at 1.05 m is before the unknown one: its ray is free up to it
    assert kept(out) == [10]


def test_a_cell_just_free_enough_counts_and_one_a_bit_less_free_does_not() -> None:
    _patch, beyond = patch_at_origin_row()
    for p, expect_all in ((0.4, True), (0.41, False)):
        belief = np.full((1, 30), FREE, dtype=np.float32)
        belief[0, 12] = math.log(p / (1 - p))  # in the shell
        out = beyond_cleared(beyond, belief, PARAMS)
        assert (kept(out) == list(range(10, 30))) is expect_all


def test_an_occupied_cell_after_the_shell_blocks_the_cells_behind_it() -> None:
    _patch, beyond = patch_at_origin_row()
    belief = np.full((1, 30), FREE, dtype=np.float32)
    belief[0, 20] = 1.0  # an obstacle other readings saw at 2.0-2.1 m
    out = beyond_cleared(beyond, belief, PARAMS)
    assert kept(out) == list(range(10, 20))


def test_the_shell_of_every_echo_before_the_cell_must_be_free() -> None:
    patch, _ = patch_at_origin_row()
    beyond = Beyond(patch, (0.0, 0.0), (1.0, 2.0))
    belief = np.full((1, 30), FREE, dtype=np.float32)
    belief[0, 21] = 0.0  # unknown in the second echo's shell [1.9, 2.3] m
    assert kept(beyond_cleared(beyond, belief, PARAMS)) == list(range(10, 21))


def test_shell_depth_is_configurable_and_validated() -> None:
    _patch, beyond = patch_at_origin_row()
    belief = np.full((1, 30), FREE, dtype=np.float32)
    belief[0, 14] = 0.0  # 1.4-1.5 m: outside the default 0.3 m shell, inside a 0.5 m one
    assert kept(beyond_cleared(beyond, belief, PARAMS)) == list(range(10, 30))
    assert kept(beyond_cleared(beyond, belief, FusionParams(beyond_echo_shell_m=0.5))) == list(range(10, 14))
    with pytest.raises(PipelineConfigError, match="beyond_echo_shell_m"):
        FusionParams(beyond_echo_shell_m=-0.1)


def reading(*echoes: float) -> UltrasonicReading:
    return UltrasonicReading(
        stamp_ns=7, frame_id="us", field_of_view_rad=1.0, min_range_m=0.2, max_range_m=4.5, echoes_m=np.asarray(echoes)
    )


def test_model_adds_free_space_of_low_existence_up_to_the_last_echo() -> None:
    model = UltrasonicModel()
    f = model.convert(reading(1.0, 2.0, 3.0), source="us")
    one = model.convert(reading(3.0), source="us")
    # the last contour is the single-echo free polygon cut at the last echo, a quarter as certain
    last = f.n_contours - 1
    np.testing.assert_array_equal(f.coords[f.contour_slice(last)], one.coords[one.contour_slice(0)])
    np.testing.assert_allclose(f.existence[f.contour_slice(last)], 0.25 * one.existence[one.contour_slice(0)])
    assert beyond_contours(f).tolist() == [False, False, False, False, True]
    assert not beyond_contours(model.convert(reading(1.0), source="us")).any()
    off = UltrasonicModel(UltrasonicParams(beyond_echo_certainty=0.0)).convert(reading(1.0, 2.0), source="us")
    assert off.n_contours == 3
    assert not beyond_contours(off).any()


def logodds_at(grid: TiledGrid, x_m: float) -> float:
    logodds, spec, _ = grid.to_dense()
    col, row = np.floor(spec.to_cell_coords([[x_m, 0.0]])[0] + 0.5).astype(int)
    return float(logodds[row, col])


def test_grid_clears_beyond_the_echo_only_where_other_readings_saw_the_shell_free() -> None:
    model = UltrasonicModel()
    grid = TiledGrid(RES)
    for k in range(5):  # five other sensors at the same place saw the lobe free (no echo)
        grid.fuse(model.convert(reading(), source=f"o{k}"))
    grid.fuse(model.convert(reading(1.0, 2.5), source="us"), explains_away=True)
    assert grid.n_held == 2  # its arcs and its free space beyond the first echo, held apart
    before = [logodds_at(grid, x) for x in (1.5, 2.0)]
    grid.flush()
    after = [logodds_at(grid, x) for x in (1.5, 2.0)]
    assert grid.beyond_cleared == 1
    # between the echoes the reading adds free evidence as its own free space would have
    assert after[0] < before[0] - 0.1
    assert after[1] < before[1] - 0.1


def test_without_other_readings_nothing_beyond_the_echo_is_cleared() -> None:
    model = UltrasonicModel()
    grid = TiledGrid(RES)
    grid.fuse(model.convert(reading(1.0, 2.5), source="us"), explains_away=True)
    grid.flush()
    assert grid.beyond_cleared == 0
    assert logodds_at(grid, 1.7) >= 0.0  # unknown shell: the region beyond the echo stays unknown
