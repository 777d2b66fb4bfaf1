"""Path smoothing (paper §3.3): a curvature-bounded (≤ 1/r) path that follows the roadmap path.

The A* path has heading jumps at polygon vertices and V′ corners. We resample it every
`_CAND_STEP_M` = 0.5 m into candidate waypoints with local tangent headings (bisector headings at
kinks) and join waypoints by shortest Dubins curves, greedily from the start: from the current
waypoint i we try candidates j = i+1, i+2, i+4, … and the goal, refine between the farthest
valid one and the next, and keep the farthest valid j. A connection i → j is valid when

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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray

from planner import dubins
from planner.geometry import collision_step_m, dubins_polylines, split_pieces
from planner.types import PlannerParams

_CAND_STEP_M = 0.5
_TIERS_M = (0.05, 0.5, math.inf)
_HARD_MARGIN_M = 0.015    # coarse-sample chord error (≤ 0.01 m) + slack
_FINAL_MARGIN_M = 1e-6
_LOCAL_STEP_M = 0.5       # pointwise clearance tier: sample spacing of a connection (m)
_LOCAL_WIN_M = 1.0        # ... compared with the roadmap clearance within ± this arc length (m)
_PIECE_M = 10.0           # clearance queries cut curves into pieces this long (tight envelopes)


@dataclass(frozen=True)
class SmoothResult:
    ok: bool
    poses: NDArray[np.float64]       # (N, 3) final samples (empty if not ok)
    cost: float | None               # sum of the Dubins lengths (m)
    fail_edge: int                   # index into the raw edge list where it failed (-1: none)


def _wrap(a: NDArray[np.float64]) -> NDArray[np.float64]:
    return (a + np.pi) % (2 * np.pi) - np.pi


class Smoother:
    def __init__(self, polys: NDArray[np.object_], params: PlannerParams, in_bounds) -> None:  # type: ignore[no-untyped-def]
        self.polys = polys
        self.tree = shapely.STRtree(polys) if len(polys) else None
        self.p = params
        self.r = params.turn_radius_m
        self.step = collision_step_m(self.r)
        self.in_bounds = in_bounds
        self._loc_key = None
        self._loc = np.empty(0)

    # -- clearance ------------------------------------------------------------------------
    def _clear_points(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        out = np.full(len(xy), np.inf)
        if self.tree is None or not len(xy):
            return out
        idx, dist = self.tree.query_nearest(shapely.points(xy), max_distance=self.p.d_safe_m,
                                            return_distance=True, all_matches=False)
        out[idx[0]] = dist
        return out

    # -- main -----------------------------------------------------------------------------
    def smooth(self, raw: list[NDArray[np.float64]]) -> SmoothResult:
        cand, edge_of, s = self._candidates(raw)
        m = len(cand)
        if m < 2:                      # start == goal: the empty motion
            first, last = raw[0][0], raw[-1][-1]
            return SmoothResult(True, np.stack([first, last]), 0.0, -1)
        clear = np.minimum(self._clear_points(cand[:, :2]), self.p.d_safe_m)
        way = [0]
        pieces: list[tuple[int, int, float, int, NDArray[np.float64]]] = []
        i = 0
        while i < m - 1:
            best = None
            for tol in _TIERS_M:
                best = self._best_from(cand, s, clear, i, tol)
                if best is not None:
                    break
            if best is None:
                return SmoothResult(False, np.empty((0, 3)), None, int(edge_of[i]))
            j, length, word, segs = best
            pieces.append((i, j, length, word, segs))
            way.append(j)
            i = j
        starts = cand[[p[0] for p in pieces]]
        words = np.array([p[3] for p in pieces], dtype=np.int8)
        segs = np.array([p[4] for p in pieces], dtype=np.float64).reshape(-1, 3)
        pts, off = dubins.sample_batch(starts, words, segs, turn_radius_m=self.r,
                                       step_m=self.p.sample_step_m)
        # exact clearance of the final samples, piece by piece (> d_min + 1e-6 m)
        bad = np.empty(0, dtype=np.int64)
        if self.tree is not None:
            bits, owner = split_pieces(pts[:, :2], off, _PIECE_M)
            near = self.tree.query(bits, predicate="dwithin",
                                   distance=self.p.d_min_m + _FINAL_MARGIN_M)
            bad = np.unique(owner[near[0]])
        if len(bad):
            return SmoothResult(False, np.empty((0, 3)), None, int(edge_of[pieces[bad[0]][0]]))
        keep = np.ones(len(pts), dtype=bool)
        keep[off[1:-1]] = False          # drop each later piece's first (duplicate) sample
        out = pts[keep].copy()
        out[0] = cand[0]
        out[-1] = cand[-1]
        out[:, 2] = _wrap(out[:, 2])
        out[0, 2] = cand[0, 2]
        out[-1, 2] = cand[-1, 2]
        if not self.in_bounds(out[:, :2]).all():
            return SmoothResult(False, np.empty((0, 3)), None, int(edge_of[0]))
        cost = float(sum(p[2] for p in pieces))
        return SmoothResult(True, out, cost, -1)

    def _candidates(self, raw: list[NDArray[np.float64]]
                    ) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64]]:
        """Candidate waypoints, the raw edge of each, and their roadmap arc length s (m).

        Arc length per sample step: chord · (Δψ/2) / sin(Δψ/2), exact on straights and arcs."""
        parts, eidx, arcs = [], [], []
        prev_end_h = None
        for k, g in enumerate(raw):
            g = g.copy()
            if len(g) >= 2:
                L = np.linalg.norm(np.diff(g[:, :2], axis=0), axis=1).sum()
                n = max(1, int(math.ceil(L / _CAND_STEP_M)))
                take = np.unique(np.linspace(0, len(g) - 1, min(len(g), n + 1)).round()
                                 ).astype(np.int64)
                g = g[take]
            chord = np.linalg.norm(np.diff(g[:, :2], axis=0), axis=1)
            half = np.abs(_wrap(np.diff(g[:, 2]))) / 2.0
            fac = np.where(half > 1e-9, half / np.maximum(np.sin(half), 1e-300), 1.0)
            ds = chord * fac
            arcs.append(ds if k == len(raw) - 1 else ds)
            if prev_end_h is not None:
                d = float(_wrap(np.array(g[0, 2] - prev_end_h)))
                if abs(d) > 1e-9:
                    g[0, 2] = prev_end_h + d / 2.0
            prev_end_h = g[-1, 2]
            body = g if k == len(raw) - 1 else g[:-1]
            parts.append(body)
            eidx.append(np.full(len(body), k, dtype=np.int64))
        cand = np.concatenate(parts)
        edge_of = np.concatenate(eidx)
        # every edge contributes all its steps: body of edge k ends where edge k+1 starts
        s = np.concatenate([[0.0], np.cumsum(np.concatenate(arcs))])
        # drop consecutive duplicates (zero-length pieces), keeping the final goal pose
        dup = np.zeros(len(cand), dtype=bool)
        dup[1:] = np.linalg.norm(np.diff(cand[:, :2], axis=0), axis=1) < 1e-9
        if len(cand) > 2 and dup[-1]:
            dup[-1] = False
            dup[-2] = True
        dup[0] = False
        return cand[~dup], edge_of[~dup], s[~dup]

    def _evaluate(self, cand, s, clear, i: int, js: NDArray[np.int64], tol: float):  # type: ignore[no-untyped-def]
        a = np.broadcast_to(cand[i], (len(js), 3))
        b = cand[js]
        length, word, segs = dubins.shortest_lengths(a, b, turn_radius_m=self.r)
        arc = s[js] - s[i]
        slack = 2 * math.pi * self.r if math.isinf(tol) else 0.0
        ok = length <= arc * (1 + 1e-6) + 1e-6 + slack
        if not ok.any():
            return ok, length, word, segs
        idx = np.flatnonzero(ok)
        pts, off = dubins_polylines(a[idx], word[idx], segs[idx], turn_radius_m=self.r,
                                    step_m=self.step)
        inb = self.in_bounds(pts)
        if not inb.all():
            badp = np.repeat(np.arange(len(idx)), np.diff(off))[~inb]
            ok[idx[np.unique(badp)]] = False
        # run-wide requirement (necessary for the pointwise one below, and cheap)
        run_min = np.minimum.accumulate(clear[i:])
        raw_min = run_min[js[idx] - i]
        req = np.maximum(self.p.d_min_m + _HARD_MARGIN_M,
                         np.minimum(self.p.d_safe_m, raw_min) - tol)
        if self.tree is not None:
            pieces, owner = split_pieces(pts, off, _PIECE_M)
            near = self.tree.query(pieces, predicate="dwithin", distance=req[owner])
            ok[idx[np.unique(owner[near[0]])]] = False
        # pointwise requirement, where the run's clearance varies (below d_safe somewhere)
        if self.tree is not None and math.isfinite(tol):
            varies = np.zeros(len(ok), dtype=bool)
            varies[idx] = raw_min < self.p.d_safe_m
            sub = ok & varies
            if sub.any():
                self._local_clearance(cand, s, clear, i, js, tol, sub, length, word, segs)
                ok &= sub | ~varies
        return ok, length, word, segs

    def _local_clearance(self, cand, s, clear, i: int, js, tol: float, ok, length, word,  # type: ignore[no-untyped-def]
                         segs) -> None:
        """Pointwise clearance tier: every sample of a connection i → j (every
        `_LOCAL_STEP_M`) must keep min(d_safe, the roadmap's clearance within ±`_LOCAL_WIN_M`
        of the matching arc position) − tol. A run-wide minimum would let a long shortcut drop
        to the lowest clearance of the run everywhere (e.g. off a gap's centreline)."""
        idx = np.flatnonzero(ok)
        if not len(idx):
            return
        a = np.broadcast_to(cand[i], (len(idx), 3))
        pts, off = dubins.sample_batch(a, word[idx], segs[idx], turn_radius_m=self.r,
                                       step_m=_LOCAL_STEP_M)
        cnt = np.diff(off)
        owner = np.repeat(np.arange(len(idx)), cnt)
        k = np.arange(len(pts)) - np.repeat(off[:-1], cnt)
        frac = k / np.maximum(cnt[owner] - 1, 1)
        s_pt = s[i] + frac * (s[js[idx]][owner] - s[i])
        loc = self._clear_local(s, clear)
        req = np.maximum(self.p.d_min_m + _HARD_MARGIN_M,
                         np.minimum(self.p.d_safe_m, np.interp(s_pt, s, loc)) - tol)
        near = self.tree.query(shapely.points(pts[:, :2]), predicate="dwithin", distance=req)
        ok[idx[np.unique(owner[near[0]])]] = False

    def _clear_local(self, s, clear):  # type: ignore[no-untyped-def]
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

    def _best_from(self, cand, s, clear, i: int, tol: float):  # type: ignore[no-untyped-def]
        m = len(cand)
        js = [i + (1 << k) for k in range(0, 64) if i + (1 << k) < m - 1]
        js.append(m - 1)
        js_a = np.unique(np.array(js, dtype=np.int64))
        ok, length, word, segs = self._evaluate(cand, s, clear, i, js_a, tol)
        valid = np.flatnonzero(ok)
        if not len(valid):
            return None
        k = int(valid[-1])
        pick = (int(js_a[k]), float(length[k]), int(word[k]), segs[k])
        if k + 1 < len(js_a) and js_a[k + 1] - js_a[k] > 1:
            lo, hi = int(js_a[k]), int(js_a[k + 1])
            mid = np.unique(np.linspace(lo, hi, 10).round().astype(np.int64)[1:-1])
            mid = mid[(mid > lo) & (mid < hi)]
            if len(mid):
                ok2, l2, w2, s2 = self._evaluate(cand, s, clear, i, mid, tol)
                v2 = np.flatnonzero(ok2)
                if len(v2):
                    q = int(v2[-1])
                    pick = (int(mid[q]), float(l2[q]), int(w2[q]), s2[q])
        return pick
