"""Deserialized ROS messages (rosbags message objects, ROS1 or ROS2) -> `replay.types` values.

One decoder per supported message type, keyed by the normalised type name
(`pkg/msg/Name`; ROS1's `pkg/Name` is normalised to it). Each decoder returns a tuple of records
because a `tf2_msgs/TFMessage` carries several transforms. Stamps come from `header.stamp`;
a zero stamp falls back to the log time.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from replay.pointcloud import pointcloud2_to_array
from replay.types import Attitude, LidarScan, NavFix, Odometry, Record, StaticTransform

Decoder = Callable[..., tuple[Record, ...]]


def normalize_msgtype(name: str) -> str:
    """'sensor_msgs/PointCloud2' -> 'sensor_msgs/msg/PointCloud2' (ROS2 names pass unchanged)."""
    parts = name.strip().split("/")
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    return name.strip()


def stamp_ns(header: Any, log_time_ns: int) -> int:
    """header.stamp in ns; a zero (unset) stamp falls back to the log time."""
    stamp = header.stamp
    sec = int(getattr(stamp, "sec", getattr(stamp, "secs", 0)))
    nsec = int(getattr(stamp, "nanosec", getattr(stamp, "nsecs", 0)))
    t = sec * 1_000_000_000 + nsec
    return t if t > 0 else int(log_time_ns)


def _pointcloud2(msg: Any, *, topic: str, log_time_ns: int) -> tuple[Record, ...]:
    points = pointcloud2_to_array(msg)
    return (LidarScan(stamp_ns(msg.header, log_time_ns), str(msg.header.frame_id), topic, points),)


def _navsatfix(msg: Any, *, topic: str, log_time_ns: int) -> tuple[Record, ...]:
    cov = tuple(float(v) for v in msg.position_covariance)
    return (
        NavFix(
            stamp_ns(msg.header, log_time_ns),
            str(msg.header.frame_id),
            float(msg.latitude),
            float(msg.longitude),
            float(msg.altitude),
            int(msg.status.status),
            cov,
        ),
    )


def _imu(msg: Any, *, topic: str, log_time_ns: int) -> tuple[Record, ...]:
    q = msg.orientation
    return (
        Attitude(
            stamp_ns(msg.header, log_time_ns),
            str(msg.header.frame_id),
            float(q.x),
            float(q.y),
            float(q.z),
            float(q.w),
            float(msg.angular_velocity.z),
        ),
    )


def _odometry(msg: Any, *, topic: str, log_time_ns: int) -> tuple[Record, ...]:
    p = msg.pose.pose.position
    q = msg.pose.pose.orientation
    return (
        Odometry(
            stamp_ns(msg.header, log_time_ns),
            str(msg.header.frame_id),
            str(msg.child_frame_id),
            float(p.x),
            float(p.y),
            float(p.z),
            float(q.x),
            float(q.y),
            float(q.z),
            float(q.w),
        ),
    )


def _tfmessage(msg: Any, *, topic: str, log_time_ns: int) -> tuple[Record, ...]:
    out: list[Record] = []
    for tr in msg.transforms:
        t = tr.transform.translation
        r = tr.transform.rotation
        out.append(
            StaticTransform(
                stamp_ns(tr.header, log_time_ns),
                str(tr.header.frame_id).lstrip("/"),
                str(tr.child_frame_id).lstrip("/"),
                (float(t.x), float(t.y), float(t.z)),
                (float(r.x), float(r.y), float(r.z), float(r.w)),
            )
        )
    return tuple(out)


DECODERS: dict[str, Decoder] = {
    "sensor_msgs/msg/PointCloud2": _pointcloud2,
    "sensor_msgs/msg/NavSatFix": _navsatfix,
    "sensor_msgs/msg/Imu": _imu,
    "nav_msgs/msg/Odometry": _odometry,
    "tf2_msgs/msg/TFMessage": _tfmessage,
}
"""Supported message types (normalised names) -> decoder(msg, *, topic, log_time_ns)."""


def decoder_for(msgtype: str) -> Decoder | None:
    """The decoder for a (ROS1 or ROS2 spelled) message type, or None if unsupported."""
    return DECODERS.get(normalize_msgtype(msgtype))


def is_supported(msgtype: str) -> bool:
    return decoder_for(msgtype) is not None
