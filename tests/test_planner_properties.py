"""Property tests of the REAL planner (planner.api.plan) certified by the independent checker
(eval.judges.check.check_plan), on seeded random scenarios of the paper's §5.2 distribution
(issues 3 and 4, "How we will know it works"):

- every plan on ≥ 300 random scenarios (500 m × 500 m, non-overlapping regular 16-gons of
  circumradius 0.5–2 m, 0…200 objects, random free start/goal) passes check_plan and never
  raises; plus a dense group (60 m × 60 m) where objects actually block, group and form gaps;
- run to completion, anytime roadmap cost == batch roadmap cost (relative 1e-6), its emitted
  (shortest smoothed) path never longer than batch's, and the same status on the same ≥ 300
  scenarios; the best cost never increases across iterations;
- every returned path passes check_plan whatever the budget (Deadline 1 ms, 10 ms, 100 ms, none);
- without obstacles the cost equals the Dubins distance (1e-6); with obstacles it is never below.

Scenario `<group>-n<count>-s<seed>` is `random_scenario(count, seed=seed, size_m=<group size>)`
from eval.bench.scenarios, so any failure reproduces from its test id.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from eval.bench.scenarios import random_scenario
from eval.judges.check import check_plan
from planner.api import plan
from planner.dubins import shortest_path
from planner.termination import Deadline
from planner.types import PlannerParams, PlanResult, PlanStatus, Pose2D

# Checker property: 300 scenarios of the paper's distribution (500 m × 500 m, 0…200 objects, most
# of them small — few small scenarios touch an object at all, the dense group carries the geometry)
_PAPER_COUNTS = (0, 0, 1, 2, 3, 5, 5, 8, 10, 10, 15, 20, 25, 25, 30, 50, 50, 100)
PAPER_CASES = [("paper", _PAPER_COUNTS[i % len(_PAPER_COUNTS)], 1000 + i, 500.0)
               for i in range(280)]
PAPER_CASES += [("paper", (150, 200)[i % 2], 1280 + i, 500.0) for i in range(20)]
# Dense: 5–40 objects in 60 m × 60 m — groups, V′ gaps, starts/goals in B, no-path cases.
DENSE_CASES = [("dense", 5 + (i * 7) % 36, 5000 + i, 60.0) for i in range(60)]
CHECK_CASES = PAPER_CASES + DENSE_CASES
# anytime == batch: batch is O(m²) in all objects, so smaller counts (0…50) for the 300 paper
# cases, plus the same dense group (where pruning and refinement actually matter).
_EQ_COUNTS = (0, 1, 2, 3, 5, 5, 8, 10, 10, 15, 20, 25, 25, 50, 50)
EQ_CASES = [("eq", _EQ_COUNTS[i % len(_EQ_COUNTS)], 3000 + i, 500.0) for i in range(300)]
EQ_CASES += DENSE_CASES
BUDGET_CASES = [("budget", (25, 50, 100)[i % 3], 8000 + i, 500.0) for i in range(15)] + [
    ("budget-dense", 10 + (i * 5) % 30, 9000 + i, 60.0) for i in range(9)]

NO_SOLUTION = {PlanStatus.NO_PATH, PlanStatus.SMOOTHING_FAILED, PlanStatus.INVALID_START,
               PlanStatus.INVALID_GOAL}


def _id(case: tuple[str, int, int, float]) -> str:
    return f"{case[0]}-n{case[1]}-s{case[2]}"


def _scenario(count: int, seed: int, size_m: float):
    return random_scenario(count, seed=seed, size_m=size_m)


def _plan(count: int, seed: int, size_m: float, mode: str) -> PlanResult:
    s = _scenario(count, seed, size_m)
    return plan(list(s.obstacles), s.start, s.goal, params=s.params, mode=mode, bounds=s.bounds)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _certify(scen, res: PlanResult) -> None:
    report = check_plan(scen, res.to_json())
    assert report.ok, [f"{v.rule}: {v.message} at s={v.s_m}" for v in report.violations]
    if res.found:
        assert res.status in (PlanStatus.OPTIMAL, PlanStatus.INTERRUPTED)
        for pose, want in ((res.poses[0], scen.start), (res.poses[-1], scen.goal)):
            assert np.allclose(pose[:2], (want.x, want.y), atol=1e-6)
            assert abs(_wrap(pose[2] - want.heading_rad)) < 1e-6
        lower = shortest_path(scen.start, scen.goal, turn_radius_m=scen.params.turn_radius_m)
        assert res.cost >= lower.length_m * (1 - 1e-6) - 1e-9  # no path beats the Dubins one
    else:
        assert res.cost is None and len(res.poses) == 0
        assert res.status in NO_SOLUTION | {PlanStatus.INTERRUPTED}


def _start_goal_validity(scen, res: PlanResult) -> None:
    """invalid_start / invalid_goal exactly when a pose is within d_min (5 % slack for the
    polygonal buffer the planner may use)."""
    if not scen.obstacles:
        return
    polys = np.asarray(scen.obstacles)
    d_min = scen.params.d_min_m
    ds = shapely.distance(polys, shapely.Point(scen.start.x, scen.start.y)).min()
    dg = shapely.distance(polys, shapely.Point(scen.goal.x, scen.goal.y)).min()
    if ds < d_min * 0.999 or dg < d_min * 0.999:
        assert res.status in (PlanStatus.INVALID_START, PlanStatus.INVALID_GOAL), (ds, dg)
        if ds >= d_min * 1.05:
            assert res.status is PlanStatus.INVALID_GOAL
        if dg >= d_min * 1.05:
            assert res.status is PlanStatus.INVALID_START
    if ds > d_min * 1.05 and dg > d_min * 1.05:
        assert res.status not in (PlanStatus.INVALID_START, PlanStatus.INVALID_GOAL)


def _assert_monotone(res: PlanResult) -> None:
    """Best cost never increases across iterations; once a path exists it stays."""
    costs = [ev.cost for ev in res.iterations]
    seen = False
    best = math.inf
    for c in costs:
        if c is None:
            assert not seen, f"best cost went back to None: {costs}"
            continue
        seen = True
        assert c <= best * (1 + 1e-12), f"best cost increased: {costs}"
        best = c
    t = [ev.t_s for ev in res.iterations]
    assert t == sorted(t)
    assert [ev.iteration for ev in res.iterations] == list(range(1, len(t) + 1)) or not t
    # the events carry the ROADMAP's cost (the bound c); a path found only by the quick route
    # (PlannerOptions.quick_route, planner/quick.py) has no roadmap cost
    if res.roadmap_cost is not None and costs:
        assert costs[-1] is not None
    if res.found and res.roadmap_cost is None:
        assert res.profile.get("quick", 0.0) > 0.0 and res.first_path_s is not None


@pytest.mark.parametrize("case", CHECK_CASES, ids=_id)
def test_anytime_plan_passes_checker(case: tuple[str, int, int, float]) -> None:
    _, n, seed, size = case
    scen = _scenario(n, seed, size)
    res = _plan(n, seed, size, "anytime")
    assert res.status is not PlanStatus.INTERRUPTED          # no termination condition given
    _certify(scen, res)
    _start_goal_validity(scen, res)
    assert res.stats["objects_added"] <= n
    _assert_monotone(res)
    if n == 0:
        assert res.found and res.status is PlanStatus.OPTIMAL


@pytest.mark.parametrize("case", EQ_CASES, ids=_id)
def test_anytime_equals_batch_to_completion(case: tuple[str, int, int, float]) -> None:
    _, n, seed, size = case
    scen = _scenario(n, seed, size)
    anytime = _plan(n, seed, size, "anytime")
    batch = _plan(n, seed, size, "batch")
    _certify(scen, batch)
    _assert_monotone(anytime)
    assert anytime.status == batch.status
    if batch.cost is None:
        assert anytime.cost is None
    else:
        # same roadmap optimum (or none in both: the path is the quick route's, the same in
        # both modes); the path emitted (shortest smoothed) is never longer
        if batch.roadmap_cost is None:
            assert anytime.roadmap_cost is None
            assert anytime.cost == batch.cost
        else:
            assert anytime.roadmap_cost == pytest.approx(batch.roadmap_cost, rel=1e-6)
        assert anytime.cost <= batch.cost * (1 + 1e-6)


@pytest.mark.parametrize("budget_ms", [1.0, 10.0, 100.0, None], ids=lambda b: f"budget{b}")
@pytest.mark.parametrize("case", BUDGET_CASES, ids=_id)
def test_every_returned_path_passes_checker_whatever_budget(
    case: tuple[str, int, int, float], budget_ms: float | None
) -> None:
    _, n, seed, size = case
    scen = _scenario(n, seed, size)
    term = None if budget_ms is None else Deadline(budget_ms / 1000.0)
    res = plan(list(scen.obstacles), scen.start, scen.goal, params=scen.params,
               mode="anytime", termination=term, bounds=scen.bounds)
    _certify(scen, res)
    if budget_ms is None:
        assert res.status is not PlanStatus.INTERRUPTED
    elif res.status is PlanStatus.INTERRUPTED:
        assert res.termination.value == "deadline"


@settings(max_examples=60, derandomize=True, deadline=None)
@given(
    sx=st.floats(0, 200), sy=st.floats(0, 200), sh=st.floats(-math.pi, math.pi),
    gx=st.floats(0, 200), gy=st.floats(0, 200), gh=st.floats(-math.pi, math.pi),
    r=st.sampled_from([1.0, 2.5, 7.0]),
)
def test_no_obstacles_cost_is_dubins_distance(sx, sy, sh, gx, gy, gh, r) -> None:
    start, goal = Pose2D(sx, sy, sh), Pose2D(gx, gy, gh)
    params = PlannerParams(turn_radius_m=r)
    expect = shortest_path(start, goal, turn_radius_m=r).length_m
    for mode in ("anytime", "batch"):   # no operating-area bounds: the Dubins path is free
        res = plan([], start, goal, params=params, mode=mode)
        assert res.status is PlanStatus.OPTIMAL and res.found
        assert res.cost == pytest.approx(expect, rel=1e-6, abs=1e-6)


def test_goal_near_a_buoy_and_the_edge_regression() -> None:
    """Bench seed 0, count 500, index 1: the goal is 2 m from a buoy, 6 m from the area's edge,
    heading into it. The planner once added all 500 objects (≈ 2 min) before saying no_path.
    With the relief SG holding the goal's turning circles (PlannerParams.d_sg_m = max(4r,
    d_safe)) it is reachable: the plan must be optimal, certified, and not need the whole
    field. Structural, not timed."""
    from pathlib import Path

    from eval.formats.plans import load_scenario

    path = Path(__file__).parent / "data/planner_failures/slow_no_path_n500_bench_seed0_index1.json"
    scen = load_scenario(path)
    res = plan(list(scen.obstacles), scen.start, scen.goal, params=scen.params,
               bounds=scen.bounds)
    assert res.status is PlanStatus.OPTIMAL
    assert res.stats["objects_added"] < len(scen.obstacles)
    assert res.cost >= scen.start.distance_to(scen.goal)
    _certify(scen, res)
