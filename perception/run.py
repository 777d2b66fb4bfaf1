"""perceive_scans: one streaming pass over posed lidar scans → obstacle maps at snapshot times.

Perception never opens a log: the caller (eval.job.Job.posed_scans) reads the log and hands over
`PosedScan`s — a scan, the vessel pose at its stamp (world_from_vessel, None when there is none)
and its log time (which decides which snapshot maps hold it) — plus each lidar's mount
(vessel_from_sensor) by frame.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Sequence

import numpy as np
from numpy.typing import NDArray

from perception.mapper import ObstacleMapper
from perception.params import PerceptionParams
from perception.types import ObstacleMap, PerceptionRun, RunStats
from replay.types import LidarScan, PosedScan

_DEFAULT_PARAMS = PerceptionParams()


def perceive_scans(
    scans: Iterable[PosedScan],
    *,
    vessel_from_sensor: Callable[[LidarScan], NDArray[np.float64]],
    params: PerceptionParams = _DEFAULT_PARAMS,
    snapshot_ns: Sequence[int] = (),
    on_scan: Callable[[LidarScan, NDArray[np.float64]], None] | None = None,
    stop_after_last_snapshot: bool = False,
) -> PerceptionRun:
    """Feed posed scans (in log-time order) through an ObstacleMapper in one pass.

    snapshot_ns are log times (ns). The map for a snapshot t is taken just before the first
    scan whose log time is > t, so it holds exactly the scans logged at or before t, with
    evidence decayed to t. Snapshots are returned in the order given. `vessel_from_sensor(scan)`
    gives the 4x4 mount of the scan's lidar (asked once per frame). on_scan(scan, world_points)
    sees every mapped scan with its filtered (N, 3) world points (empty for a scan without a
    pose). stop_after_last_snapshot ends the pass early (the final map is then the last
    snapshot's). Wall time and perception-only time are in the run stats.
    """
    wall0 = time.perf_counter()
    mapper = ObstacleMapper(params, vessel_from_sensor={})
    stats = RunStats()
    order = sorted(range(len(snapshot_ns)), key=lambda i: snapshot_ns[i])
    snaps: dict[int, ObstacleMap] = {}
    k = 0
    perception_s = 0.0
    for posed in scans:
        log_ns, rec = posed.log_time_ns, posed.scan
        while k < len(order) and log_ns > snapshot_ns[order[k]]:
            t0 = time.perf_counter()
            snaps[order[k]] = mapper.obstacle_map(int(snapshot_ns[order[k]]))
            perception_s += time.perf_counter() - t0
            k += 1
        if stop_after_last_snapshot and snapshot_ns and k == len(order):
            break
        if rec.frame_id not in mapper.sensors:
            mapper.add_sensor(rec.frame_id, np.asarray(vessel_from_sensor(rec), dtype=np.float64))
        t0 = time.perf_counter()
        scan_stats, pts = mapper.add_scan_points(rec, posed.world_from_vessel)
        perception_s += time.perf_counter() - t0
        stats.add(scan_stats)
        if on_scan is not None:
            on_scan(rec, pts)
    t0 = time.perf_counter()
    while k < len(order):
        snaps[order[k]] = mapper.obstacle_map(int(snapshot_ns[order[k]]))
        k += 1
    final = mapper.obstacle_map()
    perception_s += time.perf_counter() - t0
    stats.perception_s = perception_s
    stats.wall_s = time.perf_counter() - wall0
    stats.peak_tiles = mapper.peak_tiles
    stats.peak_grid_bytes = mapper.peak_grid_bytes
    return PerceptionRun(
        snapshots=tuple(snaps[i] for i in range(len(snapshot_ns))), final=final, stats=stats
    )
