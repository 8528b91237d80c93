"""Fig. 10 end to end: one fused set of free polygons and obstacle polylines from a grid."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from scipy.ndimage import distance_transform_edt, gaussian_filter, map_coordinates

from fencesctl.core.errors import FencesValidationError
from fencesctl.core.fences import NO_PARENT, ContourClass, ContourKind, Label
from fencesctl.core.grid import GridSpec
from fencesctl.extraction import ExtractionMethod, ExtractionParams, FencesExtractor, extract_fences

SPEC = GridSpec(-2.0, 1.0, 0.1, 60, 80, frame_id="map")


def room() -> NDArray[np.float64]:
    """Free room (P = 0.1) bounded by Gaussian walls, with an occupied pillar inside.

    Bands are written out to two sigmas, free space lies beyond them (as a LiDAR clears space
    up to, not over, its hits).
    """
    rows, cols = np.indices(SPEC.shape)
    xy = SPEC.cell_centres(rows.ravel(), cols.ravel()).reshape(*SPEC.shape, 2)
    x, y = xy[..., 0], xy[..., 1]
    x0, x1, y0, y1 = -1.5, 5.5, 1.5, 6.5  # wall lines
    inside = (x > x0) & (x < x1) & (y > y0) & (y < y1)
    d_wall = np.where(inside, np.minimum.reduce([x - x0, x1 - x, y - y0, y1 - y]), np.inf)
    d_pillar = np.hypot(x - 1.03, y - 4.01)
    d = np.minimum(d_wall, d_pillar)
    band = 0.5 + 0.45 * np.exp(-(d**2) / (2 * 0.12**2))
    return np.where(inside, np.where(d < 2 * 0.12, band, 0.1), 0.5)


def test_room_gives_free_polygon_with_hole_and_obstacles() -> None:
    fences = extract_fences(room(), SPEC, ExtractionParams(), stamp_ns=123)
    assert (fences.source, fences.frame_id, fences.stamp_ns) == ("fused", "map", 123)
    free = fences.contour_class == ContourClass.FREE_SPACE
    assert np.all(fences.kind[free] == ContourKind.POLYGON)
    assert np.all(fences.kind[~free] == ContourKind.POLYLINE)
    assert fences.contour_id.tolist() == list(range(fences.n_contours))
    assert np.all(np.flatnonzero(free) < np.flatnonzero(~free).min())  # free first, then obstacles
    holes = np.flatnonzero(fences.parent_id != NO_PARENT)
    assert holes.size == 1  # the pillar
    assert int(fences.parent_id[holes[0]]) in fences.contour_id[free & (fences.parent_id == NO_PARENT)].tolist()
    # the room's walls: four polylines meeting at corners would be one closed ring here
    assert int((~free).sum()) == 2  # wall ring + pillar
    vertex_free = free[fences.vertex_contour]
    assert np.all(fences.label[vertex_free] == Label.OBSTACLE)  # every free edge touches a wall band
    assert np.all(fences.sigma_m[vertex_free] == 0.0)
    assert np.all(fences.label[~vertex_free] == Label.OBSTACLE)


def test_unobserved_cells_are_unknown() -> None:
    prob = room()
    observed = np.ones(SPEC.shape, dtype=bool)
    observed[:, 50:] = False  # x >= 3.0 never seen
    fences = extract_fences(prob, SPEC, observed=observed)
    assert fences.n_contours > 0
    assert fences.coords[:, 0].max() <= 3.0 + 1e-9
    free = fences.contour_class[fences.vertex_contour] == ContourClass.FREE_SPACE
    on_cut = free & np.isclose(fences.coords[:, 0], 3.0)
    assert on_cut.any()
    assert np.all(
        fences.label[on_cut & (fences.coords[:, 1] > 2.0) & (fences.coords[:, 1] < 6.0)] == Label.FIELD_OF_VIEW
    )


def test_extractor_object_matches_function_and_defaults() -> None:
    prob = room()
    a = FencesExtractor(ExtractionParams(method="paper"))(prob, SPEC)
    b = extract_fences(prob, SPEC, ExtractionParams(method="paper"))
    assert np.array_equal(a.coords, b.coords)
    assert np.array_equal(a.offsets, b.offsets)
    c = extract_fences(prob, SPEC)
    d = extract_fences(prob, SPEC, ExtractionParams(method="refined"))
    assert np.array_equal(c.coords, d.coords)
    assert not np.array_equal(a.sigma_m, c.sigma_m)


def test_unknown_grid_gives_an_empty_set_in_the_grid_frame() -> None:
    fences = extract_fences(np.full(SPEC.shape, 0.5), SPEC, stamp_ns=5)
    assert fences.n_contours == 0
    assert (fences.frame_id, fences.source, fences.stamp_ns) == ("map", "fused", 5)


@pytest.mark.parametrize(
    ("prob", "observed", "pattern"),
    [
        (np.zeros((5, 5)), None, r"'prob' has shape \(5, 5\)"),
        (np.full(SPEC.shape, 1.5), None, r"'prob' cell \[0, 0\] is 1\.5"),
        (np.where(np.arange(80) == 3, np.nan, 0.2) * np.ones(SPEC.shape), None, r"cell \[0, 3\] is nan"),
        (np.zeros(SPEC.shape), np.ones((2, 2), dtype=bool), r"'observed' has shape \(2, 2\)"),
    ],
)
def test_bad_grids_raise_naming_the_array(
    prob: NDArray[np.float64], observed: NDArray[np.bool_] | None, pattern: str
) -> None:
    with pytest.raises(FencesValidationError, match=pattern):
        extract_fences(prob, SPEC, observed=observed)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), method=st.sampled_from(["paper", "refined"]))
def test_noisy_grids_give_valid_sets_with_obstacles_on_occupied_cells(seed: int, method: ExtractionMethod) -> None:
    rng = np.random.default_rng(seed)
    spec = GridSpec(0.0, 0.0, 0.1, 40, 50)
    field = gaussian_filter(rng.normal(size=spec.shape), 1.5)
    prob = np.clip(0.5 + 0.5 * field / np.abs(field).max() + rng.normal(0, 0.05, spec.shape), 0.0, 1.0)
    params = ExtractionParams(method=method)
    fences = extract_fences(prob, spec, params)
    obstacle = fences.contour_class[fences.vertex_contour] == ContourClass.OBSTACLE
    occupied = prob > params.p_occupied
    assert (fences.n_contours > 0) == bool(occupied.any() or (prob < params.p_free).any())
    # every obstacle vertex lies within 1.5 cells of an occupied cell
    dist = distance_transform_edt(~occupied)
    cell = spec.to_cell_coords(fences.coords[obstacle])
    near = map_coordinates(dist, [cell[:, 1], cell[:, 0]], order=1)
    assert np.all(near <= 1.5)
