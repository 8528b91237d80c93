"""GridSpec: metres <-> cells with the documented cell-centre convention."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fencesctl.core import FencesValidationError, GridSpec


def test_cell_of_and_centres() -> None:
    spec = GridSpec(origin_x_m=-1.0, origin_y_m=2.0, resolution_m=0.5, rows=4, cols=6)
    rc = spec.cell_of([[-1.0, 2.0], [-0.01, 2.49], [0.0, 2.5]])
    assert rc.tolist() == [[0, 0], [0, 1], [1, 2]]
    np.testing.assert_allclose(spec.cell_centres([0, 1], [0, 2]), [[-0.75, 2.25], [0.25, 2.75]])
    assert spec.shape == (4, 6)
    assert spec.extent_m == (-1.0, 2.0, 2.0, 4.0)


def test_cell_coords_put_centres_on_integers() -> None:
    spec = GridSpec(0.0, 0.0, 0.1, 10, 10)
    uv = spec.to_cell_coords(spec.cell_centres([3], [7]))
    np.testing.assert_allclose(uv, [[7.0, 3.0]], atol=1e-12)


@given(st.floats(-50, 50), st.floats(-50, 50), st.floats(0.01, 2.0))
def test_cell_coords_round_trip(x: float, y: float, res: float) -> None:
    spec = GridSpec(-3.0, 4.0, res, 10, 10)
    back = spec.from_cell_coords(spec.to_cell_coords([[x, y]]))
    np.testing.assert_allclose(back, [[x, y]], atol=1e-9)


def test_covering_aligns_to_resolution() -> None:
    spec = GridSpec.covering(-0.33, 0.27, 1.01, 1.0, 0.1)
    assert spec.origin_x_m == pytest.approx(-0.4)
    assert spec.origin_y_m == pytest.approx(0.2)
    x0, x1, y0, y1 = spec.extent_m
    assert x0 <= -0.33
    assert x1 >= 1.01
    assert y0 <= 0.27
    assert y1 >= 1.0


def test_bad_resolution() -> None:
    with pytest.raises(FencesValidationError, match="resolution_m"):
        GridSpec(0.0, 0.0, 0.0, 1, 1)
