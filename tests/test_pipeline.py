"""eval.pipeline: orchestration of replay -> perception -> planner -> plans/metrics/recording.

The log, task file, reader, pose track, plan checker and recording are the real ones; the
perception pass and the planner are small stand-ins defined here (so these tests exercise the
orchestration, not the algorithms: those have their own tests, and test_demo runs everything
real end to end)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
import shapely

from eval.cli import main
from eval.errors import InputError
from eval.formats.recording import RecordingOptions
from eval.pipeline import (
    Components,
    LogOutcome,
    ReplayConfig,
    replay_log,
)
from eval.planning import (
    budget_seconds,
    concatenate_legs,
    plan_bounds,
    plan_request,
    request_chain,
)
from eval.runs import exit_code, replay_logs
from planner.types import (
    IterationEvent,
    PlannerParams,
    PlanResult,
    PlanStatus,
    Pose2D,
    RoadmapSnapshot,
    TerminationReason,
)

T0 = 1_544_000_000_000_000_000  # 2018-12-05, ns
DATUM = {"lat": 21.30996, "lon": -157.8901, "alt": 0.0}
OBSTACLE = shapely.box(40.0, 40.0, 42.0, 42.0)


# ------------------------------------------------------------------ in-test stand-ins
def fake_plan(
    obstacles,
    start,
    goal,
    *,
    params,
    mode="anytime",
    termination=None,
    bounds=None,
    on_iteration=None,
    on_snapshot=None,
):
    """Dubins start -> goal ignoring obstacles; two iterations; snapshots when asked."""
    from planner.dubins import shortest_path

    if start.x < -1000:
        return PlanResult(PlanStatus.INVALID_START, None, np.zeros((0, 3)), None, 0.001)
    p = shortest_path(start, goal, turn_radius_m=params.turn_radius_m)
    poses = p.sample(params.sample_step_m)
    events = (
        IterationEvent(1, 0.001, None, 1, 4, 2),
        IterationEvent(2, 0.002, p.length_m, 2, 8, 6),
    )
    for ev in events:
        if on_iteration:
            on_iteration(ev)
        if on_snapshot:
            on_snapshot(
                RoadmapSnapshot(
                    iteration=ev.iteration,
                    t_s=ev.t_s,
                    safety_bounds=tuple(
                        o.buffer(params.d_safe_m) for o in obstacles[: ev.iteration]
                    ),
                    min_bounds=tuple(o.buffer(params.d_min_m) for o in obstacles[: ev.iteration]),
                    node_xy=np.array([[start.x, start.y], [goal.x, goal.y]]),
                    edge_strips=(poses[:, :2],),
                    voronoi_strips=(),
                    best_path_xy=None if ev.cost is None else poses[:, :2],
                    cost=ev.cost,
                )
            )
    return PlanResult(
        PlanStatus.OPTIMAL,
        p.length_m,
        poses,
        0.002,
        0.003,
        TerminationReason.COMPLETED,
        {"objects_added": 2, "nodes": 8, "edges": 6, "iterations": 2},
        events,
    )


def fake_perceive(scans, *, vessel_from_sensor, params, snapshot_ns, on_scan=None):
    """Feeds every posed scan to on_scan (sensor points shifted by the vessel position) and
    returns a map with one fixed obstacle at each snapshot time."""
    from perception.types import Obstacle, ObstacleMap, PerceptionRun, RunStats

    stats = RunStats()
    last = T0
    for posed in scans:
        scan, wfv = posed.scan, posed.world_from_vessel
        vessel_from_sensor(scan)
        stats.scans += 1
        last = posed.log_time_ns
        off = [0.0, 0.0, 0.0] if wfv is None else [wfv[0, 3], wfv[1, 3], 0.0]
        if on_scan is not None:
            on_scan(scan, scan.points[:, :3].astype(np.float64) + off)
    stats.perception_s = 0.01

    def omap(t):
        return ObstacleMap(t, (Obstacle(3, OBSTACLE, OBSTACLE, 10, T0, t),))

    return PerceptionRun(tuple(omap(t) for t in snapshot_ns), omap(last), stats)


def crashing_plan(obstacles, start, goal, **kw):
    if goal.x > 100:  # the second request of the task below
        raise RuntimeError("planner exploded")
    return fake_plan(obstacles, start, goal, **kw)


def interrupting_plan(obstacles, start, goal, **kw):
    if goal.x > 100:
        raise KeyboardInterrupt
    return fake_plan(obstacles, start, goal, **kw)


FAKES = Components(plan=fake_plan, perceive=fake_perceive)


# ------------------------------------------------------------------ a tiny real log
def _write_log(path: Path, *, duration_s: float = 6.0) -> None:
    import pymap3d as pm

    from replay.types import Attitude, LidarScan, NavFix, StaticTransform
    from replay.writers import open_writer

    rng = np.random.default_rng(0)
    with open_writer(path, "mcap") as w:
        w.write_static_tf(
            [
                StaticTransform(T0, "base_link", "lidar_front", (1.0, 0.0, 1.0), (0, 0, 0, 1)),
                StaticTransform(T0, "base_link", "gps", (0.0, 0.0, 1.0), (0, 0, 0, 1)),
                StaticTransform(T0, "base_link", "imu", (0.0, 0.0, 0.5), (0, 0, 0, 1)),
            ]
        )
        for k in range(
            int(duration_s * 20) + 1
        ):  # 20 Hz clock: fix every 2nd tick, scans every 2nd
            t = T0 + k * 50_000_000
            x = 1.0 * k * 0.05  # 1 m/s east
            att = Attitude(t, "imu", 0.0, 0.0, 0.0, 1.0)
            w.write_attitude("/imu/data", att)
            if k % 2 == 0:
                lat, lon, alt = pm.enu2geodetic(x, 0.0, 0.0, DATUM["lat"], DATUM["lon"], 0.0)
                w.write_fix(
                    "/gps/fix", NavFix(t, "gps", float(lat), float(lon), float(alt), 2, (1e-4,) * 9)
                )
                pts = np.column_stack([rng.random((200, 3)) * 10, np.ones(200)]).astype(np.float32)
                w.write_scan(
                    "/lidar/front/points", LidarScan(t, "lidar_front", "/lidar/front/points", pts)
                )


def _write_tasks(path: Path, *, far_goal: bool = False) -> None:
    doc = {
        "datum": DATUM,
        "topics": {
            "lidar": ["/lidar/front/points"],
            "fix": "/gps/fix",
            "imu": "/imu/data",
            "odom": None,
        },
        "params": {"d_min": 1.5, "d_safe": 5.0, "turn_radius": 2.5, "budget_ms": 500},
        "requests": [
            {"name": "dock", "t_s": 3.0, "goal": [20.0, 10.0, math.pi / 2]},
            {
                "name": "field",
                "t_s": 5.0,
                "start": [0.0, -20.0, 0.0],
                "waypoints": [
                    [0.0, -20.0, 0.0],
                    [20.0, -20.0, 0.0],
                    [20.0, -30.0, math.pi],
                    [0.0, -30.0, math.pi],
                ],
            },
        ],
    }
    if far_goal:
        doc["requests"].append({"name": "far", "t_s": 5.5, "goal": [150.0, 0.0, 0.0]})
    path.write_text(json.dumps(doc))


def _write_truth(path: Path) -> None:
    ring = [list(c) for c in shapely.box(40.2, 40.2, 41.8, 41.8).exterior.coords[:-1]]
    path.write_text(
        json.dumps(
            {
                "scene": "test",
                "seed": 0,
                "datum": DATUM,
                "obstacles": [{"id": "box", "kind": "buoy", "polygon": ring, "height_m": 1.0}],
                "trajectory": [[0, 0, 0, 0], [6, 6, 0, 0]],
                "vessel": {"length_m": 4.9, "width_m": 2.4},
            }
        )
    )


@pytest.fixture(scope="module")
def logdir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("logs")
    _write_log(d / "tiny.mcap")
    _write_tasks(d / "tiny.tasks.json")
    _write_truth(d / "tiny.truth.json")
    return d


def _cfg(out: Path, **kw) -> ReplayConfig:
    kw.setdefault("recording", RecordingOptions(lidar_every_n=2))
    kw.setdefault("map_period_s", 1.0)
    kw.setdefault("progress", False)
    return ReplayConfig(out_dir=out, command=("vvplan", "replay", "test"), **kw)


# ------------------------------------------------------------------ pure pieces
def test_request_chain_and_budget() -> None:
    class R:
        name, goal, waypoints = "r", (5.0, 0.0, 0.0), None

    s = Pose2D(0.0, 0.0, 0.0)
    assert request_chain(R, s) == (s, Pose2D(5.0, 0.0, 0.0))
    R.waypoints = ((0.0, 0.0, 0.0), (5.0, 0.0, 0.0), (5.0, 5.0, 1.0))
    assert len(request_chain(R, s)) == 3  # start == w0: not repeated
    assert len(request_chain(R, Pose2D(-3.0, 0.0, 0.0))) == 4  # vessel pose prepended
    R.waypoints, R.goal = None, None
    with pytest.raises(InputError):
        request_chain(R, s)
    assert budget_seconds(None, {"budget_ms": 250}) == 0.25
    assert budget_seconds(40, {"budget_ms": 250}) == 0.04
    assert budget_seconds(0, {"budget_ms": 250}) is None
    assert budget_seconds(None, {}) is None
    with pytest.raises(InputError):
        budget_seconds(-1, {})
    b = plan_bounds([Pose2D(0, 0, 0), Pose2D(10, 5, 0)], [shapely.box(20, -3, 21, 1)], margin_m=5)
    assert b == (-5.0, -8.0, 26.0, 10.0)


def test_concatenated_lawnmower_is_a_valid_plan() -> None:
    from eval.formats.plans import Scenario, validate_plan_json
    from eval.judges.check import check_plan

    class R:
        name, goal = "field", None
        waypoints = ((0.0, 0.0, 0.0), (20.0, 0.0, 0.0), (20.0, 10.0, math.pi), (0.0, 10.0, math.pi))

    params = PlannerParams()
    rp = plan_request(
        R,
        obstacles=[OBSTACLE],
        start=Pose2D(0, 0, 0),
        params=params,
        budget_s=0.1,
        bounds=(-30, -30, 60, 60),
        planner=fake_plan,
    )
    plan = rp.plan
    validate_plan_json(plan, source="concat")
    poses = np.asarray(plan["poses"])
    assert len(rp.legs) == 3 and plan["status"] == "optimal"
    step = np.hypot(*np.diff(poses[:, :2], axis=0).T)
    assert step.max() <= 0.1 + 1e-9 and step.min() > 1e-9  # continuous, no duplicate
    assert plan["cost"] == pytest.approx(sum(r.cost for r in rp.legs))
    assert plan["cost"] == pytest.approx(step.sum(), rel=1e-3)
    assert np.allclose(poses[0], R.waypoints[0]) and np.allclose(poses[-1], R.waypoints[-1])
    for leg in plan["legs"]:  # each waypoint is on the path at the leg boundaries
        assert np.allclose(poses[leg["pose_range"][0]], leg["from"])
        assert np.allclose(poses[leg["pose_range"][1] - 1], leg["to"])
    assert plan["timing"]["total_s"] == pytest.approx(3 * 0.003)
    assert plan["stats"]["iterations"] == 6
    its = plan["iterations"]
    assert [i["iteration"] for i in its] == [1, 2, 3, 4, 5, 6] and [i["leg"] for i in its] == [
        0,
        0,
        1,
        1,
        2,
        2,
    ]
    assert all(b["t_s"] > a["t_s"] for a, b in zip(its, its[1:], strict=False))
    scen = Scenario(
        bounds=(-30, -30, 60, 60),
        obstacles=(OBSTACLE,),
        start=rp.start,
        goal=rp.goal,
        params=params,
    )
    rep = check_plan(scen, plan)
    assert rep.ok, rep.violations


def test_concatenate_with_a_failed_leg() -> None:
    ok = fake_plan([], Pose2D(0, 0, 0), Pose2D(10, 0, 0), params=PlannerParams())
    bad = PlanResult(PlanStatus.NO_PATH, None, np.zeros((0, 3)), None, 0.01)
    plan = concatenate_legs([ok, bad], [Pose2D(0, 0, 0), Pose2D(10, 0, 0), Pose2D(20, 0, 0)])
    assert plan["status"] == "no_path" and plan["poses"] == [] and plan["cost"] is None
    assert [leg["status"] for leg in plan["legs"]] == ["optimal", "no_path"]
    late = PlanResult(
        PlanStatus.INTERRUPTED, None, np.zeros((0, 3)), None, 0.05, TerminationReason.DEADLINE
    )
    plan = concatenate_legs([ok, late], [Pose2D(0, 0, 0), Pose2D(10, 0, 0), Pose2D(20, 0, 0)])
    assert (
        plan["status"] == "interrupted"
        and plan["poses"] == []
        and plan["termination"] == "deadline"
    )
    with pytest.raises(ValueError):
        concatenate_legs([ok], [Pose2D(0, 0, 0)])


def test_exit_code() -> None:
    ok = {"status": "optimal", "n_poses": 10, "check": {"ok": True}, "truth_check": None}
    assert exit_code([LogOutcome("a", "d", "ok", plans={"p": ok})]) == 0
    assert (
        exit_code(
            [LogOutcome("a", "d", "ok", plans={"p": {**ok, "status": "no_path", "n_poses": 0}})]
        )
        == 3
    )
    # interrupted before a first path: nothing to certify, counts as "no path"
    none = {**ok, "status": "interrupted", "n_poses": 0, "check": {"ok": False}}
    assert exit_code([LogOutcome("a", "d", "ok", plans={"p": none})]) == 3
    assert (
        exit_code([LogOutcome("a", "d", "ok", plans={"p": {**ok, "truth_check": {"ok": False}}})])
        == 1
    )
    assert exit_code([LogOutcome("a", "d", "failed", error="x", error_kind="input")]) == 2
    assert exit_code([LogOutcome("a", "d", "interrupted")]) == 130


# ------------------------------------------------------------------ whole log, stand-ins
def test_replay_log_outputs(logdir: Path, tmp_path: Path) -> None:
    from rerun.chunk import RrdReader

    from eval.formats.plans import load_plan

    out = tmp_path / "run"
    res = replay_log(logdir / "tiny.mcap", _cfg(out), components=FAKES)
    assert res.status == "ok" and set(res.plans) == {"dock", "field"}
    dock = load_plan(out / "plans" / "dock.json")
    field = load_plan(out / "plans" / "field.json")
    # start of the dock request = vessel pose at t_s = 3 s (1 m/s east from the datum)
    assert dock["start"][0] == pytest.approx(3.0, abs=0.05) and dock["start"][1] == pytest.approx(
        0.0, abs=0.05
    )
    assert dock["request"]["name"] == "dock" and dock["obstacles"] == [
        [list(map(float, c)) for c in OBSTACLE.exterior.coords[:-1]]
    ]
    assert dock["params"]["budget_ms"] == 500 and len(field["legs"]) == 3
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["log"]["status"] == "ok" and metrics["log"]["replay_x_realtime"] > 0
    assert metrics["log"]["scans"] == 61
    m = metrics["plans"]["dock"]
    assert (
        m["check"]["ok"]
        and m["truth_check"]["ok"]
        and m["truth_clearance_required_m"] == pytest.approx(1.2)
    )
    assert (
        m["min_clearance_true_m"] > m["min_clearance_perceived_m"] > 10
    )  # truth box is inside the perceived one
    assert m["nodes"] == 8 and m["objects_added"] == 2 and m["cost_m"] == dock["cost"]
    man = json.loads((out / "manifest.json").read_text())
    assert man["status"] == "ok" and man["finished_utc"] and man["git"]["sha"]
    assert [Path(i["path"]).name for i in man["inputs"]] == [
        "tiny.mcap",
        "tiny.tasks.json",
        "tiny.truth.json",
    ]
    import hashlib

    assert (
        man["inputs"][0]["sha256"]
        == hashlib.sha256((logdir / "tiny.mcap").read_bytes()).hexdigest()
    )
    assert man["params"]["planner"]["d_safe_m"] == 5.0 and man["packages"]["numpy"]
    # recording: entities of both requests, roadmap snapshots re-derived untimed
    rows: dict[str, int] = {}
    for ch in RrdReader(str(out / "recording.rrd")).stream():
        rows[ch.entity_path] = rows.get(ch.entity_path, 0) + ch.num_rows
    assert rows["/world/lidar/front"] == 31  # every 2nd of 61 scans
    assert rows["/map/obstacles"] >= 5  # map every second + request times
    assert rows["/plans/dock/nodes"] == 2 and rows["/plans/dock/best_path"] == 1
    assert rows["/plans/field/leg_03/safety_bounds"] == 2
    assert rows["/metrics/dock/cost"] == 1 + 1  # one improvement + the static series style
    leg_t_ms = [v for k, v in rows.items() if re.fullmatch(r"/metrics/field/leg_\d\d/t_ms", k)]
    assert sum(leg_t_ms) == 6  # per-leg series, not one curve across legs
    assert rows["/map/plans/field/path"] == 1 and rows["/map/truth"] == 1


def test_budget_override_and_no_recording(logdir: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    replay_log(logdir / "tiny.mcap", _cfg(out, budget_ms=40, record=False), components=FAKES)
    assert not (out / "recording.rrd").exists()
    assert json.loads((out / "plans" / "dock.json").read_text())["params"]["budget_ms"] == 40


def test_crash_keeps_finished_plans(logdir: Path, tmp_path: Path) -> None:
    d = tmp_path / "logs"
    d.mkdir()
    (d / "tiny.mcap").symlink_to(logdir / "tiny.mcap")
    _write_tasks(d / "tiny.tasks.json", far_goal=True)
    out = tmp_path / "run"
    with pytest.raises(RuntimeError, match="exploded"):
        replay_log(
            d / "tiny.mcap",
            _cfg(out),
            components=Components(plan=crashing_plan, perceive=fake_perceive),
        )
    assert sorted(p.name for p in (out / "plans").iterdir()) == ["dock.json", "field.json"]
    man = json.loads((out / "manifest.json").read_text())
    assert (
        man["status"] == "failed"
        and "exploded" in man["error"]
        and man["plans"] == ["dock", "field"]
    )
    met = json.loads((out / "metrics.json").read_text())
    assert met["log"]["status"] == "failed" and set(met["plans"]) == {"dock", "field"}
    assert (out / "recording.rrd").stat().st_size > 0
    out2 = tmp_path / "run2"
    with pytest.raises(KeyboardInterrupt):
        replay_log(
            d / "tiny.mcap",
            _cfg(out2),
            components=Components(plan=interrupting_plan, perceive=fake_perceive),
        )
    assert json.loads((out2 / "manifest.json").read_text())["status"] == "interrupted"
    assert (out2 / "plans" / "field.json").exists()


def test_bad_input(logdir: Path, tmp_path: Path, capsys) -> None:
    with pytest.raises(InputError, match="not found"):
        replay_log(tmp_path / "missing.mcap", _cfg(tmp_path / "o"), components=FAKES)
    lone = tmp_path / "lone.mcap"
    lone.symlink_to(logdir / "tiny.mcap")
    with pytest.raises(InputError, match="no task file"):
        replay_log(lone, _cfg(tmp_path / "o"), components=FAKES)
    bad = tmp_path / "late.tasks.json"
    doc = json.loads((logdir / "tiny.tasks.json").read_text())
    doc["requests"][0]["t_s"] = 99.0
    bad.write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"requests\[0\]\.t_s"):
        replay_log(logdir / "tiny.mcap", _cfg(tmp_path / "o2", tasks_path=bad), components=FAKES)
    assert json.loads((tmp_path / "o2" / "manifest.json").read_text())["status"] == "failed"
    assert main(["replay", str(lone), "--out", str(tmp_path / "o3")]) == 2
    err = capsys.readouterr().err
    assert "no task file" in err and "Traceback" not in err


def test_many_logs_in_worker_processes(logdir: Path, tmp_path: Path) -> None:
    d = tmp_path / "logs"
    d.mkdir()
    for stem in ("a", "b"):
        (d / f"{stem}.mcap").symlink_to(logdir / "tiny.mcap")
        (d / f"{stem}.tasks.json").symlink_to(logdir / "tiny.tasks.json")
    (d / "c.mcap").symlink_to(logdir / "tiny.mcap")  # no task file: fails, others still run
    out = tmp_path / "run"
    res = replay_logs(
        [d / "a.mcap", d / "b.mcap", d / "c.mcap"],
        _cfg(out, record=False),
        workers=2,
        components=FAKES,
    )
    assert [r.status for r in res] == ["ok", "ok", "failed"] and "no task file" in res[2].error
    assert exit_code(res) == 2
    a = json.loads((out / "a" / "plans" / "dock.json").read_text())
    b = json.loads((out / "b" / "plans" / "dock.json").read_text())
    assert a["poses"] == b["poses"]
    top = json.loads((out / "metrics.json").read_text())
    assert set(top["logs"]) == {"a", "b", "c"} and top["logs"]["a"]["plans"]["dock"]["check"]["ok"]
    man = json.loads((out / "manifest.json").read_text())
    assert man["status"] == "ok" and len(man["inputs"]) == 3 and man["params"]["workers"] == 2
    with pytest.raises(InputError, match="share the name"):
        replay_logs([d / "a.mcap", d / "a.mcap"], _cfg(out), components=FAKES)


def test_progress_bars_only_on_a_terminal(capsys) -> None:
    import io

    from eval.progress import NullBar, is_interactive, progress_bar

    assert isinstance(progress_bar(total=3, desc="x", enabled=False), NullBar)
    assert not is_interactive(io.StringIO())  # pytest's captured stderr is not a TTY
    assert isinstance(progress_bar(total=3, desc="x"), NullBar)
    with progress_bar(total=3, desc="scans", enabled=True) as bar:
        bar.update(3)
    assert "scans" in capsys.readouterr().err


def test_plan_files_and_manifest_record_the_variant(logdir: Path, tmp_path: Path) -> None:
    """Issue 16: `--variant paper` reaches the planner and is recorded with its options."""
    from planner.types import PlannerOptions

    seen = []

    def spying_plan(obstacles, start, goal, **kw):
        seen.append(kw["params"].options)
        return fake_plan(obstacles, start, goal, **kw)

    for variant in ("default", "paper"):
        out = tmp_path / variant
        seen.clear()
        replay_log(logdir / "tiny.mcap", _cfg(out, record=False, variant=variant),
                   components=Components(plan=spying_plan, perceive=fake_perceive))
        want = PlannerOptions.for_variant(variant)
        assert seen and all(o == want for o in seen)
        for name in ("dock", "field"):
            plan = json.loads((out / "plans" / f"{name}.json").read_text())
            assert plan["variant"] == variant and plan["planner_options"] == want.to_json()
        man = json.loads((out / "manifest.json").read_text())
        assert man["params"]["planner"]["variant"] == variant
        assert man["params"]["planner"]["options"] == want.to_json()
        assert man["params"]["planner"]["d_sg_m"] == (10.0 if variant == "default" else 7.5)
