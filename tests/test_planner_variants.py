"""Planner variants (issue 16): every departure from the paper is a PlannerOptions field; the
"paper" variant is the algorithm as written (d_SG = max(3r, d_safe) discs, the §5.2 termination
rule, ...), "default" is ours and must plan exactly as before."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import shapely

from eval.bench.families import family_scenario
from eval.bench.scenarios import random_scenario
from eval.formats.plans import load_scenario
from eval.judges.check import check_plan
from planner import VARIANTS, PlannerOptions, PlannerParams, plan
from planner.geometry import Obstacles, channel_width_m, relief_region
from planner.types import LOOP_TUNING_FIELDS, PlanStatus, Pose2D, TerminationReason

DATA = Path(__file__).resolve().parents[1] / "data" / "scenarios"
LEGS = Path(__file__).parent / "data" / "field_legs"


def _with(params: PlannerParams, options: PlannerOptions) -> PlannerParams:
    return dataclasses.replace(params, options=options)


# -- resolution ------------------------------------------------------------------------------
def test_variants_resolve_by_name() -> None:
    assert VARIANTS == ("default", "paper")
    assert PlannerOptions.for_variant("default") == PlannerOptions() == PlannerOptions.default()
    assert PlannerOptions.for_variant("paper") == PlannerOptions.paper()
    assert PlannerParams().variant == "default"
    p = PlannerParams.for_variant("paper", d_min_m=1.0, d_safe_m=4.0, turn_radius_m=2.0)
    assert (p.variant, p.d_min_m, p.d_safe_m, p.turn_radius_m) == ("paper", 1.0, 4.0, 2.0)
    assert p.options == PlannerOptions.paper()
    custom = dataclasses.replace(PlannerOptions(), groups_per_step=1)
    assert custom.variant == "custom"
    with pytest.raises(ValueError, match="unknown planner variant 'fast'"):
        PlannerOptions.for_variant("fast")
    with pytest.raises(ValueError, match="termination"):
        PlannerOptions(termination="never")
    with pytest.raises(ValueError, match="groups_per_step"):
        PlannerOptions(groups_per_step=0)
    with pytest.raises(ValueError, match="max_smoothing_fallbacks"):
        PlannerOptions(max_smoothing_fallbacks=-1)
    with pytest.raises(ValueError, match="smoothing_grace_s"):
        PlannerOptions(smoothing_grace_s=math.nan)
    with pytest.raises(TypeError, match="options"):
        PlannerParams(options="paper")  # type: ignore[arg-type]


def test_every_departure_differs_between_the_variants() -> None:
    d, p = PlannerOptions.default(), PlannerOptions.paper()
    differ = {f.name for f in dataclasses.fields(PlannerOptions)
              if getattr(d, f.name) != getattr(p, f.name)}
    # object order is the paper's in both (§4: distance to the segment n_s–n_g); the loop's
    # tuning is not a departure
    assert differ == ({f.name for f in dataclasses.fields(PlannerOptions)} - {"object_order"}
                      - LOOP_TUNING_FIELDS)
    assert LOOP_TUNING_FIELDS <= {f.name for f in dataclasses.fields(PlannerOptions)}
    assert d.to_json()["sg_diameter_r"] == 4.0 and p.to_json()["sg_diameter_r"] == 3.0


def test_d_sg_is_max_of_k_r_and_d_safe() -> None:
    assert PlannerParams().d_sg_m == pytest.approx(10.0)                       # max(4r, d_safe)
    assert PlannerParams.for_variant("paper").d_sg_m == pytest.approx(7.5)      # max(3r, d_safe)
    small_r = PlannerParams.for_variant("paper", turn_radius_m=1.0)
    assert small_r.d_sg_m == pytest.approx(5.0)                                # d_safe wins
    pinned = PlannerParams.for_variant("paper", sg_diameter_m=6.0)
    assert pinned.d_sg_m == pytest.approx(6.0)                                  # explicit wins


# -- SG: the paper's bare 3r discs -----------------------------------------------------------
def test_paper_sg_is_two_bare_discs_of_diameter_3r() -> None:
    s, g = Pose2D(0.0, 0.0, 0.0), Pose2D(40.0, 0.0, math.pi / 2)
    paper = PlannerParams.for_variant("paper")
    sg = relief_region(paper, s, g)
    discs = shapely.union_all([shapely.Point(p.x, p.y).buffer(3.75, quad_segs=64) for p in (s, g)])
    assert sg.symmetric_difference(discs).area < 0.01 * discs.area
    # a point 4 m to port of the start (inside its left turning disc, outside the 3.75 m disc)
    # is relieved only by ours
    port = shapely.Point(0.0, 4.0)
    assert not sg.contains(port)
    ours = relief_region(PlannerParams(), s, g)
    assert ours.contains(port)
    # ours with d_SG 4r and the turning discs; with the discs off only the 5 m discs remain
    no_turn = dataclasses.replace(PlannerOptions(), sg_turning_discs=False)
    bare4 = relief_region(_with(PlannerParams(), no_turn), s, g)
    assert bare4.area < ours.area
    assert bare4.area == pytest.approx(2 * math.pi * 5.0 ** 2, rel=0.01)
    # the planner's collision geometry uses it
    obs = Obstacles([shapely.box(10, -1, 11, 1)], paper, s, g)
    assert obs.sg.equals(sg)


def test_paper_groups_only_overlapping_buffers() -> None:
    # two balls whose d_safe buffers miss each other by ~0.5 m: one group by our channel rule,
    # two groups by the paper's (2·d_safe-reachable objects)
    a, b = shapely.Point(0, 0).buffer(0.3, 4), shapely.Point(11.1, 0).buffer(0.3, 4)
    s, g = Pose2D(-20, 0, 0), Pose2D(30, 0, 0)
    assert channel_width_m(PlannerParams()) == pytest.approx(1.0)
    assert channel_width_m(PlannerParams.for_variant("paper")) == 0.0
    assert Obstacles([a, b], PlannerParams(), s, g).n_groups == 1
    assert Obstacles([a, b], PlannerParams.for_variant("paper"), s, g).n_groups == 2


# -- the §5.2 termination rule ---------------------------------------------------------------
def test_paper_termination_rule_stops_once_the_objects_near_the_goal_are_in() -> None:
    """Docking bay seed 0: the goal lies in a one-polygon dock's bay (the dock is the only
    object within 2r of n_g). The paper variant's roadmap has no edge into n_g once the dock is
    in R, so the §5.2 rule stops right there (1 object added); with our escape proof the same
    roadmap runs on until a proof holds (3 objects). Both say no_path; the default docks."""
    sc = family_scenario("docking_bay", 0)
    d_goal = shapely.distance(np.asarray(sc.obstacles), shapely.Point(sc.goal.x, sc.goal.y))
    assert (d_goal <= 2 * sc.params.turn_radius_m).sum() == 1
    paper = _with(sc.params, PlannerOptions.paper())
    res = plan(list(sc.obstacles), sc.start, sc.goal, params=paper, bounds=sc.bounds)
    assert res.status is PlanStatus.NO_PATH
    assert res.termination is TerminationReason.NO_PATH_PROVEN
    assert res.stats["objects_added"] == 1
    esc = _with(sc.params, dataclasses.replace(PlannerOptions.paper(), termination="escape_proof"))
    res2 = plan(list(sc.obstacles), sc.start, sc.goal, params=esc, bounds=sc.bounds)
    assert res2.status is PlanStatus.NO_PATH and res2.stats["objects_added"] > 1
    ours = plan(list(sc.obstacles), sc.start, sc.goal, params=sc.params, bounds=sc.bounds)
    assert ours.status is PlanStatus.OPTIMAL
    assert check_plan(sc, ours.to_json()).ok


def test_paper_termination_rule_needs_objects_near_the_terminal() -> None:
    """With no object within 2r of either terminal the rule never fires (the vacuous reading
    would stop after the first group whenever its nodes are hidden from n_s): the gate scene's
    first group (the buoy behind the gate) has no edge from n_s, yet the plan is found."""
    sc = load_scenario(DATA / "simple_gate.json")
    res = plan(list(sc.obstacles), sc.start, sc.goal,
               params=_with(sc.params, PlannerOptions.paper()), bounds=sc.bounds)
    assert res.status is PlanStatus.OPTIMAL
    assert res.iterations[0].cost is None            # no path after the first group
    assert check_plan(sc, res.to_json()).ok


# -- the paper variant's plans are checked; where it fails, it says so -----------------------
@pytest.mark.parametrize("name", ["simple_open", "simple_gate", "simple_channel", "simple_uturn",
                                  "robotx2018_dock"])
def test_paper_variant_plans_pass_the_checker(name: str) -> None:
    sc = load_scenario(DATA / f"{name}.json")
    for mode in ("anytime", "batch"):
        res = plan(list(sc.obstacles), sc.start, sc.goal,
                   params=_with(sc.params, PlannerOptions.paper()), bounds=sc.bounds, mode=mode)
        assert res.status is PlanStatus.OPTIMAL, (name, mode, res.termination)
        rep = check_plan(sc, res.to_json())
        assert rep.ok, rep.violations


def test_paper_variant_anytime_equals_batch_on_the_dock() -> None:
    sc = load_scenario(DATA / "robotx2018_dock.json")
    p = _with(sc.params, PlannerOptions.paper())
    a = plan(list(sc.obstacles), sc.start, sc.goal, params=p, bounds=sc.bounds)
    b = plan(list(sc.obstacles), sc.start, sc.goal, params=p, bounds=sc.bounds, mode="batch")
    assert a.cost == pytest.approx(b.cost, rel=1e-6)


def test_field_leg3_has_no_path_in_the_paper_variant_but_in_ours() -> None:
    """RobotX field leg 3 (README): the paper variant's roadmap has paths, but none survives
    smoothing (the queue empties: status smoothing_failed, termination completed); without the
    channel groups the roadmap holds no path at all (no_path); ours with the 1 m channel groups
    has one."""
    sc = load_scenario(LEGS / "field_leg3.json")
    res = plan(list(sc.obstacles), sc.start, sc.goal,
               params=_with(sc.params, PlannerOptions.paper()), bounds=sc.bounds)
    assert (res.status, res.termination) == (PlanStatus.SMOOTHING_FAILED,
                                             TerminationReason.COMPLETED)
    assert res.stats["smoothing_failures"] > 0
    # (the roadmap's answer: without the quick route, which finds a path here on its own)
    no_channels = _with(sc.params, dataclasses.replace(PlannerOptions(), channel_width_m=0.0,
                                                       quick_route=False))
    res = plan(list(sc.obstacles), sc.start, sc.goal, params=no_channels, bounds=sc.bounds)
    assert res.status is PlanStatus.NO_PATH
    ours = plan(list(sc.obstacles), sc.start, sc.goal, params=sc.params, bounds=sc.bounds)
    assert ours.status is PlanStatus.OPTIMAL and check_plan(sc, ours.to_json()).ok


# -- single options --------------------------------------------------------------------------
def test_manoeuvre_nodes_option() -> None:
    """Leg 5 with a 3r relief: ours reaches the boxed-in goal through manoeuvre nodes; with them
    switched off none are added (tests/test_planner_field.py shows the with-case)."""
    sc = load_scenario(LEGS / "field_leg5.json")
    # the roadmap alone (the quick path, the direct curve, answers leg 5 before it is built)
    p = dataclasses.replace(sc.params, sg_diameter_m=7.5,
                            options=PlannerOptions(quick_route=False))
    on = plan(list(sc.obstacles), sc.start, sc.goal, params=p, bounds=sc.bounds, mode="batch")
    off = plan(list(sc.obstacles), sc.start, sc.goal, bounds=sc.bounds, mode="batch",
               params=_with(p, dataclasses.replace(PlannerOptions(), manoeuvre_nodes=False,
                                                   quick_route=False)))
    assert on.stats["manoeuvre_nodes"] > 0 and off.stats["manoeuvre_nodes"] == 0


def test_groups_per_step_one_adds_one_group_per_iteration() -> None:
    """Random 100-object scene (150 m square, seed 1): with groups_per_step = 1 every
    iteration adds one group (or one V′), with 6 some iterations add several; same optimum."""
    sc = random_scenario(100, seed=1, size_m=150.0)
    runs = {}
    for k in (1, 6):
        p = _with(sc.params, dataclasses.replace(PlannerOptions(), groups_per_step=k))
        res = plan(list(sc.obstacles), sc.start, sc.goal, params=p, bounds=sc.bounds)
        assert res.status is PlanStatus.OPTIMAL
        sizes = {len(m) for m in Obstacles(list(sc.obstacles), p, sc.start, sc.goal).members}
        steps = set(np.diff([0] + [ev.objects_added for ev in res.iterations]).tolist())
        runs[k] = (res, steps <= sizes | {0})
    assert runs[1][1] and not runs[6][1]
    assert len(runs[6][0].iterations) < len(runs[1][0].iterations)
    assert runs[1][0].cost == pytest.approx(runs[6][0].cost, rel=1e-6)


def test_object_order_terminals_keeps_the_optimum() -> None:
    sc = load_scenario(DATA / "simple_channel.json")
    alt = _with(sc.params, dataclasses.replace(PlannerOptions(), object_order="terminals"))
    a = plan(list(sc.obstacles), sc.start, sc.goal, params=alt, bounds=sc.bounds)
    b = plan(list(sc.obstacles), sc.start, sc.goal, params=sc.params, bounds=sc.bounds)
    assert a.status is PlanStatus.OPTIMAL and a.cost == pytest.approx(b.cost, rel=1e-6)


# -- the default is unchanged ----------------------------------------------------------------
def test_default_params_are_the_default_variant_and_plan_identically() -> None:
    sc = load_scenario(DATA / "robotx2018_dock.json")
    a = plan(list(sc.obstacles), sc.start, sc.goal, params=PlannerParams(), bounds=sc.bounds)
    b = plan(list(sc.obstacles), sc.start, sc.goal, bounds=sc.bounds,
             params=PlannerParams.for_variant("default"))
    assert np.array_equal(a.poses, b.poses) and a.stats == b.stats


def test_paper_termination_rule_cannot_stop_a_start_boxed_in_by_the_area_edge() -> None:
    """§5.2 random scene n = 300, index 5, seed 0 (ablation scene n300_5): the start is
    0.5 m from the operating area's northern edge, heading out of it, and no object is within
    2r — so the paper's rule never fires and the run goes on over the whole queue (the ablation
    capped it at 30 s), while the escape proof stops after one group."""
    from eval.bench.scenarios import scenario_seed
    from planner.termination import MaxIterations

    sc = random_scenario(300, seed=scenario_seed(0, 300, 5))
    ours = plan(list(sc.obstacles), sc.start, sc.goal, params=sc.params, bounds=sc.bounds)
    assert (ours.status, ours.termination) == (PlanStatus.NO_PATH,
                                               TerminationReason.NO_PATH_PROVEN)
    assert ours.stats["objects_added"] == 1
    rule = _with(sc.params, dataclasses.replace(PlannerOptions(), termination="paper"))
    res = plan(list(sc.obstacles), sc.start, sc.goal, params=rule, bounds=sc.bounds,
               termination=MaxIterations(5))
    assert (res.status, res.termination) == (PlanStatus.INTERRUPTED,
                                             TerminationReason.ITERATION_CAP)
