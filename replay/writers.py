"""Log writers: ROS1 `.bag`, ROS2 bag folders (sqlite3 or MCAP storage) and plain `.mcap`.

One small interface, `LogWriter`, writes replay value types (`LidarScan`, `NavFix`, `Attitude`,
`Odometry`, `StaticTransform`) as the standard ROS messages (sensor_msgs/PointCloud2, NavSatFix,
Imu, nav_msgs/Odometry, tf2_msgs/TFMessage). Messages are serialised with the rosbags typestores (CDR for ROS2, ROS1
wire format for `.bag`) and streamed to disk as they are written: nothing but the message index
is kept in memory.

Determinism: no wall clock is read anywhere. Every message carries an explicit log time (default:
its header stamp). The plain MCAP writer uses a fixed library string, so the same messages give
the same bytes.

PointCloud2 layout written here: x, y, z, intensity float32 at offsets 0/4/8/12, ring uint16 at
16, and optionally time float32 (seconds since the scan stamp) at 20; point_step 20 (24 with
time), little endian, height 1, is_dense True.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from io import StringIO
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO

import numpy as np
from numpy.typing import NDArray

from replay.types import Attitude, LidarScan, NavFix, Odometry, StaticTransform

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

FORMATS = ("mcap", "ros1", "ros2-db3", "ros2-mcap")
"""Format names accepted by `open_writer`: plain MCAP file (ROS2 CDR), ROS1 bag, ROS2 bag folder
with sqlite3 storage, ROS2 bag folder with MCAP storage."""

MCAP_LIBRARY = "vvplan replay.writers 1"
"""Library string written into plain MCAP headers (fixed, so files are byte-reproducible)."""

POINTCLOUD2 = "sensor_msgs/msg/PointCloud2"
NAVSATFIX = "sensor_msgs/msg/NavSatFix"
IMU = "sensor_msgs/msg/Imu"
TFMESSAGE = "tf2_msgs/msg/TFMessage"
ODOMETRY = "nav_msgs/msg/Odometry"

_DTYPE_NO_TIME = np.dtype(
    {
        "names": ["x", "y", "z", "intensity", "ring"],
        "formats": ["<f4", "<f4", "<f4", "<f4", "<u2"],
        "offsets": [0, 4, 8, 12, 16],
        "itemsize": 20,
    }
)
_DTYPE_TIME = np.dtype(
    {
        "names": ["x", "y", "z", "intensity", "ring", "time"],
        "formats": ["<f4", "<f4", "<f4", "<f4", "<u2", "<f4"],
        "offsets": [0, 4, 8, 12, 16, 20],
        "itemsize": 24,
    }
)


class WriterError(Exception):
    """The writer was misused (bad format name, existing output, bad array shape)."""


def _typestores() -> tuple[Typestore, Typestore]:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts2 = get_typestore(Stores.ROS2_HUMBLE)
    ts1 = get_typestore(Stores.ROS1_NOETIC)
    # API-NOTES §1: the ROS1 store has no tf2_msgs; this registration gives the real md5.
    ts1.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", TFMESSAGE))
    return ts2, ts1


def _tf_static_qos() -> Any:
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    never = QosTime(0x7FFFFFFF, 0xFFFFFFFF)
    return Qos(
        QosHistory.KEEP_LAST,
        1,
        QosReliability.RELIABLE,
        QosDurability.TRANSIENT_LOCAL,
        never,
        never,
        QosLiveliness.AUTOMATIC,
        never,
        False,
    )


def _stamp(types: dict[str, Any], stamp_ns: int) -> Any:
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)


def _header(types: dict[str, Any], stamp_ns: int, frame_id: str, *, seq: int | None) -> Any:
    """std_msgs/Header; `seq` only for ROS1 (ROS2 headers have none)."""
    kw: dict[str, Any] = {"stamp": _stamp(types, stamp_ns), "frame_id": frame_id}
    if seq is not None:
        kw["seq"] = seq
    return types["std_msgs/msg/Header"](**kw)


def _cov9(values: Sequence[float] | None) -> NDArray[np.float64]:
    if values is None or len(values) == 0:
        return np.zeros(9, dtype=np.float64)
    arr = np.asarray(values, dtype=np.float64).reshape(-1)
    if arr.size != 9:
        raise WriterError(f"covariance needs 9 values, got {arr.size}")
    return arr


def pack_points(
    points: NDArray[np.float32],
    *,
    ring: NDArray[np.uint16] | None = None,
    time_s: NDArray[np.float32] | None = None,
) -> tuple[NDArray[np.uint8], int, list[tuple[str, int, int]]]:
    """Pack (N, >=4) x, y, z, intensity into PointCloud2 bytes (layout in the module docstring).

    `ring` defaults to column 4 of `points` when present, else 0. Returns (data uint8, point_step,
    [(field name, offset, PointField datatype)]).
    """
    pts = np.asarray(points)
    if pts.ndim != 2 or pts.shape[1] < 4:
        raise WriterError(f"points must be (N, >=4) x, y, z, intensity; got shape {pts.shape}")
    n = pts.shape[0]
    dtype = _DTYPE_TIME if time_s is not None else _DTYPE_NO_TIME
    rec = np.zeros(n, dtype=dtype)
    for i, name in enumerate(("x", "y", "z", "intensity")):
        rec[name] = pts[:, i]
    if ring is not None:
        rec["ring"] = np.asarray(ring, dtype=np.uint16).reshape(n)
    elif pts.shape[1] >= 5:
        rec["ring"] = pts[:, 4].astype(np.uint16)
    fields = [("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("intensity", 12, 7), ("ring", 16, 4)]
    if time_s is not None:
        rec["time"] = np.asarray(time_s, dtype=np.float32).reshape(n)
        fields.append(("time", 20, 7))
    return rec.view(np.uint8).reshape(-1), dtype.itemsize, fields


class LogWriter(ABC):
    """Write replay values as ROS messages into one log. Use as a context manager.

    Topics are registered on first use with the message type implied by the method. Each write
    takes `log_time_ns` (keyword; default = the value's stamp_ns). Writes should come in
    non-decreasing log time, as a recorder would produce them.
    """

    def __init__(self, path: Path, *, ros1: bool) -> None:
        self.path = path
        self._ros1 = ros1
        self._ts2, self._ts1 = _typestores()
        self._ts = self._ts1 if ros1 else self._ts2
        self._types = self._ts.types
        self._topics: dict[str, tuple[str, Any]] = {}
        self._seqs: dict[str, int] = {}
        self.message_count = 0

    # -- format-specific -------------------------------------------------------------------
    @abstractmethod
    def _add_topic(self, topic: str, msgtype: str, *, latched: bool) -> Any: ...

    @abstractmethod
    def _write_raw(self, handle: Any, log_time_ns: int, data: bytes | memoryview) -> None: ...

    @abstractmethod
    def close(self) -> None:
        """Finish the log (indexes, summary, metadata)."""

    # -- shared ----------------------------------------------------------------------------
    def __enter__(self) -> LogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _next_seq(self, topic: str) -> int | None:
        """ROS1 header sequence number per topic (0, 1, 2, ...); None for ROS2."""
        if not self._ros1:
            return None
        n = self._seqs.get(topic, 0)
        self._seqs[topic] = n + 1
        return n

    def _serialize(self, msg: Any, msgtype: str) -> bytes | memoryview:
        if self._ros1:
            return self._ts.serialize_ros1(msg, msgtype)
        return self._ts.serialize_cdr(msg, msgtype)

    def _write(
        self, topic: str, msgtype: str, msg: Any, log_time_ns: int, *, latched: bool = False
    ) -> None:
        entry = self._topics.get(topic)
        if entry is None:
            entry = (msgtype, self._add_topic(topic, msgtype, latched=latched))
            self._topics[topic] = entry
        elif entry[0] != msgtype:
            raise WriterError(
                f"{self.path}: topic {topic} already carries {entry[0]}, not {msgtype}"
            )
        self._write_raw(entry[1], int(log_time_ns), self._serialize(msg, msgtype))
        self.message_count += 1

    def write_scan(
        self,
        topic: str,
        scan: LidarScan,
        *,
        log_time_ns: int | None = None,
        ring: NDArray[np.uint16] | None = None,
        time_s: NDArray[np.float32] | None = None,
    ) -> None:
        """Write a LidarScan as sensor_msgs/PointCloud2 (x, y, z, intensity, ring[, time])."""
        data, step, fields = pack_points(scan.points, ring=ring, time_s=time_s)
        T = self._types
        PF = T["sensor_msgs/msg/PointField"]
        n = data.size // step
        msg = T[POINTCLOUD2](
            header=_header(T, scan.stamp_ns, scan.frame_id, seq=self._next_seq(topic)),
            height=1,
            width=n,
            fields=[PF(name=nm, offset=off, datatype=dt, count=1) for nm, off, dt in fields],
            is_bigendian=False,
            point_step=step,
            row_step=step * n,
            data=data,
            is_dense=True,
        )
        self._write(topic, POINTCLOUD2, msg, scan.stamp_ns if log_time_ns is None else log_time_ns)

    def write_fix(
        self,
        topic: str,
        fix: NavFix,
        *,
        log_time_ns: int | None = None,
        covariance_type: int = 2,
        service: int = 1,
    ) -> None:
        """Write a NavFix as sensor_msgs/NavSatFix (covariance_type 2 = diagonal known)."""
        T = self._types
        msg = T[NAVSATFIX](
            header=_header(T, fix.stamp_ns, fix.frame_id, seq=self._next_seq(topic)),
            status=T["sensor_msgs/msg/NavSatStatus"](status=int(fix.status), service=service),
            latitude=float(fix.lat_deg),
            longitude=float(fix.lon_deg),
            altitude=float(fix.alt_m),
            position_covariance=_cov9(fix.position_covariance),
            position_covariance_type=covariance_type,
        )
        self._write(topic, NAVSATFIX, msg, fix.stamp_ns if log_time_ns is None else log_time_ns)

    def write_attitude(
        self,
        topic: str,
        att: Attitude,
        *,
        log_time_ns: int | None = None,
        angular_velocity_rad_s: tuple[float, float, float] | None = None,
        linear_acceleration_m_s2: tuple[float, float, float] = (0.0, 0.0, 0.0),
        orientation_covariance: Sequence[float] | None = None,
        angular_velocity_covariance: Sequence[float] | None = None,
        linear_acceleration_covariance: Sequence[float] | None = None,
    ) -> None:
        """Write an Attitude as sensor_msgs/Imu. Angular velocity defaults to (0, 0, wz_rad_s)."""
        T = self._types
        V3 = T["geometry_msgs/msg/Vector3"]
        w = (
            angular_velocity_rad_s
            if angular_velocity_rad_s is not None
            else (0.0, 0.0, att.wz_rad_s)
        )
        msg = T[IMU](
            header=_header(T, att.stamp_ns, att.frame_id, seq=self._next_seq(topic)),
            orientation=T["geometry_msgs/msg/Quaternion"](
                x=float(att.qx), y=float(att.qy), z=float(att.qz), w=float(att.qw)
            ),
            orientation_covariance=_cov9(orientation_covariance),
            angular_velocity=V3(x=float(w[0]), y=float(w[1]), z=float(w[2])),
            angular_velocity_covariance=_cov9(angular_velocity_covariance),
            linear_acceleration=V3(*(float(a) for a in linear_acceleration_m_s2)),
            linear_acceleration_covariance=_cov9(linear_acceleration_covariance),
        )
        self._write(topic, IMU, msg, att.stamp_ns if log_time_ns is None else log_time_ns)

    def write_odometry(self, topic: str, odom: Odometry, *, log_time_ns: int | None = None) -> None:
        """Write an Odometry as nav_msgs/Odometry (covariances and twist zero)."""
        T = self._types
        V3 = T["geometry_msgs/msg/Vector3"]
        msg = T[ODOMETRY](
            header=_header(T, odom.stamp_ns, odom.frame_id, seq=self._next_seq(topic)),
            child_frame_id=odom.child_frame_id,
            pose=T["geometry_msgs/msg/PoseWithCovariance"](
                pose=T["geometry_msgs/msg/Pose"](
                    position=T["geometry_msgs/msg/Point"](
                        x=float(odom.x), y=float(odom.y), z=float(odom.z)),
                    orientation=T["geometry_msgs/msg/Quaternion"](
                        x=float(odom.qx), y=float(odom.qy), z=float(odom.qz), w=float(odom.qw)),
                ),
                covariance=np.zeros(36, dtype=np.float64),
            ),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](linear=V3(x=0.0, y=0.0, z=0.0),
                                                   angular=V3(x=0.0, y=0.0, z=0.0)),
                covariance=np.zeros(36, dtype=np.float64),
            ),
        )
        self._write(topic, ODOMETRY, msg, odom.stamp_ns if log_time_ns is None else log_time_ns)

    def write_static_tf(
        self,
        transforms: Sequence[StaticTransform],
        *,
        topic: str = "/tf_static",
        log_time_ns: int | None = None,
    ) -> None:
        """Write transforms as one tf2_msgs/TFMessage (latched in ROS1, transient-local QoS in
        ROS2). Log time defaults to the first transform's stamp."""
        if not transforms:
            raise WriterError("write_static_tf needs at least one transform")
        T = self._types
        seq = self._next_seq(topic)
        items = []
        for tr in transforms:
            tx, ty, tz = (float(v) for v in tr.translation)
            qx, qy, qz, qw = (float(v) for v in tr.rotation_xyzw)
            items.append(
                T["geometry_msgs/msg/TransformStamped"](
                    header=_header(T, tr.stamp_ns, tr.parent_frame, seq=seq),
                    child_frame_id=tr.child_frame,
                    transform=T["geometry_msgs/msg/Transform"](
                        translation=T["geometry_msgs/msg/Vector3"](x=tx, y=ty, z=tz),
                        rotation=T["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
                    ),
                )
            )
        msg = T[TFMESSAGE](transforms=items)
        t = transforms[0].stamp_ns if log_time_ns is None else log_time_ns
        self._write(topic, TFMESSAGE, msg, t, latched=True)


class _McapWriter(LogWriter):
    """Plain MCAP (profile ros2, CDR, ros2msg schemas), zstd chunks, CRCs on."""

    def __init__(self, path: Path, *, chunk_size: int, compression: str) -> None:
        from mcap.writer import CompressionType
        from mcap.writer import Writer as McapRawWriter

        super().__init__(path, ros1=False)
        comp = {
            "zstd": CompressionType.ZSTD,
            "lz4": CompressionType.LZ4,
            "none": CompressionType.NONE,
        }
        if compression not in comp:
            raise WriterError(f"unknown mcap compression {compression!r}; use zstd, lz4 or none")
        self._file: BinaryIO = open(path, "wb")  # noqa: SIM115 - closed in close()
        self._w = McapRawWriter(self._file, chunk_size=chunk_size, compression=comp[compression])
        self._w.start(profile="ros2", library=MCAP_LIBRARY)
        self._schemas: dict[str, int] = {}
        self._seq: dict[int, int] = {}
        self._closed = False

    def _add_topic(self, topic: str, msgtype: str, *, latched: bool) -> Any:
        from mcap.well_known import MessageEncoding, SchemaEncoding
        from rosbags.rosbag2.metadata import dump_qos_v9
        from ruamel.yaml import YAML

        sid = self._schemas.get(msgtype)
        if sid is None:
            msgdef, _ = self._ts2.generate_msgdef(msgtype, ros_version=2)
            sid = self._w.register_schema(msgtype, SchemaEncoding.ROS2, msgdef.encode())
            self._schemas[msgtype] = sid
        metadata: dict[str, str] = {}
        if latched:
            stream = StringIO()
            yaml = YAML(typ="safe")
            yaml.default_flow_style = False
            yaml.dump(dump_qos_v9([_tf_static_qos()]), stream)
            metadata["offered_qos_profiles"] = stream.getvalue().strip()
        cid = self._w.register_channel(topic, MessageEncoding.CDR, sid, metadata)
        self._seq[cid] = 0
        return cid

    def _write_raw(self, handle: Any, log_time_ns: int, data: bytes | memoryview) -> None:
        self._w.add_message(
            handle,
            log_time=log_time_ns,
            publish_time=log_time_ns,
            data=bytes(data),
            sequence=self._seq[handle],
        )
        self._seq[handle] += 1

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self._w.finish()
        finally:
            self._file.close()


class _Rosbag2Writer(LogWriter):
    """ROS2 bag folder (metadata.yaml version 9) with sqlite3 or MCAP storage (rosbags)."""

    def __init__(self, path: Path, *, storage: str) -> None:
        from rosbags.rosbag2 import StoragePlugin
        from rosbags.rosbag2 import Writer as Writer2

        super().__init__(path, ros1=False)
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        self._w = Writer2(path, version=9, storage_plugin=plugin)
        self._w.open()
        self._closed = False

    def _add_topic(self, topic: str, msgtype: str, *, latched: bool) -> Any:
        qos = [_tf_static_qos()] if latched else []
        return self._w.add_connection(topic, msgtype, typestore=self._ts2, offered_qos_profiles=qos)

    def _write_raw(self, handle: Any, log_time_ns: int, data: bytes | memoryview) -> None:
        self._w.write(handle, log_time_ns, data)

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._w.close()


class _Rosbag1Writer(LogWriter):
    """ROS1 bag v2.0 (rosbags), optional lz4/bz2 chunk compression."""

    def __init__(self, path: Path, *, compression: str) -> None:
        from rosbags.rosbag1 import Writer as Writer1

        super().__init__(path, ros1=True)
        self._w = Writer1(path)
        if compression == "lz4":
            self._w.set_compression(Writer1.CompressionFormat.LZ4)
        elif compression == "bz2":
            self._w.set_compression(Writer1.CompressionFormat.BZ2)
        elif compression not in ("none", "zstd"):
            raise WriterError(f"unknown ros1 compression {compression!r}; use lz4, bz2 or none")
        self._w.open()
        self._closed = False

    def _add_topic(self, topic: str, msgtype: str, *, latched: bool) -> Any:
        return self._w.add_connection(
            topic, msgtype, typestore=self._ts1, latching=1 if latched else 0
        )

    def _write_raw(self, handle: Any, log_time_ns: int, data: bytes | memoryview) -> None:
        self._w.write(handle, log_time_ns, data)

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._w.close()


def open_writer(
    path: str | Path,
    fmt: str = "mcap",
    *,
    compression: str = "zstd",
    chunk_size: int = 4 * 1024 * 1024,
) -> LogWriter:
    """Open a streaming log writer.

    fmt: "mcap" (a plain .mcap file; `compression` zstd|lz4|none, `chunk_size` bytes per chunk),
    "ros1" (a .bag file; compression lz4|bz2|none — "zstd" means none here, ROS1 has no zstd),
    "ros2-db3" / "ros2-mcap" (a ROS2 bag folder; rosbags writes uncompressed storage).
    The output path must not exist yet.
    """
    p = Path(path)
    if fmt not in FORMATS:
        raise WriterError(f"unknown log format {fmt!r}; use one of {', '.join(FORMATS)}")
    if p.exists():
        raise WriterError(f"{p}: exists already; remove it or choose another output path")
    if fmt == "mcap":
        return _McapWriter(p, chunk_size=chunk_size, compression=compression)
    if fmt == "ros1":
        return _Rosbag1Writer(p, compression="none" if compression == "zstd" else compression)
    return _Rosbag2Writer(p, storage="mcap" if fmt == "ros2-mcap" else "sqlite3")
