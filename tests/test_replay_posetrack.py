"""PoseTrack: WGS-84 -> ENU, lever arm, slerp, dropouts, odometry; StaticTf lookups."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pymap3d as pm
import pytest
from test_replay_logs import GPS_LEVER_ARM_M, LAT0, LON0, T0_NS, true_pose, write_log, yaw_quat

from replay import (
    Attitude,
    Datum,
    LogError,
    NavFix,
    Odometry,
    PoseTrack,
    StaticTf,
    StaticTransform,
    open_log,
)
from replay.tf import quat_from_rpy

DATUM = Datum(LAT0, LON0, 0.0)
S = 1_000_000_000


def _fixes(times_s: np.ndarray, xy: np.ndarray, *, status: int = 2) -> list[NavFix]:
    lat, lon, alt = pm.enu2geodetic(xy[:, 0], xy[:, 1], np.zeros(len(xy)), LAT0, LON0, 0.0)
    return [
        NavFix(T0_NS + int(round(t * S)), "gps", float(a), float(b), float(c), status)
        for t, a, b, c in zip(times_s, lat, lon, alt, strict=True)
    ]


def _atts(times_s: np.ndarray, yaw: np.ndarray, frame: str = "imu") -> list[Attitude]:
    return [
        Attitude(T0_NS + int(round(t * S)), frame, *yaw_quat(float(y)))
        for t, y in zip(times_s, yaw, strict=True)
    ]


@pytest.mark.parametrize("fmt", ["mcap", "ros1"])
def test_track_from_log_recovers_true_poses(tmp_path: Path, fmt: str) -> None:
    path, _ = write_log(tmp_path / "log", fmt, duration_s=3.0)
    with open_log(path) as reader:
        track = PoseTrack.from_log(reader, fix_topic="/gps/fix", imu_topic="/imu/data", datum=DATUM)
    t_s = np.linspace(0.0, 3.2, 65)
    s = track.sample(T0_NS + np.round(t_s * S).astype(np.int64))
    assert s.valid[t_s <= 2.9 + 1e-9].all()  # last fix at 2.9 s
    assert not s.valid[t_s > 2.9 + 1e-9].any()  # no extrapolation past the last fix
    x, y, yaw = true_pose(t_s)  # type: ignore[arg-type]
    v = s.valid
    # lever arm (-0.5, 0.2, 1.5) removed: the base_link track is exact to float precision
    np.testing.assert_allclose(s.x[v], np.asarray(x)[v], atol=1e-6)
    np.testing.assert_allclose(s.y[v], np.asarray(y)[v], atol=1e-6)
    np.testing.assert_allclose(s.yaw_rad[v], np.asarray(yaw)[v], atol=1e-9)
    np.testing.assert_allclose(s.z[v], 0.0, atol=1e-4)  # earth curvature at a few metres
    assert track.dropouts == [] and track.warnings == []


def test_lever_arm_is_ignored_without_tf(tmp_path: Path) -> None:
    path, _ = write_log(tmp_path / "log", "mcap")
    with open_log(path) as reader:
        track = PoseTrack.from_log(
            reader, fix_topic="/gps/fix", imu_topic="/imu/data", datum=DATUM, tf_topic=None
        )
    p = track.pose_at(T0_NS)
    assert p is not None
    assert (p.x, p.y) == pytest.approx(GPS_LEVER_ARM_M[:2], abs=1e-6)  # antenna position at yaw 0


def test_default_datum_is_first_valid_fix() -> None:
    t = np.arange(0, 5, 0.1)
    xy = np.column_stack([10 + t, 20 - t])
    fixes = _fixes(t, xy)
    bad = NavFix(T0_NS - S, "gps", 0.0, 0.0, 0.0, -1)  # no fix: ignored
    track = PoseTrack.from_records([bad, *fixes], _atts(t, np.zeros_like(t)))
    assert track.datum.lat_deg == fixes[0].lat_deg and track.datum.lon_deg == fixes[0].lon_deg
    p = track.pose_at(T0_NS)
    assert p is not None and (p.x, p.y) == pytest.approx((0.0, 0.0), abs=1e-9)
    assert any("status < 0" in w for w in track.warnings)


def test_dropouts_are_flagged_and_never_interpolated() -> None:
    t = np.arange(0, 10, 0.1)
    keep = (t < 3.0) | (t > 5.0)
    xy = np.column_stack([t, np.zeros_like(t)])
    track = PoseTrack.from_records(
        _fixes(t[keep], xy[keep]), _atts(t, np.zeros_like(t)), datum=DATUM, max_gap_s=1.0
    )
    assert len(track.dropouts) == 1
    a, b = track.dropouts[0]
    assert (a - T0_NS) / S == pytest.approx(2.9) and (b - T0_NS) / S == pytest.approx(5.1)
    q = T0_NS + (np.array([-0.5, 0.0, 2.9, 3.5, 5.0, 5.1, 9.9, 10.5]) * S).astype(np.int64)
    s = track.sample(q)
    assert s.valid.tolist() == [False, True, True, False, False, True, True, False]
    assert np.isnan(s.x[~s.valid]).all()
    assert track.pose_at(int(q[3])) is None and track.world_from_vessel(int(q[3])) is None
    assert track.in_dropout(int(q[3]))
    # a short gap (0.5 s < max_gap_s) is interpolated linearly
    keep2 = (t < 3.0) | (t > 3.4)
    track2 = PoseTrack.from_records(
        _fixes(t[keep2], xy[keep2]), _atts(t, np.zeros_like(t)), datum=DATUM
    )
    p = track2.pose_at(T0_NS + int(3.2 * S))
    assert track2.dropouts == [] and p is not None and p.x == pytest.approx(3.2, abs=1e-6)


def test_yaw_interpolates_the_short_way_round() -> None:
    t = np.array([0.0, 1.0])
    fixes = _fixes(t, np.zeros((2, 2)))
    track = PoseTrack.from_records(
        fixes, _atts(t, np.array([np.pi - 0.1, -np.pi + 0.1])), datum=DATUM
    )
    p = track.pose_at(T0_NS + S // 2)
    assert p is not None and abs(abs(p.yaw_rad) - np.pi) < 1e-9  # through +-pi, not through 0
    p = track.pose_at(T0_NS + S // 4)
    assert p is not None and p.yaw_rad == pytest.approx(np.pi - 0.05)


def test_sample_is_vectorised_and_matches_pose_at() -> None:
    rng = np.random.default_rng(3)
    t = np.arange(0, 60, 0.05)
    xy = np.column_stack([np.cos(t / 10) * 50, np.sin(t / 10) * 50])
    yaw = np.unwrap(t / 10 + np.pi / 2)
    track = PoseTrack.from_records(_fixes(t, xy), _atts(t, yaw), datum=DATUM)
    q = T0_NS + rng.integers(0, 59 * S, 10_000)
    s = track.sample(q)
    assert s.valid.all() and len(s) == 10_000
    for k in (0, 17, 9_999):
        p = track.pose_at(int(q[k]))
        assert p is not None
        assert (p.x, p.y, p.yaw_rad) == pytest.approx((s.x[k], s.y[k], s.yaw_rad[k]))
        np.testing.assert_allclose(track.world_from_vessel(int(q[k])), p.matrix(), atol=1e-12)
    mats, ok = track.world_from_vessel_many(q[:5])
    assert mats.shape == (5, 4, 4) and ok.all()
    # on the circle of radius 50 m the chord error of 5 cm sampling is < 1 mm
    r = np.hypot(s.x, s.y)
    assert np.abs(r - 50.0).max() < 1e-3


def test_roll_pitch_and_imu_mounting() -> None:
    t = np.arange(0, 2, 0.1)
    fixes = _fixes(t, np.zeros((len(t), 2)))
    q_wb = np.array(quat_from_rpy(0.02, -0.01, 0.7))
    # the IMU is mounted yawed 90 deg on the vessel: q_world_imu = q_world_base * q_base_imu
    q_bi = np.array(quat_from_rpy(0.0, 0.0, np.pi / 2))
    from replay.rotation import quat_multiply

    q_wi = quat_multiply(q_wb[None], q_bi[None])[0]
    atts = [Attitude(T0_NS + int(x * S), "imu", *map(float, q_wi)) for x in t]
    tf = StaticTf.from_transforms(
        [StaticTransform(0, "base_link", "imu", (0.0, 0.0, 0.0), tuple(map(float, q_bi)))]
    )  # type: ignore[arg-type]
    p = PoseTrack.from_records(fixes, atts, datum=DATUM, tf=tf).pose_at(T0_NS + S)
    assert p is not None
    assert (p.roll_rad, p.pitch_rad, p.yaw_rad) == pytest.approx((0.02, -0.01, 0.7), abs=1e-9)
    p0 = PoseTrack.from_records(fixes, atts, datum=DATUM).pose_at(T0_NS + S)
    assert p0 is not None and p0.yaw_rad == pytest.approx(
        0.7 + np.pi / 2, abs=1e-3
    )  # unmounted: off by 90 deg


def test_odometry_track(tmp_path: Path) -> None:
    path, _ = write_log(tmp_path / "log", "ros2-db3")
    with open_log(path) as reader:
        track = PoseTrack.from_log(reader, fix_topic=None, odom_topic="/odom")
    p = track.pose_at(T0_NS + S)
    x, y, yaw = true_pose(1.0)
    assert p is not None and (p.x, p.y, p.yaw_rad) == pytest.approx((x, y, yaw), abs=1e-9)
    odo = [
        Odometry(T0_NS + k * S, "odom", "base_link", float(k), 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
        for k in range(3)
    ]
    track = PoseTrack.from_records([], [], odometry=odo)
    p = track.pose_at(T0_NS + S // 2)
    assert p is not None and p.x == pytest.approx(0.5)


def test_non_increasing_stamps_are_dropped_with_a_warning() -> None:
    t = np.arange(0, 3, 0.1)
    fixes = _fixes(t, np.column_stack([t, t]))
    fixes.insert(10, fixes[3])  # a stale repeat
    track = PoseTrack.from_records(fixes, _atts(t, np.zeros_like(t)), datum=DATUM)
    assert track.n_fixes == len(t)
    assert any("non-increasing" in w for w in track.warnings)


def test_track_errors_name_the_problem(tmp_path: Path) -> None:
    with pytest.raises(LogError, match="orientation"):  # one fix: no course over ground
        PoseTrack.from_records(_fixes(np.arange(1.0), np.zeros((1, 2))), [], datum=DATUM)
    with pytest.raises(LogError, match="position"):
        PoseTrack.from_records([], _atts(np.arange(3.0), np.zeros(3)))
    path, _ = write_log(tmp_path / "log", "mcap")
    with open_log(path) as reader, pytest.raises(LogError, match="/nope"):
        PoseTrack.from_log(reader, fix_topic="/nope", imu_topic="/imu/data")


def test_static_tf_chains_and_inverts(tmp_path: Path) -> None:
    path, _ = write_log(tmp_path / "log", "ros1")
    with open_log(path) as reader:
        tf = StaticTf.from_log(reader)
    assert tf.frames == {"base_link", "lidar_front", "gps", "imu"}
    m = tf.lookup("base_link", "lidar_front")
    np.testing.assert_allclose(m[:3, 3], (1.5, 0.0, 1.2))
    m2 = tf.lookup("lidar_front", "gps")  # gps -> base_link -> lidar_front
    p_gps = np.array([0.0, 0.0, 0.0, 1.0])
    np.testing.assert_allclose(m2 @ p_gps, [-0.5 - 1.5, 0.2, 1.5 - 1.2, 1.0], atol=1e-12)
    np.testing.assert_allclose(tf.lookup("gps", "lidar_front") @ m2, np.eye(4), atol=1e-12)
    # a rotated chain: base -> mast (yaw 90 deg, 1 m up) -> cam (1 m forward on the mast)
    q = quat_from_rpy(0.0, 0.0, np.pi / 2)
    tf2 = StaticTf.from_transforms(
        [
            StaticTransform(0, "base_link", "mast", (0.0, 0.0, 1.0), q),
            StaticTransform(0, "mast", "cam", (1.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)),
        ]
    )
    np.testing.assert_allclose(tf2.lookup("base_link", "cam")[:3, 3], (0.0, 1.0, 1.0), atol=1e-12)
    with pytest.raises(LogError, match="'cam'.*'nowhere'|'nowhere'.*'cam'"):
        tf2.lookup("nowhere", "cam")
    ext = StaticTf.from_extrinsics(
        {"lidar_x": {"parent": "base_link", "translation": [1, 2, 3], "rpy_rad": [0, 0, 0]}}
    )
    np.testing.assert_allclose(ext.lookup("base_link", "lidar_x")[:3, 3], (1, 2, 3))


def test_fix_alone_gives_heading_from_course_over_ground() -> None:
    """Fixes only (no Imu, no Odometry): yaw = course over ground, with a warning."""
    t = np.arange(0, 20, 0.1)
    yaw_true = 0.3 + 0.05 * t  # a slow left turn at 1.5 m/s
    x = np.cumsum(1.5 * 0.1 * np.cos(yaw_true))
    y = np.cumsum(1.5 * 0.1 * np.sin(yaw_true))
    track = PoseTrack.from_records(_fixes(t, np.column_stack([x, y])), [], datum=DATUM)
    assert any("course over ground" in w for w in track.warnings)
    s = track.sample(np.array([T0_NS + int(v * 1e9) for v in (2.0, 10.0, 15.0)], dtype=np.int64))
    assert s.valid.all()
    err = np.angle(np.exp(1j * (s.yaw_rad - (0.3 + 0.05 * np.array([2.0, 10.0, 15.0])))))
    assert np.abs(err).max() < 0.05  # the chord lags/leads by half its length at most
    # stopped at the end: the heading is held, not NaN or 0
    x2 = np.concatenate([x, np.full(20, x[-1])])
    y2 = np.concatenate([y, np.full(20, y[-1])])
    t2 = np.arange(len(x2)) * 0.1
    held = PoseTrack.from_records(_fixes(t2, np.column_stack([x2, y2])), [], datum=DATUM)
    last = held.pose_at(T0_NS + int(round(t2[-1] * 1e9)))
    assert last is not None and abs(last.yaw_rad - yaw_true[-1]) < 0.1
