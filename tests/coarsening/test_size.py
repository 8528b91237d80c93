"""The exact message size formula against the serialiser the MCAP writer uses."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from fencesctl.coarsening import cdr_nbytes, cdr_nbytes_for
from fencesctl.core.fences import Fences
from fencesctl.io.fences_mcap import _to_message
from fencesctl.io.schemas import FENCES_MSGTYPE, typestore
from tests.coarsening.conftest import random_set


def serialised(fences: Fences) -> int:
    return len(typestore().serialize_cdr(_to_message(fences, 0), FENCES_MSGTYPE))


@settings(max_examples=15, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    frame_id=st.text(max_size=9),
    source=st.text(min_size=1, max_size=9),
)
def test_formula_equals_the_serialised_length(seed: int, frame_id: str, source: str) -> None:
    f = random_set(seed)
    f = Fences(
        **{
            **{k: getattr(f, k) for k in ("coords", "offsets", "sigma_m", "existence", "label")},
            **{k: getattr(f, k) for k in ("kind", "contour_class", "contour_id", "parent_id")},
            "stamp_ns": seed,
            "frame_id": frame_id,
            "source": source,
        }
    )
    assert cdr_nbytes(f) == serialised(f)


def test_empty_set_and_the_per_vertex_and_per_contour_costs() -> None:
    empty = Fences.empty(frame_id="odom", source="fused")
    assert cdr_nbytes(empty) == serialised(empty)
    # 4 float64 + 1 uint8 per vertex; 2 int64 + 2 uint8 + one more offset per contour (padding aside)
    base = cdr_nbytes_for(1000, 10, frame_id="odom", source="fused")
    assert cdr_nbytes_for(1008, 10, frame_id="odom", source="fused") - base == 8 * 33
    assert cdr_nbytes_for(1000, 18, frame_id="odom", source="fused") - base == 8 * 26
    # by hand: encapsulation 4; stamp 8; "odom" 4+5; "fused" pad 3 + 4+6; viewpoint (none) pad 2 + 4;
    # set_id pad 4 + 8; then each sequence a count and padding to its element size: x, y, sigma,
    # existence 4 (+4 pad) + 8000 each; label 4 + 1000; offsets 4 + 88; kind 4 + 10; class pad 2 + 4 + 10;
    # ids pad 2 + 4 (+4 pad) + 80; parents 4 (+4) + 80
    assert base == 33388
    # a sensor set's viewpoint: a count and three float64 (the count already aligned the next field)
    with_view = cdr_nbytes_for(1000, 10, frame_id="odom", source="fused", has_viewpoint=True)
    assert with_view - base == 24
