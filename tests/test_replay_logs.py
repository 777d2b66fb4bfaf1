"""Round-trip tests of `replay.open_log` over every format, with small logs written here.

`write_log(path, fmt)` is also imported by the other tests/test_replay_*.py files: it writes a
deterministic few-second log (4 Hz lidar, 10 Hz GPS, 20 Hz IMU, odometry and /tf_static) in one of
FORMATS and returns the `Expected` values to compare against.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from replay import LidarScan, NavFix, StaticTransform, open_log
from replay.base import LogReader

FORMATS = ("ros1", "ros2-db3", "ros2-mcap", "mcap", "mcap-ros1")
T0_NS = 1_700_000_000_000_000_000
LAT0, LON0 = 21.30996, -157.8901
GPS_LEVER_ARM_M = (-0.5, 0.2, 1.5)  # base_link -> gps translation in /tf_static


def true_pose(t_s: float) -> tuple[float, float, float]:
    """The fixture vessel's (x_m, y_m, yaw_rad) at t_s seconds after T0_NS."""
    return 1.5 * t_s, 0.2 * t_s, 0.1 * t_s


@dataclass
class Expected:
    topics: dict[str, str]  # topic -> normalised msgtype
    counts: dict[str, int]
    scans: list[tuple[int, np.ndarray]] = field(default_factory=list)  # (stamp_ns, (N,4) float32)
    fixes: list[tuple[int, float, float, float]] = field(default_factory=list)
    imu: list[tuple[int, tuple[float, float, float, float]]] = field(default_factory=list)
    transforms: list[
        tuple[str, str, tuple[float, float, float], tuple[float, float, float, float]]
    ] = field(default_factory=list)


def _stores():  # type: ignore[no-untyped-def]
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts2 = get_typestore(Stores.ROS2_HUMBLE)
    ts1 = get_typestore(Stores.ROS1_NOETIC)
    ts1.register(
        get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage")
    )
    return ts1, ts2


def yaw_quat(yaw_rad: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, float(np.sin(yaw_rad / 2)), float(np.cos(yaw_rad / 2)))


def _messages(
    ts,
    *,
    duration_s: float,
    seed: int,
    n_points: int,
    ros1: bool,
    backwards_at: int | None,
    extra_topic: bool,
):  # type: ignore[no-untyped-def]
    """(topic, msgtype, log_time_ns, msg) in time order, plus the Expected values."""
    import pymap3d as pm

    T = ts.types
    rng = np.random.default_rng(seed)
    exp = Expected(
        topics={
            "/lidar/front/points": "sensor_msgs/msg/PointCloud2",
            "/gps/fix": "sensor_msgs/msg/NavSatFix",
            "/imu/data": "sensor_msgs/msg/Imu",
            "/odom": "nav_msgs/msg/Odometry",
            "/tf_static": "tf2_msgs/msg/TFMessage",
        },
        counts={},
    )

    def header(t_ns: int, frame: str):  # type: ignore[no-untyped-def]
        stamp = T["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9)
        if ros1:
            return T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame)
        return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)

    out = []
    # /tf_static first
    trs = []
    for child, xyz, yaw in (
        ("lidar_front", (1.5, 0.0, 1.2), 0.0),
        ("gps", GPS_LEVER_ARM_M, 0.0),
        ("imu", (0.0, 0.0, 0.3), 0.0),
    ):
        q = yaw_quat(yaw)
        trs.append(
            T["geometry_msgs/msg/TransformStamped"](
                header=header(T0_NS, "base_link"),
                child_frame_id=child,
                transform=T["geometry_msgs/msg/Transform"](
                    translation=T["geometry_msgs/msg/Vector3"](x=xyz[0], y=xyz[1], z=xyz[2]),
                    rotation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
                ),
            )
        )
        exp.transforms.append(("base_link", child, xyz, q))
    out.append(
        ("/tf_static", "tf2_msgs/msg/TFMessage", T0_NS, T["tf2_msgs/msg/TFMessage"](transforms=trs))
    )
    pf = T["sensor_msgs/msg/PointField"]
    n_steps = int(duration_s * 20)
    for k in range(n_steps):
        t = T0_NS + k * 50_000_000
        ts_s = k * 0.05
        x, y, yaw = true_pose(ts_s)
        q = yaw_quat(yaw)
        # IMU 20 Hz
        imu = T["sensor_msgs/msg/Imu"](
            header=header(t, "imu"),
            orientation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
            orientation_covariance=np.zeros(9),
            angular_velocity=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.1),
            angular_velocity_covariance=np.zeros(9),
            linear_acceleration=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=9.81),
            linear_acceleration_covariance=np.zeros(9),
        )
        out.append(("/imu/data", "sensor_msgs/msg/Imu", t, imu))
        exp.imu.append((t, q))
        if k % 2 == 0:  # GPS 10 Hz
            # the fix is the antenna's position: base_link + Rz(yaw) * GPS_LEVER_ARM_M
            ax = x + np.cos(yaw) * GPS_LEVER_ARM_M[0] - np.sin(yaw) * GPS_LEVER_ARM_M[1]
            ay = y + np.sin(yaw) * GPS_LEVER_ARM_M[0] + np.cos(yaw) * GPS_LEVER_ARM_M[1]
            lat, lon, alt = pm.enu2geodetic(ax, ay, GPS_LEVER_ARM_M[2], LAT0, LON0, 0.0)
            stamp = t
            if backwards_at is not None and k == backwards_at:
                stamp = t - 300_000_000
            fix = T["sensor_msgs/msg/NavSatFix"](
                header=header(stamp, "gps"),
                status=T["sensor_msgs/msg/NavSatStatus"](status=2, service=1),
                latitude=float(lat),
                longitude=float(lon),
                altitude=float(alt),
                position_covariance=np.full(9, 0.0004),
                position_covariance_type=2,
            )
            out.append(("/gps/fix", "sensor_msgs/msg/NavSatFix", t, fix))
            exp.fixes.append((stamp, float(lat), float(lon), float(alt)))
            pose = T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                orientation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
            )
            odom = T["nav_msgs/msg/Odometry"](
                header=header(t, "odom"),
                child_frame_id="base_link",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](
                    twist=T["geometry_msgs/msg/Twist"](
                        linear=T["geometry_msgs/msg/Vector3"](x=1.5, y=0.0, z=0.0),
                        angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.1),
                    ),
                    covariance=np.zeros(36),
                ),
            )
            out.append(("/odom", "nav_msgs/msg/Odometry", t, odom))
        if k % 5 == 0:  # lidar 4 Hz: x,y,z,intensity float32 + ring uint16 + 2 pad bytes
            pts = np.zeros(
                n_points,
                dtype=[
                    ("x", "<f4"),
                    ("y", "<f4"),
                    ("z", "<f4"),
                    ("intensity", "<f4"),
                    ("ring", "<u2"),
                    ("pad", "<u2"),
                ],
            )
            xyz = rng.normal(0, 10, (n_points, 3)).astype(np.float32)
            pts["x"], pts["y"], pts["z"] = xyz.T
            pts["intensity"] = rng.uniform(0, 100, n_points).astype(np.float32)
            pts["ring"] = np.arange(n_points) % 16
            pts["x"][::7] = np.nan  # no-return points to drop
            fields = [
                pf(name="x", offset=0, datatype=7, count=1),
                pf(name="y", offset=4, datatype=7, count=1),
                pf(name="z", offset=8, datatype=7, count=1),
                pf(name="intensity", offset=12, datatype=7, count=1),
                pf(name="ring", offset=16, datatype=4, count=1),
            ]
            cloud = T["sensor_msgs/msg/PointCloud2"](
                header=header(t, "lidar_front"),
                height=1,
                width=n_points,
                fields=fields,
                is_bigendian=False,
                point_step=20,
                row_step=20 * n_points,
                data=pts.view(np.uint8).reshape(-1).copy(),
                is_dense=False,
            )
            out.append(("/lidar/front/points", "sensor_msgs/msg/PointCloud2", t, cloud))
            arr = np.column_stack([pts["x"], pts["y"], pts["z"], pts["intensity"]]).astype(
                np.float32
            )
            exp.scans.append((t, arr[np.isfinite(arr).all(axis=1)]))
    if extra_topic:
        for k in range(3):
            out.append(
                (
                    "/chatter",
                    "std_msgs/msg/String",
                    T0_NS + k * 10_000_000,
                    T["std_msgs/msg/String"](data=f"hi {k}"),
                )
            )
        out.sort(key=lambda m: m[2])
        exp.topics["/chatter"] = "std_msgs/msg/String"
    for topic, *_ in out:
        exp.counts[topic] = exp.counts.get(topic, 0) + 1
    return out, exp


def write_log(
    path: Path,
    fmt: str,
    *,
    duration_s: float = 2.0,
    seed: int = 0,
    n_points: int = 200,
    chunk_size: int = 16 * 1024,
    backwards_at: int | None = None,
    compression: str = "zstd",
    extra_topic: bool = False,
) -> tuple[Path, Expected]:
    """Write a small log in `fmt` at `path` (suffix added as needed); return (log path, expected)."""
    ts1, ts2 = _stores()
    ros1 = fmt in ("ros1", "mcap-ros1")
    ts = ts1 if ros1 else ts2
    msgs, exp = _messages(
        ts,
        duration_s=duration_s,
        seed=seed,
        n_points=n_points,
        ros1=ros1,
        backwards_at=backwards_at,
        extra_topic=extra_topic,
    )
    if fmt == "ros1":
        from rosbags.rosbag1 import Writer as Writer1

        out = path.with_suffix(".bag")
        with Writer1(out) as w:
            w.chunk_threshold = chunk_size
            conns = {}
            for topic, msgtype, t, msg in msgs:
                if topic not in conns:
                    conns[topic] = w.add_connection(
                        topic, msgtype, typestore=ts1, latching=int(topic == "/tf_static")
                    )
                w.write(conns[topic], t, ts1.serialize_ros1(msg, msgtype))
        return out, exp
    if fmt in ("ros2-db3", "ros2-mcap"):
        from rosbags.rosbag2 import StoragePlugin
        from rosbags.rosbag2 import Writer as Writer2

        out = path.with_suffix("")
        plugin = StoragePlugin.MCAP if fmt == "ros2-mcap" else StoragePlugin.SQLITE3
        with Writer2(out, version=9, storage_plugin=plugin) as w:
            conns = {}
            for topic, msgtype, t, msg in msgs:
                if topic not in conns:
                    conns[topic] = w.add_connection(topic, msgtype, typestore=ts2)
                w.write(conns[topic], t, ts2.serialize_cdr(msg, msgtype))
        return out, exp
    from mcap.well_known import MessageEncoding, SchemaEncoding
    from mcap.writer import CompressionType, Writer

    out = path.with_suffix(".mcap")
    comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[
        compression
    ]
    with out.open("wb") as f:
        w = Writer(f, chunk_size=chunk_size, compression=comp)
        w.start(profile="ros1" if ros1 else "ros2", library="vvplan-tests")
        chans: dict[str, int] = {}
        for i, (topic, msgtype, t, msg) in enumerate(msgs):
            if topic not in chans:
                if ros1:
                    text, _md5 = ts1.generate_msgdef(msgtype, ros_version=1)
                    name = msgtype.replace("/msg/", "/")
                    sid = w.register_schema(name, SchemaEncoding.ROS1, text.encode())
                    chans[topic] = w.register_channel(topic, MessageEncoding.ROS1, sid)
                else:
                    text, _h = ts2.generate_msgdef(msgtype, ros_version=2)
                    sid = w.register_schema(msgtype, SchemaEncoding.ROS2, text.encode())
                    chans[topic] = w.register_channel(topic, MessageEncoding.CDR, sid)
            data = ts1.serialize_ros1(msg, msgtype) if ros1 else ts2.serialize_cdr(msg, msgtype)
            w.add_message(chans[topic], log_time=t, publish_time=t, data=bytes(data), sequence=i)
        w.finish()
    return out, exp


def _read_all(reader: LogReader) -> dict[str, list]:  # type: ignore[type-arg]
    got: dict[str, list] = {}  # type: ignore[type-arg]
    for topic, t_ns, rec in reader.messages():
        got.setdefault(topic, []).append((t_ns, rec))
    return got


@pytest.mark.parametrize("fmt", FORMATS)
def test_round_trip_every_format(tmp_path: Path, fmt: str) -> None:
    path, exp = write_log(tmp_path / "log", fmt)
    with open_log(path) as reader:
        topics = reader.topics()
        assert {n: t.msgtype for n, t in topics.items()} == exp.topics
        assert {n: t.count for n, t in topics.items()} == exp.counts
        assert reader.start_ns == T0_NS
        assert reader.end_ns == T0_NS + (int(2.0 * 20) - 1) * 50_000_000
        got = _read_all(reader)
        assert reader.warnings == []
    times = [t for recs in got.values() for t, _ in recs]
    merged = [t for _topic, t, _r in open_log(path).messages()]
    assert merged == sorted(merged) and len(merged) == len(times)
    scans = got["/lidar/front/points"]
    assert len(scans) == len(exp.scans)
    for (t_ns, scan), (t_exp, pts) in zip(scans, exp.scans, strict=True):
        assert isinstance(scan, LidarScan)
        assert scan.stamp_ns == t_exp == t_ns
        assert scan.frame_id == "lidar_front" and scan.topic == "/lidar/front/points"
        assert scan.points.dtype == np.float32
        np.testing.assert_array_equal(scan.points, pts)
    fixes = [r for _, r in got["/gps/fix"]]
    assert all(isinstance(f, NavFix) for f in fixes)
    assert [(f.stamp_ns, f.lat_deg, f.lon_deg, f.alt_m) for f in fixes] == exp.fixes
    assert fixes[0].status == 2 and fixes[0].frame_id == "gps"
    imu = [r for _, r in got["/imu/data"]]
    assert [(a.stamp_ns, (a.qx, a.qy, a.qz, a.qw)) for a in imu] == exp.imu
    assert imu[0].wz_rad_s == pytest.approx(0.1)
    tfs = [r for _, r in got["/tf_static"]]
    assert all(isinstance(t, StaticTransform) for t in tfs)
    assert [
        (t.parent_frame, t.child_frame, t.translation, t.rotation_xyzw) for t in tfs
    ] == exp.transforms
    odom = [r for _, r in got["/odom"]]
    assert odom[-1].x == pytest.approx(1.5 * (len(odom) - 1) * 0.1)


@pytest.mark.parametrize("fmt", ["ros1", "ros2-db3", "mcap"])
def test_topic_and_time_filters(tmp_path: Path, fmt: str) -> None:
    path, exp = write_log(tmp_path / "log", fmt)
    start, stop = T0_NS + 500_000_000, T0_NS + 1_000_000_000
    with open_log(path) as reader:
        recs = list(reader.messages(topics=["/gps/fix"], start_ns=start, stop_ns=stop))
    assert {topic for topic, _, _ in recs} == {"/gps/fix"}
    want = [f for f in exp.fixes if start <= f[0] < stop]
    assert [(r.stamp_ns, r.lat_deg) for _, _, r in recs] == [(f[0], f[1]) for f in want]
    assert all(start <= t < stop for _, t, _ in recs)


def test_split_ros1_bags_are_merged(tmp_path: Path) -> None:
    a, exp_a = write_log(tmp_path / "a", "ros1", seed=1)
    b, _ = write_log(tmp_path / "b", "ros1", seed=2)
    with open_log([a, b]) as reader:
        assert reader.topics()["/gps/fix"].count == 2 * exp_a.counts["/gps/fix"]
        times = [t for _, t, _ in reader.messages(topics=["/imu/data"])]
    assert times == sorted(times) and len(times) == 2 * len(exp_a.imu)


def test_raw_messages_and_scan_topics(tmp_path: Path) -> None:
    path, exp = write_log(tmp_path / "log", "ros2-db3")
    with open_log(path) as reader:
        raw = list(reader.raw_messages(topics=["/imu/data"]))
        assert len(raw) == exp.counts["/imu/data"]
        assert raw[0][2] == "sensor_msgs/msg/Imu" and len(bytes(raw[0][3])) > 0
        infos = reader.scan_topics()
    assert infos["/imu/data"].first_ns == T0_NS
    assert infos["/gps/fix"].last_ns == exp.fixes[-1][0]


@pytest.mark.parametrize("fmt", ["mcap", "mcap-ros1"])
def test_fixtures_decode_with_the_reference_mcap_decoders(tmp_path: Path, fmt: str) -> None:
    """Our plain-MCAP fixtures are what mcap_ros1 / mcap_ros2 themselves read (so the readers are
    tested against standard files, not only against our own writer)."""
    from mcap.reader import make_reader

    if fmt == "mcap":
        from mcap_ros2.decoder import DecoderFactory
    else:
        from mcap_ros1.decoder import DecoderFactory  # type: ignore[no-redef]
    path, exp = write_log(tmp_path / "log", fmt)
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        lats = [m.latitude for _s, _c, _m, m in reader.iter_decoded_messages(topics=["/gps/fix"])]
    with open_log(path) as log:
        ours = [r.lat_deg for _, _, r in log.messages(topics=["/gps/fix"])]
    assert lats == ours == [f[1] for f in exp.fixes]
