"""Findings merge by kind and topic; quaternions and TF loops as the pose source checks them."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from fencesctl.core.findings import KINDS, Findings
from fencesctl.core.poses import QUATERNION_NORM_TOLERANCE, find_loops, planar_yaw


def test_findings_merge_counts_and_keep_the_first_index() -> None:
    f = Findings()
    f.add("bad_quaternion", "/odom", 2, 7, "first")
    f.add("bad_quaternion", "/odom", 3, 4, "second")
    f.add("bad_quaternion", "/tf", 1, 0)
    f.add("tf_loop", "/tf", 0, 1)  # nothing seen: nothing recorded
    assert f.as_list() == [
        {"kind": "bad_quaternion", "topic": "/odom", "count": 5, "first_index": 4, "detail": "first"},
        {"kind": "bad_quaternion", "topic": "/tf", "count": 1, "first_index": 0, "detail": KINDS["bad_quaternion"]},
    ]
    with pytest.raises(ValueError, match="unknown finding kind"):
        f.add("nonsense", "/x")


@given(st.floats(-math.pi, math.pi), st.floats(0.9, 1.1))
def test_planar_yaw_normalises_near_unit_quaternions_and_refuses_the_rest(yaw: float, scale: float) -> None:
    q = (0.0, 0.0, scale * math.sin(yaw / 2), scale * math.cos(yaw / 2))
    got = planar_yaw(*q)
    if abs(scale * scale - 1.0) <= QUATERNION_NORM_TOLERANCE:
        assert got is not None
        assert math.cos(got - yaw) == pytest.approx(1.0, abs=1e-12)
    else:
        assert got is None


def test_planar_yaw_of_the_issue_cases() -> None:
    assert planar_yaw(0, 0, 3, 4) is None
    assert planar_yaw(0, 0, 0, 0) is None
    assert planar_yaw(0, 0, math.nan, 1) is None
    assert planar_yaw(0, 0, 0, -1) == pytest.approx(0.0)  # -q is the same rotation as q
    assert planar_yaw(0, 0, 1, 0) == pytest.approx(math.pi)


def _has_cycle_naive(parents: dict[str, str]) -> bool:
    for start in parents:
        seen = set()
        f: str | None = start
        while f is not None:
            if f in seen:
                return True
            seen.add(f)
            f = parents.get(f)
    return False


@given(st.dictionaries(st.sampled_from("abcdefg"), st.sampled_from("abcdefgh"), max_size=7))
def test_find_loops_reports_every_cycle_exactly(parents: dict[str, str]) -> None:
    loops = find_loops(parents)
    assert bool(loops) == _has_cycle_naive(parents)
    for loop in loops:
        assert loop[0] == min(loop)
        for i, frame in enumerate(loop):
            assert parents[frame] == loop[(i + 1) % len(loop)]
    # cutting one edge of every reported loop leaves no loop
    cut = dict(parents)
    for loop in loops:
        cut.pop(loop[0])
    assert find_loops(cut) == []
