"""The shipped docking scene (paper Fig. 8), anytime == batch on dense random scenes, and the
`vvplan plan` command (exit codes 0 / 2 / 3)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from eval.cli import main
from eval.formats.plans import load_scenario
from eval.judges.check import check_plan
from planner import plan
from planner.types import PlanStatus

DOCK = "scenarios/robotx2018_dock.json"


@pytest.fixture(scope="module")
def dock(data_dir):
    return load_scenario(data_dir / DOCK)


def test_dock_scene_is_the_papers(dock) -> None:
    assert (dock.start.x, dock.start.y) == (90.0, -405.0)
    assert math.degrees(dock.start.heading_rad) == pytest.approx(6.0)
    assert (dock.goal.x, dock.goal.y) == (68.25, -342.5)
    assert math.degrees(dock.goal.heading_rad) == pytest.approx(73.0)
    p = dock.params
    assert (p.d_min_m, p.d_safe_m, p.turn_radius_m) == (1.5, 5.0, 2.5)
    assert dock.extra["bay"]["width_m"] == 3.2
    assert "ENU" in dock.extra["headings"]


@pytest.mark.parametrize("mode", ["anytime", "batch"])
def test_dock_plan_enters_the_bay_on_its_centreline(dock, mode: str) -> None:
    res = plan(list(dock.obstacles), dock.start, dock.goal, params=dock.params, mode=mode,
               bounds=dock.bounds)
    assert res.status is PlanStatus.OPTIMAL
    report = check_plan(dock, res.to_json())
    assert report.ok, [(v.rule, v.message) for v in report.violations]
    bay = dock.extra["bay"]
    h = math.radians(bay["axis_heading_deg"])
    u = np.array([math.cos(h), math.sin(h)])
    v = np.array([-math.sin(h), math.cos(h)])
    rel = res.poses[:, :2] - np.asarray(bay["centre"])
    s_along, lateral = rel @ u, rel @ v
    entrance = bay["entrance_s_m"]
    # crossing the bay entrance: within 0.25 m of the centreline
    i = int(np.argmin(np.abs(s_along - entrance)))
    assert abs(s_along[i] - entrance) < 0.06
    assert abs(lateral[i]) <= 0.25
    inside = (s_along > entrance) & (s_along <= 0.0)
    assert inside.any() and np.abs(lateral[inside]).max() <= 0.25
    # the path passes the gate between the two buoys
    gate_a, gate_b = np.array([84.0, -394.0]), np.array([93.0, -389.5])
    d = gate_b - gate_a
    t = ((res.poses[:, :2] - gate_a) @ d) / (d @ d)
    side = np.sign((res.poses[:, 0] - gate_a[0]) * d[1] - (res.poses[:, 1] - gate_a[1]) * d[0])
    cross = np.flatnonzero(np.diff(side) != 0)
    assert any(0.0 < t[k] < 1.0 for k in cross)


DENSE = [(12, 5003), (18, 5011), (25, 5020), (30, 5031), (8, 5042), (22, 5057)]


@pytest.mark.parametrize(("n", "seed"), DENSE, ids=[f"dense-n{n}-s{s}" for n, s in DENSE])
def test_anytime_equals_batch_on_dense_scenes(n: int, seed: int) -> None:
    from eval.bench.scenarios import random_scenario

    scen = random_scenario(n, seed=seed, size_m=60.0)
    out = {}
    for mode in ("anytime", "batch"):
        res = plan(list(scen.obstacles), scen.start, scen.goal, params=scen.params, mode=mode,
                   bounds=scen.bounds)
        if res.found:
            report = check_plan(scen, res.to_json())
            assert report.ok, [(v.rule, v.message) for v in report.violations]
        out[mode] = res
    a, b = out["anytime"], out["batch"]
    assert a.status == b.status
    if b.cost is None:
        assert a.cost is None
    elif b.roadmap_cost is None:
        # both answered by the quick path (the direct Dubins curve, optimal): the same path
        assert a.roadmap_cost is None and np.array_equal(a.poses, b.poses)
    else:
        assert a.roadmap_cost == pytest.approx(b.roadmap_cost, rel=1e-6)
        assert a.cost <= b.cost * (1 + 1e-6)    # honest ranking: never longer than batch
        assert a.stats["objects_added"] <= b.stats["objects_added"]


def test_cli_plan_writes_a_plan_and_exits_0(data_dir, tmp_path, capsys) -> None:
    out = tmp_path / "dock.plan.json"
    rc = main(["plan", str(data_dir / DOCK), "-o", str(out), "--profile"])
    assert rc == 0
    obj = json.loads(out.read_text())
    assert obj["status"] == "optimal" and obj["cost"] > 0 and len(obj["poses"]) > 100
    assert set(obj["stats"]) == {"objects_added", "nodes", "edges", "iterations", "manoeuvre_nodes",
                                 "smoothing_failures"}
    err = capsys.readouterr().err
    assert "smoothing" in err and "optimal" in err
    assert main(["check", str(data_dir / DOCK), str(out)]) == 0


def test_cli_plan_batch_to_stdout(data_dir, capsys) -> None:
    rc = main(["plan", str(data_dir / DOCK), "--mode", "batch"])
    assert rc == 0
    obj = json.loads(capsys.readouterr().out)
    assert obj["status"] == "optimal"


def _write(tmp_path, **over):
    scen = {"bounds": [-20, -20, 60, 20], "obstacles": [], "start": [0, 0, 0],
            "goal": [40, 0, 0], "turn_radius": 2.5, "d_min": 1.5, "d_safe": 5.0}
    scen.update(over)
    p = tmp_path / "s.json"
    p.write_text(json.dumps(scen))
    return p


def test_cli_plan_no_path_exits_3_and_still_writes(tmp_path) -> None:
    ring = []
    for t in np.linspace(0, 2 * np.pi, 14, endpoint=False):
        cx, cy = 7 * math.cos(t), 7 * math.sin(t)
        ring.append([[cx + math.cos(a), cy + math.sin(a)]
                     for a in np.linspace(0, 2 * np.pi, 16, endpoint=False)])
    p = _write(tmp_path, obstacles=ring)
    out = tmp_path / "p.json"
    assert main(["plan", str(p), "-o", str(out)]) == 3
    obj = json.loads(out.read_text())
    assert obj["status"] == "no_path" and obj["cost"] is None and obj["poses"] == []


def test_cli_plan_bad_input_exits_2(tmp_path, capsys) -> None:
    p = _write(tmp_path, d_min=7.0)                      # d_min > d_safe
    assert main(["plan", str(p)]) == 2
    assert "error" in capsys.readouterr().err
    assert main(["plan", str(tmp_path / "missing.json")]) == 2
    p2 = _write(tmp_path)
    assert main(["plan", str(p2), "--budget-ms", "-5"]) == 2


def test_cli_plan_budget(tmp_path) -> None:
    p = _write(tmp_path)
    out = tmp_path / "p.json"
    assert main(["plan", str(p), "-o", str(out), "--budget-ms", "5000"]) == 0
    assert json.loads(out.read_text())["status"] == "optimal"
