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
so memory depends on the area around the vessel, never on the log length.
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


class _Tile:
    __slots__ = (
        "evidence", "hits", "first_ns", "last_ns", "view_x", "view_y", "range_sum",
        "lo_x", "hi_x", "lo_y", "hi_y", "z_top", "support", "stamp_ns", "live",
    )

    def __init__(self, n: int, stamp_ns: int):
        self.evidence = np.zeros((n, n), np.float32)
        self.hits = np.zeros((n, n), np.uint32)
        self.first_ns = np.zeros((n, n), np.int64)
        self.last_ns = np.zeros((n, n), np.int64)
        self.view_x = np.zeros((n, n), np.float32)
        self.view_y = np.zeros((n, n), np.float32)
        self.range_sum = np.zeros((n, n), np.float32)
        self.lo_x = np.zeros((n, n), np.float32)
        self.hi_x = np.zeros((n, n), np.float32)
        self.lo_y = np.zeros((n, n), np.float32)
        self.hi_y = np.zeros((n, n), np.float32)
        self.z_top = np.zeros((n, n), np.float32)
        self.support = np.zeros((N_SUPPORT, 2, n, n), np.float32)
        self.stamp_ns = stamp_ns
        self.live: tuple[NDArray[np.intp], NDArray[np.intp]] | None = None
        """Cached indices of the cells with evidence > 0 (None: changed since)."""

    @property
    def nbytes(self) -> int:
        return sum(getattr(self, k).nbytes for k in self.__slots__[:-2])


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
    """Decaying hit-evidence grid (see module docstring). Not thread-safe."""

    def __init__(self, params: PerceptionParams):
        self.params = params
        self.cell_m = float(params.cell_size_m)
        self.n = int(params.tile_cells)
        self.tiles: dict[tuple[int, int], _Tile] = {}
        self._decay_per_ns = np.log(2.0) / (params.half_life_s * 1e9)
        # Evidence below this is cleared at prune time: a single hit decayed for 4 half-lives.
        self._clear_below = np.float32(params.hit_evidence / 16.0)

    # -- bookkeeping ------------------------------------------------------------------------
    @property
    def nbytes(self) -> int:
        return sum(t.nbytes for t in self.tiles.values())

    def __len__(self) -> int:
        return len(self.tiles)

    def _decay(self, tile: _Tile, stamp_ns: int) -> None:
        dt = stamp_ns - tile.stamp_ns
        if dt <= 0:
            return
        tile.evidence *= np.float32(np.exp(-self._decay_per_ns * dt))
        tile.stamp_ns = stamp_ns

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
        if xy.shape[0] == 0:
            return 0
        ixy = np.floor(xy / self.cell_m).astype(np.int64)
        keys, inv, counts = np.unique(
            cell_keys(ixy[:, 0], ixy[:, 1]), return_inverse=True, return_counts=True
        )
        if view_xy is not None:
            vx = np.bincount(inv, weights=view_xy[:, 0], minlength=keys.shape[0]).astype(np.float32)
            vy = np.bincount(inv, weights=view_xy[:, 1], minlength=keys.shape[0]).astype(np.float32)
        if range_m is not None:
            rs = np.bincount(inv, weights=range_m, minlength=keys.shape[0]).astype(np.float32)
        if height_m is not None:
            zt = np.full(keys.shape[0], -np.inf)
            np.maximum.at(zt, inv, height_m)
            zt = zt.astype(np.float32)
        ix, iy = split_keys(keys)
        # Per-cell bounding box of this scan's returns (offsets from the cell corner).
        off = xy - ixy * self.cell_m
        porder = np.argsort(inv, kind="stable")
        pstart = np.concatenate([[0], np.cumsum(counts)[:-1]])
        offs = off[porder]
        blo = np.minimum.reduceat(offs, pstart, axis=0).astype(np.float32)
        bhi = np.maximum.reduceat(offs, pstart, axis=0).astype(np.float32)
        np.clip(blo, 0.0, self.cell_m, out=blo)
        np.clip(bhi, 0.0, self.cell_m, out=bhi)
        # Support points: per cell and direction the (last) return of largest projection.
        proj = offs @ SUPPORT_DIRS.T  # (M, 8)
        pmax = np.maximum.reduceat(proj, pstart, axis=0)  # (K, 8)
        cell_of = inv[porder]
        idx = np.where(proj == pmax[cell_of], np.arange(offs.shape[0])[:, None], -1)
        arg = np.maximum.reduceat(idx, pstart, axis=0)  # (K, 8) row into offs
        bsup = np.clip(offs[arg], 0.0, self.cell_m).astype(np.float32)  # (K, 8, 2)
        n = self.n
        tx, ty = ix // n, iy // n
        lx, ly = ix - tx * n, iy - ty * n
        tkeys, tinv = np.unique(cell_keys(tx, ty), return_inverse=True)
        ttx, tty = split_keys(tkeys)
        order = np.argsort(tinv, kind="stable")
        bounds = np.searchsorted(tinv[order], np.arange(len(tkeys) + 1))
        p = self.params
        gain = np.float32(p.hit_evidence)
        cap = np.float32(p.max_evidence)
        for k in range(len(tkeys)):  # loop over tiles touched by this scan (a handful)
            sel = order[bounds[k] : bounds[k + 1]]
            key = (int(ttx[k]), int(tty[k]))
            tile = self.tiles.get(key)
            if tile is None:
                tile = self.tiles[key] = _Tile(n, stamp_ns)
            self._decay(tile, stamp_ns)
            cx, cy = lx[sel], ly[sel]
            tile.live = None
            ev = tile.evidence[cx, cy]
            fresh = tile.hits[cx, cy] == 0
            tile.evidence[cx, cy] = np.minimum(ev + gain, cap)
            tile.hits[cx, cy] += counts[sel].astype(np.uint32)
            fx, fy = cx[fresh], cy[fresh]
            tile.first_ns[fx, fy] = stamp_ns
            tile.last_ns[cx, cy] = np.maximum(tile.last_ns[cx, cy], stamp_ns)
            for arr, new, fn in (
                (tile.lo_x, blo[sel, 0], np.minimum), (tile.lo_y, blo[sel, 1], np.minimum),
                (tile.hi_x, bhi[sel, 0], np.maximum), (tile.hi_y, bhi[sel, 1], np.maximum),
            ):
                arr[cx, cy] = np.where(fresh, new, fn(arr[cx, cy], new))
            old = np.moveaxis(tile.support[:, :, cx, cy], -1, 0)  # (k, 8, 2)
            new_s = bsup[sel]
            better = fresh[:, None] | (
                np.einsum("kdj,dj->kd", new_s, SUPPORT_DIRS) > np.einsum("kdj,dj->kd", old, SUPPORT_DIRS)
            )
            tile.support[:, :, cx, cy] = np.moveaxis(np.where(better[:, :, None], new_s, old), 0, -1)
            if view_xy is not None:
                tile.view_x[cx, cy] += vx[sel]
                tile.view_y[cx, cy] += vy[sel]
            if range_m is not None:
                tile.range_sum[cx, cy] += rs[sel]
            if height_m is not None:
                tile.z_top[cx, cy] = np.where(fresh, zt[sel], np.maximum(tile.z_top[cx, cy], zt[sel]))
        return int(keys.shape[0])

    def live_near(
        self, x: float, y: float, radius_m: float
    ) -> list[tuple[_Tile, NDArray[np.intp], NDArray[np.intp], NDArray[np.float64], NDArray[np.float64]]]:
        """Per tile within radius_m of (x, y): (tile, lx, ly, cell-centre x, cell-centre y) of
        its cells with evidence > 0."""
        tile_m = self.n * self.cell_m
        reach = radius_m + tile_m * np.sqrt(0.5)
        out = []
        for key, tile in self.tiles.items():
            if np.hypot((key[0] + 0.5) * tile_m - x, (key[1] + 0.5) * tile_m - y) > reach:
                continue
            if tile.live is None:
                tile.live = np.divmod(np.flatnonzero(tile.evidence), self.n)  # evidence ≥ 0
            lx, ly = tile.live
            if lx.size:
                cx = (lx + key[0] * self.n + 0.5) * self.cell_m
                cy = (ly + key[1] * self.n + 0.5) * self.cell_m
                out.append((tile, lx, ly, cx, cy))
        return out

    def add_misses(self, tile: _Tile, lx: NDArray[np.intp], ly: NDArray[np.intp]) -> None:
        """One scan's miss evidence on the cells (lx, ly) of `tile` (see the module docstring)."""
        if lx.size == 0:
            return
        ev = tile.evidence[lx, ly] - np.float32(self.params.miss_evidence)
        tile.evidence[lx, ly] = np.maximum(ev, 0.0)
        gone = ev <= 0
        if gone.any():
            _clear(tile, (lx[gone], ly[gone]))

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
            del self.tiles[key]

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
        parts: list[tuple[NDArray, ...]] = []
        n = self.n
        for key in sorted(self.tiles):
            tile = self.tiles[key]
            ev = tile.evidence
            if stamp_ns is not None and stamp_ns > tile.stamp_ns:
                ev = ev * np.float32(np.exp(-self._decay_per_ns * (stamp_ns - tile.stamp_ns)))
            lx, ly = np.nonzero(ev >= thr)
            if lx.size == 0:
                continue
            parts.append(
                (
                    lx.astype(np.int64) + key[0] * n,
                    ly.astype(np.int64) + key[1] * n,
                    ev[lx, ly],
                    tile.hits[lx, ly],
                    tile.first_ns[lx, ly],
                    tile.last_ns[lx, ly],
                    tile.view_x[lx, ly],
                    tile.view_y[lx, ly],
                    tile.range_sum[lx, ly],
                    tile.lo_x[lx, ly],
                    tile.hi_x[lx, ly],
                    tile.lo_y[lx, ly],
                    tile.hi_y[lx, ly],
                    np.moveaxis(tile.support[:, :, lx, ly], -1, 0),
                )
            )
        if not parts:
            e = np.zeros(0, np.int64)
            f = np.zeros(0, np.float32)
            sup = np.zeros((0, N_SUPPORT, 2), np.float32)
            return OccupiedCells(e, e, f, np.zeros(0, np.uint32), e, e, f, f, f, f, f, f, f, sup)
        cols = [np.concatenate([p[i] for p in parts]) for i in range(14)]
        return OccupiedCells(*cols)
