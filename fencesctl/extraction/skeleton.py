"""Medial axis of obstacle bands by thinning, and tracing of the axis into polylines.

MEDIALAXISTRANSFORM of paper Fig. 10 (line 6) is implemented as **Zhang-Suen thinning**
(Zhang & Suen 1984, two alternating parallel sub-iterations), vectorised over the set of
foreground pixels: each sub-iteration evaluates every *candidate* pixel at once with numpy
gathers, and only pixels next to a pixel removed in the previous sub-iteration are candidates
again, so the total work is proportional to the band area and the number of iterations to
about half the band width. (``cv2.ximgproc.thinning`` is not in ``opencv-python-headless`` and
scikit-image is not a dependency.) Zhang-Suen leaves 2-pixel "staircase" corners; they are
removed afterwards by deleting 8-simple pixels (Yokoi connectivity number 1) that are not line
ends, processing the four (row, col) parity classes one after another so that no two pixels
removed together are neighbours (this keeps the topology exact).

LINEEXTRACTION (line 7) is a graph walk over the skeleton pixels: 8-neighbour edges (a diagonal
edge is dropped where the two pixels also share a 4-neighbour on the skeleton), pixel degree
splits the skeleton into *chains* (degree <= 2) and *junction clusters* (connected pixels of
degree >= 3). Chains are ordered by one ``scipy.sparse.csgraph.depth_first_order`` over all of
them at once; each chain becomes a polyline ending at the centroid of the junction cluster it
touches, so polylines that meet at a junction share that end point exactly. A chain with no
ends (a closed ring) becomes a polyline whose first and last vertex coincide.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, depth_first_order

VERTEX_CHAIN = 0
"""Vertex kind: a skeleton pixel inside a chain."""
VERTEX_END = 1
"""Vertex kind: a free end of a polyline (a skeleton pixel with one neighbour)."""
VERTEX_JUNCTION = 2
"""Vertex kind: the centroid of a junction cluster (where polylines meet)."""


def _neighbour_offsets(width: int) -> NDArray[np.int64]:
    # flat offsets in a padded image of row length ``width``: P2..P9 of Zhang & Suen,
    # i.e. N (row - 1), NE, E, SE, S, SW, W, NW
    w = width
    return np.array([-w, -w + 1, 1, w + 1, w, w - 1, -1, -w - 1], dtype=np.int64)


def _zhang_suen(img: NDArray[np.uint8], width: int, min_neighbours: int = 2) -> None:
    """Thin the flat padded binary image ``img`` in place.

    ``min_neighbours`` is the lower bound on B (the count of set neighbours) for a pixel to be
    deleted: 2 in Zhang & Suen, 3 in Lü & Wang's correction, which keeps diagonal bands two
    pixels thick from being eaten away.
    """
    offs = _neighbour_offsets(width)
    # pending[s]: pixels sub-iteration s must (re-)evaluate; a pixel whose neighbourhood did
    # not change since it last failed a sub-iteration would fail it again
    # initially only border pixels: a pixel with all 8 neighbours set has B = 8 and stays
    border = img.astype(bool) & ~cv2.erode(img.reshape(-1, width), np.ones((3, 3), np.uint8)).ravel().astype(bool)
    pending = [border, border.copy()]
    sub = 0
    idle = 0
    while idle < 2:
        cand = np.flatnonzero(pending[sub])
        pending[sub][cand] = False
        cand = cand[img[cand] == 1]
        nb = img[cand[:, None] + offs[None, :]]
        b = nb.sum(axis=1, dtype=np.int64)
        a = ((nb == 0) & (np.roll(nb, -1, axis=1) == 1)).sum(axis=1)
        p2, p4, p6, p8 = nb[:, 0], nb[:, 2], nb[:, 4], nb[:, 6]
        first_pass = (p2 * p4 * p6 == 0) & (p4 * p6 * p8 == 0)
        second_pass = (p2 * p4 * p8 == 0) & (p2 * p6 * p8 == 0)
        direction = first_pass if sub == 0 else second_pass
        remove = cand[(b >= min_neighbours) & (b <= 6) & (a == 1) & direction]
        if remove.size:
            img[remove] = 0
            touched = (remove[:, None] + offs[None, :]).ravel()
            pending[0][touched] = True
            pending[1][touched] = True
            idle = 0
        else:
            idle += 1
        sub = 1 - sub


def _remove_staircases(img: NDArray[np.uint8], width: int) -> None:
    """Delete 8-simple non-end pixels, one parity class at a time, until none is left."""
    offs = _neighbour_offsets(width)
    changed = True
    while changed:
        changed = False
        for parity in ((0, 0), (0, 1), (1, 0), (1, 1)):
            idx = np.flatnonzero(img)
            r, c = np.divmod(idx, width)
            idx = idx[(r % 2 == parity[0]) & (c % 2 == parity[1])]
            nb = img[idx[:, None] + offs[None, :]].astype(np.int64)
            # Yokoi's 8-connectivity number over x1..x8 = E, NE, N, NW, W, SW, S, SE
            x = 1 - nb[:, [2, 1, 0, 7, 6, 5, 4, 3]]
            x = np.concatenate([x, x[:, :2]], axis=1)
            n8 = sum(x[:, k] - x[:, k] * x[:, k + 1] * x[:, k + 2] for k in (0, 2, 4, 6))
            remove = idx[(nb.sum(axis=1) >= 2) & (n8 == 1)]
            if remove.size:
                img[remove] = 0
                changed = True


def thin(mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """One-pixel-wide, 8-connected medial axis of a binary mask (Zhang-Suen + clean-up).

    Args:
        mask: ``(rows, cols)`` bool, ``True`` on the band (obstacle cells).

    Returns:
        ``(rows, cols)`` bool skeleton, a subset of ``mask`` with the same 8-connected
        components (the thinning only removes simple pixels).
    """
    rows, cols = mask.shape
    width = cols + 2
    skeletons = []
    for min_neighbours in (2, 3):
        padded = np.zeros((rows + 2, width), dtype=np.uint8)
        padded[1:-1, 1:-1] = mask
        flat = padded.ravel()
        _zhang_suen(flat, width, min_neighbours)
        _remove_staircases(flat, width)
        if min_neighbours == 3:
            _prune_ends(flat, width, rounds=2)
        skeletons.append(padded[1:-1, 1:-1].astype(bool))
    plain, corrected = skeletons
    # Zhang-Suen can eat a diagonal band two pixels thick down to a few pixels (a 4.4 m wall
    # became 3 pixels, found by Hypothesis); where a component's plain skeleton is under half
    # as long as the Lü-Wang one, take the latter. Elsewhere the plain one, whose ends sit better.
    n_labels, labels_mat = cv2.connectedComponents(np.ascontiguousarray(mask, dtype=np.uint8), connectivity=8)
    labels = np.asarray(labels_mat, dtype=np.intp)
    if n_labels <= 1:
        return plain
    collapsed = 2 * np.bincount(labels[plain], minlength=n_labels) < np.bincount(labels[corrected], minlength=n_labels)
    collapsed[0] = False
    if not collapsed.any():
        return plain
    return np.asarray(np.where(collapsed[labels], corrected, plain), dtype=np.bool_)


def _prune_ends(img: NDArray[np.uint8], width: int, rounds: int) -> None:
    """Remove end pixels (one set neighbour) ``rounds`` times: Lü-Wang leaves a hook at band ends."""
    offs = _neighbour_offsets(width)
    for _ in range(rounds):
        idx = np.flatnonzero(img)
        if idx.size <= 2:
            return
        degree = img[idx[:, None] + offs[None, :]].sum(axis=1)
        ends = idx[degree == 1]
        if ends.size == 0 or ends.size >= idx.size - 1:
            return
        img[ends] = 0


@dataclass(frozen=True)
class TracedSkeleton:
    """Polylines traced along a skeleton, in continuous cell coordinates.

    Attributes:
        points: ``(N, 2)`` float64 ``(col, row)`` vertex positions, cell centres on integers
            (:meth:`GridSpec.to_cell_coords` convention).
        pixels: ``(N, 2)`` int64 ``(row, col)`` of the skeleton pixel each vertex stands for
            (for a junction vertex: the cluster pixel nearest to the centroid).
        kind: ``(N,)`` int8 :data:`VERTEX_CHAIN` | :data:`VERTEX_END` | :data:`VERTEX_JUNCTION`.
        offsets: ``(K + 1,)`` polyline ``k`` owns vertices ``offsets[k]:offsets[k + 1]``.
        ring: ``(K,)`` bool, polyline is a closed ring (its first and last vertex coincide).
    """

    points: NDArray[np.float64]
    pixels: NDArray[np.int64]
    kind: NDArray[np.int8]
    offsets: NDArray[np.int64]
    ring: NDArray[np.bool_]


def _graph(
    skel: NDArray[np.bool_],
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """Skeleton pixels ``(r, c)`` and their pruned 8-neighbour edges ``(i, j)``."""
    rows, cols = skel.shape
    r, c = np.nonzero(skel)
    lab = np.full((rows + 2, cols + 2), -1, dtype=np.int64)
    lab[r + 1, c + 1] = np.arange(r.size)
    ii: list[NDArray[np.int64]] = []
    jj: list[NDArray[np.int64]] = []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        j = lab[r + 1 + dr, c + 1 + dc]
        ok = j >= 0
        if dr and dc:  # a diagonal is redundant when a shared 4-neighbour is on the skeleton
            ok &= (lab[r + 1, c + 1 + dc] < 0) & (lab[r + 1 + dr, c + 1] < 0)
        ii.append(np.flatnonzero(ok))
        jj.append(j[ok])
    return r.astype(np.int64), c.astype(np.int64), np.concatenate(ii), np.concatenate(jj)


def _components(n: int, i: NDArray[np.int64], j: NDArray[np.int64]) -> NDArray[np.int64]:
    graph = coo_matrix((np.ones(i.size), (i, j)), shape=(n, n)).tocsr()
    _, labels = connected_components(graph, directed=False)
    return np.asarray(labels, dtype=np.int64)


def trace(skel: NDArray[np.bool_]) -> TracedSkeleton:
    """Trace a one-pixel skeleton into polylines through its junctions and ends.

    Args:
        skel: ``(rows, cols)`` bool skeleton as returned by :func:`thin`.

    Returns:
        The polylines (see :class:`TracedSkeleton`). A chain becomes one polyline from end to
        end; at a junction cluster its end vertex is the cluster's centroid. A junction cluster
        or a single pixel with no chain attached becomes a polyline of two coincident vertices
        (a point obstacle).
    """
    r, c, ei, ej = _graph(skel)
    n = r.size
    if n == 0:
        return TracedSkeleton(
            np.zeros((0, 2)), np.zeros((0, 2), np.int64), np.zeros(0, np.int8), np.zeros(1, np.int64), np.zeros(0, bool)
        )
    deg = np.bincount(ei, minlength=n) + np.bincount(ej, minlength=n)
    junction = deg >= 3
    same = junction[ei] == junction[ej]
    comp = _components(n, ei[same], ej[same])

    # order every chain: DFS from a virtual root linked to one end of each chain
    chain_edge = same & ~junction[ei]
    ci, cj = ei[chain_edge], ej[chain_edge]
    cdeg = np.bincount(ci, minlength=n) + np.bincount(cj, minlength=n)
    chain_nodes = np.flatnonzero(~junction)
    big = n + 1
    start = np.full(n, big, dtype=np.int64)  # per component label
    ends = chain_nodes[cdeg[chain_nodes] <= 1]
    np.minimum.at(start, comp[ends], ends)
    no_end = np.full(n, big, dtype=np.int64)
    np.minimum.at(no_end, comp[chain_nodes], chain_nodes)
    chain_comps = np.unique(comp[chain_nodes])
    is_ring = start[chain_comps] == big
    starts = np.where(is_ring, no_end[chain_comps], start[chain_comps])
    root = n
    gi = np.concatenate([ci, np.full(starts.size, root)])
    gj = np.concatenate([cj, starts])
    graph = coo_matrix((np.ones(gi.size), (gi, gj)), shape=(n + 1, n + 1)).tocsr()
    order = depth_first_order(graph, root, directed=False, return_predecessors=False)
    rank = np.full(n + 1, -1, dtype=np.int64)
    rank[order] = np.arange(order.size)
    ordered = chain_nodes[np.lexsort((rank[chain_nodes], comp[chain_nodes]))]
    ordered_comp = comp[ordered]
    bounds = np.flatnonzero(np.diff(ordered_comp)) + 1
    chains = np.split(ordered, bounds) if ordered.size else []
    ring_of = dict(zip(chain_comps.tolist(), is_ring.tolist(), strict=True))

    # junction clusters: centroid and the pixel nearest to it
    jnodes = np.flatnonzero(junction)
    centroid: dict[int, tuple[float, float, int]] = {}
    if jnodes.size:
        jc = comp[jnodes]
        labels, inverse = np.unique(jc, return_inverse=True)
        cnt = np.bincount(inverse)
        mr = np.bincount(inverse, weights=r[jnodes]) / cnt
        mc = np.bincount(inverse, weights=c[jnodes]) / cnt
        dist = (r[jnodes] - mr[inverse]) ** 2 + (c[jnodes] - mc[inverse]) ** 2
        best = np.full(labels.size, -1, dtype=np.int64)
        sort = np.lexsort((dist, inverse))
        first = np.ones(sort.size, dtype=bool)
        first[1:] = inverse[sort][1:] != inverse[sort][:-1]
        best[inverse[sort][first]] = jnodes[sort][first]
        for k, lab in enumerate(labels.tolist()):
            centroid[lab] = (float(mc[k]), float(mr[k]), int(best[k]))

    # which clusters each chain end touches
    link = junction[ei] != junction[ej]
    li = np.where(junction[ei[link]], ej[link], ei[link])  # chain node
    lj = np.where(junction[ei[link]], ei[link], ej[link])  # junction node
    touches: dict[int, list[int]] = {}
    for a, b in sorted(set(zip(li.tolist(), comp[lj].tolist(), strict=True))):
        touches.setdefault(a, []).append(b)

    pts: list[NDArray[np.float64]] = []
    pix: list[NDArray[np.int64]] = []
    kinds: list[NDArray[np.int8]] = []
    ring: list[bool] = []
    used: set[int] = set()

    def junction_vertex(cluster: int) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int8]]:
        used.add(cluster)
        x, y, p = centroid[cluster]
        return np.array([[x, y]]), np.array([[r[p], c[p]]]), np.array([VERTEX_JUNCTION], np.int8)

    for chain in chains:
        p_xy = np.column_stack([c[chain], r[chain]]).astype(np.float64)
        p_rc = np.column_stack([r[chain], c[chain]])
        kind = np.full(chain.size, VERTEX_CHAIN, dtype=np.int8)
        if ring_of[int(comp[chain[0]])]:
            pts.append(np.vstack([p_xy, p_xy[:1]]))
            pix.append(np.vstack([p_rc, p_rc[:1]]))
            kinds.append(np.append(kind, kind[:1]))
            ring.append(True)
            continue
        head = list(touches.get(int(chain[0]), []))
        tail = list(touches.get(int(chain[-1]), []))
        if chain.size == 1 and len(head) >= 2:
            head, tail = head[:1], head[1:2]
        elif chain.size == 1:
            tail = []
        parts_xy, parts_rc, parts_kind = [p_xy], [p_rc], [kind]
        if not head:
            kind[0] = VERTEX_END
        else:
            jx, jr, jk = junction_vertex(head[0])
            parts_xy.insert(0, jx)
            parts_rc.insert(0, jr)
            parts_kind.insert(0, jk)
        if not tail:
            kind[-1] = VERTEX_END
        else:
            jx, jr, jk = junction_vertex(tail[0])
            parts_xy.append(jx)
            parts_rc.append(jr)
            parts_kind.append(jk)
        xy, rc, kk = np.vstack(parts_xy), np.vstack(parts_rc), np.concatenate(parts_kind)
        if xy.shape[0] == 1:  # an isolated pixel: a point obstacle
            xy, rc, kk = np.vstack([xy, xy]), np.vstack([rc, rc]), np.concatenate([kk, kk])
        pts.append(xy)
        pix.append(rc)
        kinds.append(kk)
        ring.append(False)
    for cluster in sorted(set(centroid) - used):  # junction blobs with nothing attached
        jx, jr, jk = junction_vertex(cluster)
        pts.append(np.vstack([jx, jx]))
        pix.append(np.vstack([jr, jr]))
        kinds.append(np.concatenate([jk, jk]))
        ring.append(False)
    counts = np.array([p.shape[0] for p in pts], dtype=np.int64)
    return TracedSkeleton(
        points=np.vstack(pts),
        pixels=np.vstack(pix).astype(np.int64),
        kind=np.concatenate(kinds),
        offsets=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
        ring=np.array(ring, dtype=bool),
    )
