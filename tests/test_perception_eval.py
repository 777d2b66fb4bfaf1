"""Perception measured against truth: eval/judges/perception_eval.py on hand-made maps, then the
shipped synthetic logs (skipped, with the reason, while they are absent), and `vvplan perceive`."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon

from eval.cli import main
from eval.judges.perception_eval import ReturnCounter, evaluate_log, evaluate_map
from perception import Obstacle, ObstacleMap

LOGS = Path(__file__).resolve().parents[1] / "data" / "logs"
DOCK = LOGS / "robotx2018_dock.mcap"
FIELD = LOGS / "robotx2018_field.mcap"


@dataclass(frozen=True)
class _T:
    id: str
    kind: str
    polygon: Polygon


def _obs(i: int, poly: Polygon) -> Obstacle:
    return Obstacle(id=i, polygon=poly, raw_polygon=poly, n_hits=10, first_seen_ns=0, last_seen_ns=0)


def _disc(x: float, y: float, r: float) -> Polygon:
    return shapely.Point(x, y).buffer(r, quad_segs=16)


def test_evaluate_map_counts_misses_false_positives_and_containment() -> None:
    truth = [_T("a", "buoy", _disc(0, 10, 0.3)), _T("b", "buoy", _disc(20, 10, 0.3)),
             _T("far", "buoy", _disc(0, 100, 0.3)), _T("unseen", "buoy", _disc(-20, 10, 0.3))]
    omap = ObstacleMap(0, (
        _obs(1, _disc(0.05, 10, 0.45)),  # a, contained, 5 cm off
        _obs(2, _disc(40, 5, 0.3)),  # spray blob: false positive
        _obs(3, shapely.box(19.95, 9.7, 20.3, 10.3)),  # b, but b pokes out by > 0.2 m
        _obs(4, _disc(0, 200, 1.0)),  # beyond 40 m of the track: ignored
    ))
    track = np.array([[-30.0, 0.0], [30.0, 0.0]])
    m = evaluate_map(omap, truth, track_xy=track, n_returns=[50, 50, 50, 2])
    assert m.n_truth_considered == 2  # 'far' is > 40 m from the track, 'unseen' had 2 returns
    assert m.n_detected_considered == 3
    assert m.recall == 1.0 and m.precision == pytest.approx(2 / 3)
    assert m.false_positive_ids == (2,)
    res = {o.truth_id: o for o in m.objects}
    assert res["a"].contained and res["a"].centroid_error_m == pytest.approx(0.05, abs=1e-3)
    assert res["b"].contained is False and res["b"].excess_m == pytest.approx(0.25, abs=0.01)
    assert m.containment_rate == 0.5
    v = m.violations()
    assert any("precision" in s for s in v) and any("containment" in s for s in v)
    m2 = evaluate_map(ObstacleMap(0, ()), truth, track_xy=track, n_returns=[50, 50, 50, 50])
    assert m2.recall == 0.0 and set(m2.missed_truth_ids) == {"a", "b", "unseen"}


def test_evaluate_map_measures_pockets_left_open() -> None:
    u = shapely.union_all([shapely.box(0, 0, 2, 8), shapely.box(5.2, 0, 7.2, 8), shapely.box(2, 0, 5.2, 2)])
    truth = [_T("dock", "dock", u)]
    track = np.array([[-5.0, -5.0], [10.0, -5.0]])
    grown = u.buffer(0.2, join_style="mitre")
    m = evaluate_map(ObstacleMap(0, (_obs(1, grown),)), truth, track_xy=track)
    o = m.objects[0]
    assert o.pocket_width_true_m == pytest.approx(3.2, abs=0.01)
    assert o.pocket_width_free_m == pytest.approx(2.8, abs=0.02)
    assert o.concavity_intrusion_m == pytest.approx(0.2, abs=0.01)
    closed = ObstacleMap(0, (_obs(1, u.convex_hull),))
    assert evaluate_map(closed, truth, track_xy=track).min_pocket_width_free_m == 0.0


def test_return_counter_counts_points_near_footprints() -> None:
    rc = ReturnCounter([_disc(0, 0, 0.5), _disc(10, 0, 0.5)], view_margin_m=0.3)
    rc.add(np.array([[0.0, 0.7], [0.0, 0.9], [10.0, 0.0], [5.0, 5.0]]))
    rc.add(np.zeros((0, 3)))
    assert rc.counts.tolist() == [1, 1]


needs_logs = pytest.mark.skipif(
    not (DOCK.exists() and FIELD.exists()),
    reason="shipped logs data/logs/robotx2018_{dock,field}.mcap not present yet (engineer E)",
)


def _assert_meets_brief(m, *, containment: bool = True) -> None:  # type: ignore[no-untyped-def]
    assert m.n_truth_considered >= 5
    assert m.recall >= 0.98, m.missed_truth_ids
    assert m.precision >= 0.98, m.false_positive_ids
    assert m.median_centroid_error_m <= 0.15
    if containment:
        assert m.containment_rate == 1.0, [o.truth_id for o in m.objects if o.contained is False]
    # Within each polygon's own tolerance (the vertex budget grows it above the task's 0.1 m
    # only when needed) and, on these scenes, never more than the 0.2 m beyond the raw.
    assert m.simplify_excess_m <= 1e-6
    assert m.max_simplify_outward_m <= 0.2 + 1e-6
    assert m.all_valid
    # Conservative DP at 0.05 m on fitted (sub-cell) and face-fitted outlines: measured 16-47 %
    # fewer vertices (it was ~60 % on the 0.2 m cell staircase at 0.1 m).
    assert m.vertex_reduction >= 0.05


@needs_logs
def test_shipped_dock_log_at_the_request_time() -> None:
    e = evaluate_log(DOCK, at_s=60.0)
    _assert_meets_brief(e.metrics)
    # the bays (3.2 m) stay open wider than the 2.4 m hull
    assert e.metrics.min_pocket_width_free_m is not None and e.metrics.min_pocket_width_free_m >= 2.6
    assert e.run.stats.scans_used > 0 and e.run.stats.points_used > 0


@needs_logs
def test_shipped_field_log_at_the_request_time() -> None:
    e = evaluate_log(FIELD, at_s=100.0)
    _assert_meets_brief(e.metrics)
    assert e.metrics.n_truth_considered == 24


@needs_logs
def test_cli_perceive_writes_geojson(tmp_path: Path, capsys) -> None:
    out = tmp_path / "obstacles.geojson"
    assert main(["perceive", str(DOCK), "--at", "20", "-o", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["type"] == "FeatureCollection" and "ENU" in doc["frame"]
    assert doc["features"] and doc["stamp_ns"] > 0
    assert {"id", "n_hits", "first_seen_ns", "last_seen_ns"} <= doc["features"][0]["properties"].keys()
    assert doc["perception"]["stats"]["scans"] > 0
    assert "obstacles at t=20.00 s" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv, message",
    [
        (["perceive", "missing.mcap", "-o", "x.geojson"], "no such file"),
        (["perceive", "{dock}", "--param", "cell_size_m=abc", "-o", "x.geojson"], "cell_size_m"),
        (["perceive", "{dock}", "--param", "nope=1", "-o", "x.geojson"], "NAME=VALUE"),
        (["perceive", "{dock}", "--param", "cell_size_m=-1", "-o", "x.geojson"], "cell_size_m"),
        (["perceive", "{dock}", "--at", "-3", "-o", "x.geojson"], "--at"),
        (["perceive", "{dock}", "--tasks", "nope.json", "-o", "x.geojson"], "nope.json"),
        (["perceive", "{dock}", "-o", "/nonexistent-dir/x.geojson"], "output directory"),
    ],
)
def test_cli_perceive_bad_input_exits_2(argv, message, tmp_path: Path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    log = tmp_path / "robotx2018_dock.mcap"
    log.write_bytes(b"\x89MCAP0\r\n")  # never read: every case fails before replay starts
    (tmp_path / "robotx2018_dock.tasks.json").write_text("{}")
    argv = [a.replace("{dock}", str(log)) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("vvplan perceive: error:") and message in err and "Traceback" not in err


@pytest.mark.parametrize("scene, seed, at_s", [("robotx2018-dock", 11, 60.0), ("robotx2018-field", 12, 100.0)])
def test_fresh_synth_seed_meets_the_brief(scene: str, seed: int, at_s: float, tmp_path: Path) -> None:
    """A seed nobody tuned on, written by `vvplan synth` into tmp_path."""
    log = tmp_path / f"{scene}-{seed}.mcap"
    assert main(["synth", scene, "--seed", str(seed), "-o", str(log), "-q"]) == 0
    e = evaluate_log(log, at_s=at_s)
    _assert_meets_brief(e.metrics)
    if scene == "robotx2018-dock":
        assert e.metrics.min_pocket_width_free_m is not None and e.metrics.min_pocket_width_free_m >= 2.6
        assert _bay_axis_clearance(e.run.snapshots[0].polygons())[0] > 1.5


@pytest.mark.parametrize("seed", [4, 6])
def test_fresh_dock_seed_contains_the_dock(seed: int, tmp_path: Path) -> None:
    """The dock's faces that face away from the vessel (the north bay's back face, the posts'
    north ends: only dock-top returns at 40-80 m) poked 0.32 m (seed 4) and 0.43 m (seed 6) out
    of the perceived dock + 0.2 m before face fitting; the bay kept d_min only on some seeds."""
    log = tmp_path / f"robotx2018-dock-{seed}.mcap"
    assert main(["synth", "robotx2018-dock", "--seed", str(seed), "-o", str(log), "-q"]) == 0
    e = evaluate_log(log, at_s=60.0)
    m = e.metrics
    assert m.containment_rate == 1.0, [(o.truth_id, o.excess_m) for o in m.objects if o.contained is False]
    assert _bay_axis_clearance(e.run.snapshots[0].polygons())[0] > 1.5


@needs_logs
def test_shipped_field_log_keeps_object_ids() -> None:
    """Maps every 2 s: each true object's main detection keeps its id from first sight on."""
    from eval.formats.truth import load_truth
    from eval.job import open_job
    from perception import perceive_scans

    truth = load_truth(FIELD.with_name("robotx2018_field.truth.json"))
    with open_job(FIELD) as job:
        snaps = [job.start_ns + int(t * 1e9)
                 for t in np.arange(2.0, (job.end_ns - job.start_ns) * 1e-9, 2.0)]
        run = perceive_scans(job.posed_scans(), vessel_from_sensor=job.vessel_from_scan,
                             snapshot_ns=snaps)
    first: dict[str, int] = {}
    for om in run.snapshots:
        for t in truth.obstacles:
            hits = [o for o in om.obstacles if o.polygon.intersects(t.polygon.buffer(0.5))]
            if hits:
                main_id = max(hits, key=lambda o: o.polygon.area).id
                assert first.setdefault(t.id, main_id) == main_id, f"{t.id} changed id at {om.stamp_ns}"
    assert len(first) == len(truth.obstacles)


# -- dock accuracy (brief F2): the 3.2 m bays must stay open to within 0.1 m -------------------

DOCK_GOAL = (68.25, -342.5, 1.2740903539558606)  # centre of the SW bay, 1.6 m from each wall


def _bay_axis_clearance(polys, *, back_m: float = 5.0) -> tuple[float, float]:
    """Perceived clearance at the docking goal and its minimum along the bay axis over the last
    back_m metres before the goal (the vessel drives in along the axis)."""
    gx, gy, gh = DOCK_GOAL
    s = np.linspace(0.0, back_m, 51)
    pts = shapely.points(gx - s * np.cos(gh), gy - s * np.sin(gh))
    d = shapely.distance(pts, shapely.union_all(polys))
    return float(d[0]), float(d.min())


@needs_logs
def test_shipped_dock_goal_clearance_and_containment() -> None:
    """At the request time the perceived walls are within [true − 0.2 m, true + 0.1 m]: the true
    footprints are inside the polygons grown by 0.2 m and the goal keeps > d_min = 1.5 m."""
    e = evaluate_log(DOCK, at_s=60.0)
    polys = e.run.snapshots[0].polygons()
    assert e.metrics.containment_rate == 1.0, [o.truth_id for o in e.metrics.objects if o.contained is False]
    goal, axis = _bay_axis_clearance(polys)
    # Measured 1.580 m at the goal and 1.506 m along the axis, at the bay's mouth (true 1.6 m;
    # 1.477 m before face fitting, 1.35 m before edge fitting).
    assert goal > 1.45 and axis > 1.45
    raw_goal, _ = _bay_axis_clearance([o.raw_polygon for o in e.run.snapshots[0].obstacles])
    assert raw_goal >= goal - 1e-9  # the simplified outline contains the raw one


@needs_logs
def test_shipped_dock_goal_clearance_exceeds_d_min() -> None:
    """The paper's d_min = 1.5 m holds at the docking goal on the perceived map (1.477 m before
    face fitting: the outermost wall returns lay 0.05-0.07 m inside the bay, GNSS position noise
    and heading error × 30-65 m range in about equal parts)."""
    e = evaluate_log(DOCK, at_s=60.0)
    goal, _ = _bay_axis_clearance(e.run.snapshots[0].polygons())
    assert goal > 1.5
