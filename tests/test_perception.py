"""Unit tests of perception/: filters, evidence grid, segmentation, polygons, ids, perceive_scans.

Scenes are simulated here with the synthesizer's lidar simulator (eval/synth/lidar.py: 16-beam
lidars ray cast against the objects, the vessel's hull and the water, with near-field spray); no
shipped log is used.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon

from eval.judges.perception_eval import evaluate_map
from eval.synth.lidar import DEFAULT_MOUNTS, BeamPattern, Clutter, LidarMount, LidarSimulator
from eval.synth.scenes import Box, Cylinder, SceneObject
from eval.synth.vessel import rpy_matrix
from perception import ObstacleMap, ObstacleMapper, PerceptionParams, PosedScan, perceive_scans
from perception.grid import EvidenceGrid
from perception.segment import Segment, cells_polygon, complete_occlusion, simplify
from replay.types import LidarScan

S = 1_000_000_000
# Four 360 deg lidars 1.6 m up at the hull's ends and sides, facing outwards (like Minion).
MOUNTS = (
    LidarMount("front", (2.0, 0.0, 1.6), (0.0, 0.0, 0.0), 0.0),
    LidarMount("left", (0.0, 1.0, 1.6), (0.0, 0.0, np.pi / 2), 0.0),
    LidarMount("right", (0.0, -1.0, 1.6), (0.0, 0.0, -np.pi / 2), 0.0),
    LidarMount("rear", (-2.0, 0.0, 1.6), (0.0, 0.0, np.pi), 0.0),
)
EXT = {m.frame_id: m.vessel_from_sensor() for m in MOUNTS}
PATTERN = BeamPattern(hfov_deg=360.0, az_step_deg=0.5, max_range_m=100.0)
SPRAY = Clutter(spray_fraction=0.036)  # ~55 spray returns per scan (the default 0.002: ~3)
CYLS = (
    Cylinder(-8.0, 4.0, 0.13, 0.0, 0.9),  # can
    Cylinder(-2.0, -5.0, 0.215, 0.0, 0.3),
    Cylinder(3.0, 6.0, 0.345, 0.0, 0.45),
    Cylinder(8.0, -4.5, 0.495, 0.0, 0.6),
    Cylinder(14.0, 7.0, 0.75, 0.0, 1.5),  # light buoy
)
DOCK_X0, DOCK_Y0 = 22.0, -12.0


def _pose(x: float, y: float, yaw_rad: float, *, roll_rad: float = 0.0,
          pitch_rad: float = 0.0) -> np.ndarray:
    """4x4 world_from_vessel at the waterline (ZYX: yaw, pitch, roll)."""
    m = np.eye(4)
    m[:3, :3] = rpy_matrix(roll_rad, pitch_rad, yaw_rad)
    m[:3, 3] = (x, y, 0.0)
    return m


def _h_dock(x0: float, y0: float, *, block_m: float = 2.0, bay_m: float = 3.2,
            height_m: float = 0.4) -> tuple[Box, ...]:
    """An H-shaped dock of blocks: a spine along x with three arms along +y and -y, bays of
    bay_m between arms. Lower-left corner of the spine at (x0, y0)."""

    def block(xmin: float, ymin: float, xmax: float, ymax: float) -> Box:
        return Box((xmin + xmax) / 2, (ymin + ymax) / 2, 0.0, xmax - xmin, ymax - ymin, 0.0,
                   height_m)

    arm_x = [x0, x0 + block_m + bay_m, x0 + 2 * (block_m + bay_m)]
    boxes = [block(x0, y0, arm_x[-1] + block_m, y0 + block_m)]
    for ax in arm_x:
        boxes.append(block(ax, y0 + block_m, ax + block_m, y0 + 3 * block_m))
        boxes.append(block(ax, y0 - 2 * block_m, ax + block_m, y0))
    return tuple(boxes)


OBJECTS = tuple(SceneObject(f"c{i}", "buoy", (c,), 0.6) for i, c in enumerate(CYLS)) + (
    SceneObject("dock", "dock", _h_dock(DOCK_X0, DOCK_Y0), 0.5),  # bays 3.2 m between 2 m arms
)


@dataclass(frozen=True)
class _Truth:
    id: str
    kind: str
    polygon: Polygon


TRUTH = [_Truth(o.id, o.kind, o.footprint()) for o in OBJECTS]


def _track(n: int) -> list[tuple[float, float, float]]:
    """East along y = 0 from x = -15, then a left turn north of the dock's west side."""
    out = []
    for k in range(n):
        s = 0.6 * k
        if s <= 30:
            out.append((-15.0 + s, 0.0, 0.0))
        else:
            a = (s - 30) / 6.0
            out.append((15.0 + 6 * np.sin(a), 6 - 6 * np.cos(a), a))
    return out


def _drive(clutter: Clutter, mounts: tuple[LidarMount, ...] = MOUNTS,
           pattern: BeamPattern = PATTERN) -> list[tuple[LidarScan, np.ndarray]]:
    """A deterministic 4-lidar drive (rolling and pitching a little): (scan, world_from_vessel)."""
    sim = LidarSimulator(OBJECTS, pattern=pattern, mounts=mounts, clutter=clutter)
    rng = np.random.default_rng(5)
    scans = []
    for k, (x, y, yaw) in enumerate(_track(70)):
        wfv = _pose(x, y, yaw, roll_rad=0.01 * np.sin(k), pitch_rad=0.005 * np.cos(k))
        for so in sim.scan([wfv] * len(mounts), rng):
            scan = LidarScan(k * S // 5, so.mount.frame_id, so.mount.topic, so.points)
            scans.append((scan, wfv))
    return scans


def _n_points(drive: list[tuple[LidarScan, np.ndarray]]) -> int:
    return sum(len(scan.points) for scan, _ in drive)


@pytest.fixture(scope="module")
def drive() -> list[tuple[LidarScan, np.ndarray]]:
    """The drive with near-field spray."""
    return _drive(SPRAY)


@pytest.fixture(scope="module")
def shipped_drive() -> list[tuple[LidarScan, np.ndarray]]:
    """The drive with near-field spray seen by the shipped logs' mounts (lower, 200° each)."""
    return _drive(SPRAY, DEFAULT_MOUNTS, BeamPattern(az_step_deg=0.5, max_range_m=100.0))


@pytest.fixture(scope="module")
def mapped(drive) -> tuple[ObstacleMapper, list[ObstacleMap]]:
    m = ObstacleMapper(vessel_from_sensor=EXT)
    maps = []
    for i, (scan, wfv) in enumerate(drive):
        m.add_scan(scan, wfv)
        if i % 40 == 39:
            maps.append(m.obstacle_map())
    maps.append(m.obstacle_map())
    return m, maps


def _track_xy(n: int = 70) -> np.ndarray:
    return np.array([(x, y) for x, y, _ in _track(n)])


# -- parameters ------------------------------------------------------------------------------


def test_params_reject_bad_values_and_unknown_keys() -> None:
    with pytest.raises(ValueError, match="cell_size_m"):
        PerceptionParams(cell_size_m=0)
    with pytest.raises(ValueError, match="min_height_m"):
        PerceptionParams(min_height_m=5.0, max_height_m=4.0)
    with pytest.raises(ValueError, match="segmentation"):
        PerceptionParams(segmentation="kmeans")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="unknown perception parameter"):
        PerceptionParams.from_dict({"cell_size": 0.2})
    p = PerceptionParams.from_dict({"cell_size_m": 0.15})
    assert p.cell_size_m == 0.15 and PerceptionParams.from_dict(p.to_dict()) == p


# -- evidence grid ---------------------------------------------------------------------------


def test_grid_evidence_decays_by_half_life_and_saturates() -> None:
    p = PerceptionParams(half_life_s=10.0, max_evidence=5.0)
    g = EvidenceGrid(p)
    xy = np.array([[1.05, 2.05], [1.07, 2.01]])  # two returns in one cell
    for k in range(3):
        g.add_points(xy, k * S)
    cells = g.occupied(2 * S, min_evidence=1e-6)
    assert len(cells) == 1 and cells.evidence[0] == pytest.approx(
        1 + 2 ** (-0.2) + 2 ** (-0.1), rel=1e-5
    )
    assert cells.hits[0] == 6 and cells.first_ns[0] == 0 and cells.last_ns[0] == 2 * S
    later = g.occupied(12 * S, min_evidence=1e-6)
    assert later.evidence[0] == pytest.approx(cells.evidence[0] / 2, rel=1e-5)
    for k in range(20):
        g.add_points(xy, (13 + k) * S // 100)
    assert g.occupied(None, min_evidence=1e-6).evidence.max() <= 5.0 + 1e-6


def test_grid_keeps_cells_in_their_tiles_when_the_pool_grows_and_shrinks() -> None:
    """The tiles' cells live in pooled arrays: scans that create many tiles at once (the pool
    grows while a scan's tiles are being taken, freed slots are reused out of order) and
    prunes that drop distant tiles must leave every cell's count where it was."""
    p = PerceptionParams(half_life_s=1e9, keep_radius_m=40.0)
    tile_m = p.tile_cells * p.cell_size_m
    for seed in range(4):
        g = EvidenceGrid(p)
        rng = np.random.default_rng(seed)
        want: dict[tuple[int, int], int] = {}
        for r in range(10):
            vessel = (rng.uniform(-60.0, 60.0), rng.uniform(-60.0, 60.0))
            g.prune(r * S, vessel)
            want = {
                c: h for c, h in want.items()
                if np.hypot((c[0] // p.tile_cells + 0.5) * tile_m - vessel[0],
                            (c[1] // p.tile_cells + 0.5) * tile_m - vessel[1]) - tile_m * np.sqrt(0.5)
                <= p.keep_radius_m
            }
            xy = np.array(vessel) + rng.uniform(-50.0, 50.0, size=(int(rng.integers(5, 60)), 2))
            g.add_points(xy, r * S)
            for c in map(tuple, np.floor(xy / p.cell_size_m).astype(np.int64).tolist()):
                want[c] = want.get(c, 0) + 1
            cells = g.occupied(r * S, min_evidence=1e-6)
            got = {(int(a), int(b)): int(h) for a, b, h in zip(cells.ix, cells.iy, cells.hits, strict=True)}
            assert got == want
        assert g.nbytes == len(g) * next(iter(g.tiles.values())).nbytes


def test_grid_prune_frees_decayed_and_distant_tiles() -> None:
    p = PerceptionParams(half_life_s=1.0, keep_radius_m=50.0)
    g = EvidenceGrid(p)
    g.add_points(np.array([[0.0, 0.0], [200.0, 0.0], [-30.0, 5.0]]), 0)
    assert len(g) == 3
    g.prune(0, (0.0, 0.0))
    assert len(g) == 2  # the tile 200 m away went
    g.prune(10 * S, (0.0, 0.0))  # 10 half-lives: everything decayed
    assert len(g) == 0 and g.nbytes == 0


def test_memory_is_bounded_on_a_long_drive() -> None:
    """Objects every 20 m along a 3 km straight: the tile count stops growing."""
    m = ObstacleMapper(PerceptionParams(keep_radius_m=100.0), vessel_from_sensor={"l": np.eye(4)})
    counts = []
    for k in range(1500):
        x = 2.0 * k
        wfv = _pose(x, 0.0, 0.0)
        ox = np.arange(np.floor(x / 20) * 20 - 60, x + 60, 20.0)  # posts at 10 m abeam
        pts = np.column_stack([ox - x, np.full(ox.shape, 10.0), np.full(ox.shape, 0.5), ox * 0])
        m.add_scan(LidarScan(k * S // 2, "l", "/l", pts.astype(np.float32)), wfv)
        counts.append(len(m.grid))
    assert max(counts[750:]) <= max(counts[:750]) + 2
    assert max(counts) < 40


# -- per-scan filters ----------------------------------------------------------------------


def test_filters_drop_nan_self_water_far_and_count_them() -> None:
    m = ObstacleMapper(vessel_from_sensor={"lidar": np.eye(4)})
    pts = np.array(
        [
            [np.nan, 1.0, 1.0, 0],  # non-finite
            [np.inf, 0.0, 0.0, 0],  # non-finite
            [0.5, 0.0, 0.5, 0],  # closer than min_range
            [90.0, 0.0, 0.5, 0],  # beyond max_range
            [2.0, 0.5, 0.3, 0],  # on the hull
            [10.0, 0.0, 0.02, 0],  # water surface
            [10.0, 0.0, 6.0, 0],  # too high
            [10.0, 1.0, 0.5, 0],  # an object
            [-12.0, 3.0, 1.0, 0],  # an object
        ],
        dtype=np.float32,
    )
    scan = LidarScan(0, "lidar", "/lidar", pts)
    stats = m.add_scan(scan, _pose(5.0, 5.0, np.pi / 2))
    assert (stats.n_points, stats.n_nonfinite, stats.n_range, stats.n_self, stats.n_height,
            stats.n_used) == (9, 2, 2, 1, 2, 2)
    w = m.world_points(scan, _pose(5.0, 5.0, np.pi / 2))
    np.testing.assert_allclose(w, [[4.0, 15.0, 0.5], [2.0, -7.0, 1.0]], atol=1e-6)
    assert m.world_points(scan, None).shape == (0, 3)
    assert m.world_points(scan, _pose(0, 0, 0), height_filter=False).shape[0] == 4


def test_empty_scan_dropout_and_unknown_frame() -> None:
    m = ObstacleMapper(vessel_from_sensor={"lidar": np.eye(4)})
    empty = LidarScan(0, "lidar", "/lidar", np.zeros((0, 4), np.float32))
    assert m.add_scan(empty, np.eye(4)).skipped == "empty"
    scan = LidarScan(1, "lidar", "/lidar", np.array([[10, 0, 0.5, 0]] * 5, np.float32))
    st = m.add_scan(scan, None)
    assert st.skipped == "no_pose" and len(m.grid) == 0
    with pytest.raises(KeyError, match="other"):
        m.add_scan(LidarScan(2, "other", "/o", scan.points), np.eye(4))
    with pytest.raises(ValueError, match="4x4"):
        ObstacleMapper(vessel_from_sensor={"lidar": np.eye(3)})
    assert len(m.obstacle_map()) == 0


def test_gps_dropout_scans_are_skipped_not_smeared() -> None:
    """During a dropout the caller has no pose (None): those scans must leave no trace, so a
    wrong (e.g. held) pose can never smear the object. The "object" moves with the sensor, so
    free space (which would see through its old place) is off here, and the blob seen
    0.9 s before the map is reported at once (confirm_s 0). Three returns a scan at 10 m are
    far fewer than a real surface leaves there, so the unrepeated-returns test is off too."""
    m = ObstacleMapper(PerceptionParams(free_space=False, confirm_s=0.0, unrepeated_returns_test=False),
                       vessel_from_sensor={"l": np.eye(4)})
    obj = np.array([[10.0, 0.0, 0.5, 0], [10.1, 0.05, 0.6, 0], [10.05, -0.05, 0.4, 0]], np.float32)
    for k in range(30):
        m.add_scan(LidarScan(k * S // 10, "l", "/l", obj), _pose(0.1 * k, 0, 0) if k < 10 or k >= 20 else None)
    om = m.obstacle_map()
    # The vessel moved 1 m during the dropout: with held poses a second blob would appear.
    assert len(om) == 2
    xs = sorted(o.centroid_xy[0] for o in om.obstacles)
    assert xs[0] == pytest.approx(10.5, abs=0.6) and xs[1] == pytest.approx(12.5, abs=0.6)
    m2 = ObstacleMapper(PerceptionParams(free_space=False, confirm_s=0.0), vessel_from_sensor={"l": np.eye(4)})
    for k in range(30):
        m2.add_scan(LidarScan(k * S // 10, "l", "/l", obj), None if 10 <= k < 20 else _pose(0, 0, 0))
    assert len(m2.obstacle_map()) == 1


# -- whole scene -----------------------------------------------------------------------------


def test_spray_and_hull_returns_make_no_objects(drive, shipped_drive) -> None:
    """Clutter is filtered, not mapped. The scene drive holds near-field spray (the same drive
    without spray has that many fewer returns: no other return depends on the spray draws). The
    shipped logs' mounts (eval/synth/lidar.py DEFAULT_MOUNTS: lower, 200 deg each) also see the
    hull's pontoon tops: on that drive the self filter drops those returns, the height filter
    the spray, and every detection is a true object."""
    assert _n_points(drive) - _n_points(_drive(Clutter(spray_fraction=0.0))) > 50 * len(drive)
    shipped = BeamPattern(az_step_deg=0.5, max_range_m=100.0)
    wet = shipped_drive
    n_spray = _n_points(wet) - _n_points(_drive(Clutter(spray_fraction=0.0), DEFAULT_MOUNTS, shipped))
    assert n_spray > 50 * len(wet)
    m = ObstacleMapper(vessel_from_sensor={mt.frame_id: mt.vessel_from_sensor() for mt in DEFAULT_MOUNTS})
    stats = [m.add_scan(scan, wfv) for scan, wfv in wet]
    assert sum(st.n_self for st in stats) > 20 * len(wet)
    assert sum(st.n_height for st in stats) >= n_spray
    met = evaluate_map(m.obstacle_map(), TRUTH, track_xy=_track_xy())
    assert met.precision == 1.0 and met.recall == 1.0, (met.false_positive_ids, met.missed_truth_ids)


def test_simulated_scene_against_truth(mapped) -> None:
    m, maps = mapped
    tol = PerceptionParams().simplify_tolerance_m
    met = evaluate_map(maps[-1], TRUTH, track_xy=_track_xy(), simplify_tolerance_m=tol)
    assert met.n_truth_considered == len(TRUTH)
    assert met.recall == 1.0, met.missed_truth_ids
    assert met.precision == 1.0, met.false_positive_ids  # no spray or hull objects
    assert met.median_centroid_error_m is not None and met.median_centroid_error_m <= 0.15
    assert met.containment_rate == 1.0, [o for o in met.objects if not o.contained]
    # The vertex budget may raise an object's tolerance (1.25× steps) for a ragged outline;
    # each polygon stays within its own, and here within the range 0.1-0.2 m.
    assert met.simplify_excess_m <= 1e-9
    assert met.max_simplify_outward_m <= 0.2 + 1e-9
    assert met.all_valid
    dock = max(maps[-1].obstacles, key=lambda o: o.polygon.area)
    assert len(dock.polygon.exterior.coords) - 1 <= PerceptionParams().max_vertices_large
    assert all(len(o.polygon.exterior.coords) - 1 <= PerceptionParams().max_vertices_small
               for o in maps[-1].obstacles if o is not dock)
    # The vertex budgets (dock 64, small objects 12) remove most raw vertices.
    assert met.vertex_reduction > 0.5


def test_dock_bays_stay_open(mapped) -> None:
    _, maps = mapped
    polys = shapely.union_all(maps[-1].polygons())
    block, bay = 2.0, 3.2
    # Walls the drive (west and north-west of the dock) saw from the front may reach 0.35 m into
    # a bay (one cell diagonal + DP tolerance). Walls facing away from it (the arms' east faces,
    # the spine's south face) were never seen: face fitting places them a few return spacings
    # beyond the outermost returns next to them, at most face_hidden_extension_m, plus the
    # returns' range noise, the conservative DP and, where two such walls meet in a pocket's
    # corner, both extensions (measured 0.44 m there). Both plus how far the simplified polygons
    # reach beyond the raw outlines (the DP tolerance the vertex budget needed, ≤ 0.2 m).
    from perception.segment import outward_distance

    dp = max(outward_distance(o.polygon, o.raw_polygon) for o in maps[-1].obstacles)
    assert dp <= 0.2 + 1e-9
    seen, hidden = 0.3 + dp, PerceptionParams().face_hidden_extension_m + 0.1 + dp
    for side in (+1, -1):
        for i in range(2):
            x0 = DOCK_X0 + block + i * (block + bay)
            y0, y1 = (DOCK_Y0 + block, DOCK_Y0 + 3 * block) if side > 0 else (DOCK_Y0 - 2 * block, DOCK_Y0)
            spine = seen if side > 0 else hidden
            gap = shapely.box(x0 + hidden, y0 + spine if side > 0 else y0, x0 + bay - seen, y1 if side > 0 else y1 - spine)
            assert not polys.intersects(gap), f"bay at x={x0:.1f} side {side} closed"
            assert gap.area > 2.3 * 3.0


def test_ids_are_stable_over_time(mapped) -> None:
    _, maps = mapped
    seen: dict[str, int] = {}
    for om in maps:
        for o in om.obstacles:
            t = min(TRUTH, key=lambda t: t.polygon.distance(o.polygon))
            if t.polygon.distance(o.polygon) > 0.5:
                continue
            if t.id == "dock":
                continue  # the dock grows from fragments; checked below by area
            assert seen.setdefault(t.id, o.id) == o.id, f"{t.id} changed id"
            assert o.first_seen_ns <= o.last_seen_ns <= om.stamp_ns
    dock_ids = [max(om.obstacles, key=lambda o: o.polygon.area).id for om in maps[-3:]]
    assert len(set(dock_ids)) == 1
    ids = [o.id for o in maps[-1].obstacles]
    assert ids == sorted(ids) and len(set(ids)) == len(ids)


def test_deterministic_and_geojson_round_trip(drive, mapped) -> None:
    m2 = ObstacleMapper(vessel_from_sensor=EXT)
    for scan, wfv in drive:
        m2.add_scan(scan, wfv)
    a, b = mapped[0].obstacle_map(), m2.obstacle_map()
    ja = json.dumps(a.to_geojson())
    assert ja == json.dumps(b.to_geojson())
    doc = json.loads(ja)
    assert doc["type"] == "FeatureCollection" and "ENU" in doc["frame"]
    props = doc["features"][0]["properties"]
    assert {"id", "n_hits", "first_seen_ns", "last_seen_ns"} <= props.keys()
    back = ObstacleMap.from_geojson(doc)
    assert [o.id for o in back.obstacles] == [o.id for o in a.obstacles]
    for p, q in zip(back.polygons(), a.polygons(), strict=True):
        assert shapely.hausdorff_distance(p, q) < 1e-3


def test_a_grid_query_changes_nothing() -> None:
    """occupied()/live() at a later stamp read the decayed evidence without storing it: the
    grid, and so every later map, does not depend on how often maps were taken (it used to
    decay in place, and float32 decay in several steps rounds differently from one)."""
    p = PerceptionParams()
    rng = np.random.default_rng(3)
    grids = [EvidenceGrid(p), EvidenceGrid(p)]
    for k in range(40):
        xy = rng.uniform(-20.0, 20.0, size=(200, 2))
        for n, g in enumerate(grids):
            g.add_points(xy, k * S // 10)
            if n == 1 and k % 3 == 2:
                before = {key: t.evidence.copy() for key, t in g.tiles.items()}
                g.live(k * S // 10 + S // 20)
                g.occupied(k * S // 10 + S // 20)
                assert all(np.array_equal(before[key], t.evidence) for key, t in g.tiles.items())
    a, b = grids
    assert sorted(a.tiles) == sorted(b.tiles)
    for key, ta in a.tiles.items():
        assert ta.stamp_ns == b.tiles[key].stamp_ns and np.array_equal(ta.evidence, b.tiles[key].evidence)


def test_taking_maps_along_a_drive_changes_no_polygon(shipped_drive) -> None:
    """The final map's polygons are the same whether maps were taken along the way or not (ids
    and first_seen, the tracker's history, may differ)."""
    ext = {mt.frame_id: mt.vessel_from_sensor() for mt in DEFAULT_MOUNTS}
    polys = []
    for every in (0, 20):
        m = ObstacleMapper(vessel_from_sensor=ext)
        for i, (scan, wfv) in enumerate(shipped_drive):
            m.add_scan(scan, wfv)
            if every and i % every == every - 1:
                m.obstacle_map()
        polys.append(sorted(json.dumps(f["geometry"]) for f in m.obstacle_map().to_geojson()["features"]))
    assert polys[0] == polys[1] and len(polys[0]) >= 6


def test_dbscan_segmentation_matches_components(drive) -> None:
    maps = {}
    for seg in ("components", "dbscan"):
        m = ObstacleMapper(PerceptionParams(segmentation=seg), vessel_from_sensor=EXT)
        for scan, wfv in drive:
            m.add_scan(scan, wfv)
        maps[seg] = m.obstacle_map()
    a, b = maps["components"], maps["dbscan"]
    assert len(a) == len(b)
    ua, ub = shapely.union_all(a.polygons()), shapely.union_all(b.polygons())
    assert ua.symmetric_difference(ub).area < 0.05 * ua.area


def test_a_lidar_that_stops_publishing(drive) -> None:
    """Front lidar only after the first third: the objects seen stay, nothing breaks."""
    m = ObstacleMapper(vessel_from_sensor=EXT)
    n = len(drive)
    for i, (scan, wfv) in enumerate(drive):
        if i < n // 3 or scan.frame_id == "lidar_front":
            m.add_scan(scan, wfv)
    met = evaluate_map(m.obstacle_map(), TRUTH, track_xy=_track_xy())
    assert met.precision == 1.0 and met.recall >= 0.8


# -- polygons -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "cells, area, n_holes_dropped",
    [
        ([(0, 0)], 0.04, 0),
        ([(0, 0), (1, 1)], 0.08, 0),  # diagonal neighbours: one polygon
        ([(0, 0), (1, 0), (2, 0), (2, 1), (2, 2)], 0.20, 0),  # L shape
        ([(x, y) for x in range(3) for y in range(3) if (x, y) != (1, 1)], 0.36, 1),  # ring: hole filled
        ([(0, 0), (1, 0), (3, 0), (4, 0)], None, 0),  # two runs in a row, not touching
    ],
)
def test_cells_polygon_catalogue(cells, area, n_holes_dropped) -> None:
    ix = np.array([c[0] for c in cells], np.int64)
    iy = np.array([c[1] for c in cells], np.int64)
    if area is None:
        # not 8-connected: the safe fallback is their convex hull (segmentation never asks this)
        poly = cells_polygon(ix, iy, 0.2)
        assert poly.is_valid and poly.area == pytest.approx(1.0 * 0.2, abs=1e-3)
        return
    poly = cells_polygon(ix, iy, 0.2)
    assert poly.geom_type == "Polygon" and poly.is_valid and not poly.interiors
    assert poly.area == pytest.approx(area, abs=2e-3)
    for x, y in cells:
        assert poly.covers(shapely.box(x * 0.2, y * 0.2, (x + 1) * 0.2, (y + 1) * 0.2))
    s = simplify(poly, 0.1)
    assert s.is_valid and shapely.hausdorff_distance(poly, s, densify=0.05) <= 0.1 + 1e-9


def test_occlusion_completion_covers_a_disc_seen_from_one_side() -> None:
    p = PerceptionParams()
    r = 0.5
    ang = np.linspace(np.pi / 2, 3 * np.pi / 2, 200)  # west half of a disc at (10, 0)
    xy = np.column_stack([10 + r * np.cos(ang), r * np.sin(ang)])
    keys = np.unique(np.floor(xy / 0.2).astype(np.int64), axis=0)
    poly = cells_polygon(keys[:, 0], keys[:, 1], 0.2)
    disc = shapely.Point(10, 0).buffer(r, quad_segs=32)
    assert not poly.buffer(0.2).covers(disc)
    seg = Segment(keys[:, 0], keys[:, 1], len(keys), 200, 0, 0, view_x=200.0, view_y=0.0)
    done = complete_occlusion(poly, seg, p)
    assert done.buffer(0.2).covers(disc)
    assert done.centroid.distance(disc.centroid) < 0.1
    # seen from all round: view directions cancel, no sweep
    seg_all = Segment(keys[:, 0], keys[:, 1], len(keys), 200, 0, 0, view_x=1.0, view_y=-2.0)
    assert complete_occlusion(poly, seg_all, p).equals(poly)
    # large objects are never swept
    big = shapely.box(0, 0, 5, 1)
    assert complete_occlusion(big, seg, p).equals(big)


# -- face fitting (large objects) -------------------------------------------------------------


def test_expected_max_normal() -> None:
    from perception.faces import expected_max_normal

    z = expected_max_normal(np.array([0.0, 1.0, 5.0, 30.0, 100.0]))
    assert z[0] == 0.0 and z[1] == 0.0
    assert z[2:] == pytest.approx([1.16, 2.04, 2.50], abs=0.02)
    rng = np.random.default_rng(3)  # against a simulation of the maximum of 30 normals
    assert rng.normal(size=(4000, 30)).max(axis=1).mean() == pytest.approx(z[3], abs=0.03)


def _slab_segment(*, sigma_scan_m: float, seed: int = 5):
    """A 6 m x 2 m slab (footprint [0, 6] x [0, 2]) seen from (3, -40) for 60 scans: 10 returns
    a scan on its south face (y = 0) and 10 on its top, which is hit only up to y = 1.75 (the
    north face, facing away from the sensor, is never seen). Every scan is shifted in y by a
    pose error N(0, sigma_scan_m), as GNSS and heading errors shift whole scans."""
    from perception.segment import persistent_cells, segment_cells

    p = PerceptionParams()
    grid = EvidenceGrid(p)
    rng = np.random.default_rng(seed)
    sensor = np.array([3.0, -40.0])
    for k in range(60):
        face = np.column_stack([rng.uniform(0.1, 5.9, 10), rng.normal(0.0, 0.01, 10)])
        top = np.column_stack([rng.uniform(0.05, 5.95, 10), rng.uniform(0.0, 1.75, 10)])
        xy = np.vstack([face, top]) + (0.0, rng.normal(0.0, sigma_scan_m))
        d = xy - sensor
        rng_m = np.hypot(d[:, 0], d[:, 1])
        grid.add_points(xy, k * S // 10, view_xy=d / rng_m[:, None], range_m=rng_m)
    segs = segment_cells(persistent_cells(grid.live(6 * S), p), p)
    assert len(segs) == 1
    return segs[0], p


def _extent_y(poly: Polygon) -> tuple[float, float]:
    """South and north ends of the outline over x in [1, 5] (away from the corners)."""
    _, y0, _, y1 = poly.intersection(shapely.box(1.0, -1.0, 5.0, 3.0)).bounds
    return y0, y1


def test_face_fit_trims_pose_noise_and_grows_unseen_faces() -> None:
    from perception.faces import face_fitted_polygon
    from perception.segment import fitted_cells_polygon

    seg, p = _slab_segment(sigma_scan_m=0.03)
    fitted = fitted_cells_polygon(seg, p.cell_size_m, margin_m=p.edge_margin_m,
                                  hidden_margin_m=p.edge_hidden_margin_m, guard_m=p.edge_guard_m)
    faced = face_fitted_polygon(seg, p)
    assert faced.is_valid and not faced.interiors
    (fs, fn), (s, n) = _extent_y(fitted), _extent_y(faced)
    # Seen south face: the fitted-cell outline follows the scans shifted farthest south (about
    # 2.5 sigma out); the face line is trimmed back by the expected maximum of the pose noise.
    assert fs < -0.07
    assert -0.05 < s < 0.03 and s > fs + 0.04
    # Unseen north face: the returns stop 0.25 m short of it; face fitting places it a few
    # return spacings beyond them (about 0.25 m at ~60 returns per m^2), within 0.2 m of it.
    assert fn < 1.85
    assert 1.9 < n < 2.1
    truth = shapely.box(0.0, 0.0, 6.0, 2.0)
    assert faced.buffer(0.2).covers(truth) and not fitted.buffer(0.2).covers(truth)


def test_face_fit_without_pose_noise_keeps_the_returns() -> None:
    """With no pose noise configured (pose_sigma_m = heading_sigma_deg = 0) nothing is trimmed:
    the seen face stays at the outermost returns + edge_margin_m."""
    from dataclasses import replace

    from perception.faces import face_fitted_polygon

    seg, p = _slab_segment(sigma_scan_m=0.0)
    exact = replace(p, pose_sigma_m=0.0, heading_sigma_deg=0.0)
    s, _ = _extent_y(face_fitted_polygon(seg, exact))
    # outermost of 600 returns with 0.01 m noise: ~0.03 m out, + the margin
    assert -0.03 - exact.edge_margin_m - 0.02 < s < -exact.edge_margin_m
    s_trim, _ = _extent_y(face_fitted_polygon(seg, p))
    assert s_trim > s + 0.03  # the default INS spec trims ~z(N) sigma off the same returns


def test_face_fit_leaves_small_objects_alone(drive) -> None:
    """Only objects longer than small_object_max_m are face fitted: the buoys' outlines are the
    same with face_fit off, the dock's differ."""
    maps = []
    for face_fit in (True, False):
        m = ObstacleMapper(PerceptionParams(face_fit=face_fit), vessel_from_sensor=EXT)
        for scan, wfv in drive:
            m.add_scan(scan, wfv)
        maps.append(m.obstacle_map())
    on, off = ({o.id: o.raw_polygon for o in om.obstacles} for om in maps)
    assert on.keys() == off.keys()
    dock = max(on, key=lambda i: on[i].area)
    assert all(on[i].equals(off[i]) for i in on if i != dock)
    assert not on[dock].equals(off[dock])


# -- perceive_scans -----------------------------------------------------------------------------


def test_perceive_scans_snapshots_hold_only_earlier_scans(drive) -> None:
    scans = [(s, w) for s, w in drive if s.frame_id in ("lidar_front", "lidar_rear")]
    seen = []
    t_mid = scans[len(scans) // 2][0].stamp_ns
    asked: list[str] = []

    def mount(scan):
        asked.append(scan.frame_id)
        return EXT[scan.frame_id]

    posed = [PosedScan(s, None if 2 * S <= s.stamp_ns <= 3 * S else w, s.stamp_ns + 1000)
             for s, w in scans]
    run = perceive_scans(
        iter(posed), vessel_from_sensor=mount, snapshot_ns=[t_mid + 1000, 0],
        on_scan=lambda s, p: seen.append((s.stamp_ns, p.shape)),
    )
    assert sorted(asked) == ["lidar_front", "lidar_rear"]  # once per frame
    assert len(seen) == len(scans) == run.stats.scans
    assert run.stats.scans_no_pose == sum(1 for s, _ in scans if 2 * S <= s.stamp_ns <= 3 * S) > 0
    mid, first = run.snapshots
    assert len(first) == 0 and first.stamp_ns == 0
    # the mid snapshot equals a mapper fed exactly the scans logged at or before it
    m = ObstacleMapper(vessel_from_sensor=EXT)
    for s, w in scans:
        if s.stamp_ns + 1000 <= t_mid + 1000:
            m.add_scan(s, None if 2 * S <= s.stamp_ns <= 3 * S else w)
    ref = m.obstacle_map(t_mid + 1000)
    assert json.dumps(ref.to_geojson()) == json.dumps(mid.to_geojson())
    assert len(run.final) > 0 and len(mid) > 0
    assert run.stats.perception_s > 0 and run.stats.points_used > 0


def test_unrepeated_returns_drop_near_single_returns_but_keep_far_sparse_ones() -> None:
    from perception.segment import unrepeated_returns

    p = PerceptionParams()  # 0.2 m cells, 0.4 deg azimuth step: one crossing = 1 return at 28.6 m
    # Spray the vessel closed in on: 6 returns in 6 cells at 5 m (one crossing leaves 5.7).
    assert unrepeated_returns(6, 6, 6 * 5.0, p)
    assert unrepeated_returns(10, 6, 10 * 12.0, p)  # 1.7 per cell at 12 m (2.4 per crossing)
    # A buoy at 5 m seen for seconds: dozens of returns per cell.
    assert not unrepeated_returns(600, 12, 600 * 5.0, p)
    # The dock top at 60-80 m: one return per cell is all a crossing leaves there.
    assert not unrepeated_returns(40, 40, 40 * 70.0, p)
    assert not unrepeated_returns(0, 0, 0.0, p)
    # A coarser lidar leaves fewer returns per crossing: the same cloud passes.
    assert not unrepeated_returns(10, 6, 10 * 12.0, PerceptionParams(lidar_azimuth_step_deg=2.0))


def test_pose_margin_follows_the_declared_gnss_and_the_time_seen() -> None:
    from perception.segment import pose_margin_m, pose_offset_sigma_m, with_pose_margin

    harsh = PerceptionParams.from_task({"sensors": {"gnss_sigma_m": 0.3, "gnss_correlation_s": 10.0}})
    # The mean of a Gauss-Markov error over T: sigma at T = 0, ~ sigma sqrt(2 tau / T) for T >> tau.
    assert pose_offset_sigma_m(0.0, harsh) == pytest.approx(0.3)
    assert pose_offset_sigma_m(1000.0, harsh) == pytest.approx(0.3 * np.sqrt(20.0 / 1000.0), rel=0.02)
    rng = np.random.default_rng(1)  # against a simulated AR(1) at 10 Hz over 60 s
    a = np.exp(-0.1 / 10.0)
    e = np.zeros((4000, 600))
    e[:, 0] = rng.normal(0.0, 0.3, 4000)
    for k in range(1, 600):
        e[:, k] = a * e[:, k - 1] + rng.normal(0.0, 0.3 * np.sqrt(1 - a * a), 4000)
    assert pose_offset_sigma_m(60.0, harsh) == pytest.approx(e.mean(axis=1).std(), rel=0.05)
    # The shipped logs' RTK GNSS (0.02 m, white): a few mm for an object seen a minute.
    rtk = PerceptionParams()
    seg = Segment(np.array([0]), np.array([0]), 1, 10, 0, 60 * S)
    assert pose_margin_m(seg, rtk) < 0.003
    assert pose_margin_m(seg, harsh) == pytest.approx(3.0 * pose_offset_sigma_m(60.0, harsh))
    assert pose_margin_m(seg, PerceptionParams(pose_sigma_m=0.3, pose_margin_sigmas=0.0)) == 0.0
    # The grown polygon covers the disc-grown one, stays valid and adds no vertex on a box.
    box = shapely.box(0.0, 0.0, 4.0, 2.0)
    grown = with_pose_margin(Polygon(box.exterior), seg, harsh)
    m = pose_margin_m(seg, harsh)
    assert grown.is_valid and grown.covers(box.buffer(m - 1e-9))
    assert len(grown.exterior.coords) == len(box.exterior.coords)
