"""Validation and manipulation of the columnar Fences model."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fencesctl.core import SE2, Contour, ContourClass, ContourKind, Fences, FencesValidationError, Label

SQUARE = [(0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (0.0, 2.0)]
HOLE = [(0.5, 0.5), (1.0, 0.5), (1.0, 1.0)]
WALL = [(3.0, 0.0), (3.0, 2.0)]


def sample() -> Fences:
    return Fences.from_contours(
        [
            Contour(
                SQUARE,
                ContourKind.POLYGON,
                ContourClass.FREE_SPACE,
                existence=0.7,
                label=Label.FIELD_OF_VIEW,
                contour_id=10,
            ),
            Contour(HOLE, ContourKind.POLYGON, ContourClass.FREE_SPACE, existence=0.7, contour_id=11, parent_id=10),
            Contour(
                WALL, ContourKind.POLYLINE, ContourClass.OBSTACLE, sigma_m=[0.1, 0.2], existence=0.5, contour_id=12
            ),
        ],
        stamp_ns=5,
        frame_id="odom",
        source="lidar",
    )


def test_columnar_layout() -> None:
    f = sample()
    assert f.n_contours == 3
    assert f.n_vertices == 9
    assert f.offsets.tolist() == [0, 4, 7, 9]
    assert f.coords.dtype == np.float64
    assert f.coords.shape == (9, 2)
    assert f.vertex_contour.tolist() == [0, 0, 0, 0, 1, 1, 1, 2, 2]
    assert f.parent_id.tolist() == [-1, 10, -1]
    assert f.sigma_m[7:].tolist() == [0.1, 0.2]
    assert not f.coords.flags.writeable


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"coords": [[0, 0], [1, math.nan], [1, 1]]}, "coords"),
        ({"existence": [0.5, 1.5, 0.5]}, "existence"),
        ({"sigma_m": [0.0, -0.1, 0.0]}, "sigma_m"),
        ({"label": [0, 7, 0]}, "label"),
    ],
)
def test_vertex_fields_validated(change: dict[str, Any], field: str) -> None:
    base: dict[str, Any] = {
        "coords": [[0, 0], [1, 0], [1, 1]],
        "offsets": [0, 3],
        "sigma_m": [0.0] * 3,
        "existence": [0.5] * 3,
        "label": [0] * 3,
        "kind": [ContourKind.POLYGON],
        "contour_class": [ContourClass.FREE_SPACE],
        "contour_id": [0],
        "parent_id": [-1],
    }
    base.update(change)
    with pytest.raises(FencesValidationError, match=field):
        Fences(**base)


def test_minimum_vertex_counts() -> None:
    with pytest.raises(FencesValidationError, match="polygon needs >= 3"):
        Fences.from_contours([Contour([(0, 0), (1, 0)], ContourKind.POLYGON, ContourClass.FREE_SPACE)])
    with pytest.raises(FencesValidationError, match="polyline needs >= 2"):
        Fences.from_contours([Contour([(0, 0)], ContourKind.POLYLINE, ContourClass.OBSTACLE)])


def test_offsets_and_ids_validated() -> None:
    f = sample()
    with pytest.raises(FencesValidationError, match="offsets"):
        Fences(**{**_fields(f), "offsets": [0, 4, 7, 8]})
    with pytest.raises(FencesValidationError, match="unique"):
        Fences(**{**_fields(f), "contour_id": [1, 1, 2], "parent_id": [-1, -1, -1]})
    with pytest.raises(FencesValidationError, match="parent_id"):
        Fences(**{**_fields(f), "parent_id": [-1, 12, -1]})  # a polyline cannot be a parent


def _fields(f: Fences) -> dict[str, Any]:
    names = ["coords", "offsets", "sigma_m", "existence", "label", "kind", "contour_class", "contour_id", "parent_id"]
    return {n: getattr(f, n) for n in names}


def test_select_drops_orphan_holes() -> None:
    f = sample()
    kept = f.select([False, True, True])
    assert kept.contour_id.tolist() == [12]
    assert kept.n_vertices == 2


def test_transform_whole_set() -> None:
    f = sample()
    moved = f.transformed(SE2(1.0, 2.0, math.pi / 2), "map")
    assert moved.frame_id == "map"
    # (2, 0) rotated by 90 deg is (0, 2), then shifted by (1, 2)
    np.testing.assert_allclose(moved.coords[1], [1.0, 4.0], atol=1e-12)
    np.testing.assert_array_equal(moved.existence, f.existence)
    back = moved.transformed(SE2(1.0, 2.0, math.pi / 2).inverse(), "odom")
    np.testing.assert_allclose(back.coords, f.coords, atol=1e-12)


def test_concat_keeps_order_and_rejects_mixed_frames() -> None:
    a = sample()
    b = Fences.from_contours(
        [Contour(WALL, ContourKind.POLYLINE, ContourClass.OBSTACLE, contour_id=99)], frame_id="odom"
    )
    c = Fences.concat([a, b])
    assert c.contour_id.tolist() == [10, 11, 12, 99]
    assert c.offsets.tolist() == [0, 4, 7, 9, 11]
    with pytest.raises(FencesValidationError, match="frames"):
        Fences.concat([a, Fences.empty(frame_id="map")])


@given(
    st.lists(st.integers(min_value=2, max_value=8), min_size=0, max_size=6),
    st.floats(-10, 10),
    st.floats(-10, 10),
    st.floats(-math.pi, math.pi),
)
def test_transform_preserves_lengths(counts: list[int], x: float, y: float, yaw: float) -> None:
    rng = np.random.default_rng(len(counts))
    contours = [
        Contour(rng.normal(size=(n, 2)), ContourKind.POLYLINE, ContourClass.OBSTACLE, contour_id=i)
        for i, n in enumerate(counts)
    ]
    f = Fences.from_contours(contours)
    g = f.transformed(SE2(x, y, yaw), "w")
    d0 = np.linalg.norm(np.diff(f.coords, axis=0), axis=1)
    d1 = np.linalg.norm(np.diff(g.coords, axis=0), axis=1)
    np.testing.assert_allclose(d0, d1, atol=1e-9)


@given(st.floats(-50, 50), st.floats(-50, 50), st.floats(-math.pi, math.pi))
def test_fast_transform_equals_validated_transform(x: float, y: float, yaw: float) -> None:
    f = sample()
    fast = f.transformed(SE2(x, y, yaw), "map")
    slow = Fences(
        **{**_fields(f), "coords": SE2(x, y, yaw).apply(f.coords)}, stamp_ns=f.stamp_ns, frame_id="map", source=f.source
    )
    np.testing.assert_array_equal(fast.coords, slow.coords)
    assert not fast.coords.flags.writeable
    for name in ("offsets", "sigma_m", "existence", "label", "kind", "contour_class", "contour_id", "parent_id"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name))
    assert (fast.frame_id, fast.stamp_ns, fast.source) == (slow.frame_id, slow.stamp_ns, slow.source)
    np.testing.assert_array_equal(fast.vertex_contour, slow.vertex_contour)
    assert f.frame_id == "odom"  # the original is untouched
