"""A cheap first route (issue 13 part 3): a clearance-weighted grid search, string-pulled.

The V–V roadmap needs its groups, V′, ports and their Dubins links before A* can return a first
path; on one-group scenes such as the RobotX field that is 50–140 ms. A user planning under a
deadline wants *a* valid path in a few milliseconds (OMPL's BIT* has one in 2–7 ms), so before
the roadmap the planner tries one cheap route:

0. the direct Dubins curve n_s → n_g, under the clearance rule of step 5 (relative to the
   straight segment n_s – n_g); else
1. an occupancy grid over the bounding box of n_s and n_g padded by `_PAD_DSAFE` · d_safe
   + 2r (clipped to the operating area), the search confined to a corridor around the segment
   n_s – n_g (half-width `_CORRIDOR` · |n_s n_g|, at least the padding), cell size h chosen
   so the corridor has ≤ `_MAX_CELLS` cells (never below `_MIN_CELL_M`); obstacle boundaries are sampled every h/2 and their cells
   marked; a Euclidean distance transform gives each cell's clearance, under-estimated by h
   (sample spacing and cell size), so a free cell is one whose estimated clearance exceeds
   d_min + `_MARGIN_M`;
2. lead-out / lead-in: the vessel leaves n_s along its heading and reaches n_g along its heading
   on a straight that is exactly clear (distance > d_min + margin), r long, or up to 6r until
   its end lies in a free cell (a goal at the end of a docking slot is reached straight from
   outside the slot, which the grid cannot resolve), so the route does not start backwards;
3. 8-connected Dijkstra (scipy, compiled) between the two lead points, each step costing its
   length × (1 + `_AWAY` · max(0, d_safe − clearance) / d_safe): the route keeps away from the
   obstacles where it can, like V′ does;
4. string pulling: from each kept point the farthest later point whose straight segment keeps
   the estimated clearance ≥ min(d_safe, the route's own clearance in between) − h: a few
   straight pieces, like the roadmap's bitangents;
5. corner headings for a chain of shortest Dubins curves through the corners (`_headings`).

The result (`Route`) is the corner poses for `planner.smoothing.Smoother.through` (a chain of
Dubins curves, checked on its final samples with exact distances to the obstacles), or — when
no chain through the corners is clear — the raw sampled pieces (x, y, ψ) for
`Smoother.smooth`: the first path is checked like any other. The grid is only a guide; nothing
here is trusted for validity. `None` when no route exists on the grid (a gap narrower than the
grid resolves, a start boxed in): the roadmap then finds the first path as before. Parameters
were chosen on the RobotX scenes and random draws other than the benchmark's seeds.

Deterministic: a fixed grid, scipy's Dijkstra on a fixed node order.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from planner import dubins
from planner.clearance import EdgeIndex
from planner.geometry import collision_step_m, dubins_polylines
from planner.types import PlannerParams, Pose2D

_MAX_CELLS = 5_000       # cells in the corridor (the cell size grows with it)
_MIN_CELL_M = 0.2        # finest cell (m)
_PAD_DSAFE = 2.0         # box padding: _PAD_DSAFE · d_safe + 2r around the route's ends
_CORRIDOR = 0.3          # corridor half-width as a share of |n_s n_g| (at least the padding)
_MARGIN_M = 0.05         # clearance above d_min a grid cell needs to be free (m)
_AWAY = 12.0              # weight of the d_safe band in the step cost
_LEAD_R = 1.0            # lead-out / lead-in straight length, in turn radii
_CHAIN_MARGIN_M = 0.015  # chords of sagitta ≤ 1 cm checked at d_min + this (the curve: + 5 mm)
_CHAIN_TOLS_M = (0.05, 0.5)  # how much closer than its straight piece a chain curve may come
_LEAD_MARGIN_M = 0.02    # the leads are checked exactly: a margin over d_min for the final
                         # check's (planner.smoothing._HARD_MARGIN_M, 0.015 m) alone
_PIECE_STEP_M = 0.5      # sample spacing of the raw pieces (the smoother's waypoint step)

_NBR = np.array([(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)])


def _lead(grid: _Grid, free: NDArray[np.bool_], dist: _Distances,
          p: NDArray[np.float64], u: NDArray[np.float64], r: float, d_need: float
          ) -> NDArray[np.float64]:
    """The lead point of a terminal p (u: the direction to leave it in): the nearest of
    p + L·u, L ∈ _LEAD_R · (1, 2, 3, 4, 6) · r, whose straight from p is exactly clear and
    whose grid cell is free (a start deep in a slot leaves it straight); else the longest clear
    one; else p itself."""
    best = p
    for k in (1.0, 2.0, 3.0, 4.0, 6.0):
        q = p + _LEAD_R * k * r * u
        ij = grid.cell(q)
        if not grid.inside(ij) or not dist.segment_clear(p, q, d_need):
            break
        best = q
        if free[ij]:
            break
    return best


class _Distances:
    """Exact distances to the obstacles (GEOS's values): from the smoother's EdgeIndex
    (planner/clearance.py) when there is one and the cap is within its own, else GEOS's
    queries on the outlines' STRtree."""

    def __init__(self, tree: shapely.STRtree | None,
                 index: Callable[[], EdgeIndex | None] | None) -> None:
        self.tree = tree
        self._index_of = index

    def _index(self, cap_m: float) -> EdgeIndex | None:
        idx = self._index_of() if self._index_of is not None else None
        return idx if idx is not None and cap_m <= idx.cap else None

    def polylines(self, pts: NDArray[np.float64], off: NDArray[np.int64], cap_m: float,
                  floor_m: float = -1.0) -> NDArray[np.float64]:
        """min(cap_m, distance) of each polyline pts[off[k]:off[k + 1]] (one vertex: a
        point); with floor_m >= 0 a value <= floor_m may not be the least (EdgeIndex)."""
        assert self.tree is not None
        idx = self._index(cap_m)
        if idx is not None:
            return np.minimum(idx.distances(pts, off, cap_m, floor_m), cap_m)
        cnt = np.diff(off)
        geoms = np.empty(len(cnt), dtype=object)
        long = np.repeat(cnt >= 2, cnt)              # a zero-length curve is its point
        curve, dense = np.unique(np.repeat(np.arange(len(cnt)), cnt)[long], return_inverse=True)
        if len(curve):
            geoms[curve] = shapely.linestrings(pts[long], indices=dense)
        short = np.flatnonzero(cnt < 2)
        if len(short):
            geoms[short] = shapely.points(pts[off[short]])
        out = np.full(len(geoms), cap_m)
        g, o = self.tree.query(geoms, predicate="dwithin", distance=cap_m)
        if len(g):
            np.minimum.at(out, g, shapely.distance(geoms[g], self.tree.geometries[o]))
        return out

    def segment_clear(self, p: NDArray[np.float64], q: NDArray[np.float64], d_m: float
                      ) -> bool:
        """The straight p → q keeps more than d_m from every obstacle."""
        if self.tree is None:
            return True
        idx = self._index(d_m)
        if idx is not None:
            return bool(idx.distances(np.stack([p, q]), np.array([0, 2]), d_m, d_m)[0] > d_m)
        seg = shapely.linestrings(np.stack([p, q]))
        return len(self.tree.query(seg, predicate="dwithin", distance=d_m)) == 0


def _headings(xy: NDArray[np.float64], fixed: NDArray[np.float64], r: float,
              dist: _Distances, d_m: float, d_safe: float,
              in_bounds: Callable[[NDArray[np.float64]], NDArray[np.bool_]]
              ) -> NDArray[np.float64] | None:
    """Headings at the route's corners for a chain of shortest Dubins curves: each free corner
    (`fixed` NaN) takes the direction of the piece in, the bisector, or the direction of the
    piece out. All 9 curves of every connection are checked at once (arcs as chords of
    sagitta ≤ 1 cm, `collision_step_m`; clearance > d_m on the chords and within
    `_CHAIN_TOLS_M` of the straight piece's clearance below d_safe, the tighter tier first;
    inside the bounds), then dynamic programming over the corners picks the shortest chain of
    valid curves. None when no chain is valid (the smoother may still join the route)."""
    n = len(xy)
    d = np.diff(xy, axis=0)
    ang = np.arctan2(d[:, 1], d[:, 0])
    opts = np.empty((n, 3))
    for i in range(n):
        if not math.isnan(fixed[i]):
            opts[i] = fixed[i]
            continue
        a_in, a_out = ang[i - 1], ang[i]
        turn = (a_out - a_in + math.pi) % (2.0 * math.pi) - math.pi
        opts[i] = (a_in, a_in + turn / 2.0, a_out)
    ii = np.repeat(np.arange(n - 1), 9)
    ka = np.tile(np.repeat(np.arange(3), 3), n - 1)
    kb = np.tile(np.tile(np.arange(3), 3), n - 1)
    # a fixed corner has one option (its three are the same heading): only option 0 is made
    fx = ~np.isnan(fixed)
    live = np.flatnonzero(~((fx[ii] & (ka > 0)) | (fx[ii + 1] & (kb > 0))))
    full = len(ii)
    ii, ka, kb = ii[live], ka[live], kb[live]
    a = np.column_stack([xy[ii], opts[ii, ka]])
    b = np.column_stack([xy[ii + 1], opts[ii + 1, kb]])
    length, word, seg = dubins.shortest_lengths(a, b, turn_radius_m=r)

    def spread(v: NDArray[np.float64]) -> NDArray[np.float64]:
        out = np.full(full, np.inf)
        out[live] = v
        return out

    pts, off = dubins_polylines(a, word, seg, turn_radius_m=r, step_m=collision_step_m(r))
    ok = np.isfinite(length)
    inb = in_bounds(pts)
    if not inb.all():
        ok[np.repeat(np.arange(len(a)), np.diff(off))[~inb]] = False
    if dist.tree is not None:
        # clearance of every curve (its chords) and of the straight piece it replaces, both
        # capped at d_safe: a curve must keep > d_m, and stay within a tier of _CHAIN_TOLS_M of
        # the piece's own clearance below d_safe (the smoother's tiers), so the chain keeps the
        # route's distance from the obstacles instead of cutting every corner to d_min
        c_curve = dist.polylines(pts, off, d_safe, d_m)     # (<= d_m: rejected below)
        seg_xy = np.empty((2 * (n - 1), 2))
        seg_xy[0::2], seg_xy[1::2] = xy[:-1], xy[1:]
        c_piece = dist.polylines(seg_xy, np.arange(0, 2 * n - 1, 2, dtype=np.int64), d_safe)
        ok &= c_curve > d_m
        ref = np.minimum(d_safe, c_piece[ii])
        for tol in _CHAIN_TOLS_M:                   # the smoother's tiers: 5 cm, then 0.5 m
            head = _cheapest_chain(opts, spread(np.where(ok & (c_curve >= ref - tol), length,
                                                         np.inf)))
            if head is not None:
                return head
        return None
    return _cheapest_chain(opts, spread(np.where(ok, length, np.inf)))


def _cheapest_chain(opts: NDArray[np.float64], length: NDArray[np.float64]
                    ) -> NDArray[np.float64] | None:
    """Dynamic programming over the corners: the options (n, 3) whose chain of curves (lengths
    (n − 1) · 9, inf = not allowed) is shortest; None if every chain has an inf curve."""
    n = len(opts)
    L = length.reshape(n - 1, 3, 3)
    cost = np.zeros(3)
    back = np.zeros((n - 1, 3), dtype=np.int64)
    for i in range(n - 1):
        tot = cost[:, None] + L[i]                   # (from option, to option)
        back[i] = np.argmin(tot, axis=0)
        cost = tot[back[i], np.arange(3)]
    k = int(np.argmin(cost))
    if not math.isfinite(cost[k]):
        return None
    out = np.empty(n)
    for i in range(n - 1, 0, -1):
        out[i] = opts[i, k]
        k = int(back[i - 1, k])
    out[0] = opts[0, k]
    return out


def _piece(p: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Samples (x, y, ψ) of the straight p → q every ≤ _PIECE_STEP_M."""
    L = float(np.hypot(*(q - p)))
    n = max(1, math.ceil(L / _PIECE_STEP_M))
    t = np.linspace(0.0, 1.0, n + 1)[:, None]
    xy = p[None, :] + (q - p)[None, :] * t
    h = math.atan2(q[1] - p[1], q[0] - p[0])
    return np.column_stack([xy, np.full(len(xy), h)])


class _Grid:
    def __init__(self, polys: NDArray[np.object_], tree: shapely.STRtree | None,
                 lo: NDArray[np.float64], hi: NDArray[np.float64], h: float) -> None:
        self.lo = lo
        self.h = h
        self.shape = (max(1, math.ceil((hi[0] - lo[0]) / h)), max(1, math.ceil((hi[1] - lo[1]) / h)))
        occ = np.zeros(self.shape, dtype=bool)
        if tree is not None:
            box = shapely.box(lo[0], lo[1], hi[0], hi[1])
            idx = tree.query(box)
            if len(idx):
                edges = shapely.segmentize(shapely.boundary(polys[np.sort(idx)]), h / 2.0)
                xy = shapely.get_coordinates(edges)
                ij = np.floor((xy - lo) / h).astype(np.int64)
                ok = ((ij >= 0) & (ij < np.array(self.shape))).all(axis=1)
                occ[ij[ok, 0], ij[ok, 1]] = True
        if occ.any():
            dist = ndimage.distance_transform_edt(~occ) * h
        else:
            dist = np.full(self.shape, np.inf)
        # clearance of a cell centre ≥ dist − h (a boundary point lies within h/2 · √2 of the
        # centre of its cell, and boundary samples are h/2 apart); obstacles outside the box
        # are ignored here (the smoother's exact check sees them)
        self.clear = dist - h

    def segment_distance(self, p: NDArray[np.float64], q: NDArray[np.float64]
                         ) -> NDArray[np.float64]:
        """Distance (m) of every cell centre to the segment p–q."""
        x = self.lo[0] + (np.arange(self.shape[0]) + 0.5) * self.h
        y = self.lo[1] + (np.arange(self.shape[1]) + 0.5) * self.h
        dx, dy = x[:, None] - p[0], y[None, :] - p[1]
        d = q - p
        dd = float(d @ d)
        t = np.clip((dx * d[0] + dy * d[1]) / dd, 0.0, 1.0) if dd > 0 else np.zeros_like(dx)
        return np.asarray(np.hypot(dx - t * d[0], dy - t * d[1]))

    def cell(self, xy: NDArray[np.float64]) -> tuple[int, int]:
        ij = np.floor((xy - self.lo) / self.h).astype(np.int64)
        return int(ij[0]), int(ij[1])

    def inside(self, ij: tuple[int, int]) -> bool:
        return 0 <= ij[0] < self.shape[0] and 0 <= ij[1] < self.shape[1]

    def centre(self, ij: NDArray[np.int64]) -> NDArray[np.float64]:
        return self.lo + (ij + 0.5) * self.h

    def clear_at(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        ij = np.floor((xy - self.lo) / self.h).astype(np.int64)
        ij[:, 0] = np.clip(ij[:, 0], 0, self.shape[0] - 1)
        ij[:, 1] = np.clip(ij[:, 1], 0, self.shape[1] - 1)
        return np.asarray(self.clear[ij[:, 0], ij[:, 1]])


def _search(grid: _Grid, free: NDArray[np.bool_], a: tuple[int, int], b: tuple[int, int],
            d_safe: float) -> NDArray[np.int64] | None:
    """Cell path a → b (k, 2) over `free` cells, or None. The graph is built directly in CSR
    form: row = a free cell (row-major order), its ≤ 8 neighbours in `_NBR` order."""
    nx, ny = grid.shape
    # padded arrays (no bounds tests), indexed flat: a neighbour is a fixed offset away
    stride = ny + 2
    fi, fj = np.nonzero(free)
    n = len(fi)
    at = (fi + 1) * stride + (fj + 1)
    ids = np.full((nx + 2) * stride, -1, dtype=np.int64)
    ids[at] = np.arange(n)
    wp = np.zeros((nx + 2, ny + 2))
    wp[1:-1, 1:-1] = 1.0 + _AWAY * np.clip(d_safe - grid.clear, 0.0, None) / d_safe
    wp = wp.ravel()
    fp = np.zeros((nx + 2, ny + 2), dtype=bool)
    fp[1:-1, 1:-1] = free
    fp = fp.ravel()
    dst = np.empty((n, 8), dtype=np.int64)
    cost = np.empty((n, 8))
    w0 = wp[at]
    for k, (di, dj) in enumerate(_NBR.tolist()):
        off = di * stride + dj
        nb = ids[at + off]
        if di and dj:          # no corner cutting between two blocked cells
            nb = np.where(fp[at + di * stride] | fp[at + dj], nb, -1)
        dst[:, k] = nb
        cost[:, k] = (math.hypot(di, dj) * grid.h * 0.5) * (w0 + wp[at + off])
    ok = dst >= 0
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(ok.sum(axis=1), out=indptr[1:])
    g = csr_matrix((cost[ok], dst[ok], indptr), shape=(n, n))
    s, t = int(ids[(a[0] + 1) * stride + a[1] + 1]), int(ids[(b[0] + 1) * stride + b[1] + 1])
    # first with a cost limit (most routes cost < 3× the straight distance: the search then
    # settles a fraction of the box), then without: a path of the same cost either way
    straight = grid.h * math.hypot(a[0] - b[0], a[1] - b[1])
    for limit in (3.0 * straight + 10.0, np.inf):
        dist, pred = dijkstra(g, directed=True, indices=s, return_predecessors=True,
                              limit=limit)
        if math.isfinite(dist[t]):
            break
    if not math.isfinite(dist[t]):
        return None
    path = [t]
    while path[-1] != s:
        path.append(int(pred[path[-1]]))
    path.reverse()
    p = np.asarray(path, dtype=np.int64)
    return np.stack([fi[p], fj[p]], axis=1)


def _pull(grid: _Grid, pts: NDArray[np.float64], d_need: float, d_safe: float
          ) -> NDArray[np.float64]:
    """String-pull the polyline pts: greedy farthest visible point (see module docstring)."""
    clear = grid.clear_at(pts)
    out = [0]
    i = 0
    m = len(pts)
    while i < m - 1:
        j_best = i + 1
        # candidates i+1 … m-1, checked farthest first in a doubling search then refined
        lo, hi = i + 1, m - 1
        while lo <= hi:
            j = (lo + hi + 1) // 2 if lo != hi else lo
            if _visible(grid, pts[i], pts[j], max(d_need, min(d_safe, float(clear[i:j + 1].min()))
                                                   - grid.h)):
                j_best = max(j_best, j)
                lo = j + 1
            else:
                hi = j - 1
        out.append(j_best)
        i = j_best
    return pts[out]


def _visible(grid: _Grid, p: NDArray[np.float64], q: NDArray[np.float64], need: float) -> bool:
    L = float(np.hypot(*(q - p)))
    n = max(2, math.ceil(L / (grid.h * 0.5)) + 1)
    t = np.linspace(0.0, 1.0, n)[:, None]
    return bool((grid.clear_at(p[None, :] + (q - p)[None, :] * t) >= need).all())


@dataclass(frozen=True)
class Route:
    """A grid route: its corner poses (k, 3) — n_s, the lead points, the string-pulled corners
    with the headings `_headings` chose, n_g; None when no chain of Dubins curves through the
    corners is valid — and the same route as raw straight pieces (x, y, ψ) sampled every
    0.5 m, for the smoother."""

    poses: NDArray[np.float64] | None
    pieces: list[NDArray[np.float64]]


def grid_route(polys: NDArray[np.object_], tree: shapely.STRtree | None, params: PlannerParams,
               start: Pose2D, goal: Pose2D,
               bounds: tuple[float, float, float, float] | None,
               cancelled: Callable[[], bool] | None = None,
               in_bounds: Callable[[NDArray[np.float64]], NDArray[np.bool_]] | None = None,
               index: Callable[[], EdgeIndex | None] | None = None) -> Route | None:
    """A cheap route n_s → n_g on a clearance grid, or None (module docstring). `index`
    gives the outlines' EdgeIndex (the smoother's) for the exact distances; without it they
    come from GEOS on `tree` (the same values)."""
    dist = _Distances(tree, index)
    r = params.turn_radius_m
    d_need = params.d_min_m + _MARGIN_M
    if in_bounds is None:
        def in_bounds(xy: NDArray[np.float64]) -> NDArray[np.bool_]:
            return np.ones(len(xy), dtype=bool)
    s = np.array([start.x, start.y])
    g = np.array([goal.x, goal.y])
    us = np.array([math.cos(start.heading_rad), math.sin(start.heading_rad)])
    ug = np.array([math.cos(goal.heading_rad), math.sin(goal.heading_rad)])
    # the direct curve first: the one-piece route n_s → n_g, under the same clearance tiers
    ends = np.stack([s, g])
    if float(np.hypot(*(g - s))) > 1e-9:
        direct = _headings(ends, np.array([start.heading_rad, goal.heading_rad]), r, dist,
                           params.d_min_m + _CHAIN_MARGIN_M, params.d_safe_m, in_bounds)
        if direct is not None:
            piece = _piece(s, g)
            piece[0, 2], piece[-1, 2] = start.heading_rad, goal.heading_rad
            return Route(poses=np.column_stack([ends, direct]), pieces=[piece])
    if cancelled is not None and cancelled():
        return None
    pad = _PAD_DSAFE * params.d_safe_m + 2.0 * r
    lo = np.minimum(s, g) - pad
    hi = np.maximum(s, g) + pad
    if bounds is not None:
        lo = np.maximum(lo, [bounds[0], bounds[1]])
        hi = np.minimum(hi, [bounds[2], bounds[3]])
        if not (lo < hi).all():
            return None
    # the search is confined to a corridor around the segment n_s – n_g (half-width
    # max(pad, _CORRIDOR · |n_s n_g|)); the cell size comes from the corridor's area
    dist_sg = float(np.hypot(*(g - s)))
    half_w = max(pad, _CORRIDOR * dist_sg)
    area = min(float(np.prod(hi - lo)), 2.0 * half_w * (dist_sg + 2.0 * half_w))
    h = max(_MIN_CELL_M, math.sqrt(area / _MAX_CELLS))
    grid = _Grid(polys, tree, lo, hi, h)
    if cancelled is not None and cancelled():
        return None
    free = (grid.clear > d_need) & (grid.segment_distance(s, g) <= half_w)
    d_lead = params.d_min_m + _LEAD_MARGIN_M
    ps = _lead(grid, free, dist, s, us, r, d_lead)
    pg = _lead(grid, free, dist, g, -ug, r, d_lead)
    a, b = grid.cell(ps), grid.cell(pg)
    if not (grid.inside(a) and grid.inside(b)):
        return None
    free[a] = free[b] = True        # the lead points themselves are exactly clear
    cells = _search(grid, free, a, b, params.d_safe_m)
    if cells is None or (cancelled is not None and cancelled()):
        return None
    pts = grid.centre(cells)
    pts[0], pts[-1] = ps, pg
    way = _pull(grid, pts, d_need, params.d_safe_m)
    if cancelled is not None and cancelled():
        return None
    corners = [s] + ([ps] if ps is not s else []) + list(way[1:-1]) + \
        ([pg] if pg is not g else []) + [g]
    return _route(corners, start, goal, params, dist, in_bounds)


def _route(corners: list[NDArray[np.float64]], start: Pose2D, goal: Pose2D,
           params: PlannerParams, dist: _Distances,
           in_bounds: Callable[[NDArray[np.float64]], NDArray[np.bool_]]
           ) -> Route | None:
    """The Route through the corners (n_s, lead, pulled corners, lead, n_g; repeated points
    dropped): corner headings from `_headings` — the lead points are corners like the others
    (their "piece in" / "piece out" is the lead, along the terminal's heading) — and the raw
    pieces for the smoother."""
    xy: list[NDArray[np.float64]] = []
    for p in corners:
        if not xy or float(np.hypot(*(p - xy[-1]))) > 1e-9:
            xy.append(np.asarray(p, dtype=np.float64))
    if len(xy) < 2:
        return None
    pts_xy = np.stack(xy)
    fixed = np.full(len(pts_xy), np.nan)
    fixed[0] = start.heading_rad
    fixed[-1] = goal.heading_rad
    head = _headings(pts_xy, fixed, params.turn_radius_m, dist,
                     params.d_min_m + _CHAIN_MARGIN_M, params.d_safe_m, in_bounds)
    pieces = [_piece(pts_xy[k], pts_xy[k + 1]) for k in range(len(pts_xy) - 1)]
    pieces[0][0, 2] = start.heading_rad
    pieces[-1][-1, 2] = goal.heading_rad
    poses = None if head is None else np.column_stack([pts_xy, head])
    return Route(poses=poses, pieces=pieces)
