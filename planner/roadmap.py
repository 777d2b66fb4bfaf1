"""The V–V roadmap R: nodes, edge generation for the four cases of §3.2, e_s / e_g, V′ (Alg. 2).

Nodes carry (x, y, ψ). Node 0 is n_s, node 1 is n_g. Boundary nodes n_B: every vertex of every
ring of b, in both travel directions (+1: obstacle to port, heading = the ring's tangent, i.e.
the bisector of the two adjacent edge directions; −1: the reverse). V′ is a DIRECTED graph:
one node per directed V′ segment u → v, at v with the heading of u → v, continuing only to
v → w with w ≠ u (no reversal on the spot — a position-only V′ node let A* turn back on V′, a
motion no vessel can make, and the smoother then rejected the path; PlannerOptions.
directed_vprime = False, the paper variant, allows w = u like the paper's undirected V′).
Ports (entry points n_{B,V′} on ∂b, relief-boundary crossings) are such directed nodes; V′ nodes inside the relief
region SG are joined to n_s and n_g by Dubins curves (§3.4: a start inside b joins V′ there).

Edges (directed; cost = length in metres; every edge is validity-checked before it enters R):
- case 1: along ∂b between adjacent vertices, in the travel direction (these lie ON ∂b: only the
  operating-area bounds are checked);
- case 2: straight bitangents between convex vertices p_i, p_j (of different groups or of the
  same group when b is concave / holey) whose line is a supporting line at both ends (both
  neighbours of each end on the same side); the side gives the travel direction at each end;
  checked against B′;
- case 3: Dubins curves between ports of different points (out-port → in-port);
- case 4: Dubins curves between ports and the convex boundary vertices whose line to the port
  is a supporting line at the vertex (tangent boundary nodes), both ways;
- e_s / e_g: Dubins curves n_s → tangent boundary nodes (supporting line from n_s), n_s → every
  port, tangent boundary nodes → n_g, every port → n_g, and n_s → n_g directly; plus n_s / n_g
  ↔ EVERY boundary node within d_SG of them (a start inside b has no supporting line to its own
  b — docking). The manoeuvre nodes of a boxed-in n_s / n_g (planner/escape.py) take part in
  e_s / e_g (tangent nodes, ports, the direct curves) like n_s / n_g. Restricting
  e_s / e_g to TANGENT boundary nodes (instead of every n_B) follows the visibility-graph
  argument that the last straight piece of an optimal approach to a convex vertex is a
  supporting line; it cuts the Dubins checks by ~30× and is the same rule in batch and anytime
  (PlannerOptions.terminal_edges = "all", the paper variant: Dubins to every n_B, Alg. 2 l.7–8);
- V′ pieces: straight, in the direction of travel, checked against K of their group only (they
  lie in b); V′ bridges outside b (voronoi.py) are checked against B′.

Every edge is a pure function of its two end nodes and the global collision geometry, so the
anytime roadmap restricted to its added groups equals the batch roadmap restricted to them.
Dubins curves are checked as polylines sampled at `collision_step_m(r)` (chord error ≤ 0.01 m,
covered by the buffer margin).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from planner import dubins
from planner.geometry import (
    CollisionChecker,
    DubinsLayout,
    Obstacles,
    collision_step_m,
    dubins_polylines,
)
from planner.types import PlannerParams, Pose2D
from planner.voronoi import VPrime, build_vprime

Cancel = Callable[[], bool]


def _never() -> bool:
    return False


KIND_STRAIGHT = 0
KIND_DUBINS = 1

_TAN_TOL = 1e-9
_DUBINS_CHUNK = 600       # Dubins candidates per collision batch (termination checked between)
_CHECK_SUB = 200          # ... checked this many at a time (polled between; same edges)
_SEGMENT_CHUNK = 500      # bitangent segments per collision batch (the same; 2000 took
                          # 6–24 ms on a 1000-object map, past a deadline)
_TANGENCY_PAIRS = 50_000   # vertex pairs per tangency batch (the same; two tests of ~1-2 ms)


def tangency(p: NDArray[np.float64], a: NDArray[np.float64], c: NDArray[np.float64],
             q: NDArray[np.float64]) -> tuple[NDArray[np.bool_], NDArray[np.int8]]:
    """Supporting-line test at vertices p (n, 2) (neighbours a, c) for lines towards q (m, 2).

    Returns (supporting (n, m), side (n, m)): side = +1 when both neighbours are LEFT of the
    directed line p → q (the obstacle is to port when travelling p → q), −1 when right.
    """
    # same arithmetic as with d = q − p (n, m, 2), without building the 3-D temporaries
    dx = q[None, :, 0] - p[:, None, 0]
    dy = q[None, :, 1] - p[:, None, 1]
    ua = a - p
    uc = c - p
    sa = dx * ua[:, 1:2] - dy * ua[:, 0:1]
    sc = dx * uc[:, 1:2] - dy * uc[:, 0:1]
    tol = np.abs(dx)
    tol += np.abs(dy)
    tol += 1.0
    tol *= _TAN_TOL
    ntol = -tol
    left = (sa >= ntol) & (sc >= ntol) & ((sa > tol) | (sc > tol))
    right = (sa <= tol) & (sc <= tol) & ((sa < ntol) | (sc < ntol))
    side = np.where(left, 1, -1).astype(np.int8)
    return left | right, side


@dataclass
class _Vertices:
    """Convex boundary vertices (candidate tangent points) of the groups added so far."""

    xy: list[NDArray[np.float64]] = field(default_factory=list)
    prev: list[NDArray[np.float64]] = field(default_factory=list)
    nxt: list[NDArray[np.float64]] = field(default_factory=list)
    node_plus: list[NDArray[np.int64]] = field(default_factory=list)
    node_minus: list[NDArray[np.int64]] = field(default_factory=list)
    ring: list[NDArray[np.int64]] = field(default_factory=list)
    local: list[NDArray[np.int64]] = field(default_factory=list)
    ring_len: list[NDArray[np.int64]] = field(default_factory=list)

    def arrays(self) -> dict[str, NDArray[Any]]:
        if not self.xy:
            z2 = np.empty((0, 2))
            zi = np.empty(0, dtype=np.int64)
            return dict(xy=z2, prev=z2, nxt=z2, node_plus=zi, node_minus=zi, ring=zi,
                        local=zi, ring_len=zi)
        return {k: np.concatenate(getattr(self, k)) for k in
                ("xy", "prev", "nxt", "node_plus", "node_minus", "ring", "local", "ring_len")}


@dataclass
class _Pending:
    """Snapshots of one add_groups(defer_links=True) step for add_pending."""

    new_v: dict[str, NDArray[Any]]
    old_v: dict[str, NDArray[Any]]
    old_ports: dict[str, NDArray[Any]]
    new_port_start: int
    all_v: dict[str, NDArray[Any]]
    all_ports: dict[str, NDArray[Any]]


@dataclass
class EdgeBatch:
    src: NDArray[np.int64]
    dst: NDArray[np.int64]
    cost: NDArray[np.float64]
    kind: NDArray[np.int8]
    word: NDArray[np.int8]
    seg: NDArray[np.float64]


class Roadmap:
    """Incrementally built roadmap (one group at a time, Alg. 3; all at once for Alg. 2)."""

    def __init__(self, obstacles: Obstacles, checker: CollisionChecker, params: PlannerParams,
                 start: Pose2D, goal: Pose2D, *, profile: dict[str, float],
                 clock: Callable[[], float]) -> None:
        self.obs = obstacles
        self.checker = checker
        self.params = params
        self.r = params.turn_radius_m
        self.step = collision_step_m(self.r)
        self.start = start
        self.goal = goal
        self.profile = profile
        self.clock = clock
        self._x: list[float] = [start.x, goal.x]
        self._y: list[float] = [start.y, goal.y]
        self._h: list[float] = [start.heading_rad, goal.heading_rad]
        self.nx = np.array(self._x)
        self.ny = np.array(self._y)
        self.nh = np.array(self._h)
        self.n_nodes = 2
        self.edges: list[EdgeBatch] = []
        self.n_edges = 0
        self.verts = _Vertices()
        self.n_rings = 0
        # ports: directed nodes with flags
        self.port_node: list[int] = []
        self.port_point_key: list[int] = []   # unique id of the port's point
        self.port_can_in: list[bool] = []
        self.port_can_out: list[bool] = []
        self.n_port_points = 0
        self.added_groups: list[int] = []
        self.start_nodes: list[int] = [0]      # n_s and its manoeuvre nodes (add_manoeuvres)
        self.goal_nodes: list[int] = [1]       # n_g and its manoeuvre nodes
        self.vprime_groups: set[int] = set()    # groups whose V′ is in R
        # V′ segments (k, 2, 2) per group, for snapshots (`voronoi_strips`)
        self.voronoi_blocks: list[NDArray[np.float64]] = []
        self.banned: set[int] = set()
        # Edge pruning bound (anytime): an edge whose through-cost lower bound is ≥ the best
        # roadmap cost so far cannot lie on a better path and is not generated.
        self.bound = math.inf
        self.local_m = params.d_sg_m   # e_s / e_g also to every boundary node this close
        self._direct_done = False
        self.cancelled: Cancel = _never
        self._relief_src: list[NDArray[np.int64]] = []   # n_s / n_g ↔ V′ nodes inside SG
        # edges between the nodes of a step's groups and the rest of R (bitangents, cases 3
        # and 4) deferred by add_groups(defer_links=True) until add_pending()
        self.pending: list[_Pending] = []
        self._relief_dst: list[NDArray[np.int64]] = []

    # -- nodes ------------------------------------------------------------------------------
    def _add_nodes(self, x: NDArray[np.float64], y: NDArray[np.float64],
                   h: NDArray[np.float64]) -> NDArray[np.int64]:
        ids = np.arange(self.n_nodes, self.n_nodes + len(x), dtype=np.int64)
        self._x.extend(x.tolist())
        self._y.extend(y.tolist())
        self._h.extend(h.tolist())
        self.n_nodes += len(x)
        return ids

    def _sync(self) -> None:
        if len(self.nx) != self.n_nodes:
            self.nx = np.array(self._x)
            self.ny = np.array(self._y)
            self.nh = np.array(self._h)

    def poses(self, ids: NDArray[np.int64]) -> NDArray[np.float64]:
        self._sync()
        return np.stack([self.nx[ids], self.ny[ids], self.nh[ids]], axis=1)

    # -- edges ------------------------------------------------------------------------------
    def _push(self, src: NDArray[np.int64] | list[int], dst: NDArray[np.int64] | list[int],
              cost: NDArray[np.float64], kind: int, word: NDArray[np.int8] | None = None,
              seg: NDArray[np.float64] | None = None) -> None:
        n = len(src)
        if not n:
            return
        src = np.asarray(src, dtype=np.int64)
        dst = np.asarray(dst, dtype=np.int64)
        cost = np.asarray(cost, dtype=np.float64)
        # no parallel edges: keep the cheapest per (src, dst) of this batch (a pair is only
        # ever generated in the batch that adds its later end node)
        key = src * (self.n_nodes + 1) + dst
        order = np.lexsort((cost, key))
        first = np.ones(n, dtype=bool)
        first[1:] = key[order][1:] != key[order][:-1]
        if not first.all():
            sel = np.sort(order[first])
            src, dst, cost = src[sel], dst[sel], cost[sel]
            word = None if word is None else np.asarray(word)[sel]
            seg = None if seg is None else np.asarray(seg)[sel]
            n = len(src)
        self.edges.append(EdgeBatch(
            src=np.asarray(src, dtype=np.int64), dst=np.asarray(dst, dtype=np.int64),
            cost=np.maximum(np.asarray(cost, dtype=np.float64), 1e-12),
            kind=np.full(n, kind, dtype=np.int8),
            word=np.zeros(n, np.int8) if word is None else np.asarray(word, np.int8),
            seg=np.zeros((n, 3)) if seg is None else np.asarray(seg, np.float64)))
        self.n_edges += n

    def _tick(self, stage: str, t0: float) -> float:
        t1 = self.clock()
        self.profile[stage] = self.profile.get(stage, 0.0) + (t1 - t0)
        return t1

    def _straight(self, src: NDArray[np.int64], dst: NDArray[np.int64], *, check: bool) -> None:
        """Add straight edges src → dst (after bounds and, if `check`, B′ validation)."""
        if not len(src):
            return
        self._sync()
        p = np.stack([self.nx[src], self.ny[src]], axis=1)
        q = np.stack([self.nx[dst], self.ny[dst]], axis=1)
        ok = self.checker.in_bounds(p) & self.checker.in_bounds(q)
        if check and ok.any():
            t0 = self.clock()
            idx = np.flatnonzero(ok)
            ok[idx] = self.checker.free_segments(p[idx], q[idx])
            self._tick("collision", t0)
        cost = np.linalg.norm(q - p, axis=1)
        self._push(src[ok], dst[ok], cost[ok], KIND_STRAIGHT)

    def _dubins(self, src: NDArray[np.int64], dst: NDArray[np.int64]) -> None:
        """Add Dubins edges src → dst in chunks, checking the termination condition between
        chunks (so an interrupted run returns promptly; added edges are always valid)."""
        src = np.asarray(src, dtype=np.int64)
        dst = np.asarray(dst, dtype=np.int64)
        for c0 in range(0, len(src), _DUBINS_CHUNK):
            if c0 and self.cancelled():
                return
            self._dubins_chunk(src[c0:c0 + _DUBINS_CHUNK], dst[c0:c0 + _DUBINS_CHUNK])

    def _dubins_chunk(self, src: NDArray[np.int64], dst: NDArray[np.int64]) -> None:
        """Add Dubins edges between node poses src → dst that are free of B′ and in bounds."""
        if not len(src):
            return
        a = self.poses(src)
        b = self.poses(dst)
        t0 = self.clock()
        if math.isfinite(self.bound):
            # a Dubins curve is at least as long as the straight line: pairs the bound prunes
            # with |a b| (a hair of slack for rounding) are pruned below too, without their
            # Dubins words (~60 % of the candidates on the RobotX field)
            chord = np.hypot(b[:, 0] - a[:, 0], b[:, 1] - a[:, 1])
            pre = (self._through_cost(a[:, :2], b[:, :2], chord)
                   < self.bound + 1e-9 * max(1.0, self.bound))
            if not pre.all():
                src, dst, a, b = src[pre], dst[pre], a[pre], b[pre]
                if not len(src):
                    self._tick("edges", t0)
                    return
        length, word, seg = dubins.shortest_lengths(a, b, turn_radius_m=self.r)
        if math.isfinite(self.bound):
            keep = self._through_cost(a[:, :2], b[:, :2], length) < self.bound
            if not keep.all():
                src, dst, a, b, length, word, seg = (src[keep], dst[keep], a[keep], b[keep],
                                                     length[keep], word[keep], seg[keep])
                if not len(src):
                    return
        ok = self._check_dubins(a, word, seg, t0)
        self._push(src[ok], dst[ok], length[ok], KIND_DUBINS, word[ok], seg[ok])

    def _check_dubins(self, a: NDArray[np.float64], word: NDArray[np.int8],
                      seg: NDArray[np.float64], t0: float) -> NDArray[np.bool_]:
        """Validity (bounds, B′) of the Dubins curves from poses a, checked `_CHECK_SUB`
        curves at a time, polling the termination condition between them: when it fires, the
        curves not checked are invalid here (dropped)."""
        ok = np.zeros(len(a), dtype=bool)
        for c0 in range(0, len(a), _CHECK_SUB):
            if c0 and self.cancelled():
                break
            sl = slice(c0, c0 + _CHECK_SUB)
            ok[sl], t0 = self._check_some(a[sl], word[sl], seg[sl], t0)
        return ok

    def _check_some(self, a: NDArray[np.float64], word: NDArray[np.int8],
                    seg: NDArray[np.float64], t0: float) -> tuple[NDArray[np.bool_], float]:
        """Validity (bounds, B′) of the Dubins curves from poses a (and the clock after).

        First a probe: two samples per segment (DubinsLayout.probe, vertices of the full
        polylines) against the refined B′ polygons (`CollisionChecker.inside`); a curve with
        one inside is invalid. Most candidates are (~90 % on the RobotX field; the probe finds
        ~80 % of them), and the probe costs a fraction of their full polylines. The others are
        sampled in full and checked as before: the same answers."""
        lay = DubinsLayout(a, word, seg, turn_radius_m=self.r, step_m=self.step)
        if self.checker.indexed():
            # every group refined, few groups: the full polylines against the compiled B′
            # indices at once (no probe: a curve with a probe inside B′ crosses ∂B′ or lies
            # inside, which the whole-line test finds at its first hit)
            pts, off = lay.polylines()
            t0 = self._tick("edges", t0)
            ok = np.logical_and.reduceat(self.checker.in_bounds(pts), off[:-1])
            return self.checker.free_indexed(pts, off, ok), self._tick("collision", t0)
        probe, owner = lay.probe()
        t0 = self._tick("edges", t0)
        live = np.ones(len(a), dtype=bool)
        live[owner[self.checker.inside(probe)]] = False
        t0 = self._tick("collision", t0)
        idx = np.flatnonzero(live)
        ok = np.zeros(len(a), dtype=bool)
        if not len(idx):
            return ok, t0
        pts, off = (lay if len(idx) == len(a) else lay.take(idx)).polylines()
        t0 = self._tick("edges", t0)
        inb = self.checker.in_bounds(pts)
        counts = np.diff(off)
        sub_ok = np.ones(len(idx), dtype=bool)
        if not inb.all():
            sub_ok[np.repeat(np.arange(len(idx)), counts)[~inb]] = False
        ok[idx] = self._free_sampled(pts, off, counts, sub_ok)
        return ok, self._tick("collision", t0)

    def _free_sampled(self, pts: NDArray[np.float64], off: NDArray[np.int64],
                      counts: NDArray[np.int64], ok: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """B′ check of the sampled curves still `ok` (in bounds)."""
        if ok.any():
            if ok.all():
                ok = self.checker.free_polylines(pts, off)
            else:
                idx = np.flatnonzero(ok)
                sel = np.repeat(ok, counts)
                sub_off = np.concatenate([[0], np.cumsum(counts[idx])])
                ok[idx] = self.checker.free_polylines(pts[sel], sub_off)
        return ok

    def _through_cost(self, p: NDArray[np.float64], q: NDArray[np.float64],
                      length: NDArray[np.float64]) -> NDArray[np.float64]:
        """Lower bound on any start→goal path using edge p → q: |n_s p| + length + |q n_g|."""
        return (np.hypot(p[:, 0] - self.start.x, p[:, 1] - self.start.y) + length
                + np.hypot(q[:, 0] - self.goal.x, q[:, 1] - self.goal.y))

    # -- building ---------------------------------------------------------------------------
    def add_direct(self) -> None:
        """Alg. 2/3: the direct Dubins curve n_s → n_g (and between the manoeuvre nodes)."""
        if not self._direct_done:
            self._direct_done = True
            s = np.array(self.start_nodes, dtype=np.int64)
            g = np.array(self.goal_nodes, dtype=np.int64)
            self._dubins(np.repeat(s, len(g)), np.tile(g, len(s)))

    def add_manoeuvres(self, terminal: int, turn: NDArray[np.float64], arc_m: NDArray[np.float64],
                       straight_m: NDArray[np.float64]) -> int:
        """Manoeuvre nodes of a constrained terminal (planner/escape.py `manoeuvres`): for n_s
        the end states of the motions 'arc, then straight' from n_s, joined from n_s by that
        motion; for n_g (motions computed from the REVERSED goal pose) the states from which
        'straight, then arc' ends at n_g. They take part in e_s / e_g like n_s / n_g. Motions
        that are not free of B′ and inside the bounds are dropped. Returns how many were added."""
        if not len(turn):
            return 0
        r = self.r
        t = self.start if terminal == 0 else self.goal
        probe = np.repeat([[t.x, t.y, t.heading_rad + (0.0 if terminal == 0 else math.pi)]],
                          len(turn), axis=0)
        zero = np.zeros_like(arc_m)
        # end pose of each prefix 'arc, then straight' from the probe pose (n_s, or reversed n_g)
        pts, off = dubins.sample_batch(probe, np.where(turn > 0, 0, 1).astype(np.int8),
                                       np.stack([arc_m, straight_m, zero], axis=1),
                                       turn_radius_m=r, step_m=1.0)
        e = pts[off[1:] - 1]
        if terminal == 0:
            starts, ends = probe, e
            words = np.where(turn > 0, 0, 1).astype(np.int8)          # LSL / RSR
            segs = np.stack([arc_m, straight_m, zero], axis=1)
        else:
            starts = ends = np.column_stack([e[:, 0], e[:, 1], e[:, 2] + math.pi])
            words = np.where(turn > 0, 1, 0).astype(np.int8)          # reversed: RSR / LSL
            segs = np.stack([zero, straight_m, arc_m], axis=1)
        pl, po = dubins_polylines(starts, words, segs, turn_radius_m=r, step_m=self.step)
        ok = np.ones(len(turn), dtype=bool)
        inb = self.checker.in_bounds(pl)
        if not inb.all():
            ok[np.repeat(np.arange(len(turn)), np.diff(po))[~inb]] = False
        idx = np.flatnonzero(ok)
        if len(idx):
            sel = np.repeat(ok, np.diff(po))
            sub = np.concatenate([[0], np.cumsum(np.diff(po)[idx])])
            ok[idx] = self.checker.free_polylines(pl[sel], sub)
        if not ok.any():
            return 0
        nodes = self._add_nodes(ends[ok, 0], ends[ok, 1], ends[ok, 2])
        length = segs[ok].sum(axis=1)
        if terminal == 0:
            self._push(np.zeros(len(nodes), np.int64), nodes, length, KIND_DUBINS, words[ok],
                       segs[ok])
            self.start_nodes.extend(nodes.tolist())
        else:
            self._push(nodes, np.ones(len(nodes), np.int64), length, KIND_DUBINS, words[ok],
                       segs[ok])
            self.goal_nodes.extend(nodes.tolist())
        return len(nodes)

    def add_groups(self, gids: list[int], cancelled: Cancel = _never, *,
                   vprime: bool | set[int] = True, defer_links: bool = False) -> bool:
        """Add groups (their nodes and every edge to what is in R already). Returns False if
        `cancelled()` fired between stages (the roadmap is then partially extended but every
        edge in it is still valid).

        `vprime`: build the V′ of every added group (True), of none (False) or of the groups in
        the set; a group's V′ can be added later with `add_vprime` (same edges in the end).
        `defer_links` (fast first path, issue 13 part 3): add now only the nodes, ∂b (case 1),
        V′, the relief edges and e_s / e_g; the bitangents and the port Dubins curves (cases
        2–4: most of the candidates) wait for `add_pending`, which adds exactly the edges this
        call would have added (less those the bound c set in between prunes)."""
        self.cancelled = cancelled
        t0 = self.clock()
        old_v = self.verts.arrays()
        old_ports = self._port_arrays()
        new_v = _Vertices()
        new_port_start = len(self.port_node)
        self.checker.refine(gids)
        t0 = self._tick("buffer", t0)
        new_bn: list[NDArray[np.int64]] = []
        case1_src: list[NDArray[np.int64]] = []
        case1_dst: list[NDArray[np.int64]] = []
        for g in gids:
            grp = self.obs.group(g)
            for ring in grp.rings:
                n = len(ring.xy)
                plus = self._add_nodes(ring.xy[:, 0], ring.xy[:, 1], ring.heading_rad)
                minus = self._add_nodes(ring.xy[:, 0], ring.xy[:, 1],
                                        ring.heading_rad + math.pi)
                new_bn.append(np.concatenate([plus, minus]))
                nxt = np.roll(np.arange(n), -1)
                case1_src += [plus, minus[nxt]]
                case1_dst += [plus[nxt], minus]
                cv = np.flatnonzero(ring.convex)
                rid = self.n_rings
                self.n_rings += 1
                new_v.xy.append(ring.xy[cv])
                new_v.prev.append(np.roll(ring.xy, 1, axis=0)[cv])
                new_v.nxt.append(np.roll(ring.xy, -1, axis=0)[cv])
                new_v.node_plus.append(plus[cv])
                new_v.node_minus.append(minus[cv])
                new_v.ring.append(np.full(len(cv), rid, dtype=np.int64))
                new_v.local.append(cv.astype(np.int64))
                new_v.ring_len.append(np.full(len(cv), n, dtype=np.int64))
        t0 = self._tick("edges", t0)
        if not self._build_vprimes([g for g in gids if vprime is True
                                    or (vprime is not False and g in vprime)], cancelled):
            return False
        t0 = self._tick("voronoi", t0)
        if cancelled():
            return False
        if case1_src:
            self._straight(np.concatenate(case1_src), np.concatenate(case1_dst), check=False)
        nv = new_v.arrays()
        for name in ("xy", "prev", "nxt", "node_plus", "node_minus", "ring", "local",
                     "ring_len"):
            getattr(self.verts, name).append(nv[name])
        all_v = self.verts.arrays()
        if defer_links:
            self.pending.append(_Pending(nv, old_v, old_ports, new_port_start, all_v,
                                         self._port_arrays()))
        else:
            # case 2: bitangents new × old and new × new
            self._bitangents(nv, old_v, same=False)
            if cancelled():
                return False
            self._bitangents(nv, nv, same=True)
            if cancelled():
                return False
        # e_s / e_g to tangent boundary nodes of the new groups
        t0 = self.clock()
        self._sync()
        src_l: list[NDArray[np.int64]] = []
        dst_l: list[NDArray[np.int64]] = []
        if self.params.options.terminal_edges == "all":
            # Alg. 2 l.7–8 / Alg. 3 l.11–12 as written: e_s = Dubins(n_s, n_B) and
            # e_g = Dubins(n_B, n_g) to EVERY boundary node of the new groups
            bn_all = np.concatenate(new_bn) if new_bn else np.empty(0, np.int64)
            for sn in self.start_nodes:
                src_l.append(np.full(len(bn_all), sn, np.int64))
                dst_l.append(bn_all)
            for gn in self.goal_nodes:
                src_l.append(bn_all)
                dst_l.append(np.full(len(bn_all), gn, np.int64))
        elif len(nv["xy"]):
            s_nodes = np.array(self.start_nodes, dtype=np.int64)
            g_nodes = np.array(self.goal_nodes, dtype=np.int64)
            s_xy = np.stack([self.nx[s_nodes], self.ny[s_nodes]], axis=1)
            g_xy = np.stack([self.nx[g_nodes], self.ny[g_nodes]], axis=1)
            sup, side = tangency(nv["xy"], nv["prev"], nv["nxt"], s_xy)
            i, k = np.nonzero(sup.T)          # grouped by start-like node, then vertex
            arr = np.where(-side[k, i] > 0, nv["node_plus"][k], nv["node_minus"][k])
            src_l.append(s_nodes[i])
            dst_l.append(arr)
            sup, side = tangency(nv["xy"], nv["prev"], nv["nxt"], g_xy)
            i, k = np.nonzero(sup.T)
            dep = np.where(side[k, i] > 0, nv["node_plus"][k], nv["node_minus"][k])
            src_l.append(dep)
            dst_l.append(g_nodes[i])
        # ... and to EVERY boundary node (both directions) within d_SG of n_s / n_g: a start or
        # goal inside b (docking) has no supporting line to its own b.
        for bn in new_bn if self.params.options.terminal_edges == "tangent" else []:
            xy = np.stack([self.nx[bn], self.ny[bn]], axis=1) if len(bn) else np.empty((0, 2))
            near_s = bn[np.hypot(xy[:, 0] - self.start.x, xy[:, 1] - self.start.y) <= self.local_m]
            near_g = bn[np.hypot(xy[:, 0] - self.goal.x, xy[:, 1] - self.goal.y) <= self.local_m]
            src_l += [np.zeros(len(near_s), np.int64), near_g]
            dst_l += [near_s, np.ones(len(near_g), np.int64)]
        if not self._relief_and_port_edges(src_l, dst_l, old_ports, new_port_start, all_v, nv,
                                           t0, cancelled, links=not defer_links):
            return False
        self.added_groups.extend(gids)
        return True

    def add_pending(self, cancelled: Cancel = _never) -> bool:
        """The edges `add_groups(defer_links=True)` deferred: bitangents of the step's
        vertices with the vertices in R at that step and among themselves, and the port pairs
        of cases 3 and 4 as `_port_edges` forms them from the same snapshots. Returns False if
        `cancelled()` fired (what was added is valid; the rest is dropped)."""
        self.cancelled = cancelled
        while self.pending:
            pd = self.pending.pop(0)
            self._bitangents(pd.new_v, pd.old_v, same=False)
            if cancelled():
                return False
            self._bitangents(pd.new_v, pd.new_v, same=True)
            if cancelled():
                return False
            t0 = self.clock()
            new_ports = {k: a[pd.new_port_start:]
                         for k, a in pd.all_ports.items()}
            src_l, dst_l = self._link_pairs(pd.old_ports, new_ports, pd.all_ports, pd.all_v,
                                            pd.new_v)
            self._tick("edges", t0)
            if cancelled():
                return False
            if src_l:
                self._dubins(np.concatenate(src_l), np.concatenate(dst_l))
        return True

    def add_vprime(self, gids: list[int], cancelled: Cancel = _never) -> bool:
        """Add the V′ of groups already in R (added with vprime=False): its nodes and pieces,
        its ports with their e_s / e_g, case-3 and case-4 edges, and the relief edges. Together
        with the earlier add_groups call this gives the same edges as adding the group with
        its V′ at once (a pair of nodes is generated when the later of the two is added)."""
        self.cancelled = cancelled
        t0 = self.clock()
        old_ports = self._port_arrays()
        new_port_start = len(self.port_node)
        if not self._build_vprimes(gids, cancelled):
            return False
        t0 = self._tick("voronoi", t0)
        if cancelled():
            return False
        return self._relief_and_port_edges([], [], old_ports, new_port_start,
                                           self.verts.arrays(), _Vertices().arrays(), t0,
                                           cancelled)

    def _build_vprimes(self, gids: list[int], cancelled: Cancel) -> bool:
        """Build the V′ of the groups not yet having one, polling `cancelled` between groups."""
        for g in gids:
            if g in self.vprime_groups:
                continue
            if cancelled():
                return False
            self._add_vprime(g)
            self.vprime_groups.add(g)
        return True

    def _relief_and_port_edges(self, src_l: list[NDArray[np.int64]],
                               dst_l: list[NDArray[np.int64]], old_ports: dict[str, NDArray[Any]],
                               new_port_start: int, all_v: dict[str, NDArray[Any]],
                               new_v: dict[str, NDArray[Any]], t0: float,
                               cancelled: Cancel, *, links: bool = True) -> bool:
        """Last stage of a step: the pending relief edges and the ports' Dubins pairs join the
        candidate pairs (src_l, dst_l), which are then checked and added (`links` False: the
        port pairs of cases 3 and 4 are left to `add_pending`)."""
        src_l += self._relief_src
        dst_l += self._relief_dst
        self._relief_src, self._relief_dst = [], []
        s, d = self._port_edges(old_ports, new_port_start, all_v, new_v, links=links)
        src_l += s
        dst_l += d
        self._tick("edges", t0)
        if cancelled():
            return False
        src = np.concatenate(src_l) if src_l else np.empty(0, np.int64)
        dst = np.concatenate(dst_l) if dst_l else np.empty(0, np.int64)
        self._dubins(src, dst)
        return True

    def _port_edges(self, old_ports: dict[str, NDArray[Any]], new_port_start: int,
                    all_v: dict[str, NDArray[Any]], new_v: dict[str, NDArray[Any]], *,
                    links: bool = True
                    ) -> tuple[list[NDArray[np.int64]], list[NDArray[np.int64]]]:
        """Dubins candidate pairs of the ports registered since `new_port_start`: e_s / e_g,
        case 4 (new ports × all vertices, old ports × new vertices) and case 3 (new ports ×
        all ports, old ports × new ports)."""
        src_l: list[NDArray[np.int64]] = []
        dst_l: list[NDArray[np.int64]] = []
        new_ports = self._port_arrays(start=new_port_start)
        all_ports = self._port_arrays()
        # e_s / e_g to every new port (from n_s / to n_g and their manoeuvre nodes)
        p_in = new_ports["node"][new_ports["can_in"]]
        p_out = new_ports["node"][new_ports["can_out"]]
        for sn in self.start_nodes:
            src_l.append(np.full(len(p_in), sn, np.int64))
            dst_l.append(p_in)
        for gn in self.goal_nodes:
            src_l.append(p_out)
            dst_l.append(np.full(len(p_out), gn, np.int64))
        if links:
            s, d = self._link_pairs(old_ports, new_ports, all_ports, all_v, new_v)
            src_l += s
            dst_l += d
        return src_l, dst_l

    def _link_pairs(self, old_ports: dict[str, NDArray[Any]], new_ports: dict[str, NDArray[Any]],
                    all_ports: dict[str, NDArray[Any]], all_v: dict[str, NDArray[Any]],
                    new_v: dict[str, NDArray[Any]]
                    ) -> tuple[list[NDArray[np.int64]], list[NDArray[np.int64]]]:
        """Dubins candidate pairs of cases 4 and 3 for the ports `new_ports` of a step."""
        src_l: list[NDArray[np.int64]] = []
        dst_l: list[NDArray[np.int64]] = []
        # case 4: new ports × all vertices, old ports × new vertices
        for ports, verts in ((new_ports, all_v), (old_ports, new_v)):
            s, d = self._port_vertex_pairs(ports, verts)
            src_l += s
            dst_l += d
        # case 3: port → port (different points), new × all and old × new
        for pa, pb in ((new_ports, all_ports), (old_ports, new_ports)):
            ps, pd = self._port_port_pairs(pa, pb)
            src_l.append(ps)
            dst_l.append(pd)
        return src_l, dst_l

    def _useful(self, v: dict[str, NDArray[Any]]) -> dict[str, NDArray[Any]]:
        """Vertices through which a path could still beat the bound: |n_s v| + |v n_g| < c."""
        if not math.isfinite(self.bound) or not len(v["xy"]):
            return v
        xy = v["xy"]
        lb = (np.hypot(xy[:, 0] - self.start.x, xy[:, 1] - self.start.y)
              + np.hypot(xy[:, 0] - self.goal.x, xy[:, 1] - self.goal.y))
        keep = lb < self.bound
        if keep.all():
            return v
        return {k: a[keep] for k, a in v.items()}

    def _bitangents(self, u: dict[str, NDArray[Any]], w: dict[str, NDArray[Any]], *, same: bool) -> None:
        u = self._useful(u)
        w = u if same else self._useful(w)
        if not len(u["xy"]) or not len(w["xy"]):
            return
        t0 = self.clock()
        src_l, dst_l = [], []
        chunk = max(1, _TANGENCY_PAIRS // max(1, len(w["xy"])))
        for c0 in range(0, len(u["xy"]), chunk):
            if c0 and self.cancelled():
                return              # nothing added yet; the caller stops after this step
            sl = slice(c0, c0 + chunk)
            sup_uw, side_uw = tangency(u["xy"][sl], u["prev"][sl], u["nxt"][sl], w["xy"])
            sup_wu, side_wu = tangency(w["xy"], w["prev"], w["nxt"], u["xy"][sl])
            m = sup_uw & sup_wu.T
            if same:
                iu = np.arange(c0, min(c0 + chunk, len(u["xy"])))[:, None]
                iw = np.arange(len(w["xy"]))[None, :]
                m &= iu < iw
                same_ring = u["ring"][sl][:, None] == w["ring"][None, :]
                dl = np.abs(u["local"][sl][:, None] - w["local"][None, :])
                n = u["ring_len"][sl][:, None]
                adjacent = same_ring & ((dl <= 1) | (dl >= n - 1))
                m &= ~adjacent
            i, j = np.nonzero(m)
            if not len(i):
                continue
            su = side_uw[i, j]
            sw = side_wu[j, i]
            ii = i + c0
            up = np.where(su > 0, u["node_plus"][ii], u["node_minus"][ii])       # depart u
            wa = np.where(-sw > 0, w["node_plus"][j], w["node_minus"][j])        # arrive w
            wp = np.where(sw > 0, w["node_plus"][j], w["node_minus"][j])         # depart w
            ua = np.where(-su > 0, u["node_plus"][ii], u["node_minus"][ii])      # arrive u
            src_l.append(np.stack([up, wp], axis=1))
            dst_l.append(np.stack([wa, ua], axis=1))
        self._tick("edges", t0)
        if not src_l:
            return
        src = np.concatenate(src_l)
        dst = np.concatenate(dst_l)
        # one geometric check per undirected segment, then both directed edges
        self._sync()
        p = np.stack([self.nx[src[:, 0]], self.ny[src[:, 0]]], axis=1)
        q = np.stack([self.nx[dst[:, 0]], self.ny[dst[:, 0]]], axis=1)
        ok = self.checker.in_bounds(p) & self.checker.in_bounds(q)
        cost = np.linalg.norm(q - p, axis=1)
        if math.isfinite(self.bound):
            # useful in one direction or the other
            fwd = self._through_cost(p, q, cost)
            bwd = self._through_cost(q, p, cost)
            ok &= np.minimum(fwd, bwd) < self.bound
        t0 = self.clock()
        idx = np.flatnonzero(ok)
        # checked in chunks, polling the termination condition between them: when it fires,
        # the unchecked rest is dropped (the caller stops after this step)
        for c0 in range(0, len(idx), _SEGMENT_CHUNK):
            if c0 and self.cancelled():
                ok[idx[c0:]] = False
                break
            sel = idx[c0:c0 + _SEGMENT_CHUNK]
            ok[sel] = self.checker.free_segments(p[sel], q[sel])
        self._tick("collision", t0)
        self._push(src[ok, 0], dst[ok, 0], cost[ok], KIND_STRAIGHT)
        self._push(src[ok, 1], dst[ok, 1], cost[ok], KIND_STRAIGHT)

    def _port_arrays(self, start: int = 0) -> dict[str, NDArray[Any]]:
        node = np.array(self.port_node[start:], dtype=np.int64)
        return dict(node=node, key=np.array(self.port_point_key[start:], dtype=np.int64),
                    can_in=np.array(self.port_can_in[start:], dtype=bool),
                    can_out=np.array(self.port_can_out[start:], dtype=bool))

    def _port_vertex_pairs(self, ports: dict[str, NDArray[Any]], verts: dict[str, NDArray[Any]]
                           ) -> tuple[list[NDArray[np.int64]], list[NDArray[np.int64]]]:
        verts = self._useful(verts)
        if not len(ports["node"]) or not len(verts["xy"]):
            return [], []
        self._sync()
        pxy = np.stack([self.nx[ports["node"]], self.ny[ports["node"]]], axis=1)
        sup, side = tangency(verts["xy"], verts["prev"], verts["nxt"], pxy)
        vi, pj = np.nonzero(sup)
        sd = side[vi, pj]
        src, dst = [], []
        # vertex → port (depart the vertex towards the port)
        m = ports["can_in"][pj]
        dep = np.where(sd > 0, verts["node_plus"][vi], verts["node_minus"][vi])
        src.append(dep[m])
        dst.append(ports["node"][pj][m])
        # port → vertex (arrive at the vertex from the port)
        m = ports["can_out"][pj]
        arr = np.where(-sd > 0, verts["node_plus"][vi], verts["node_minus"][vi])
        src.append(ports["node"][pj][m])
        dst.append(arr[m])
        return src, dst

    @staticmethod
    def _port_port_pairs(pa: dict[str, NDArray[Any]], pb: dict[str, NDArray[Any]]
                         ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        if not len(pa["node"]) or not len(pb["node"]):
            return np.empty(0, np.int64), np.empty(0, np.int64)
        m = (pa["can_out"][:, None] & pb["can_in"][None, :]
             & (pa["key"][:, None] != pb["key"][None, :]))
        i, j = np.nonzero(m)
        return pa["node"][i], pb["node"][j]

    def _add_vprime(self, g: int) -> None:
        """V′ as a DIRECTED graph: one node per directed V′ segment u → v, placed at v with the
        heading of u → v ("at v, arrived from u"). Node (u → v) continues to (v → w) for every
        neighbour w ≠ u of v: travel along V′ never reverses on the spot (a reversal at a
        position-only node is not a motion a vessel with turn radius r can make, and the
        smoother would then reject the path). Ports are directed nodes too: a ∂b entry point P
        (one neighbour q) gets an in-node (P, heading P → q) → (P → q) and its out-node is
        (q → P); a relief-circle crossing P (neighbours q1, q2) offers (q1 → P) and (q2 → P),
        both usable to enter (continuing past P) and to leave."""
        grp = self.obs.group(g)
        vp: VPrime = build_vprime(grp, self.obs.polys[grp.objects], self.obs.sg_ports,
                                  cache=self.obs.vprime_cache,
                                  concavity=self.params.options.concavity_vprime,
                                  builds=self.obs.builds, cancelled=self.obs.cancelled)
        if vp.empty:
            return
        pts = vp.points
        self.voronoi_blocks.append(pts[vp.segments])
        ds = np.concatenate([vp.segments, vp.segments[:, ::-1]])        # directed u → v
        d = pts[ds[:, 1]] - pts[ds[:, 0]]
        node = self._add_nodes(pts[ds[:, 1], 0], pts[ds[:, 1], 1], np.arctan2(d[:, 1], d[:, 0]))
        n_pts = len(pts)
        # transitions (u → v) → (v → w), w ≠ u, vectorised over all (incoming, outgoing) pairs
        out_order = np.argsort(ds[:, 0], kind="stable")
        deg = np.bincount(ds[:, 0], minlength=n_pts)
        first_out = np.concatenate([[0], np.cumsum(deg)[:-1]])
        k_in = np.repeat(np.arange(len(ds)), deg[ds[:, 1]])
        j = np.arange(len(k_in)) - np.repeat(np.cumsum(deg[ds[:, 1]]) - deg[ds[:, 1]],
                                             deg[ds[:, 1]])
        k_out = out_order[first_out[ds[k_in, 1]] + j]
        keep = ds[k_out, 1] != ds[k_in, 0]
        if not self.params.options.directed_vprime:
            keep[:] = True      # the paper's undirected V′: turning back at v is allowed too
        # V′ inside b was checked against K; bridge pieces (outside b, voronoi.py) against B′
        br = np.concatenate([vp.bridge, vp.bridge])[k_out] if len(vp.bridge) else \
            np.zeros(len(k_out), dtype=bool)
        self._straight(node[k_in[keep & ~br]], node[k_out[keep & ~br]], check=False)
        self._straight(node[k_in[keep & br]], node[k_out[keep & br]], check=True)
        # ports
        dkey = ds[:, 0] * n_pts + ds[:, 1]
        dorder = np.argsort(dkey)

        def dnode(u: int, v: int) -> int:
            """The directed V′ node (u → v)."""
            return int(node[dorder[np.searchsorted(dkey[dorder], u * n_pts + v)]])

        src_l, dst_l = [], []
        for p, nbrs in vp.ports:
            key = self.n_port_points
            self.n_port_points += 1
            P = pts[p]
            if len(nbrs) == 1:
                q = nbrs[0]
                h_in = math.atan2(pts[q, 1] - P[1], pts[q, 0] - P[0])
                n_in = self._add_nodes(np.array([P[0]]), np.array([P[1]]), np.array([h_in]))[0]
                n_out = dnode(q, p)
                self._register_port(int(n_in), key, can_in=True, can_out=False)
                self._register_port(n_out, key, can_in=False, can_out=True)
                src_l.append(n_in)
                dst_l.append(dnode(p, q))
            else:
                for q in nbrs:
                    self._register_port(dnode(q, p), key, can_in=True,
                                        can_out=True)
        if src_l:
            self._straight(np.array(src_l, dtype=np.int64), np.array(dst_l, dtype=np.int64),
                           check=False)
        # §3.4 relief: inside SG the vessel may join / leave V′ anywhere, so every directed V′
        # node at a point inside SG (V′ there is subdivided to 0.5 m) is joined to n_s and n_g
        if len(vp.relief_points):
            rel = node[np.isin(ds[:, 1], vp.relief_points)]
            self._relief_src += [np.zeros(len(rel), np.int64), rel]
            self._relief_dst += [rel, np.ones(len(rel), np.int64)]

    def _register_port(self, node: int, key: int, *, can_in: bool, can_out: bool) -> None:
        self.port_node.append(node)
        self.port_point_key.append(key)
        self.port_can_in.append(can_in)
        self.port_can_out.append(can_out)

    # -- export -----------------------------------------------------------------------------
    def edge_arrays(self) -> EdgeBatch:
        if not self.edges:
            z = np.empty(0, np.int64)
            return EdgeBatch(z, z, np.empty(0), np.empty(0, np.int8), np.empty(0, np.int8),
                             np.empty((0, 3)))
        if len(self.edges) > 1:
            e = self.edges
            self.edges = [EdgeBatch(
                np.concatenate([x.src for x in e]), np.concatenate([x.dst for x in e]),
                np.concatenate([x.cost for x in e]), np.concatenate([x.kind for x in e]),
                np.concatenate([x.word for x in e]), np.concatenate([x.seg for x in e]))]
        return self.edges[0]

    def has_out_edge(self, node: int) -> bool:
        e = self.edge_arrays()
        return bool(np.any(e.src == node))

    def has_in_edge(self, node: int) -> bool:
        e = self.edge_arrays()
        return bool(np.any(e.dst == node))

    def edge_geometry(self, i: int, step_m: float) -> NDArray[np.float64]:
        """Samples (N, 3) x, y, heading of edge i (first = source node, last = target)."""
        e = self.edge_arrays()
        self._sync()
        s, d = int(e.src[i]), int(e.dst[i])
        if e.kind[i] == KIND_DUBINS:
            pts, _ = dubins.sample_batch(self.poses(np.array([s])), e.word[i:i + 1],
                                         e.seg[i:i + 1], turn_radius_m=self.r, step_m=step_m)
            return pts
        p = np.array([self.nx[s], self.ny[s]])
        q = np.array([self.nx[d], self.ny[d]])
        L = float(np.linalg.norm(q - p))
        n = max(1, math.ceil(L / step_m))
        t = np.linspace(0.0, 1.0, n + 1)
        xy = p[None, :] + (q - p)[None, :] * t[:, None]
        h = math.atan2(q[1] - p[1], q[0] - p[0]) if L > 0 else 0.0
        return np.column_stack([xy, np.full(len(t), h)])

    def edge_geometries(self, ids: NDArray[np.int64], step_m: float
                        ) -> list[NDArray[np.float64]]:
        """`edge_geometry` of every edge in ids, in that order (the same floats): the Dubins
        edges sampled in one batch, the straight ones laid out together."""
        e = self.edge_arrays()
        self._sync()
        ids = np.asarray(ids, dtype=np.int64)
        out: list[NDArray[np.float64]] = [np.empty((0, 3))] * len(ids)
        is_d = e.kind[ids] == KIND_DUBINS
        dub = np.flatnonzero(is_d)
        if len(dub):
            i = ids[dub]
            pts, off = dubins.sample_batch(self.poses(e.src[i]), e.word[i], e.seg[i],
                                           turn_radius_m=self.r, step_m=step_m)
            for k, m in enumerate(dub.tolist()):
                out[m] = pts[off[k]:off[k + 1]]
        line = np.flatnonzero(~is_d)
        if len(line):
            i = ids[line]
            p = np.stack([self.nx[e.src[i]], self.ny[e.src[i]]], axis=1)
            q = np.stack([self.nx[e.dst[i]], self.ny[e.dst[i]]], axis=1)
            d = q - p
            # as edge_geometry: L = norm(q - p), n = max(1, ceil(L / step)) intervals, the
            # fractions of np.linspace(0, 1, n + 1) (k · (1 / n), the last exactly 1)
            n = np.array([max(1, math.ceil(float(np.linalg.norm(v)) / step_m)) for v in d],
                         dtype=np.int64)
            h = [math.atan2(v[1], v[0]) if float(np.linalg.norm(v)) > 0 else 0.0 for v in d]
            own = np.repeat(np.arange(len(i)), n + 1)
            first = np.concatenate([[0], np.cumsum(n + 1)])
            t = (np.arange(len(own)) - first[own]).astype(np.float64)
            t *= (1.0 / n)[own]
            t += 0.0
            t[first[1:] - 1] = 1.0
            xy = p[own] + d[own] * t[:, None]
            for k, m in enumerate(line.tolist()):
                a, b = first[k], first[k + 1]
                out[m] = np.column_stack([xy[a:b], np.full(b - a, h[k])])
        return out

    def voronoi_strips(self) -> tuple[NDArray[np.float64], ...]:
        """The V′ segments in R as (2, 2) polylines, group by group."""
        return tuple(seg for blk in self.voronoi_blocks for seg in blk)

    def strips(self) -> tuple[NDArray[np.float64], ...]:
        """Edge polylines (x, y) for snapshots (straight edges as 2 points, Dubins sampled)."""
        e = self.edge_arrays()
        self._sync()
        out = []
        for i in range(len(e.src)):
            g = self.edge_geometry(i, 1.0)
            out.append(g[:, :2])
        return tuple(out)


def shapely_points(xy: NDArray[np.float64]) -> NDArray[np.object_]:
    pts: NDArray[np.object_] = shapely.points(xy)
    return pts
