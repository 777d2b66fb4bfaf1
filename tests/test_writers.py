"""replay.writers: every format round-trips through replay.open_log (exact float32 points, fixes,
attitudes, static TF); plain MCAP is byte-deterministic; misuse raises WriterError."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from replay.types import Attitude, LidarScan, NavFix, StaticTransform
from replay.writers import FORMATS, WriterError, open_writer, pack_points

T0 = 1_700_000_000_000_000_000
NAMES = {"mcap": "log.mcap", "ros1": "log.bag", "ros2-db3": "log_db3", "ros2-mcap": "log_r2mcap"}


def _values(seed: int = 1):
    rng = np.random.default_rng(seed)
    scans = []
    for i, n in enumerate((0, 1, 57, 300)):
        pts = rng.normal(0, 20, size=(n, 4)).astype(np.float32)
        pts[:, 3] = rng.uniform(0, 255, n).astype(np.float32)
        scans.append(LidarScan(T0 + i * 100_000_000, "lidar_front", "/lidar/front/points", pts))
    fixes = [
        NavFix(T0 + i * 50_000_000, "gps", 21.30996 + i * 1e-7, -157.8901 - i * 2e-7, 0.1 * i, 2,
               (4e-4, 0, 0, 0, 4e-4, 0, 0, 0, 1.6e-3))
        for i in range(7)
    ]
    q = rng.normal(size=(9, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    atts = [Attitude(T0 + i * 20_000_000, "imu", *map(float, q[i]), 0.01 * i) for i in range(9)]
    tfs = [
        StaticTransform(T0, "base_link", "lidar_front", (2.2, 0.0, 1.05), (0.0, 0.0, 0.0, 1.0)),
        StaticTransform(T0, "base_link", "lidar_port", (0.3, 1.0, 0.95), (0.0, 0.0, 0.70710678, 0.70710678)),
    ]
    return scans, fixes, atts, tfs


def _write(path: Path, fmt: str, seed: int = 1) -> None:
    scans, fixes, atts, tfs = _values(seed)
    events = [(s.stamp_ns, 3, s) for s in scans] + [(f.stamp_ns, 1, f) for f in fixes]
    events += [(a.stamp_ns, 2, a) for a in atts]
    with open_writer(path, fmt) as w:
        w.write_static_tf(tfs)
        for _, _, v in sorted(events, key=lambda e: (e[0], e[1])):
            if isinstance(v, LidarScan):
                w.write_scan(v.topic, v, ring=np.arange(len(v.points), dtype=np.uint16) % 16)
            elif isinstance(v, NavFix):
                w.write_fix("/gps/fix", v)
            else:
                w.write_attitude("/imu/data", v)


@pytest.mark.parametrize("fmt", FORMATS)
def test_round_trip_through_open_log(tmp_path: Path, fmt: str) -> None:
    from replay.factory import open_log

    path = tmp_path / NAMES[fmt]
    _write(path, fmt)
    scans, fixes, atts, tfs = _values()
    got: dict[str, list] = {}
    with open_log(path) as r:
        assert set(r.topics()) == {"/tf_static", "/lidar/front/points", "/gps/fix", "/imu/data"}
        for topic, t_ns, rec in r.messages():
            got.setdefault(topic, []).append((t_ns, rec))
    # Scans: exact float32 values and stamps (header stamp == log time).
    assert len(got["/lidar/front/points"]) == len(scans)
    for (t_ns, rec), want in zip(got["/lidar/front/points"], scans, strict=True):
        assert t_ns == want.stamp_ns == rec.stamp_ns
        assert rec.frame_id == "lidar_front"
        assert rec.points.dtype == np.float32
        np.testing.assert_array_equal(rec.points[:, :4], want.points)
    for (_, rec), want in zip(got["/gps/fix"], fixes, strict=True):
        assert (rec.stamp_ns, rec.lat_deg, rec.lon_deg, rec.alt_m, rec.status) == (
            want.stamp_ns, want.lat_deg, want.lon_deg, want.alt_m, want.status)
        np.testing.assert_array_equal(rec.position_covariance, want.position_covariance)
    assert len(got["/imu/data"]) == len(atts)
    for (_, rec), want in zip(got["/imu/data"], atts, strict=True):
        assert rec.stamp_ns == want.stamp_ns
        assert (rec.qx, rec.qy, rec.qz, rec.qw) == (want.qx, want.qy, want.qz, want.qw)
        assert rec.wz_rad_s == want.wz_rad_s
    tf_got = {rec.child_frame: rec for _, rec in got["/tf_static"]}
    for want in tfs:
        rec = tf_got[want.child_frame]
        assert rec.parent_frame == "base_link"
        np.testing.assert_allclose(rec.translation, want.translation)
        np.testing.assert_allclose(rec.rotation_xyzw, want.rotation_xyzw)


@pytest.mark.parametrize("fmt", FORMATS)
def test_pointcloud_layout_and_latched_tf(tmp_path: Path, fmt: str) -> None:
    """Independent read-back with rosbags: fields, ring values, transient-local / latched TF."""
    from rosbags.highlevel import AnyReader
    from rosbags.interfaces import QosDurability
    from rosbags.typesys import Stores, get_typestore

    path = tmp_path / NAMES[fmt]
    _write(path, fmt)
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as r:
        conns = {c.topic: c for c in r.connections}
        tf = conns["/tf_static"]
        if fmt == "ros1":
            assert tf.ext.latching == 1
        else:
            assert tf.ext.offered_qos_profiles[0].durability == QosDurability.TRANSIENT_LOCAL
        msgs = [r.deserialize(raw, c.msgtype) for c, _, raw in r.messages([conns["/lidar/front/points"]])]
    if fmt == "ros1":
        assert [x.header.seq for x in msgs] == [0, 1, 2, 3]
    m = msgs[-1]
    assert [(f.name, f.offset, f.datatype) for f in m.fields] == [
        ("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("intensity", 12, 7), ("ring", 16, 4)]
    assert m.point_step == 20 and m.row_step == 20 * m.width and m.width == 300
    ring = np.frombuffer(bytes(m.data), np.uint8).reshape(-1, 20)[:, 16:18].copy().view("<u2")[:, 0]
    np.testing.assert_array_equal(ring, np.arange(300) % 16)


def test_mcap_bytes_are_deterministic(tmp_path: Path) -> None:
    _write(tmp_path / "a.mcap", "mcap")
    _write(tmp_path / "b.mcap", "mcap")
    _write(tmp_path / "c.mcap", "mcap", seed=2)
    a, b, c = ((tmp_path / n).read_bytes() for n in ("a.mcap", "b.mcap", "c.mcap"))
    assert a == b
    assert a != c


def test_pack_points_time_field_and_ring_column() -> None:
    pts = np.array([[1, 2, 3, 4, 7], [5, 6, 7, 8, 9]], dtype=np.float32)
    data, step, fields = pack_points(pts, time_s=np.array([0.0, 0.05], np.float32))
    assert step == 24 and fields[-1] == ("time", 20, 7)
    rec = data.reshape(2, 24)
    np.testing.assert_array_equal(rec[:, :16].copy().view("<f4"), pts[:, :4])
    np.testing.assert_array_equal(rec[:, 16:18].copy().view("<u2")[:, 0], [7, 9])
    np.testing.assert_array_equal(rec[:, 20:24].copy().view("<f4")[:, 0], np.float32([0.0, 0.05]))


def test_misuse_raises_writer_error(tmp_path: Path) -> None:
    with pytest.raises(WriterError, match="unknown log format"):
        open_writer(tmp_path / "x.mcap", "ros3")
    (tmp_path / "exists.mcap").write_bytes(b"")
    with pytest.raises(WriterError, match="exists already"):
        open_writer(tmp_path / "exists.mcap", "mcap")
    with pytest.raises(WriterError, match=r"\(N, >=4\)"):
        pack_points(np.zeros((3, 3), np.float32))
    with open_writer(tmp_path / "t.mcap", "mcap") as w:
        w.write_fix("/gps/fix", NavFix(T0, "gps", 0.0, 0.0, 0.0))
        with pytest.raises(WriterError, match="already carries"):
            w.write_attitude("/gps/fix", Attitude(T0, "imu", 0, 0, 0, 1))
