"""Ultrasonic model: paper values of eq. 1-3, field of view, certainties and Fences."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import special

from fencesctl.core import ContourClass, ContourKind, Fences, Label, ReadingError, UltrasonicReading
from fencesctl.sensors import UltrasonicModel, UltrasonicParams, directivity_angle_rad, get_model

R_MAX = 5.0
K = 2 * math.pi * 40_000 / 344.0  # wave number of the paper's sensor
R = 0.01


def reading(*echoes: float, min_range: float = 0.2, max_range: float = R_MAX) -> UltrasonicReading:
    return UltrasonicReading(
        stamp_ns=7, frame_id="us_front", field_of_view_rad=0.5, min_range_m=min_range, max_range_m=max_range,
        echoes_m=np.array(echoes, dtype=float), topic="/us", index=3,
    )  # fmt: skip


def axis_level(r: float) -> float:
    """Hand formula of eq. 1 normalised by 2 rho0 c v0."""
    return abs(math.sin(K * R**2 / (4 * r)))


def polygon(f: Fences, index: int = 0) -> shapely.Polygon:
    return shapely.Polygon(f.coords[f.contour_slice(index)])


# -- paper values ------------------------------------------------------------------------


def test_paper_values_of_the_piston_radiator() -> None:
    rad = UltrasonicModel().radiator
    assert rad.ka == pytest.approx(7.306, abs=5e-4)
    assert math.degrees(rad.first_null_rad) == pytest.approx(31.63, abs=5e-3)
    assert rad.directivity(rad.first_null_rad) == pytest.approx(0.0, abs=1e-9)
    # the "-3 dB" angle of the paper is the half-power point Gamma = 1/sqrt(2)
    half_power = float(directivity_angle_rad(rad, 1 / math.sqrt(2)))
    assert math.degrees(half_power) == pytest.approx(12.78, abs=5e-3)
    assert float(rad.directivity(half_power)) == pytest.approx(1 / math.sqrt(2), abs=1e-9)
    amplitude_3db = float(directivity_angle_rad(rad, 10 ** (-3 / 20)))
    assert round(math.degrees(amplitude_3db), 2) == 12.76  # the amplitude reading would not match


def test_near_field_maximum_of_eq_1() -> None:
    rad = UltrasonicModel().radiator
    r = np.linspace(0.005, 0.05, 90_001)
    peak = r[np.argmax(rad.on_axis_pressure(r))]
    assert peak == pytest.approx(0.0116, abs=5e-5)
    assert rad.near_field_peak_m == pytest.approx(peak, abs=1e-6)


@given(st.floats(0.0, 1.0))
def test_directivity_angle_inverts_eq_2(level: float) -> None:
    rad = UltrasonicModel().radiator
    phi = float(directivity_angle_rad(rad, level))
    assert 0.0 <= phi <= rad.first_null_rad
    assert float(rad.directivity(phi)) == pytest.approx(level, abs=1e-9)


# -- field of view -----------------------------------------------------------------------


def test_field_of_view_boundary_is_the_threshold_iso_line() -> None:
    model = UltrasonicModel()
    fov = model.field_of_view(reading())
    assert np.allclose(fov[0], 0.0)
    ring = fov[1:]
    r = np.hypot(*ring.T)
    phi = np.arctan2(ring[:, 1], ring[:, 0])
    assert r.max() == pytest.approx(R_MAX, rel=1e-9)  # on the axis the FoV reaches max range
    level = model.level(r, phi)
    assert np.allclose(level, axis_level(R_MAX), rtol=1e-7)
    assert np.abs(phi).max() < model.radiator.first_null_rad  # main lobe only


def test_configured_max_range_overrides_the_reading() -> None:
    model = UltrasonicModel(UltrasonicParams(max_range_m=3.0))
    assert np.hypot(*model.field_of_view(reading()).T).max() == pytest.approx(3.0)


# -- Fences ------------------------------------------------------------------------------


def test_echo_cuts_free_polygon_and_gives_an_arc() -> None:
    model = UltrasonicModel()
    f = model.convert(reading(1.5), source="us")
    assert (f.stamp_ns, f.frame_id, f.source) == (7, "us_front", "us")
    assert f.kind.tolist() == [ContourKind.POLYGON, ContourKind.POLYLINE]
    assert f.contour_class.tolist() == [ContourClass.FREE_SPACE, ContourClass.OBSTACLE]
    free = f.coords[f.contour_slice(0)]
    lab = f.label[f.contour_slice(0)]
    r = np.hypot(*free.T)
    assert lab[0] == Label.FIELD_OF_VIEW
    assert r[0] == 0.0
    assert r.max() == pytest.approx(1.5)
    assert np.allclose(r[lab == Label.OBSTACLE], 1.5)
    # cut-arc ends are where the FoV boundary crosses 1.5 m
    ends = free[lab == Label.OBSTACLE][[0, -1]]
    phi_end = np.arctan2(ends[:, 1], ends[:, 0])
    assert np.allclose(model.level(1.5, phi_end), axis_level(R_MAX), rtol=1e-7)
    # polygon = FoV ∩ disc(1.5 m), up to sampling
    fov = shapely.Polygon(model.field_of_view(reading()))
    expected = fov.intersection(shapely.Point(0, 0).buffer(1.5, quad_segs=512))
    got = polygon(f)
    assert got.is_valid
    assert got.symmetric_difference(expected).area / expected.area < 0.01
    arc = f.coords[f.contour_slice(1)]
    assert np.allclose(np.hypot(*arc.T), 1.5)
    assert np.allclose(arc[[0, -1]], ends)
    assert np.all(f.label[f.contour_slice(1)] == Label.OBSTACLE)


def test_existence_on_the_axis_by_hand_db_and_linear() -> None:
    # the reference level is the on-axis level at 1/sqrt(2) of the maximum range (3 dB above the threshold)
    th, ref = axis_level(R_MAX), axis_level(0.7071 * R_MAX)
    lv = axis_level(4.0)
    for norm, n in (("db", math.log(lv / th) / math.log(ref / th)), ("linear", (lv - th) / (ref - th))):
        model = UltrasonicModel(UltrasonicParams(normalisation=norm, angle_step_deg=2.0))  # type: ignore[arg-type]
        f = model.convert(reading(4.0), source="us")
        arc = f.contour_slice(1)
        mid = arc.start + (arc.stop - arc.start) // 2  # odd vertex count -> the axis vertex
        assert f.coords[mid, 1] == pytest.approx(0.0, abs=1e-12)
        assert f.existence[mid] == pytest.approx(0.5 * n, rel=1e-9)
        free_ex = f.existence[f.contour_slice(0)]
        assert free_ex[0] == pytest.approx(0.7)
        assert free_ex.max() == pytest.approx(0.7)
        # FoV boundary vertices sit at the threshold: certainty 0
        assert np.all(free_ex[1:][f.label[f.contour_slice(0)][1:] == Label.FIELD_OF_VIEW] == 0.0)
    # far field p ~ 1/r: 20 log10(5 / 4) = 1.94 dB of the 3.01 dB between threshold and reference
    assert math.log(lv / th) / math.log(ref / th) == pytest.approx(math.log(5 / 4) / math.log(1 / 0.7071), rel=1e-3)


def test_sigma_from_range_accuracy() -> None:
    f = UltrasonicModel().convert(reading(1.5, 3.0), source="us")
    for k, e in ((1, 1.5), (2, 3.0)):
        assert np.allclose(f.sigma_m[f.contour_slice(k)], 0.02 + 0.01 * e)
    free = f.contour_slice(0)
    on_fov = f.label[free] == Label.FIELD_OF_VIEW
    assert np.all(f.sigma_m[free][on_fov] == 0.0)
    assert np.allclose(f.sigma_m[free][~on_fov], 0.02 + 0.01 * 1.5)


def test_multi_echo_one_arc_per_echo_clipped_to_the_fov() -> None:
    model = UltrasonicModel()
    echoes = (0.8, 1.9, 3.3, 4.6)
    conv = model.convert_counted(reading(*echoes), source="us")
    f = conv.fences
    # own free space, one arc per echo, free space of low existence up to the last echo
    assert f.n_contours == 1 + len(echoes) + 1
    assert conv.counts["echoes"] == len(echoes)
    widths = []
    for k, e in enumerate(echoes, start=1):
        arc = f.coords[f.contour_slice(k)]
        assert np.allclose(np.hypot(*arc.T), e)
        phi = np.arctan2(arc[:, 1], arc[:, 0])
        assert np.all(np.diff(phi) > 0)
        assert np.allclose(model.level(e, phi[[0, -1]]), axis_level(R_MAX), rtol=1e-7)
        widths.append(phi[-1] - phi[0])
    assert np.all(np.diff(widths) < 0)  # the lobe narrows with range
    assert np.hypot(*f.coords[f.contour_slice(0)].T).max() == pytest.approx(0.8)
    assert np.hypot(*f.coords[f.contour_slice(f.n_contours - 1)].T).max() == pytest.approx(4.6)


def test_echoes_beyond_max_range_or_not_positive_are_counted_and_ignored() -> None:
    conv = UltrasonicModel().convert_counted(reading(-0.1, 0.0, 2.0, 5.0, 6.5), source="us")
    assert conv.counts == {"echoes": 1, "echoes_beyond_max_range": 2, "echoes_not_positive": 2}
    assert conv.fences.n_contours == 2


def test_no_echo_gives_free_space_to_the_fov_boundary() -> None:
    model = UltrasonicModel()
    f = model.convert(reading(), source="us")
    assert f.n_contours == 1
    assert np.all(f.label == Label.FIELD_OF_VIEW)
    assert polygon(f).equals_exact(shapely.Polygon(model.field_of_view(reading())), 1e-12)


def test_chord_error_controls_sampling() -> None:
    coarse = UltrasonicModel(UltrasonicParams(max_chord_error_m=0.05)).convert(reading(4.0), source="us")
    fine = UltrasonicModel(UltrasonicParams(max_chord_error_m=0.001)).convert(reading(4.0), source="us")
    assert fine.n_vertices > 3 * coarse.n_vertices
    arc = coarse.coords[coarse.contour_slice(1)]
    mid = 0.5 * (arc[1:] + arc[:-1])
    sagitta = 4.0 - np.hypot(*mid.T)
    assert sagitta.max() <= 0.05 * 4.0 / R_MAX + 1e-12  # chord error scales with the arc radius


def test_echo_inside_the_near_field_gives_origin_and_arc() -> None:
    f = UltrasonicModel().convert(reading(0.005, min_range=0.0), source="us")
    free = f.coords[f.contour_slice(0)]
    assert np.allclose(np.hypot(*free[1:].T), 0.005)
    assert np.all(f.label[f.contour_slice(0)][1:] == Label.OBSTACLE)
    assert polygon(f).is_valid


def test_degenerate_readings() -> None:
    # max range inside the near field: nothing can be detected
    tiny = reading(max_range=0.01, min_range=0.0)
    conv = UltrasonicModel().convert_counted(tiny, source="us")
    assert conv.fences.n_contours == 0
    assert conv.counts["empty_field_of_view"] == 1
    # reference range at or beyond the reading's max range: one clear error naming topic, message and field
    with pytest.raises(ReadingError, match=r"topic '/us' message 3: field 'max_range'"):
        UltrasonicModel(UltrasonicParams(reference_range_m=6.0)).convert(reading(), source="us")


def test_existence_field_matches_vertices_and_the_echo() -> None:
    model = UltrasonicModel()
    rd = reading(1.5)
    f = model.convert(rd, source="us")
    arc = f.contour_slice(1)
    free, obstacle = model.existence(rd, f.coords[arc])
    assert np.allclose(obstacle, f.existence[arc])
    free, obstacle = model.existence(rd, [[1.0, 0.0], [2.0, 0.0], [1.0, 1.0], [-1.0, 0.0]])
    th, ref = axis_level(R_MAX), axis_level(0.25 * R_MAX)
    expected = min(1.0, math.log(axis_level(1.0) / th) / math.log(ref / th))
    assert free[0] == pytest.approx(0.7 * expected)
    assert free[1:].tolist() == [0.0, 0.0, 0.0]  # behind the echo, outside the lobe, behind the sensor
    assert obstacle[0] == pytest.approx(0.0, abs=1e-12)


def test_registry_builds_the_model() -> None:
    model = get_model("ultrasonic", {"free_certainty": 0.6})
    assert isinstance(model, UltrasonicModel)
    assert model.params.free_certainty == 0.6


@settings(max_examples=60, deadline=None)
@given(
    echoes=st.lists(st.floats(0.02, 7.0), max_size=4),
    max_range=st.floats(0.5, 6.0),
    step=st.floats(0.5, 10.0),
)
def test_properties_of_any_reading(echoes: list[float], max_range: float, step: float) -> None:
    model = UltrasonicModel(UltrasonicParams(angle_step_deg=step))
    rd = reading(*echoes, min_range=0.0, max_range=max_range)
    conv = model.convert_counted(rd, source="us")
    f = conv.fences
    valid = sorted(e for e in echoes if e < max_range)
    beyond = 1 if len(valid) >= 2 and valid[-1] > valid[0] else 0  # free space of low existence to the last echo
    assert f.n_contours == 1 + len(valid) + beyond
    assert conv.counts["echoes"] == len(valid)
    free = polygon(f)
    assert free.is_valid
    assert free.area > 0
    limit = valid[0] if valid else max_range
    assert np.hypot(*f.coords[f.contour_slice(0)].T).max() <= limit * (1 + 1e-12)
    assert np.all((f.existence >= 0) & (f.existence <= 0.7))
    for k, e in enumerate(valid, start=1):
        assert np.allclose(np.hypot(*f.coords[f.contour_slice(k)].T), e)
    if beyond:
        last = f.contour_slice(f.n_contours - 1)
        assert np.hypot(*f.coords[last].T).max() <= valid[-1] * (1 + 1e-12)
        assert np.all(f.existence[last] <= 0.25 * 0.7 + 1e-12)


def test_db_normalisation_stays_useful_over_the_range() -> None:
    # far field p ~ 1/r: on the axis n = log(r_max / r) / log(1 / 0.7071) with the default
    # reference at r_max / sqrt(2), 3 dB above the threshold
    model = UltrasonicModel(UltrasonicParams(max_range_m=5.0))
    rd = reading(max_range=5.0)
    free, _ = model.existence(rd, [[0.5, 0.0], [3.5, 0.0], [3.75, 0.0], [4.5, 0.0], [4.99, 0.0]])
    assert free[0] == pytest.approx(0.7)  # within the reference range: full base certainty
    assert free[1] == pytest.approx(0.7)  # 3.5 m is still inside 0.7071 * 5 m = 3.54 m
    n = np.log(5.0 / np.array([3.75, 4.5])) / math.log(1.0 / 0.7071)
    assert n == pytest.approx([0.830, 0.304], abs=1e-3)  # by hand: ln(4/3) / 0.3466, ln(10/9) / 0.3466
    assert free[2:4] == pytest.approx(0.7 * n, rel=2e-3)
    assert free[4] == pytest.approx(0.0, abs=6e-3)


def test_reference_at_a_quarter_of_the_range_is_the_earlier_steeper_normalisation() -> None:
    # 0.25: n = log(r_max / r) / log(4): 0.5 at half the range, 0.21 at three quarters
    model = UltrasonicModel(UltrasonicParams(max_range_m=5.0, reference_range_fraction=0.25))
    free, _ = model.existence(reading(max_range=5.0), [[2.5, 0.0], [3.75, 0.0]])
    assert free == pytest.approx(0.7 * np.log(5.0 / np.array([2.5, 3.75])) / math.log(4.0), rel=2e-3)


def test_arc_certainty_follows_the_two_way_directivity() -> None:
    # an echo at 2 m of 5 m: on the axis n = 1 (inside the reference range), so each arc vertex
    # carries 0.5 * Gamma(phi)^2 (0.659 at 10 deg, by hand from 2 J1(x) / x, x = kR sin(phi))
    model = UltrasonicModel(UltrasonicParams(angle_step_deg=1.0))
    f = model.convert(reading(2.0), source="us")
    arc = f.coords[f.contour_slice(1)]
    phi = np.arctan2(arc[:, 1], arc[:, 0])
    x = K * R * np.sin(np.abs(phi))
    gamma = np.where(x > 0, 2.0 * special.j1(np.where(x > 0, x, 1.0)) / np.where(x > 0, x, 1.0), 1.0)
    assert f.existence[f.contour_slice(1)] == pytest.approx(0.5 * gamma**2, rel=1e-9)
    ten = 2.0 * special.j1(K * R * math.sin(math.radians(10.0))) / (K * R * math.sin(math.radians(10.0)))
    assert ten**2 == pytest.approx(0.659, abs=1e-3)
    # at the arc's ends, on the field-of-view boundary, Gamma = L_th / L(2 m) = 2 / 5 (far field)
    assert gamma[[0, -1]] == pytest.approx(axis_level(R_MAX) / axis_level(2.0), rel=1e-6)
    # the field agrees with the vertices (existence() on the arc, at zero range offset)
    _, obstacle = model.existence(reading(2.0), arc)
    assert obstacle == pytest.approx(0.5 * gamma**2, rel=1e-6)
    # the paper's weighting: the normalised pressure, full across the middle of the arc, 0 at its ends
    paper = UltrasonicModel(UltrasonicParams(angle_step_deg=1.0, arc_weighting="pressure"))
    ex = paper.convert(reading(2.0), source="us").existence[f.contour_slice(1)]
    assert np.count_nonzero(np.isclose(ex, 0.5)) > arc.shape[0] // 2
    assert ex[[0, -1]] == pytest.approx(0.0, abs=1e-9)
