"""The RobotX 2018 obstacle field (paper Fig. 9): the nine lawn-mower legs planned on the map
perceived at t = 100 s of data/logs/robotx2018_field.mcap (tests/data/field_legs/), and a
hand-made field of small balls 8 m apart whose d_safe buffers merge into one b, so that a path
across it must follow V′ (the medial axis between the balls)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import shapely

from eval.formats.plans import Scenario, load_scenario
from eval.judges.check import check_plan
from planner import VVPlanner, plan
from planner.types import PlannerOptions, PlannerParams, PlanStatus, Pose2D

LEGS = Path(__file__).parent / "data" / "field_legs"
# Leg 5 ends 0.4 m beside a V′ edge with a heading 38° off it: the only Dubins approaches start
# their S-turn ~5 m before the goal. A relief of d_SG = 3r = 7.5 m forbade them; the default
# d_SG = max(4r, d_safe) = 10 m admits them (test_leg5_needs_the_4r_relief_disc). Every leg
# plans.


def _leg(i: int) -> Scenario:
    return load_scenario(LEGS / f"field_leg{i}.json")


def _certify(scen: Scenario, res) -> None:  # type: ignore[no-untyped-def]
    rep = check_plan(scen, res.to_json())
    assert rep.ok, rep.violations


@pytest.fixture(scope="module")
def lawn_mower():
    """All nine legs on ONE VVPlanner (the replay case: one map, consecutive waypoints)."""
    first = _leg(1)
    pl = VVPlanner(list(first.obstacles), first.params, bounds=first.bounds)
    out = {}
    for i in range(1, 10):
        scen = _leg(i)
        assert scen.obstacles == first.obstacles       # one map for the whole lawn-mower
        out[i] = (scen, {m: pl.plan(scen.start, scen.goal, mode=m)
                         for m in ("batch", "anytime")})
    return out


@pytest.mark.parametrize("leg", range(1, 10))
def test_field_leg_plans_and_passes_the_checker(lawn_mower, leg: int) -> None:
    scen, res = lawn_mower[leg]
    for mode in ("batch", "anytime"):
        assert res[mode].status is PlanStatus.OPTIMAL, (mode, res[mode].termination)
        _certify(scen, res[mode])


@pytest.mark.parametrize("leg", range(1, 10))
def test_field_leg_anytime_equals_batch(lawn_mower, leg: int) -> None:
    _, res = lawn_mower[leg]
    assert res["anytime"].status is res["batch"].status
    if res["batch"].roadmap_cost is None:
        # both answered by the quick path (the direct Dubins curve, optimal): the same path
        assert res["anytime"].roadmap_cost is None
        assert np.array_equal(res["anytime"].poses, res["batch"].poses)
    elif res["batch"].cost is not None:
        # same roadmap optimum; the path emitted (shortest smoothed) is never longer
        assert res["anytime"].roadmap_cost == pytest.approx(res["batch"].roadmap_cost, rel=1e-6)
        assert res["anytime"].cost <= res["batch"].cost * (1 + 1e-6)


def test_field_legs_share_one_group_map(lawn_mower) -> None:
    """With d_safe = 5 the balls' buffers (plus the sub-r free slivers between them) form one
    group, the paper's Fig. 9 situation."""
    from planner.geometry import Obstacles

    scen = _leg(1)
    obs = Obstacles(list(scen.obstacles), scen.params, scen.start, scen.goal)
    assert obs.n_groups == 1


def test_leg5_needs_the_4r_relief_disc_or_manoeuvre_nodes() -> None:
    """Leg 5's goal is boxed in: with the default 4r relief disc the plan needs no help; with a
    3r disc (the paper's 1.5r radius) only the goal's manoeuvre nodes (planner/escape.py) reach
    it — before they existed that leg had no path at 3r."""
    scen = _leg(5)
    assert scen.params.d_sg_m == pytest.approx(10.0)   # the default max(4r, d_safe)
    res = plan(list(scen.obstacles), scen.start, scen.goal, params=scen.params, mode="batch",
               bounds=scen.bounds)
    assert res.status is PlanStatus.OPTIMAL
    _certify(scen, res)
    # the roadmap's reach (the quick path alone answers this leg: the direct curve is clear)
    narrow = PlannerParams(d_min_m=1.5, d_safe_m=5.0, turn_radius_m=2.5, sg_diameter_m=7.5,
                           options=PlannerOptions(quick_route=False))
    res = plan(list(scen.obstacles), scen.start, scen.goal, params=narrow, mode="batch",
               bounds=scen.bounds)
    assert res.status is PlanStatus.OPTIMAL and res.stats["manoeuvre_nodes"] > 0
    _certify(scen, res)


# -- a hand-made field --------------------------------------------------------------------
def _ball(x: float, y: float, radius_m: float = 0.3) -> shapely.Polygon:
    return shapely.Point(x, y).buffer(radius_m, quad_segs=4)


def _grid_field() -> tuple[list[shapely.Polygon], Pose2D, Pose2D]:
    """5 × 3 balls 8 m apart (surface gaps 7.4 m < 2·d_safe: one merged b); start and goal
    inside b, off the x = 12 column gap's centreline, both heading north."""
    balls = [_ball(8.0 * i, 8.0 * j) for i in range(5) for j in range(3)]
    return balls, Pose2D(10.8, -2.5, math.pi / 2), Pose2D(13.2, 18.5, math.pi / 2)


@pytest.mark.parametrize("mode", ["batch", "anytime"])
def test_grid_field_path_follows_the_gap_centreline(mode: str) -> None:
    balls, start, goal = _grid_field()
    params = PlannerParams()
    bounds = (-10.0, -15.0, 42.0, 31.0)
    res = plan(balls, start, goal, params=params, mode=mode, bounds=bounds)
    assert res.status is PlanStatus.OPTIMAL
    from planner.geometry import Obstacles

    obs = Obstacles(balls, params, start, goal)
    assert obs.n_groups == 1
    # start and goal lie inside b (closer than d_safe to a ball)
    assert 1.5 < obs.clearance(start.x, start.y) < 5.0
    assert 1.5 < obs.clearance(goal.x, goal.y) < 5.0
    xy = res.poses[:, :2]
    # through the middle row's gap between the balls at (8, 8) and (16, 8): inside the gap (between
    # the balls' facing surfaces, |y - 8| <= ball radius) on the centreline, with the gap's
    # maximal clearance (half its width) to the smoother's 5 cm tolerance
    in_gap = np.abs(xy[:, 1] - 8.0) <= 0.3
    assert in_gap.any()
    assert np.abs(xy[in_gap, 0] - 12.0).max() <= 0.1
    half_gap = (16.0 - 8.0) / 2 - 0.3
    near = np.abs(xy[:, 1] - 8.0) <= 2.0
    clear = np.min([shapely.distance(shapely.points(xy[near]), b) for b in balls[5:15]], axis=0)
    assert clear.min() >= half_gap - 0.05
    scen = Scenario(bounds=bounds, obstacles=tuple(balls), start=start, goal=goal,
                    params=params)
    _certify(scen, res)
