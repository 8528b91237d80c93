"""Verify that a coarse set is a safe coarsening of a fine one (the rules of :mod:`.vertex_removal`).

:func:`check_coarsening` counts violations of each rule, independently of how the coarse set
was made: it only needs the two sets and the mask of the fine vertices the coarse set keeps,
and first checks that the mask is right (same contours, coarse vertices = fine vertices at the
mask, labels only from field of view to obstacle). For every removed fine vertex ``u`` the coarse segment that stands for it is the one
between the kept vertices before and after ``u`` in its contour; ``d_u`` is the distance from
``u`` to that segment and ``t_u`` the parameter of the nearest point on it.

=========================  ======================================================================
count                      violated when
=========================  ======================================================================
``containment``            a coarse free-space polygon (outer ring minus holes) covers more than
                           :data:`AREA_SLACK` of area outside its fine polygon
``invalid``                a coarse free-space polygon is invalid while its fine one was valid
``sigma_cover``            the coarse ``sigma_m`` interpolated at ``t_u`` is below
                           ``sqrt(sigma_u**2 + d_u**2)``
``label``                  ``u`` is an obstacle vertex and a kept end of that segment is not
                           obstacle in the coarse set (obstacle is never relabelled field of
                           view); a kept vertex may only change from field of view to obstacle
``existence``              the coarse existence interpolated at ``t_u`` exceeds ``u``'s
``kept_attributes``        a kept vertex's ``sigma_m`` went down or its existence up
``tolerance``              ``d_u`` exceeds the tolerance (only when one is given)
``absorbed``               a vertex ``u`` of a dropped (absorbed) polyline has no coarse polyline
                           segment within the tolerance whose nearest point ``q`` carries
                           ``sigma >= sqrt(sigma_u**2 + |u - q|**2)``, existence ``<= u``'s and,
                           if ``u`` is obstacle, obstacle at both ends
=========================  ======================================================================

Comparisons allow :data:`VALUE_SLACK` of floating-point round-off.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from fencesctl.coarsening.polylines import polyline_segments
from fencesctl.coarsening.repair import free_polygons
from fencesctl.core.contours import segment_projection
from fencesctl.core.errors import FencesValidationError
from fencesctl.core.fences import ContourClass, ContourKind, Fences, Label

__all__ = ["AREA_SLACK", "VALUE_SLACK", "Violations", "check_coarsening", "free_polygons"]

AREA_SLACK = 1e-9
"""Relative area (of the fine polygon, at least 1e-12 m²) a coarse polygon may exceed it by: GEOS overlay round-off."""
VALUE_SLACK = 1e-9
"""Absolute slack (metres, or units of existence) in the per-vertex comparisons."""


@dataclass(frozen=True)
class Violations:
    """Violation counts of :func:`check_coarsening` (see the module docstring); all 0 for a safe coarsening."""

    containment: int = 0
    invalid: int = 0
    sigma_cover: int = 0
    label: int = 0
    existence: int = 0
    kept_attributes: int = 0
    tolerance: int = 0
    absorbed: int = 0

    @property
    def total(self) -> int:
        """Sum of all counts."""
        return sum(asdict(self).values())

    def as_dict(self) -> dict[str, int]:
        """``{rule: count}``."""
        return asdict(self)


def _kept_contours(fine: Fences, coarse: Fences, kept: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """``(K_fine,)`` which fine contours the coarse set keeps, after checking it is the fine set at ``kept``.

    Contours may only be dropped whole if they are free-space polygons or polylines (absorbed:
    checked by :func:`_absorbed_bad`).
    """
    keep = np.isin(fine.contour_id, coarse.contour_id)
    fail = not (kept.shape == (fine.n_vertices,) and int(keep.sum()) == coarse.n_contours)
    if not fail:
        counts = np.bincount(fine.vertex_contour[kept], minlength=fine.n_contours)
        free = (fine.kind == ContourKind.POLYGON) & (fine.contour_class == ContourClass.FREE_SPACE)
        fail = not (
            np.array_equal(coarse.contour_id, fine.contour_id[keep])
            and np.array_equal(coarse.kind, fine.kind[keep])
            and np.array_equal(coarse.contour_class, fine.contour_class[keep])
            and np.array_equal(coarse.parent_id, fine.parent_id[keep])
            and np.array_equal(np.diff(coarse.offsets), counts[keep])
            and not np.any(counts[~keep])
            and bool(np.all((free | (fine.kind == ContourKind.POLYLINE))[~keep]))
            and np.array_equal(coarse.coords, fine.coords[kept])
            and bool(np.all((coarse.label == fine.label[kept]) | (coarse.label == Label.OBSTACLE)))
        )
    if fail:
        msg = "check_coarsening: the coarse set is not the fine set's contours at the kept vertices"
        raise FencesValidationError(msg)
    return keep


def _bracketing_kept(fine: Fences, kept: NDArray[np.bool_]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """For every fine vertex: the kept fine vertex before and after it in its contour (cyclic in rings)."""
    n = fine.n_vertices
    idx = np.arange(n, dtype=np.int64)
    vc = fine.vertex_contour
    start = fine.offsets[:-1][vc]
    end = fine.offsets[1:][vc]  # exclusive
    before = np.maximum.accumulate(np.where(kept, idx, -1))
    after = np.minimum.accumulate(np.where(kept, idx, n)[::-1])[::-1]
    counts = np.bincount(vc[kept], minlength=fine.n_contours)
    last_kept = np.full(fine.n_contours, -1, dtype=np.int64)
    first_kept = np.full(fine.n_contours, -1, dtype=np.int64)
    kept_idx = np.flatnonzero(kept)
    if kept_idx.size:
        np.maximum.at(last_kept, vc[kept_idx], kept_idx)
        first_pos = np.clip(np.cumsum(counts) - counts, 0, kept_idx.size - 1)
        first_kept = np.where(counts > 0, kept_idx[first_pos], -1)
    before = np.where(before >= start, before, last_kept[vc])
    after = np.where(after < end, after, first_kept[vc])
    return before, after


def _absorbed_bad(fine: Fences, coarse: Fences, keep_contour: NDArray[np.bool_], tolerance_m: float | None) -> int:
    """Vertices of dropped fine polylines that no coarse polyline segment covers (count ``absorbed``)."""
    gone = (fine.kind == ContourKind.POLYLINE) & ~keep_contour
    u = np.flatnonzero(gone[fine.vertex_contour])
    if u.size == 0:
        return 0
    s0, s1, _ = polyline_segments(coarse)
    if s0.size == 0:
        return int(u.size)
    reach = float(np.max(coarse.sigma_m)) if tolerance_m is None else tolerance_m
    tree = shapely.STRtree(shapely.linestrings(np.stack([coarse.coords[s0], coarse.coords[s1]], axis=1)))
    which, seg = tree.query(shapely.points(fine.coords[u]), predicate="dwithin", distance=reach + VALUE_SLACK)
    a, b = s0[seg], s1[seg]
    pa, pb = coarse.coords[a], coarse.coords[b]
    q = fine.coords[u[which]]
    t, d2 = segment_projection(q, pa, pb)
    d = np.sqrt(d2)
    sigma_q = coarse.sigma_m[a] + (coarse.sigma_m[b] - coarse.sigma_m[a]) * t
    exist_q = coarse.existence[a] + (coarse.existence[b] - coarse.existence[a]) * t
    obstacle = coarse.label == Label.OBSTACLE
    ok = (sigma_q >= np.hypot(fine.sigma_m[u[which]], d) - VALUE_SLACK) & (
        exist_q <= fine.existence[u[which]] + VALUE_SLACK
    )
    ok &= (fine.label[u[which]] != Label.OBSTACLE) | (obstacle[a] & obstacle[b])
    if tolerance_m is not None:
        ok &= d <= tolerance_m + VALUE_SLACK
    covered = np.zeros(u.size, dtype=bool)
    covered[which[ok]] = True
    return int(np.count_nonzero(~covered))


def check_coarsening(
    fine: Fences,
    coarse: Fences,
    kept: ArrayLike,
    *,
    tolerance_m: float | None = None,
    obstacle_tolerance_m: float | None = None,
) -> Violations:
    """Count violations of the safe-coarsening rules (see the module docstring).

    Args:
        fine: the set before coarsening.
        coarse: the set after.
        kept: ``(N,)`` bool over the fine vertices, those ``coarse`` keeps.
        tolerance_m: if given, also count removed vertices farther than this from the coarse contour.
        obstacle_tolerance_m: the tolerance of obstacle contours, if it differs (default ``tolerance_m``).

    Raises:
        FencesValidationError: if ``coarse`` is not ``fine`` restricted to ``kept``.
    """
    kept_mask = np.asarray(kept, dtype=bool)
    keep_contour = _kept_contours(fine, coarse, kept_mask)
    # kept vertices: sigma only up, existence only down
    kept_bad = int(
        np.count_nonzero(coarse.sigma_m < fine.sigma_m[kept_mask] - VALUE_SLACK)
        + np.count_nonzero(coarse.existence > fine.existence[kept_mask] + VALUE_SLACK)
    )
    # removed vertices against the coarse segment that stands for them
    removed = np.flatnonzero(~kept_mask & keep_contour[fine.vertex_contour])
    before, after = _bracketing_kept(fine, kept_mask)
    a, b = before[removed], after[removed]
    coarse_pos = np.cumsum(kept_mask) - 1  # fine index of a kept vertex -> coarse index
    p, q = fine.coords[a], fine.coords[b]
    u = fine.coords[removed]
    pq = q - p
    length2 = np.einsum("ij,ij->i", pq, pq)
    t = np.clip(np.einsum("ij,ij->i", u - p, pq) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
    d = np.hypot(*(u - (p + t[:, None] * pq)).T)
    sa, sb = coarse.sigma_m[coarse_pos[a]], coarse.sigma_m[coarse_pos[b]]
    ea, eb = coarse.existence[coarse_pos[a]], coarse.existence[coarse_pos[b]]
    sigma_here = sa + (sb - sa) * t
    exist_here = ea + (eb - ea) * t
    sigma_bad = int(np.count_nonzero(sigma_here < np.hypot(fine.sigma_m[removed], d) - VALUE_SLACK))
    exist_bad = int(np.count_nonzero(exist_here > fine.existence[removed] + VALUE_SLACK))
    obstacle = coarse.label == Label.OBSTACLE
    label_bad = int(
        np.count_nonzero((fine.label[removed] == Label.OBSTACLE) & ~(obstacle[coarse_pos[a]] & obstacle[coarse_pos[b]]))
    )
    obstacle_tol = tolerance_m if obstacle_tolerance_m is None else obstacle_tolerance_m
    tol_bad = 0
    if tolerance_m is not None and obstacle_tol is not None:
        tol_u = np.where(
            fine.contour_class[fine.vertex_contour[removed]] == ContourClass.OBSTACLE, obstacle_tol, tolerance_m
        )
        tol_bad = int(np.count_nonzero(d > tol_u + VALUE_SLACK))

    # free space: every coarse polygon inside its fine polygon
    fine_outer, fine_polys = free_polygons(fine)
    coarse_outer, coarse_polys = free_polygons(coarse)
    containment = invalid = 0
    if coarse_polys.size:
        fine_ids = fine.contour_id[fine_outer]
        coarse_ids = coarse.contour_id[coarse_outer]
        match = np.searchsorted(fine_ids, coarse_ids, sorter=np.argsort(fine_ids))
        match = np.argsort(fine_ids)[np.clip(match, 0, fine_ids.size - 1)]
        if not np.array_equal(fine_ids[match], coarse_ids):
            msg = "check_coarsening: the coarse set has free-space polygons the fine set has not"
            raise FencesValidationError(msg)
        fine_polys = fine_polys[match]
        was_valid = shapely.is_valid(fine_polys)
        now_valid = shapely.is_valid(coarse_polys)
        invalid = int(np.count_nonzero(was_valid & ~now_valid))
        # overlay needs valid input; a polygon left invalid was left untouched (vertex_removal)
        both = was_valid & now_valid
        outside = shapely.area(shapely.difference(coarse_polys[both], fine_polys[both]))
        slack = np.maximum(AREA_SLACK * shapely.area(fine_polys[both]), 1e-12)
        changed = ~both & ~was_valid
        untouched = shapely.equals_exact(coarse_polys[changed], fine_polys[changed], 0.0)
        containment = int(np.count_nonzero(outside > slack)) + int(np.count_nonzero(~untouched))
    return Violations(
        absorbed=_absorbed_bad(fine, coarse, keep_contour, obstacle_tol),
        containment=containment,
        invalid=invalid,
        sigma_cover=sigma_bad,
        label=label_bad,
        existence=exist_bad,
        kept_attributes=kept_bad,
        tolerance=tol_bad,
    )
