"""A tiled 2D evidence grid with exponential decay, in world (local ENU) coordinates.

Cells are `cell_size_m` squares indexed by (ix, iy) = floor((x, y) / cell_size_m). They are
stored in square tiles of `tile_cells` × `tile_cells` that exist only where returns have landed.
Each cell keeps
  - evidence (float32): +hit_evidence per scan with ≥ 1 return in the cell, saturating at
    max_evidence, halving every half_life_s (applied lazily per tile, exact for any time step);
  - hits (uint32): lidar returns counted in the cell since it was last cleared;
  - first_ns / last_ns (int64): stamps of the first and last scan that hit it;
  - view_x / view_y (float32): sum of the unit sensor→return directions of its hits (how
    one-sided the views were: |sum| / hits is 1 when seen from one direction only);
  - range_sum (float32): sum of the horizontal sensor→return distances of its hits (their mean
    range sets how far pose errors scatter them: perception.faces);
  - lo_x / hi_x / lo_y / hi_y (float32): the bounding box of its returns, as offsets in metres
    from the cell's lower-left corner (in [0, cell_size_m]); used to place the outline inside
    boundary cells at the returns instead of at the cell edge (sub-cell edge placement);
  - z_top (float32): the highest return above the waterline (m); a ray that later crosses the
    cell's column between the water and z_top without a return is evidence against it (misses);
  - support (float32, (8, 2) per cell): for each of 8 directions at 45° steps the return that
    lies farthest in that direction (offsets from the cell corner): the convex hull of these
    is the hull of the cell's returns to within a few mm for the straight faces seen here.
`add_misses` subtracts miss_evidence from cells that rays crossed without a return (free-space
evidence, perception.freespace): evidence is a clamped log-odds, hits +hit_evidence, misses
−miss_evidence, in [0, max_evidence] (free space is the default and is not stored); a cell whose
evidence reaches 0 is cleared.
`prune` clears decayed cells and frees empty tiles and tiles beyond keep_radius_m of the vessel,
so memory depends on the area around the vessel, never on the log length. The tiles' cells are
stored in pooled arrays, one slot per tile (EvidenceGrid), so that a scan's update is a few
gathers/scatters over all its cells rather than a dozen per tile.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from perception.params import PerceptionParams

_OFF = np.int64(1 << 31)
N_SUPPORT = 8
SUPPORT_DIRS = np.stack(
    [np.cos(np.arange(N_SUPPORT) * np.pi / 4), np.sin(np.arange(N_SUPPORT) * np.pi / 4)], axis=1
)
"""(8, 2) unit directions of the per-cell support points (0°, 45°, …, 315°)."""


# Float32 per-cell channels of the pooled record array (EvidenceGrid._rec), one cell's values
# side by side so that a scan reads and writes each touched cell's record in one gather/scatter.
_VX, _VY, _RS, _LO_X, _LO_Y, _HI_X, _HI_Y, _ZT, _SUP = range(9)
_N_REC = _SUP + 2 * N_SUPPORT
"""view_x, view_y, range_sum, lo_x, lo_y, hi_x, hi_y, z_top, then support[d, j] at _SUP + 2d + j."""


_NEAR_CACHE = 8
"""live_cells_near results kept (one per set of nearby tiles: a few sensors, a few positions)."""


class _Tile:
    """One tile: a slot in its grid's pooled arrays (EvidenceGrid._ev/_hits/_ns/_rec). The
    per-field attributes are views into the pool (read them afresh: the pool can be
    reallocated when it grows or shrinks)."""

    __slots__ = ("grid", "slot", "stamp_ns", "live")

    def __init__(self, grid: EvidenceGrid, slot: int, stamp_ns: int):
        self.grid = grid
        self.slot = slot
        self.stamp_ns = stamp_ns
        self.live: NDArray[np.intp] | None = None
        """Cached pool indices (EvidenceGrid._ev_f) of the cells with evidence > 0, in cell
        order (None: changed since)."""

    def _rec(self, c: int) -> NDArray[np.float32]:
        return self.grid._rec[self.slot, :, :, c]

    evidence = property(lambda self: self.grid._ev[self.slot])
    hits = property(lambda self: self.grid._hits[self.slot])
    first_ns = property(lambda self: self.grid._ns[self.slot, :, :, 0])
    last_ns = property(lambda self: self.grid._ns[self.slot, :, :, 1])
    view_x = property(lambda self: self._rec(_VX))
    view_y = property(lambda self: self._rec(_VY))
    range_sum = property(lambda self: self._rec(_RS))
    lo_x = property(lambda self: self._rec(_LO_X))
    hi_x = property(lambda self: self._rec(_HI_X))
    lo_y = property(lambda self: self._rec(_LO_Y))
    hi_y = property(lambda self: self._rec(_HI_Y))
    z_top = property(lambda self: self._rec(_ZT))

    @property
    def support(self) -> NDArray[np.float32]:
        """(8, 2, n, n) view."""
        n = self.grid.n
        return self.grid._rec[self.slot, :, :, _SUP:].reshape(n, n, N_SUPPORT, 2).transpose(2, 3, 0, 1)

    @property
    def nbytes(self) -> int:
        return self.grid._tile_bytes


@dataclass(frozen=True)
class OccupiedCells:
    """Occupied cells at one time: global indices and their per-cell records (all shape (K,))."""

    ix: NDArray[np.int64]
    iy: NDArray[np.int64]
    evidence: NDArray[np.float32]
    hits: NDArray[np.uint32]
    first_ns: NDArray[np.int64]
    last_ns: NDArray[np.int64]
    view_x: NDArray[np.float32]
    view_y: NDArray[np.float32]
    range_sum: NDArray[np.float32]
    lo_x: NDArray[np.float32]
    hi_x: NDArray[np.float32]
    lo_y: NDArray[np.float32]
    hi_y: NDArray[np.float32]
    support: NDArray[np.float32]
    """(K, 8, 2) support points (offsets from each cell's corner, see the module docstring)."""

    def __len__(self) -> int:
        return int(self.ix.shape[0])

    def subset(self, mask: NDArray[np.bool_]) -> OccupiedCells:
        return OccupiedCells(
            self.ix[mask], self.iy[mask], self.evidence[mask], self.hits[mask],
            self.first_ns[mask], self.last_ns[mask], self.view_x[mask], self.view_y[mask],
            self.range_sum[mask], self.lo_x[mask], self.hi_x[mask], self.lo_y[mask], self.hi_y[mask],
            self.support[mask],
        )


def cell_keys(ix: NDArray[np.int64], iy: NDArray[np.int64]) -> NDArray[np.uint64]:
    """One uint64 key per cell (ix, iy), both in ±2^31 cells."""
    return ((ix + _OFF).astype(np.uint64) << np.uint64(32)) | (iy + _OFF).astype(np.uint64)


def split_keys(keys: NDArray[np.uint64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    ix = (keys >> np.uint64(32)).astype(np.int64) - _OFF
    iy = (keys & np.uint64(0xFFFFFFFF)).astype(np.int64) - _OFF
    return ix, iy


def _clear(tile: _Tile, where: Any) -> None:
    """Reset the cells `where` (a mask or an index tuple) of a tile to no evidence."""
    tile.live = None
    tile.evidence[where] = 0.0
    tile.hits[where] = 0
    tile.first_ns[where] = 0
    tile.last_ns[where] = 0
    tile.view_x[where] = 0.0
    tile.view_y[where] = 0.0
    tile.range_sum[where] = 0.0
    tile.z_top[where] = 0.0


class EvidenceGrid:
    """Decaying hit-evidence grid (see module docstring). Not thread-safe.

    The tiles' cells live in pooled arrays (one slot per tile: evidence, hits, first/last
    stamps, and a float32 record of the other per-cell values) so that a scan updates all its
    cells in one gather/scatter per array instead of a dozen per tile. The pool grows by
    doubling and is compacted when prune() leaves it mostly empty, so its size follows the
    number of tiles (never the log length)."""

    def __init__(self, params: PerceptionParams):
        self.params = params
        self.cell_m = float(params.cell_size_m)
        self.n = int(params.tile_cells)
        self.tiles: dict[tuple[int, int], _Tile] = {}
        self._decay_per_ns = np.log(2.0) / (params.half_life_s * 1e9)
        # Evidence below this is cleared at prune time: a single hit decayed for 4 half-lives.
        self._clear_below = np.float32(params.hit_evidence / 16.0)
        n2 = self.n * self.n
        self._tile_bytes = n2 * (4 + 4 + 2 * 8 + 4 * _N_REC)
        """Bytes of one tile's cells (as many as separate per-field arrays would take)."""
        self._gain = np.float32(params.hit_evidence)
        self._cap_ev = np.float32(params.max_evidence)
        self._miss = np.float32(params.miss_evidence)
        self._slot_tile: list[_Tile | None] = []
        self._free: list[int] = []
        n = self.n
        self._ev = np.zeros((0, n, n), np.float32)
        self._hits = np.zeros((0, n, n), np.uint32)
        self._ns = np.zeros((0, n, n, 2), np.int64)
        self._rec = np.zeros((0, n, n, _N_REC), np.float32)
        self._near_cells: dict[tuple[tuple[int, int], ...], tuple[tuple[NDArray[np.intp], ...], tuple[NDArray[Any], ...]]] = {}
        """live_cells_near's last few results by tile set, valid while each tile's live array
        is the same object (at most _NEAR_CACHE entries)."""
        self._near_index: tuple[list[tuple[tuple[int, int], _Tile]], NDArray[np.float64]] | None = None
        """The tiles in dict order and their centres (None: tiles added or dropped since)."""
        self._realloc(0)

    # -- the pool -------------------------------------------------------------------------------
    def _realloc(self, cap: int) -> None:
        """New pool arrays of `cap` slots holding the current tiles in slots 0, 1, … (dict order).
        Only prune() may call this: it moves tiles to other slots."""
        n = self.n
        ev = np.zeros((cap, n, n), np.float32)
        hits = np.zeros((cap, n, n), np.uint32)
        ns = np.zeros((cap, n, n, 2), np.int64)
        rec = np.zeros((cap, n, n, _N_REC), np.float32)
        slot_tile: list[_Tile | None] = [None] * cap
        self._centre_x = np.zeros((cap, n))
        self._centre_y = np.zeros((cap, n))
        for i, (key, tile) in enumerate(self.tiles.items()):
            s = tile.slot
            ev[i], hits[i], ns[i], rec[i] = self._ev[s], self._hits[s], self._ns[s], self._rec[s]
            tile.slot = i
            tile.live = None  # its cached flat indices moved
            slot_tile[i] = tile
            self._set_centres(i, key)
        self._set_pool(ev, hits, ns, rec)
        self._slot_tile = slot_tile
        self._free = list(range(cap - 1, len(self.tiles) - 1, -1))

    def _grow(self) -> None:
        """Twice the slots; every tile keeps its slot (so slots taken earlier in a scan, and
        the cached pool indices, stay valid)."""
        old = len(self._slot_tile)
        cap = max(4, 2 * old)
        n = self.n

        def bigger(a: NDArray[Any]) -> NDArray[Any]:
            b = np.zeros((cap, *a.shape[1:]), a.dtype)
            b[:old] = a
            return b

        self._centre_x, self._centre_y = bigger(self._centre_x), bigger(self._centre_y)
        self._set_pool(bigger(self._ev), bigger(self._hits), bigger(self._ns), bigger(self._rec))
        assert self._ev.shape == (cap, n, n)
        self._slot_tile += [None] * (cap - old)
        self._free = list(range(cap - 1, old - 1, -1)) + self._free

    def _set_pool(self, ev: NDArray[np.float32], hits: NDArray[np.uint32], ns: NDArray[np.int64],
                  rec: NDArray[np.float32]) -> None:
        self._ev, self._hits, self._ns, self._rec = ev, hits, ns, rec
        self._ev_f = ev.reshape(-1)
        self._hits_f = hits.reshape(-1)
        self._ns_f = ns.reshape(-1, 2)
        self._rec_f = rec.reshape(-1, _N_REC)

    def _set_centres(self, slot: int, key: tuple[int, int]) -> None:
        """Cell-centre coordinates of a slot's rows (x) and columns (y)."""
        lx = np.arange(self.n)
        self._centre_x[slot] = (lx + key[0] * self.n + 0.5) * self.cell_m
        self._centre_y[slot] = (lx + key[1] * self.n + 0.5) * self.cell_m

    def _new_tile(self, key: tuple[int, int], stamp_ns: int) -> _Tile:
        if not self._free:
            self._grow()
        s = self._free.pop()
        self._ev[s] = 0.0
        self._hits[s] = 0
        self._ns[s] = 0
        self._rec[s] = 0.0
        self._set_centres(s, key)
        tile = self.tiles[key] = _Tile(self, s, stamp_ns)
        self._near_index = None
        self._slot_tile[s] = tile
        return tile

    def _drop_tile(self, key: tuple[int, int]) -> None:
        tile = self.tiles.pop(key)
        self._near_index = None
        self._slot_tile[tile.slot] = None
        self._free.append(tile.slot)

    # -- bookkeeping ------------------------------------------------------------------------
    @property
    def nbytes(self) -> int:
        return len(self.tiles) * self._tile_bytes

    def __len__(self) -> int:
        return len(self.tiles)

    def _decay(self, tile: _Tile, stamp_ns: int) -> None:
        dt = stamp_ns - tile.stamp_ns
        if dt <= 0:
            return
        f = np.float32(np.exp(-self._decay_per_ns * dt))
        self._ev[tile.slot] *= f
        tile.stamp_ns = stamp_ns
        if not f > 0.5:  # a float32 > 0 times f > 1/2 stays > 0: below that a cell may underflow
            tile.live = None

    # -- updates --------------------------------------------------------------------------------
    def add_points(
        self,
        xy: NDArray[np.float64],
        stamp_ns: int,
        *,
        view_xy: NDArray[np.float64] | None = None,
        range_m: NDArray[np.float64] | None = None,
        height_m: NDArray[np.float64] | None = None,
    ) -> int:
        """Add one scan's world points (M, 2) and optionally their unit horizontal view
        directions (M, 2), horizontal sensor→return distances (M,) and heights above the
        waterline (M,). Returns the number of distinct cells hit."""
        m = xy.shape[0]
        if m == 0:
            return 0
        cell = self.cell_m
        ixy = np.floor(xy / cell).astype(np.int64)
        # Points grouped by cell (cells in key order, each cell's points in input order).
        porder = np.argsort(cell_keys(ixy[:, 0], ixy[:, 1]), kind="stable")
        ixy = ixy[porder]
        starts = np.empty(m, bool)
        starts[0] = True
        np.any(ixy[1:] != ixy[:-1], axis=1, out=starts[1:])
        pstart = np.flatnonzero(starts)
        k = pstart.shape[0]
        cell_of = np.cumsum(starts) - 1
        counts = np.bincount(cell_of, minlength=k)
        ix, iy = ixy[pstart, 0], ixy[pstart, 1]
        # Per-cell bounding box of this scan's returns (offsets from the cell corner).
        offs = xy[porder] - ixy * cell
        blo = np.minimum.reduceat(offs, pstart, axis=0).astype(np.float32)
        bhi = np.maximum.reduceat(offs, pstart, axis=0).astype(np.float32)
        np.clip(blo, 0.0, cell, out=blo)
        np.clip(bhi, 0.0, cell, out=bhi)
        # Support points: per cell and direction the (last) return of largest projection.
        proj = offs @ SUPPORT_DIRS.T  # (M, 8)
        pmax = np.maximum.reduceat(proj, pstart, axis=0)  # (K, 8)
        idx = np.where(proj == pmax[cell_of], np.arange(m)[:, None], -1)
        arg = np.maximum.reduceat(idx, pstart, axis=0)  # (K, 8) row into offs
        bsup = np.clip(offs[arg], 0.0, cell).astype(np.float32)  # (K, 8, 2)
        # The tiles touched (created in key order), decayed to this scan.
        n = self.n
        tx, ty = ix // n, iy // n
        pairs = list(zip(tx.tolist(), ty.tolist(), strict=True))
        tkeys = sorted(set(pairs))
        slot_of: dict[tuple[int, int], int] = {}
        for key in tkeys:
            tile = self.tiles.get(key)
            if tile is None:
                tile = self._new_tile(key, stamp_ns)
            self._decay(tile, stamp_ns)
            slot_of[key] = tile.slot
        n2 = n * n
        if len(tkeys) == 1:
            base: Any = slot_of[tkeys[0]] * n2
        else:
            base = np.array([slot_of[key] for key in pairs], np.int64) * n2
        flat = base + (ix - tx * n) * n + (iy - ty * n)
        # Evidence, counts and stamps.
        ev_f, hits_f = self._ev_f, self._hits_f
        hits = hits_f[flat]
        fresh = hits == 0
        ev_old = ev_f[flat]
        ev_new = np.minimum(ev_old + self._gain, self._cap_ev)
        ev_f[flat] = ev_new
        if ((ev_old == 0) != (ev_new == 0)).any():  # the set of live cells changed
            for key in tkeys:
                self.tiles[key].live = None
        hits_f[flat] = hits + counts.astype(np.uint32)
        ns = self._ns_f[flat]
        ns[fresh, 0] = stamp_ns
        np.maximum(ns[:, 1], stamp_ns, out=ns[:, 1])
        self._ns_f[flat] = ns
        # The float32 record: sums, bounding box, top, support points.
        rec = self._rec_f[flat]
        if view_xy is not None:
            rec[:, _VX] += np.bincount(cell_of, weights=view_xy[porder, 0], minlength=k).astype(np.float32)
            rec[:, _VY] += np.bincount(cell_of, weights=view_xy[porder, 1], minlength=k).astype(np.float32)
        if range_m is not None:
            rec[:, _RS] += np.bincount(cell_of, weights=range_m[porder], minlength=k).astype(np.float32)
        fr = fresh[:, None]
        rec[:, _LO_X:_HI_X] = np.where(fr, blo, np.minimum(rec[:, _LO_X:_HI_X], blo))
        rec[:, _HI_X:_ZT] = np.where(fr, bhi, np.maximum(rec[:, _HI_X:_ZT], bhi))
        if height_m is not None:
            zt = np.maximum.reduceat(height_m[porder], pstart).astype(np.float32)
            rec[:, _ZT] = np.where(fresh, zt, np.maximum(rec[:, _ZT], zt))
        old = rec[:, _SUP:].reshape(k, N_SUPPORT, 2)
        better = fr | (
            np.einsum("kdj,dj->kd", bsup, SUPPORT_DIRS) > np.einsum("kdj,dj->kd", old, SUPPORT_DIRS)
        )
        rec[:, _SUP:] = np.where(better[:, :, None], bsup, old).reshape(k, 2 * N_SUPPORT)
        self._rec_f[flat] = rec
        return int(k)

    def _live_cache(self, tile: _Tile) -> NDArray[np.intp]:
        """tile.live, recomputed when stale."""
        if tile.live is None:
            tile.live = np.flatnonzero(self._ev[tile.slot]) + tile.slot * self.n * self.n  # evidence ≥ 0
        return tile.live

    def _tiles_near(self, x: float, y: float, radius_m: float) -> list[tuple[tuple[int, int], _Tile]]:
        """(key, tile) of the tiles whose centre is within radius_m + half a tile diagonal."""
        if self._near_index is None:
            items = list(self.tiles.items())
            keys = np.array([k for k, _ in items], np.float64).reshape(-1, 2)
            self._near_index = (items, (keys + 0.5) * (self.n * self.cell_m))
        items, centres = self._near_index
        if not items:
            return []
        reach = radius_m + self.n * self.cell_m * np.sqrt(0.5)
        far = np.hypot(centres[:, 0] - x, centres[:, 1] - y) > reach
        return [it for it, f in zip(items, far.tolist(), strict=True) if not f]

    def live_near(
        self, x: float, y: float, radius_m: float
    ) -> list[tuple[_Tile, NDArray[np.intp], NDArray[np.intp], NDArray[np.float64], NDArray[np.float64]]]:
        """Per tile within radius_m of (x, y): (tile, lx, ly, cell-centre x, cell-centre y) of
        its cells with evidence > 0."""
        out = []
        n = self.n
        for _, tile in self._tiles_near(x, y, radius_m):
            flat = self._live_cache(tile)
            if flat.size:
                lx, ly = np.divmod(flat - tile.slot * n * n, n)
                out.append((tile, lx, ly, self._centre_x[tile.slot, lx], self._centre_y[tile.slot, ly]))
        return out

    def live_cells_near(
        self, x: float, y: float, radius_m: float
    ) -> tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.float64], NDArray[np.float32]] | None:
        """The cells of live_near in the same order, all tiles together: (pool index for
        add_misses_at, cell-centre x, cell-centre y, z_top); None when there are none."""
        near = self._tiles_near(x, y, radius_m)
        lives = tuple(t.live if t.live is not None else self._live_cache(t) for _, t in near)
        key = tuple(k for k, _ in near)
        hit = self._near_cells.get(key)
        if hit is not None and len(hit[0]) == len(lives) and all(
            a is b for a, b in zip(hit[0], lives, strict=True)
        ):
            flat, cx, cy = hit[1]
        else:
            if not lives:
                return None
            flat = np.concatenate(lives) if len(lives) > 1 else lives[0]
            n = self.n
            row = flat // n  # slot * n + lx
            col = row - row % n + flat % n  # slot * n + ly
            cx, cy = self._centre_x.reshape(-1)[row], self._centre_y.reshape(-1)[col]
            if len(self._near_cells) >= _NEAR_CACHE:
                self._near_cells.pop(next(iter(self._near_cells)))
            self._near_cells[key] = (lives, (flat, cx, cy))
        if flat.size == 0:
            return None
        return flat, cx, cy, self._rec_f[flat, _ZT]

    def add_misses(self, tile: _Tile, lx: NDArray[np.intp], ly: NDArray[np.intp]) -> None:
        """One scan's miss evidence on the cells (lx, ly) of `tile` (see the module docstring)."""
        if lx.size == 0:
            return
        self.add_misses_at((lx * self.n + ly) + tile.slot * self.n * self.n)

    def add_misses_at(self, flat: NDArray[np.intp]) -> None:
        """add_misses on cells given by pool index (live_cells_near), of any tiles."""
        if flat.size == 0:
            return
        ev = self._ev_f[flat] - self._miss
        self._ev_f[flat] = np.maximum(ev, 0.0)
        gone = ev <= 0
        if gone.any():
            g = flat[gone]
            self._ev_f[g] = 0.0
            self._hits_f[g] = 0
            self._ns_f[g] = 0
            self._rec_f[g, _VX:_LO_X] = 0.0
            self._rec_f[g, _ZT] = 0.0
            n2 = self.n * self.n
            for s in np.unique(g // n2).tolist():
                tile = self._slot_tile[s]
                assert tile is not None
                tile.live = None

    def prune(self, stamp_ns: int, vessel_xy: tuple[float, float] | None) -> None:
        """Decay every tile to stamp_ns, clear decayed cells, free empty and distant tiles."""
        tile_m = self.n * self.cell_m
        half_diag = tile_m * np.sqrt(0.5)
        drop = []
        for key, tile in self.tiles.items():
            if vessel_xy is not None:
                cx = (key[0] + 0.5) * tile_m
                cy = (key[1] + 0.5) * tile_m
                if np.hypot(cx - vessel_xy[0], cy - vessel_xy[1]) - half_diag > self.params.keep_radius_m:
                    drop.append(key)
                    continue
            self._decay(tile, stamp_ns)
            gone = tile.evidence < self._clear_below
            if gone.all():
                drop.append(key)
                continue
            _clear(tile, gone)
        for key in drop:
            self._drop_tile(key)
        cap = len(self._slot_tile)
        if cap > 16 and 4 * len(self.tiles) < cap:
            self._realloc(cap // 2)

    def live(self, stamp_ns: int | None = None) -> OccupiedCells:
        """Every cell whose evidence has not decayed below the clearing level."""
        return self.occupied(stamp_ns, min_evidence=float(self._clear_below))

    # -- queries ----------------------------------------------------------------------------------
    def occupied(
        self, stamp_ns: int | None = None, *, min_evidence: float | None = None
    ) -> OccupiedCells:
        """Cells with evidence ≥ min_evidence (default occupied_evidence) at stamp_ns (decayed
        to it), in key order. A query changes nothing: the grid decays only as scans and
        prune() reach it, so a map does not depend on how often maps were taken before it
        (float32 decay in two steps rounds differently from one)."""
        thr = np.float32(self.params.occupied_evidence if min_evidence is None else min_evidence)
        n = self.n
        ixs, iys, evs, flats = [], [], [], []
        for key in sorted(self.tiles):
            tile = self.tiles[key]
            ev = self._ev[tile.slot].reshape(-1)
            if stamp_ns is not None and stamp_ns > tile.stamp_ns:
                ev = ev * np.float32(np.exp(-self._decay_per_ns * (stamp_ns - tile.stamp_ns)))
            cells = np.flatnonzero(ev >= thr)
            if cells.size == 0:
                continue
            lx, ly = np.divmod(cells, n)
            ixs.append(lx.astype(np.int64) + key[0] * n)
            iys.append(ly.astype(np.int64) + key[1] * n)
            evs.append(ev[cells])
            flats.append(cells + tile.slot * n * n)
        if not flats:
            e = np.zeros(0, np.int64)
            f = np.zeros(0, np.float32)
            sup = np.zeros((0, N_SUPPORT, 2), np.float32)
            return OccupiedCells(e, e, f, np.zeros(0, np.uint32), e, e, f, f, f, f, f, f, f, sup)
        flat = np.concatenate(flats)
        ns = self._ns_f[flat]
        rec = self._rec_f[flat]

        def col(c: int) -> NDArray[np.float32]:
            return np.ascontiguousarray(rec[:, c])

        return OccupiedCells(
            np.concatenate(ixs), np.concatenate(iys), np.concatenate(evs), self._hits_f[flat],
            np.ascontiguousarray(ns[:, 0]), np.ascontiguousarray(ns[:, 1]),
            col(_VX), col(_VY), col(_RS), col(_LO_X), col(_HI_X), col(_LO_Y), col(_HI_Y),
            np.ascontiguousarray(rec[:, _SUP:].reshape(-1, N_SUPPORT, 2)),
        )
