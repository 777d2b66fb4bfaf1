"""Read USV logs (ROS1 .bag, ROS2 bags with sqlite3/mcap storage, plain .mcap) into value types."""

from replay.errors import (
    LogCorruptError,
    LogError,
    LogFormatError,
    MissingTopicError,
    TaskFileError,
)
from replay.posetrack import Datum, PoseSamples, PoseTrack, VesselPose
from replay.presets import PRESETS, guess_preset
from replay.reader import LogReader, LogWarning, TopicInfo, open_log
from replay.tasks import Request, TaskSpec, TopicMap, check_topics, load_tasks, task_file_for
from replay.tf import StaticTf
from replay.types import Attitude, LidarScan, NavFix, Odometry, Record, StaticTransform

__all__ = [
    "PRESETS",
    "Attitude",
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
    "Request",
    "StaticTf",
    "StaticTransform",
    "TaskSpec",
    "TaskFileError",
    "TopicInfo",
    "TopicMap",
    "VesselPose",
    "check_topics",
    "guess_preset",
    "load_tasks",
    "open_log",
    "task_file_for",
]
