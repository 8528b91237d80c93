"""A sparse, tiled Bayesian occupancy grid in the world frame (paper section V, DESIGN.md).

The world is cut into square tiles of ``tile_cells x tile_cells`` cells on the lattice of
:class:`~fencesctl.fusion.rasterise.Patch` (cell ``[0, 0]`` has its outer corner at the frame
origin, rows along +y, columns along +x). Tiles live in a dict keyed by
``(tile_row, tile_col)`` and are allocated the first time a reading observes one of their
cells, so memory follows the area seen, not the bounding box of the drive.

Each tile holds float32 log-odds (0 = prior ``P = 0.5``) per *visibility layer*, a bool
``observed`` mask (cells some reading reached) and, only when decay is enabled, the int64
stamp at which each cell was last observed. Decay is applied lazily: a cell's stored value is
relaxed for the time since its last observation when it is observed again, and when the grid
is read.

**Visibility layers** (what a sensor can see, nav2's per-source marking and clearing). The
grid keeps one log-odds layer per obstacle class (e.g. ``low``: kerbs below a LiDAR's plane,
``tall``: everything a LiDAR plane meets). A reading updates only the layers of the classes
its sensor sees (``sees``), its free space only if the sensor clears and its obstacles only
if it marks. The fused value of a cell is the largest layer value: obstacle evidence of any
class wins, so free space from a sensor that cannot see a class never erases that class's
obstacle evidence, and a cell is free only where every class was seen free (a LiDAR's free
space over a kerb that no ultrasonic lobe covered stays unknown, not free). With
``fusion.free_needs_every_class: false`` a cell without obstacle evidence takes the smallest
(most free) layer instead: the LiDAR's free space then reaches beyond the ultrasonic lobes,
over kerbs nobody could see. With one layer (every sensor sees the same classes) both rules are
the plain grid.

**Update order.** Each reading's patch is added and clamped in log order, one reading at a
time, as the Bayesian update defines it: clamping makes the result depend on the order, so
summing a batch of readings per tile before one clamp would change the grid wherever a cell
saturates (walls after two hits, floors after a few free readings). Speed comes from
computing the patches faster, not from reordering: :meth:`TiledGrid.fuse_many`
(:mod:`fencesctl.fusion.batch`) rasterises and adds a batch of sets in one compiled pass, set
after set in log order, and gives the grid of one :meth:`TiledGrid.fuse` per set. The
one deliberate exception: a sensor that ``explains_away`` (wide-beam echoes) has its obstacle
evidence held for ``fusion.explain_away_lag_s`` and fused after the readings of that time,
scaled by what they saw, and its free space beyond the first echo held for
``fusion.beyond_echo_lag_s`` and fused where the map confirms its rays
(:mod:`fencesctl.fusion.explain_away`); :meth:`TiledGrid.flush` fuses
what is still held before the grid is read for the final map.

**Repeated views.** Readings of one source from (almost) the same viewpoint repeat the same
geometry; fusing them all would treat thousands of copies of one observation as independent
evidence and drive a far, weakly observed region to certain free. A set whose viewpoint moved
less than ``fusion.repeat_view_distance_m`` and turned less than
``fusion.repeat_view_angle_deg`` since the last fused set of its source is counted and
skipped (Cartographer's motion filter makes the same choice for its range data).
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter, deque
from collections.abc import Collection, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fencesctl.core.errors import FencesValidationError
from fencesctl.core.fences import ContourClass, Fences
from fencesctl.core.grid import GridSpec
from fencesctl.core.memory import check_allocation
from fencesctl.fusion.batch import BATCH_SETS, FuseOptions, fuse_many
from fencesctl.fusion.explain_away import (
    Beyond,
    HeldEchoes,
    beyond_cleared,
    beyond_contours,
    explained,
    free_part,
    split_patch,
)
from fencesctl.fusion.logodds import clamp_bounds, decay_factor, expit, update
from fencesctl.fusion.params import FusionParams
from fencesctl.fusion.rasterise import Patch, rasterise


@dataclass(eq=False)
class Tile:
    """Storage of one tile: ``(tile_cells, tile_cells)`` arrays indexed ``[row, col]``.

    ``logodds`` is ``(layers, tile_cells, tile_cells)``: one plane per visibility layer.
    """

    logodds: NDArray[np.float32]
    observed: NDArray[np.bool_]
    last_seen_ns: NDArray[np.int64] | None

    @property
    def nbytes(self) -> int:
        """Bytes held by the tile's arrays."""
        extra = 0 if self.last_seen_ns is None else self.last_seen_ns.nbytes
        return int(self.logodds.nbytes + self.observed.nbytes + extra)


class TiledGrid:
    """Sparse world-frame occupancy grid fused from Fences sets (log-odds, Matthies & Elfes).

    Args:
        resolution_m: cell edge length, metres (> 0).
        tile_cells: tile edge length in cells (> 0).
        frame_id: frame of the grid; sets in another frame are rejected. Empty: the frame of
            the first set fused (with a non-empty frame) is adopted.
        params: fusion parameters (defaults if ``None``).
        layers: names of the visibility layers (obstacle classes; see the module doc);
            default one layer, ``("all",)``.

    Raises:
        FencesValidationError: on a bad resolution, tile size or layer list.
    """

    def __init__(
        self,
        resolution_m: float = 0.1,
        tile_cells: int = 256,
        frame_id: str = "",
        params: FusionParams | None = None,
        layers: Sequence[str] = ("all",),
    ) -> None:
        if not layers or len(set(layers)) != len(layers):
            msg = f"TiledGrid: layers must be distinct names, at least one, got {list(layers)!r}"
            raise FencesValidationError(msg)
        if not (math.isfinite(resolution_m) and resolution_m > 0):
            msg = f"TiledGrid: resolution_m must be finite and > 0, got {resolution_m!r}"
            raise FencesValidationError(msg)
        if not (isinstance(tile_cells, int) and tile_cells > 0):
            msg = f"TiledGrid: tile_cells must be a positive integer, got {tile_cells!r}"
            raise FencesValidationError(msg)
        self.resolution_m = float(resolution_m)
        self.tile_cells = tile_cells
        check_allocation(
            float(tile_cells) ** 2,
            self._bytes_per_cell(params),
            f"one grid tile of {tile_cells} x {tile_cells} cells",
            "lower grid.tile_cells",
        )
        self.frame_id = frame_id
        self.params = FusionParams() if params is None else params
        self.layers = tuple(layers)
        self._bounds = clamp_bounds(self.params)
        self._tiles: dict[tuple[int, int], Tile] = {}
        self.n_fused = 0
        """Number of sets fused so far (empty ones included)."""
        self.cells_updated_total = 0
        """Sum over all fuse calls of the cells each one updated."""
        self.last_stamp_ns: int | None = None
        """Latest ``stamp_ns`` fused so far."""
        self.repeat_views: Counter[str] = Counter()
        """Sets skipped per source because they repeat the previous view (see the module doc)."""
        self._last_view: dict[str, tuple[float, float, float]] = {}
        self._held: deque[HeldEchoes] = deque()
        self._held_beyond: deque[HeldEchoes] = deque()
        self.echoes_explained = 0
        """Readings whose obstacle evidence was fused explained away (see :mod:`fencesctl.fusion.explain_away`)."""
        self.beyond_cleared = 0
        """Readings whose free space beyond the first echo cleared some cells (same module)."""
        self._scratch: tuple[NDArray[Any], ...] | None = None
        self._pool: list[Tile] = []
        self._pool_index: dict[tuple[int, int], int] = {}
        self._pool_lo: NDArray[np.float32] | None = None
        self._planes_of: dict[tuple[str, ...] | None, tuple[int, ...]] = {}
        self._pool_obs: NDArray[np.bool_] | None = None

    # -- sizes -----------------------------------------------------------------------------

    @staticmethod
    def _bytes_per_cell(params: FusionParams | None) -> int:
        """Bytes of one tile cell: float32 log-odds, bool observed, int64 stamp with decay."""
        decay = params is not None and params.decay_half_life_s is not None
        return 4 + 1 + (8 if decay else 0)

    @property
    def n_tiles(self) -> int:
        """Number of allocated tiles."""
        return len(self._tiles)

    @property
    def nbytes(self) -> int:
        """Bytes held by all tile arrays."""
        return sum(tile.nbytes for tile in self._tiles.values())

    @property
    def tile_keys(self) -> list[tuple[int, int]]:
        """Sorted ``(tile_row, tile_col)`` of the allocated tiles."""
        return sorted(self._tiles)

    # -- fusion ----------------------------------------------------------------------------

    def _check_frame(self, fences: Fences) -> None:
        """Refuse a set in another frame than the grid's; the first set with a frame sets the grid's."""
        if fences.frame_id and self.frame_id and fences.frame_id != self.frame_id:
            msg = (
                f"TiledGrid.fuse: set from source {fences.source!r} (stamp_ns {fences.stamp_ns}) is in frame "
                f"{fences.frame_id!r}, the grid is in {self.frame_id!r}; transform it with Fences.transformed first"
            )
            raise FencesValidationError(msg)
        if not self.frame_id:
            self.frame_id = fences.frame_id

    def fuse(
        self,
        fences: Fences,
        *,
        sees: Collection[str] | None = None,
        clears: bool = True,
        marks: bool = True,
        explains_away: bool = False,
    ) -> int:
        """Rasterise one set (already in the grid's frame) and fuse it into the grid.

        Args:
            fences: the set, in the grid's frame.
            sees: layers (obstacle classes) the sensor can see; ``None``: every layer.
            clears: whether its free space is evidence (``False``: marking only).
            marks: whether its obstacles are evidence (``False``: clearing only).
            explains_away: hold the set's obstacle evidence for ``explain_away_lag_s`` and
                scale it by what other readings saw (:mod:`fencesctl.fusion.explain_away`).

        Returns:
            Number of cells the set updated now (0 for a skipped repeated view).

        Raises:
            FencesValidationError: if the set's frame differs from the grid's, or ``sees``
                names an unknown layer.
        """
        self._check_frame(fences)
        planes = self._planes(sees)
        self.flush(until_ns=fences.stamp_ns)
        if self._repeats_view(fences):
            self.repeat_views[fences.source] += 1
            return 0
        beyond = None
        if explains_away and marks and clears:
            fences, beyond = self._split_beyond(fences)
        patch = rasterise(fences, self.resolution_m, self.params)
        if patch is None:
            self._count(fences.stamp_ns, 0)
            return 0
        if explains_away and marks:
            patch, obstacle = split_patch(patch)
            if obstacle is not None:
                due = fences.stamp_ns + round(self.params.explain_away_lag_s * 1e9)
                self._held.append(HeldEchoes(due, fences.stamp_ns, obstacle, planes))
            if beyond is not None:
                due = fences.stamp_ns + round(self.params.beyond_echo_lag_s * 1e9)
                self._held_beyond.append(HeldEchoes(due, fences.stamp_ns, None, planes, beyond))
        return self.fuse_patch(patch, fences.stamp_ns, planes=planes, clears=clears, marks=marks)

    def _split_beyond(self, fences: Fences) -> tuple[Fences, Beyond | None]:
        """``(the set without its free space beyond the first echo, that free space held)``."""
        by = beyond_contours(fences)
        if not by.any() or fences.viewpoint is None:
            return fences, None
        vp = (float(fences.viewpoint[0]), float(fences.viewpoint[1]))
        arcs = fences.contour_class == ContourClass.OBSTACLE
        d = np.hypot(*(fences.coords - np.asarray(vp)).T)
        far = float(d[by[fences.vertex_contour]].max()) - float(np.max(fences.sigma_m, initial=0.0))
        ranges = np.full(fences.n_contours, np.inf)
        np.minimum.at(ranges, fences.vertex_contour, d)  # an arc's vertices all lie at its echo's range
        echoes = tuple(sorted(float(r) for r in ranges[arcs] if r < far - 1e-6))
        if not echoes:
            return fences.select(~by), None
        # where the map confirms a ray, the region is free as surely as the reading's own free
        # space: its existence is scaled up to the own free polygon's at the sensor
        apex = d <= 1e-6
        own = (
            apex & ~by[fences.vertex_contour] & (fences.contour_class[fences.vertex_contour] == ContourClass.FREE_SPACE)
        )
        low = apex & by[fences.vertex_contour]
        existence = fences.existence
        if own.any() and low.any() and float(existence[low].max()) > 0:
            scale = float(existence[own].max()) / float(existence[low].max())
            existence = np.where(by[fences.vertex_contour], np.minimum(existence * scale, 1.0), existence)
        region_set = dataclasses.replace(fences, existence=existence).select(by | arcs)
        # rasterised with the set's arcs, so that their bands stay out of it, then only its free part
        region = rasterise(region_set, self.resolution_m, self.params)
        part = None if region is None else free_part(region)
        return fences.select(~by), None if part is None else Beyond(part, vp, echoes)

    @property
    def n_held(self) -> int:
        """Readings whose obstacle evidence or free space beyond the first echo is held."""
        return len(self._held) + len(self._held_beyond)

    def flush(self, until_ns: int | None = None) -> int:
        """Fuse held evidence due at ``until_ns`` (``None``: all of it), in due order.

        Held evidence: the echo arcs of sensors that explain away, and their free space beyond
        the first echo (:mod:`fencesctl.fusion.explain_away`); on equal due times the free space
        goes first.

        Returns:
            Number of readings fused.
        """
        done = 0
        queues = (self._held_beyond, self._held)  # on equal due times the free space goes first
        while True:
            due = [q[0].due_ns if q else None for q in queues]
            ready = [d for d in due if d is not None and (until_ns is None or d <= until_ns)]
            if not ready:
                return done
            held = queues[due.index(min(ready))].popleft()
            if held.beyond is not None:
                belief = self._window_logodds(held.beyond.patch, held.planes)
                cleared = beyond_cleared(held.beyond, belief, self.params)
                if cleared is not None:
                    self.fuse_patch(cleared, held.stamp_ns, planes=held.planes, marks=False, counts=False)
                    self.beyond_cleared += 1
            if held.patch is not None:
                belief = self._window_logodds(held.patch, held.planes)
                patch = explained(held.patch, belief, self.params)
                self.fuse_patch(patch, held.stamp_ns, planes=held.planes, clears=False, counts=False)
                self.echoes_explained += 1
            done += 1

    def _window_logodds(self, patch: Patch, planes: Sequence[int]) -> NDArray[np.float32]:
        """Largest log-odds over ``planes`` on the patch's window (0 where no tile is allocated)."""
        rows, cols = patch.logodds.shape
        out = np.zeros((rows, cols), dtype=np.float32)
        index = list(planes)
        for tile_row, tile_col, src, dst in self._tile_windows(patch.row0, patch.col0, rows, cols):
            tile = self._tiles.get((tile_row, tile_col))
            if tile is not None:
                out[src] = tile.logodds[(slice(None), *dst)][index].max(axis=0)  # the window first, not whole planes
        return out

    def _tile_windows(
        self, row0: int, col0: int, rows: int, cols: int
    ) -> list[tuple[int, int, tuple[slice, slice], tuple[slice, slice]]]:
        """``(tile_row, tile_col, window slices, tile slices)`` of the tiles a lattice window spans."""
        t = self.tile_cells
        out = []
        for tile_row in range(row0 // t, (row0 + rows - 1) // t + 1):
            r_lo = max(row0, tile_row * t)
            r_hi = min(row0 + rows, (tile_row + 1) * t)
            for tile_col in range(col0 // t, (col0 + cols - 1) // t + 1):
                c_lo = max(col0, tile_col * t)
                c_hi = min(col0 + cols, (tile_col + 1) * t)
                src = (slice(r_lo - row0, r_hi - row0), slice(c_lo - col0, c_hi - col0))
                dst = (slice(r_lo - tile_row * t, r_hi - tile_row * t), slice(c_lo - tile_col * t, c_hi - tile_col * t))
                out.append((tile_row, tile_col, src, dst))
        return out

    def _planes(self, sees: Collection[str] | None) -> tuple[int, ...]:
        key = None if sees is None else tuple(sees)
        known = self._planes_of.get(key)  # asked once per set: a few sensors' answers, kept
        if known is not None:
            return known
        if sees is None:
            planes = tuple(range(len(self.layers)))
        else:
            unknown = sorted(set(sees) - set(self.layers))
            if unknown:
                msg = f"TiledGrid.fuse: layers {unknown} are not among the grid's layers {list(self.layers)}"
                raise FencesValidationError(msg)
            planes = tuple(i for i, name in enumerate(self.layers) if name in sees)
        self._planes_of[key] = planes
        return planes

    def _repeats_view(self, fences: Fences) -> bool:
        """Whether ``fences`` repeats the last fused view of its source (and remember it if not)."""
        view = fences.viewpoint
        if view is None:
            return False
        last = self._last_view.get(fences.source)
        if last is not None:
            moved = math.hypot(view[0] - last[0], view[1] - last[1])
            turned = abs(math.remainder(view[2] - last[2], 2.0 * math.pi))
            if moved < self.params.repeat_view_distance_m and turned < math.radians(self.params.repeat_view_angle_deg):
                return True
        self._last_view[fences.source] = view
        return False

    def fuse_patch(
        self,
        patch: Patch,
        stamp_ns: int,
        *,
        planes: Sequence[int] | None = None,
        clears: bool = True,
        marks: bool = True,
        counts: bool = True,
    ) -> int:
        """Fuse a patch already rasterised on this grid's lattice, splitting it across tiles.

        Args:
            patch: evidence from :func:`~fencesctl.fusion.rasterise.rasterise` with the same
                ``resolution_m``.
            stamp_ns: time of the reading, integer nanoseconds (used by decay).
            planes: indices of the layers to update (``None``: all).
            clears: apply the patch's free evidence (negative increments).
            marks: apply the patch's obstacle evidence (positive increments).
            counts: count the patch as a fused set (``False`` for held evidence of a set
                already counted).

        Returns:
            Number of cells the patch updated.

        Raises:
            FencesValidationError: if the patch resolution differs from the grid's.
        """
        if not math.isclose(patch.spec.resolution_m, self.resolution_m, rel_tol=1e-9):
            msg = f"TiledGrid.fuse_patch: patch resolution {patch.spec.resolution_m} m, grid {self.resolution_m} m"
            raise FencesValidationError(msg)
        rows, cols = patch.logodds.shape
        half_life = self.params.decay_half_life_s
        increments = patch.logodds
        if not clears:
            increments = np.maximum(increments, np.float32(0.0))
        if not marks:
            increments = np.minimum(increments, np.float32(0.0))
        layer_index = list(range(len(self.layers))) if planes is None else list(planes)
        for tile_row, tile_col, src, dst in self._tile_windows(patch.row0, patch.col0, rows, cols):
            seen = patch.observed[src]
            if not seen.any():
                continue
            tile = self._tile((tile_row, tile_col))
            if tile.last_seen_ns is not None:
                last = tile.last_seen_ns[dst]
                factor = decay_factor(stamp_ns - last[seen], half_life).astype(np.float32)
                for plane in tile.logodds:  # every layer ages with the cell, seen or not by this sensor
                    plane[dst][seen] *= factor
                last[seen] = np.maximum(last[seen], stamp_ns)
            for index in layer_index:
                update(tile.logodds[index][dst], increments[src], self._bounds)
            tile.observed[dst] |= seen
        cells = patch.cells_observed
        if counts:
            self._count(stamp_ns, cells)
        return cells

    def _count(self, stamp_ns: int, cells: int) -> None:
        self.n_fused += 1
        self.cells_updated_total += cells
        self.last_stamp_ns = stamp_ns if self.last_stamp_ns is None else max(self.last_stamp_ns, stamp_ns)

    def _tile(self, key: tuple[int, int]) -> Tile:
        tile = self._tiles.get(key)
        if tile is None:
            slot = self._pool_index.get(key)  # a batch may have made it already, untouched
            tile = self._new_tile() if slot is None else self._pool[slot]
            self._tiles[key] = tile
        return tile

    def _new_tile(self) -> Tile:
        shape = (self.tile_cells, self.tile_cells)
        last = np.zeros(shape, dtype=np.int64) if self.params.decay_half_life_s is not None else None
        return Tile(np.zeros((len(self.layers), *shape), dtype=np.float32), np.zeros(shape, dtype=bool), last)

    # -- batches (fencesctl.fusion.batch) ----------------------------------------------------

    def fuse_many(self, items: Iterable[tuple[Fences, FuseOptions]], batch_sets: int = BATCH_SETS) -> int:
        """Fuse ``(set, options)`` pairs in log order in compiled batches: the grid of one :meth:`fuse` per set.

        See :mod:`fencesctl.fusion.batch`. Returns the number of cells the sets updated.

        Raises:
            SetFuseError: as :meth:`fuse`, naming the bad set's source; the sets before it are fused.
        """
        return fuse_many(self, items, batch_sets)

    def _pool_slot(self, key: tuple[int, int]) -> int:
        """Index of the tile at ``key`` in the stacked arrays the batch kernel reaches (:meth:`_pool_arrays`).

        The pool is one ``(capacity, layers, t, t)`` float32 array and one ``(capacity, t, t)``
        bool array; a pool tile's :class:`Tile` holds views of its slot. Why stacked arrays and
        not a list of per-tile arrays: numba's typed lists compiled their methods in every
        process (about 1.5 s of start-up, not cached). A tile a batch only spans is made here
        but kept in the grid (:meth:`_keep_tiles`) only once a set observed one of its cells;
        until then its zero pages are never written, so they cost address space, not memory.
        """
        slot = self._pool_index.get(key)
        if slot is None:
            slot = len(self._pool)
            lo, obs = self._pool_room(slot + 1)
            old = self._tiles.get(key)  # made by the per-set path: its values move into the pool
            if old is not None:
                lo[slot] = old.logodds
                obs[slot] = old.observed
                old.logodds, old.observed = lo[slot], obs[slot]
                tile = old
            else:
                tile = Tile(lo[slot], obs[slot], None)
            self._pool.append(tile)
            self._pool_index[key] = slot
        return slot

    def _pool_room(self, slots: int) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
        """The pool's arrays with room for ``slots`` tiles, grown by doubling.

        On growth only the tiles kept in the grid are copied (the others are all zero, and
        copying them would write their pages) and every pool tile's views move to the new arrays.
        """
        if self._pool_lo is None or self._pool_obs is None or self._pool_lo.shape[0] < slots:
            capacity = max(16, slots, 0 if self._pool_lo is None else 2 * self._pool_lo.shape[0])
            t = self.tile_cells
            lo = np.zeros((capacity, len(self.layers), t, t), dtype=np.float32)
            obs = np.zeros((capacity, t, t), dtype=bool)
            for key, slot in self._pool_index.items():
                tile = self._pool[slot]
                if key in self._tiles:
                    lo[slot] = tile.logodds
                    obs[slot] = tile.observed
                tile.logodds, tile.observed = lo[slot], obs[slot]
            self._pool_lo, self._pool_obs = lo, obs
        return self._pool_lo, self._pool_obs

    def _pool_arrays(self) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
        """The pool's stacked log-odds and observed arrays (see :meth:`_pool_slot`)."""
        return self._pool_room(max(len(self._pool), 1))

    def _keep_tiles(self, keys: Sequence[tuple[int, int]]) -> None:
        """Keep the pool's tiles at ``keys`` (a batch observed cells of them) in the grid."""
        for key in keys:
            self._tiles.setdefault(key, self._pool[self._pool_index[key]])

    def _batch_scratch(self, cells: int) -> tuple[NDArray[Any], ...]:
        """Per-window scratch of the batch kernel, at least ``cells`` long, kept between batches.

        ``(certainty 0, band P 0.5, reached False, listed False, cell list, fan values)``: the
        kernel restores the first four at every cell it touches, so they are reused as they are.
        """
        if self._scratch is None or self._scratch[0].size < cells:
            n = max(cells, 1 << 16)
            self._scratch = (
                np.zeros(n),
                np.full(n, 0.5),
                np.zeros(n, dtype=bool),
                np.zeros(n, dtype=bool),
                np.zeros(n, dtype=np.intp),
                np.zeros(n),
            )
        return self._scratch

    # -- reading ---------------------------------------------------------------------------

    def bounds_m(self) -> tuple[float, float, float, float] | None:
        """``(x_min, x_max, y_min, y_max)`` outer edges of the observed cells, or ``None``."""
        box = self._observed_cell_box()
        if box is None:
            return None
        r_lo, r_hi, c_lo, c_hi = box
        res = self.resolution_m
        return (c_lo * res, (c_hi + 1) * res, r_lo * res, (r_hi + 1) * res)

    def _observed_cell_box(self) -> tuple[int, int, int, int] | None:
        """``(row_min, row_max, col_min, col_max)`` inclusive lattice indices of observed cells."""
        t = self.tile_cells
        lows: list[tuple[int, int]] = []
        highs: list[tuple[int, int]] = []
        for (tile_row, tile_col), tile in self._tiles.items():
            rows = np.flatnonzero(tile.observed.any(axis=1))
            cols = np.flatnonzero(tile.observed.any(axis=0))
            if rows.size == 0:
                continue
            lows.append((tile_row * t + int(rows[0]), tile_col * t + int(cols[0])))
            highs.append((tile_row * t + int(rows[-1]), tile_col * t + int(cols[-1])))
        if not lows:
            return None
        return (
            min(r for r, _ in lows),
            max(r for r, _ in highs),
            min(c for _, c in lows),
            max(c for _, c in highs),
        )

    def region_of_observed(self) -> GridSpec:
        """Lattice-aligned spec of the bounding box of the observed cells (0 x 0 if none)."""
        box = self._observed_cell_box()
        res = self.resolution_m
        if box is None:
            return GridSpec(0.0, 0.0, res, 0, 0, self.frame_id)
        r_lo, r_hi, c_lo, c_hi = box
        return GridSpec(c_lo * res, r_lo * res, res, r_hi - r_lo + 1, c_hi - c_lo + 1, self.frame_id)

    def to_dense(
        self, region: GridSpec | None = None, at_ns: int | None = None
    ) -> tuple[NDArray[np.float32], GridSpec, NDArray[np.bool_]]:
        """Copy the grid (or a window of it) into dense arrays.

        Args:
            region: window to read, aligned with the grid's lattice (same resolution, origin a
                multiple of it); ``None`` for the bounding box of the observed cells.
            at_ns: time at which to evaluate decay (default: the latest stamp fused); ignored
                without decay.

        Returns:
            ``(logodds, spec, observed)``: ``(rows, cols)`` float32 log-odds (0 where never
            observed), the window, and the bool mask of observed cells.

        Raises:
            FencesValidationError: if ``region`` is not aligned with the lattice.
        """
        spec = self.region_of_observed() if region is None else region
        # The dense copy, and extraction after it, hold about ten float32-sized arrays of it.
        check_allocation(
            float(spec.rows) * float(spec.cols),
            48,
            f"a dense grid of {spec.rows} x {spec.cols} cells",
            f"the area seen is too large for grid.resolution_m {self.resolution_m} m; choose a coarser one",
        )
        row0, col0 = self._lattice_offset(spec)
        logodds = np.zeros(spec.shape, dtype=np.float32)
        observed = np.zeros(spec.shape, dtype=bool)
        last = np.zeros(spec.shape, dtype=np.int64) if self.params.decay_half_life_s is not None else None
        t = self.tile_cells
        if spec.rows == 0 or spec.cols == 0:
            return logodds, spec, observed
        for tile_row in range(row0 // t, (row0 + spec.rows - 1) // t + 1):
            r_lo = max(row0, tile_row * t)
            r_hi = min(row0 + spec.rows, (tile_row + 1) * t)
            for tile_col in range(col0 // t, (col0 + spec.cols - 1) // t + 1):
                tile = self._tiles.get((tile_row, tile_col))
                if tile is None:
                    continue
                c_lo = max(col0, tile_col * t)
                c_hi = min(col0 + spec.cols, (tile_col + 1) * t)
                dst = (slice(r_lo - row0, r_hi - row0), slice(c_lo - col0, c_hi - col0))
                src = (slice(r_lo - tile_row * t, r_hi - tile_row * t), slice(c_lo - tile_col * t, c_hi - tile_col * t))
                logodds[dst] = combine_layers(
                    tile.logodds[(slice(None), *src)], every_class=self.params.free_needs_every_class
                )
                observed[dst] = tile.observed[src]
                if last is not None and tile.last_seen_ns is not None:
                    last[dst] = tile.last_seen_ns[src]
        if last is not None:
            when = self.last_stamp_ns if at_ns is None else at_ns
            if when is not None:
                logodds[observed] *= decay_factor(when - last[observed], self.params.decay_half_life_s).astype(
                    np.float32
                )
        return logodds, spec, observed

    def probability(
        self, region: GridSpec | None = None, at_ns: int | None = None
    ) -> tuple[NDArray[np.float32], GridSpec, NDArray[np.bool_]]:
        """Occupancy probability ``P(occ)``, float32, 0.5 where never observed; see :meth:`to_dense`."""
        logodds, spec, observed = self.to_dense(region, at_ns)
        return expit(logodds).astype(np.float32), spec, observed

    def _lattice_offset(self, spec: GridSpec) -> tuple[int, int]:
        res = self.resolution_m
        if not math.isclose(spec.resolution_m, res, rel_tol=1e-9):
            msg = f"TiledGrid: region resolution {spec.resolution_m} m differs from the grid's {res} m"
            raise FencesValidationError(msg)
        if spec.frame_id and self.frame_id and spec.frame_id != self.frame_id:
            msg = f"TiledGrid: region in frame {spec.frame_id!r}, the grid is in {self.frame_id!r}"
            raise FencesValidationError(msg)
        col0 = round(spec.origin_x_m / res)
        row0 = round(spec.origin_y_m / res)
        tolerance = 1e-6 * res
        if abs(col0 * res - spec.origin_x_m) > tolerance or abs(row0 * res - spec.origin_y_m) > tolerance:
            msg = (
                f"TiledGrid: region origin ({spec.origin_x_m}, {spec.origin_y_m}) m is not on the grid lattice "
                f"(multiples of {res} m)"
            )
            raise FencesValidationError(msg)
        return row0, col0


def combine_layers(layers: NDArray[np.float32], *, every_class: bool = True) -> NDArray[np.float32]:
    """Fused log-odds of ``(layers, ...)`` planes (see the module doc).

    ``every_class``: the largest layer (free only where every class is free); otherwise the
    largest where any layer is ``> 0`` and the smallest elsewhere. Obstacle evidence of any
    class wins either way (a kerb seen by ultrasound stays occupied under a LiDAR's free space).
    """
    if layers.shape[0] == 1:
        return np.array(layers[0], dtype=np.float32)
    high = layers.max(axis=0)
    if every_class:
        return np.asarray(high, dtype=np.float32)
    return np.asarray(np.where(high > 0, high, layers.min(axis=0)), dtype=np.float32)
