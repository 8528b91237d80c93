"""LiDAR model: field of view, linear free certainty, beam classes, clusters, decimation."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from fencesctl.core import ContourClass, ContourKind, Fences, Label, LaserScanReading, ReadingError
from fencesctl.sensors import LidarModel, LidarParams, get_model

INF, NAN = math.inf, math.nan

# r_vanish at the maximum range, as in the paper's figure 7 (the tests compute with 75 m)
PAPER = LidarParams(min_object_width_m=None, no_return_range_m=None)


def scan(ranges: list[float] | np.ndarray, *, span_deg: float = 160.0, range_max: float = 75.0) -> LaserScanReading:
    r = np.asarray(ranges, dtype=float)
    n = r.size
    full = span_deg >= 360.0
    inc = math.radians(span_deg) / (n if full else max(n - 1, 1)) if n > 1 else 0.0
    return LaserScanReading(
        stamp_ns=42, frame_id="lidar_front", angle_min_rad=-math.radians(span_deg) / 2, angle_increment_rad=inc,
        range_min_m=0.1, range_max_m=range_max, ranges_m=r, topic="/scan", index=5,
    )  # fmt: skip


def polygons(f: Fences) -> list[shapely.Polygon]:
    return [
        shapely.Polygon(f.coords[f.contour_slice(k)])
        for k in range(f.n_contours)
        if f.kind[k] == ContourKind.POLYGON and f.contour_class[k] == ContourClass.FREE_SPACE
    ]


def polylines(f: Fences) -> list[slice]:
    return [f.contour_slice(k) for k in range(f.n_contours) if f.kind[k] == ContourKind.POLYLINE]


def test_free_certainty_is_linear_in_range() -> None:
    r = np.linspace(1.0, 74.0, 50)
    f = LidarModel(PAPER).convert(scan(r), source="lidar")
    sl = f.contour_slice(0)
    xy, ex, lab = f.coords[sl], f.existence[sl], f.label[sl]
    assert lab[0] == Label.FIELD_OF_VIEW
    assert np.allclose(xy[0], 0)
    assert ex[0] == pytest.approx(0.7)
    hits = lab == Label.OBSTACLE
    # every vertex (hits and the step vertices at range jumps) is linear in its own range
    rng = np.hypot(*xy.T)
    assert np.allclose(ex, 0.7 * (1 - rng / 75.0))
    assert np.allclose(rng[hits], r)
    assert np.all(lab[~hits][1:] == Label.FIELD_OF_VIEW)
    # a shorter vanishing range: zero certainty beyond it, still linear before it
    f2 = LidarModel(LidarParams(min_object_width_m=None, vanish_range_m=50.0)).convert(scan(r), source="lidar")
    sl2 = f2.contour_slice(0)
    rng2 = np.hypot(*f2.coords[sl2].T)
    assert np.allclose(f2.existence[sl2][1:], np.clip(0.7 * (1 - rng2[1:] / 50.0), 0, None))


def test_range_jump_does_not_clear_behind_the_near_hit() -> None:
    # beams 0-4 hit a post at 2 m, beams 5-8 see nothing (no return): the free polygon must
    # not cut across the region behind the post between beam 4 and beam 5
    r = np.array([2.0] * 5 + [np.inf] * 4)
    f = LidarModel(PAPER).convert(scan(r), source="lidar")
    (poly,) = polygons(f)
    inc = math.radians(160) / 8
    a4, a5 = -math.radians(80) + 4 * inc, -math.radians(80) + 5 * inc
    near_side = a4 + 0.4 * (a5 - a4)  # within the post's half of the gap between the beams
    behind = shapely.Point(4.0 * math.cos(near_side), 4.0 * math.sin(near_side))
    assert not poly.contains(behind)
    in_front = shapely.Point(1.5 * math.cos(near_side), 1.5 * math.sin(near_side))
    assert poly.contains(in_front)
    far_on_open_beam = shapely.Point(60.0 * math.cos(a5 + 0.01), 60.0 * math.sin(a5 + 0.01))
    assert poly.contains(far_on_open_beam)


def test_sector_and_full_scans() -> None:
    sector = LidarModel(PAPER).convert(scan([10.0] * 9), source="lidar")
    (poly,) = polygons(sector)
    assert np.allclose(sector.coords[0], 0.0)  # the sector starts at the sensor
    assert (sector.stamp_ns, sector.frame_id, sector.source) == (42, "lidar_front", "lidar")
    inc = math.radians(160) / 8
    assert poly.area == pytest.approx(8 * 0.5 * 100 * math.sin(inc))
    full = LidarModel(PAPER).convert(scan([10.0] * 36, span_deg=360), source="lidar")
    (ring,) = polygons(full)
    sl = full.contour_slice(0)
    assert sl.stop - sl.start == 36
    assert np.all(np.hypot(*full.coords[sl].T) == pytest.approx(10.0))  # no origin vertex
    assert ring.contains(shapely.Point(0, 0))
    assert ring.area == pytest.approx(36 * 0.5 * 100 * math.sin(2 * math.pi / 36))


def test_no_return_clears_free_space_to_the_vanishing_range() -> None:
    conv = LidarModel(PAPER).convert_counted(scan([INF] * 5 + [80.0] * 3), source="lidar")
    f = conv.fences
    assert conv.counts["no_return_beams"] == 8
    assert f.n_contours == 1
    assert not polylines(f)
    sl = f.contour_slice(0)
    assert np.all(f.label[sl] == Label.FIELD_OF_VIEW)
    assert np.allclose(np.hypot(*f.coords[sl][1:].T), 75.0)
    assert np.all(f.existence[sl][1:] == 0.0)
    assert np.all(f.sigma_m[sl] == 0.0)


def test_hits_beyond_a_configured_max_range_count_as_no_return() -> None:
    params = LidarParams(
        min_object_width_m=None, max_range_m=20.0, min_no_return_beams=1, no_return_range_m=None
    )  # no dropout rule: see its own test
    f = LidarModel(params).convert(scan([10.0, 30.0, 30.0, 10.0]), source="lidar")
    sl = f.contour_slice(0)
    # the jumps 10 m -> no return -> 10 m get step vertices at 10 m half-way between the beams
    assert np.allclose(np.hypot(*f.coords[sl][1:].T), [10, 10, 20, 20, 10, 10])
    fov, obs = Label.FIELD_OF_VIEW, Label.OBSTACLE
    assert f.label[sl][1:].tolist() == [obs, fov, fov, fov, fov, obs]
    assert len(polylines(f)) == 2


def test_invalid_beam_leaves_its_wedge_unknown() -> None:
    r = [10.0] * 4 + [NAN] + [10.0] * 4
    rd = scan(r)
    conv = LidarModel(PAPER).convert_counted(rd, source="lidar")
    polys = polygons(conv.fences)
    assert conv.counts["invalid_beams"] == 1
    assert len(polys) == 2
    angles = rd.angles_rad
    # points inside the old fan between beams 3..5 are no longer free; beams 0..3 still are
    for a in (0.5 * (angles[3] + angles[4]), angles[4], 0.5 * (angles[4] + angles[5])):
        p = shapely.Point(5 * math.cos(a), 5 * math.sin(a))
        assert not any(poly.contains(p) for poly in polys)
    p = shapely.Point(5 * math.cos(0.5 * (angles[1] + angles[2])), 5 * math.sin(0.5 * (angles[1] + angles[2])))
    assert any(poly.contains(p) for poly in polys)
    for value in (0.0, 0.05, -INF):  # 0, below range_min, -inf are invalid too
        assert len(polygons(LidarModel(PAPER).convert(scan([10.0] * 4 + [value] + [10.0] * 4), source="l"))) == 2


def test_full_scan_with_invalid_beams_splits_without_touching_itself() -> None:
    r = np.full(72, 8.0)
    r[[5, 40]] = NAN
    f = LidarModel(PAPER).convert(scan(r, span_deg=360), source="lidar")
    polys = polygons(f)
    assert len(polys) == 2
    assert all(p.is_valid for p in polys)
    assert sum(p.area for p in polys) < 72 * 0.5 * 64 * math.sin(2 * math.pi / 72)


def test_clusters_and_edge_certainty_profile() -> None:
    r = [10.0] * 8 + [5.0] * 6
    f = LidarModel(PAPER).convert(scan(r, span_deg=20.0), source="lidar")
    lines = polylines(f)
    assert len(lines) == 2
    assert [s.stop - s.start for s in lines] == [8, 6]
    assert np.allclose(f.existence[lines[0]], 0.9 * np.array([0.7, 0.85, 1, 1, 1, 1, 0.85, 0.7]))
    assert np.allclose(f.existence[lines[1]], 0.9 * np.array([0.7, 0.85, 1, 1, 0.85, 0.7]))
    assert np.all(f.label[lines[0]] == Label.OBSTACLE)
    assert np.allclose(f.sigma_m[lines[0]], math.hypot(0.03, 10 * 0.003 / 2))


def test_no_return_between_hits_separates_them_and_invalid_does_not() -> None:
    f = LidarModel(PAPER).convert(scan([10.0, 10.0, INF, 10.0, 10.0], span_deg=2.0), source="lidar")
    assert [s.stop - s.start for s in polylines(f)] == [2, 2]
    f = LidarModel(PAPER).convert(scan([10.0, 10.0, NAN, 10.0, 10.0], span_deg=2.0), source="lidar")
    assert [s.stop - s.start for s in polylines(f)] == [4]


def test_single_hit_spans_its_footprint_across_the_beam() -> None:
    rd = scan([INF, 20.0, INF], span_deg=2.0)
    f = LidarModel(PAPER).convert(rd, source="lidar")
    (line,) = polylines(f)
    a, b = f.coords[line]
    axis = np.array([math.cos(rd.angles_rad[1]), math.sin(rd.angles_rad[1])])
    assert np.dot(a, axis) == pytest.approx(20.0)
    assert np.dot(b, axis) == pytest.approx(20.0)
    half = max(0.003, rd.angle_increment_rad) / 2
    assert np.linalg.norm(b - a) == pytest.approx(2 * 20 * math.tan(half))
    assert np.allclose(f.existence[line], 0.9 * 0.7)


def test_full_scan_clusters_wrap_around_and_close() -> None:
    r = np.full(100, INF)
    r[[97, 98, 99, 0, 1, 2]] = 10.0
    f = LidarModel(PAPER).convert(scan(r, span_deg=360), source="lidar")
    (line,) = polylines(f)
    assert line.stop - line.start == 6
    ring = LidarModel(PAPER).convert(scan(np.full(100, 10.0), span_deg=360), source="lidar")
    (closed,) = polylines(ring)
    xy = ring.coords[closed]
    assert closed.stop - closed.start == 101
    assert np.allclose(xy[0], xy[-1])
    assert np.allclose(ring.existence[closed], 0.9)


def test_degenerate_scans() -> None:
    model = LidarModel(PAPER)
    empty = model.convert_counted(scan([]), source="lidar")
    assert empty.fences.n_contours == 0
    assert empty.counts["beams"] == 0
    invalid = model.convert_counted(scan([NAN] * 20), source="lidar")
    assert invalid.fences.n_contours == 0
    assert invalid.counts["invalid_beams"] == 20
    one = model.convert(scan([30.0]), source="lidar")
    assert one.kind.tolist() == [ContourKind.POLYLINE]
    assert one.n_vertices == 2
    assert model.convert(scan([INF]), source="lidar").n_contours == 0
    with pytest.raises(ReadingError, match=r"topic '/scan' message 5: field 'angle_increment'"):
        LaserScanReading(42, "l", 0.0, 0.0, 0.1, 75.0, np.ones(3), topic="/scan", index=5)
    model_fov = model.field_of_view(scan([]))
    assert model_fov.shape == (0, 2)


def test_field_of_view_sector_and_disc() -> None:
    fov = LidarModel(PAPER).field_of_view(scan([10.0] * 11))
    assert np.allclose(fov[0], 0)
    assert np.allclose(np.hypot(*fov[1:].T), 75.0)
    phi = np.arctan2(fov[1:, 1], fov[1:, 0])
    assert math.degrees(phi.max() - phi.min()) == pytest.approx(160.0)
    disc = LidarModel(LidarParams(min_object_width_m=None, max_range_m=30.0)).field_of_view(
        scan([10.0] * 36, span_deg=360)
    )
    assert np.allclose(np.hypot(*disc.T), 30.0)


def test_decimation_bounds_the_error_and_keeps_label_changes() -> None:
    n = 541
    ang = np.radians(np.linspace(-80, 80, n))
    r = np.full(n, INF)
    r[50:250] = 20.0 / np.cos(ang[50:250] - ang[150])  # a straight wall
    r[300:330] = 12.0
    rd = scan(r)
    full = LidarModel(PAPER).convert(rd, source="lidar")
    tol = 0.05
    dec = LidarModel(LidarParams(min_object_width_m=None, no_return_range_m=None, max_error_m=tol)).convert(
        rd, source="lidar"
    )
    assert dec.n_vertices < full.n_vertices / 5
    assert dec.n_contours == full.n_contours
    for k in range(full.n_contours):
        a, b = full.contour_slice(k), dec.contour_slice(k)
        labels_a, labels_b = full.label[a], dec.label[b]
        runs_a = labels_a[np.r_[True, labels_a[1:] != labels_a[:-1]]]
        runs_b = labels_b[np.r_[True, labels_b[1:] != labels_b[:-1]]]
        assert runs_a.tolist() == runs_b.tolist()
        simplified = dec.coords[b]
        geom = shapely.LinearRing(simplified) if full.kind[k] == ContourKind.POLYGON else shapely.LineString(simplified)
        d = shapely.distance(geom, shapely.points(full.coords[a]))
        assert d.max() <= tol + 1e-9


def test_existence_field_agrees_with_the_vertices() -> None:
    rd = scan([10.0] * 5 + [INF] * 5 + [NAN] * 3 + [20.0] * 5)
    model = LidarModel(PAPER)
    f = model.convert(rd, source="lidar")
    free, obstacle = model.existence(rd, f.coords[polylines(f)[0]])
    assert np.allclose(obstacle, f.existence[polylines(f)[0]])
    a = rd.angles_rad
    pts = [[5 * math.cos(a[2]), 5 * math.sin(a[2])], [50 * math.cos(a[7]), 50 * math.sin(a[7])]]
    pts += [[5 * math.cos(a[11]), 5 * math.sin(a[11])], [15 * math.cos(a[2]), 15 * math.sin(a[2])]]
    free, _ = model.existence(rd, pts)
    assert np.allclose(free, [0.7 * (1 - 5 / 75), 0.7 * (1 - 50 / 75), 0.0, 0.0])


def test_registry_builds_the_model() -> None:
    model = get_model("lidar", {"breakpoint_lambda_deg": 15, "max_error_m": 0.1})
    assert isinstance(model, LidarModel)
    assert model.params.breakpoint_lambda_deg == 15.0


RANGE = st.one_of(
    st.floats(0.2, 74.9),
    st.floats(0.2, 74.9),
    st.sampled_from([INF, NAN, 0.0, 0.05, 90.0, -INF]),
)


@settings(max_examples=80, deadline=None)
@given(
    ranges=st.lists(RANGE, min_size=0, max_size=120),
    span=st.sampled_from([30.0, 160.0, 270.0, 360.0]),
    decimate=st.booleans(),
)
def test_properties_of_any_scan(ranges: list[float], span: float, decimate: bool) -> None:
    sigma_r = 0.03
    model = LidarModel(
        LidarParams(
            min_object_width_m=None,
            no_return_range_m=None,
            range_sigma_m=sigma_r,
            max_error_m=0.5 * sigma_r if decimate else 0.0,
        )
    )
    rd = scan(ranges, span_deg=span)
    f = model.convert(rd, source="lidar")
    hit = rd.status == 0
    rh, ah = rd.ranges_m[hit], rd.angles_rad[hit]
    hits = np.column_stack([rh * np.cos(ah), rh * np.sin(ah)])
    for poly in polygons(f):
        assert poly.is_valid
        # free space never covers one of the scan's own hits beyond its sigma
        inner = poly.buffer(-sigma_r)
        assert not np.any(shapely.contains_xy(inner, hits[:, 0], hits[:, 1]))
    on_poly = f.kind[f.vertex_contour] == ContourKind.POLYGON
    r = np.hypot(*f.coords.T)
    fov = on_poly & (f.label == Label.FIELD_OF_VIEW) & (r > 0)
    # field-of-view vertices are no-return vertices at r_vanish with existence 0, or step
    # vertices at a range jump, which sit at the range of a hit with that hit's certainty
    at_vanish = np.isclose(r, 75.0)
    assert np.all(f.existence[fov & at_vanish] == 0.0)
    steps = fov & ~at_vanish
    if np.any(steps):
        assert np.all(np.min(np.abs(r[steps][:, None] - rh[None, :]), axis=1) < 1e-9)
        assert np.allclose(f.existence[steps], 0.7 * (1 - r[steps] / 75.0))
    # (a scan whose free polygon has no area, e.g. two opposite no-return beams, has none)
    if not decimate and rd.n_beams >= 2 and not np.any(rd.status == 2) and np.any(on_poly):
        dropouts = model.convert_counted(rd, source="lidar").counts["dropout_beams"]
        assert np.count_nonzero(fov & at_vanish) == np.count_nonzero(rd.status == 1) - dropouts
    obstacle_free = on_poly & (f.label == Label.OBSTACLE)
    assert np.allclose(f.existence[obstacle_free], 0.7 * (1 - r[obstacle_free] / 75.0))
    on_line = ~on_poly
    assert np.all(f.label[on_line] == Label.OBSTACLE)
    assert np.all((f.existence[on_line] >= 0.9 * 0.7 - 1e-12) & (f.existence[on_line] <= 0.9 + 1e-12))
    assert np.all(f.sigma_m[on_line] >= sigma_r)


def test_short_no_return_runs_between_hits_are_dropouts() -> None:
    # one no-return beam inside a wall at 5 m: a dropout, it clears only to 5 m (not to 75 m);
    # four in a row (>= min_no_return_beams) are an opening and clear to r_vanish
    r = np.array([5.0] * 4 + [np.inf] + [6.0] * 4 + [np.inf] * 4 + [5.0] * 3)
    conv = LidarModel(PAPER).convert_counted(scan(r), source="lidar")
    assert conv.counts["dropout_beams"] == 1
    f = conv.fences
    sl = f.contour_slice(0)
    rng = np.hypot(*f.coords[sl].T)
    assert np.count_nonzero(np.isclose(rng, 75.0)) == 4
    assert rng.max() == pytest.approx(75.0)
    assert not np.any((rng > 6.0 + 1e-9) & (rng < 75.0 - 1e-9))
    paper = LidarModel(
        LidarParams(min_object_width_m=None, min_no_return_beams=1, no_return_range_m=None)
    ).convert_counted(scan(r), source="lidar")
    assert paper.counts["dropout_beams"] == 0
    rng1 = np.hypot(*paper.fences.coords[paper.fences.contour_slice(0)].T)
    assert np.count_nonzero(np.isclose(rng1, 75.0)) == 5


def test_vanishing_range_follows_the_beam_spacing() -> None:
    # 0.5 deg beams: a 0.2 m object can hide between two beams beyond 0.2 / 0.00873 = 22.9 m
    rd = scan([30.0, 10.0, 10.0], span_deg=1.0)
    f = LidarModel(LidarParams(min_object_width_m=0.2)).convert(rd, source="lidar")
    r_vanish = 0.2 / math.radians(0.5)
    ex = f.existence[f.contour_slice(0)]
    rng = np.hypot(*f.coords[f.contour_slice(0)].T)
    hits = f.label[f.contour_slice(0)] == Label.OBSTACLE
    assert np.allclose(ex[hits], np.clip(0.7 * (1 - rng[hits] / r_vanish), 0, None))
    assert ex[hits][0] == 0.0  # the hit at 30 m is beyond r_vanish
    # never beyond the maximum range
    wide = LidarModel(LidarParams(min_object_width_m=1000.0, no_return_range_m=None)).convert(
        scan([np.inf, np.inf]), source="lidar"
    )
    assert np.hypot(*wide.coords.T).max() == pytest.approx(75.0)


def test_no_return_beams_clear_only_to_the_no_return_range_with_weaker_certainty() -> None:
    # defaults: a no-return beam (not a dropout) clears to min(r_vanish, 5 m) = 5 m, and its
    # vertex carries half the free certainty at that range: 0.5 * 0.7 * (1 - 5 / 75) = 0.32667
    params = LidarParams(min_object_width_m=None)
    assert params.no_return_range_m == 5.0
    assert params.no_return_certainty_fraction == 0.5
    f = LidarModel(params).convert(scan([INF] * 6), source="lidar")
    sl = f.contour_slice(0)
    rng = np.hypot(*f.coords[sl].T)
    assert rng[0] == 0.0
    assert np.allclose(rng[1:], 5.0)
    assert np.allclose(f.existence[sl][1:], 0.5 * 0.7 * (1.0 - 5.0 / 75.0))
    assert np.all(f.label[sl][1:] == Label.FIELD_OF_VIEW)
    # r_vanish nearer than the no-return range: the vertex sits at r_vanish with certainty 0
    near = LidarModel(LidarParams(vanish_range_m=3.0)).convert(scan([INF] * 6), source="lidar")
    assert np.allclose(np.hypot(*near.coords[near.contour_slice(0)][1:].T), 3.0)
    assert np.all(near.existence[near.contour_slice(0)][1:] == 0.0)
    # a hit keeps its full certainty at any range
    hit = LidarModel(params).convert(scan([20.0] * 6), source="lidar")
    assert np.allclose(hit.existence[hit.contour_slice(0)][1:], 0.7 * (1.0 - 20.0 / 75.0))
