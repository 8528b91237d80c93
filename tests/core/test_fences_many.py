"""Fences.many: many sets from pooled columns, validated once, equal to the constructor's sets."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fencesctl.core import ContourKind, Fences, FencesValidationError
from fencesctl.core.fences import NO_PARENT, FencesColumns

FIELDS = ("coords", "offsets", "sigma_m", "existence", "label", "kind", "contour_class", "contour_id", "parent_id")


def _reference(columns: FencesColumns, bounds: list[int], s: int, **meta: Any) -> Fences:
    return columns.set_of(np.asarray(bounds, dtype=np.int64), s, **meta)


def _assert_same(got: Fences, want: Fences) -> None:
    for name in (*FIELDS, "vertex_contour"):
        a, b = getattr(got, name), getattr(want, name)
        assert a.dtype == b.dtype, name
        assert a.shape == b.shape, name
        assert np.array_equal(a, b), name
        assert not a.flags.writeable, name
    for name in ("stamp_ns", "frame_id", "source", "viewpoint"):
        assert getattr(got, name) == getattr(want, name), name
        assert type(getattr(got, name)) is type(getattr(want, name)), name


@st.composite
def batches(draw: st.DrawFn) -> tuple[FencesColumns, list[int]]:
    n_sets = draw(st.integers(0, 5))
    counts: list[int] = []
    kinds: list[int] = []
    ids: list[int] = []
    bounds = [0]
    for _ in range(n_sets):
        k = draw(st.integers(0, 4))
        first = draw(st.integers(-3, 3))
        for j in range(k):
            kind = draw(st.sampled_from([0, 1]))
            kinds.append(kind)
            counts.append(draw(st.integers(3 if kind == 0 else 2, 6)))
            ids.append(first + 2 * j)
        bounds.append(bounds[-1] + k)
    n = sum(counts)
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    columns = FencesColumns(
        coords=rng.normal(size=(n, 2)),
        offsets=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
        sigma_m=rng.uniform(0.0, 1.0, n),
        existence=rng.uniform(0.0, 1.0, n),
        label=rng.integers(0, 2, n).astype(np.int8),
        kind=np.array(kinds, dtype=np.int8),
        contour_class=rng.integers(0, 2, len(kinds)).astype(np.int8),
        contour_id=np.array(ids, dtype=np.int64),
        parent_id=np.full(len(kinds), NO_PARENT, dtype=np.int64),
    )
    return columns, bounds


@settings(max_examples=60, deadline=None)
@given(batches())
def test_many_equals_the_constructor(batch: tuple[FencesColumns, list[int]]) -> None:
    columns, bounds = batch
    n = len(bounds) - 1
    meta: list[dict[str, Any]] = [
        {"stamp_ns": 10 + s, "frame_id": f"f{s}", "source": f"s{s}", "viewpoint": None if s % 2 else (1, 2.5, 0)}
        for s in range(n)
    ]
    got = Fences.many(
        columns,
        bounds,
        stamps_ns=[m["stamp_ns"] for m in meta],
        frame_ids=[m["frame_id"] for m in meta],
        sources=[m["source"] for m in meta],
        viewpoints=[m["viewpoint"] for m in meta],
    )
    assert len(got) == n
    for s in range(n):
        _assert_same(got[s], _reference(columns, bounds, s, **meta[s]))


def _two_sets(**change: Any) -> tuple[FencesColumns, list[int]]:
    """Set 0: a triangle and a two-vertex polyline; set 1: a triangle (ids 0, 1 and 0)."""
    columns: dict[str, Any] = {
        "coords": np.array([[0, 0], [1, 0], [0, 1], [2, 0], [2, 1], [5, 5], [6, 5], [5, 6]], dtype=np.float64),
        "offsets": np.array([0, 3, 5, 8]),
        "sigma_m": np.zeros(8),
        "existence": np.full(8, 0.5),
        "label": np.zeros(8, dtype=np.int8),
        "kind": np.array([0, 1, 0], dtype=np.int8),
        "contour_class": np.array([0, 1, 0], dtype=np.int8),
        "contour_id": np.array([0, 1, 0]),
        "parent_id": np.full(3, NO_PARENT),
    }
    columns.update(change)
    return FencesColumns(**columns), [0, 2, 3]


def _many(columns: FencesColumns, bounds: list[int], viewpoints: list[Any] | None = None) -> list[Fences]:
    return Fences.many(
        columns,
        bounds,
        stamps_ns=[1, 2],
        frame_ids=["a", "b"],
        sources=["front", "rear"],
        viewpoints=viewpoints if viewpoints is not None else [None, None],
    )


def test_a_hand_built_batch() -> None:
    first, second = _many(*_two_sets())
    assert first.offsets.tolist() == [0, 3, 5]
    assert first.vertex_contour.tolist() == [0, 0, 0, 1, 1]
    assert second.offsets.tolist() == [0, 3]
    assert second.coords.tolist() == [[5, 5], [6, 5], [5, 6]]
    assert second.vertex_contour.tolist() == [0, 0, 0]
    assert (second.source, second.stamp_ns, second.frame_id) == ("rear", 2, "b")


@pytest.mark.parametrize(
    ("change", "text"),
    [
        ({"coords": np.array([[0, 0], [1, 0], [0, 1], [2, 0], [2, 1], [5, 5], [6, math.nan], [5, 6]])}, "'coords'"),
        ({"existence": np.array([0.5] * 7 + [1.5])}, "'existence'"),
        ({"sigma_m": np.array([0.0] * 6 + [-0.1, 0.0])}, "'sigma_m'"),
        ({"label": np.array([0] * 7 + [2], dtype=np.int8)}, "unknown codes"),
        ({"kind": np.array([0, 0, 0], dtype=np.int8)}, "needs >= 3 vertices"),
        ({"contour_id": np.array([1, 1, 0])}, "unique"),
    ],
)
def test_an_invalid_set_fails_as_the_constructor_does(change: dict[str, Any], text: str) -> None:
    columns, bounds = _two_sets(**change)
    bad = 1 if "coords" in change or "existence" in change or "sigma_m" in change or "label" in change else 0
    with pytest.raises(FencesValidationError, match=text) as got:
        _many(columns, bounds)
    with pytest.raises(FencesValidationError) as want:
        _reference(columns, bounds, bad, stamp_ns=0, frame_id="", source=["front", "rear"][bad], viewpoint=None)
    assert str(got.value) == str(want.value)


def test_a_bad_viewpoint_fails_as_the_constructor_does() -> None:
    with pytest.raises(FencesValidationError, match="viewpoint"):
        _many(*_two_sets(), viewpoints=[None, (0.0, math.inf, 0.0)])


def test_holes_are_left_to_the_constructor() -> None:
    # set 0: an outer triangle (id 0) with a triangle hole (id 1); set 1: a triangle
    columns, bounds = _two_sets(
        coords=np.array([[0, 0], [4, 0], [0, 4], [1, 1], [2, 1], [1, 2], [5, 5], [6, 5], [5, 6]], dtype=np.float64),
        offsets=np.array([0, 3, 6, 9]),
        sigma_m=np.zeros(9),
        existence=np.full(9, 0.5),
        label=np.zeros(9, dtype=np.int8),
        kind=np.array([ContourKind.POLYGON] * 3, dtype=np.int8),
        parent_id=np.array([NO_PARENT, 0, NO_PARENT]),
    )
    got = _many(columns, bounds)
    assert got[0].parent_id.tolist() == [NO_PARENT, 0]
    _assert_same(got[0], _reference(columns, bounds, 0, stamp_ns=1, frame_id="a", source="front", viewpoint=None))
    with pytest.raises(FencesValidationError, match="not a polygon"):
        _many(*_two_sets(parent_id=np.array([NO_PARENT, 0, NO_PARENT])))  # a polyline cannot be a hole


def test_set_bounds_must_cover_the_contours() -> None:
    columns, _ = _two_sets()
    with pytest.raises(FencesValidationError, match="set_contours"):
        _many(columns, [0, 2, 2])
