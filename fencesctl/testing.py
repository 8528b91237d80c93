"""Helpers for tests: Fences assertions, tiny synthetic sets and a Hypothesis strategy.

Like ``shapely.testing``, this module ships with the package so that every test suite
(ours and downstream) compares Fences the same way. Hypothesis is imported lazily, only by
:func:`fences_sets`, so importing this module does not need the dev dependencies.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from fencesctl.core.fences import NO_PARENT, Contour, ContourClass, ContourKind, Fences, Label

if TYPE_CHECKING:
    from hypothesis.strategies import SearchStrategy

__all__ = [
    "assert_fences_equal",
    "fences_sets",
    "free_space_with_hole",
    "obstacle_polyline",
    "sample_fences",
]

_EXACT = ("offsets", "label", "kind", "contour_class", "contour_id", "parent_id")
_CLOSE = ("coords", "sigma_m", "existence")


def assert_fences_equal(actual: Fences, expected: Fences, *, atol: float = 0.0) -> None:
    """Assert two sets are equal: metadata and topology exactly, float columns within ``atol``.

    Args:
        actual: the set under test.
        expected: the reference set.
        atol: absolute tolerance for ``coords`` (metres), ``sigma_m`` (metres) and
            ``existence``; ``0`` demands bit-for-bit equal values (``-0.0 == 0.0``).

    Raises:
        AssertionError: naming the first field that differs.
    """
    for name in ("stamp_ns", "frame_id", "source", "viewpoint"):
        got, want = getattr(actual, name), getattr(expected, name)
        if got != want:
            msg = f"Fences differ in {name}: {got!r} != {want!r}"
            raise AssertionError(msg)
    for name in _EXACT:
        got_a, want_a = getattr(actual, name), getattr(expected, name)
        if got_a.shape != want_a.shape or not np.array_equal(got_a, want_a):
            msg = f"Fences (source {expected.source!r}, stamp {expected.stamp_ns}) differ in {name}: {got_a!r} != {want_a!r}"
            raise AssertionError(msg)
    for name in _CLOSE:
        got_a, want_a = getattr(actual, name), getattr(expected, name)
        if got_a.shape != want_a.shape:
            msg = f"Fences differ in {name} shape: {got_a.shape} != {want_a.shape}"
            raise AssertionError(msg)
        exact = atol == 0.0
        same = bool(np.array_equal(got_a, want_a)) if exact else bool(np.all(np.abs(got_a - want_a) <= atol))
        if not same:
            bad = np.flatnonzero(
                ~np.isclose(got_a, want_a, rtol=0.0, atol=atol).reshape(got_a.shape[0], -1).all(axis=1)
            )
            first = int(bad[0]) if bad.size else -1
            msg = (
                f"Fences (source {expected.source!r}, stamp {expected.stamp_ns}) differ in {name} "
                f"(atol={atol}): first at row {first}: {got_a[first]!r} != {want_a[first]!r}"
            )
            raise AssertionError(msg)


def free_space_with_hole(
    *, size_m: float = 4.0, hole_m: float = 1.0, existence: float = 0.7, outer_id: int = 0, hole_id: int = 1
) -> list[Contour]:
    """A square free-space polygon centred on the origin with a square hole in its middle.

    The outer ring is counter-clockwise, the hole clockwise; outer vertices are labelled
    field of view, hole vertices obstacle. Returns the two :class:`Contour` records.
    """
    a, b = size_m / 2.0, hole_m / 2.0
    outer = Contour(
        coords=[(-a, -a), (a, -a), (a, a), (-a, a)],
        kind=ContourKind.POLYGON,
        contour_class=ContourClass.FREE_SPACE,
        sigma_m=0.0,
        existence=existence,
        label=Label.FIELD_OF_VIEW,
        contour_id=outer_id,
    )
    hole = Contour(
        coords=[(-b, -b), (-b, b), (b, b), (b, -b)],
        kind=ContourKind.POLYGON,
        contour_class=ContourClass.FREE_SPACE,
        sigma_m=0.0,
        existence=existence,
        label=Label.OBSTACLE,
        contour_id=hole_id,
        parent_id=outer_id,
    )
    return [outer, hole]


def obstacle_polyline(
    coords: Any = ((3.0, -1.0), (3.0, 0.0), (3.2, 1.0)),
    *,
    sigma_m: Any = 0.05,
    existence: Any = 0.5,
    contour_id: int = 2,
) -> Contour:
    """An open obstacle polyline (default: three vertices near x = 3 m)."""
    return Contour(
        coords=coords,
        kind=ContourKind.POLYLINE,
        contour_class=ContourClass.OBSTACLE,
        sigma_m=sigma_m,
        existence=existence,
        label=Label.OBSTACLE,
        contour_id=contour_id,
    )


def sample_fences(*, stamp_ns: int = 1_000_000_000, frame_id: str = "base_link", source: str = "lidar") -> Fences:
    """A small set: free space with a hole plus one obstacle polyline (3 contours, 11 vertices)."""
    return Fences.from_contours(
        [*free_space_with_hole(), obstacle_polyline()], stamp_ns=stamp_ns, frame_id=frame_id, source=source
    )


def fences_sets(
    *,
    max_contours: int = 6,
    max_vertices: int = 10,
    coord_limit_m: float = 1.0e3,
    sources: tuple[str, ...] = ("lidar_front", "us_fl", "fused"),
    frames: tuple[str, ...] = ("base_link", "odom", "map"),
    max_stamp_ns: int = (2**31 - 1) * 1_000_000_000,
    min_contours: int = 0,
) -> SearchStrategy[Fences]:
    """Hypothesis strategy for random valid :class:`Fences` sets.

    Contours are polygons (>= 3 vertices) or polylines (>= 2) with any class; some polygons
    become holes of an earlier outer polygon. Coordinates are finite within
    ``±coord_limit_m``, ``sigma_m`` in ``[0, 10]`` m, ``existence`` in ``[0, 1]``, labels
    and ids random (ids unique in the set), stamps in ``[0, max_stamp_ns]`` (the default
    fits a ROS ``builtin_interfaces/Time``).
    """
    from hypothesis import strategies as st

    coord = st.floats(-coord_limit_m, coord_limit_m, allow_nan=False, allow_infinity=False)
    unit = st.floats(0.0, 1.0, allow_nan=False)
    sigma = st.floats(0.0, 10.0, allow_nan=False)

    @st.composite
    def build(draw: Any) -> Fences:
        n_contours = draw(st.integers(min_contours, max_contours))
        ids = draw(st.lists(st.integers(-(2**62), 2**62), min_size=n_contours, max_size=n_contours, unique=True))
        records: list[Contour] = []
        outers: list[int] = []
        for cid in ids:
            kind = draw(st.sampled_from(ContourKind))
            n = draw(st.integers(3 if kind is ContourKind.POLYGON else 2, max_vertices))
            xy = draw(st.lists(st.tuples(coord, coord), min_size=n, max_size=n))
            parent = NO_PARENT
            if kind is ContourKind.POLYGON and outers and draw(st.booleans()):
                parent = draw(st.sampled_from(outers))
            elif kind is ContourKind.POLYGON:
                outers.append(cid)
            records.append(
                Contour(
                    coords=xy,
                    kind=kind,
                    contour_class=draw(st.sampled_from(ContourClass)),
                    sigma_m=draw(st.lists(sigma, min_size=n, max_size=n)),
                    existence=draw(st.lists(unit, min_size=n, max_size=n)),
                    label=draw(st.lists(st.sampled_from([int(v) for v in Label]), min_size=n, max_size=n)),
                    contour_id=cid,
                    parent_id=parent,
                )
            )
        return Fences.from_contours(
            records,
            stamp_ns=draw(st.integers(0, max_stamp_ns)),
            frame_id=draw(st.sampled_from(frames)),
            source=draw(st.sampled_from(sources)),
        )

    strategy: SearchStrategy[Fences] = build()
    return strategy
