"""Path smoothing (paper §3.3): a curvature-bounded (≤ 1/r) path that follows the roadmap path.

The A* path has heading jumps at polygon vertices and V′ corners. We resample it every
`_CAND_STEP_M` = 0.5 m into candidate waypoints with local tangent headings (bisector headings at
kinks) and join waypoints by shortest Dubins curves, greedily from the start: from the current
waypoint i we try candidates j = i+1, i+2, i+4, … and the goal, refine between the farthest
valid one and the next (8 targets spread over the gap), and keep the farthest valid j. A
connection i → j is valid when

- its Dubins length is ≤ the roadmap arc length from i to j (a shortcut never lengthens),
- every sample lies inside the operating area,
- its exact clearance to the ORIGINAL obstacles exceeds d_min + `_HARD_MARGIN_M` and is at least
  min(d_safe, the roadmap's own clearance between i and j) − tol.

The tolerance tiers tol = 0.05 m, 0.5 m, ∞ are tried in order: the smoothed path keeps the
roadmap's clearance to within 5 cm where it can (so it stays on the V′ medial axis inside gaps),
and only relaxes towards the hard d_min where a turn cannot be made otherwise (sharp V′ corners;
the ∞ tier also accepts connections up to 2πr longer than the roadmap arc). The result is
re-checked with exact distances on the final 0.05 m samples; failure is reported (with the
roadmap edge where it happened) so the planner can fall back to the next-best path.
Deterministic: no randomness, fixed candidate order.

Cost: every check is a batch over the targets of one waypoint (`_Fan`), so the price is a fixed
number of numpy calls and compiled loops per waypoint, not per target. One `shortest_lengths`
call gives the Dubins curves to the coarse targets AND to the refinement targets of every gap
(which gap gets refined is only known after the coarse check); the collision polylines
(planner.geometry.dubins_polylines) of every target that passes the length test are built in one
batch at the first check, with their distance to the obstacles (planner/clearance.py
`EdgeIndex`: GEOS's distance formulas, up to the cap `clearance_cap_m`), kept across the
tiers: a tier's requirement is then one comparison (GEOS's `dwithin(req)` is `distance <=
req`). The pointwise tier, the final check and the roadmap clearance of the candidates are
distances from the same index.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray

from planner import dubins
from planner.clearance import EdgeIndex
from planner.geometry import collision_step_m, dubins_polylines
from planner.types import PlannerParams

_CAND_STEP_M = 0.5
_TIERS_M = (0.05, 0.5, math.inf)
_HARD_MARGIN_M = 0.015    # coarse-sample chord error (≤ 0.01 m) + slack
_FINAL_MARGIN_M = 1e-6
_LOCAL_STEP_M = 0.5       # pointwise clearance tier: sample spacing of a connection (m)
_LOCAL_WIN_M = 1.0        # ... compared with the roadmap clearance within ± this arc length (m)
_REFINE_N = 10            # a gap (lo, hi) is refined at round(linspace(lo, hi, 10))[1:-1]


def clearance_cap_m(params: PlannerParams) -> float:
    """The largest clearance the smoother ever asks about (the EdgeIndex cap): d_safe, or
    the hard d_min + margin if that is larger."""
    return max(params.d_safe_m, params.d_min_m + _HARD_MARGIN_M)


@dataclass(frozen=True)
class SmoothResult:
    ok: bool
    poses: NDArray[np.float64]       # (N, 3) final samples (empty if not ok)
    cost: float | None               # sum of the Dubins lengths (m)
    fail_edge: int                   # index into the raw edge list where it failed (-1: none)
    interrupted: bool = False        # stopped by `cancelled()` between waypoints (not a failure)


def _wrap(a: NDArray[np.float64]) -> NDArray[np.float64]:
    return (a + np.pi) % (2 * np.pi) - np.pi


@functools.lru_cache(maxsize=8192)
def _gap_offsets(gap: int) -> tuple[int, ...]:
    """Refinement targets of a gap (lo, lo + gap) relative to lo: round(linspace(lo, lo + gap,
    `_REFINE_N`))[1:-1], unique, strictly inside the gap. numpy's linspace computes
    k · (gap / (N − 1)) + lo; that value is never within rounding error of a half-integer
    (k · gap / 9 is an integer or ≥ 1/18 away from one ± 1/2), so rounding it equals lo +
    round(k · (gap / (N − 1))) and the offsets depend on the gap only (cached)."""
    k = np.arange(1, _REFINE_N - 1, dtype=np.float64)
    y = np.rint(k * (float(gap) / (_REFINE_N - 1))).astype(np.int64).tolist()
    return tuple(sorted({v for v in y if 0 < v < gap}))


def _targets(i: int, m: int) -> tuple[NDArray[np.int64], int, NDArray[np.int64]]:
    """Targets of waypoint i among m candidates: the coarse ones i + 2^k (< m − 1) and m − 1,
    then for every gap q between coarse targets c_q < c_{q+1} its refinement targets
    (`_gap_offsets`). Returns (targets, number of coarse targets, mid_off) with the refinement
    targets of gap q at targets[n_coarse + mid_off[q] : n_coarse + mid_off[q + 1]]."""
    js = [i + (1 << k) for k in range(m.bit_length() + 1) if i + (1 << k) < m - 1]
    js.append(m - 1)
    nc = len(js)
    mid_off = [0]
    for q in range(nc - 1):
        lo = js[q]
        js.extend(lo + d for d in _gap_offsets(js[q + 1] - lo))
        mid_off.append(len(js) - nc)
    return np.array(js, dtype=np.int64), nc, np.array(mid_off, dtype=np.int64)


class _Fan:
    """Every connection the greedy step may try from waypoint i (see `_targets`): the shortest
    Dubins curves of all of them (one batched call) and their collision polylines (arcs sampled
    every ≤ `collision_step_m`, chord sagitta ≤ 0.01 m; straights exact), kept across the
    tolerance tiers. The polylines are built at the first check for every target that passes
    the length test without slack (one batch: which gap gets refined is only known after the
    coarse check), and later on demand for the ∞ tier's longer connections."""

    def __init__(self, sm: Smoother, cand: NDArray[np.float64], s: NDArray[np.float64],
                 clear: NDArray[np.float64], i: int) -> None:
        self.i = i
        self.js, self.n_coarse, self.mid_off = _targets(i, len(cand))
        n = len(self.js)
        self.a = np.broadcast_to(cand[i], (n, 3))          # start pose of every connection
        self.length, self.word, self.segs = dubins.shortest_lengths(
            cand[i], cand[self.js], turn_radius_m=sm.r)
        self.arc = s[self.js] - s[i]
        self.short = self.length <= self.arc * (1 + 1e-6) + 1e-6    # never lengthens
        # run-wide roadmap clearance min(clear[i..j])
        self.raw_min = np.minimum.accumulate(clear[i:])[self.js - i]
        self.built = np.zeros(n, dtype=bool)
        self.inb = np.zeros(n, dtype=bool)
        # distance of each built curve to the obstacles where <= the smoother's cap, else inf
        # (inf too for a one-point curve: no segment, nothing to be near)
        self.dist = np.full(n, np.inf)

    def build(self, sm: Smoother, pos: NDArray[np.int64]) -> None:
        """Collision polylines (in_bounds flag, LineString) of the targets at positions pos
        (and, at the first call, of every target that passes the length test)."""
        if not self.built.any():
            pos = np.union1d(pos, np.flatnonzero(self.short))
        need = pos[~self.built[pos]]
        if not len(need):
            return
        pts, off = dubins_polylines(self.a[need], self.word[need], self.segs[need],
                                    turn_radius_m=sm.r, step_m=sm.step)
        self.inb[need] = np.logical_and.reduceat(sm.in_bounds(pts), off[:-1])
        if sm.index is not None:
            # exact up to the tightest tier's requirement (the largest); a scan stops at the
            # hard floor d_min + margin, below every tier's requirement
            hard = sm.p.d_min_m + _HARD_MARGIN_M
            cap = np.maximum(hard, np.minimum(sm.p.d_safe_m, self.raw_min[need]) - _TIERS_M[0])
            d = sm.index.distances(pts, off, cap, floor=hard)
            d[np.diff(off) < 2] = np.inf
            self.dist[need] = d
        self.built[need] = True


class Smoother:
    def __init__(self, polys: NDArray[np.object_], params: PlannerParams,
                 in_bounds: Callable[[NDArray[np.float64]], NDArray[np.bool_]],
                 index: Callable[[], EdgeIndex] | None = None) -> None:
        """index: gives the polygons' EdgeIndex for cap `clearance_cap_m(params)` (a planner
        keeps one per map); called at the first clearance question (~3 ms at 2000 objects:
        a query that never smooths does not pay it). Without it the index is built here."""
        self.polys = polys
        self.tree = shapely.STRtree(polys) if len(polys) else None
        self._index_of = index
        self._index: EdgeIndex | None = None
        self.p = params
        self.r = params.turn_radius_m
        self.step = collision_step_m(self.r)
        self.in_bounds = in_bounds
        self._loc_key: NDArray[np.float64] | None = None
        self._loc: NDArray[np.float64] = np.empty(0)

    @property
    def index(self) -> EdgeIndex | None:
        """The obstacles' EdgeIndex (None without obstacles), made on first use."""
        if self._index is None and len(self.polys):
            self._index = self._index_of() if self._index_of is not None else \
                EdgeIndex(self.polys, clearance_cap_m(self.p))
        return self._index

    # -- clearance ------------------------------------------------------------------------
    def _clear_points(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """Distance (m) of each point to the nearest obstacle, d_safe where none is within
        d_safe: exact GEOS distances over the (point, polygon) pairs of one `dwithin` query."""
        if self.index is None or not len(xy):
            return np.full(len(xy), self.p.d_safe_m)
        return np.minimum(self.index.point_distances(xy, self.p.d_safe_m), self.p.d_safe_m)

    # -- main -----------------------------------------------------------------------------
    def smooth(self, raw: list[NDArray[np.float64]],
               cancelled: Callable[[], bool] | None = None) -> SmoothResult:
        """Smooth the roadmap path given as sampled edges. `cancelled` is polled between
        waypoints; when it fires the result has ok=False, interrupted=True."""
        cand, edge_of, s = self._candidates(raw)
        m = len(cand)
        if m < 2:                      # start == goal: the empty motion
            first, last = raw[0][0], raw[-1][-1]
            return SmoothResult(True, np.stack([first, last]), 0.0, -1)
        clear = self._clear_points(cand[:, :2])
        pieces: list[tuple[int, int, float, int, NDArray[np.float64]]] = []
        i = 0
        while i < m - 1:
            if cancelled is not None and i and cancelled():
                return SmoothResult(False, np.empty((0, 3)), None, -1, interrupted=True)
            fan = _Fan(self, cand, s, clear, i)
            best = None
            for tol in _TIERS_M:
                best = self._best_from(fan, cand, s, clear, tol)
                if best is not None:
                    break
            if best is None:
                return SmoothResult(False, np.empty((0, 3)), None, int(edge_of[i]))
            j, length, word, segs = best
            pieces.append((i, j, length, word, segs))
            i = j
        starts = cand[[p[0] for p in pieces]]
        words = np.array([p[3] for p in pieces], dtype=np.int8)
        segs = np.array([p[4] for p in pieces], dtype=np.float64).reshape(-1, 3)
        res, bad_piece = self._final(starts, words, segs, cand[0], cand[-1],
                                     float(sum(p[2] for p in pieces)))
        if bad_piece >= 0:
            return SmoothResult(False, np.empty((0, 3)), None,
                                int(edge_of[pieces[bad_piece][0]]))
        if not res.ok:
            return SmoothResult(False, np.empty((0, 3)), None, int(edge_of[0]))
        return res

    def _final(self, starts: NDArray[np.float64], words: NDArray[np.int8],
               segs: NDArray[np.float64], first: NDArray[np.float64],
               last: NDArray[np.float64], cost: float, margin_m: float = _FINAL_MARGIN_M
               ) -> tuple[SmoothResult, int]:
        """Sample the chained Dubins pieces (start poses `starts`) at sample_step_m and check
        them: exact clearance of the final samples, piece by piece (> d_min + margin_m), and the
        operating area. Returns (result, index of the first piece too close, or −1)."""
        pts, off = dubins.sample_batch(starts, words, segs, turn_radius_m=self.r,
                                       step_m=self.p.sample_step_m)
        bad = np.empty(0, dtype=np.int64)
        if self.index is not None:
            thr = self.p.d_min_m + margin_m
            d = self.index.distances(pts, off, thr, floor=thr)
            bad = np.flatnonzero((d <= thr) & (np.diff(off) >= 2))
        fail = SmoothResult(False, np.empty((0, 3)), None, -1)
        if len(bad):
            return fail, int(bad[0])
        keep = np.ones(len(pts), dtype=bool)
        keep[off[1:-1]] = False          # drop each later piece's first (duplicate) sample
        out = pts[keep].copy()
        out[0] = first
        out[-1] = last
        out[:, 2] = _wrap(out[:, 2])
        out[0, 2] = first[2]
        out[-1, 2] = last[2]
        if not self.in_bounds(out[:, :2]).all():
            return fail, -1
        return SmoothResult(True, out, cost, -1), -1

    def through(self, poses: NDArray[np.float64]) -> SmoothResult:
        """The chain of shortest Dubins curves through the waypoint poses (k, 3), checked like
        a smoothed path (`_final`) but with the coarse margin `_HARD_MARGIN_M` on the final
        samples: the sampled curve may miss an arc's extreme by the chord error. (The quick
        route's chains come checked on chords by planner/quick.py `_headings`, so a coarse
        pre-check here would repeat that work.) fail_edge is the first failing connection
        (−1 if none)."""
        if len(poses) < 2:
            return SmoothResult(False, np.empty((0, 3)), None, -1)
        length, words, segs = dubins.shortest_lengths(poses[:-1], poses[1:],
                                                      turn_radius_m=self.r)
        if not np.isfinite(length).all():
            return SmoothResult(False, np.empty((0, 3)), None, -1)
        res, bad = self._final(poses[:-1], words, segs, poses[0], poses[-1],
                               float(length.sum()), margin_m=_HARD_MARGIN_M)
        if bad >= 0:
            return SmoothResult(False, np.empty((0, 3)), None, bad)
        return res

    def _candidates(self, raw: list[NDArray[np.float64]]
                    ) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64]]:
        """Candidate waypoints, the raw edge of each, and their roadmap arc length s (m).

        Each raw edge of polyline length L is thinned to min(n, ⌈L / 0.5 m⌉ + 1) of its n
        samples (round(linspace(0, n − 1, ·)), unique); where an edge starts with a heading
        different from where the previous one ended, its first heading becomes the bisector.
        Arc length per sample step: chord · (Δψ/2) / sin(Δψ/2), exact on straights and arcs.
        All edges are processed in one batch."""
        n_e = len(raw)
        n = np.array([len(g) for g in raw], dtype=np.int64)
        g_all = np.concatenate(raw)
        o = np.zeros(n_e + 1, dtype=np.int64)
        np.cumsum(n, out=o[1:])
        chord_all = np.linalg.norm(np.diff(g_all[:, :2], axis=0), axis=1)
        # samples kept per edge: c = min(n, N + 1), N = max(1, ceil(L / step))
        c = n.copy()
        for k in np.flatnonzero(n >= 2).tolist():
            L = chord_all[o[k]:o[k + 1] - 1].sum()
            c[k] = min(int(n[k]), max(1, int(math.ceil(L / _CAND_STEP_M))) + 1)
        # take = round(linspace(0, n − 1, c)), unique (numpy's formula: t · (n − 1)/(c − 1),
        # last = n − 1 exactly); an edge of one sample keeps it
        rep = np.repeat(np.arange(n_e), c)
        first_of = np.zeros(n_e + 1, dtype=np.int64)
        np.cumsum(c, out=first_of[1:])
        t = np.arange(len(rep)) - first_of[rep]
        step = (n - 1) / np.maximum(c - 1, 1)
        y = t * step[rep]
        last = first_of[1:] - 1
        y[last] = (n - 1).astype(np.float64)
        take = np.rint(y).astype(np.int64)
        new = np.ones(len(take), dtype=bool)
        new[1:] = take[1:] != take[:-1]
        new[first_of[:-1]] = True
        g = g_all[o[rep[new]] + take[new]]
        e_g = rep[new]
        # arc length of each step inside an edge (steps across edges are dropped)
        inside = e_g[1:] == e_g[:-1]
        chord = np.linalg.norm(np.diff(g[:, :2], axis=0), axis=1)[inside]
        half = np.abs(_wrap(np.diff(g[:, 2])))[inside] / 2.0
        fac = np.where(half > 1e-9, half / np.maximum(np.sin(half), 1e-300), 1.0)
        ds = chord * fac
        # bisector heading where an edge starts with another heading than the previous ended
        start_at = np.flatnonzero(np.r_[True, ~inside])          # first sample of each edge
        end_at = np.r_[start_at[1:] - 1, len(g) - 1]               # last sample of each edge
        if len(start_at) > 1:
            if np.all(end_at[:-1] > start_at[:-1]):
                prev = g[end_at[:-1], 2]
                d = _wrap(g[start_at[1:], 2] - prev)
                fix = np.abs(d) > 1e-9
                g[start_at[1:][fix], 2] = prev[fix] + d[fix] / 2.0
            else:                      # an edge of one sample: its end is its (fixed) start
                for k in range(1, len(start_at)):
                    prev_h = g[end_at[k - 1], 2]
                    d1 = float(_wrap(np.array(g[start_at[k], 2] - prev_h)))
                    if abs(d1) > 1e-9:
                        g[start_at[k], 2] = prev_h + d1 / 2.0
        # bodies: every edge without its last sample, the last edge whole
        body = np.ones(len(g), dtype=bool)
        body[end_at[:-1]] = False
        cand = g[body]
        edge_of = e_g[body]
        s = np.concatenate([[0.0], np.cumsum(ds)])
        # drop consecutive duplicates (zero-length pieces), keeping the final goal pose
        dup = np.zeros(len(cand), dtype=bool)
        dup[1:] = np.linalg.norm(np.diff(cand[:, :2], axis=0), axis=1) < 1e-9
        if len(cand) > 2 and dup[-1]:
            dup[-1] = False
            dup[-2] = True
        dup[0] = False
        return cand[~dup], edge_of[~dup], s[~dup]

    def _evaluate(self, fan: _Fan, cand: NDArray[np.float64], s: NDArray[np.float64],
                  clear: NDArray[np.float64], pos: NDArray[np.int64], tol: float
                  ) -> NDArray[np.bool_]:
        """Validity of the connections fan.i → fan.js[pos] at tolerance tier tol."""
        if math.isinf(tol):            # the ∞ tier: up to 2πr longer than the roadmap arc
            slack = 2 * math.pi * self.r
            ok: NDArray[np.bool_] = fan.length[pos] <= fan.arc[pos] * (1 + 1e-6) + 1e-6 + slack
        else:
            ok = fan.short[pos]
        if not ok.any():
            return ok
        idx = pos[ok]
        fan.build(self, idx)
        good = fan.inb[idx].copy()
        raw_min = fan.raw_min[idx]
        if self.index is not None:
            # run-wide requirement (necessary for the pointwise one below, and cheap): GEOS's
            # dwithin(req) is distance <= req, and req <= the index's cap
            req = np.maximum(self.p.d_min_m + _HARD_MARGIN_M,
                             np.minimum(self.p.d_safe_m, raw_min) - tol)
            good &= ~(fan.dist[idx] <= req)
            # pointwise requirement, where the run's clearance varies (below d_safe somewhere)
            if math.isfinite(tol):
                sub = np.flatnonzero(good & (raw_min < self.p.d_safe_m))
                if len(sub):
                    good[sub[self._local_fails(fan, s, clear, idx[sub], tol)]] = False
        ok[ok] = good
        return ok

    def _local_fails(self, fan: _Fan, s: NDArray[np.float64], clear: NDArray[np.float64], pos: NDArray[np.int64], tol: float
                     ) -> NDArray[np.int64]:
        """Pointwise clearance tier: every sample of a connection i → j (every
        `_LOCAL_STEP_M`) must keep min(d_safe, the roadmap's clearance within ±`_LOCAL_WIN_M`
        of the matching arc position) − tol. A run-wide minimum would let a long shortcut drop
        to the lowest clearance of the run everywhere (e.g. off a gap's centreline). Returns
        the indices into pos of the connections that fail."""
        i = fan.i
        pts, off = dubins.sample_batch(fan.a[pos], fan.word[pos], fan.segs[pos],
                                       turn_radius_m=self.r, step_m=_LOCAL_STEP_M)
        cnt = np.diff(off)
        owner = np.repeat(np.arange(len(pos)), cnt)
        k = np.arange(len(pts)) - np.repeat(off[:-1], cnt)
        frac = k / np.maximum(cnt[owner] - 1, 1)
        s_pt = s[i] + frac * (s[fan.js[pos]][owner] - s[i])
        loc = self._clear_local(s, clear)
        req = np.maximum(self.p.d_min_m + _HARD_MARGIN_M,
                         np.minimum(self.p.d_safe_m, np.interp(s_pt, s, loc)) - tol)
        assert self.index is not None          # only called when there are obstacles
        near = self.index.point_distances(pts, req, floor=self.p.d_min_m + _HARD_MARGIN_M) <= req
        return np.unique(owner[near])

    def _clear_local(self, s: NDArray[np.float64], clear: NDArray[np.float64]) -> NDArray[np.float64]:
        """min of the roadmap clearance within ±_LOCAL_WIN_M of arc length (cached per path)."""
        if self._loc_key is not clear:
            lo = np.searchsorted(s, s - _LOCAL_WIN_M, side="left")
            hi = np.searchsorted(s, s + _LOCAL_WIN_M, side="right")
            # sparse table range-minimum (vectorised)
            table = [clear]
            w = 1
            while 2 * w <= len(clear):
                prev = table[-1]
                table.append(np.minimum(prev[:-w], prev[w:]))
                w *= 2
            length = np.maximum(hi - lo, 1)
            lev = np.floor(np.log2(length)).astype(np.int64)
            out = np.empty(len(clear))
            for L in np.unique(lev).tolist():
                m = lev == L
                t = table[L]
                span = 1 << L
                out[m] = np.minimum(t[lo[m]], t[np.maximum(hi[m] - span, lo[m])])
            self._loc = out
            self._loc_key = clear
        return self._loc

    def _best_from(self, fan: _Fan, cand: NDArray[np.float64], s: NDArray[np.float64], clear: NDArray[np.float64], tol: float
                   ) -> tuple[int, float, int, NDArray[np.float64]] | None:
        """The farthest valid coarse target, then the farthest valid refinement target in the
        gap after it (if any): (j, length, word, segments) or None."""
        nc = fan.n_coarse
        ok = self._evaluate(fan, cand, s, clear, np.arange(nc), tol)
        valid = np.flatnonzero(ok)
        if not len(valid):
            return None
        k = int(valid[-1])
        if k + 1 < nc:
            mids = np.arange(nc + fan.mid_off[k], nc + fan.mid_off[k + 1])
            if len(mids):
                v2 = np.flatnonzero(self._evaluate(fan, cand, s, clear, mids, tol))
                if len(v2):
                    k = int(mids[v2[-1]])
        return int(fan.js[k]), float(fan.length[k]), int(fan.word[k]), fan.segs[k]
