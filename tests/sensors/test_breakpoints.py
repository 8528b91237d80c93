"""Adaptive breakpoint detector (Borges & Aldon) against its geometric meaning."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fencesctl.sensors import adaptive_breakpoints, breakpoint_distance_m, cluster_offsets
from fencesctl.sensors.breakpoints import adaptive_breakpoints_of_beams

LAM = math.radians(10.0)


def test_threshold_by_hand() -> None:
    dphi = math.radians(0.25)
    d = breakpoint_distance_m(np.array([10.0]), np.array([dphi]), lambda_rad=LAM, sigma_r_m=0.03)
    assert d[0] == pytest.approx(10 * math.sin(dphi) / math.sin(LAM - dphi) + 0.09)
    assert breakpoint_distance_m(np.array([10.0]), np.array([LAM]), lambda_rad=LAM, sigma_r_m=0.03)[0] == -math.inf


def test_wall_step_and_wide_gap() -> None:
    phi = np.radians(np.arange(10) * 0.5)
    wall = 10.0 / np.cos(phi - phi[5])
    assert not adaptive_breakpoints(wall, phi, lambda_rad=LAM, sigma_r_m=0.03).any()
    step = wall.copy()
    step[6:] -= 1.0
    assert (
        adaptive_breakpoints(step, phi, lambda_rad=LAM, sigma_r_m=0.03).tolist() == [False] * 5 + [True] + [False] * 3
    )
    gap = np.radians([0.0, 12.0])
    assert adaptive_breakpoints([1.0, 1.0], gap, lambda_rad=LAM, sigma_r_m=0.03).tolist() == [True]
    assert adaptive_breakpoints([1.0], [0.0], lambda_rad=LAM, sigma_r_m=0.03).shape == (0,)


def point_on_line(r: float, dphi: float, incidence: float) -> float:
    """Range of the next beam on a line through (r, 0) that meets beam 0 at ``incidence`` (law of sines)."""
    return r * math.sin(incidence) / math.sin(incidence - dphi)


@given(
    r=st.floats(0.5, 80.0),
    dphi_deg=st.floats(0.05, 2.0),
    incidence_deg=st.floats(10.5, 90.0),
)
def test_surfaces_steeper_than_lambda_stay_connected(r: float, dphi_deg: float, incidence_deg: float) -> None:
    dphi, inc = math.radians(dphi_deg), math.radians(incidence_deg)
    r2 = point_on_line(r, dphi, inc)
    assert not adaptive_breakpoints([r, r2], [0.0, dphi], lambda_rad=LAM, sigma_r_m=0.0)[0]


@given(
    r=st.floats(0.5, 80.0),
    dphi_deg=st.floats(0.05, 2.0),
    incidence_deg=st.floats(2.5, 9.5),
)
def test_surfaces_flatter_than_lambda_break_without_noise(r: float, dphi_deg: float, incidence_deg: float) -> None:
    dphi, inc = math.radians(dphi_deg), math.radians(incidence_deg)
    r2 = point_on_line(r, dphi, inc)
    assert adaptive_breakpoints([r, r2], [0.0, dphi], lambda_rad=LAM, sigma_r_m=0.0)[0]


def test_cluster_offsets() -> None:
    assert cluster_offsets([False, True, False, True], 5).tolist() == [0, 2, 4, 5]
    assert cluster_offsets([], 1).tolist() == [0, 1]
    assert cluster_offsets([], 0).tolist() == [0]


@settings(max_examples=80, deadline=None)
@given(
    data=st.data(),
    n=st.integers(1, 60),
    start=st.sampled_from([-0.0, -1.3, -math.pi, 0.7]),
    inc_deg=st.sampled_from([0.25, 0.5, 1.0, 4.0, 12.0]),
    scans=st.integers(1, 4),
)
def test_breakpoints_of_beams_equal_adaptive_breakpoints_bit_for_bit(
    data: st.DataObject, n: int, start: float, inc_deg: float, scans: int
) -> None:
    angles = start + math.radians(inc_deg) * np.arange(n)
    # several scans' hits one after the other, with gaps (missing beams) inside each
    beam = np.concatenate([sorted(data.draw(st.sets(st.integers(0, n - 1), min_size=1))) for _ in range(scans)])
    ranges = np.asarray(data.draw(st.lists(st.floats(0.05, 60.0), min_size=beam.size, max_size=beam.size)))
    for lam_deg in (10.0, 3.0):
        got = adaptive_breakpoints_of_beams(ranges, beam, angles, lambda_rad=math.radians(lam_deg), sigma_r_m=0.03)
        want = adaptive_breakpoints(ranges, angles[beam], lambda_rad=math.radians(lam_deg), sigma_r_m=0.03)
        assert got.tolist() == want.tolist()
