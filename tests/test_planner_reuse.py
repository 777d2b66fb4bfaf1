"""Reuse on an unchanged map (issue 13, part 1): the queries on one planner.api.VVPlanner share
the Dubins edges checked by earlier queries (planner/roadmap.py DubinsEdgeCache) — and plan
exactly what a cold planner plans."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from eval.formats.plans import Scenario, load_scenario
from eval.judges.check import check_plan
from planner import VVPlanner
from planner.roadmap import DubinsEdgeCache, dubins_capsules
from planner.types import PlanResult, Pose2D

LEGS = Path(__file__).parent / "data" / "field_legs"
DOCK = Path(__file__).resolve().parents[1] / "data" / "scenarios" / "robotx2018_dock.json"


def _leg(i: int) -> Scenario:
    return load_scenario(LEGS / f"field_leg{i}.json")


def _same(a: PlanResult, b: PlanResult) -> None:
    assert a.status is b.status
    assert a.cost == b.cost and a.roadmap_cost == b.roadmap_cost
    assert np.array_equal(a.poses, b.poses)
    assert (a.stats["nodes"], a.stats["edges"]) == (b.stats["nodes"], b.stats["edges"])


@pytest.mark.parametrize("quick", [False, True], ids=["roadmap", "quick"])
@pytest.mark.parametrize("mode", ["anytime", "batch"])
def test_field_legs_warm_equal_cold(mode: str, quick: bool) -> None:
    first = _leg(1)
    params = dataclasses.replace(
        first.params, options=dataclasses.replace(first.params.options, quick_route=quick))
    warm = VVPlanner(list(first.obstacles), params, bounds=first.bounds)
    for i in range(1, 10):
        scen = _leg(i)
        got = warm.plan(scen.start, scen.goal, mode=mode)
        cold = VVPlanner(list(scen.obstacles), params, bounds=scen.bounds).plan(
            scen.start, scen.goal, mode=mode)
        _same(got, cold)
        assert check_plan(scen, got.to_json()).ok
    if quick:
        return          # legs 1, 5, 7 and 9 are answered by the direct curve, with no roadmap
    cache = warm.edge_cache
    if mode == "batch":
        # batch checks every candidate: most links of the field are the same in every leg.
        # (Anytime prunes most of them by the bound of an early path, PlannerOptions.
        # defer_links: what is left is mostly per query, so few are reused there.)
        assert cache.hits > 0.3 * (cache.hits + cache.misses), (cache.hits, cache.misses)
    else:
        assert cache.hits > 0


def test_replanning_the_dock_from_other_starts_equals_cold() -> None:
    sc = load_scenario(DOCK)
    warm = VVPlanner(list(sc.obstacles), sc.params, bounds=sc.bounds)
    starts = [sc.start, Pose2D(sc.start.x + 3.0, sc.start.y - 2.0, sc.start.heading_rad),
              Pose2D(sc.start.x - 4.0, sc.start.y + 1.0, sc.start.heading_rad + 0.5), sc.start]
    for s in starts:
        got = warm.plan(s, sc.goal)
        _same(got, VVPlanner(list(sc.obstacles), sc.params, bounds=sc.bounds).plan(s, sc.goal))
    assert warm.edge_cache.hits > 0


def test_a_curve_near_the_relief_region_is_not_reused() -> None:
    """B′ differs between queries inside their SG: a result is reusable only away from it."""
    cache = DubinsEdgeCache(margin_m=0.1)
    a = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    word = np.array([0, 0], dtype=np.int8)             # LSL
    seg = np.array([[0.0, 20.0, 0.0], [1.0, 20.0, 0.0]])
    caps = dubins_capsules(a, word, seg, 2.5)
    # straight piece along y = 0 from x = 0 to 20 (the first curve), disc of radius 2 at (10, y)
    far = cache.usable(caps, np.array([[10.0, 2.2]]), np.array([2.0]))
    near = cache.usable(caps, np.array([[10.0, 2.05]]), np.array([2.0]))
    assert far[0] and not near[0]
    # an arc is covered by its whole turning disc (centre (0, 2.5), radius r)
    assert not cache.usable(caps[1:], np.array([[0.0, 6.0]]), np.array([1.0]))[0]
    assert cache.usable(caps[1:], np.array([[0.0, 6.2]]), np.array([1.0]))[0]
    assert cache.usable(caps, np.empty((0, 2)), np.empty(0)).all()
