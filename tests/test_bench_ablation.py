"""Issue 16 on the command line: `vvplan plan --variant`, variant records in plan files, the hard
scene families and `vvplan bench --ablate`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import shapely

from eval.bench.ablation import (
    COLUMNS,
    ablation_scenes,
    ablation_variants,
    format_ablation,
    inside_share,
    summarize_ablation,
)
from eval.bench.families import FAMILIES, family_scenario
from eval.cli import main
from eval.planning import planner_params
from planner.types import PlannerOptions

DATA = Path(__file__).resolve().parents[1] / "data" / "scenarios"


# -- vvplan plan --variant -------------------------------------------------------------------
@pytest.mark.parametrize("variant", ["default", "paper"])
def test_plan_cli_records_the_variant_and_passes_the_checker(variant: str, tmp_path: Path,
                                                            capsys) -> None:
    out = tmp_path / "plan.json"
    scen = DATA / "simple_gate.json"
    assert main(["plan", str(scen), "-o", str(out), "--variant", variant]) == 0
    plan = json.loads(out.read_text())
    assert plan["variant"] == variant
    assert plan["planner_options"] == PlannerOptions.for_variant(variant).to_json()
    assert f"[{variant}]" in capsys.readouterr().err
    assert main(["check", str(scen), str(out)]) == 0


def test_plan_cli_default_is_unchanged(tmp_path: Path) -> None:
    """Without --variant the plan is the default variant's, pose for pose."""
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    scen = str(DATA / "robotx2018_dock.json")
    assert main(["plan", scen, "-o", str(a)]) == 0
    assert main(["plan", scen, "-o", str(b), "--variant", "default"]) == 0
    pa, pb = json.loads(a.read_text()), json.loads(b.read_text())
    assert pa["poses"] == pb["poses"] and pa["variant"] == "default"


def test_plan_cli_rejects_an_unknown_variant(tmp_path: Path, capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["plan", str(DATA / "simple_open.json"), "--variant", "fast"])
    assert exc.value.code == 2
    assert "invalid choice: 'fast'" in capsys.readouterr().err


def test_replay_params_carry_the_variant() -> None:
    p = planner_params({"d_min": 1.0, "d_safe": 4.0}, source="t.json", variant="paper")
    assert p.variant == "paper" and p.d_min_m == 1.0 and p.d_sg_m == pytest.approx(7.5)
    assert planner_params({}, source="t.json").variant == "default"


# -- families --------------------------------------------------------------------------------
@pytest.mark.parametrize("name", list(FAMILIES))
def test_families_are_deterministic_and_valid(name: str) -> None:
    for seed in range(4):
        a, b = family_scenario(name, seed), family_scenario(name, seed)
        assert [o.wkb for o in a.obstacles] == [o.wkb for o in b.obstacles]
        assert a.start == b.start and a.goal == b.goal
        polys = np.asarray(a.obstacles)
        assert shapely.is_valid(polys).all()
        for p in (a.start, a.goal):
            assert a.bounds[0] <= p.x <= a.bounds[2] and a.bounds[1] <= p.y <= a.bounds[3]
            # d_min + 0.3 m; the docking goal keeps half the bay width (≥ 1.6 m)
            need = 1.6 if (name == "docking_bay" and p == a.goal) else 1.8
            assert shapely.distance(polys, shapely.Point(p.x, p.y)).min() >= need - 1e-9
    assert family_scenario(name, 0).to_json() != family_scenario(name, 1).to_json()


def test_docking_bay_goal_is_inside_b_of_a_concave_dock() -> None:
    sc = family_scenario("docking_bay", 3)
    dock = sc.obstacles[0]
    assert dock.area < 0.9 * dock.convex_hull.area              # one concave polygon
    assert dock.convex_hull.contains(shapely.Point(sc.goal.x, sc.goal.y))
    assert dock.distance(shapely.Point(sc.goal.x, sc.goal.y)) < sc.params.d_safe_m


# -- the ablation ----------------------------------------------------------------------------
def test_ablation_variants() -> None:
    v = dict(ablation_variants())
    assert v["default"] == PlannerOptions.default() and v["paper"] == PlannerOptions.paper()
    assert v["default, sg_diameter_r=3.0"].sg_diameter_r == 3.0
    assert v["default, termination=paper"].termination == "paper"
    assert len(v) == 2 + 15                               # one row per departure


def test_inside_share() -> None:
    box = shapely.box(0, 10, 10, 11)
    poses = np.column_stack([np.linspace(0, 20, 201), np.full(201, 6.0), np.zeros(201)])
    # clearance 4 m (< d_safe 5) where 0 ≤ x ≤ 10 ... and a bit beyond the corner
    share = inside_share(poses, [box], 5.0)
    assert 0.5 < share < 0.7
    assert inside_share(poses, [box], 3.0) == 0.0
    assert inside_share(poses[:1], [box], 5.0) is None


def test_bench_ablate_tiny_run(tmp_path: Path, capsys) -> None:
    out = tmp_path / "abl"
    rc = main(["bench", "--ablate", "--counts", "15", "--scenarios", "1", "--family-seeds", "1",
               "--no-robotx", "--out", str(out), "--cap-s", "30"])
    assert rc == 0
    rows = [json.loads(x) for x in (out / "ablation.jsonl").read_text().splitlines()]
    variants = [name for name, _ in ablation_variants()]
    scenes = ablation_scenes((15,), 1, 1, robotx=False)
    assert len(rows) == len(variants) * len(scenes) == 17 * 4
    assert [(r["scene"], r["variant"]) for r in rows] == [(s.name, v) for s in scenes
                                                         for v in variants]
    for r in rows:
        for key in ("set", "status", "termination", "found", "cost", "first_path_s",
                    "optimal_s", "total_s", "inside_dsafe", "check_ok", "options", "git_sha"):
            assert key in r
        assert r["options"] == dict(ablation_variants())[r["variant"]].to_json()
        if r["found"]:
            assert r["check_ok"], r
            assert 0.0 <= r["inside_dsafe"] <= 1.0 and r["first_path_s"] <= r["total_s"]
    summary = json.loads((out / "ablation_summary.json").read_text())
    assert summary["complete"] and summary["rows"] == len(rows)
    sets = {s["set"] for s in summary["summary"]}
    assert sets == {"§5.2 random", "hard families"}
    md = (out / "ablation.md").read_text()
    for col in COLUMNS:
        assert col in md
    assert "| paper |" in md and "| default, termination=paper |" in md
    assert md.strip() == format_ablation(summarize_ablation(rows)).strip()
    assert "ablation.jsonl" in capsys.readouterr().out


def test_summary_counts_gains_losses_and_cost_ratio() -> None:
    def row(scene, variant, found, cost=None, term="completed"):
        return {"set": "s", "scene": scene, "variant": variant, "found": found, "cost": cost,
                "first_path_s": 0.01 if found else None, "optimal_s": 0.02 if found else None,
                "total_s": 0.03, "inside_dsafe": 0.5 if found else None, "check_ok": True,
                "termination": term, "status": "optimal" if found else "no_path"}
    rows = [row("a", "default", True, 10.0), row("a", "x", True, 12.0),
            row("b", "default", True, 20.0), row("b", "x", False, term="no_path_proven"),
            row("c", "default", False), row("c", "x", True, 30.0)]
    s = {r["variant"]: r for r in summarize_ablation(rows)}
    assert (s["x"]["solved"], s["x"]["gained"], s["x"]["lost"]) == (2, 1, 1)
    assert s["x"]["early_no_path"] == 1
    assert s["x"]["cost_ratio_mean"] == pytest.approx(1.2) and s["x"]["cost_compared"] == 1
    assert s["default"]["cost_ratio_mean"] == pytest.approx(1.0)


def test_bench_ablate_rejects_flags_that_do_not_apply(capsys) -> None:
    assert main(["bench", "--ablate", "--budget-ms", "10"]) == 2
    assert "--budget-ms does not apply to --ablate" in capsys.readouterr().err


def test_bench_variant_rows(tmp_path: Path) -> None:
    out = tmp_path / "b"
    assert main(["bench", "--counts", "10", "--scenarios", "2", "--variant", "paper", "--check",
                 "--out", str(out), "--no-plots"]) == 0
    rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    assert all(r["variant"] == "paper" for r in rows)
    assert all(r["params"]["options"] == PlannerOptions.paper().to_json() for r in rows)
    assert all(r["check_ok"] for r in rows if r["found"])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["variant"] == "paper"


def test_bench_ablate_keeps_an_earlier_run_unless_force(tmp_path: Path, capsys) -> None:
    out = tmp_path / "abl"
    args = ["bench", "--ablate", "--counts", "5", "--scenarios", "1", "--family-seeds", "0",
            "--no-robotx", "--out", str(out)]
    assert main(args) == 0
    first = (out / "ablation.jsonl").read_text()
    assert main(args) == 2                                   # refused: the folder holds a run
    assert "--force" in capsys.readouterr().err
    assert (out / "ablation.jsonl").read_text() == first
    man = json.loads((out / "manifest.json").read_text())
    assert man["status"] == "ok" and "ablation.md" in man["outputs"]
    assert main([*args, "--force"]) == 0
