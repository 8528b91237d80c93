"""``LidarModel.existence`` and ``LidarModel.convert`` claim the same free space (steps, dropouts)."""

from __future__ import annotations

import math

import numpy as np
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from fencesctl.core import ContourClass, ContourKind, Fences, LaserScanReading
from fencesctl.sensors import LidarModel, LidarParams

INF = math.inf


def scan(ranges: list[float], span_deg: float) -> LaserScanReading:
    r = np.asarray(ranges, dtype=float)
    full = span_deg >= 360.0
    inc = math.radians(span_deg) / (r.size if full else r.size - 1)
    return LaserScanReading(
        stamp_ns=1, frame_id="laser", angle_min_rad=-math.radians(span_deg) / 2, angle_increment_rad=inc,
        range_min_m=0.1, range_max_m=30.0, ranges_m=r,
    )  # fmt: skip


def free_area(f: Fences) -> shapely.Geometry:
    rings = [
        shapely.Polygon(f.coords[f.contour_slice(k)])
        for k in range(f.n_contours)
        if f.kind[k] == ContourKind.POLYGON and f.contour_class[k] == ContourClass.FREE_SPACE
    ]
    return shapely.union_all([shapely.make_valid(r) for r in rings]) if rings else shapely.Polygon()


def check_agreement(model: LidarModel, reading: LaserScanReading, n_points: int = 3000) -> int:
    """Points off the boundary: existence's free > 0 exactly inside the polygons (where c(r) > 0)."""
    f = model.convert(reading, source="lidar")
    area = free_area(f)
    rng = np.random.default_rng(7)
    lo = f.coords.min(axis=0) - 1.0 if f.n_vertices else np.full(2, -1.0)
    hi = f.coords.max(axis=0) + 1.0 if f.n_vertices else np.full(2, 1.0)
    pts = rng.uniform(lo, hi, size=(n_points, 2))
    free, _ = model.existence(reading, pts)
    geoms = shapely.points(pts)
    inside = shapely.contains(area, geoms)
    boundary = shapely.distance(area.boundary, geoms) if not area.is_empty else np.full(n_points, np.inf)
    clear = boundary > 1e-6
    positive = model.free_certainty(np.hypot(*pts.T), 23.0) > 1e-9  # r_vanish: 0.2 m / 0.5 deg
    sel = clear & positive
    np.testing.assert_array_equal(free[sel] > 0, inside[sel])
    return int(np.count_nonzero(inside[sel]))


def test_a_gap_in_a_wall_is_free_only_inside_the_shadow_steps() -> None:
    """A wall at 3 m with an opening onto a wall at 9 m: the steps keep the shadows unknown."""
    ranges = [3.0] * 30 + [9.0] * 12 + [3.0] * 30
    reading = scan(ranges, 72 * 0.5)
    model = LidarModel(LidarParams(min_object_width_m=0.2))
    f = model.convert(reading, source="lidar")
    polygon = f.contour_slice(0)
    assert polygon.stop - polygon.start == 1 + len(ranges) + 2  # origin, one vertex per beam, two steps
    assert check_agreement(model, reading) > 50
    # a point just behind the near wall, beside the opening, lies in the shadow: not free
    a = reading.angles_rad
    behind = [[4.0 * math.cos(a[29]), 4.0 * math.sin(a[29])]]
    free, _ = model.existence(reading, behind)
    assert free[0] == 0.0


def test_dropouts_and_no_returns_agree_with_the_polygons() -> None:
    ranges = [4.0] * 10 + [INF] * 2 + [4.5] * 10 + [INF] * 8 + [2.0] * 10
    reading = scan(ranges, 40 * 0.5)
    assert check_agreement(LidarModel(), reading) > 20


RANGE = st.one_of(st.floats(0.5, 11.0), st.just(INF))


@settings(max_examples=40, deadline=None)
@given(ranges=st.lists(RANGE, min_size=4, max_size=40), full=st.booleans())
def test_existence_and_polygons_agree_on_random_scans(ranges: list[float], full: bool) -> None:
    span = 360.0 if full else 0.5 * (len(ranges) - 1)
    reading = scan(ranges, span)
    model = LidarModel(LidarParams(vanish_range_m=23.0))
    check_agreement(model, reading, 1500)
