"""Read USV logs (ROS1 .bag, ROS2 bags with sqlite3/mcap storage, plain .mcap) into value types.

Layout (each module imports only modules listed before it):
- `types`, `errors`: the value types (integer-ns stamps) and the error family.
- `decode`, `pointcloud`: ROS messages -> value types.
- `base`: the `LogReader` interface, `TopicInfo`, `LogWarning`.
- `backends/`: one reader per format, each knowing only its format and `base`.
- `factory`: `open_log` - which backend reads a path, and which takes over after damage.
- `topics` (topic maps by role, presets, choice by message type), `clock` (time bases),
  `tf` (static tree, vessel frame), `posetrack` (vessel pose over time), `info`, `writers`.

Task files (when to plan, to where) are the pipeline's: `eval.tasks`; `eval.job` joins the two."""

from replay.base import LogReader, LogWarning, TopicInfo
from replay.clock import TimeBase, detect_time_base
from replay.errors import (
    ClockError,
    FrameError,
    LogCorruptError,
    LogError,
    LogFormatError,
    MissingTopicError,
    TopicChoiceError,
)
from replay.factory import open_log
from replay.posetrack import PoseSamples, PoseTrack, VesselPose
from replay.tf import StaticTf, find_vessel_frame
from replay.topics import PRESETS, TopicMap, choose_topics, guess_preset
from replay.types import Attitude, Datum, LidarScan, NavFix, Odometry, Record, StaticTransform

__all__ = [
    "PRESETS",
    "Attitude",
    "ClockError",
    "FrameError",
    "TimeBase",
    "TopicChoiceError",
    "Datum",
    "LidarScan",
    "LogCorruptError",
    "LogError",
    "LogFormatError",
    "LogReader",
    "LogWarning",
    "MissingTopicError",
    "NavFix",
    "Odometry",
    "PoseSamples",
    "PoseTrack",
    "Record",
    "StaticTf",
    "StaticTransform",
    "TopicInfo",
    "TopicMap",
    "VesselPose",
    "choose_topics",
    "detect_time_base",
    "find_vessel_frame",
    "guess_preset",
    "open_log",
]
