"""Read USV logs (ROS1 .bag, ROS2 bags with sqlite3/mcap storage, plain .mcap) into value types.

Task files (when to plan, to where) are the pipeline's: `eval.tasks`; `eval.job` joins the two."""

from replay.clock import TimeBase, detect_time_base
from replay.errors import (
    ClockError,
    FrameError,
    LogCorruptError,
    LogError,
    LogFormatError,
    MissingTopicError,
    TaskFileError,
    TopicChoiceError,
)
from replay.posetrack import Datum, PoseSamples, PoseTrack, VesselPose
from replay.presets import PRESETS, guess_preset
from replay.reader import LogReader, LogWarning, TopicInfo, open_log
from replay.tf import StaticTf, find_vessel_frame
from replay.topics import TopicMap, choose_topics
from replay.types import Attitude, LidarScan, NavFix, Odometry, Record, StaticTransform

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
    "TaskFileError",
    "TopicInfo",
    "TopicMap",
    "VesselPose",
    "choose_topics",
    "detect_time_base",
    "find_vessel_frame",
    "guess_preset",
    "open_log",
]
