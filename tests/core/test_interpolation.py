"""The shared interpolation of vertex values along contours."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fencesctl.core import Contour, ContourClass, ContourKind, Fences, interpolate, resample, segments


def test_interpolate_linear() -> None:
    np.testing.assert_allclose(interpolate(0.2, 0.6, [0.0, 0.25, 1.0]), [0.2, 0.3, 0.6])
    assert float(interpolate(1.0, 3.0, 2.0)) == 3.0  # t clipped to [0, 1]


def test_segments_close_polygons_only() -> None:
    f = Fences.from_contours(
        [
            Contour([(0, 0), (1, 0), (1, 1)], ContourKind.POLYGON, ContourClass.FREE_SPACE),
            Contour([(5, 0), (6, 0), (7, 0)], ContourKind.POLYLINE, ContourClass.OBSTACLE),
        ]
    )
    i0, i1, c = segments(f)
    assert list(zip(i0.tolist(), i1.tolist(), strict=True)) == [(0, 1), (1, 2), (2, 0), (3, 4), (4, 5)]
    assert c.tolist() == [0, 0, 0, 1, 1]


def test_resample_values_between_vertices() -> None:
    f = Fences.from_contours(
        [
            Contour(
                [(0, 0), (1, 0)], ContourKind.POLYLINE, ContourClass.OBSTACLE, sigma_m=[0.0, 1.0], existence=[1.0, 0.0]
            )
        ]
    )
    pts, sig, ex, con = resample(f, 0.25)
    np.testing.assert_allclose(pts[:, 0], [0.0, 0.25, 0.5, 0.75, 1.0])
    np.testing.assert_allclose(sig, pts[:, 0])
    np.testing.assert_allclose(ex, 1.0 - pts[:, 0])
    assert set(con.tolist()) == {0}
    with pytest.raises(ValueError, match="step_m"):
        resample(f, 0.0)


@given(st.floats(0.01, 2.0), st.integers(3, 12))
def test_resample_spacing_bounded(step: float, n: int) -> None:
    angle = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.column_stack([np.cos(angle), np.sin(angle)]) * 3.0
    f = Fences.from_contours([Contour(ring, ContourKind.POLYGON, ContourClass.FREE_SPACE)])
    pts, _, _, _ = resample(f, step)
    closed = np.vstack([pts, pts[:1]])
    gaps = np.linalg.norm(np.diff(closed, axis=0), axis=1)
    assert gaps.max() <= step + 1e-9
