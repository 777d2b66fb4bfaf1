"""Planner behaviour on hand-made scenes, certified by the independent checker (eval.judges.check)."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest
import shapely

from eval.formats.plans import Scenario
from eval.judges.check import check_plan
from planner import VVPlanner, plan
from planner.dubins import shortest_path
from planner.termination import Cancel, Deadline, MaxIterations
from planner.types import (
    IterationEvent,
    PlannerParams,
    PlanResult,
    PlanStatus,
    Pose2D,
    RoadmapSnapshot,
    TerminationReason,
)

P = PlannerParams()
BOUNDS = (-20.0, -40.0, 140.0, 40.0)


def _scenario(obstacles, start, goal, bounds=BOUNDS, params=P) -> Scenario:
    return Scenario(bounds=bounds, obstacles=tuple(obstacles), start=start, goal=goal,
                    params=params, extra={})


def _certified(obstacles, start, goal, *, mode="anytime", bounds=BOUNDS, **kw) -> PlanResult:
    res = plan(obstacles, start, goal, params=P, mode=mode, bounds=bounds, **kw)
    if res.status is PlanStatus.INTERRUPTED and not res.found:
        # interrupted before any path: nothing to certify (the brief's "possibly none")
        assert res.cost is None and len(res.poses) == 0
        return res
    report = check_plan(_scenario(obstacles, start, goal, bounds), res.to_json())
    assert report.ok, [(v.rule, v.message, v.s_m) for v in report.violations]
    return res


def _disc(x, y, r, n=16):
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return shapely.Polygon(np.column_stack([x + r * np.cos(a), y + r * np.sin(a)]))


def _ring_of_discs(cx, cy, radius, count, r=1.0):
    return [_disc(cx + radius * math.cos(t), cy + radius * math.sin(t), r)
            for t in np.linspace(0, 2 * np.pi, count, endpoint=False)]


FIELD = [_disc(30, 2, 1.5), _disc(45, -6, 2.0), _disc(52, 4, 1.0), _disc(60, 0.5, 1.2),
         shapely.box(75, -10, 80, -1), shapely.box(75, 3, 80, 12), _disc(95, -3, 1.8)]


@pytest.mark.parametrize("mode", ["anytime", "batch"])
def test_no_obstacles_cost_is_dubins_distance(mode: str) -> None:
    start, goal = Pose2D(0, 0, 0.3), Pose2D(60, -20, 2.5)
    res = _certified([], start, goal, mode=mode)
    expect = shortest_path(start, goal, turn_radius_m=P.turn_radius_m).length_m
    assert res.status is PlanStatus.OPTIMAL
    assert res.cost == pytest.approx(expect, rel=1e-6, abs=1e-6)
    np.testing.assert_allclose(res.poses[0], start.as_tuple(), atol=1e-9)
    np.testing.assert_allclose(res.poses[-1], goal.as_tuple(), atol=1e-9)
    assert np.hypot(*np.diff(res.poses[:, :2], axis=0).T).max() <= P.sample_step_m + 1e-9


def test_field_cost_bounds_and_anytime_equals_batch() -> None:
    start, goal = Pose2D(0, 0, 0), Pose2D(120, 0, 0)
    a = _certified(FIELD, start, goal, mode="anytime")
    b = _certified(FIELD, start, goal, mode="batch")
    assert a.status is PlanStatus.OPTIMAL and b.status is PlanStatus.OPTIMAL
    assert a.roadmap_cost == pytest.approx(b.roadmap_cost, rel=1e-6)
    assert a.cost <= b.cost * (1 + 1e-6)      # honest ranking: never longer than batch
    dubins = shortest_path(start, goal, turn_radius_m=P.turn_radius_m).length_m
    assert a.cost >= dubins - 1e-9
    assert a.cost >= start.distance_to(goal)
    # the straight line is blocked: the path must go around something
    assert a.cost > dubins + 0.1
    costs = [ev.cost for ev in a.iterations if ev.cost is not None]
    assert costs == sorted(costs, reverse=True)
    assert a.stats["iterations"] == len(a.iterations) >= 1
    assert set(a.profile) >= {"buffer", "edges", "collision", "search", "smoothing"}


def test_gap_path_follows_the_centreline() -> None:
    """Gap of width 6 m (2·d_min < w < 2·d_safe) between two long blocks: the path through it
    stays within 0.1 m of the gap centreline y = 0 (maximal clearance)."""
    w = 6.0
    blocks = [shapely.box(40, w / 2, 60, w / 2 + 8), shapely.box(40, -w / 2 - 8, 60, -w / 2)]
    start, goal = Pose2D(0, 9, 0), Pose2D(100, -7, 0)
    res = _certified(blocks, start, goal)
    assert res.status is PlanStatus.OPTIMAL
    xy = res.poses[:, :2]
    inside = (xy[:, 0] > 41) & (xy[:, 0] < 59)
    assert inside.sum() > 100
    assert np.abs(xy[inside, 1]).max() <= 0.1


def test_gap_between_discs_is_crossed_near_its_middle() -> None:
    """Two discs 7 m apart (surface gap 5 m): crossing between them, the path passes within
    0.1 m of the gap's midpoint (on the medial axis)."""
    obs = [_disc(50, 4.5, 1.0, n=32), _disc(50, -4.5, 1.0, n=32)]
    start, goal = Pose2D(0, 6, 0), Pose2D(100, -6, 0)
    res = _certified(obs, start, goal)
    xy = res.poses[:, :2]
    i = np.argmin(np.abs(xy[:, 0] - 50))
    assert abs(xy[i, 1]) <= 0.1


@pytest.mark.parametrize("mode", ["anytime", "batch"])
def test_boxed_in_start_is_no_path_quickly(mode: str) -> None:
    ring = _ring_of_discs(0, 0, 7.0, 14)
    res = _certified(ring + FIELD, Pose2D(0, 0, 0), Pose2D(120, 0, 0), mode=mode)
    assert res.status is PlanStatus.NO_PATH and res.cost is None and len(res.poses) == 0
    if mode == "anytime":
        assert res.termination is TerminationReason.NO_PATH_PROVEN
        assert res.stats["objects_added"] < len(ring) + len(FIELD)


def test_unreachable_goal_is_no_path() -> None:
    ring = _ring_of_discs(120, 0, 7.0, 14)
    res = _certified(ring, Pose2D(0, 0, 0), Pose2D(120, 0, 0))
    assert res.status is PlanStatus.NO_PATH


def test_invalid_start_and_goal() -> None:
    obs = [_disc(10, 0, 1.0)]
    r1 = plan(obs, Pose2D(10, 2.2, 0), Pose2D(60, 0, 0), bounds=BOUNDS)
    assert r1.status is PlanStatus.INVALID_START and not r1.found
    r2 = plan(obs, Pose2D(60, 0, 0), Pose2D(11.0, 1.0, 0), bounds=BOUNDS)
    assert r2.status is PlanStatus.INVALID_GOAL
    # 1.52 m from the disc: valid although inside the polygonal K buffer (chord error band);
    # heading away from it, the SG relief lets it leave B
    r3 = _certified(obs, Pose2D(10, 2.52, math.pi / 2), Pose2D(60, 0, 0))
    assert r3.status is PlanStatus.OPTIMAL


def test_misuse_raises() -> None:
    with pytest.raises(TypeError):
        plan([shapely.Point(0, 0)], Pose2D(0, 0, 0), Pose2D(1, 1, 0))
    with pytest.raises(ValueError):
        plan([], Pose2D(0, 0, math.nan), Pose2D(1, 1, 0))
    with pytest.raises(ValueError):
        plan([], Pose2D(0, 0, 0), Pose2D(1, 1, 0), mode="fast")  # type: ignore[arg-type]


def test_max_iterations_interrupts_with_best_so_far() -> None:
    start, goal = Pose2D(0, 0, 0), Pose2D(120, 0, 0)
    full = _certified(FIELD, start, goal)
    assert full.stats["iterations"] > 1
    res = _certified(FIELD, start, goal, termination=MaxIterations(1))
    assert res.status is PlanStatus.INTERRUPTED
    assert res.termination is TerminationReason.ITERATION_CAP
    assert len(res.iterations) == 1
    if res.found:
        assert res.cost >= full.cost - 1e-9


def test_zero_deadline_interrupts_without_a_path() -> None:
    res = _certified(FIELD, Pose2D(0, 0, 0), Pose2D(120, 0, 0), termination=Deadline(0.0))
    assert res.status is PlanStatus.INTERRUPTED
    assert res.termination is TerminationReason.DEADLINE


def test_cancel_from_another_thread() -> None:
    cancel = Cancel()
    started, done = threading.Event(), threading.Event()

    def worker() -> None:
        started.wait(10)
        cancel.terminate()
        done.set()

    def on_iteration(ev: IterationEvent) -> None:
        started.set()
        done.wait(10)          # the other thread cancels while we are mid-plan

    th = threading.Thread(target=worker)
    th.start()
    res = _certified(FIELD, Pose2D(0, 0, 0), Pose2D(120, 0, 0), termination=cancel,
                     on_iteration=on_iteration)
    th.join()
    assert res.status is PlanStatus.INTERRUPTED
    assert res.termination is TerminationReason.CANCELLED
    assert len(res.iterations) == 1


def test_events_snapshots_and_reuse() -> None:
    events: list[IterationEvent] = []
    snaps: list[RoadmapSnapshot] = []
    planner = VVPlanner(FIELD, P, bounds=BOUNDS)
    start, goal = Pose2D(0, 0, 0), Pose2D(120, 0, 0)
    r1 = planner.plan(start, goal, on_iteration=events.append, on_snapshot=snaps.append)
    assert [e.iteration for e in events] == list(range(1, len(events) + 1))
    assert len(snaps) == len(events)
    last = snaps[-1]
    assert last.node_xy.shape[1] == 2 and len(last.edge_strips) == r1.stats["edges"]
    assert last.best_path_xy is not None and last.cost == events[-1].cost
    # a second query on the same planner (buffers and groups reused) = a fresh planner
    r2 = planner.plan(goal, start)
    r3 = plan(FIELD, goal, start, bounds=BOUNDS)
    assert r2.cost == pytest.approx(r3.cost, rel=1e-12)
    # determinism
    r4 = planner.plan(start, goal)
    assert r4.cost == r1.cost and np.array_equal(r4.poses, r1.poses)


def test_start_and_goal_inside_safety_buffer() -> None:
    """Docking-like: start and goal 2.5 m from objects (inside B, outside K): SG relief."""
    obs = [shapely.box(20, 3.0, 40, 10), shapely.box(20, -10, 40, -3.0)]
    res = _certified(obs, Pose2D(10, 0, 0), Pose2D(30, 0, 0))
    assert res.status is PlanStatus.OPTIMAL
    assert np.abs(res.poses[:, 1]).max() <= 0.1


def test_degenerate_queries() -> None:
    # start == goal: the empty motion
    res = _certified([_disc(10, 10, 1.0)], Pose2D(0, 0, 0), Pose2D(0, 0, 0))
    assert res.status is PlanStatus.OPTIMAL and res.cost == 0.0
    # start outside the operating area
    res = plan([], Pose2D(-100, 0, 0), Pose2D(0, 0, 0), bounds=BOUNDS)
    assert res.status is PlanStatus.INVALID_START


def test_holey_and_multi_part_obstacles() -> None:
    """A square ring (polygon with a hole) and a two-part MultiPolygon: the goal inside the
    ring's hole is unreachable while the ring is closed, reachable through a door wider than
    2·d_safe (a door in ONE object has no V′: only gaps between different objects do)."""
    outer = shapely.box(40, -25, 80, 25)
    ring = outer.difference(shapely.box(45, -20, 75, 20))
    multi = shapely.MultiPolygon([shapely.box(20, 6, 24, 10), shapely.box(20, -10, 24, -6)])
    res = _certified([ring, multi], Pose2D(0, 0, 0), Pose2D(60, 0, 0))
    assert res.status is PlanStatus.NO_PATH
    assert res.termination is TerminationReason.NO_PATH_PROVEN
    opened = ring.difference(shapely.box(39, -7, 46, 7))          # a 14 m door at x = 40
    res = _certified([opened, multi], Pose2D(0, 0, 0), Pose2D(60, 0, 0))
    assert res.status is PlanStatus.OPTIMAL


@pytest.mark.parametrize("mode", ["anytime", "batch"])
def test_start_facing_a_wall_cannot_turn_is_no_path(mode: str) -> None:
    """Start 4 m in front of a long wall, heading at it (r = 2.5 m: every turn comes within
    d_min): no path; anytime proves it early (planner/escape.py) instead of adding everything."""
    wall = shapely.box(4, -30, 6, 30)
    field = [_disc(-70 + 15 * k, 25, 1.0) for k in range(4)]          # separate groups
    res = _certified([wall, *field], Pose2D(0, 0, 0), Pose2D(-60, 0, math.pi), mode=mode,
                     bounds=(-80.0, -40.0, 40.0, 40.0))
    assert res.status is PlanStatus.NO_PATH
    if mode == "anytime":
        assert res.termination is TerminationReason.NO_PATH_PROVEN
        assert res.stats["objects_added"] < 1 + len(field)


# -- manoeuvre nodes of constrained terminals (planner/escape.py) ---------------------------
def test_boxed_in_goal_gets_manoeuvre_nodes_and_an_early_first_path() -> None:
    """Benchmark draw (500 objects, seed 0, index 39): the goal is 1.3 m from the area's east
    edge, facing two buoys 2.3 m and 3.6 m away, so both its turning circles are blocked.
    Without manoeuvre nodes the first e_g edge appeared only after 92 objects (81 iterations);
    with them the first path comes within a few iterations."""
    from eval.bench.scenarios import random_scenario, scenario_seed
    from eval.judges.check import check_plan
    from planner.escape import turning_circles_blocked
    from planner.geometry import Obstacles

    sc = random_scenario(500, seed=scenario_seed(0, 500, 39))
    obs = Obstacles(list(sc.obstacles), sc.params, sc.start, sc.goal)
    r = sc.params.turn_radius_m
    assert turning_circles_blocked(obs, sc.goal, turn_radius_m=r, bounds=sc.bounds)
    assert not turning_circles_blocked(obs, sc.start, turn_radius_m=r, bounds=sc.bounds)
    res = plan(list(sc.obstacles), sc.start, sc.goal, params=sc.params, bounds=sc.bounds,
               termination=MaxIterations(10))
    assert res.stats["manoeuvre_nodes"] >= 1
    assert res.cost is not None and len(res.poses)      # a path within 10 iterations
    assert check_plan(sc, res.to_json()).ok


def test_manoeuvre_edges_end_exactly_at_the_terminal() -> None:
    """The goal's manoeuvre edge 'straight, then arc' (reversed prefix) ends at n_g with n_g's
    heading; the start's 'arc, then straight' begins at n_s."""
    from eval.bench.scenarios import random_scenario, scenario_seed
    from planner.escape import manoeuvres
    from planner.geometry import CollisionChecker, Obstacles
    from planner.roadmap import Roadmap

    sc = random_scenario(500, seed=scenario_seed(0, 500, 39))
    obs = Obstacles(list(sc.obstacles), sc.params, sc.start, sc.goal)
    chk = CollisionChecker(obs, refine_all=False, bounds=sc.bounds)
    rm = Roadmap(obs, chk, sc.params, sc.start, sc.goal, profile={}, clock=lambda: 0.0)
    r = sc.params.turn_radius_m
    g = sc.goal
    probe = Pose2D(g.x, g.y, g.heading_rad + math.pi)
    assert rm.add_manoeuvres(1, *manoeuvres(obs, probe, turn_radius_m=r, bounds=sc.bounds)) >= 1
    assert rm.add_manoeuvres(0, *manoeuvres(obs, sc.start, turn_radius_m=r, bounds=sc.bounds)) >= 1
    e = rm.edge_arrays()
    for i in range(len(e.src)):
        pts = rm.edge_geometry(i, 0.05)
        if e.dst[i] == 1:
            assert np.hypot(pts[-1, 0] - g.x, pts[-1, 1] - g.y) < 1e-9
            assert abs(math.remainder(pts[-1, 2] - g.heading_rad, 2 * math.pi)) < 1e-9
        else:
            assert e.src[i] == 0 and np.allclose(pts[0], sc.start.as_tuple())
        assert rm.nx[e.src[i]] == pytest.approx(pts[0, 0]) and rm.nx[e.dst[i]] == pytest.approx(pts[-1, 0])


@pytest.mark.parametrize("gap, blocked", [(1.45, True), (1.55, False)])
def test_turning_circle_blocked_exactly_at_d_min(gap: float, blocked: bool) -> None:
    """One square beside the starboard circle only: that circle meets K iff the square comes
    within d_min (1.5 m) of it; the port circle is kept clear by the operating-area test."""
    from planner.escape import turning_circles_blocked
    from planner.geometry import Obstacles

    r = PlannerParams().turn_radius_m
    p = Pose2D(0.0, 0.0, 0.0)           # heading east: starboard circle centred at (0, −r)
    sq = shapely.box(-0.5, -2 * r - gap - 1.0, 0.5, -2 * r - gap)   # below the circle
    obs = Obstacles([sq], PlannerParams(), p, Pose2D(50.0, 0.0, 0.0))
    # port circle (centre (0, r)) leaves an area whose top edge is at y = 2r − 0.1
    bounds = (-50.0, -50.0, 50.0, 2 * r - 0.1)
    assert turning_circles_blocked(obs, p, turn_radius_m=r, bounds=bounds) is blocked
    assert not turning_circles_blocked(obs, p, turn_radius_m=r, bounds=(-50, -50, 50, 50))


def test_edge_geometries_equal_edge_geometry_one_by_one() -> None:
    """The batched samples of a path's edges (what smoothing gets) are edge_geometry's, edge by
    edge, bit for bit: Dubins edges, straight bitangents, ∂b arcs and V′ pieces of the field."""
    from eval.bench.suite_robotx import LEGS, _load
    from planner.geometry import CollisionChecker, Obstacles
    from planner.roadmap import KIND_DUBINS, Roadmap

    sc = _load(LEGS[2])
    obs = Obstacles(list(sc.obstacles), sc.params, sc.start, sc.goal)
    chk = CollisionChecker(obs, refine_all=True, bounds=sc.bounds)
    rm = Roadmap(obs, chk, sc.params, sc.start, sc.goal, profile={}, clock=lambda: 0.0)
    rm.add_direct()
    assert rm.add_groups(list(range(obs.n_groups)), vprime=set(range(obs.n_groups)))
    e = rm.edge_arrays()
    ids = np.random.default_rng(3).permutation(len(e.src))[:400]
    kinds = e.kind[ids]
    assert (kinds == KIND_DUBINS).any() and (kinds != KIND_DUBINS).any()
    for step in (0.5, 0.05):
        got = rm.edge_geometries(ids, step)
        assert len(got) == len(ids)
        for g, i in zip(got, ids.tolist(), strict=True):
            assert g.tobytes() == rm.edge_geometry(i, step).tobytes()
    assert rm.edge_geometries(np.empty(0, np.int64), 0.5) == []
