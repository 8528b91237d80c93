"""Outlines of wide obstacle components (hand-built grids)."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from fencesctl.core import ContourClass, GridSpec
from fencesctl.extraction.extractor import extract_fences
from fencesctl.extraction.outlines import extract_outlines, wide_components
from fencesctl.extraction.params import ExtractionParams

RES = 0.1


def grid_with_disc_and_wall() -> tuple[np.ndarray, GridSpec]:
    spec = GridSpec(0.0, 0.0, RES, 60, 100)
    prob = np.full(spec.shape, 0.2)
    centres = spec.cell_centres(*np.nonzero(np.ones(spec.shape, dtype=bool))).reshape(*spec.shape, 2)
    disc = np.hypot(centres[..., 0] - 2.0, centres[..., 1] - 3.0) < 0.8  # a table, 1.6 m across
    prob[disc] = 0.9
    prob[10:13, 50:95] = 0.9  # a wall three cells thick
    return prob, spec


def test_only_wide_components_get_an_outline() -> None:
    prob, spec = grid_with_disc_and_wall()
    band = prob > 0.7
    wide = wide_components(band, 2.0)
    assert wide[30, 20]  # the disc
    assert not wide[11, 70]  # the wall: half-width 1.5 cells
    outlines = extract_outlines(prob, spec, ExtractionParams(outline_halfwidth_m=0.2))
    assert outlines.n_contours == 1
    ring = outlines.coords
    assert np.allclose(ring[0], ring[-1])  # stored closed
    r = np.hypot(ring[:, 0] - 2.0, ring[:, 1] - 3.0)
    # boundary cell centres of a disc of radius 0.8 m: between 0.8 - 1 cell and 0.8 m
    assert np.all((r > 0.8 - 1.5 * RES) & (r < 0.8))
    assert np.all(outlines.sigma_m == pytest.approx(0.5 * RES))
    assert np.allclose(outlines.existence, 0.8)
    assert np.all(outlines.contour_class == ContourClass.OBSTACLE)


def test_outlines_cover_the_edges_that_a_medial_axis_misses() -> None:
    prob, spec = grid_with_disc_and_wall()
    rim = shapely.Point(2.0, 3.0).buffer(0.75).exterior
    on_rim = np.asarray(shapely.get_coordinates(shapely.segmentize(rim, 0.05)))
    for halfwidth, near in ((None, False), (0.2, True)):
        fused = extract_fences(prob, spec, ExtractionParams(outline_halfwidth_m=halfwidth))
        lines = [
            shapely.LineString(fused.coords[fused.contour_slice(k)])
            for k in range(fused.n_contours)
            if fused.contour_class[k] == ContourClass.OBSTACLE
        ]
        d = shapely.distance(shapely.union_all(lines), shapely.points(on_rim))
        assert bool(np.all(d < 0.25)) is near
    with pytest.raises(Exception, match="outline_halfwidth_m"):
        ExtractionParams(outline_halfwidth_m=0.0)
