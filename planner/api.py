"""`plan()` and `VVPlanner`: batch V–V roadmap (paper Alg. 2) and anytime roadmap (Alg. 3).

Batch: every group is refined and added at once, then A* and smoothing.

Both modes first test the terminals (clearance to the outlines > d_min, inside the area) and,
with options.quick_route, try one cheap route before the obstacle set is built (planner/quick.py:
the direct Dubins curve, else a grid route joined by Dubins curves; checked like any path). A
valid one is the first path; the roadmap below never sees it, and the result is the shorter of
it and the roadmap's smoothed path (`_best`), so the roadmap, its bound c and anytime == batch
at completion are as without it. A quick path as short as the unobstructed Dubins curve n_s → n_g
(a lower bound on every path) is optimal: the query ends there, in both modes, with no roadmap
(one IterationEvent, nodes and edges 0).

Every departure from the paper below is a PlannerOptions field (planner/types.py: ours and the
paper's value side by side); `PlannerParams.for_variant("paper")` switches them all off.

Anytime (our reading of Alg. 3, see DESIGN.md):
    l.2   CD = AABB of every object grown by the B buffer distance   (CollisionChecker)
    l.3   q = objects sorted by distance to the segment n_s–n_g (ties: object index;
          options.object_order = "terminals": by distance to the nearer of n_s, n_g)
    loop  pop the front object (skipping objects whose group is in R or that were pruned),
          add its whole group: nodes, V′, tangents with every group in R, e_s, e_g,
          VoronoiTangents; collision checks against CD refine hit AABBs to B′ polygons;
          A*; if the path improved: smooth it, bound c = its roadmap cost and prune q of
          every object o with max(0, |n_s o| − db) + max(0, |o n_g| − db) ≥ c (admissible:
          any path touching b_o is at least that long).
    stop  q empty → optimal; termination condition → interrupted (best path so far).
Deferred V′ (our addition, options.deferred_vprime; the final roadmap is unchanged): the V′ of
an added group is queued rather than built at once, unless b meets the start/goal relief region
SG (a start or goal inside b needs it). Before the first path a queued V′ is built once the
object queue has moved `vprime_defer_factor`·d_safe beyond the group's distance to n_s–n_g;
after it, V′ and objects are taken in queue order, and a V′ whose group bound (min over its
objects of the bound below) is ≥ c is dropped. Most first paths go around groups, so this skips
pyvoronoi for groups the first path never needs (500 random objects: median time to first path
−32 %, same final paths). A V′ step is an iteration of its own (it emits an event); every V′
that is due is built in that one step. After the first path an iteration adds up to
options.groups_per_step (6) groups, the next unpruned ones in queue order (one A* and one
smoothing per step, not per group; the groups that pruning would have dropped mid-step only add
work, never change the optimum).
Deferred links (options.defer_links, fast first path): before the first path a group step
adds its nodes, ∂b, V′, relief and e_s / e_g edges, runs A* (and smoothing) on that, and only
then adds the step's bitangents and port curves (cases 2–4, most of the candidates) and
searches again — in the same iteration, pruned by the bound of a path found in between.
Early no-path stop: the paper stops once the objects within 2r of n_s / n_g are in R and n_s
(or n_g) still has no edge. Taken literally that is not sound (a farther node can still be
reachable), so by default (options.termination = "escape_proof") we stop only on a PROOF,
which never reports no_path where batch finds a path ("paper": the rule as written,
`_paper_stop`):
- n_s and n_g lie on different sides of an interior ring (hole) of an added group's K union
  (boxed-in start or goal);
- planner/escape.py: n_s (n_g) has no edge, every group within 6r is in R, and no
  "arc + straight" motion from it reaches 4r without entering B′ (so no future edge can exist).
Edge pruning (options.edge_pruning; extends the paper's insight 3 from objects to edges): once
a bound c exists, an edge u → v with |n_s u| + len(u, v) + |v n_g| ≥ c, or a boundary vertex
with |n_s v| + |v n_g| ≥ c, is not generated — it cannot lie on a path cheaper than c, so the
optimum is unchanged.

Because every edge depends only on its two nodes and the true B′, the anytime roadmap is the
batch roadmap restricted to the added groups, and pruning only removes groups that cannot
improve the bound — so, run to completion, anytime returns the batch path (same cost).
IterationEvent.cost is the ROADMAP cost (A*) of the best path so far (monotone); PlanResult.cost
is the length of the emitted smoothed path. Honest ranking (options.rank_by_smoothed): the path
emitted is the SHORTEST smoothed, checked path among the roadmap paths smoothed so far, so a
result under a budget is never shorter than the one at completion (docking scene: the roadmap
path of 75.43 m smooths to 69.75 m, the roadmap optimum of 70.58 m to 70.00 m; the paper's
ranking returned 70.00 m as "optimal" after 69.75 m under MaxIterations(2)). Batch smooths only
the roadmap optimum, so at completion anytime's roadmap cost equals batch's and its path is at
most as long. When R has paths but every one tried fails smoothing, the status is
smoothing_failed, not no_path. The termination condition is checked between stages as well as
between iterations; during the long builds of the map (obstacle set, V′ diagrams, large unions:
planner.geometry.Builds, on a worker thread) at its deadline, or every 2 ms when its timing is
unknown (TerminationCondition.max_wait_s). An anytime query with a deadline of up to 10 s
runs with Python's cyclic garbage collector paused (restored after; `_gc_paused`), and
`VVPlanner.wait_builds()` waits for a build such a query left running. If smoothing cannot
keep clearance, the offending roadmap edge is banned and A* re-run (next-best path), up to
`max_smoothing_fallbacks` times (PlannerOptions).
"""

from __future__ import annotations

import contextlib
import gc
import heapq
import math
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import shapely
from numpy.typing import NDArray

from planner import dubins
from planner._jit import kernels as _kernels
from planner.clearance import EdgeIndex
from planner.escape import can_escape, manoeuvres, near_groups, turning_circles_blocked
from planner.geometry import (
    BoundsTest,
    BuildCancelled,
    Builds,
    CollisionChecker,
    Obstacles,
    _never,
    working_outlines,
)
from planner.quick import grid_route
from planner.roadmap import Roadmap
from planner.search import shortest_path
from planner.smoothing import Smoother, SmoothResult, clearance_cap_m
from planner.termination import Never, TerminationCondition
from planner.types import (
    IterationEvent,
    PlannerParams,
    PlanResult,
    PlanStatus,
    Pose2D,
    RoadmapSnapshot,
    TerminationReason,
)

_CAND_STEP_M = 0.5
# a quick path no longer than the unobstructed Dubins distance plus this is optimal (`run`)
_OPTIMAL_TOL_M = 1e-6
# The tuning of the loop is in PlannerOptions (planner/types.py): vprime_defer_factor,
# max_smoothing_fallbacks, smoothing_grace_s, groups_per_step. groups_per_step measured on 500
# random objects, 1 / 6 / 12 on the slowest draws (min of 2 runs): time to optimal 1.00 / 1.13 /
# 1.22 s, 1.75 / 0.66 / 0.82 s, 0.47 / 0.36 / 0.33 s; total time 20-50 % lower with 6 or 12.


@dataclass(frozen=True)
class _Step:
    """What the anytime loop does next: "groups" (add these groups, with the queue keys of
    their nearest objects), "vprime" (build these groups' deferred V′) or "done"."""

    kind: Literal["groups", "vprime", "done"]
    groups: list[int]
    keys: list[float]


class _Schedule:
    """The two queues of the anytime loop. The object queue is Alg. 3's: objects by distance
    (l.3), the nearest one whose group is not yet in R and that the bound does not prune
    (l.5–7). The deferred-V′ queue is ours (PlannerOptions.deferred_vprime): a group's V′ keyed
    by its group's queue distance, due before the first path once the object queue is
    `defer_m` past it, after it in queue order, dropped when its bound reaches the best cost.
    `next_step` pops what is due; `in_r` marks the groups added."""

    def __init__(self, obs: Obstacles, dist: NDArray[np.float64], lb: NDArray[np.float64], *,
                 defer_m: float,
                 per_step: int) -> None:
        self.obs, self.dist, self.lb = obs, dist, lb
        self.queue = np.lexsort((np.arange(obs.n), dist))          # Alg. 3 l.3
        self.in_r = np.zeros(obs.n_groups, dtype=bool)
        self.pos = 0
        self.vq: list[tuple[float, int]] = []    # heap of (key, group)
        self.vq_lb: dict[int, float] = {}        # a queued V′'s group bound
        self.defer_m, self.per_step = defer_m, per_step

    def defer_vprime(self, g: int, key: float) -> None:
        heapq.heappush(self.vq, (key, g))
        self.vq_lb[g] = float(self.lb[self.obs.members[g]].min())

    def next_step(self, best_cost: float, found: bool) -> _Step:
        """The next step under bound `best_cost`; `found`: a first path has been emitted."""
        obs, queue, lb, in_r, vq = self.obs, self.queue, self.lb, self.in_r, self.vq
        while self.pos < len(queue) and (in_r[obs.group_of[queue[self.pos]]]
                                         or lb[queue[self.pos]] >= best_cost):
            self.pos += 1                                           # l.7 removed / pruned
        while vq and self.vq_lb[vq[0][1]] >= best_cost:
            heapq.heappop(vq)                                       # cannot beat the bound
        pos = self.pos
        key_obj = float(self.dist[queue[pos]]) if pos < len(queue) else math.inf
        pen = self.defer_m if not found else 0.0
        key_vp = vq[0][0] + pen if vq else math.inf
        if pos >= len(queue) and not vq:
            return _Step("done", [], [])
        if key_vp <= key_obj:
            # every V′ that is due goes in at once: one search for all of them
            due: list[int] = []
            while vq and vq[0][0] + pen <= key_obj:
                _, g = heapq.heappop(vq)
                if self.vq_lb[g] < best_cost:
                    due.append(g)
            return _Step("vprime", due, [])
        gs = [int(obs.group_of[queue[pos]])]                       # l.5–6 overlaps(o_best)
        keys = [key_obj]
        if found and self.per_step > 1:
            # after the first path: the next few groups in one step (one search)
            p2 = pos + 1
            while len(gs) < self.per_step and p2 < len(queue):
                o = int(queue[p2])
                g2 = int(obs.group_of[o])
                if not in_r[g2] and g2 not in gs and lb[o] < best_cost:
                    gs.append(g2)
                    keys.append(float(self.dist[o]))
                p2 += 1
        for g in gs:
            in_r[g] = True
        return _Step("groups", gs, keys)


def _check_pose(p: Pose2D, name: str) -> None:
    if not isinstance(p, Pose2D):
        raise TypeError(f"{name} must be a planner.types.Pose2D, got {type(p).__name__}")
    if not all(math.isfinite(v) for v in p.as_tuple()):
        raise ValueError(f"{name} must have finite x, y, heading_rad, got {p}")


class VVPlanner:
    """A V–V planner on one obstacle map; keeps buffers and groups between queries."""

    def __init__(self, obstacles: Sequence[shapely.Geometry],
                 params: PlannerParams = PlannerParams(),  # noqa: B008 (frozen value)
                 *, bounds: tuple[float, float, float, float] | None = None) -> None:
        _kernels()      # the compiled loops (planner/_jit.py): loaded here, never in a query
        polys = list(obstacles)
        for i, o in enumerate(polys):
            if not isinstance(o, shapely.Geometry) or o.geom_type not in ("Polygon", "MultiPolygon"):
                raise TypeError(f"obstacles[{i}] must be a shapely Polygon, got {type(o).__name__}")
        box: tuple[float, float, float, float] | None = None
        if bounds is not None:
            b = tuple(float(v) for v in bounds)
            if len(b) != 4 or not (b[0] < b[2] and b[1] < b[3]):
                raise ValueError(f"bounds must be (xmin, ymin, xmax, ymax) with min < max, got {bounds}")
            box = (b[0], b[1], b[2], b[3])
        self.obstacles = polys
        # what the planner plans around (PlannerOptions.outline_tolerance_m: jagged outlines
        # replaced by simplified polygons that contain them)
        self._outlines = working_outlines(polys, params.options.outline_tolerance_m)
        self.params = params
        self.bounds = box
        self._base: Obstacles | None = None
        self._edge_index: EdgeIndex | None = None
        # the worker of the map's long builds (obstacle set, V′ pieces), planner.geometry
        self._builds = Builds()

    def _smoother_index(self) -> EdgeIndex:
        """The outlines' edge index for the smoother (planner/clearance.py), made at the first
        query that asks and kept for the map's next ones."""
        if self._edge_index is None:
            self._edge_index = EdgeIndex(np.asarray(self._outlines, dtype=object),
                                         clearance_cap_m(self.params))
        return self._edge_index

    def wait_builds(self) -> None:
        """Wait for the builds a query left running when its termination condition fired
        (planner.geometry.Builds; the next query on this planner waits for them first).
        Before timing something else in this process, or before dropping the planner: the
        worker otherwise keeps a core (and at times the GIL) busy for up to ~100 ms. A build
        that failed is dropped; the next query that needs it reports the error."""
        self._builds.wait_idle()

    def plan(self, start: Pose2D, goal: Pose2D, *, mode: Literal["anytime", "batch"] = "anytime",
             termination: TerminationCondition | None = None,
             on_iteration: Callable[[IterationEvent], None] | None = None,
             on_snapshot: Callable[[RoadmapSnapshot], None] | None = None) -> PlanResult:
        _check_pose(start, "start")
        _check_pose(goal, "goal")
        if mode not in ("anytime", "batch"):
            raise ValueError(f"mode must be 'anytime' or 'batch', got {mode!r}")
        return _Query(self, start, goal, mode, termination or Never(), on_iteration,
                      on_snapshot).run()


# Python's cyclic garbage collector is paused while an anytime query with a deadline of up to
# this long runs (issue 13 part 4): a full collection in a process holding many objects (a
# benchmark worker, a replay) took 13–23 ms, the whole tail past the budget at 1000–2000
# objects. The planner makes no reference cycles to speak of; the collection runs after the
# query, outside its budget.
_GC_PAUSE_MAX_S = 10.0
# maps of at most this many objects and groups refine every group before the query
_EAGER_REFINE_OBJECTS = 64
_EAGER_REFINE_GROUPS = 8
_gc_lock = threading.Lock()
_gc_state = {"pauses": 0, "was_enabled": False}


@contextlib.contextmanager
def _gc_paused(active: bool) -> Iterator[None]:
    """gc.disable() for the block when `active`, restored after the last of any overlapping
    blocks (queries in several threads) ends."""
    if not active:
        yield
        return
    with _gc_lock:
        if _gc_state["pauses"] == 0:
            _gc_state["was_enabled"] = gc.isenabled()
            gc.disable()
        _gc_state["pauses"] += 1
    try:
        yield
    finally:
        with _gc_lock:
            _gc_state["pauses"] -= 1
            if _gc_state["pauses"] == 0 and _gc_state["was_enabled"]:
                gc.enable()


def plan(obstacles: Sequence[shapely.Geometry], start: Pose2D, goal: Pose2D, *,
         params: PlannerParams = PlannerParams(),  # noqa: B008 (frozen value)
         mode: Literal["anytime", "batch"] = "anytime",
         termination: TerminationCondition | None = None,
         bounds: tuple[float, float, float, float] | None = None,
         on_iteration: Callable[[IterationEvent], None] | None = None,
         on_snapshot: Callable[[RoadmapSnapshot], None] | None = None) -> PlanResult:
    """Plan a Dubins path (turn radius params.turn_radius_m) from start to goal around the
    obstacle polygons with the V–V roadmap. See the module docstring for the algorithm."""
    return VVPlanner(obstacles, params, bounds=bounds).plan(
        start, goal, mode=mode, termination=termination, on_iteration=on_iteration,
        on_snapshot=on_snapshot)


class _Query:
    def __init__(self, planner: VVPlanner, start: Pose2D, goal: Pose2D, mode: str,
                 cond: TerminationCondition,
                 on_iteration: Callable[[IterationEvent], None] | None,
                 on_snapshot: Callable[[RoadmapSnapshot], None] | None) -> None:
        self.pl = planner
        self.p = planner.params
        self.start = start
        self.goal = goal
        self.mode = mode
        self.cond = cond
        self.on_iteration = on_iteration
        self.on_snapshot = on_snapshot
        self.clock = time.perf_counter
        # the budget (s) of a condition with a deadline, read when it starts (`run`), for the
        # GC pause and the smoothing grace; inf / None for other conditions
        self.budget_s: float | None = None
        self.profile: dict[str, float] = {}
        self.events: list[IterationEvent] = []
        self.best_cost = math.inf          # roadmap cost of the emitted path
        self.best_edges = np.empty(0, np.int64)
        self.emitted: SmoothResult | None = None   # the roadmap's path (rank_by_smoothed)
        self.quick: SmoothResult | None = None     # PlannerOptions.quick_route's path
        self.first_path_s: float | None = None
        self.iteration = 0
        self.objects_added = 0
        self.manoeuvre_nodes = 0
        self._escape_done: set[int] = set()
        self.smoothing_failures = 0        # roadmap paths that did not survive smoothing

    def _elapsed(self) -> float:
        return self.clock() - self.t0

    def _result(self, status: PlanStatus, reason: TerminationReason) -> PlanResult:
        rm = getattr(self, "rm", None)
        stats = {"objects_added": self.objects_added,
                 "nodes": 0 if rm is None else rm.n_nodes,
                 "edges": 0 if rm is None else rm.n_edges,
                 "iterations": self.iteration,
                 "manoeuvre_nodes": self.manoeuvre_nodes}
        invalid = status in (PlanStatus.INVALID_START, PlanStatus.INVALID_GOAL)
        em = None if invalid else self._best()
        found = em is not None
        if status in (PlanStatus.OPTIMAL, PlanStatus.NO_PATH):
            status = PlanStatus.OPTIMAL if found else PlanStatus.NO_PATH
        if status == PlanStatus.NO_PATH and self.smoothing_failures:
            status = PlanStatus.SMOOTHING_FAILED   # R had paths; none survived smoothing
        stats["smoothing_failures"] = self.smoothing_failures
        poses = em.poses if em is not None else np.empty((0, 3))
        return PlanResult(status=status, cost=em.cost if em is not None else None,
                          poses=poses, first_path_s=self.first_path_s,
                          total_s=self._elapsed(), termination=reason, stats=stats,
                          iterations=tuple(self.events), profile=dict(self.profile),
                          roadmap_cost=self.best_cost if math.isfinite(self.best_cost) else None)

    def run(self) -> PlanResult:
        self.t0 = self.clock()
        self.cond.start()
        b = self.budget_s = self.cond.max_wait_s()
        with _gc_paused(self.mode == "anytime" and b is not None and b <= _GC_PAUSE_MAX_S):
            return self._run()

    def _run(self) -> PlanResult:
        p = self.p
        pl = self.pl
        # the smoother (and the quick route) need only the outlines and the operating area:
        # the quick route runs before the buffers and groups are built
        self.smoother = Smoother(np.asarray(pl._outlines, dtype=object), p,
                                 BoundsTest(pl.bounds), pl._smoother_index)
        # invalid terminals are answered before the obstacle set is built (same test as
        # `_run_query`'s, on the outlines' STRtree)
        if not self._valid(self.start):
            return self._result(PlanStatus.INVALID_START, TerminationReason.COMPLETED)
        if not self._valid(self.goal):
            return self._result(PlanStatus.INVALID_GOAL, TerminationReason.COMPLETED)
        if p.options.quick_route:
            self._quick()
            if self._quick_is_optimal():
                # no path is shorter than the unobstructed Dubins curve: the roadmap cannot
                # improve on a valid quick path of that length (anytime and batch alike)
                self._emit()
                return self._result(PlanStatus.OPTIMAL, TerminationReason.COMPLETED)
            if self.mode == "anytime" and self.cond():
                return self._interrupted()     # out of time: the quick path (if any)
        t = self.clock()
        cancel = self.cond if self.mode == "anytime" else _never
        try:
            # the obstacle set (buffers, groups) is built on the map's worker while the
            # condition is polled (planner.geometry.Builds); one a cancelled query left running
            # is waited for, and kept
            pl._builds.drain(cancel)
            if pl._base is None:
                self.obs = pl._builds.run("obstacles", self._build_base, cancel)
            else:
                self.obs = Obstacles(pl._outlines, p, self.start, self.goal, base=pl._base)
        except BuildCancelled:
            self.profile["buffer"] = self.clock() - t
            return self._interrupted()
        self.profile["buffer"] = self.clock() - t
        if self.mode == "anytime":
            if self.cond():
                return self._interrupted()
            self.obs.cancelled = self.cond     # large groups poll it while they are built
        try:
            return self._run_query()
        except BuildCancelled:
            return self._interrupted()
        finally:
            self.obs.cancelled = _never

    def _build_base(self) -> Obstacles:
        """The map's obstacle set (on the worker, `Builds`): kept on the planner even when
        this query stops waiting for it."""
        pl = self.pl
        obs = Obstacles(pl._outlines, self.p, self.start, self.goal, builds=pl._builds)
        pl._base = obs
        return obs

    def _run_query(self) -> PlanResult:
        p = self.p
        pl = self.pl
        obs = self.obs
        t = self.clock()
        # small maps refine every group up front (the accepted edges are the same either way,
        # CollisionChecker): their checks then go to the compiled B′ indices at once
        # (measured on the demo's dock: 44.7–47.0 → 42.3–42.6 ms, same plan)
        eager = obs.n <= _EAGER_REFINE_OBJECTS and obs.n_groups <= _EAGER_REFINE_GROUPS
        self.checker = CollisionChecker(obs, refine_all=self.mode == "batch" or eager,
                                        bounds=pl.bounds)
        self.profile["buffer"] += self.clock() - t
        self.rm = Roadmap(obs, self.checker, p, self.start, self.goal, profile=self.profile,
                          clock=self.clock)
        t = self.clock()
        for key, pose in ((0, self.start), (1, self.goal)):
            if self.mode == "anytime" and self.cond():
                raise BuildCancelled    # `run` returns the interrupted result
            if p.options.manoeuvre_nodes and turning_circles_blocked(
                    obs, pose, turn_radius_m=p.turn_radius_m, bounds=pl.bounds):
                probe = pose if key == 0 else Pose2D(pose.x, pose.y, pose.heading_rad + math.pi)
                turn, arc, straight = manoeuvres(obs, probe, turn_radius_m=p.turn_radius_m,
                                                 bounds=pl.bounds)
                self.manoeuvre_nodes += self.rm.add_manoeuvres(key, turn, arc, straight)
        self.profile["manoeuvres"] = self.clock() - t
        self.rm.add_direct()
        if self.mode == "batch":
            return self._run_batch()
        return self._run_anytime()

    def _quick(self) -> None:
        """PlannerOptions.quick_route: before the roadmap, the direct Dubins curve or one grid
        route (planner/quick.py) joined by Dubins curves through its corners, else that route
        smoothed; checked like every path. A valid one is the first path; the result is
        the shorter of it and the roadmap's (`_best`). The roadmap does not see it."""
        t = self.clock()
        # like a smoothing, the quick route may finish within smoothing_grace_s of the
        # termination condition (one grace for the whole stage): a path a few ms late beats none
        cancel = self._smoothing_cancel() or _never

        sm: SmoothResult | None = None
        sm_ = self.smoother
        route = grid_route(sm_.polys, sm_.tree, self.p, self.start, self.goal, self.pl.bounds,
                           cancel, sm_.in_bounds, index=lambda: sm_.index)
        if route is not None and not cancel():
            if route.poses is not None:
                sm = self.smoother.through(route.poses)
            if (sm is None or not sm.ok) and not cancel():
                sm = self.smoother.smooth(route.pieces, cancel)
        self.profile["quick"] = self.clock() - t
        if sm is not None and sm.ok and sm.cost is not None:
            self.quick = sm
            self.first_path_s = self._elapsed()

    def _quick_is_optimal(self) -> bool:
        """True when the quick path's length is the unobstructed Dubins distance n_s → n_g
        (within _OPTIMAL_TOL_M): a lower bound on every path, so the quick path is optimal."""
        q = self.quick
        if q is None or q.cost is None:
            return False
        lb, _, _ = dubins.shortest_lengths(self.start.as_tuple(), self.goal.as_tuple(),
                                           turn_radius_m=self.p.turn_radius_m)
        return bool(q.cost <= float(lb[0]) + _OPTIMAL_TOL_M)

    def _best(self) -> SmoothResult | None:
        """The path returned: the roadmap's emitted path, or the quick route where that is
        strictly shorter (or the roadmap has none)."""
        em, q = self.emitted, self.quick
        if q is not None and (em is None or em.cost is None
                              or (q.cost is not None and q.cost < em.cost)):
            return q
        return em

    def _valid(self, pose: Pose2D) -> bool:
        """Start / goal test (clearance to the outlines > d_min, inside the area), before the
        obstacle set is built."""
        if not self._inside(pose):
            return False
        tree = self.smoother.tree
        return tree is None or not len(tree.query(shapely.Point(pose.x, pose.y),
                                                  predicate="dwithin", distance=self.p.d_min_m))

    def _inside(self, pose: Pose2D) -> bool:
        b = self.pl.bounds
        return b is None or (b[0] <= pose.x <= b[2] and b[1] <= pose.y <= b[3])

    # -- shared steps -----------------------------------------------------------------------
    def _search_and_smooth(self) -> None:
        """A* on R; if the path beats the bound, smooth it (falling back to next-best paths)."""
        rm = self.rm
        e = rm.edge_arrays()
        if not (np.any(e.src == 0) and np.any(e.dst == 1)):
            return                      # n_s has no out-edge or n_g no in-edge: no path yet
        for _ in range(self.p.options.max_smoothing_fallbacks + 1):
            if self.mode == "anytime" and self.cond():
                return          # out of time: no search (~5 ms on a 1000-object roadmap)
            t = self.clock()
            e = rm.edge_arrays()
            rm._sync()
            banned = None
            if rm.banned:
                banned = np.zeros(len(e.src), dtype=bool)
                banned[list(rm.banned)] = True
            xy = np.stack([rm.nx, rm.ny], axis=1)
            res = shortest_path(rm.n_nodes, e.src, e.dst, e.cost, xy, source=0, target=1,
                                banned=banned)
            self.profile["search"] = self.profile.get("search", 0.0) + self.clock() - t
            if not math.isfinite(res.cost) or res.cost >= self.best_cost * (1 - 1e-12):
                return
            if self.mode == "anytime" and self.cond():
                return          # out of time: keep what was emitted before (valid or none)
            t = self.clock()
            raw = rm.edge_geometries(res.edge_ids, _CAND_STEP_M)
            sm = self.smoother.smooth(raw, self._smoothing_cancel())
            self.profile["smoothing"] = self.profile.get("smoothing", 0.0) + self.clock() - t
            if sm.interrupted:
                return          # out of time mid-smoothing: keep what was emitted before
            if sm.ok:
                self.best_cost = res.cost
                if self.mode == "anytime" and self.p.options.edge_pruning:
                    rm.bound = res.cost * (1 + 1e-9) + 1e-9
                em = self.emitted
                if (em is None or not self.p.options.rank_by_smoothed
                        or sm.cost is None or em.cost is None or sm.cost < em.cost):
                    # PlannerOptions.rank_by_smoothed: a cheaper roadmap path whose smoothed
                    # path is longer does not replace the one emitted (it still bounds c)
                    self.best_edges = res.edge_ids
                    self.emitted = sm
                if self.first_path_s is None:
                    self.first_path_s = self._elapsed()
                return
            self.smoothing_failures += 1
            rm.banned.add(int(res.edge_ids[sm.fail_edge]))

    def _smoothing_cancel(self) -> Callable[[], bool] | None:
        """Poll for Smoother.smooth (anytime only): once the termination condition fires, a
        smoothing in progress may still finish within `smoothing_grace_s` (a path delivered a few
        ms late beats none), but at most half the budget of a deadline (a 5 ms budget: 2.5 ms;
        the stage running then still ends), after that it is abandoned."""
        if self.mode != "anytime":
            return None
        fired: list[float] = []
        grace_s = self.p.options.smoothing_grace_s
        if self.budget_s is not None and math.isfinite(self.budget_s):
            grace_s = min(grace_s, 0.5 * self.budget_s)

        def cancelled() -> bool:
            if not fired:
                if self.cond():
                    fired.append(self.clock())
                return False
            return self.clock() - fired[0] > grace_s

        return cancelled

    def _proven_no_path(self, gids: list[int]) -> bool:
        """Sound proof: n_s and n_g separated by a hole of some group's K union."""
        ps = shapely.Point(self.start.x, self.start.y)
        pg = shapely.Point(self.goal.x, self.goal.y)
        for g in gids:
            k = self.obs.group(g).k
            for poly in getattr(k, "geoms", [k]):
                for ring in getattr(poly, "interiors", []):
                    hole = shapely.Polygon(ring)
                    if hole.contains(ps) != hole.contains(pg):
                        return True
        return False

    def _trapped(self, in_r: np.ndarray) -> bool:
        """Sound §5.2 early stop (planner/escape.py): n_s (n_g) has no edge, every group within
        6r is in R, and no 'arc + straight' motion gets 4r away from it."""
        if self.emitted is not None:
            return False
        r = self.p.turn_radius_m
        if self.start.distance_to(self.goal) <= 6.0 * r:
            return False
        rm = self.rm
        checks = ((0, self.start, rm.has_out_edge),
                  (1, self.goal, rm.has_in_edge))
        for key, pose, has_edge in checks:
            if key in self._escape_done:
                continue
            near = near_groups(self.obs, pose, 6.0 * r)
            if not bool(np.all(in_r[near])) or has_edge(key):
                continue
            self._escape_done.add(key)
            probe = pose if key == 0 else Pose2D(pose.x, pose.y, pose.heading_rad + math.pi)
            t = self.clock()
            ok = can_escape(self.obs, probe, turn_radius_m=r, bounds=self.pl.bounds)
            self.profile["escape"] = self.profile.get("escape", 0.0) + self.clock() - t
            if not ok:
                return True
        return False

    def _paper_stop(self, in_r: np.ndarray) -> bool:
        """§5.2 as written (PlannerOptions.termination = "paper"), checked after every group
        step: no path yet, there ARE objects within 2r of n_s (n_g), all of them are in R, and
        no edge leaves n_s (reaches n_g). The paper explains the rule for terminals close to
        objects ("if there are objects within a 2r distance of n_s or n_g, then they will be
        added to R first"), so a terminal with no object within 2r never triggers it (read
        literally, the condition would then hold vacuously and stop the search after its first
        group whenever that group's nodes are hidden from n_s). Not sound in principle — a
        farther node may still be reachable; in the ablation (README) it never reported no_path
        where a path exists, but it cannot stop a terminal trapped with no object within 2r
        (a start facing the operating area's edge), which then runs over the whole queue."""
        if self.emitted is not None:
            return False
        two_r = 2.0 * self.p.turn_radius_m
        obs = self.obs
        for key, pose, has_edge in ((0, self.start, self.rm.has_out_edge),
                                    (1, self.goal, self.rm.has_in_edge)):
            near = np.unique(obs.group_of[obs.distances(pose.x, pose.y) <= two_r])
            if len(near) and bool(np.all(in_r[near])) and not has_edge(key):
                return True
        return False

    def _emit(self) -> None:
        """One IterationEvent (and snapshot). A query answered by its quick path alone (no
        roadmap: `rm` unset) reports 0 nodes and edges and the path's length as its cost."""
        self.iteration += 1
        rm = getattr(self, "rm", None)
        if rm is None:
            cost = None if self.quick is None else self.quick.cost
            nodes = edges = 0
        else:
            cost = None if not math.isfinite(self.best_cost) else self.best_cost
            nodes, edges = rm.n_nodes, rm.n_edges
        ev = IterationEvent(iteration=self.iteration, t_s=self._elapsed(), cost=cost,
                            objects_added=self.objects_added, nodes=nodes, edges=edges)
        self.events.append(ev)
        if self.on_iteration is not None:
            self.on_iteration(ev)
        if self.on_snapshot is not None:
            self.on_snapshot(self._snapshot(ev))

    def _snapshot(self, ev: IterationEvent) -> RoadmapSnapshot:
        rm = getattr(self, "rm", None)
        if rm is None:                   # the quick path alone
            best = None if self.quick is None else \
                np.asarray(self.quick.poses, dtype=np.float64)[:, :2]
            return RoadmapSnapshot(
                iteration=ev.iteration, t_s=ev.t_s, safety_bounds=(), min_bounds=(),
                node_xy=np.empty((0, 2)), edge_strips=(), voronoi_strips=(),
                best_path_xy=best, cost=ev.cost)
        rm._sync()
        groups = [self.obs.group(g) for g in rm.added_groups]
        best_xy = None
        if len(self.best_edges):
            best_xy = np.concatenate([rm.edge_geometry(int(i), 1.0)[:, :2]
                                      for i in self.best_edges])
        return RoadmapSnapshot(
            iteration=ev.iteration, t_s=ev.t_s,
            safety_bounds=tuple(g.b for g in groups), min_bounds=tuple(g.k for g in groups),
            node_xy=np.stack([rm.nx, rm.ny], axis=1), edge_strips=rm.strips(),
            voronoi_strips=rm.voronoi_strips(), best_path_xy=best_xy, cost=ev.cost)

    # -- Alg. 2 -----------------------------------------------------------------------------
    def _run_batch(self) -> PlanResult:
        gids = list(range(self.obs.n_groups))
        if gids:
            self.rm.add_groups(gids)
        self.objects_added = self.obs.n
        if self._proven_no_path(gids):
            self._emit()
            return self._result(PlanStatus.NO_PATH, TerminationReason.NO_PATH_PROVEN)
        self._search_and_smooth()
        self._emit()
        self.cond.on_iteration()
        return self._result(PlanStatus.OPTIMAL, TerminationReason.COMPLETED)

    # -- Alg. 3 -----------------------------------------------------------------------------
    def _interrupted(self) -> PlanResult:
        reason = self.cond.reason() or TerminationReason.DEADLINE
        return self._result(PlanStatus.INTERRUPTED, reason)

    def _run_anytime(self) -> PlanResult:
        obs = self.obs
        if obs.n == 0:
            self._search_and_smooth()
            self._emit()
            self.cond.on_iteration()
            return self._result(PlanStatus.OPTIMAL, TerminationReason.COMPLETED)
        opts = self.p.options
        if self.cond():
            return self._interrupted()      # (the distances below: ~3 ms at 2000 objects)
        if opts.object_order == "segment":
            seg = shapely.LineString([(self.start.x, self.start.y),
                                      (self.goal.x, self.goal.y)]) \
                if self.start.distance_to(self.goal) > 0 \
                else shapely.Point(self.start.x, self.start.y)
            dist = shapely.distance(obs.polys, seg)
        else:                                              # §5.2: distance to n_s and n_g
            dist = np.minimum(obs.distances(self.start.x, self.start.y),
                              obs.distances(self.goal.x, self.goal.y))
        lb = obs.lower_bounds(self.start, self.goal)
        defer = opts.deferred_vprime
        sched = _Schedule(obs, dist, lb, defer_m=opts.vprime_defer_factor * self.p.d_safe_m,
                          per_step=opts.groups_per_step)
        sg = obs.sg
        # the direct curve n_s → n_g may already be a path
        self._search_and_smooth()
        while True:
            if self.cond():
                return self._interrupted()
            step = sched.next_step(self.best_cost, found=self.emitted is not None)
            if step.kind == "done":
                if not self.events:          # everything pruned by the direct curve's bound
                    self._emit()
                    self.cond.on_iteration()
                return self._result(PlanStatus.OPTIMAL, TerminationReason.COMPLETED)
            if step.kind == "vprime":
                n_edges = self.rm.n_edges
                if not self.rm.add_vprime(step.groups, cancelled=self.cond):
                    return self._interrupted()
                if self.rm.n_edges != n_edges:     # an empty V′ cannot change the path
                    self._search_and_smooth()
                self._emit()
                self.cond.on_iteration()
                continue
            gs = step.groups                               # Alg. 3 l.8–14: add to R
            now: set[int] = set()
            later: list[tuple[float, int]] = []
            for g, key in zip(gs, step.keys, strict=True):
                if not self._may_have_vprime(g):
                    continue                               # nothing to build, now or later
                if not defer or obs.group(g).b.intersects(sg):
                    now.add(g)                             # a start / goal inside b needs it
                else:
                    later.append((key, g))
            ok = self.rm.add_groups(gs, cancelled=self.cond, vprime=now,
                                    defer_links=opts.defer_links and self.emitted is None)
            self.objects_added += sum(len(obs.members[g]) for g in gs)
            if not ok:
                return self._interrupted()
            for key, g in later:
                sched.defer_vprime(g, key)
            self._search_and_smooth()                      # l.16–17 A*, bound c, smoothing
            if self.rm.pending:
                # PlannerOptions.defer_links: the step's bitangents and port curves, pruned by
                # the bound of a path found without them (same step, same iteration)
                if self.cond() or not self.rm.add_pending(cancelled=self.cond):
                    return self._interrupted()
                self._search_and_smooth()
            if (self._paper_stop(sched.in_r) if opts.termination == "paper"
                    else self._proven_no_path(gs) or self._trapped(sched.in_r)):
                self._emit()
                return self._result(PlanStatus.NO_PATH, TerminationReason.NO_PATH_PROVEN)
            self._emit()
            self.cond.on_iteration()

    def _may_have_vprime(self, g: int) -> bool:
        """False for a group of one convex object: its K is convex, so its V′ is empty
        (planner/voronoi.py returns nothing for it) and need not be built or queued."""
        members = self.obs.members[g]
        if len(members) != 1:
            return True
        o = self.obs.polys[members[0]]
        return bool(o.area < 0.999 * o.convex_hull.area)
