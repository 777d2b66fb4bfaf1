"""Independent plan checker: accepts a valid Dubins plan, catches every rule, CLI exit codes."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Point, Polygon

from eval.cli import main
from eval.formats.plans import Scenario, save_scenario, write_plan
from eval.judges.check import MAX_RUNS_PER_RULE, _clearance, check_plan
from planner.dubins import shortest_path
from planner.types import PlannerParams, Pose2D

R = 2.5
START = Pose2D(0.0, 0.0, 0.0)
GOAL = Pose2D(30.0, 12.0, 1.2)
OBSTACLES = (
    Point(12.0, -6.0).buffer(1.0, quad_segs=4),
    Polygon([(20, 20), (26, 20), (26, 24), (20, 24)]),
    Polygon([(-8, -8), (-4, -8), (-6, -3)]),
)


def scenario(**kw: Any) -> Scenario:
    args: dict[str, Any] = dict(bounds=(-20.0, -20.0, 50.0, 40.0), obstacles=OBSTACLES,
                                start=START, goal=GOAL, params=PlannerParams(), extra={})
    args.update(kw)
    return Scenario(**args)


def dubins_plan(start: Pose2D = START, goal: Pose2D = GOAL, *, step: float = 0.1,
                r: float = R) -> dict[str, Any]:
    p = shortest_path(start, goal, turn_radius_m=r)
    return {"status": "optimal", "cost": p.length_m, "poses": p.sample(step).tolist()}


def rules(report: Any) -> set[str]:
    return {v.rule for v in report.violations}


# --- valid plans -----------------------------------------------------------------------------

def test_valid_dubins_plan_is_accepted() -> None:
    plan = dubins_plan()
    rep = check_plan(scenario(), plan)
    assert rep.ok, rep.violations
    xy = np.asarray(plan["poses"])[:, :2]
    expect = min(shapely.LineString(xy).distance(o) for o in OBSTACLES)
    assert rep.min_clearance_m == pytest.approx(expect, abs=1e-9)
    assert rep.max_curvature_per_m == pytest.approx(1 / R, rel=1e-3)
    assert rep.length_m == pytest.approx(plan["cost"], rel=1e-4)
    assert rep.n_poses == len(plan["poses"])
    json.dumps(rep.to_json(), allow_nan=False)


def test_valid_chained_dubins_plan_is_accepted() -> None:
    mid = Pose2D(10.0, 15.0, math.pi)
    a = shortest_path(START, mid, turn_radius_m=R)
    b = shortest_path(a.end(), GOAL, turn_radius_m=R)
    poses = np.vstack([a.sample(0.05), b.sample(0.05)[1:]])
    plan = {"status": "interrupted", "cost": a.length_m + b.length_m, "poses": poses.tolist()}
    rep = check_plan(scenario(), plan)
    assert rep.ok, rep.violations


def test_no_path_plan_has_nothing_to_certify() -> None:
    rep = check_plan(scenario(), {"status": "no_path", "cost": None, "poses": []})
    assert rep.ok and rep.n_poses == 0 and rep.min_clearance_m is None
    assert "nothing to certify" in rep.notes[0]


# --- clearance geometry against shapely as an oracle -------------------------------------------

def test_clearance_matches_shapely_on_random_scenes() -> None:
    rng = np.random.default_rng(7)
    for _ in range(6):
        polys = [Point(*rng.uniform(0, 60, 2)).buffer(rng.uniform(0.3, 3), quad_segs=4)
                 for _ in range(25)]
        polys.append(Polygon([(30, 30), (40, 30), (40, 40), (35, 33), (30, 40)]))  # concave
        holed = Polygon([(45, 5), (58, 5), (58, 18), (45, 18)],
                        [[(48, 8), (55, 8), (55, 15), (48, 15)]])
        polys.append(holed)
        steps = rng.normal(0, 0.05, (3000, 2)) + np.array([0.02, 0.02])
        xy = np.cumsum(steps, axis=0) + rng.uniform(0, 40, 2)
        d, t = _clearance(xy, polys)
        tree_d = shapely.distance(shapely.linestrings(np.stack([xy[:-1], xy[1:]], axis=1)),
                                  shapely.union_all(polys))
        np.testing.assert_allclose(d, tree_d, atol=1e-9)
        # the reported closest point really is at that distance
        k = np.argsort(d)[:50]
        pts = xy[k] + t[k, None] * (xy[k + 1] - xy[k])
        np.testing.assert_allclose(
            shapely.distance(shapely.points(pts), shapely.union_all(polys)), d[k], atol=1e-9)
        # with a horizon (what check_plan uses): exact below it, global minimum exact
        for horizon in (1.5, 0.01):
            dh, _ = _clearance(xy, polys, horizon_m=horizon)
            near = tree_d < horizon + 0.5
            np.testing.assert_allclose(dh[near], tree_d[near], atol=1e-9)
            assert np.all(dh[~near] >= horizon)
            assert dh.min() == pytest.approx(tree_d.min(), abs=1e-9)


def test_clearance_far_from_everything_still_exact() -> None:
    polys = [Point(100.0, 50.0).buffer(2.0, quad_segs=4), Polygon([(-40, 0), (-30, 0), (-35, 9)])]
    xy = np.c_[np.linspace(0, 20, 401), np.sin(np.linspace(0, 6, 401))]
    d, _ = _clearance(xy, polys, horizon_m=1.5)
    expect = shapely.LineString(xy).distance(shapely.union_all(polys))
    assert d.min() == pytest.approx(expect, abs=1e-9) and expect > 20


def test_multipolygon_obstacles_are_split() -> None:
    plan = dubins_plan()
    xy = np.asarray(plan["poses"])[:, :2]
    cx, cy = xy[len(xy) // 2]
    multi = shapely.MultiPolygon([Point(cx, cy + 1.0).buffer(0.3), Point(-15, -15).buffer(1.0)])
    rep = check_plan(scenario(), plan, obstacles=[multi, Polygon()])
    assert rules(rep) == {"clearance"}
    assert rep.min_clearance_m == pytest.approx(
        shapely.LineString(xy).distance(multi), abs=1e-9)
    with pytest.raises(TypeError, match="polygons"):
        check_plan(scenario(), plan, obstacles=[Point(0, 0)])


def test_single_pose_plan() -> None:
    sc = scenario(goal=START)
    assert check_plan(sc, {"status": "optimal", "cost": 0.0, "poses": [list(START.as_tuple())]}).ok
    rep = check_plan(sc, {"status": "optimal", "cost": 0.0, "poses": [[0.0, 0.0, 0.0]]},
                     obstacles=[Point(0.5, 0.0).buffer(0.2)])
    assert rules(rep) == {"clearance"} and rep.min_clearance_m == pytest.approx(0.3, abs=1e-2)


def test_clearance_inside_a_hole_free_obstacle_is_zero() -> None:
    big = Polygon([(-100, -100), (100, -100), (100, 100), (-100, 100)])
    rep = check_plan(scenario(), dubins_plan(), obstacles=[big])
    assert rules(rep) == {"clearance"}
    assert rep.min_clearance_m == 0.0
    assert "inside an obstacle" in rep.violations[0].message


# --- every rule caught ------------------------------------------------------------------------

def test_rule_status() -> None:
    sc = scenario()
    assert rules(check_plan(sc, {"status": "optimal", "cost": 1.0, "poses": []})) == {"status"}
    rep = check_plan(sc, {"status": "no_path", "cost": None, "poses": [[0, 0, 0]]})
    assert rules(rep) == {"status"} and not rep.ok
    assert rules(check_plan(sc, {"status": "invalid_start", "cost": 3.0, "poses": []})) == {
        "status"}
    assert rules(check_plan(sc, {"status": "interrupted", "cost": 3.0, "poses": []})) == {
        "status"}
    # the budget ran out before a first path: nothing claimed, nothing to certify
    rep = check_plan(sc, {"status": "interrupted", "cost": None, "poses": []})
    assert rep.ok and "before a first path" in rep.notes[0]


def test_rule_start_and_goal() -> None:
    plan = dubins_plan()
    rep = check_plan(scenario(start=Pose2D(1e-4, 0.0, 0.0)), plan)
    assert rules(rep) == {"start"}
    assert rep.violations[0].s_m == 0.0
    rep = check_plan(scenario(goal=Pose2D(30.0, 12.0, 1.2 + 1e-5)), plan)
    assert rules(rep) == {"goal"}
    assert rep.violations[0].s_m == pytest.approx(rep.length_m)
    # heading compared modulo 2 pi
    assert check_plan(scenario(goal=Pose2D(30.0, 12.0, 1.2 - 2 * math.pi)), plan).ok


def test_rule_bounds() -> None:
    plan = dubins_plan()
    rep = check_plan(scenario(bounds=(-20.0, -20.0, 50.0, 10.0)), plan)
    assert rules(rep) == {"bounds"}
    v = rep.violations[0]
    assert v.y == pytest.approx(12.0) and v.s_m == pytest.approx(rep.length_m)


def test_rule_spacing() -> None:
    plan = dubins_plan(step=0.02)
    poses = plan["poses"]
    plan["poses"] = poses[:100] + poses[106:]         # one 0.12 m gap
    rep = check_plan(scenario(), plan)
    assert rules(rep) == {"spacing"}
    assert rep.violations[0].s_m == pytest.approx(99 * 0.02 + 0.06, abs=0.01)


def test_rule_cost() -> None:
    plan = dubins_plan()
    assert rules(check_plan(scenario(), dict(plan, cost=plan["cost"] * 1.01))) == {"cost"}
    assert check_plan(scenario(), dict(plan, cost=plan["cost"] * 1.004)).ok
    assert rules(check_plan(scenario(), dict(plan, cost=None))) == {"cost"}


def test_rule_clearance_locates_the_violation() -> None:
    plan = dubins_plan()
    xy = np.asarray(plan["poses"])[:, :2]
    cx, cy = xy[len(xy) // 2] + np.array([0.0, 1.0])
    buoy = Point(cx, cy).buffer(0.3, quad_segs=4)
    rep = check_plan(scenario(obstacles=(*OBSTACLES, buoy)), plan)
    assert rules(rep) == {"clearance"}
    v = rep.violations[0]
    assert math.hypot(v.x - cx, v.y - cy) == pytest.approx(rep.min_clearance_m + 0.3, abs=0.01)
    assert rep.min_clearance_m < 1.0
    # a stricter clearance threshold on an otherwise valid plan
    rep = check_plan(scenario(), plan, min_clearance_m=rep.min_clearance_m + 100)
    assert rules(rep) == {"clearance"}


def test_rule_clearance_crossing_thin_obstacle_between_poses() -> None:
    # a 1 cm wall crossed between two poses: no pose inside, the segment crosses it
    plan = {"status": "optimal", "cost": 10.0,
            "poses": [[0.1 * i, 0.0, 0.0] for i in range(101)]}
    wall = Polygon([(5.04, -3), (5.05, -3), (5.05, 3), (5.04, 3)])
    sc = scenario(goal=Pose2D(10.0, 0.0, 0.0), obstacles=(wall,))
    rep = check_plan(sc, plan)
    assert rules(rep) == {"clearance"} and rep.min_clearance_m == 0.0
    assert rep.violations[0].x == pytest.approx(5.04, abs=1e-9)


def test_rule_curvature() -> None:
    plan = dubins_plan(step=0.05)                      # r = 2.5 path ...
    sc = scenario(params=PlannerParams(turn_radius_m=3.0))   # ... checked against r = 3
    rep = check_plan(sc, plan)
    assert rules(rep) == {"curvature"}
    assert rep.max_curvature_per_m == pytest.approx(1 / R, rel=1e-3)
    assert {"heading turns", "three-point"} <= {w for v in rep.violations
                                                 for w in ("heading turns", "three-point")
                                                 if w in v.message}


def test_rule_curvature_turn_on_the_spot() -> None:
    poses = [[0.1 * i, 0.0, 0.0] for i in range(51)]
    poses.insert(26, [2.5, 0.0, 0.5])                  # same position, heading jumps
    poses[27][2] = 0.0
    plan = {"status": "optimal", "cost": 5.0, "poses": poses}
    rep = check_plan(scenario(goal=Pose2D(5.0, 0.0, 0.0)), plan)
    assert "curvature" in rules(rep)
    assert rep.to_json()["max_curvature_per_m"] is None    # infinite -> null in JSON
    json.dumps(rep.to_json(), allow_nan=False)


def test_rule_heading() -> None:
    # a straight run whose poses all point 0.1 rad off the direction of travel
    poses = [[0.1 * i, 0.0, 0.1] for i in range(101)]
    sc = scenario(start=Pose2D(0, 0, 0.1), goal=Pose2D(10.0, 0.0, 0.1))
    rep = check_plan(sc, {"status": "optimal", "cost": 10.0, "poses": poses})
    assert rules(rep) == {"heading"}
    # driving backwards
    poses = [[0.1 * i, 0.0, math.pi] for i in range(101)]
    sc = scenario(start=Pose2D(0, 0, math.pi), goal=Pose2D(10.0, 0.0, math.pi))
    rep = check_plan(sc, {"status": "optimal", "cost": 10.0, "poses": poses})
    assert rules(rep) == {"heading"}
    assert "backwards" in rep.violations[0].message


def test_many_runs_are_capped() -> None:
    poses = [[0.1 * i, 0.0, 0.0] for i in range(201)]
    for i in range(1, 200, 4):                         # 50 separate heading glitches
        poses[i][2] = 0.3
    sc = scenario(goal=Pose2D(20.0, 0.0, 0.0))
    rep = check_plan(sc, {"status": "optimal", "cost": 20.0, "poses": poses})
    heading = [v for v in rep.violations if v.rule == "heading"]
    assert len(heading) == MAX_RUNS_PER_RULE + 1
    assert "more runs" in heading[-1].message and heading[-1].s_m is None


# --- CLI ---------------------------------------------------------------------------------------

@pytest.fixture()
def files(tmp_path: Path) -> dict[str, Path]:
    sc = tmp_path / "scenario.json"
    save_scenario(scenario(), sc)
    good = tmp_path / "good.json"
    write_plan(good, dubins_plan())
    bad = tmp_path / "bad.json"
    write_plan(bad, dict(dubins_plan(), cost=1.0))
    return {"scenario": sc, "good": good, "bad": bad, "dir": tmp_path}


def test_cli_valid_invalid_and_json(files: dict[str, Path], capsys: pytest.CaptureFixture[str]
                                    ) -> None:
    assert main(["check", str(files["scenario"]), str(files["good"])]) == 0
    out = capsys.readouterr().out
    assert "VALID" in out and "INVALID" not in out and "min clearance" in out
    assert main(["check", str(files["scenario"]), str(files["bad"])]) == 1
    out = capsys.readouterr().out
    assert "INVALID (1 violation(s))" in out and "cost" in out
    assert main(["check", str(files["scenario"]), str(files["bad"]), "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["ok"] is False and doc["violations"][0]["rule"] == "cost"
    assert main(["check", str(files["scenario"]), str(files["good"]),
                 "--min-clearance", "1000"]) == 1
    assert "clearance" in capsys.readouterr().out


def test_cli_true_obstacles_override(files: dict[str, Path],
                                     capsys: pytest.CaptureFixture[str]) -> None:
    truth = files["dir"] / "truth.json"
    xy = np.asarray(dubins_plan()["poses"])[:, :2]
    cx, cy = xy[len(xy) // 3]
    truth.write_text(json.dumps({"obstacles": [[[cx - 0.5, cy - 0.5], [cx + 0.5, cy - 0.5],
                                                [cx + 0.5, cy + 0.5], [cx - 0.5, cy + 0.5]]]}))
    assert main(["check", str(files["scenario"]), str(files["good"]),
                 "--obstacles", str(truth)]) == 1
    assert "inside an obstacle" in capsys.readouterr().out


def test_cli_bad_input_exits_2(files: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    missing = files["dir"] / "nope.json"
    assert main(["check", str(files["scenario"]), str(missing)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("vvplan check: error: ") and "nope.json" in err
    assert len(err.strip().splitlines()) == 1
    broken = files["dir"] / "broken.json"
    broken.write_text('{"status": "optimal", "cost": 1, "poses": [[0, 0]]}')
    assert main(["check", str(files["scenario"]), str(broken)]) == 2
    assert "poses[0]" in capsys.readouterr().err
    bad_sc = files["dir"] / "bad_scenario.json"
    bad_sc.write_text(json.dumps({"bounds": [0, 0, 1, 1], "obstacles": [], "start": [0, 0, 0],
                                  "goal": [5, 5, 0]}))
    assert main(["check", str(bad_sc), str(files["good"])]) == 2
    assert "goal: " in capsys.readouterr().err
    assert main(["check", str(files["scenario"]), str(files["good"]),
                 "--min-clearance", "-1"]) == 2


def test_cli_warns_on_repaired_polygon(files: dict[str, Path],
                                       capsys: pytest.CaptureFixture[str]) -> None:
    sc = json.loads(files["scenario"].read_text())
    sc["obstacles"].append([[40, 30], [44, 34], [44, 30], [40, 34]])     # bow tie
    f = files["dir"] / "bow.json"
    f.write_text(json.dumps(sc))
    assert main(["check", str(f), str(files["good"])]) == 0
    err = capsys.readouterr().err
    assert "vvplan check: warning: " in err and "self-intersecting" in err


def test_cli_replay_plan_embeds_its_scenario(files: dict[str, Path],
                                             capsys: pytest.CaptureFixture[str]) -> None:
    plan = dubins_plan()
    sc = scenario().to_json()
    params = {k: sc.pop(k) for k in ("turn_radius", "d_min", "d_safe")}
    plan.update(sc, params=dict(params, budget_ms=200.0), request={"name": "dock"})
    f = files["dir"] / "dock.json"
    write_plan(f, plan)
    assert main(["check", str(f)]) == 0
    assert "VALID" in capsys.readouterr().out
    plan["params"]["turn_radius"] = 3.0                     # read from params: now too tight
    write_plan(f, plan)
    assert main(["check", str(f)]) == 1
    assert "curvature" in capsys.readouterr().out


def test_planner_plans_on_shipped_scenarios_are_certified(data_dir: Path) -> None:
    """Cross-component: the planner's output on data/scenarios/simple_*.json passes the check
    (the checker shares no geometry code with the planner)."""
    from eval.formats.plans import load_scenario
    from planner.api import plan

    seen = set()
    for f in sorted((data_dir / "scenarios").glob("simple_*.json")):
        sc = load_scenario(f)
        res = plan(list(sc.obstacles), sc.start, sc.goal, params=sc.params)
        rep = check_plan(sc, res.to_json())
        assert rep.ok, (f.name, rep.violations[:3])
        seen.add(res.status.value)
    assert {"optimal", "no_path"} <= seen


_coord = st.floats(-30, 30, allow_nan=False, allow_infinity=False)
_head = st.floats(-7, 7, allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(st.builds(Pose2D, _coord, _coord, _head), st.builds(Pose2D, _coord, _coord, _head),
       st.floats(0.5, 8.0), st.floats(0.005, 0.1))
def test_property_any_dubins_sampling_is_certified(a: Pose2D, b: Pose2D, r: float,
                                                   step: float) -> None:
    """planner.dubins and eval.judges.check are written independently: every shortest Dubins path,
    sampled at any step <= 0.1 m, must pass every rule in open water."""
    p = shortest_path(a, b, turn_radius_m=r)
    sc = scenario(bounds=(-80.0, -80.0, 80.0, 80.0), obstacles=(), start=a, goal=b,
                  params=PlannerParams(turn_radius_m=r, d_min_m=0.5, d_safe_m=1.0))
    rep = check_plan(sc, {"status": "optimal", "cost": p.length_m,
                          "poses": p.sample(step).tolist()})
    assert rep.ok, rep.violations[:3]
