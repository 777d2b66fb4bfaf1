"""Synthetic RobotX logs: formats agree, bytes are deterministic, points land on the true
surfaces, the scenes respect their facts, truth files round-trip, `vvplan synth` works."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import shapely

from eval.formats.truth import Truth, TruthObstacle, load_truth, save_truth, truth_file_for
from eval.synth import LOG_START_NS, get_scene, synthesize, true_motion
from eval.synth.lidar import DEFAULT_MOUNTS, BeamPattern, build_raycasting_scene, object_mesh
from eval.synth.scenes import DOCK_GOAL, DOCK_START, FIELD_WAYPOINTS
from eval.synth.vessel import HULL_BOXES_M, FilletPath

COARSE = BeamPattern(az_step_deg=2.0)
NAMES = {"mcap": "m.mcap", "ros1": "r1.bag", "ros2-db3": "r2_db3", "ros2-mcap": "r2_mcap"}
MOUNT_BY_FRAME = {m.frame_id: m for m in DEFAULT_MOUNTS}


def _read_all(path: Path) -> dict[str, list]:
    from replay.factory import open_log

    out: dict[str, list] = {}
    with open_log(path) as r:
        for topic, t_ns, rec in r.messages():
            out.setdefault(topic, []).append((t_ns, rec))
    return out


@pytest.fixture(scope="module")
def dock_logs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A 2-second dock log (coarse lidar, INS noise off) in all four formats."""
    d = tmp_path_factory.mktemp("synth")
    paths = {}
    for fmt, name in NAMES.items():
        synthesize("robotx2018-dock", d / name, fmt=fmt, seed=3, duration_s=2.0,
                   ins_noise=False, pattern=COARSE)
        paths[fmt] = d / name
    return paths


def test_all_formats_carry_the_same_records(dock_logs: dict[str, Path]) -> None:
    ref = _read_all(dock_logs["mcap"])
    assert sorted(ref) == sorted(["/tf_static", "/gps/fix", "/imu/data"] + [m.topic for m in DEFAULT_MOUNTS])
    assert len(ref["/gps/fix"]) == 20 and len(ref["/imu/data"]) == 100
    # Lidars stop with the last fix (t = 1.9 s): only the front scan at 1.9 s is kept.
    assert [len(ref[m.topic]) for m in DEFAULT_MOUNTS] == [20, 19, 19, 19]
    assert ref["/lidar/rear/points"][-1][0] < ref["/gps/fix"][-1][0]
    for fmt in ("ros1", "ros2-db3", "ros2-mcap"):
        got = _read_all(dock_logs[fmt])
        assert sorted(got) == sorted(ref)
        for topic in ref:
            assert len(got[topic]) == len(ref[topic]), (fmt, topic)
            for (t_a, a), (t_b, b) in zip(ref[topic], got[topic], strict=True):
                assert t_a == t_b
                if hasattr(a, "points"):
                    assert a.frame_id == b.frame_id
                    np.testing.assert_array_equal(a.points, b.points)
                elif hasattr(a, "lat_deg"):
                    assert (a.lat_deg, a.lon_deg, a.alt_m) == (b.lat_deg, b.lon_deg, b.alt_m)
                elif hasattr(a, "qw"):
                    assert (a.qx, a.qy, a.qz, a.qw) == (b.qx, b.qy, b.qz, b.qw)
                else:
                    assert a.child_frame == b.child_frame
                    np.testing.assert_allclose(a.translation, b.translation)


def test_same_seed_same_bytes_other_seed_differs(tmp_path: Path, dock_logs: dict[str, Path]) -> None:
    again = tmp_path / "again.mcap"
    synthesize("robotx2018-dock", again, fmt="mcap", seed=3, duration_s=2.0, ins_noise=False,
               pattern=COARSE)
    assert again.read_bytes() == dock_logs["mcap"].read_bytes()
    assert again.with_suffix(".truth.json").read_bytes() == dock_logs["mcap"].with_suffix(".truth.json").read_bytes()
    other = tmp_path / "other.mcap"
    synthesize("robotx2018-dock", other, fmt="mcap", seed=4, duration_s=2.0, ins_noise=False,
               pattern=COARSE)
    assert other.read_bytes() != again.read_bytes()


def _world_points(path: Path, *, use_track: bool):
    """Every scan point in world ENU: via D's PoseTrack + StaticTf (replayed pose) or via the
    exact motion model (true pose). Returns (world xyz, vessel-frame xyz, sensor range)."""
    from replay.factory import open_log
    from replay.posetrack import PoseTrack
    from replay.tf import StaticTf
    from replay.types import Datum

    scene = get_scene("robotx2018-dock")
    motion = true_motion(scene, 3)
    world, vessel, rng_m = [], [], []
    with open_log(path) as r:
        tf = StaticTf.from_log(r)
        track = PoseTrack.from_log(r, fix_topic="/gps/fix", imu_topic="/imu/data",
                                   datum=Datum(21.30996, -157.8901, 0.0)) if use_track else None
        lidar_topics = [m.topic for m in DEFAULT_MOUNTS]
        for _, _, scan in r.messages(topics=lidar_topics):
            vfs = tf.lookup("base_link", scan.frame_id)
            if track is not None:
                wfv = track.world_from_vessel(scan.stamp_ns)
                if wfv is None:
                    continue
            else:
                wfv = motion.state((scan.stamp_ns - LOG_START_NS) / 1e9).matrix()[0]
            p = scan.points[:, :3].astype(np.float64)
            pv = p @ vfs[:3, :3].T + vfs[:3, 3]
            vessel.append(pv)
            world.append(pv @ wfv[:3, :3].T + wfv[:3, 3])
            rng_m.append(np.linalg.norm(p, axis=1))
    return np.concatenate(world), np.concatenate(vessel), np.concatenate(rng_m)


def _in_hull(pv: np.ndarray) -> np.ndarray:
    inside = np.zeros(len(pv), bool)
    for xmin, xmax, ymin, ymax, zmin, zmax in HULL_BOXES_M:
        inside |= ((pv[:, 0] >= xmin - 0.1) & (pv[:, 0] <= xmax + 0.1) & (pv[:, 1] >= ymin - 0.1)
                   & (pv[:, 1] <= ymax + 0.1) & (pv[:, 2] >= zmin - 0.1) & (pv[:, 2] <= zmax + 0.1))
    return inside


@pytest.mark.parametrize("use_track", [False, True], ids=["true-pose", "replayed-pose"])
def test_points_land_on_true_surfaces(dock_logs: dict[str, Path], use_track: bool) -> None:
    import open3d as o3d

    scene = get_scene("robotx2018-dock")
    world, vessel, _ = _world_points(dock_logs["mcap"], use_track=use_track)
    hull = _in_hull(vessel)
    assert hull.sum() > 50, "expected self returns off the pontoons"
    obj = ~hull & (world[:, 2] > 0.08)  # above the spray band
    assert obj.sum() > 200
    meshes = build_raycasting_scene([object_mesh(o) for o in scene.objects])
    d3 = meshes.compute_distance(o3d.core.Tensor(world[obj].astype(np.float32))).numpy()
    assert np.median(d3) <= 0.05
    assert np.percentile(d3, 95) <= 0.10
    # Top view: the same points fall on/in the truth polygons (median <= 5 cm).
    truth = load_truth(truth_file_for(dock_logs["mcap"]))
    d2 = shapely.distance(shapely.points(world[obj, :2]), shapely.union_all(truth.polygons()))
    assert np.median(d2) <= 0.05


def test_open_water_is_silent_except_near_field_spray(dock_logs: dict[str, Path]) -> None:
    scene = get_scene("robotx2018-dock")
    world, vessel, rng_m = _world_points(dock_logs["mcap"], use_track=False)
    hull = _in_hull(vessel)
    low = ~hull & (world[:, 2] < 0.08)
    d2 = shapely.distance(shapely.points(world[:, :2]), shapely.union_all(scene.footprints()))
    spray = low & (d2 > 0.3)
    assert spray.sum() > 0
    assert rng_m[spray].max() < 9.0  # 8 m horizontal from a ~1 m high sensor
    rays = 2.0 * COARSE.rate_hz * len(DEFAULT_MOUNTS) * len(COARSE.directions()[0])
    assert spray.sum() < 0.01 * rays  # a tiny fraction of all rays


def test_imu_and_fix_match_the_true_motion(dock_logs: dict[str, Path]) -> None:
    import pymap3d

    from replay.rotation import quat_to_matrix, quat_to_rpy

    motion = true_motion(get_scene("robotx2018-dock"), 3)
    recs = _read_all(dock_logs["ros1"])
    att = [a for _, a in recs["/imu/data"]]
    t = np.array([(a.stamp_ns - LOG_START_NS) / 1e9 for a in att])
    st = motion.state(t)
    q = np.array([[a.qx, a.qy, a.qz, a.qw] for a in att])
    roll, pitch, yaw = quat_to_rpy(q)
    np.testing.assert_allclose(roll, st.roll_rad, atol=1e-9)
    np.testing.assert_allclose(pitch, st.pitch_rad, atol=1e-9)
    np.testing.assert_allclose(np.angle(np.exp(1j * (yaw - st.yaw_rad))), 0, atol=1e-9)
    assert np.abs(np.degrees(roll)).max() <= 2.0 and np.abs(np.degrees(pitch)).max() <= 2.0
    # Gyro z = body z rate of the logged orientations: (R_k^T R_k+1 - I) / dt, mid-interval.
    rot = quat_to_matrix(q)
    rel = np.einsum("nji,njk->nik", rot[:-1], rot[1:])
    wz_fd = (rel[:, 1, 0] - rel[:, 0, 1]) / 2 / np.diff(t)
    wz = np.array([a.wz_rad_s for a in att])
    smooth = np.abs(np.diff(wz)) < 0.02  # skip the sample where a fillet arc begins
    assert smooth.sum() >= len(smooth) - 2
    np.testing.assert_allclose(wz_fd[smooth], ((wz[1:] + wz[:-1]) / 2)[smooth], atol=2e-4)
    fixes = [f for _, f in recs["/gps/fix"]]
    e, n, _ = pymap3d.geodetic2enu([f.lat_deg for f in fixes], [f.lon_deg for f in fixes],
                                   [f.alt_m for f in fixes], 21.30996, -157.8901, 0.0)
    sf = motion.state(np.array([(f.stamp_ns - LOG_START_NS) / 1e9 for f in fixes]))
    np.testing.assert_allclose(e, sf.x, atol=1e-6)
    np.testing.assert_allclose(n, sf.y, atol=1e-6)
    assert all(f.status == 2 for f in fixes)


def test_ins_noise_on_perturbs_only_the_ins(tmp_path: Path, dock_logs: dict[str, Path]) -> None:
    noisy = tmp_path / "noisy.mcap"
    synthesize("robotx2018-dock", noisy, seed=3, duration_s=2.0, ins_noise=True, pattern=COARSE)
    a, b = _read_all(dock_logs["mcap"]), _read_all(noisy)
    np.testing.assert_array_equal(a["/lidar/front/points"][5][1].points, b["/lidar/front/points"][5][1].points)
    import pymap3d

    fa = [f for _, f in a["/gps/fix"]]
    fb = [f for _, f in b["/gps/fix"]]
    ea = np.array(pymap3d.geodetic2enu([f.lat_deg for f in fa], [f.lon_deg for f in fa], 0, 21.30996, -157.8901, 0))
    eb = np.array(pymap3d.geodetic2enu([f.lat_deg for f in fb], [f.lon_deg for f in fb], 0, 21.30996, -157.8901, 0))
    err = np.hypot(*(ea - eb)[:2])
    assert 0.003 < np.median(err) < 0.06  # sigma 2 cm per axis


def test_truth_and_tasks_files(dock_logs: dict[str, Path]) -> None:
    from eval.tasks import load_tasks, task_file_for

    path = dock_logs["mcap"]
    truth = load_truth(truth_file_for(path))
    assert truth.scene == "robotx2018-dock" and truth.seed == 3
    assert {o.id for o in truth.obstacles} >= {"dock", "gate_red", "gate_green"}
    assert truth.trajectory.shape == (20, 4)
    np.testing.assert_allclose(np.diff(truth.trajectory[:, 0]), 0.1)
    speed = np.hypot(*np.diff(truth.trajectory[:, 1:3], axis=0).T) / 0.1
    np.testing.assert_allclose(speed, 1.5, rtol=0.01)
    assert truth.extra["vessel"]["length_m"] == 4.9
    # Requests beyond a 2-second log are dropped; the full-length file has the dock request.
    spec = load_tasks(task_file_for(path))
    assert spec.requests == ()
    assert tuple(spec.topics.lidar) == tuple(m.topic for m in DEFAULT_MOUNTS)
    for fmt in ("ros1", "ros2-db3", "ros2-mcap"):
        assert truth_file_for(dock_logs[fmt]) is not None
        assert task_file_for(dock_logs[fmt]) is not None


def test_truth_save_load_round_trip_and_errors(tmp_path: Path) -> None:
    from eval.errors import InputError

    poly = shapely.Polygon([(0, 0), (2, 0), (2, 1), (0, 1)])
    t = Truth("s", 7, {"lat": 1.0, "lon": 2.0, "alt": 0.0}, (TruthObstacle("a", "buoy", poly, 0.4),),
              np.array([[0.0, 1.0, 2.0, 0.5], [0.1, 1.1, 2.0, 0.6]]), {"notes": "n"})
    save_truth(tmp_path / "x.truth.json", t)
    back = load_truth(tmp_path / "x.truth.json")
    assert back.obstacles[0].polygon.equals(poly) and back.extra == {"notes": "n"}
    np.testing.assert_array_equal(back.trajectory, t.trajectory)
    assert back.pose_at(0.05) == pytest.approx((1.05, 2.0, 0.55))
    assert truth_file_for(tmp_path / "x.mcap") == tmp_path / "x.truth.json"
    assert truth_file_for(tmp_path / "y.mcap") is None
    doc = json.loads((tmp_path / "x.truth.json").read_text())
    doc["obstacles"][0]["polygon"] = [[0, 0], [1, 1]]
    (tmp_path / "bad.truth.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"bad\.truth\.json: obstacles\[0\]"):
        load_truth(tmp_path / "bad.truth.json")
    (tmp_path / "junk.truth.json").write_text("{")
    with pytest.raises(InputError, match="not a readable JSON"):
        load_truth(tmp_path / "junk.truth.json")
    with pytest.raises(InputError, match="no such truth file"):
        load_truth(tmp_path / "missing.truth.json")


# -- scene facts ----------------------------------------------------------------------------


def test_dock_scene_facts() -> None:
    scene = get_scene("robotx2018-dock")
    x, y, h, _ = scene.path.sample(scene.s_at_request_m)
    assert (float(x), float(y)) == pytest.approx(DOCK_START[:2], abs=0.02)
    assert float(h) == pytest.approx(DOCK_START[2], abs=1e-3)
    dock = next(o for o in scene.objects if o.id == "dock").footprint()
    assert dock.area == pytest.approx(16 * 4 + 3.2 * 2)
    goal = shapely.Point(DOCK_GOAL[:2])
    assert dock.distance(goal) == pytest.approx(1.6, abs=1e-6)  # centre of a 3.2 m bay
    # The bay opening is towards -axis: stepping 5 m back along the goal heading leaves the dock.
    gx, gy, gh = DOCK_GOAL
    out = shapely.Point(gx - 5 * np.cos(gh), gy - 5 * np.sin(gh))
    assert dock.convex_hull.contains(goal) and not dock.convex_hull.contains(out)
    assert shapely.LineString([goal, out]).distance(dock) == pytest.approx(1.6, abs=1e-6)
    for oid, pos in (("gate_red", (84, -394)), ("gate_green", (93, -389.5))):
        c = next(o for o in scene.objects if o.id == oid).footprint().centroid
        assert (c.x, c.y) == pytest.approx(pos, abs=0.01)
    assert scene.path_clearance_m() >= 3.0 + 1.2  # hull half-width plus 3 m
    assert scene.path_clearance_m(600.0) >= 3.0


def test_field_scene_facts() -> None:
    scene = get_scene("robotx2018-field")
    assert len([o for o in scene.objects if o.kind == "can"]) == 4
    assert len([o for o in scene.objects if o.kind == "buoy"]) == 20
    union = shapely.union_all(scene.footprints())
    assert scene.path_clearance_m(600.0) >= 2.0 + 1.2
    clear = [shapely.Point(w[:2]).distance(union) for w in FIELD_WAYPOINTS]
    assert len(FIELD_WAYPOINTS) == 10 and min(clear) >= 3.0
    req = scene.requests[0]
    assert req["start"] == pytest.approx(list(FIELD_WAYPOINTS[0]))
    assert len(req["waypoints"]) == 9
    # The vessel has driven the west and middle legs (seen the whole field) before t_s.
    s = np.arange(scene.s_start_m, scene.s_at_request_m, 0.5)
    x, _, _, _ = scene.path.sample(s)
    assert x.min() < -25 and np.any(np.abs(x - 5.3) < 0.01)


def test_fillet_path_is_smooth_and_respects_radius() -> None:
    path = FilletPath.from_vertices([(0, 0), (20, 0), (20, 15), (0, 15)], radius_m=4.0, closed=True)
    assert path.total_length_m == pytest.approx(2 * (12 + 7) + 2 * np.pi * 4)
    s = np.arange(0, path.total_length_m, 0.01)
    x, y, h, k = path.sample(s)
    step = np.hypot(np.diff(x), np.diff(y))
    np.testing.assert_allclose(step, 0.01, atol=1e-6)
    assert np.abs(np.angle(np.exp(1j * np.diff(h)))).max() <= 0.01 / 4.0 + 1e-9
    assert np.abs(k).max() == pytest.approx(0.25)
    with pytest.raises(ValueError, match="too short"):
        FilletPath.from_vertices([(0, 0), (5, 0), (5, 5), (0, 5)], radius_m=4.0, closed=True)


# -- CLI ------------------------------------------------------------------------------------


def test_cli_synth_and_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from eval.cli import main

    out = tmp_path / "f.bag"
    rc = main(["synth", "robotx2018-field", "--duration-s", "0.3",
               "--azimuth-step-deg", "4", "--ins-noise", "off", "-o", str(out)])
    assert rc == 0 and out.is_file()
    assert (tmp_path / "f.tasks.json").is_file() and (tmp_path / "f.truth.json").is_file()
    assert "(ros1," in capsys.readouterr().out  # format inferred from .bag
    assert main(["synth", "robotx2018-field", "--format", "mcap", "-o", str(out)]) == 2  # suffix
    assert main(["synth", "robotx2018-field", "-o", str(tmp_path / "x.txt")]) == 2
    assert main(["synth", "robotx2018-field", "--format", "ros1", "-o", str(out)]) == 2  # exists
    assert "exists already" in capsys.readouterr().err
    assert main(["synth", "robotx2018-dock", "--format", "ros2-db3", "-o", str(tmp_path / "x.db3")]) == 2
    assert main(["synth", "robotx2018-dock", "--duration-s", "-1", "-o", str(tmp_path / "n.mcap")]) == 2
    assert not (tmp_path / "n.mcap").exists()


@pytest.mark.parametrize("fmt", ["ros1", "ros2-db3", "ros2-mcap"])
def test_bag_formats_are_deterministic_too(tmp_path: Path, fmt: str) -> None:
    name = {"ros1": "x.bag", "ros2-db3": "x", "ros2-mcap": "x"}[fmt]
    pat = BeamPattern(az_step_deg=6.0)
    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
        synthesize("robotx2018-field", tmp_path / sub / name, fmt=fmt, seed=1, duration_s=0.5, pattern=pat)
    files = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*") if p.is_file())
    assert len(files) >= 3
    for rel in files:
        assert (tmp_path / "a" / rel).read_bytes() == (tmp_path / "b" / rel).read_bytes(), rel


def test_shipped_dock_log_is_regenerable(tmp_path: Path, data_dir: Path) -> None:
    """data/logs/robotx2018_dock.* comes from `vvplan synth robotx2018-dock --seed 0`: the task
    and truth files match exactly, the log's records match (points to 1 mm)."""
    shipped = data_dir / "logs" / "robotx2018_dock.mcap"
    fresh = tmp_path / "robotx2018_dock.mcap"
    synthesize("robotx2018-dock", fresh, seed=0)
    for suffix in (".tasks.json", ".truth.json"):
        assert fresh.with_suffix(suffix).read_text() == shipped.with_suffix(suffix).read_text()
    from replay.factory import open_log

    with open_log(shipped) as a, open_log(fresh) as b:
        assert {k: v.count for k, v in a.topics().items()} == {k: v.count for k, v in b.topics().items()}
        window = {"topics": ["/lidar/front/points", "/gps/fix"], "start_ns": LOG_START_NS + 59_000_000_000,
                  "stop_ns": LOG_START_NS + 60_000_000_000}
        for (ta, _, ra), (tb, _, rb) in zip(a.messages(**window), b.messages(**window), strict=True):
            assert ta == tb
            if hasattr(ra, "points"):
                np.testing.assert_allclose(ra.points, rb.points, atol=1e-3)
            else:
                assert ra.lat_deg == pytest.approx(rb.lat_deg, abs=1e-9)
