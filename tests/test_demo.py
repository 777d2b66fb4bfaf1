"""`vvplan demo` end to end with every real piece (replay, perception, planner, checker,
recording), compared with the shipped baseline (data/baseline, written only by
`vvplan demo --update-baseline`). The demo requirements are re-checked here independently of
the demo's own verdict lines. The planner runs to completion (--budget-ms 0), so the result
does not depend on how loaded the machine is: the baseline only holds optimal plans
(`--update-baseline` refuses otherwise), which a run to completion reproduces exactly."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from eval.cli import main
from eval.commands.demo import LOG_STEMS, _update_baseline
from eval.judges.compare import compare_runs
from eval.judges.metrics import docking_report
from eval.pipeline import LogOutcome


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory, data_dir: Path):
    for stem in LOG_STEMS:
        if not (data_dir / "logs" / f"{stem}.mcap").exists():
            pytest.fail(f"shipped log data/logs/{stem}.mcap missing")
    out = tmp_path_factory.mktemp("demo") / "demo"
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["demo", "--out", str(out), "--budget-ms", "0"])
    return out, rc, buf.getvalue()


def test_demo_passes_and_matches_baseline(demo_run, data_dir: Path) -> None:
    out, rc, text = demo_run
    baseline = data_dir / "baseline"
    assert baseline.is_dir(), (
        "data/baseline missing: create it with `vvplan demo --update-baseline`"
    )
    assert "paper" in text and "114.0 ms" in text and "451.0 ms" in text
    assert "rerun " in text and "recording.rrd" in text
    rep = compare_runs(baseline, out)
    assert rep.ok, "\n".join(f"{d.key}: {v}" for d in rep.diffs for v in d.violations)
    assert {d.key for d in rep.diffs} == {"robotx2018_dock/dock", "robotx2018_field/field"}
    assert rc == 0, text


def test_demo_plans_meet_the_requirements(demo_run, data_dir: Path) -> None:
    from eval.formats.plans import Scenario, load_plan
    from eval.formats.truth import load_truth
    from eval.judges.check import check_plan
    from planner.types import PlannerParams, Pose2D

    out, _, _ = demo_run
    for stem in LOG_STEMS:
        truth = load_truth(data_dir / "logs" / f"{stem}.truth.json")
        for p in sorted((out / stem / "plans").glob("*.json")):
            plan = load_plan(p)
            assert plan["status"] in ("optimal", "interrupted"), (p.name, plan["status"])
            params = PlannerParams(
                d_min_m=plan["params"]["d_min"],
                d_safe_m=plan["params"]["d_safe"],
                turn_radius_m=plan["params"]["turn_radius"],
            )
            scen = Scenario(
                bounds=tuple(plan["bounds"]),
                obstacles=tuple(truth.polygons()),
                start=Pose2D.from_seq(plan["start"]),
                goal=Pose2D.from_seq(plan["goal"]),
                params=params,
            )
            rep = check_plan(scen, plan, min_clearance_m=1.2)
            assert rep.ok, (stem, p.name, rep.violations[:3])
    dock = json.loads((out / "robotx2018_dock" / "plans" / "dock.json").read_text())
    truth = load_truth(data_dir / "logs" / "robotx2018_dock.truth.json")
    gates = [o.polygon for o in truth.obstacles if o.id.startswith("gate")]
    dock_poly = next(o.polygon for o in truth.obstacles if o.kind == "dock")
    rep = docking_report(
        dock["poses"], goal=dock["goal"], gate_polygons=gates, dock_polygon=dock_poly
    )
    assert rep["through_gate"], rep
    assert rep["enters_bay"] and abs(rep["bay_offset_m"]) < 0.5, rep
    field = json.loads((out / "robotx2018_field" / "plans" / "field.json").read_text())
    assert len(field["legs"]) == 9
    poses = np.asarray(field["poses"])
    assert np.hypot(*np.diff(poses[:, :2], axis=0).T).max() <= 0.1 + 1e-9
    metrics = json.loads((out / "robotx2018_field" / "metrics.json").read_text())
    assert metrics["log"]["replay_x_realtime"] > 1 and metrics["plans"]["field"]["legs"] == 9


def test_demo_recording_has_the_entities(demo_run) -> None:
    from rerun.chunk import RrdReader

    out, _, _ = demo_run
    rows: dict[str, int] = {}
    for ch in RrdReader(str(out / "robotx2018_dock" / "recording.rrd")).stream():
        rows[ch.entity_path] = rows.get(ch.entity_path, 0) + ch.num_rows
    for ent in (
        "/world/lidar/front",
        "/world/vessel",
        "/map/obstacles",
        "/map/truth",
        "/plans/dock/safety_bounds",
        "/plans/dock/min_bounds",
        "/plans/dock/edges",
        "/plans/dock/nodes",
        "/plans/dock/path",
        "/metrics/dock/t_ms",
    ):
        assert rows.get(ent, 0) >= 1, ent
    assert (
        rows["/plans/dock/nodes"]
        == json.loads((out / "robotx2018_dock" / "plans" / "dock.json").read_text())["stats"][
            "iterations"
        ]
    )


def test_update_baseline_writes_a_comparable_copy(demo_run, tmp_path: Path) -> None:
    out, _, _ = demo_run
    outcomes = [LogOutcome(log=f"{s}.mcap", out_dir=str(out / s), status="ok") for s in LOG_STEMS]
    bl = tmp_path / "baseline"
    _update_baseline(out, bl, outcomes)
    assert (bl / "README.md").exists() and (bl / "robotx2018_dock" / "plans" / "dock.json").exists()
    assert compare_runs(bl, out).ok
    assert main(["compare", str(bl), str(out)]) == 0


def test_update_baseline_refuses_a_dirty_tree(monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    """A baseline no commit reproduces is refused before any work (and the baseline is kept)."""
    import eval.formats.manifest

    monkeypatch.setattr(eval.formats.manifest, "git_info", lambda *a: {"sha": "abc", "dirty": True})
    bl = tmp_path / "baseline"
    rc = main(["demo", "--update-baseline", "--baseline", str(bl), "--out", str(tmp_path / "o")])
    assert rc == 2
    assert "uncommitted changes" in capsys.readouterr().err
    assert not bl.exists() and not (tmp_path / "o").exists()
