"""Honest outcomes (issue 13, point 5): the result is ranked by the smoothed, checked path length,
so an "optimal" result is never longer than one returned earlier under a budget; roadmap paths
that all fail smoothing give status smoothing_failed, not no_path."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from eval.formats.plans import load_scenario
from eval.judges.check import check_plan
from planner import PlannerOptions, plan
from planner.smoothing import Smoother, SmoothResult
from planner.termination import MaxIterations
from planner.types import PlanStatus

DATA = Path(__file__).resolve().parents[1] / "data" / "scenarios"


def _dock(options: PlannerOptions | None = None, **kw):  # type: ignore[no-untyped-def]
    sc = load_scenario(DATA / "robotx2018_dock.json")
    params = sc.params if options is None else dataclasses.replace(sc.params, options=options)
    return sc, plan(list(sc.obstacles), sc.start, sc.goal, params=params, bounds=sc.bounds, **kw)


def test_optimal_is_never_longer_than_a_budgeted_result_on_the_dock() -> None:
    sc, full = _dock()
    assert full.status is PlanStatus.OPTIMAL and check_plan(sc, full.to_json()).ok
    budgeted = []
    for n in range(1, 6):
        _, res = _dock(termination=MaxIterations(n))
        if res.found:
            assert check_plan(sc, res.to_json()).ok
            budgeted.append(res.cost)
            assert full.cost <= res.cost + 1e-9, (n, res.cost, full.cost)
    assert budgeted, "some budgeted run must have found a path"
    # the repro of the issue: the dearer roadmap path (2 iterations) smooths shorter than the
    # roadmap optimum; the result at completion keeps it, and batch (one candidate) is longer
    _, batch = _dock(mode="batch")
    assert full.roadmap_cost == pytest.approx(batch.roadmap_cost, rel=1e-9)
    assert full.cost < batch.cost - 0.1
    assert full.cost == pytest.approx(min(budgeted), rel=1e-12)


def test_paper_ranking_is_by_roadmap_cost() -> None:
    """rank_by_smoothed=False (the paper): the path of the roadmap optimum, as batch returns."""
    opts = dataclasses.replace(PlannerOptions(), rank_by_smoothed=False)
    _, a = _dock(opts)
    _, b = _dock(opts, mode="batch")
    assert a.cost == pytest.approx(b.cost, rel=1e-9)
    _, two = _dock(opts, termination=MaxIterations(2))
    assert two.found and two.cost < a.cost      # the dishonest outcome the option removes
    assert PlannerOptions.paper().rank_by_smoothed is False


@pytest.mark.parametrize("mode", ["anytime", "batch"])
def test_smoothing_failure_has_its_own_status(monkeypatch: pytest.MonkeyPatch, mode: str) -> None:
    calls: list[int] = []

    def failing(self, raw, cancelled=None):  # type: ignore[no-untyped-def]
        calls.append(len(raw))
        return SmoothResult(ok=False, poses=np.empty((0, 3)), cost=None, fail_edge=0)

    monkeypatch.setattr(Smoother, "smooth", failing)
    # the roadmap's paths only (the quick route would smooth its own route once more)
    sc, res = _dock(dataclasses.replace(PlannerOptions(), quick_route=False), mode=mode)
    assert calls, "the roadmap had paths, so smoothing was tried"
    assert res.status is PlanStatus.SMOOTHING_FAILED
    assert res.cost is None and len(res.poses) == 0
    assert res.stats["smoothing_failures"] == len(calls)
    assert res.roadmap_cost is None                 # no path was accepted
    rep = check_plan(sc, res.to_json())
    assert rep.ok, rep.violations


def test_no_roadmap_path_stays_no_path() -> None:
    from shapely.geometry import Polygon

    from planner.types import Pose2D
    ring = Polygon([(-30, -30), (30, -30), (30, 30), (-30, 30)],
                   [[(-20, -20), (20, -20), (20, 20), (-20, 20)]])   # a closed wall around n_s
    res = plan([ring], Pose2D(0, 0, 0), Pose2D(60, 0, 0), bounds=(-80, -80, 80, 80))
    assert res.status is PlanStatus.NO_PATH
    assert res.stats["smoothing_failures"] == 0


def test_real_scene_where_the_roadmap_path_fails_smoothing() -> None:
    """A dense random scene (budget-dense-n25-s9003 of the property tests) where R has a path
    whose smoothing cannot keep d_min, and no other path once its edge is banned: before the
    issue this was reported as no_path."""
    from eval.bench.scenarios import random_scenario

    s = random_scenario(25, seed=9003, size_m=60.0)
    for mode in ("anytime", "batch"):
        res = plan(list(s.obstacles), s.start, s.goal, params=s.params, mode=mode,
                   bounds=s.bounds)
        assert res.status is PlanStatus.SMOOTHING_FAILED, (mode, res.status)
        assert res.stats["smoothing_failures"] >= 1
        assert check_plan(s, res.to_json()).ok
