"""Lidar scans + vessel poses -> obstacle polygons (clustered, Douglas-Peucker simplified).

Public API: PerceptionParams, Obstacle, ObstacleMap, ScanStats, RunStats, PerceptionRun,
ObstacleMapper, PosedScan, perceive_scans (a pass over (scan, world_from_vessel) pairs; perception
never opens a log). See perception/mapper.py for the per-scan pipeline.
"""

from perception.mapper import ObstacleMapper
from perception.params import PerceptionParams
from perception.run import PosedScan, perceive_scans  # PosedScan: replay.types
from perception.types import Obstacle, ObstacleMap, PerceptionRun, RunStats, ScanStats

__all__ = [
    "Obstacle",
    "ObstacleMap",
    "ObstacleMapper",
    "PerceptionParams",
    "PerceptionRun",
    "PosedScan",
    "RunStats",
    "ScanStats",
    "perceive_scans",
]
