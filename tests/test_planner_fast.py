"""Issue 13 parts 2 and 3: a 1000-vertex obstacle (the planner does not rely on perception
simplifying for it) and the fast first path (PlannerOptions.defer_links). Timings are in
scripts/bench_robotx.py, not here; these tests check what the speed-ups must keep."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import shapely

from eval.formats.plans import Scenario, load_scenario
from eval.judges.check import check_plan
from planner import PlannerOptions, PlannerParams, plan
from planner.geometry import _JAGGED_VERTICES, buffer_distance, grow
from planner.termination import MaxIterations
from planner.types import PlanStatus, Pose2D

LEGS = Path(__file__).parent / "data" / "field_legs"


def _jagged(n: int = 1000, seed: int = 3) -> shapely.Polygon:
    """An elongated outline of n vertices with ±0.8 m radial noise (a perceived hull)."""
    rng = np.random.default_rng(seed)
    th = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    rad = 12.0 + rng.uniform(-0.8, 0.8, n)
    return shapely.Polygon(np.c_[rad * np.cos(th), 0.6 * rad * np.sin(th)])


@pytest.mark.parametrize("d_m", [1.5, 5.0])
def test_two_step_growth_contains_the_true_offset(d_m: float) -> None:
    poly = _jagged()
    q = PlannerParams().buffer_quad_segs
    grown = grow(np.array([poly], dtype=object), buffer_distance(d_m, q), q)[0]
    assert shapely.get_num_coordinates(poly) > _JAGGED_VERTICES + 1    # the two-step path
    true = poly.buffer(d_m, quad_segs=64)                               # ~ the exact offset
    assert grown.contains(true)
    # and not much more than the one-step buffer of the same distance
    one = poly.buffer(buffer_distance(d_m, q), quad_segs=q)
    assert grown.symmetric_difference(one).area < 0.01 * one.area


@pytest.mark.parametrize("start, goal", [
    (Pose2D(-25.0, 0.0, 0.0), Pose2D(25.0, 0.0, 0.0)),
    (Pose2D(-25.0, -3.0, 0.5), Pose2D(0.0, -12.0, 0.0)),
])
def test_a_1000_vertex_obstacle_plans_a_checked_path(start: Pose2D, goal: Pose2D) -> None:
    poly = _jagged()
    sc = Scenario(bounds=(-60.0, -60.0, 60.0, 60.0), obstacles=(poly,), start=start,
                  goal=goal, params=PlannerParams())
    for mode in ("anytime", "batch"):
        res = plan([poly], start, goal, params=sc.params, bounds=sc.bounds, mode=mode)
        assert res.status is PlanStatus.OPTIMAL, (mode, res.status)
        rep = check_plan(sc, res.to_json())
        assert rep.ok, rep.violations


def _field(i: int, **opts: object):  # type: ignore[no-untyped-def]
    sc = load_scenario(LEGS / f"field_leg{i}.json")
    # the roadmap's links are what these tests look at: no quick path (it answers legs 1, 5,
    # 7 and 9 alone, tests/test_planner_quick.py)
    opts = {"quick_route": False, **opts}
    params = dataclasses.replace(sc.params,
                                 options=dataclasses.replace(PlannerOptions(), **opts))
    return sc, params


@pytest.mark.parametrize("leg", [1, 2, 4, 9])
def test_deferred_links_keep_the_optimum_and_prune_edges(leg: int) -> None:
    sc, on = _field(leg, defer_links=True)
    _, off = _field(leg, defer_links=False)
    a = plan(list(sc.obstacles), sc.start, sc.goal, params=on, bounds=sc.bounds)
    b = plan(list(sc.obstacles), sc.start, sc.goal, params=off, bounds=sc.bounds)
    assert a.status is b.status is PlanStatus.OPTIMAL
    assert a.roadmap_cost == pytest.approx(b.roadmap_cost, rel=1e-9)
    assert a.stats["iterations"] == b.stats["iterations"]
    assert a.stats["edges"] <= b.stats["edges"]
    assert check_plan(sc, a.to_json()).ok


def test_first_paths_found_before_the_links_pass_the_checker() -> None:
    """Legs 2, 3 and 5 find their first path through V′ and the relief edges alone (1, 4 and 9
    have one before the field's group is added): with deferred links the step's links are
    then pruned by its bound, and the path is valid."""
    for leg in (2, 3, 5):
        sc, on = _field(leg, defer_links=True)
        _, off = _field(leg, defer_links=False)
        a = plan(list(sc.obstacles), sc.start, sc.goal, params=on, bounds=sc.bounds,
                 termination=MaxIterations(1))
        b = plan(list(sc.obstacles), sc.start, sc.goal, params=off, bounds=sc.bounds,
                 termination=MaxIterations(1))
        assert a.found and check_plan(sc, a.to_json()).ok
        assert a.stats["edges"] < b.stats["edges"], leg
        assert a.cost is not None and b.cost is not None


def _grid() -> list[shapely.Polygon]:
    """150 small squares 3 m apart: their d_safe buffers make ONE group (> _UNION_SINGLE)."""
    return [shapely.box(x, y, x + 0.6, y + 0.6)
            for x in np.arange(0.0, 30.0, 3.0) for y in np.arange(0.0, 45.0, 3.0)]


def test_a_large_group_is_built_in_chunks_that_poll_the_deadline() -> None:
    """Issue 13 part 4: the union of a big group's buffers polls the termination condition;
    an interrupted build keeps its chunks, and the next query on the map finishes it and plans
    exactly what a cold planner plans."""
    from planner import VVPlanner
    from planner.geometry import _UNION_SINGLE
    from planner.termination import TerminationCondition
    from planner.types import TerminationReason

    polys = _grid()
    assert len(polys) > _UNION_SINGLE
    box = (-60.0, -60.0, 90.0, 110.0)
    s, g = Pose2D(-30.0, 20.0, 0.0), Pose2D(60.0, 20.0, 0.0)
    # the roadmap's build is what is tested: without the quick route, which would spend the
    # 0.5 ms before the obstacle set is built
    warm = VVPlanner(polys, PlannerParams(options=PlannerOptions(quick_route=False)),
                     bounds=box)

    class FirstChunk(TerminationCondition):
        """Fires once the union has its first chunk (a deadline that falls in there)."""

        def __call__(self) -> bool:
            b = warm._base
            return b is not None and "b_chunks" in b._group_static.get(0, {})

        def reason(self) -> TerminationReason | None:
            return TerminationReason.DEADLINE if self() else None

    cut = warm.plan(s, g, termination=FirstChunk())
    assert cut.status is PlanStatus.INTERRUPTED
    static = warm._base._group_static[0] if warm._base is not None else {}
    # the direct curve crosses the grid, so its check builds the group: cancelled in there
    assert "b" not in static and "b_chunks" in static   # the union was not finished ...
    full = warm.plan(s, g)                         # ... and is finished by the next query
    cold = VVPlanner(polys, PlannerParams(options=PlannerOptions(quick_route=False)),
                     bounds=box).plan(s, g)
    assert full.status is cold.status is PlanStatus.OPTIMAL
    assert full.cost == cold.cost and np.array_equal(full.poses, cold.poses)
    assert "b" in static and "b_chunks" not in static
    one = shapely.union_all(warm._base.b_of(np.arange(len(polys))))
    assert static["b"].symmetric_difference(one).area < 1e-6 * one.area


# -- long builds on the map's worker (planner.geometry.Builds, issue 13 part 4) -------------
DOCK = Path(__file__).resolve().parents[1] / "data" / "scenarios" / "robotx2018_dock.json"


def _while_building(vv, kind: str):  # type: ignore[no-untyped-def]
    """A termination condition that fires while a build of `kind` ("obstacles", "vprime",
    "union") is running on vv's worker: a deadline that falls inside that build."""
    from planner.termination import TerminationCondition
    from planner.types import TerminationReason

    def match(key: object) -> bool:
        if kind == "obstacles":
            return key == "obstacles"
        if kind == "vprime":
            return isinstance(key, tuple) and key[0] == "vprime"
        return isinstance(key, tuple) and isinstance(key[0], int)

    class WhileBuilding(TerminationCondition):
        def __call__(self) -> bool:
            return any(match(k) for k in list(vv._builds._pending))

        def reason(self) -> TerminationReason | None:
            return TerminationReason.DEADLINE

    return WhileBuilding()


def _roadmap_only(sc: Scenario) -> PlannerParams:
    return dataclasses.replace(sc.params, options=dataclasses.replace(sc.params.options,
                                                                      quick_route=False))


@pytest.mark.parametrize(("kind", "quick"), [("obstacles", False), ("vprime", False),
                                           ("vprime", True)])
def test_a_query_cancelled_during_a_build_returns_and_the_next_one_plans_as_cold(
        kind: str, quick: bool, monkeypatch: pytest.MonkeyPatch) -> None:
    """The obstacle set and a group's V′ are built on the map's worker while the query polls
    its condition: cancelled in there, the query returns at once (interrupted); the build goes
    on, and the next query on the planner uses it and plans exactly what a cold planner plans."""
    import time

    import planner.geometry as geometry
    import planner.voronoi as voronoi
    from planner import VVPlanner

    # the build made slow (50 ms more), so that the query's poll surely falls inside it
    mod, name = (geometry, "group_labels") if kind == "obstacles" else (voronoi, "_diagram")
    orig = getattr(mod, name)

    def slow(*a, **k):  # type: ignore[no-untyped-def]
        time.sleep(0.05)
        return orig(*a, **k)

    monkeypatch.setattr(mod, name, slow)
    # V′ goes to the worker for groups of >= 4 objects: the field's one group of 24
    sc = load_scenario(DOCK) if kind == "obstacles" else load_scenario(LEGS / "field_leg2.json")
    # with the quick route, the next query's quick route runs beside the build left running
    params = sc.params if quick else _roadmap_only(sc)
    warm = VVPlanner(list(sc.obstacles), params, bounds=sc.bounds)
    cut = warm.plan(sc.start, sc.goal, termination=_while_building(warm, kind))
    assert cut.status is PlanStatus.INTERRUPTED and cut.found is quick
    if kind == "vprime":
        assert cut.stats["nodes"] > 0        # the roadmap had started: cancelled in V′
    full = warm.plan(sc.start, sc.goal)
    cold = VVPlanner(list(sc.obstacles), params, bounds=sc.bounds).plan(sc.start, sc.goal)
    assert full.status is cold.status is PlanStatus.OPTIMAL
    assert full.cost == cold.cost and np.array_equal(full.poses, cold.poses)
    assert not warm._builds._pending
    assert warm._base is not None and warm._base.vprime_cache    # the pieces were kept


def test_builds_run_inline_without_a_condition() -> None:
    """Batch (and a run without a termination condition) builds on the caller's thread."""
    from planner import VVPlanner

    sc = load_scenario(DOCK)
    vv = VVPlanner(list(sc.obstacles), _roadmap_only(sc), bounds=sc.bounds)
    res = vv.plan(sc.start, sc.goal, mode="batch")
    assert res.status is PlanStatus.OPTIMAL and vv._builds._pool is None


def test_an_error_in_a_build_reaches_the_caller() -> None:
    from planner.geometry import Builds

    def boom() -> None:
        raise ValueError("bad geometry")

    b = Builds()
    with pytest.raises(ValueError, match="bad geometry"):
        b.run("x", boom, lambda: False)
    assert not b._pending


def _left_pending(fn):  # type: ignore[no-untyped-def]
    """A Builds with fn submitted under the key "x" and left running by a Ctrl-C."""
    from planner.geometry import Builds

    def interrupt() -> bool:
        raise KeyboardInterrupt

    b = Builds()
    with pytest.raises(KeyboardInterrupt):
        b.run("x", fn, interrupt)
    assert "x" in b._pending
    return b


def test_a_ctrl_c_while_waiting_keeps_the_build_pending() -> None:
    """Ctrl-C while a query waits leaves the build on the map's books: the next query waits
    for it (`drain`) instead of starting on the map beside it."""
    import time


    done = []

    def slow() -> None:
        time.sleep(0.05)
        done.append(True)

    b = _left_pending(slow)
    b.drain(lambda: False)
    assert done == [True] and not b._pending


def test_max_wait_tells_how_long_a_build_may_run_unwatched() -> None:
    """TerminationCondition.max_wait_s: inf for conditions that change only at iterations
    (a build then runs inline), the time left for a deadline, None (poll) when unknown."""
    import time

    from planner import VVPlanner
    from planner.termination import AnyOf, Cancel, Deadline, MaxIterations, Never

    assert Never().max_wait_s() == math.inf
    cap = MaxIterations(2)
    assert cap.max_wait_s() == math.inf
    cap.on_iteration()
    cap.on_iteration()
    assert cap.max_wait_s() == 0.0
    d = Deadline(0.5)
    d.start()
    w = d.max_wait_s()
    assert w is not None and 0.0 < w <= 0.5
    ticks = iter(range(1000))
    assert Deadline(0.5, clock=lambda: float(next(ticks))).max_wait_s() is None
    assert Cancel().max_wait_s() is None
    assert AnyOf(Never(), Cancel()).max_wait_s() is None
    both = AnyOf(Deadline(10.0), MaxIterations(5))
    both.start()
    w = both.max_wait_s()
    assert w is not None and 9.0 < w <= 10.0
    # to completion (Never), the builds run on the caller's thread
    sc = load_scenario(LEGS / "field_leg2.json")
    vv = VVPlanner(list(sc.obstacles), sc.params, bounds=sc.bounds)
    assert vv.plan(sc.start, sc.goal).status is PlanStatus.OPTIMAL and vv._builds._pool is None
    vv = VVPlanner(list(sc.obstacles), sc.params, bounds=sc.bounds)
    t = time.perf_counter()
    res = vv.plan(sc.start, sc.goal, termination=Deadline(30.0))
    assert res.status is PlanStatus.OPTIMAL and vv._builds._pool is not None
    assert time.perf_counter() - t < 30.0


def test_wait_builds_lets_a_build_left_running_finish(monkeypatch: pytest.MonkeyPatch) -> None:
    """VVPlanner.wait_builds (the benchmark calls it after each timed row): the build a
    cancelled query left on the worker finishes; a build that failed is dropped, not raised."""
    import time

    import planner.geometry as geometry
    from planner import VVPlanner

    orig = geometry.group_labels

    def slow(*a, **k):  # type: ignore[no-untyped-def]
        time.sleep(0.05)          # the obstacle-set build outlasts the query's first poll
        return orig(*a, **k)

    monkeypatch.setattr(geometry, "group_labels", slow)
    sc = load_scenario(LEGS / "field_leg2.json")
    vv = VVPlanner(list(sc.obstacles), _roadmap_only(sc), bounds=sc.bounds)
    cut = vv.plan(sc.start, sc.goal, termination=_while_building(vv, "obstacles"))
    assert cut.status is PlanStatus.INTERRUPTED
    vv.wait_builds()
    assert not vv._builds._pending and vv._base is not None

    def slow_boom() -> None:
        time.sleep(0.02)
        raise ValueError("bad geometry")

    b = _left_pending(slow_boom)
    b.wait_idle()
    assert not b._pending


def test_the_cyclic_gc_is_paused_during_a_query_with_a_deadline() -> None:
    """A full collection (13–23 ms in a benchmark worker) was the tail past the budget at
    1000–2000 objects: an anytime query with a deadline of up to 10 s runs with the cyclic GC
    off and restores it after; without a deadline, in batch mode or with a longer deadline
    the GC is left alone, and a GC the caller turned off stays off."""
    import gc

    from planner import VVPlanner
    from planner.termination import Deadline

    sc = load_scenario(DOCK)
    seen: list[bool] = []

    def run(**kw: object) -> bool:
        seen.clear()
        vv = VVPlanner(list(sc.obstacles), sc.params, bounds=sc.bounds)
        res = vv.plan(sc.start, sc.goal, on_iteration=lambda ev: seen.append(gc.isenabled()),
                      **kw)  # type: ignore[arg-type]
        vv.wait_builds()
        assert res.found and seen
        return all(seen)

    assert gc.isenabled()
    assert not run(termination=Deadline(5.0)) and not any(seen)
    assert gc.isenabled()
    assert run()
    assert run(termination=Deadline(5.0), mode="batch")
    assert run(termination=Deadline(60.0))
    gc.disable()
    try:
        assert not run(termination=Deadline(5.0))
        assert not gc.isenabled()
    finally:
        gc.enable()


def test_the_smoothing_grace_is_at_most_half_the_budget() -> None:
    """With a 4 ms budget the quick route / a smoothing may run 2 ms past it (not 5 ms)."""
    from planner import VVPlanner
    from planner.api import _Query
    from planner.termination import Deadline

    sc = load_scenario(DOCK)
    vv = VVPlanner(list(sc.obstacles), sc.params, bounds=sc.bounds)
    for budget, grace in ((0.004, 0.002), (0.1, sc.params.options.smoothing_grace_s)):
        q = _Query(vv, sc.start, sc.goal, "anytime", Deadline(budget), None, None)
        now = [0.0]
        q.clock = lambda now=now: now[0]  # type: ignore[method-assign]
        q.cond = _Fired()
        q.budget_s = budget                    # as run() reads it from the started Deadline
        cancel = q._smoothing_cancel()
        assert cancel is not None and not cancel()          # fires here: the grace starts
        now[0] = grace * 0.95
        assert not cancel()
        now[0] = grace * 1.05
        assert cancel()


class _Fired:
    """A condition that has fired."""

    def __call__(self) -> bool:
        return True
