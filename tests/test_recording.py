"""eval.recording: write a recording, read the .rrd back with rerun's RrdReader + pyarrow and
check entity paths, timelines and row counts."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import shapely

from eval.recording import (
    BAG_TIME,
    PLANNER_ITERATION,
    Recording,
    RecordingOptions,
    lidar_entity_name,
    polygon_rings,
    voxel_thin,
)
from planner.types import IterationEvent, RoadmapSnapshot

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402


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


def _snapshot(i: int) -> RoadmapSnapshot:
    objs = [shapely.Point(10.0 * k, 0.0).buffer(0.5) for k in range(i)]
    return RoadmapSnapshot(
        iteration=i,
        t_s=0.01 * i,
        safety_bounds=tuple(o.buffer(5.0) for o in objs),
        min_bounds=tuple(o.buffer(1.5) for o in objs),
        node_xy=np.column_stack([np.arange(4 * i, dtype=float), np.ones(4 * i)]),
        edge_strips=tuple(np.array([[0.0, 0.0], [1.0, k]]) for k in range(3 * i)),
        voronoi_strips=(np.array([[0.0, 0.0], [0.5, 0.5], [1.0, 0.0]]),),
        best_path_xy=None if i == 1 else np.array([[0.0, 0.0], [5.0, 1.0], [9.0, 0.0]]),
        cost=None if i == 1 else 20.0 - i,
    )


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


def test_recording_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "rec.rrd"
    t0 = 1_700_000_000_000_000_000
    opts = RecordingOptions(lidar_every_n=2, lidar_max_points=50, pose_period_s=0.1)
    with Recording(
        path, recording_id="test-rec", options=opts, request_names=["dock", "field"]
    ) as rec:
        rng = np.random.default_rng(1)
        logged = [
            rec.log_lidar(t0 + k * 100_000_000, "/lidar/front/points", rng.random((500, 3)) * 20)
            for k in range(6)
        ]
        assert logged == [True, False, True, False, True, False]
        k = np.arange(5)
        assert (
            rec.log_vessel_track(
                t0 + k * 100_000_000, x=k, y=0.5 * k, yaw_rad=0.1 * k, roll_rad=np.full(5, 0.01)
            )
            == 5
        )
        assert rec.log_vessel_track(np.zeros(0), x=[], y=[], yaw_rad=[]) == 0
        rec.log_vessel_static(trail_xy=np.column_stack([np.arange(10.0), np.zeros(10)]))
        rec.log_truth(
            [shapely.box(0, 0, 1, 1), shapely.box(5, 5, 6, 7)],
            labels=["a", "b"],
            heights_m=[0.4, 1.0],
        )
        rec.log_obstacle_map(t0 + 500_000_000, [shapely.box(0, 0, 1, 1)], [7])
        rec.log_obstacle_map(
            t0 + 900_000_000, [shapely.box(0, 0, 1, 1), shapely.box(3, 3, 4, 4)], [7, 8]
        )
        obs = rec.planner_observer("dock")
        rec.log_planner_input("dock", [shapely.box(0, 0, 1, 1)])
        for i in (1, 2, 3):
            obs.on_snapshot(_snapshot(i))
            obs.on_iteration(
                IterationEvent(i, 0.01 * i, None if i == 1 else 20.0 - i, i, 4 * i, 3 * i)
            )
        rec.log_final_plan(
            "dock",
            poses=np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0.0]]),
            start=(0, 0, 0),
            goal=(2, 0, 0),
            iteration=obs.last_iteration + 1,
            stamp_ns=t0 + 900_000_000,
        )
        # a second request with two legs continuing on the same timeline
        leg1 = rec.planner_observer("field", leg=1)
        leg1.on_iteration(IterationEvent(1, 0.001, 5.0, 1, 2, 1))
        leg2 = rec.planner_observer("field", leg=2, iteration_offset=leg1.last_iteration)
        leg2.on_snapshot(_snapshot(1))
        leg2.on_iteration(IterationEvent(1, 0.002, 6.0, 1, 2, 1))
        assert leg2.last_iteration == 2

    tables, timelines, rd = _tables(path)
    assert rd.recordings()[0].recording_id == "test-rec"
    assert rd.recordings()[0].application_id == "vvplan"
    assert len(rd.blueprints()) >= 1

    # lidar: 3 logged scans, each thinned to <= 50 points, on bag_time only
    lid = tables["/world/lidar/front"]
    assert lid.num_rows == 3 and timelines["/world/lidar/front"] == {BAG_TIME}
    for k in range(3):
        assert 0 < len(lid["Points3D:positions"][k]) <= 50
    stamps = tables["/world/vessel"][BAG_TIME].cast(pa.int64()).to_pylist()
    assert stamps == [t0 + k * 100_000_000 for k in range(5)]
    tr = np.array(tables["/world/vessel"]["Transform3D:translation"].to_pylist()).reshape(-1, 3)
    assert np.allclose(tr[:, 0], np.arange(5)) and np.allclose(tr[:, 1], 0.5 * np.arange(5))
    q = np.array(tables["/world/vessel"]["Transform3D:quaternion"].to_pylist()).reshape(-1, 4)
    assert np.allclose(q[:, 2], np.sin(0.05 * np.arange(5)), atol=1e-4)  # yaw about z
    arrows = [
        r for r in tables["/map/vessel"][BAG_TIME].cast(pa.int64()).to_pylist() if r is not None
    ]
    assert arrows == stamps
    # static geometry has no timeline
    assert timelines["/map/trail"] == set() and timelines["/map/truth"] == set()
    assert len(tables["/map/truth"]["LineStrips2D:strips"][0]) == 2
    # perceived map: two rows, the second with two polygons and their id labels
    om = tables["/map/obstacles"]
    assert om.num_rows == 2 and len(om["LineStrips2D:strips"][1]) == 2
    assert om["LineStrips2D:labels"][1].as_py() == ["7", "8"]
    assert [v[0] for v in tables["/metrics/perception/objects"]["Scalars:scalars"].to_pylist()] == [
        1.0,
        2.0,
    ]

    # planner progression on planner_iteration only
    for leaf in ("safety_bounds", "min_bounds", "nodes", "edges", "voronoi"):
        ent = f"/plans/dock/{leaf}"
        assert tables[ent].num_rows == 3, ent
        assert timelines[ent] == {PLANNER_ITERATION}, ent
    assert tables["/plans/dock/best_path"].num_rows == 2  # no best path at iteration 1
    assert [
        len(x) for x in tables["/plans/dock/safety_bounds"]["LineStrips2D:strips"].to_pylist()
    ] == [1, 2, 3]
    assert [len(x) for x in tables["/plans/dock/nodes"]["Points2D:positions"].to_pylist()] == [
        4,
        8,
        12,
    ]
    assert tables["/plans/dock/path"].num_rows == 1
    assert tables["/map/plans/dock/path"].num_rows == 1
    assert timelines["/map/plans/dock/path"] == {BAG_TIME}
    costs = [v[0] for v in tables["/metrics/dock/cost"]["Scalars:scalars"].to_pylist()]
    assert costs == [18.0, 17.0]
    its = tables["/metrics/dock/t_ms"][PLANNER_ITERATION].to_pylist()
    assert its == [1, 2, 3]
    assert tables["/plans/field/leg_02/nodes"][PLANNER_ITERATION].to_pylist() == [2]
    assert tables["/metrics/field/cost"][PLANNER_ITERATION].to_pylist() == [1, 2]
    # rerun's own log_time / log_tick timelines are off
    assert all(tl <= {BAG_TIME, PLANNER_ITERATION} for tl in timelines.values())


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
