"""Issue 13 part 3: the quick first route (PlannerOptions.quick_route, planner/quick.py).

What it must keep: every path it yields passes the independent checker; the roadmap (its cost,
its schedule) is the same with and without it, so the result is never longer than without it;
the same input gives the same path; the paper variant does not use it. Timings are in
scripts/bench_robotx.py and `vvplan bench`, not here."""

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
from planner.quick import grid_route
from planner.smoothing import Smoother
from planner.types import PlanStatus, Pose2D

LEGS = Path(__file__).parent / "data" / "field_legs"


def _quick(params: PlannerParams, on: bool) -> PlannerParams:
    return dataclasses.replace(params, options=dataclasses.replace(params.options,
                                                                    quick_route=on))


def _scene(leg: int) -> Scenario:
    return load_scenario(LEGS / f"field_leg{leg}.json")


@pytest.mark.parametrize("leg", range(1, 10))
def test_quick_route_leaves_the_roadmap_alone_and_never_lengthens(leg: int) -> None:
    sc = _scene(leg)
    on = plan(list(sc.obstacles), sc.start, sc.goal, params=_quick(sc.params, True),
              bounds=sc.bounds)
    off = plan(list(sc.obstacles), sc.start, sc.goal, params=_quick(sc.params, False),
               bounds=sc.bounds)
    assert on.status is PlanStatus.OPTIMAL and off.status is PlanStatus.OPTIMAL
    assert check_plan(sc, on.to_json()).ok
    assert on.cost is not None and off.cost is not None
    if on.stats["nodes"] == 0:
        # answered by the quick path alone: it is the unobstructed Dubins curve, which no
        # path (the roadmap's included) can beat
        assert on.cost == pytest.approx(_dubins_m(sc), abs=1e-6)
        assert on.cost <= off.cost and on.roadmap_cost is None
        assert len(on.iterations) == 1 and on.iterations[0].cost == on.cost
        return
    assert on.roadmap_cost == off.roadmap_cost            # the roadmap did not see it
    assert on.stats["nodes"] == off.stats["nodes"] and on.stats["edges"] == off.stats["edges"]
    assert on.cost <= off.cost                              # the shorter of the two
    if on.cost < off.cost:
        assert on.profile["quick"] > 0.0
    assert "quick" in on.profile and "quick" not in off.profile


def _dubins_m(sc: Scenario) -> float:
    from planner import dubins
    lb, _, _ = dubins.shortest_lengths(sc.start.as_tuple(), sc.goal.as_tuple(),
                                       turn_radius_m=sc.params.turn_radius_m)
    return float(lb[0])


def test_a_quick_path_as_short_as_the_direct_dubins_curve_ends_the_query() -> None:
    """Legs 1, 5, 7, 9 are the direct curve: both modes stop there (same path), the
    others (the direct curve is blocked) build the roadmap."""
    answered = []
    for leg in range(1, 10):
        sc = _scene(leg)
        a = plan(list(sc.obstacles), sc.start, sc.goal, params=sc.params, bounds=sc.bounds)
        b = plan(list(sc.obstacles), sc.start, sc.goal, params=sc.params, bounds=sc.bounds,
                 mode="batch")
        assert a.cost is not None and b.cost is not None
        if a.stats["nodes"] == 0:
            answered.append(leg)
            assert b.stats["nodes"] == 0 and np.array_equal(a.poses, b.poses)
            assert a.cost <= _dubins_m(sc) + 1e-6
        else:
            assert a.cost > _dubins_m(sc) + 1e-6
    assert answered == [1, 5, 7, 9]
    # the one snapshot of such a query: the path, no roadmap
    sc = _scene(1)
    shots = []
    res = plan(list(sc.obstacles), sc.start, sc.goal, params=sc.params, bounds=sc.bounds,
               on_snapshot=shots.append)
    assert len(shots) == 1 and shots[0].cost == res.cost and not len(shots[0].node_xy)
    assert shots[0].best_path_xy is not None
    assert np.array_equal(shots[0].best_path_xy, res.poses[:, :2])


def test_quick_route_is_deterministic() -> None:
    sc = _scene(3)
    a = plan(list(sc.obstacles), sc.start, sc.goal, params=sc.params, bounds=sc.bounds)
    b = plan(list(sc.obstacles), sc.start, sc.goal, params=sc.params, bounds=sc.bounds)
    assert a.cost == b.cost and np.array_equal(a.poses, b.poses)


def test_paper_variant_has_no_quick_route() -> None:
    assert PlannerOptions.paper().quick_route is False
    assert PlannerOptions().quick_route is True
    sc = _scene(2)
    p = dataclasses.replace(sc.params, options=PlannerOptions.paper())
    res = plan(list(sc.obstacles), sc.start, sc.goal, params=p, bounds=sc.bounds)
    assert "quick" not in res.profile


@pytest.mark.parametrize("leg", range(1, 10))
def test_the_quick_path_itself_passes_the_checker(leg: int) -> None:
    """The quick route alone (what a tight budget returns), on every field leg: it finds a
    path and that path passes the independent checker."""
    from planner.api import Never, VVPlanner, _Query
    from planner.geometry import BoundsTest
    from planner.smoothing import Smoother as Sm

    sc = _scene(leg)
    vv = VVPlanner(list(sc.obstacles), sc.params, bounds=sc.bounds)
    q = _Query(vv, sc.start, sc.goal, "anytime", Never(), None, None)
    q.t0 = q.clock()
    q.smoother = Sm(np.asarray(vv._outlines, dtype=object), vv.params, BoundsTest(vv.bounds))
    q._quick()
    assert q.quick is not None and q.quick.cost is not None
    plan_json = {**plan(list(sc.obstacles), sc.start, sc.goal, params=sc.params,
                        bounds=sc.bounds).to_json(),
                 "status": "interrupted", "cost": q.quick.cost, "poses": q.quick.poses.tolist()}
    rep = check_plan(sc, plan_json)
    assert rep.ok, rep.violations


def _grid(obstacles: list[shapely.Polygon], s: Pose2D, g: Pose2D,
          bounds: tuple[float, float, float, float] | None = None):  # noqa: ANN202
    polys = np.asarray(obstacles, dtype=object)
    tree = shapely.STRtree(polys) if len(polys) else None
    return grid_route(polys, tree, PlannerParams(), s, g, bounds)


def test_grid_route_goes_around_an_object_and_keeps_away() -> None:
    buoy = shapely.Point(0.0, 0.0).buffer(1.0, quad_segs=8)
    s, g = Pose2D(-30.0, 0.0, 0.0), Pose2D(30.0, 0.0, 0.0)
    route = _grid([buoy], s, g)
    assert route is not None
    assert np.allclose(route.poses[0], s.as_tuple()) and np.allclose(route.poses[-1],
                                                                      g.as_tuple())
    line = shapely.LineString(route.poses[:, :2])
    assert line.distance(buoy) > PlannerParams().d_min_m        # the guide keeps d_min
    for piece in route.pieces:                                 # raw pieces sampled ≤ 0.5 m
        assert np.all(np.hypot(*np.diff(piece[:, :2], axis=0).T) <= 0.5 + 1e-9)
    # chained Dubins curves through its corners: valid like any path
    sm = Smoother(np.asarray([buoy], dtype=object), PlannerParams(),
                  lambda xy: np.ones(len(xy), dtype=bool)).through(route.poses)
    assert sm.ok and sm.cost is not None and sm.cost >= 60.0


def test_grid_route_is_none_when_the_goal_is_walled_in() -> None:
    box = shapely.box(-10, -10, 10, 10).difference(shapely.box(-8, -8, 8, 8))
    assert _grid([box], Pose2D(-30.0, 0.0, 0.0), Pose2D(0.0, 0.0, 0.0)) is None


def test_through_rejects_a_curve_that_grazes_d_min() -> None:
    """A left turn whose arc comes exactly d_min from a wall: the 0.05 m samples miss the arc's
    extreme by ~1e-4 m, so `through` checks with the coarse margin, not 1e-6 m."""
    wall = shapely.box(4, -30, 6, 30)
    sm = Smoother(np.asarray([wall], dtype=object), PlannerParams(),
                  lambda xy: np.ones(len(xy), dtype=bool))
    r = PlannerParams().turn_radius_m
    poses = np.array([[0.0, 0.0, 0.0], [0.0, 2.0 * r, math.pi]])    # a half circle, x ≤ r
    assert not sm.through(poses).ok
    poses_far = poses - np.array([0.5, 0.0, 0.0])
    assert sm.through(poses_far).ok


@pytest.mark.parametrize("leg", [2, 3, 4, 6, 8])
def test_route_with_the_edge_index_equals_the_route_with_geos(leg: int) -> None:
    """The quick route's exact distances from the smoother's EdgeIndex are GEOS's: the same
    route (corner poses and pieces, bit for bit) either way."""
    from planner.clearance import EdgeIndex
    from planner.geometry import BoundsTest
    from planner.smoothing import clearance_cap_m

    sc = _scene(leg)
    polys = np.asarray(list(sc.obstacles), dtype=object)
    tree = shapely.STRtree(polys)
    idx = EdgeIndex(polys, clearance_cap_m(sc.params))
    inb = BoundsTest(sc.bounds)
    ref = grid_route(polys, tree, sc.params, sc.start, sc.goal, sc.bounds, None, inb)
    got = grid_route(polys, tree, sc.params, sc.start, sc.goal, sc.bounds, None, inb,
                     index=lambda: idx)
    assert (ref is None) == (got is None)
    if ref is None or got is None:
        return
    assert (ref.poses is None) == (got.poses is None)
    if ref.poses is not None and got.poses is not None:
        assert ref.poses.tobytes() == got.poses.tobytes()
    assert len(ref.pieces) == len(got.pieces)
    assert all(a.tobytes() == b.tobytes() for a, b in zip(ref.pieces, got.pieces, strict=True))
