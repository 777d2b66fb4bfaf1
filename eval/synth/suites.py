"""Sensor suites for `vvplan synth`: which sensors a synthetic log carries, and their names.

- `vvplan` (default, the shipped logs): four lidars `/lidar/{front,rear,port,starboard}/points`
  (200 deg each), `/gps/fix` 10 Hz, `/imu/data` 50 Hz, frames `base_link` -> `lidar_*`, `gps`,
  `imu`; log time = header stamp = UTC 2018-12-13T22:00:00Z onwards; the task file names the
  topics.
- `vrx` (the Virtual RobotX WAM-V's default sensors, ROS 2 names): one 3-D lidar
  `/wamv/sensors/lidars/lidar_wamv_sensor/points` (16 beams over +-15 deg, 360 deg in 0.4 deg
  steps = 900 samples per ring, 10 Hz, 0.1-130 m, sigma 0.01 m) on `wamv/lidar_wamv_link` at
  (0.7, 0, 1.8) m; `/wamv/sensors/gps/gps/fix` 10 Hz on `wamv/gps_wamv_link`, an antenna
  (-0.85, 0, 1.3) m from the hull centre whose fixes are the antenna's position (no lever-arm
  compensation in the receiver, so readers must take it from /tf_static);
  `/wamv/sensors/imu/imu/data` 50 Hz on `wamv/imu_wamv_link` at (0.3, -0.2, 1.3) m; all hanging
  from `wamv/base_link`. Stamps are simulation time, recorded with `--use-sim-time` (log time =
  header stamp, starting 8 s after Gazebo started: 1970-01-01T00:00:08Z). Its task file names no
  topics and no frames: readers must find them from message types and /tf_static. Plain .mcap
  output uses 64 KiB chunks, about 2 s of this sparse log each: VRX publishes every ray (16 x
  1875 points, ~1 MB a cloud), so a real VRX bag's 768 KiB chunks (the rosbag2 mcap plugin's
  default) span well under a second; ours carry only the returns, so damage to one chunk costs
  about as much log time as in a real bag only with a small chunk.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from eval.synth.lidar import DEFAULT_MOUNTS, BeamPattern, LidarMount
from eval.synth.vessel import VesselState
from replay.types import StaticTransform

VVPLAN_START_NS = 1_544_738_400_000_000_000  # 2018-12-13T22:00:00Z (RobotX 2018 finals week)
VRX_START_NS = 8_000_000_000  # simulation time 8 s


@dataclass(frozen=True)
class NamedLidarMount(LidarMount):
    """A lidar mount with explicit topic and frame names and its parent (vessel) frame."""

    frame: str = ""
    topic_name: str = ""
    parent_frame: str = "base_link"

    @property
    def frame_id(self) -> str:
        return self.frame

    @property
    def topic(self) -> str:
        return self.topic_name

    def static_transform(self, stamp_ns: int) -> StaticTransform:
        st = super().static_transform(stamp_ns)
        return replace(st, parent_frame=self.parent_frame)


@dataclass(frozen=True)
class SensorSuite:
    """Topic and frame names, mounts and rates of one synthetic sensor setup (see module doc)."""

    name: str
    vessel_frame: str
    mounts: tuple[LidarMount, ...]
    pattern: BeamPattern
    gps_topic: str
    gps_frame: str
    gps_translation_m: tuple[float, float, float]
    imu_topic: str
    imu_frame: str
    imu_translation_m: tuple[float, float, float]
    start_ns: int
    topics_in_task_file: bool = True
    mcap_chunk_size: int = 4 * 1024 * 1024  # plain .mcap output (bytes of records per chunk)
    notes: tuple[str, ...] = field(default=())

    def static_transforms(self, stamp_ns: int) -> list[StaticTransform]:
        """The /tf_static message: vessel frame -> every lidar, the GPS antenna and the IMU."""
        ident = (0.0, 0.0, 0.0, 1.0)
        tfs = [replace(m.static_transform(stamp_ns), parent_frame=self.vessel_frame) for m in self.mounts]
        tfs.append(StaticTransform(stamp_ns, self.vessel_frame, self.gps_frame, self.gps_translation_m, ident))
        tfs.append(StaticTransform(stamp_ns, self.vessel_frame, self.imu_frame, self.imu_translation_m, ident))
        return tfs

    def antenna_state(self, st: VesselState) -> VesselState:
        """The state with the position moved to the GPS antenna: p + R(roll, pitch, yaw) t."""
        lever = np.asarray(self.gps_translation_m, dtype=np.float64)
        if not lever.any():
            return st
        off = st.rotation() @ lever
        return replace(st, x=st.x + off[..., 0], y=st.y + off[..., 1], z=st.z + off[..., 2])

    def task_topics(self) -> dict[str, Any] | None:
        """The task file's `topics` entry, or None when the task file should name none."""
        if not self.topics_in_task_file:
            return None
        return {"lidar": [m.topic for m in self.mounts], "fix": self.gps_topic,
                "imu": self.imu_topic, "odom": None}

    def vessel_note(self) -> str:
        return (f"{self.vessel_frame}: x forward, y left, z up, origin at the hull centre on "
                "the waterline")


_VRX_LIDAR = NamedLidarMount(
    "wamv_sensor", (0.7, 0.0, 1.8), (0.0, 0.0, 0.0), 0.0,
    frame="wamv/lidar_wamv_link", topic_name="/wamv/sensors/lidars/lidar_wamv_sensor/points",
    parent_frame="wamv/base_link",
)

SUITES: dict[str, SensorSuite] = {
    "vvplan": SensorSuite(
        name="vvplan", vessel_frame="base_link", mounts=DEFAULT_MOUNTS, pattern=BeamPattern(),
        gps_topic="/gps/fix", gps_frame="gps", gps_translation_m=(0.0, 0.0, 0.0),
        imu_topic="/imu/data", imu_frame="imu", imu_translation_m=(0.0, 0.0, 0.3),
        start_ns=VVPLAN_START_NS,
    ),
    "vrx": SensorSuite(
        name="vrx", vessel_frame="wamv/base_link", mounts=(_VRX_LIDAR,),
        pattern=BeamPattern(hfov_deg=360.0, az_step_deg=0.4, range_sigma_m=0.01),
        gps_topic="/wamv/sensors/gps/gps/fix", gps_frame="wamv/gps_wamv_link",
        gps_translation_m=(-0.85, 0.0, 1.3),
        imu_topic="/wamv/sensors/imu/imu/data", imu_frame="wamv/imu_wamv_link",
        imu_translation_m=(0.3, -0.2, 1.3),
        start_ns=VRX_START_NS, topics_in_task_file=False,
        mcap_chunk_size=64 * 1024,  # ~2 s of this log per chunk (see module docstring)
    ),
}
SUITE_NAMES = tuple(SUITES)


def get_suite(name: str) -> SensorSuite:
    try:
        return SUITES[name]
    except KeyError:
        raise ValueError(f"unknown sensor suite {name!r}; known: {', '.join(SUITES)}") from None

