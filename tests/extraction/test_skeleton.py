"""Medial axis by thinning and its tracing into polylines."""

import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from scipy.ndimage import binary_dilation, label

from fencesctl.extraction.skeleton import VERTEX_END, VERTEX_JUNCTION, thin, trace

EIGHT = np.ones((3, 3), dtype=bool)


def components(mask: NDArray[np.bool_]) -> int:
    return int(label(mask, structure=EIGHT)[1])


def holes(mask: NDArray[np.bool_]) -> int:
    padded = np.pad(~mask, 1, constant_values=True)
    return int(label(padded)[1]) - 1  # background is 4-connected; minus the outside


def test_band_of_odd_width_thins_to_its_centre_row() -> None:
    mask = np.zeros((15, 40), dtype=bool)
    mask[4:9, 5:35] = True  # rows 4..8: centre row 6
    skel = thin(mask)
    rows, cols = np.nonzero(skel)
    assert set(rows.tolist()) == {6}
    assert np.array_equal(np.sort(cols), np.arange(cols.min(), cols.max() + 1))  # unbroken
    assert cols.min() <= 5 + 3
    assert cols.max() >= 34 - 3


def test_ring_stays_a_ring() -> None:
    yy, xx = np.mgrid[0:40, 0:40]
    r = np.hypot(yy - 19.5, xx - 19.5)
    mask = (r > 8) & (r < 12)
    skel = thin(mask)
    assert components(skel) == 1
    assert holes(skel) == 1
    traced = trace(skel)
    assert traced.ring.tolist() == [True]
    assert np.array_equal(traced.points[0], traced.points[-1])
    radius = np.hypot(traced.points[:, 0] - 19.5, traced.points[:, 1] - 19.5)
    assert np.all(np.abs(radius - 10.0) < 1.5)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), density=st.floats(0.02, 0.08))
def test_thinning_keeps_topology_and_is_minimal(seed: int, density: float) -> None:
    rng = np.random.default_rng(seed)
    mask = binary_dilation(rng.random((24, 30)) < density, iterations=2)
    skel = thin(mask)
    assert not np.any(skel & ~mask)
    topology = (components(skel), holes(skel))
    assert topology == (components(mask), holes(mask))
    # minimal: deleting any pixel that is not a line end changes the topology
    counts = np.pad(skel, 1).astype(int)
    neighbours = sum(np.roll(np.roll(counts, dr, 0), dc, 1) for dr in (-1, 0, 1) for dc in (-1, 0, 1)) - counts
    for r, c in zip(*np.nonzero(skel & (neighbours[1:-1, 1:-1] >= 2)), strict=True):
        reduced = skel.copy()
        reduced[r, c] = False
        assert (components(reduced), holes(reduced)) != topology, (r, c)


def draw(shape: tuple[int, int], *paths: list[tuple[int, int]]) -> NDArray[np.bool_]:
    img = np.zeros(shape, dtype=bool)
    for path in paths:
        for (r0, c0), (r1, c1) in itertools.pairwise(path):
            n = max(abs(r1 - r0), abs(c1 - c0))
            t = np.linspace(0, 1, n + 1)
            img[np.rint(r0 + t * (r1 - r0)).astype(int), np.rint(c0 + t * (c1 - c0)).astype(int)] = True
    return img


def test_straight_line_is_one_polyline_between_two_ends() -> None:
    traced = trace(draw((10, 20), [(3, 2), (3, 15)]))
    assert traced.offsets.tolist() == [0, 14]
    assert traced.kind[0] == VERTEX_END
    assert traced.kind[-1] == VERTEX_END
    assert {tuple(traced.points[0]), tuple(traced.points[-1])} == {(2.0, 3.0), (15.0, 3.0)}
    assert np.all(np.hypot(*np.diff(traced.points, axis=0).T) == 1.0)  # walked in order


def test_t_junction_gives_three_polylines_that_meet() -> None:
    skel = draw((20, 30), [(5, 3), (5, 25)], [(5, 14), (17, 14)])
    traced = trace(skel)
    assert traced.offsets.size - 1 == 3
    junction = traced.points[traced.kind == VERTEX_JUNCTION]
    assert junction.shape[0] == 3
    assert np.all(junction == junction[0])  # all three share the junction vertex exactly
    assert np.hypot(junction[0, 0] - 14, junction[0, 1] - 5) <= 1.0
    ends = {tuple(p) for p in traced.points[traced.kind == VERTEX_END].tolist()}
    assert ends == {(3.0, 5.0), (25.0, 5.0), (14.0, 17.0)}
    # every skeleton pixel is a vertex of some polyline or part of the junction cluster
    pixels = {tuple(p) for p in traced.pixels.tolist()}
    missing = [p for p in zip(*np.nonzero(skel), strict=True) if p not in pixels]
    assert all(abs(r - 5) <= 1 and abs(c - 14) <= 1 for r, c in missing)


def test_isolated_pixel_and_blob_are_point_obstacles() -> None:
    skel = np.zeros((10, 10), dtype=bool)
    skel[2, 2] = True
    traced = trace(skel)
    assert traced.offsets.tolist() == [0, 2]
    assert np.array_equal(traced.points, [[2.0, 2.0], [2.0, 2.0]])
    assert thin(np.ones((1, 1), dtype=bool)).sum() == 1
    blob = np.zeros((9, 9), dtype=bool)
    blob[3:6, 3:6] = True
    traced = trace(thin(blob))
    assert traced.offsets.size == 2
    assert np.all(np.abs(traced.points - 4.0) <= 1.0)


def test_empty_skeleton_traces_to_nothing() -> None:
    traced = trace(np.zeros((5, 5), dtype=bool))
    assert traced.offsets.tolist() == [0]
    assert traced.points.shape == (0, 2)
