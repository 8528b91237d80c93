"""Pose tracks and TF trees: hand-computed interpolation, statuses, chains of static and dynamic edges."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fencesctl.core.poses import PoseStatus, PoseTrack, TransformTree, compose, invert, status_counts
from fencesctl.core.transforms import SE2

S = 1_000_000_000  # one second in ns

finite = st.floats(-100, 100, allow_nan=False)
angles = st.floats(-10, 10, allow_nan=False)


def test_interpolation_hand_computed() -> None:
    track = PoseTrack.from_samples([0, 2 * S], [0.0, 4.0], [1.0, 3.0], [0.0, math.pi / 2])
    poses, status = track.at([S // 2, S, 2 * S])
    np.testing.assert_allclose(poses[0], [1.0, 1.5, math.pi / 8])
    np.testing.assert_allclose(poses[1], [2.0, 2.0, math.pi / 4])
    np.testing.assert_allclose(poses[2], [4.0, 3.0, math.pi / 2])
    assert status.tolist() == [PoseStatus.OK] * 3


def test_yaw_takes_the_shortest_arc_across_pi() -> None:
    a, b = math.radians(170), math.radians(-170)
    track = PoseTrack.from_samples([0, S], [0.0, 0.0], [0.0, 0.0], [a, b])
    poses, _ = track.at([S // 2, S // 4])
    # halfway: 180 deg (wrapped to -pi); a quarter: 175 deg
    assert abs(math.remainder(poses[0, 2] - math.pi, 2 * math.pi)) < 1e-12
    assert poses[1, 2] == pytest.approx(math.radians(175))


def test_statuses_before_after_and_in_gaps() -> None:
    track = PoseTrack.from_samples([S, 2 * S, 5 * S], [0.0, 1.0, 2.0], [0.0] * 3, [0.0] * 3)
    poses, status = track.at([0, S, 3 * S / 2, 3 * S, 5 * S, 6 * S], max_gap_ns=S)
    assert status.tolist() == [
        PoseStatus.BEFORE_FIRST,
        PoseStatus.OK,
        PoseStatus.OK,
        PoseStatus.IN_GAP,
        PoseStatus.OK,  # exactly on a pose: valid whatever the gap
        PoseStatus.AFTER_LAST,
    ]
    assert np.isnan(poses[[0, 3, 5]]).all()
    assert poses[2, 0] == pytest.approx(0.5)
    assert status_counts(status) == {"before_first": 1, "in_gap": 1, "after_last": 1}


def test_from_samples_sorts_dedupes_and_counts() -> None:
    # time goes backwards once (3 -> 1) and stamp 2 appears twice: the later sample wins
    track = PoseTrack.from_samples([0, 2, 3, 1, 2], [0.0, 2.0, 3.0, 1.0, 20.0], [0.0] * 5, [0.0] * 5)
    assert track.stamps_ns.tolist() == [0, 1, 2, 3]
    assert track.x_m.tolist() == [0.0, 1.0, 20.0, 3.0]
    assert (track.n_backwards, track.n_duplicates) == (1, 1)
    with pytest.raises(ValueError, match="strictly increasing"):
        PoseTrack(np.array([1, 1]), np.zeros(2), np.zeros(2), np.zeros(2))


def test_empty_track_has_no_transform() -> None:
    track = PoseTrack.from_samples([], [], [], [])
    _, status = track.at([0, 1])
    assert status.tolist() == [PoseStatus.NO_TRANSFORM] * 2


@settings(deadline=None)  # shared CI machines: no per-example time limit
@given(
    t0=st.integers(0, 10**12),
    dt=st.integers(1, 10**10),
    frac=st.floats(0, 1),
    xa=finite,
    xb=finite,
    ya=angles,
    yb=angles,
)
def test_interpolation_stays_between_neighbours(
    t0: int, dt: int, frac: float, xa: float, xb: float, ya: float, yb: float
) -> None:
    track = PoseTrack.from_samples([t0, t0 + dt], [xa, xb], [xb, xa], [ya, yb])
    q = t0 + round(frac * dt)
    poses, status = track.at([q])
    assert status[0] == PoseStatus.OK
    assert min(xa, xb) - 1e-9 <= poses[0, 0] <= max(xa, xb) + 1e-9
    assert -math.pi <= poses[0, 2] < math.pi
    # yaw moves along the shortest arc: its distance to both ends adds up to that arc
    arc = abs(math.remainder(yb - ya, 2 * math.pi))
    da = abs(math.remainder(poses[0, 2] - ya, 2 * math.pi))
    db = abs(math.remainder(poses[0, 2] - yb, 2 * math.pi))
    assert da + db == pytest.approx(arc, abs=1e-7)


@settings(deadline=None)  # shared CI machines: no per-example time limit
@given(a=st.tuples(finite, finite, angles), b=st.tuples(finite, finite, angles))
def test_compose_and_invert_match_se2(a: tuple[float, float, float], b: tuple[float, float, float]) -> None:
    expected = SE2(*a) @ SE2(*b)
    got = compose(np.array(a), np.array(b))[0]
    assert got[:2] == pytest.approx([expected.x_m, expected.y_m], abs=1e-9)
    assert math.remainder(got[2] - expected.yaw_rad, 2 * math.pi) == pytest.approx(0, abs=1e-9)
    ident = compose(np.array(a), invert(np.array(a)))[0]
    assert ident[:2] == pytest.approx([0.0, 0.0], abs=1e-9)
    assert math.remainder(ident[2], 2 * math.pi) == pytest.approx(0, abs=1e-9)


def three_link_tree() -> TransformTree:
    """map -> odom (dynamic, slow) -> base_link (dynamic) -> laser (static)."""
    map_odom = PoseTrack.from_samples([0, 10 * S], [10.0, 10.0], [0.0, 0.0], [math.pi / 2, math.pi / 2])
    odom_base = PoseTrack.from_samples([0, 2 * S], [0.0, 2.0], [0.0, 0.0], [0.0, 0.0])
    return TransformTree(
        static={"laser": ("base_link", SE2(0.5, 0.0, math.pi))},
        dynamic={"odom": ("map", map_odom), "base_link": ("odom", odom_base)},
    )


def test_three_link_chain_mixing_static_and_dynamic() -> None:
    tree = three_link_tree()
    assert tree.ancestors("laser") == ["laser", "base_link", "odom", "map"]
    assert tree.frames == ["base_link", "laser", "map", "odom"]
    poses, status = tree.lookup("map", "laser", [S, 3 * S])
    # at 1 s: base at (1, 0) in odom, laser at (1.5, 0, pi) in odom; odom rotated +90 deg at (10, 0)
    # -> laser in map: (10 - 0, 0 + 1.5), yaw pi + pi/2 = -pi/2
    np.testing.assert_allclose(poses[0, :2], [10.0, 1.5], atol=1e-12)
    assert math.remainder(poses[0, 2] + math.pi / 2, 2 * math.pi) == pytest.approx(0, abs=1e-12)
    assert status.tolist() == [PoseStatus.OK, PoseStatus.AFTER_LAST]  # odom->base ends at 2 s
    assert np.isnan(poses[1]).all()
    assert tree.is_dynamic_path("map", "base_link")
    assert not tree.is_dynamic_path("base_link", "laser")


def test_lookup_between_siblings_and_inverse() -> None:
    tree = three_link_tree()
    fwd, _ = tree.lookup("map", "laser", [S])
    back, _ = tree.lookup("laser", "map", [S])
    np.testing.assert_allclose(compose(fwd, back)[0], [0.0, 0.0, 0.0], atol=1e-12)
    same, st_same = tree.lookup("laser", "laser", [S, 99 * S])
    np.testing.assert_array_equal(same, np.zeros((2, 3)))
    assert st_same.tolist() == [PoseStatus.OK, PoseStatus.OK]
    base_laser, st_bl = tree.lookup("base_link", "laser", [123 * S])  # static only: valid at any time
    np.testing.assert_allclose(base_laser[0], [0.5, 0.0, -math.pi])
    assert st_bl[0] == PoseStatus.OK


def test_unknown_or_disconnected_frames() -> None:
    tree = TransformTree(static={"laser": ("base_link", SE2()), "cam": ("rig", SE2())})
    _, status = tree.lookup("base_link", "cam", [0])
    assert status.tolist() == [PoseStatus.NO_TRANSFORM]
    _, status = tree.lookup("base_link", "nowhere", [0])
    assert status.tolist() == [PoseStatus.NO_TRANSFORM]


def test_cycle_does_not_hang() -> None:
    tree = TransformTree(static={"a": ("b", SE2()), "b": ("a", SE2())})
    assert tree.ancestors("a") == ["a", "b"]
