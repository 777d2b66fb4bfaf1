"""Lidar scans + vessel poses -> obstacle polygons (clustered, Douglas-Peucker simplified).

Public API: PerceptionParams, Obstacle, ObstacleMap, ScanStats, RunStats, PerceptionRun,
ObstacleMapper, perceive_log. See perception/mapper.py for the per-scan pipeline.
"""

from perception.mapper import ObstacleMapper
from perception.params import PerceptionParams
from perception.run import perceive_log
from perception.types import Obstacle, ObstacleMap, PerceptionRun, RunStats, ScanStats

__all__ = [
    "Obstacle",
    "ObstacleMap",
    "ObstacleMapper",
    "PerceptionParams",
    "PerceptionRun",
    "RunStats",
    "ScanStats",
    "perceive_log",
]
