"""Issue 14 part 3: replanning along the log (eval/replan.py, `vvplan replay --replan-hz`).

The tiny real log of test_pipeline (vessel at 1 m/s east, 6 s) with the stand-in perception;
the planner is the stand-in or the real one (for the roadmap reuse)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import shapely
from test_pipeline import (
    FAKES,
    OBSTACLE,
    T0,
    _cfg,
    _write_log,
    _write_tasks,
    _write_truth,
    fake_perceive,
    fake_plan,
)

from eval.cli import main
from eval.errors import InputError
from eval.judges.compare import compare_runs
from eval.pipeline import Components, replay_log
from eval.replan import CSV_COLUMNS, replan_rate_hz, replan_ticks
from planner.types import Pose2D


def _tasks(path: Path, *, replan_hz: float | None = None, on_request: bool = False) -> None:
    _write_tasks(path)
    doc = json.loads(path.read_text())
    if replan_hz is not None:
        if on_request:
            doc["requests"][0]["params"] = {"replan_hz": replan_hz}
        else:
            doc["params"]["replan_hz"] = replan_hz
    path.write_text(json.dumps(doc))


@pytest.fixture()
def logdir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("logs")
    _write_log(d / "tiny.mcap")
    _tasks(d / "tiny.tasks.json", replan_hz=1.0, on_request=True)  # dock only, from the task file
    _write_truth(d / "tiny.truth.json")
    return d


class _Track:
    """x = t (1 m/s east), for replan_ticks."""

    def pose_at(self, t_ns):
        from types import SimpleNamespace

        return SimpleNamespace(x=(t_ns - T0) * 1e-9, y=0.0, yaw_rad=0.0)


def test_rate_and_ticks() -> None:
    assert replan_rate_hz(None, {}) is None and replan_rate_hz(0.0, {"replan_hz": 2}) is None
    assert replan_rate_hz(None, {"replan_hz": 2}) == 2 and replan_rate_hz(4, {"replan_hz": 2}) == 4
    with pytest.raises(InputError, match="replan_hz"):
        replan_rate_hz(None, {"replan_hz": -1})
    ticks = replan_ticks(_Track(), t0_ns=T0 + 1_000_000_000, end_ns=T0 + 20_000_000_000, hz=2.0,
                         goal=Pose2D(4.0, 0.0, 0.0), goal_tolerance_m=0.6)
    # every 0.5 s from 1 s; the vessel is within 0.6 m of x = 4 at t = 3.5 s and stops there
    assert [(t - T0) / 1e9 for t in ticks] == [1.0, 1.5, 2.0, 2.5, 3.0, 3.5]
    ticks = replan_ticks(_Track(), t0_ns=T0, end_ns=T0 + 2_000_000_000, hz=1.0,
                         goal=Pose2D(100.0, 0.0, 0.0))
    assert len(ticks) == 3  # 0, 1, 2 s: the log ends first


def test_replay_replans_along_the_log(logdir: Path, tmp_path: Path) -> None:
    from rerun.chunk import RrdReader

    out = tmp_path / "run"
    res = replay_log(logdir / "tiny.mcap", _cfg(out), components=FAKES)
    assert res.status == "ok"
    rows = list(csv.DictReader((out / "replans.csv").open()))
    assert tuple(rows[0]) == CSV_COLUMNS
    # dock at t_s 3 in a 6 s log, 1 Hz: ticks 3, 4, 5, 6 s; field has no replan_hz
    assert [r["request"] for r in rows] == ["dock"] * 4
    assert [float(r["t_s"]) for r in rows] == [3.0, 4.0, 5.0, 6.0]
    doc = json.loads((out / "replans.json").read_text())
    reps = doc["requests"]["dock"]["replans"]
    for r in reps:  # planned from the vessel pose at the tick (1 m/s east from the datum)
        assert r["poses"][0][0] == pytest.approx(r["t_s"], abs=0.05)
        assert r["status"] == "optimal" and r["check_ok"] is True and r["truth_check_ok"] is True
        assert r["poses"][-1][:2] == pytest.approx([20.0, 10.0])
    assert reps[0]["frechet_prev_m"] is None
    assert all(r["frechet_prev_m"] > 0 for r in reps[1:])
    assert [r["map_changed"] for r in reps] == [True, False, False, False]
    summ = doc["requests"]["dock"]["summary"]
    assert summ["replans"] == 4 and summ["budget_misses"] == 0 and summ["budget_ms"] == 500
    assert summ["stability_frechet_m"]["max"] == max(r["frechet_prev_m"] for r in reps[1:])
    met = json.loads((out / "metrics.json").read_text())
    assert met["log"]["replans"]["dock"]["replans"] == 4
    man = json.loads((out / "manifest.json").read_text())
    assert {"replans.csv", "replans.json"} <= set(man["outputs"])
    # the recording: every replan on its own timeline (and on bag_time)
    rows_by_entity: dict[str, int] = {}
    timelines: set[str] = set()
    for ch in RrdReader(str(out / "recording.rrd")).stream():
        if ch.entity_path.startswith(("/map/replan/", "/metrics/replan/")):
            rows_by_entity[ch.entity_path] = rows_by_entity.get(ch.entity_path, 0) + ch.num_rows
            timelines |= set(ch.timeline_names)
    assert rows_by_entity["/map/replan/dock/path"] == 4
    assert rows_by_entity["/map/replan/dock/start"] == 4
    assert rows_by_entity["/metrics/replan/dock/cost_m"] == 4
    assert {"replan_tick", "bag_time"} <= timelines


def test_flag_overrides_task_file_and_budget_misses(logdir: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    # 2 Hz for every request; a 1 ms budget that the stand-in (3 ms per plan) always misses
    replay_log(logdir / "tiny.mcap", _cfg(out, replan_hz=2.0, budget_ms=1, record=False),
               components=FAKES)
    doc = json.loads((out / "replans.json").read_text())["requests"]
    assert set(doc) == {"dock", "field"}
    assert doc["dock"]["summary"]["replans"] == 7  # 3.0, 3.5, ..., 6.0 s
    assert doc["dock"]["summary"]["budget_misses"] == 7
    assert all(r["met_budget"] is False for r in doc["dock"]["replans"])
    field = doc["field"]["replans"]
    assert field and all(len(r["poses"]) > 0 and r["check_ok"] for r in field)
    # the budget is per leg: 3 legs of 3 ms each meet a 5 ms budget though they sum to 9 ms
    out5 = tmp_path / "five"
    replay_log(logdir / "tiny.mcap", _cfg(out5, replan_hz=2.0, budget_ms=5, record=False),
               components=FAKES)
    field = json.loads((out5 / "replans.json").read_text())["requests"]["field"]["replans"]
    assert all(r["total_ms"] > 5 and r["met_budget"] is True for r in field)
    out0 = tmp_path / "off"
    replay_log(logdir / "tiny.mcap", _cfg(out0, replan_hz=0.0, record=False), components=FAKES)
    assert not (out0 / "replans.csv").exists()  # 0 = off, whatever the task file says


def test_the_roadmap_is_reused_while_the_map_does_not_change(
    logdir: Path, tmp_path: Path, monkeypatch
) -> None:
    import planner.api

    built: list[int] = []
    real = planner.api.VVPlanner

    class Counting(real):  # type: ignore[misc, valid-type]
        def __init__(self, *a, **k):
            built.append(1)
            super().__init__(*a, **k)

    monkeypatch.setattr(planner.api, "VVPlanner", Counting)
    out = tmp_path / "run"
    replay_log(logdir / "tiny.mcap", _cfg(out, record=False),
               components=Components(plan=None, perceive=fake_perceive))
    reps = json.loads((out / "replans.json").read_text())["requests"]["dock"]["replans"]
    # the first replan reuses the request's own planner (same map and bounds), the others the
    # previous replan's
    assert [r["reused"] for r in reps] == [True, True, True, True]
    assert [r["map_changed"] for r in reps] == [True, False, False, False]
    assert all(r["check_ok"] for r in reps)
    # one VVPlanner for the dock request and all 4 replans, one for the field request (other
    # bounds): 2, not 6
    assert len(built) == 2


def test_a_changing_map_is_replanned_on(logdir: Path, tmp_path: Path) -> None:
    from perception.types import Obstacle, ObstacleMap, PerceptionRun

    grown = shapely.box(40.0, 40.0, 44.0, 44.0)

    def growing(scans, *, vessel_from_sensor, params, snapshot_ns, on_scan=None):
        run = fake_perceive(scans, vessel_from_sensor=vessel_from_sensor, params=params,
                            snapshot_ns=snapshot_ns, on_scan=on_scan)

        def at(t):
            poly = OBSTACLE if t < T0 + 4_500_000_000 else grown
            return ObstacleMap(t, (Obstacle(3, poly, poly, 10, T0, t),))

        return PerceptionRun(tuple(at(t) for t in snapshot_ns), at(run.final.stamp_ns), run.stats)

    out = tmp_path / "run"
    replay_log(logdir / "tiny.mcap", _cfg(out, record=False),
               components=Components(plan=fake_plan, perceive=growing))
    reps = json.loads((out / "replans.json").read_text())["requests"]["dock"]["replans"]
    assert [r["map_changed"] for r in reps] == [True, False, True, False]
    assert [r["reused"] for r in reps] == [True, True, False, True]


def test_compare_understands_replan_runs(logdir: Path, tmp_path: Path, capsys) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    for out in (a, b):
        replay_log(logdir / "tiny.mcap", _cfg(out, record=False), components=FAKES)
    rep = compare_runs(a, b)
    assert rep.ok and len(rep.replans) == 1 and rep.replans[0].ticks_compared == 4
    assert rep.replans[0].max_frechet_m == 0.0
    assert main(["compare", str(a), str(b)]) == 0
    assert "replanning" in capsys.readouterr().out
    doc = json.loads((b / "replans.json").read_text())
    reps = doc["requests"]["dock"]["replans"]
    reps[2]["cost_m"] *= 1.2
    reps[2]["poses"] = [[x, y + 3.0, h] for x, y, h in reps[2]["poses"]]
    (b / "replans.json").write_text(json.dumps(doc))
    rep = compare_runs(a, b)
    v = rep.replans[0].violations
    assert not rep.ok and any("tick 2" in x and "cost" in x for x in v)
    assert any("Fréchet" in x for x in v)
    del reps[3]
    (b / "replans.json").write_text(json.dumps(doc))
    assert any("replan ticks 4 -> 3" in x for x in compare_runs(a, b).replans[0].violations)
    (b / "replans.json").unlink()
    assert compare_runs(a, b).replans[0].violations == ("replanning missing in candidate",)
    assert compare_runs(b, a).ok  # replanning only in the candidate is a warning


def test_cli_flag_validation(logdir: Path, tmp_path: Path, capsys) -> None:
    assert main(["replay", str(logdir / "tiny.mcap"), "--replan-hz", "-1",
                 "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "--replan-hz" in err and "Traceback" not in err
    assert not (tmp_path / "x").exists()


def test_geometry_helpers() -> None:
    from eval.replan import _cut_ahead, _same_polygons

    xy = np.column_stack([np.linspace(0, 10, 11), np.zeros(11)])
    assert _cut_ahead(xy, Pose2D(4.2, 1.0, 0.0))[0].tolist() == [4.0, 0.0]
    a = [shapely.box(0, 0, 1, 1)]
    assert _same_polygons(a, [shapely.box(0, 0, 1, 1)])
    assert not _same_polygons(a, [shapely.box(0, 0, 1, 1.01)])
    assert not _same_polygons(a, [])
