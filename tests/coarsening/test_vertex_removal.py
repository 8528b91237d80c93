"""Safe vertex removal: hand-computed cases and Hypothesis properties (0 violations)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from fencesctl.coarsening import coarsen, coarsen_detailed
from fencesctl.coarsening.checks import check_coarsening
from fencesctl.core.errors import FencesValidationError
from fencesctl.core.fences import Contour, ContourClass, ContourKind, Fences, Label
from fencesctl.metrics.geometry import free_space_geometry
from tests.coarsening.conftest import random_set

FREE = ContourClass.FREE_SPACE
FIELDS = ("coords", "offsets", "sigma_m", "existence", "label", "kind", "contour_class", "contour_id", "parent_id")
POLY = ContourKind.POLYGON


def free_set(*contours: Contour) -> Fences:
    return Fences.from_contours(contours, frame_id="map", source="fused")


def ring(points: list[tuple[float, float]], **kw: object) -> Contour:
    return Contour(np.array(points, dtype=float), POLY, FREE, **kw)  # type: ignore[arg-type]


BUMP_OUT = [(0.0, 0.0), (2.0, -1.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0)]  # convex vertex (2, -1)
NOTCH_IN = [(0.0, 0.0), (2.0, 1.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0)]  # reflex vertex (2, 1)


@pytest.mark.parametrize("reverse", [False, True])
def test_a_convex_vertex_goes_when_within_tolerance_and_the_polygon_shrinks_by_its_triangle(reverse: bool) -> None:
    pts = BUMP_OUT[::-1] if reverse else BUMP_OUT
    fine = free_set(ring(pts, sigma_m=0.0))
    assert coarsen(fine, 0.99).n_vertices == 5  # (2, -1) is 1 m from the chord (0,0)-(4,0)
    coarse = coarsen(fine, 1.0)
    assert sorted(map(tuple, coarse.coords.tolist())) == [(0, 0), (0, 4), (4, 0), (4, 4)]
    assert shapely.area(free_space_geometry(fine)) == pytest.approx(18.0)
    assert shapely.area(free_space_geometry(coarse)) == pytest.approx(16.0)  # lost the 2 m2 triangle
    ends = np.isin(coarse.coords[:, 1], [0.0]) & np.isin(coarse.coords[:, 0], [0.0, 4.0])
    assert coarse.sigma_m[ends] == pytest.approx([1.0, 1.0])  # sqrt(0^2 + 1^2) at both ends
    assert coarse.sigma_m[~ends] == pytest.approx([0.0, 0.0])


@pytest.mark.parametrize("reverse", [False, True])
def test_a_reflex_vertex_never_goes_because_the_polygon_would_grow(reverse: bool) -> None:
    pts = NOTCH_IN[::-1] if reverse else NOTCH_IN
    fine = free_set(ring(pts))
    coarse = coarsen(fine, 1.5)  # (2, 1) is 1 m from its neighbours' chord; the square's inradius is ~1.6 m
    assert coarse.n_contours == 1
    assert (2.0, 1.0) in map(tuple, coarse.coords.tolist())


def test_holes_only_grow_a_hole_vertex_goes_only_where_the_hole_gains_its_triangle() -> None:
    outer = ring([(-10.0, -10.0), (10.0, -10.0), (10.0, 10.0), (-10.0, 10.0)], contour_id=0)
    # square hole with one vertex pushed out into free space (convex for the hole: removing it shrinks the hole)
    hole_out = ring([(-2.0, -2.0), (0.0, -3.0), (2.0, -2.0), (2.0, 2.0), (-2.0, 2.0)], contour_id=1, parent_id=0)
    kept = coarsen(free_set(outer, hole_out), 3.0)
    assert kept.n_contours == 2
    assert (0.0, -3.0) in map(tuple, kept.coords.tolist())
    # the same vertex pulled into the hole (reflex for the hole: removing it grows the hole)
    hole_in = ring([(-2.0, -2.0), (0.0, -1.0), (2.0, -2.0), (2.0, 2.0), (-2.0, 2.0)], contour_id=1, parent_id=0)
    fine = free_set(outer, hole_in)
    coarse = coarsen(fine, 1.0)
    assert (0.0, -1.0) not in map(tuple, coarse.coords.tolist())
    assert shapely.area(free_space_geometry(coarse)) == pytest.approx(shapely.area(free_space_geometry(fine)) - 2.0)


def test_a_vertex_inside_the_removal_triangle_blocks_it() -> None:
    outer = ring([(0.0, 0.0), (5.0, -3.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)], contour_id=0)
    alone = coarsen(free_set(outer), 3.0)
    assert (5.0, -3.0) not in map(tuple, alone.coords.tolist())
    hole = ring([(4.8, -1.2), (5.2, -1.2), (5.0, -0.8)], contour_id=1, parent_id=0)  # in the triangle
    fine = free_set(outer, hole)
    coarse = coarsen(fine, 3.0)
    assert (5.0, -3.0) in map(tuple, coarse.coords.tolist())
    assert shapely.is_valid(free_space_geometry(coarse))


@pytest.mark.parametrize(("relabel_m", "relabelled"), [(0.9, False), (2.1, True)])
def test_labels_survive_an_obstacle_stretch_is_never_merged_into_field_of_view(
    relabel_m: float, relabelled: bool
) -> None:
    xy = [(0.0, 0.0), (1.0, -0.01), (2.0, -0.01), (3.0, 0.0), (3.0, 3.0), (0.0, 3.0)]
    lab = [
        Label.FIELD_OF_VIEW,
        Label.OBSTACLE,
        Label.OBSTACLE,
        Label.FIELD_OF_VIEW,
        Label.FIELD_OF_VIEW,
        Label.FIELD_OF_VIEW,
    ]
    fine = free_set(ring(xy, label=np.array(lab)))  # inradius 1.5 m: kept whole
    result = coarsen_detailed(fine, 1.0, relabel_m=relabel_m)
    assert check_coarsening(result.base, result.fences, result.kept, tolerance_m=1.0).total == 0
    kept = {tuple(p): int(lab_) for p, lab_ in zip(result.fences.coords.tolist(), result.fences.label, strict=True)}
    if relabelled:
        # the obstacle vertices went into the chord (0, 0)-(3, 0), which became obstacle at both ends:
        # the two field-of-view segments (1.00005 m each) it turned into obstacle fit relabel_m
        assert (1.0, -0.01) not in kept
        assert kept[(0.0, 0.0)] == kept[(3.0, 0.0)] == Label.OBSTACLE
        assert kept[(3.0, 3.0)] == kept[(0.0, 3.0)] == Label.FIELD_OF_VIEW
    else:
        # both obstacle vertices border field-of-view vertices, so they and their neighbours stay
        assert {(1.0, -0.01), (2.0, -0.01), (0.0, 0.0), (3.0, 0.0)} <= set(kept)
        assert kept[(1.0, -0.01)] == Label.OBSTACLE
        assert kept[(0.0, 0.0)] == Label.FIELD_OF_VIEW


def test_the_checker_catches_an_obstacle_vertex_removed_into_a_field_of_view_chord() -> None:
    xy = [(0.0, 0.0), (1.0, -0.01), (3.0, 0.0), (3.0, 3.0), (0.0, 3.0)]
    lab = np.array([Label.FIELD_OF_VIEW, Label.OBSTACLE, *[Label.FIELD_OF_VIEW] * 3])
    fine = free_set(ring(xy, label=lab))
    kept = np.array([True, False, True, True, True])
    coarse = free_set(ring([xy[0], *xy[2:]], label=lab[kept], sigma_m=0.01))
    assert check_coarsening(fine, coarse, kept).label == 1
    relabelled = lab[kept].copy()
    relabelled[:2] = Label.OBSTACLE
    assert check_coarsening(fine, free_set(ring([xy[0], *xy[2:]], label=relabelled, sigma_m=0.01)), kept).label == 0


@pytest.mark.parametrize(("relabel_m", "merged"), [(1.9, False), (2.0, True)])
def test_a_field_of_view_flicker_between_obstacle_vertices_merges_into_obstacle_up_to_relabel_m(
    relabel_m: float, merged: bool
) -> None:
    # a wall along y = 0 (bulging out by 1 cm) labelled obstacle, but for one field-of-view vertex
    bottom = [(float(x), 0.0 if x in (0, 10) else -0.01) for x in range(11)]
    xy = [*bottom, (10.0, 10.0), (0.0, 10.0)]
    lab = [Label.OBSTACLE] * 11 + [Label.FIELD_OF_VIEW] * 2
    lab[5] = Label.FIELD_OF_VIEW  # its two segments with a field-of-view end total 2 m
    fine = free_set(ring(xy, label=np.array(lab)))
    result = coarsen_detailed(fine, 0.05, relabel_m=relabel_m)
    assert check_coarsening(result.base, result.fences, result.kept, tolerance_m=0.05).total == 0
    kept = set(map(tuple, result.fences.coords.tolist()))
    assert ((5.0, -0.01) not in kept) is merged
    if merged:
        assert kept == {(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)}


def test_polyline_sigma_covers_the_displacement_and_existence_is_the_minimum() -> None:
    line = Contour(
        np.array([[0.0, 0.0], [1.0, 0.1], [2.0, 0.0]]),
        ContourKind.POLYLINE,
        ContourClass.OBSTACLE,
        sigma_m=np.array([0.02, 0.05, 0.03]),
        existence=np.array([0.9, 0.4, 0.8]),
    )
    fine = Fences.from_contours([line])
    assert coarsen(fine, 0.0999, obstacle_factor=1.0).n_vertices == 3
    coarse = coarsen(fine, 0.1, obstacle_factor=1.0)
    assert coarse.coords.tolist() == [[0.0, 0.0], [2.0, 0.0]]
    cover = math.hypot(0.05, 0.1)
    assert coarse.sigma_m == pytest.approx([cover, cover])
    assert coarse.existence == pytest.approx([0.4, 0.4])


def test_polyline_ends_stay_and_zero_tolerance_removes_only_collinear_vertices() -> None:
    line = Contour(
        np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 1.0]]), ContourKind.POLYLINE, ContourClass.OBSTACLE
    )
    coarse = coarsen(Fences.from_contours([line]), 0.0)
    assert coarse.coords.tolist() == [[0.0, 0.0], [2.0, 0.0], [2.0, 1.0]]
    assert coarsen(Fences.from_contours([line]), 1e6).coords.tolist() == [[0.0, 0.0], [2.0, 1.0]]


def test_a_self_crossing_free_polygon_is_repaired_to_what_the_metrics_read_then_only_shrinks() -> None:
    bowtie = free_set(ring([(0.0, 0.0), (4.0, 4.0), (4.0, 0.0), (2.0, -1.0), (0.0, 4.0)]))
    fine_free = free_space_geometry(bowtie)  # make_valid(structure), as the metrics read it
    result = coarsen_detailed(bowtie, 0.5)
    assert result.repaired_polygons == 1
    assert shapely.is_valid(free_space_geometry(result.base))
    assert shapely.area(free_space_geometry(result.base)) == pytest.approx(shapely.area(fine_free))
    coarse_free = free_space_geometry(result.fences)
    assert shapely.area(shapely.difference(coarse_free, fine_free)) <= 1e-9
    assert check_coarsening(result.base, result.fences, result.kept, tolerance_m=0.5).total == 0


def test_a_thin_free_polygon_is_dropped_only_when_all_of_it_is_within_tolerance() -> None:
    strip = ring([(0.0, 0.0), (10.0, 0.0), (10.0, 0.4), (0.0, 0.4)])  # inscribed radius 0.2 m
    assert coarsen_detailed(free_set(strip), 0.19).dropped_contours == 0
    result = coarsen_detailed(free_set(strip), 0.25)  # 0.2 m + the 5 % search precision of the circle
    assert result.dropped_contours == 1
    assert result.fences.n_contours == 0


def test_contours_ids_and_metadata_are_unchanged() -> None:
    fine = random_set(7)
    coarse = coarsen(fine, 0.5)
    assert coarse.contour_id.tolist() == fine.contour_id.tolist()
    assert coarse.parent_id.tolist() == fine.parent_id.tolist()
    assert (coarse.stamp_ns, coarse.frame_id, coarse.source) == (fine.stamp_ns, fine.frame_id, fine.source)
    assert coarse.n_vertices < fine.n_vertices


def test_bad_tolerance_is_one_clear_error() -> None:
    with pytest.raises(FencesValidationError, match="tolerance_m"):
        coarsen(random_set(1), -1.0)
    with pytest.raises(FencesValidationError, match="tolerance_m"):
        coarsen(random_set(1), float("nan"))


def test_empty_set() -> None:
    assert coarsen(Fences.empty(), 1.0).n_vertices == 0


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    tolerance_m=st.sampled_from([0.0, 0.01, 0.1, 0.5, 2.0, 1e6]),
    obstacle_factor=st.sampled_from([1.0, 4.0]),
)
def test_property_safe_direction_holds_on_random_polygons_with_holes(
    seed: int, tolerance_m: float, obstacle_factor: float
) -> None:
    fine = random_set(seed)
    result = coarsen_detailed(fine, tolerance_m, obstacle_factor=obstacle_factor)
    assert result.obstacle_tolerance_m == obstacle_factor * tolerance_m
    violations = check_coarsening(
        result.base,
        result.fences,
        result.kept,
        tolerance_m=tolerance_m,
        obstacle_tolerance_m=result.obstacle_tolerance_m,
    )
    assert violations.total == 0, violations
    # and the union of free space, as the metrics see it, only shrinks
    fine_free = free_space_geometry(fine)
    coarse_free = free_space_geometry(result.fences)
    grown = shapely.area(shapely.difference(coarse_free, fine_free))
    assert grown <= 1e-9 * max(1.0, shapely.area(fine_free))
    # every coarse vertex is a vertex of the (repaired) fine set
    assert result.fences.n_vertices == int(result.kept.sum())
    assert result.base.n_vertices == result.kept.size


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_property_larger_tolerance_removes_at_least_as_many_vertices_of_open_lines(seed: int) -> None:
    # polylines of one label have nothing to block a removal
    fine = random_set(seed)
    lines = fine.select(fine.kind == ContourKind.POLYLINE)
    lines = Fences(**{**{k: getattr(lines, k) for k in FIELDS}, "label": np.zeros(lines.n_vertices, np.int8)})
    coarse = [coarsen(lines, t) for t in (0.0, 0.1, 1.0, 1e6)]
    sizes = [c.n_vertices for c in coarse]
    # unbounded: polylines joined end to end or absorbed, every one left is its two ends
    assert sizes[-1] == 2 * coarse[-1].n_contours
    assert min(1, lines.n_contours) <= coarse[-1].n_contours <= lines.n_contours
    assert all(s >= sizes[-1] for s in sizes)


def test_obstacle_contours_use_the_obstacle_factor_and_free_space_the_tolerance() -> None:
    bump = Contour(np.array([[0.0, 0.0], [1.0, 0.3], [2.0, 0.0]]), ContourKind.POLYLINE, ContourClass.OBSTACLE)
    free = ring([(0.0, 10.0), (2.0, 9.7), (4.0, 10.0), (4.0, 14.0), (0.0, 14.0)])  # convex vertex 0.3 m deep
    fine = Fences.from_contours([bump, free])
    for factor, line_vertices in ((1.0, 3), (2.9, 3), (3.0, 2), (4.0, 2)):
        result = coarsen_detailed(fine, 0.1, obstacle_factor=factor)
        assert np.diff(result.fences.offsets).tolist() == [line_vertices, 5]
        assert (
            check_coarsening(
                result.base, result.fences, result.kept, tolerance_m=0.1, obstacle_tolerance_m=0.1 * factor
            ).total
            == 0
        )
    # the checker counts an obstacle removal beyond the free-space tolerance when told only that one
    result = coarsen_detailed(fine, 0.1, obstacle_factor=4.0)
    assert check_coarsening(result.base, result.fences, result.kept, tolerance_m=0.1).tolerance == 1
    with pytest.raises(FencesValidationError, match="obstacle_factor"):
        coarsen(fine, 0.1, obstacle_factor=0.5)
