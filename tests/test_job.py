"""The log → pipeline seam (eval/job.py) on logs this project's own conventions do not fit:
topics chosen by message type, the vessel frame found in /tf_static, clocks, pose sources, and
end-to-end replays of VRX-convention logs (synthetic in four formats, plus the independently
generated ../shared/vrx-style-logs/sandisland_nav) with task files that name no topics."""

from __future__ import annotations

import json
import shutil
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from eval.cli import main
from replay import (
    ClockError,
    FrameError,
    LogWarning,
    MissingTopicError,
    StaticTf,
    StaticTransform,
    TopicChoiceError,
    TopicInfo,
    choose_topics,
    find_vessel_frame,
    open_log,
)
from replay.clock import TopicClock, time_base_from
from tests.test_real_logs import REAL, SHARED

SAND = SHARED / "vrx-style-logs" / "sandisland_nav"
needs_sand = pytest.mark.skipif(not (SAND / "tasks.auto.json").is_file(), reason=f"{SAND} absent")
needs_real = pytest.mark.skipif(not (REAL / "MANIFEST.json").is_file(), reason=f"{REAL} absent")
IDENT = (0.0, 0.0, 0.0, 1.0)


# --- topics by message type ----------------------------------------------------------------
def _infos(**types: str) -> dict[str, TopicInfo]:
    full = {"pc": "sensor_msgs/msg/PointCloud2", "fix": "sensor_msgs/msg/NavSatFix",
            "imu": "sensor_msgs/msg/Imu", "odom": "nav_msgs/msg/Odometry",
            "tf": "tf2_msgs/msg/TFMessage", "str": "std_msgs/msg/String"}
    return {name: TopicInfo(name, full[kind], 3, 0, 1) for name, kind in types.items()}


def test_choose_topics_by_type() -> None:
    t = choose_topics(_infos(**{"/b/points": "pc", "/a/points": "pc", "/gps": "fix",
                                "/imu": "imu", "/tf_static": "tf", "/rosout": "str"}))
    assert t.lidar == ("/a/points", "/b/points") and (t.fix, t.imu, t.odom) == ("/gps", "/imu", None)
    t = choose_topics(_infos(**{"/p": "pc", "/odom": "odom"}))
    assert t.odom == "/odom" and t.fix is None
    with pytest.raises(TopicChoiceError, match="/gps1, /gps2"):
        choose_topics(_infos(**{"/p": "pc", "/gps1": "fix", "/gps2": "fix"}))
    with pytest.raises(MissingTopicError, match="no pose source"):
        choose_topics(_infos(**{"/p": "pc", "/imu": "imu"}))
    with pytest.raises(MissingTopicError, match="no lidar"):
        choose_topics(_infos(**{"/gps": "fix"}))
    empty = {"/p": TopicInfo("/p", "sensor_msgs/msg/PointCloud2", 0, None, None)}
    with pytest.raises(MissingTopicError):  # a topic without messages is no candidate
        choose_topics({**empty, **_infos(**{"/gps": "fix"})})


# --- the vessel frame ----------------------------------------------------------------------
def _tree(*edges: tuple[str, str]) -> StaticTf:
    return StaticTf.from_transforms(
        StaticTransform(0, p, c, (1.0, 0.0, 0.0), IDENT) for p, c in edges)


def test_find_vessel_frame() -> None:
    vrx = _tree(("wamv/base_link", "wamv/lidar_wamv_link"), ("wamv/base_link", "wamv/gps_wamv_link"),
                ("wamv/base_link", "wamv/imu_wamv_link"))
    assert find_vessel_frame(vrx, ["wamv/lidar_wamv_link", "wamv/gps_wamv_link"]) == "wamv/base_link"
    # REP 120: base_footprint -> base_link -> mast -> lidar; base_link preferred
    deep = _tree(("base_footprint", "base_link"), ("base_link", "mast"), ("mast", "velodyne"),
                 ("base_link", "gps"))
    assert find_vessel_frame(deep, ["velodyne", "gps"]) == "base_link"
    assert find_vessel_frame(deep, ["velodyne"]) == "base_link"
    # an odometry child frame that the sensors hang from
    assert find_vessel_frame(deep, ["velodyne", "base_link"]) == "base_link"
    # unnamed: the common parent of every sensor
    hull = _tree(("hull", "lidar_a"), ("hull", "lidar_b"), ("world", "hull"))
    assert find_vessel_frame(hull, ["lidar_a", "lidar_b"]) == "hull"
    two = _tree(("boat1/base_link", "l1"), ("boat2/base_link", "l2"))
    with pytest.raises(FrameError, match="separate trees") as exc:
        find_vessel_frame(two, ["l1", "l2"])
    assert "boat1/base_link" in str(exc.value) and "boat2/base_link" in str(exc.value)
    chain = _tree(("a", "b"), ("b", "lidar"), ("a", "gps"), ("b", "imu"))
    assert find_vessel_frame(chain, ["lidar", "imu"]) == "b"
    odd = _tree(("x", "y"), ("y", "s1"), ("x", "s2"), ("y", "s3"))
    assert find_vessel_frame(odd, ["s1", "s3"]) == "y"
    # unnamed frames at different depths: y or x? the task file must say
    odd2 = _tree(("x", "y"), ("y", "z"), ("z", "s1"), ("y", "s2"))
    with pytest.raises(FrameError, match="ambiguous.*y, x"):
        find_vessel_frame(odd2, ["s1", "s2"])
    with pytest.raises(FrameError, match="no sensor frame"):
        find_vessel_frame(StaticTf({}), ["luminar_lidar"])


def test_ambiguous_unnamed_frames_list_the_candidates() -> None:
    # s1 under y, s2 under z, y and z both under x, x under w: x and w are candidates
    tree = _tree(("w", "x"), ("x", "y"), ("x", "z"), ("y", "s1"), ("z", "s2"))
    with pytest.raises(FrameError, match="x, w"):
        find_vessel_frame(tree, ["s1", "s2"])


# --- clocks --------------------------------------------------------------------------------
def test_time_base_rules() -> None:
    s = 1_000_000_000
    same = [TopicClock("/l", 100 * s, 100 * s + 10**8, -(10**8)), TopicClock("/f", 5 * s, 5 * s, 0)]
    tb = time_base_from(same)
    assert tb.kind == "header" and tb.identity
    sim = [TopicClock("/l", 12 * s, 1_700_000_000 * s, 12 * s - 1_700_000_000 * s),
           TopicClock("/f", 12 * s, 1_700_000_000 * s, 12 * s - 1_700_000_000 * s + 10**8)]
    tb = time_base_from(sim)
    assert tb.kind == "header" and not tb.identity
    assert abs(tb.stamp(12 * s, 0) - 1_700_000_000 * s) <= 10**8
    two = [TopicClock("/l", 1_583_971_570 * s, 1_604_515_190 * s, -20_543_620 * s),
           TopicClock("/o", 60 * s, 1_604_515_197 * s, 60 * s - 1_604_515_197 * s)]
    tb = time_base_from(two)
    assert tb.kind == "log" and "two clocks" in tb.note and "2020-03-12" in tb.note
    assert tb.stamp(123, 456) == 456


# --- end to end: VRX-convention logs -------------------------------------------------------
VRX_D_MIN = 1.4
FORMATS = {"mcap": "vrx.mcap", "ros1": "vrx.bag", "ros2-db3": "vrx_db3", "ros2-mcap": "vrx_r2mcap"}


@pytest.fixture(scope="module")
def vrx_logs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The VRX-suite dock log (70 s, request at t_s 60) in all four formats.

    These tests are about the log seam, not about perception accuracy, so the task plans with
    d_min 1.4 m instead of the paper's 1.5 m: the bay is 3.2 m wide, 1.5 m leaves 0.1 m a side,
    and one 16-beam lidar's conservative planning polygons use all of it (seeds 1-8 end no_path
    at 1.5 m; README "Known limitations")."""
    from eval.synth import synthesize
    from eval.tasks import task_file_for

    d = tmp_path_factory.mktemp("vrx_e2e")
    out = {}
    for fmt, name in FORMATS.items():
        synthesize("robotx2018-dock", d / name, fmt=fmt, seed=5, suite="vrx")
        tasks = task_file_for(d / name)
        doc = json.loads(tasks.read_text())
        doc["params"]["d_min"] = VRX_D_MIN
        tasks.write_text(json.dumps(doc, indent=1))
        out[fmt] = d / name
    return out


def _replay(log: Path, out: Path, *extra: str) -> tuple[int, dict[str, Any]]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        rc = main(["replay", str(log), "--out", str(out), "--no-recording", *extra])
    metrics = json.loads((out / "metrics.json").read_text()) if (out / "metrics.json").exists() else {}
    return rc, metrics


def _assert_good_dock_plan(metrics: dict[str, Any]) -> None:
    plan = metrics["plans"]["dock"]
    assert plan["status"] in ("optimal", "interrupted") and plan["cost_m"] is not None
    assert plan["check"]["ok"] is True
    assert plan["truth_check"]["ok"] is True  # >= 1.2 m from the TRUE obstacles


@pytest.mark.parametrize("fmt", list(FORMATS))
def test_vrx_log_replays_with_no_topics_or_frames(vrx_logs: dict[str, Path], tmp_path: Path,
                                                  fmt: str) -> None:
    from eval.tasks import load_tasks, task_file_for

    log = vrx_logs[fmt]
    spec = load_tasks(task_file_for(log))
    assert spec.topics is None and spec.vessel_frame is None and spec.extrinsics is None
    rc, metrics = _replay(log, tmp_path / "run")
    assert rc == 0, metrics
    info = metrics["log"]
    assert info["topics_source"] == "auto (by message type)"
    assert info["topics"]["lidar"] == ["/wamv/sensors/lidars/lidar_wamv_sensor/points"]
    assert info["vessel_frame"] == "wamv/base_link"
    assert info["time_base"]["kind"] == "header" and info["pose_source"] == "fix + imu"
    _assert_good_dock_plan(metrics)


def _rewrite(src: Path, dst: Path, edit: Any) -> None:
    """Copy a log record by record (same log times) through `edit(topic, t_ns, rec, i)`, which
    returns the record to write, or (new topic, record), or None to drop it."""
    from replay.types import Attitude, LidarScan, NavFix, Odometry
    from replay.writers import open_writer

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        with open_log(src) as r, open_writer(dst, "mcap") as w:
            tfs: list[StaticTransform] = []
            tf_t = 0
            for i, (topic, t_ns, rec) in enumerate(r.messages()):
                if isinstance(rec, StaticTransform):
                    tfs.append(rec)
                    tf_t = t_ns
                    continue
                if tfs:
                    w.write_static_tf(tfs, log_time_ns=tf_t)
                    tfs = []
                rec = edit(topic, t_ns, rec, i)
                if rec is None:
                    continue
                if isinstance(rec, tuple):
                    topic, rec = rec
                if isinstance(rec, LidarScan):
                    w.write_scan(topic, rec, log_time_ns=t_ns)
                elif isinstance(rec, NavFix):
                    w.write_fix(topic, rec, log_time_ns=t_ns)
                elif isinstance(rec, Attitude):
                    w.write_attitude(topic, rec, log_time_ns=t_ns)
                elif isinstance(rec, Odometry):
                    w.write_odometry(topic, rec, log_time_ns=t_ns)
    for suffix in (".tasks.json", ".truth.json"):
        shutil.copy(src.with_suffix(suffix), dst.with_suffix(suffix))


def test_damaged_vrx_logs_still_plan_with_warnings(vrx_logs: dict[str, Path], tmp_path: Path) -> None:
    from dataclasses import replace

    from replay.types import Attitude, LidarScan

    src = vrx_logs["mcap"]
    # 1. NaN points (a driver that does not drop invalid returns) and reversed IMU stamps
    rng = np.random.default_rng(1)

    def edit(topic: str, t_ns: int, rec: Any, i: int) -> Any:
        if isinstance(rec, LidarScan) and len(rec.points):
            nan = np.full((5, rec.points.shape[1]), np.nan, dtype=np.float32)
            return replace(rec, points=np.vstack([rec.points, nan])[rng.permutation(len(rec.points) + 5)])
        if isinstance(rec, Attitude) and 1000 <= i < 1010:
            return replace(rec, stamp_ns=rec.stamp_ns - 30_000_000)  # a few out of order
        return rec

    damaged = tmp_path / "nan_rev.mcap"
    _rewrite(src, damaged, edit)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        with open_log(damaged) as r:
            scans = [rec for _, _, rec in r.messages(topics=["/wamv/sensors/lidars/lidar_wamv_sensor/points"])]
    assert all(np.isfinite(s.points).all() for s in scans)  # NaN rows dropped on read
    rc, metrics = _replay(damaged, tmp_path / "run1")
    assert rc == 0
    warns = "\n".join(metrics["log"]["warnings"])
    assert "header stamp goes backwards" in warns and "non-increasing" in warns
    _assert_good_dock_plan(metrics)
    # 2. one flipped bit inside a chunk: that chunk (~2 s) is skipped, the rest replays
    from mcap.reader import make_reader

    flipped = tmp_path / "flip.mcap"
    shutil.copy(src, flipped)
    for suffix in (".tasks.json", ".truth.json"):
        shutil.copy(src.with_suffix(suffix), flipped.with_suffix(suffix))
    with flipped.open("rb") as fh:
        chunks = make_reader(fh).get_summary().chunk_indexes
    ci = chunks[len(chunks) // 3]  # about t = 23 s
    data = bytearray(flipped.read_bytes())
    data[ci.chunk_start_offset + ci.chunk_length // 2] ^= 0x04
    flipped.write_bytes(bytes(data))
    rc, metrics = _replay(flipped, tmp_path / "run2")
    assert rc == 0
    assert any("damaged chunk" in w for w in metrics["log"]["warnings"])
    _assert_good_dock_plan(metrics)


def _copy_bag(src: Path, dst: Path) -> None:
    if src.is_dir():
        shutil.copytree(src, dst)
    else:
        shutil.copy(src, dst)
    for suffix in (".tasks.json", ".truth.json"):
        name = (src.name + suffix) if src.is_dir() else src.with_suffix(suffix).name
        target = (dst.name + suffix) if dst.is_dir() else dst.with_suffix(suffix).name
        shutil.copy(src.with_name(name), dst.with_name(target))


@pytest.mark.parametrize("fmt", ["ros2-db3", "ros1"])
def test_bit_flip_in_sqlite_and_ros1_vrx_logs_still_plans(vrx_logs: dict[str, Path], tmp_path: Path,
                                                          fmt: str) -> None:
    """One flipped bit a third of the way in: a .db3 b-tree page (its rows are skipped), a ROS1
    record header (that record is skipped)."""
    import re

    dst = tmp_path / vrx_logs[fmt].name
    _copy_bag(vrx_logs[fmt], dst)
    f = next(dst.glob("*.db3")) if dst.is_dir() else dst
    data = bytearray(f.read_bytes())
    if fmt == "ros2-db3":
        page = len(data) // 4096 // 3
        data[page * 4096] ^= 0x10  # the page type byte
    else:
        ops = [m.start() for m in re.finditer(b"op=", bytes(data))]
        data[ops[len(ops) // 3] + 1] ^= 0x80
    f.write_bytes(bytes(data))
    rc, metrics = _replay(dst, tmp_path / "run")
    assert rc == 0
    warns = "\n".join(metrics["log"]["warnings"])
    assert "damaged" in warns, warns
    _assert_good_dock_plan(metrics)


def _odometry_only(src: Path, dst: Path) -> None:
    """The VRX log with its fix + imu replaced by 50 Hz nav_msgs/Odometry (local ENU about the
    same datum, child frame wamv/base_link), as a robot_localization output would be."""
    from eval.tasks import load_tasks
    from replay.posetrack import PoseTrack
    from replay.types import Attitude, NavFix, Odometry

    datum = load_tasks(src.with_suffix(".tasks.json")).datum  # odom frame origin = the datum
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        with open_log(src) as r:
            track = PoseTrack.from_log(r, fix_topic="/wamv/sensors/gps/gps/fix",
                                       imu_topic="/wamv/sensors/imu/imu/data", datum=datum,
                                       vessel_frame="wamv/base_link")

    def edit(topic: str, t_ns: int, rec: Any, i: int) -> Any:
        if isinstance(rec, NavFix):
            return None
        if isinstance(rec, Attitude):
            m = track.world_from_vessel(rec.stamp_ns)
            if m is None:
                return None
            from replay.rotation import matrix_to_quat

            q = matrix_to_quat(m[:3, :3])
            return "/odometry/filtered", Odometry(
                rec.stamp_ns, "odom", "wamv/base_link", float(m[0, 3]), float(m[1, 3]),
                float(m[2, 3]), *(float(c) for c in q))
        return rec

    _rewrite(src, dst, edit)


def test_odometry_only_works_in_replay_perceive_and_eval(vrx_logs: dict[str, Path], tmp_path: Path,
                                                        capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "odom.mcap"
    _odometry_only(vrx_logs["mcap"], log)
    with open_log(log) as r:
        assert not any("NavSatFix" in t.msgtype or "Imu" in t.msgtype for t in r.topics().values())
    rc, metrics = _replay(log, tmp_path / "run")
    assert rc == 0 and metrics["log"]["pose_source"] == "odometry"
    _assert_good_dock_plan(metrics)
    out = tmp_path / "map.geojson"
    assert main(["perceive", str(log), "--at", "60", "-o", str(out), "-q"]) == 0
    assert len(json.loads(out.read_text())["features"]) >= 5
    rc = main(["perceive", str(log), "--at", "60", "-o", str(tmp_path / "e.geojson"), "--eval", "-q"])
    assert rc == 0
    ev = json.loads((tmp_path / "e.geojson").read_text())["evaluation"]
    assert ev["recall"] >= 0.8


def test_fix_alone_replays_with_a_course_over_ground_warning(vrx_logs: dict[str, Path],
                                                             tmp_path: Path) -> None:
    from eval.formats.truth import load_truth
    from eval.job import open_job
    from replay.types import Attitude

    log = tmp_path / "fixonly.mcap"
    _rewrite(vrx_logs["mcap"], log, lambda topic, t, rec, i: None if isinstance(rec, Attitude) else rec)
    # the heading from the course over ground follows the true yaw (it lags in turns)
    traj = np.asarray(load_truth(log.with_suffix(".truth.json")).trajectory)
    with open_job(log) as job:
        s = job.track.sample((job.start_ns + traj[:, 0] * 1e9).astype(np.int64))
    err = np.degrees(np.abs(np.angle(np.exp(1j * (s.yaw_rad - traj[:, 3])))))[s.valid]
    assert s.valid.mean() > 0.95 and np.median(err) < 3.0
    rc, metrics = _replay(log, tmp_path / "run")
    assert metrics["log"]["pose_source"].startswith("fix alone")
    assert any("course over ground" in w for w in metrics["log"]["warnings"])
    # A heading wrong by degrees in turns smears the dock at 60-80 m: the plan (or the
    # planner's honest refusal, e.g. invalid_goal) is reported, never a crash.
    assert rc in (0, 1, 3) and metrics["plans"]["dock"]["status"] is not None


def test_task_vessel_frame_and_missing_lidar_transform(vrx_logs: dict[str, Path], tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    from eval.job import open_job

    log = vrx_logs["mcap"]
    doc = json.loads(log.with_suffix(".tasks.json").read_text())
    tasks = tmp_path / "t.json"
    tasks.write_text(json.dumps({**doc, "vessel_frame": "wamv/base_link"}))
    with open_job(log, tasks_path=tasks) as job:
        assert job.vessel_frame_source == "task file"
        assert job.vessel_from_sensor("wamv/lidar_wamv_link")[:3, 3].tolist() == [0.7, 0.0, 1.8]
    # a vessel frame the lidar does not hang from: one line naming the lidar frame, exit 2
    tasks.write_text(json.dumps({**doc, "vessel_frame": "wamv/gps_wamv_link_typo"}))
    assert main(["replay", str(log), "--tasks", str(tasks), "--out", str(tmp_path / "r"),
                 "--no-recording"]) == 2
    err = capsys.readouterr().err.strip()
    assert "wamv/lidar_wamv_link" in err and err.count("\n") == 0
    # extrinsics supply a transform the log lacks
    ext = {"wamv/lidar_wamv_link": {"parent": "hull", "translation": [0.7, 0, 1.8]}}
    tasks.write_text(json.dumps({**doc, "vessel_frame": "hull", "extrinsics": ext}))
    with open_job(log, tasks_path=tasks) as job:
        assert job.vessel_frame == "hull"
        assert any("no static transform to 'hull'" in w for w in job.warnings)  # gps/imu frames


@needs_sand
def test_sandisland_nav_replays_with_tasks_auto(tmp_path: Path) -> None:
    """An independently generated VRX-style log (ros2 mcap bag, GPS dropout, sim noise), task
    file without topics or frames: a plan that keeps 1.2 m from the true obstacles, starting
    at the true vessel pose."""
    from eval.formats.plans import load_scenario
    from eval.judges.check import check_plan

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        rc = main(["replay", str(SAND / "sandisland_nav_mcap"), "--tasks", str(SAND / "tasks.auto.json"),
                   "--out", str(tmp_path / "run"), "--no-recording"])
    assert rc == 0
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["log"]["vessel_frame"] == "wamv/base_link"
    assert metrics["log"]["topics"]["fix"] == "/wamv/sensors/gps/gps/fix"
    truth = json.loads((SAND / "truth.json").read_text())
    plan_path = tmp_path / "run" / "plans" / "channel_far_end.json"
    plan = json.loads(plan_path.read_text())
    assert plan["status"] in ("optimal", "interrupted")
    want = truth["requests"][0]["vessel_pose_at_t"]
    assert np.hypot(plan["start"][0] - want[0], plan["start"][1] - want[1]) < 0.6
    assert abs(np.angle(np.exp(1j * (plan["start"][2] - want[2])))) < np.radians(3)
    from shapely.geometry import Polygon

    scenario = load_scenario(plan_path)  # a replay plan file embeds its scenario
    res = check_plan(scenario, plan, min_clearance_m=1.2,
                     obstacles=[Polygon(o["polygon"]) for o in truth["obstacles"]])
    assert res.ok, res.violations[:3]


@needs_real
def test_two_clock_bag_ends_with_a_message_not_a_plan(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    """ros1_embag_test: the lidar is stamped 2020-03-12, the odometry 1970-01-01T00:01, and on
    log time the scans end before the poses begin. With an explicit start, replay used to
    report an optimal plan on an empty map."""
    bag = REAL / "ros1_embag_test" / "test.bag"
    tasks = tmp_path / "embag.tasks.json"
    tasks.write_text(json.dumps({
        "extrinsics": {"luminar_lidar": {"parent": "base_link", "translation": [0, 0, 1.5]}},
        "params": {"budget_ms": 100},
        "requests": [{"name": "go", "t_s": 0.3, "start": [0, 0, 0], "goal": [20, 0, 0]}],
    }))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        rc = main(["replay", str(bag), "--tasks", str(tasks), "--out", str(tmp_path / "run"),
                   "--no-recording"])
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0
    assert "two clocks" in err and "2020-03-12" in err and "1970-01-01T00:01" in err
    assert not (tmp_path / "run" / "plans" / "go.json").exists()
    with pytest.raises(ClockError):
        from eval.job import open_job

        with open_job(bag, tasks_path=tasks) as job:
            list(job.posed_scans())
            job.check_scans_before(job.end_ns, what="end")


def test_info_shows_the_auto_roles(vrx_logs: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["info", str(vrx_logs["ros1"]), "--json"]) == 0
    roles = json.loads(capsys.readouterr().out)["roles"]
    assert roles["topics"]["imu"] == "/wamv/sensors/imu/imu/data"
    assert roles["vessel_frame"] == "wamv/base_link" and roles["time_base"]["kind"] == "header"


def test_vrx_preset_and_no_task_file_in_perceive(vrx_logs: dict[str, Path], tmp_path: Path) -> None:
    """`"topics": "vrx"` used to stop with "no static transform from 'wamv/lidar_wamv_link' to
    'base_link'": the preset's vessel frame is honoured; without a task file perceive chooses
    topics and frames itself."""
    from eval.job import open_job

    log = tmp_path / "v.mcap"
    shutil.copy(vrx_logs["mcap"], log)
    doc = json.loads(vrx_logs["mcap"].with_suffix(".tasks.json").read_text())
    tasks = tmp_path / "preset.json"
    tasks.write_text(json.dumps({**doc, "topics": "vrx"}))
    with open_job(log, tasks_path=tasks) as job:
        assert job.topics_source == "task file" and job.vessel_frame == "wamv/base_link"
    a, b = tmp_path / "a.geojson", tmp_path / "b.geojson"
    assert main(["perceive", str(log), "--tasks", str(tasks), "--at", "30", "-o", str(a), "-q"]) == 0
    assert main(["perceive", str(log), "--at", "30", "-o", str(b), "-q"]) == 0  # no task file
    from shapely.geometry import shape

    fa, fb = (json.loads(p.read_text())["features"] for p in (a, b))
    # same topics and frames, the same obstacles; without a task file the datum is the first
    # fix, so the map is shifted (and rasterised on a shifted grid)
    assert len(fa) == len(fb) >= 3
    area_a = sum(shape(f["geometry"]).area for f in fa)
    area_b = sum(shape(f["geometry"]).area for f in fb)
    assert abs(area_a - area_b) < 0.15 * area_a
