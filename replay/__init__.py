"""Read USV logs (ROS1 .bag, ROS2 bags with sqlite3/mcap storage, plain .mcap) into value types."""

from replay.errors import LogCorruptError, LogError, LogFormatError, MissingTopicError, TaskFileError
from replay.types import Attitude, LidarScan, NavFix, Odometry, Record, StaticTransform

__all__ = [
    "Attitude",
    "LidarScan",
    "LogCorruptError",
    "LogError",
    "LogFormatError",
    "MissingTopicError",
    "NavFix",
    "Odometry",
    "Record",
    "StaticTransform",
    "TaskFileError",
]
