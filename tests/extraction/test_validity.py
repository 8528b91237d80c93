"""Fused geometry is valid by construction (issue 13, defect 4), checked over random grids.

Valid means what GIS tools check (``shapely.is_valid``): every free-space polygon with its
holes is simple, holes lie inside their shell and touch neither it nor each other, and no
obstacle polyline is shorter than the simplification tolerance (at least half a cell).
"""

from __future__ import annotations

import numpy as np
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from scipy.ndimage import gaussian_filter

from fencesctl.core.fences import NO_PARENT, ContourClass, ContourKind, Fences
from fencesctl.core.grid import GridSpec
from fencesctl.extraction import ExtractionParams, extract_fences
from fencesctl.extraction.free_space import remove_pinches

RES = 0.1


def _checkerboards(mask: NDArray[np.bool_]) -> int:
    a, b, c, d = mask[:-1, :-1], mask[:-1, 1:], mask[1:, :-1], mask[1:, 1:]
    return int(np.count_nonzero((a & d & ~b & ~c) | (b & c & ~a & ~d)))


def free_polygons(fences: Fences) -> list[shapely.Polygon]:
    """Each outer free-space polygon with its holes, as shapely builds it from the rings."""
    free = (fences.kind == ContourKind.POLYGON) & (fences.contour_class == ContourClass.FREE_SPACE)
    rings = {int(fences.contour_id[i]): fences.coords[fences.contour_slice(int(i))] for i in np.flatnonzero(free)}
    holes: dict[int, list[NDArray[np.float64]]] = {}
    for i in np.flatnonzero(free & (fences.parent_id != NO_PARENT)):
        holes.setdefault(int(fences.parent_id[i]), []).append(rings[int(fences.contour_id[i])])
    outer = np.flatnonzero(free & (fences.parent_id == NO_PARENT))
    return [shapely.Polygon(rings[int(fences.contour_id[i])], holes.get(int(fences.contour_id[i]), [])) for i in outer]


@st.composite
def grids(draw: st.DrawFn) -> NDArray[np.float64]:
    """Random probability grids: smooth blobs (rooms, walls) or speckle full of corner contacts."""
    rows, cols = draw(st.integers(3, 40)), draw(st.integers(3, 40))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    if draw(st.booleans()):
        field = gaussian_filter(rng.normal(size=(rows, cols)), draw(st.floats(0.5, 3.0)))
        field /= max(float(np.abs(field).max()), 1e-12)
        return np.asarray(np.clip(0.5 + 0.5 * field * draw(st.floats(0.5, 1.0)), 0.0, 1.0), dtype=np.float64)
    p = rng.choice([0.1, 0.5, 0.9], size=(rows, cols), p=draw(st.sampled_from([(0.5, 0.1, 0.4), (0.7, 0.0, 0.3)])))
    return np.asarray(p, dtype=np.float64)


@settings(max_examples=150, deadline=None)
@given(
    prob=grids(),
    tolerance_m=st.sampled_from([None, 0.0, 0.02, 0.1, 0.3, 1.0]),
    method=st.sampled_from(["refined", "paper"]),
)
def test_fused_geometry_is_valid(prob: NDArray[np.float64], tolerance_m: float | None, method: str) -> None:
    spec = GridSpec(-1.0, 2.0, RES, prob.shape[0], prob.shape[1], frame_id="map")
    params = ExtractionParams(simplify_tolerance_m=tolerance_m, method=method)  # type: ignore[arg-type]
    fences = extract_fences(prob, spec, params)
    for polygon in free_polygons(fences):
        assert shapely.is_valid(polygon), shapely.is_valid_reason(polygon)
        assert polygon.area > 0
    lines = np.flatnonzero(fences.kind == ContourKind.POLYLINE)
    min_length = max(params.tolerance_m(RES), 0.5 * RES)
    for i in lines:
        line = shapely.LineString(fences.coords[fences.contour_slice(int(i))])
        assert line.length >= min_length - 1e-9


@settings(max_examples=100, deadline=None)
@given(prob=grids())
def test_remove_pinches_leaves_no_corner_contact_and_only_shrinks(prob: NDArray[np.float64]) -> None:
    free = prob < 0.3
    kept = remove_pinches(free, prob)
    assert _checkerboards(kept) == 0
    assert not np.any(kept & ~free)


def test_pinch_gives_up_the_less_certain_cell() -> None:
    # two free cells touching at a corner: the ring would pass the corner twice
    prob = np.full((4, 4), 0.9)
    prob[1, 1], prob[2, 2] = 0.05, 0.2
    kept = remove_pinches(prob < 0.3, prob)
    assert kept[1, 1]
    assert not kept[2, 2]
    fences = extract_fences(prob, GridSpec(0.0, 0.0, 1.0, 4, 4), ExtractionParams())
    (polygon,) = free_polygons(fences)
    assert shapely.is_valid(polygon)
    assert polygon.area == 1.0


def test_hole_touching_its_shell_at_a_corner_is_cut_off_validly() -> None:
    # free 5 x 5 block with an occupied centre cell (a hole); occupied cells (1, 1) and (2, 2)
    # chain the hole to the outside through corners: the hole touched its shell there
    # (shapely: "Interior is disconnected") before the pinches were removed
    prob = np.full((7, 7), 0.9)
    prob[1:6, 1:6] = 0.1
    prob[3, 3] = 0.9
    prob[2, 2] = 0.9
    prob[1, 1] = 0.9
    fences = extract_fences(prob, GridSpec(0.0, 0.0, 1.0, 7, 7), ExtractionParams(simplify_tolerance_m=0.0))
    polygons = free_polygons(fences)
    assert polygons
    assert all(shapely.is_valid(p) for p in polygons)
    # only the free side shrinks: the union stays inside the free cells
    free_cells = shapely.union_all(
        [shapely.box(c, r, c + 1, r + 1) for r, c in zip(*np.nonzero(prob < 0.3), strict=True)]
    )
    assert shapely.union_all(polygons).difference(free_cells).area < 1e-9
