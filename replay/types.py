"""Value types of replayed logs. Stamps are integer nanoseconds (ROS time of the message header,
falling back to the log's receive time). Nothing downstream of replay/ sees rosbags or mcap types.

Frames: sensor data stays in its sensor frame (`frame_id`); `StaticTransform` gives
parent_from_child; poses are local ENU (x east, y north, yaw CCW from east) about a datum.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True, slots=True)
class LidarScan:
    """One lidar sweep. `points` is (N, >=4) float32: x, y, z, intensity in the sensor frame
    (NaN/inf points already dropped). `topic` is the log topic it came from."""

    stamp_ns: int
    frame_id: str
    topic: str
    points: NDArray[np.float32]


@dataclass(frozen=True, slots=True)
class NavFix:
    """WGS-84 GNSS fix (sensor_msgs/NavSatFix). status < 0 means no fix."""

    stamp_ns: int
    frame_id: str
    lat_deg: float
    lon_deg: float
    alt_m: float
    status: int = 0
    position_covariance: tuple[float, ...] = ()


@dataclass(frozen=True, slots=True)
class Attitude:
    """Orientation (sensor_msgs/Imu), quaternion x, y, z, w in the ENU world frame, plus the
    angular velocity (rad/s) when present."""

    stamp_ns: int
    frame_id: str
    qx: float
    qy: float
    qz: float
    qw: float
    wz_rad_s: float = 0.0


@dataclass(frozen=True, slots=True)
class Odometry:
    """nav_msgs/Odometry: position (m) and orientation quaternion in `frame_id` (a local ENU)."""

    stamp_ns: int
    frame_id: str
    child_frame_id: str
    x: float
    y: float
    z: float
    qx: float
    qy: float
    qz: float
    qw: float


@dataclass(frozen=True, slots=True)
class StaticTransform:
    """parent_from_child rigid transform from /tf_static: translation (m) and quaternion."""

    stamp_ns: int
    parent_frame: str
    child_frame: str
    translation: tuple[float, float, float]
    rotation_xyzw: tuple[float, float, float, float]

    def matrix(self) -> NDArray[np.float64]:
        """4x4 homogeneous parent_from_child."""
        x, y, z, w = self.rotation_xyzw
        n = x * x + y * y + z * z + w * w
        s = 2.0 / n if n > 0 else 0.0
        rot = np.array(
            [
                [1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w)],
                [s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w)],
                [s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y)],
            ]
        )
        m = np.eye(4)
        m[:3, :3] = rot
        m[:3, 3] = self.translation
        return m


Record = LidarScan | NavFix | Attitude | Odometry | StaticTransform


@dataclass(frozen=True)
class Datum:
    """Origin of the local ENU frame (WGS-84 degrees, metres)."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0


@dataclass(frozen=True, slots=True)
class PosedScan:
    """A lidar scan with the vessel pose at its stamp (4x4 world_from_vessel, or None in a GPS
    dropout / outside the track) and the log time at which it was recorded: what perception
    consumes (`perception.perceive_scans`), built by the pipeline's job seam (`eval.job`)."""

    scan: LidarScan
    world_from_vessel: NDArray[np.float64] | None
    log_time_ns: int
