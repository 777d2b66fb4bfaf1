"""eval.formats.recording: write a recording, read the .rrd back with rerun's RrdReader + pyarrow and
check entity paths, timelines, row values and the blueprint stored in the file."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
import shapely
from rerun.chunk import RrdReader

from eval.formats.recording import (
    BAG_TIME,
    LIDAR_PALETTE,
    NORTH_UP,
    PLANNER_ITERATION,
    Extent,
    Recording,
    RecordingOptions,
    lidar_entity_name,
    polygon_rings,
    voxel_thin,
)
from planner.types import IterationEvent, RoadmapSnapshot

T0 = 1_700_000_000_000_000_000
S = 1_000_000_000  # ns per second


@pytest.fixture(autouse=True)
def _strict_rerun():
    rr.set_strict_mode(True)
    yield
    rr.set_strict_mode(False)


def _tables(path: Path) -> tuple[dict[str, pa.Table], dict[str, set[str]], RrdReader]:
    rd = RrdReader(str(path))
    chunks: dict[str, list[pa.Table]] = {}
    timelines: dict[str, set[str]] = {}
    for ch in rd.stream():
        chunks.setdefault(ch.entity_path, []).append(pa.Table.from_batches([ch.to_record_batch()]))
        timelines.setdefault(ch.entity_path, set()).update(ch.timeline_names)
    tables = {k: pa.concat_tables(v, promote_options="permissive") for k, v in chunks.items()}
    return tables, timelines, rd


def _blueprint(rd: RrdReader) -> dict[str, dict[str, Any]]:
    """Blueprint entity -> {column: last value} of the (single) blueprint in the file."""
    (store,) = rd.blueprints()
    out: dict[str, dict[str, Any]] = {}
    for ch in rd.stream(store=store):
        t = pa.Table.from_batches([ch.to_record_batch()])
        row = out.setdefault(ch.entity_path, {})
        for c in t.column_names:
            if ":" in c:
                row[c] = t[c].to_pylist()[-1]
    return out


def _views(bp: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """display name -> {origin, class, query, bounds, ranges} of every view."""
    views: dict[str, dict[str, Any]] = {}
    for ent, row in bp.items():
        if ent.count("/") == 2 and ent.startswith("/view/") and "ViewBlueprint:display_name" in row:
            sub = {k: v for k, v in bp.items() if k.startswith(ent + "/")}

            def get(part: str, col: str, sub: dict = sub, ent: str = ent) -> Any:
                return sub.get(f"{ent}/{part}", {}).get(col)

            views[row["ViewBlueprint:display_name"][0]] = {
                "origin": row["ViewBlueprint:space_origin"][0],
                "class": row["ViewBlueprint:class_identifier"][0],
                "query": get("ViewContents", "ViewContents:query"),
                "bounds": get("VisualBounds2D", "VisualBounds2D:range"),
                "ranges": get("VisibleTimeRanges", "VisibleTimeRanges:ranges"),
                "eye": sub.get(f"{ent}/EyeControls3D"),
            }
    return views


def _ns(table: pa.Table) -> list[int | None]:
    return table[BAG_TIME].cast(pa.int64()).to_pylist()


def _snapshot(i: int) -> RoadmapSnapshot:
    objs = [shapely.Point(10.0 * k, 0.0).buffer(0.5) for k in range(i)]
    return RoadmapSnapshot(
        iteration=i,
        t_s=0.01 * i,  # the untimed re-run's clock: NOT what bag_time uses
        safety_bounds=tuple(o.buffer(5.0) for o in objs),
        min_bounds=tuple(o.buffer(1.5) for o in objs),
        node_xy=np.column_stack([np.arange(4 * i, dtype=float), np.ones(4 * i)]),
        edge_strips=tuple(np.array([[0.0, 0.0], [1.0, k]]) for k in range(3 * i)),
        voronoi_strips=(np.array([[0.0, 0.0], [0.5, 0.5], [1.0, 0.0]]),),
        best_path_xy=None if i == 1 else np.array([[0.0, 0.0], [5.0, 1.0], [9.0, 0.0]]),
        cost=None if i == 1 else 20.0 - i,
    )


def _line(a: tuple[float, float], b: tuple[float, float], n: int = 5) -> np.ndarray:
    xy = np.linspace(a, b, n)
    return np.column_stack([xy, np.zeros(n)])


def test_helpers() -> None:
    assert lidar_entity_name("/lidar/front/points") == "front"
    assert lidar_entity_name("/wamv/sensors/lidars/lidar_wamv_sensor/points") == (
        "wamv_sensors_lidars_lidar_wamv_sensor"
    )
    holed = shapely.Polygon([(0, 0), (4, 0), (4, 4), (0, 4)], [[(1, 1), (2, 1), (2, 2), (1, 2)]])
    rings = polygon_rings([holed, shapely.MultiPolygon([shapely.box(10, 10, 11, 11)] * 1), None])
    assert len(rings) == 3 and all(np.allclose(r[0], r[-1]) for r in rings)
    pts = np.array([[0.01, 0.01, 0.0], [0.02, 0.02, 0.0], [1.0, 1.0, 1.0], [5, 5, 5]], np.float32)
    thin = voxel_thin(pts, voxel_m=0.2, max_points=10)
    assert len(thin) == 3 and np.array_equal(thin[0], pts[0])
    assert (
        len(
            voxel_thin(
                np.random.default_rng(0).random((1000, 4)) * 100, voxel_m=0.0, max_points=100
            )
        )
        <= 100
    )
    assert voxel_thin(np.zeros((0, 4)), voxel_m=0.2, max_points=5).shape == (0, 3)
    ext = Extent()
    assert ext.bounds() is None
    ext.add([[0.0, 1.0], [np.nan, 5.0], [4.0, -2.0]])
    assert ext.bounds(pad_m=1.0) == (-1.0, -3.0, 5.0, 2.0)


def _write(path: Path) -> Recording:
    """A recording with every kind of row: two lidars, poses, truth, maps, a one-leg request
    and a two-leg waypoint request."""
    opts = RecordingOptions(lidar_every_n=2, lidar_max_points=50, pose_period_s=0.1)
    rec = Recording(path, recording_id="test-rec", options=opts, request_names=["dock", "field"])
    rng = np.random.default_rng(1)
    logged = [
        rec.log_lidar(T0 + k * S // 10, "/lidar/front/points", rng.random((500, 3)) * 20)
        for k in range(6)
    ]
    assert logged == [True, False, True, False, True, False]
    assert rec.log_lidar(T0, "/lidar/rear/points", rng.random((100, 3)) * 20)
    k = np.arange(5)
    assert (
        rec.log_vessel_track(
            T0 + k * S // 10, x=k, y=0.5 * k, yaw_rad=0.1 * k, roll_rad=np.full(5, 0.01)
        )
        == 5
    )
    assert rec.log_vessel_track(np.zeros(0), x=[], y=[], yaw_rad=[]) == 0
    rec.log_vessel_static(trail_xy=np.column_stack([np.arange(10.0), np.zeros(10)]))
    rec.log_truth(
        [shapely.box(0, 0, 1, 1), shapely.box(5, 5, 6, 7)], labels=["a", "b"], heights_m=[0.4, 1.0]
    )
    rec.log_obstacle_map(T0 + S // 2, [shapely.box(0, 0, 1, 1)], [7])
    rec.log_obstacle_map(
        T0 + 9 * S // 10, [shapely.box(0, 0, 1, 1), shapely.box(3, 3, 4, 4)], [7, 8]
    )

    # one-leg request at 0.9 s: 3 iterations finishing 0.1 / 0.2 / 0.3 s into planning
    dock = rec.begin_request(
        "dock",
        stamp_ns=T0 + 9 * S // 10,
        chain=[(1.0, 2.0, 0.5), (20.0, 0.0, 0.0)],
        obstacles=[shapely.box(0, 0, 1, 1)],
    )
    obs = dock.leg(None)
    for i in (1, 2, 3):
        obs.on_iteration(IterationEvent(i, 0.1 * i, None if i == 1 else 20.0 - i, i, 4 * i, 3 * i))
    for i in (1, 2, 3):
        obs.on_snapshot(_snapshot(i))
    obs.finish(poses=_line((1, 2), (20, 0)), cost=17.0, total_s=0.35)
    dock.finish(poses=_line((1, 2), (20, 0)))

    # a waypoint request at 2 s: start -> w1 -> goal, two legs of one iteration each
    field = rec.begin_request(
        "field",
        stamp_ns=T0 + 2 * S,
        chain=[(0.0, 0.0, 0.0), (10.0, 0.0, 0.0), (10.0, 10.0, 1.57)],
        obstacles=[shapely.box(4, 4, 5, 5)],
    )
    leg1 = field.leg(1)
    leg1.on_iteration(IterationEvent(1, 0.05, 5.0, 1, 2, 1))
    leg1.on_snapshot(_snapshot(1))
    leg1.finish(poses=_line((0, 0), (10, 0)), cost=5.0, total_s=0.1)
    leg2 = field.leg(2)
    leg2.on_iteration(IterationEvent(1, 0.02, 6.0, 1, 2, 1))
    leg2.on_snapshot(_snapshot(1))
    leg2.finish(poses=_line((10, 0), (10, 10)), cost=6.0, total_s=0.05)
    field.finish(poses=np.vstack([_line((0, 0), (10, 0)), _line((10, 0), (10, 10))[1:]]))
    return rec


def test_recording_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "rec.rrd"
    with _write(path):
        pass
    tables, timelines, rd = _tables(path)
    assert rd.recordings()[0].recording_id == "test-rec"
    assert rd.recordings()[0].application_id == "vvplan"
    # rerun's own log_time / log_tick timelines are off
    assert all(tl <= {BAG_TIME, PLANNER_ITERATION} for tl in timelines.values())

    # north up: /map and /plans mirror y for display; the data stay ENU
    for root in ("/map", "/plans"):
        assert timelines[root] == set()
        m = np.array(tables[root]["Transform3D:mat3x3"].to_pylist()[0]).reshape(3, 3)
        assert np.array_equal(m, np.array(NORTH_UP)) and np.linalg.det(m) == -1

    # lidar: one colour per sensor; 3 + 1 logged scans, each thinned to <= 50 points
    lid = tables["/world/lidar/front"]
    assert lid.num_rows == 3 and timelines["/world/lidar/front"] == {BAG_TIME}
    assert all(0 < len(lid["Points3D:positions"][k]) <= 50 for k in range(3))
    front = lid["Points3D:colors"].to_pylist()[0]
    rear = tables["/world/lidar/rear"]["Points3D:colors"].to_pylist()[0]
    assert front != rear
    assert front[0] >> 8 == int.from_bytes(bytes(LIDAR_PALETTE[0]), "big")
    assert lid["Points3D:radii"].to_pylist()[0][0] < 0  # ui points: visible at any zoom

    # vessel: 5 poses on bag_time in both roots; on planner_iteration the request start poses
    stamps = [T0 + k * S // 10 for k in range(5)]
    for root in ("/world/vessel", "/map/vessel"):
        tab = tables[root]
        assert timelines[root] == {BAG_TIME, PLANNER_ITERATION}
        on_bag = [i for i, t in enumerate(_ns(tab)) if t is not None]
        assert [_ns(tab)[i] for i in on_bag] == stamps
        tr = np.array([tab["Transform3D:translation"].to_pylist()[i] for i in on_bag]).reshape(
            -1, 3
        )
        assert np.allclose(tr[:, 0], np.arange(5)) and np.allclose(tr[:, 1], 0.5 * np.arange(5))
        its = tab[PLANNER_ITERATION].to_pylist()
        starts = {
            its[i]: tab["Transform3D:translation"].to_pylist()[i] for i in range(tab.num_rows)
        }
        assert np.allclose(starts[0], [[1.0, 2.0, 0.0]])  # dock's start, not the world origin
        assert np.allclose(starts[5], [[0.0, 0.0, 0.0]])  # field starts after dock's 0..4
    wv = tables["/world/vessel"]
    q = np.array(
        [wv["Transform3D:quaternion"].to_pylist()[i] for i, t in enumerate(_ns(wv)) if t]
    ).reshape(-1, 4)
    assert np.allclose(q[:, 2], np.sin(0.05 * np.arange(5)), atol=1e-4)  # yaw about z
    for ent in ("/map/vessel/hull", "/map/vessel/heading", "/world/vessel/hull"):
        assert timelines[ent] == set(), ent
    assert tables["/map/vessel/heading"]["Arrows2D:labels"].to_pylist()[0] == ["vessel"]

    # truth named and static; perceived ids kept as labels but not drawn over the names
    assert timelines["/map/trail"] == set() and timelines["/map/truth"] == set()
    assert tables["/map/truth"]["LineStrips2D:labels"].to_pylist()[0] == ["a", "b"]
    om = tables["/map/obstacles"]
    assert om.num_rows == 2 and len(om["LineStrips2D:strips"][1]) == 2
    assert om["LineStrips2D:labels"][1].as_py() == ["7", "8"]
    assert om["LineStrips2D:show_labels"].to_pylist() == [[False], [False]]
    objects = tables["/metrics/perception/objects"]["Scalars:scalars"].to_pylist()
    assert [v[0] for v in objects] == [1.0, 2.0]

    # draw order: the path on top of the roadmap, edges under nodes under V'
    def z(ent: str, arch: str = "LineStrips2D") -> float:
        return tables[ent][f"{arch}:draw_order"].to_pylist()[0][0]

    assert (
        z("/plans/dock/safety_bounds")
        < z("/plans/dock/edges")
        < z("/plans/dock/nodes", "Points2D")
        < z("/plans/dock/voronoi")
        < z("/plans/dock/best_path")
        < z("/plans/dock/path")
    )
    assert tables["/plans/dock/edges"]["LineStrips2D:colors"].to_pylist()[0][0] & 0xFF < 128

    # dock on planner_iteration 0..4 and on bag_time at 0.9 s + the timed run's t_s
    for leaf in ("safety_bounds", "min_bounds", "nodes", "edges", "voronoi"):
        ent = f"/plans/dock/{leaf}"
        assert timelines[ent] == {BAG_TIME, PLANNER_ITERATION}, ent
        assert tables[ent][PLANNER_ITERATION].to_pylist() == [1, 2, 3], ent
        assert _ns(tables[ent]) == [T0 + 9 * S // 10 + i * S // 10 for i in (1, 2, 3)], ent
    assert tables["/plans/dock/best_path"].num_rows == 2  # no best path at iteration 1
    sb = tables["/plans/dock/safety_bounds"]["LineStrips2D:strips"].to_pylist()
    assert [len(x) for x in sb] == [1, 2, 3]
    nodes = tables["/plans/dock/nodes"]["Points2D:positions"].to_pylist()
    assert [len(x) for x in nodes] == [4, 8, 12]
    assert tables["/plans/dock/obstacles"][PLANNER_ITERATION].to_pylist() == [0]
    assert tables["/plans/dock/path"][PLANNER_ITERATION].to_pylist() == [4]
    assert _ns(tables["/plans/dock/path"]) == [T0 + 9 * S // 10 + 35 * S // 100]
    assert tables["/plans/dock/goal"]["Arrows2D:labels"].to_pylist() == [["goal"]]
    mp = tables["/map/plans/dock/path"]
    assert _ns(mp) == [T0 + 125 * S // 100] and mp[PLANNER_ITERATION].to_pylist() == [4]
    costs = tables["/metrics/dock/cost"]
    assert [v[0] for v in costs["Scalars:scalars"].to_pylist() if v] == [18.0, 17.0]
    assert [i for i in costs[PLANNER_ITERATION].to_pylist() if i is not None] == [2, 3]
    assert [t for t in _ns(costs) if t] == [
        T0 + 9 * S // 10 + 2 * S // 10,
        T0 + 9 * S // 10 + 3 * S // 10,
    ]
    # styled as a named line with points (a leg with one improvement is still visible)
    style = [
        r
        for r, i in zip(costs.to_pylist(), costs[PLANNER_ITERATION].to_pylist(), strict=True)
        if i is None
    ]
    assert style[0]["SeriesLines:names"] == ["best cost (m)"] and style[0]["SeriesPoints:names"]
    # elapsed time stays off bag_time (there it is the x axis) and off the cost's axis
    assert tables["/metrics/dock/t_ms"][PLANNER_ITERATION].to_pylist() == [1, 2, 3]
    assert timelines["/metrics/dock/t_ms"] == {PLANNER_ITERATION}
    assert [v[0] for v in tables["/metrics/dock/t_ms"]["Scalars:scalars"].to_pylist()] == (
        pytest.approx([100.0, 200.0, 300.0])
    )

    # field: base 5, leg 1 at 6, leg 2 at 7 (after leg 1), final at 8; bag_time 2 s + ...
    assert tables["/plans/field/obstacles"][PLANNER_ITERATION].to_pylist() == [5]
    assert tables["/plans/field/leg_01/nodes"][PLANNER_ITERATION].to_pylist() == [6]
    assert _ns(tables["/plans/field/leg_01/nodes"]) == [T0 + 2 * S + 5 * S // 100]
    assert tables["/plans/field/leg_02/nodes"][PLANNER_ITERATION].to_pylist() == [7]
    assert _ns(tables["/plans/field/leg_02/nodes"]) == [T0 + 2 * S + 12 * S // 100]
    # leg 1's roadmap is cleared (recursively) when leg 2 starts; its path stays
    clear = tables["/plans/field/leg_01"]
    assert clear["Clear:is_recursive"].to_pylist() == [[True]]
    assert clear[PLANNER_ITERATION].to_pylist() == [7]
    assert "/plans/field/leg_02" not in tables
    assert tables["/plans/field/path/leg_01"][PLANNER_ITERATION].to_pylist() == [6]
    assert tables["/plans/field/path/leg_02"][PLANNER_ITERATION].to_pylist() == [7]
    assert _ns(tables["/plans/field/path/leg_02"]) == [T0 + 2 * S + 15 * S // 100]
    assert "/plans/field/path" not in tables  # one entity per leg instead
    c1 = tables["/plans/field/path/leg_01"]["LineStrips2D:colors"].to_pylist()
    c2 = tables["/plans/field/path/leg_02"]["LineStrips2D:colors"].to_pylist()
    assert c1 != c2  # neighbouring legs are told apart
    # waypoints numbered; the goal is the last waypoint
    assert tables["/plans/field/waypoints"]["Arrows2D:labels"].to_pylist() == [["1"]]
    assert tables["/plans/field/goal"]["Arrows2D:labels"].to_pylist() == [["2 (goal)"]]
    assert tables["/map/plans/field/waypoints"]["Arrows2D:labels"].to_pylist() == [["1"]]
    assert tables["/map/plans/field/path"].num_rows == 1
    # per-leg metrics: a series per leg, and per-leg bars (not one anytime curve)
    for leg, it in ((1, 6), (2, 7)):
        tab = tables[f"/metrics/field/leg_{leg:02d}/cost"]
        assert [i for i in tab[PLANNER_ITERATION].to_pylist() if i is not None] == [it]
        assert [r["SeriesLines:names"] for r in tab.to_pylist() if r["SeriesLines:names"]] == [
            [f"leg {leg}"]
        ]
    assert "/metrics/field/cost" not in tables
    # the bars fill in leg by leg, as each leg finishes
    bars = tables["/metrics/field/legs/cost_m"]
    assert [v[0]["buffer"] for v in bars["BarChart:values"].to_pylist()] == [[5.0], [5.0, 6.0]]
    assert bars["BarChart:abscissa"].to_pylist()[-1][0]["buffer"] == [0.5, 1.5]
    ms = tables["/metrics/field/legs/time_ms"]["BarChart:values"].to_pylist()[-1][0]["buffer"]
    assert ms == pytest.approx([100.0, 50.0])
    assert bars[PLANNER_ITERATION].to_pylist() == [6, 7]
    assert _ns(bars) == [T0 + 2 * S + S // 10, T0 + 2 * S + 15 * S // 100]


def test_blueprint_in_the_file(tmp_path: Path) -> None:
    path = tmp_path / "rec.rrd"
    with _write(path) as rec:
        layout = rec.blueprint_layout()
    _, _, rd = _tables(path)
    bp = _blueprint(rd)
    # opens on bag_time, following (= at the end: the final map and plans), time panel collapsed
    tp = bp["/time_panel"]
    assert tp["TimePanelBlueprint:timeline"] == ["bag_time"]
    assert tp["TimePanelBlueprint:play_state"] == [3]  # PlayState.Following
    views = _views(bp)
    assert set(views) == {
        "map",
        "planner: dock",
        "planner: field",
        "3D (lidar of the last 3 s)",
        "dock: best cost (m) vs planning time",
        "field: best cost per leg (m) vs planning time",
        "field: cost per leg (m)",
        "field: planning time per leg (ms)",
        "perceived objects",
    }
    # 2-D views at the root so the /map and /plans mirrors apply; bounds mirrored (north up)
    m = views["map"]
    assert m["origin"] == "/" and m["query"] == ["/map/**"] and m["class"] == "2D"
    xmin, ymin, xmax, ymax = layout.map_bounds
    assert ymin < 0 < ymax  # the trail, truth and plans: y from 0 (trail) to 10 (field goal)
    assert m["bounds"][0]["x_range"] == pytest.approx([xmin, xmax])
    assert m["bounds"][0]["y_range"] == pytest.approx([-ymax, -ymin])
    f = views["planner: field"]
    assert f["origin"] == "/" and f["query"] == ["/plans/field/**"]
    fb = next(r for r in layout.requests if r.name == "field")
    assert fb.legs == 2 and fb.planning_s == pytest.approx(0.15) and fb.stamp_ns == T0 + 2 * S
    assert f["bounds"][0]["y_range"] == pytest.approx([-fb.bounds[3], -fb.bounds[1]])
    # plots: cost only (time is the x axis), per-leg series and bars for the waypoint request
    assert views["dock: best cost (m) vs planning time"]["query"] == ["/metrics/dock/cost"]
    assert views["field: best cost per leg (m) vs planning time"]["query"] == [
        "/metrics/field/leg_01/cost",
        "/metrics/field/leg_02/cost",
    ]
    assert views["field: cost per leg (m)"]["class"] == "BarChart"
    assert views["field: cost per leg (m)"]["origin"] == "/metrics/field/legs/cost_m"
    # 3-D: lidar of the last 3 s, camera following the vessel
    v3 = views["3D (lidar of the last 3 s)"]
    assert v3["origin"] == "/world"
    assert v3["ranges"] == [{"timeline": "bag_time", "range": {"start": -3 * S, "end": 0}}]
    assert v3["eye"]["EyeControls3D:tracking_entity"] == ["/world/vessel"]
    assert v3["eye"]["EyeControls3D:look_target"][0][:2] == pytest.approx([4.0, 2.0])


def test_legacy_observer_api(tmp_path: Path) -> None:
    """planner_observer / log_planner_input / log_final_plan (no request context) still log a
    run on planner_iteration."""
    path = tmp_path / "legacy.rrd"
    with Recording(path, recording_id="legacy") as rec:
        obs = rec.planner_observer("r", leg=1, iteration_offset=3)
        rec.log_planner_input("r", [shapely.box(0, 0, 1, 1)], iteration=3)
        obs.on_iteration(IterationEvent(1, 0.01, 9.0, 1, 2, 1))
        obs.on_snapshot(_snapshot(1))
        rec.log_final_plan(
            "r",
            poses=np.array([[0, 0, 0], [1, 0, 0.0]]),
            start=(0, 0, 0),
            goal=(1, 0, 0),
            iteration=obs.last_iteration + 1,
            stamp_ns=T0,
        )
    tables, timelines, _ = _tables(path)
    assert obs.last_iteration == 4
    assert tables["/plans/r/leg_01/nodes"][PLANNER_ITERATION].to_pylist() == [4]
    assert timelines["/plans/r/leg_01/nodes"] == {PLANNER_ITERATION}
    assert [i for i in tables["/metrics/r/leg_01/cost"][PLANNER_ITERATION].to_pylist() if i] == [4]
    assert tables["/plans/r/path"][PLANNER_ITERATION].to_pylist() == [5]
    assert _ns(tables["/map/plans/r/path"]) == [T0]


def test_memory_recording_and_strict_mode() -> None:
    rec = Recording(None, recording_id="mem")
    try:
        rec.log_obstacle_map(1_000_000_000, [], [])
        with pytest.raises(ValueError):  # strict mode turns bad data into an error
            rec.rec.log("/bad", rr.Points3D(np.zeros((5, 2))))
        data = rec.memory_bytes()
    finally:
        rec.close()
    assert data[:4] == b"RRF2" and len(data) > 100


def test_request_needs_a_start_and_a_goal() -> None:
    rec = Recording(None, recording_id="bad")
    try:
        with pytest.raises(ValueError, match="start and a goal"):
            rec.begin_request("x", stamp_ns=None, chain=[(0.0, 0.0, 0.0)])
    finally:
        rec.close()


def test_replanned_requests_get_their_plots(tmp_path: Path) -> None:
    """Requests replanned along the log (eval.replan.log_replans) get a view per figure:
    cost, planning time and Fréchet distance on separate axes."""
    path = tmp_path / "replan.rrd"
    with Recording(path, recording_id="replan") as rec:
        rec.note_replans("dock")
        rec.note_replans("dock")  # once per request
    _, _, rd = _tables(path)
    views = _views(_blueprint(rd))
    replan = {k: v["query"] for k, v in views.items() if k.startswith("replans: ")}
    assert replan == {
        "replans: dock cost (m)": ["/metrics/replan/dock/cost_m"],
        "replans: dock planning time (ms)": ["/metrics/replan/dock/total_ms"],
        "replans: dock Fréchet to the previous plan (m)": ["/metrics/replan/dock/frechet_prev_m"],
    }
