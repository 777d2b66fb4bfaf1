"""Reuse on an unchanged map (issue 13, part 1): the queries on one planner.api.VVPlanner share
its obstacle set — buffers, groups, group geometry and V′ diagrams — and plan exactly what a
cold planner plans."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from eval.formats.plans import Scenario, load_scenario
from eval.judges.check import check_plan
from planner import VVPlanner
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


def test_replanning_the_dock_from_other_starts_equals_cold() -> None:
    sc = load_scenario(DOCK)
    warm = VVPlanner(list(sc.obstacles), sc.params, bounds=sc.bounds)
    starts = [sc.start, Pose2D(sc.start.x + 3.0, sc.start.y - 2.0, sc.start.heading_rad),
              Pose2D(sc.start.x - 4.0, sc.start.y + 1.0, sc.start.heading_rad + 0.5), sc.start]
    for s in starts:
        got = warm.plan(s, sc.goal)
        _same(got, VVPlanner(list(sc.obstacles), sc.params, bounds=sc.bounds).plan(s, sc.goal))
