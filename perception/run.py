"""perceive_log: one streaming pass over a log's lidar topics → obstacle maps at snapshot times."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from perception.mapper import ObstacleMapper
from perception.params import PerceptionParams
from perception.types import ObstacleMap, PerceptionRun, RunStats
from replay.errors import TaskFileError
from replay.types import LidarScan

VESSEL_FRAME = "base_link"
_DEFAULT_PARAMS = PerceptionParams()


def static_tf_for(reader: Any, tasks: Any) -> Any:
    """The log's static transforms (topics.tf_static, when the log has it) merged with the task
    file's "extrinsics" (which win)."""
    from replay.tf import StaticTf

    topic = getattr(tasks.topics, "tf_static", "/tf_static") or "/tf_static"
    tf = StaticTf({})
    if topic in reader.topics():
        tf = StaticTf.from_log(reader, topic=topic)
    extr = getattr(tasks, "extrinsics", None)
    if extr:
        tf = tf.merged(StaticTf.from_extrinsics(extr))
    return tf


def perceive_log(
    reader: Any,
    *,
    tasks: Any,
    params: PerceptionParams = _DEFAULT_PARAMS,
    snapshot_ns: Sequence[int] = (),
    on_scan: Callable[[LidarScan, NDArray[np.float64]], None] | None = None,
    pose_track: Any = None,
    static_tf: Any = None,
    stop_after_last_snapshot: bool = False,
) -> PerceptionRun:
    """Replay the task's lidar topics through an ObstacleMapper in one pass.

    snapshot_ns are log times (ns, same clock as reader.start_ns). The map for a snapshot t is
    taken just before the first scan whose log time is > t, so it holds exactly the scans logged
    at or before t, with evidence decayed to t. Snapshots are returned in the order given.
    on_scan(scan, world_points) sees every mapped scan with its filtered (N, 3) world points
    (empty for a scan skipped in a GPS dropout). pose_track / static_tf may be passed in when
    the caller has built them already (replay.posetrack.PoseTrack, replay.tf.StaticTf);
    stop_after_last_snapshot ends the pass early (the final map is then the last snapshot's).
    Wall time and perception-only time are in the run stats.
    """
    wall0 = time.perf_counter()
    topics = tasks.topics
    lidar_topics = list(topics.lidar) if not isinstance(topics.lidar, str) else [topics.lidar]
    if not lidar_topics:
        raise TaskFileError("task file: topics.lidar is empty; name the lidar PointCloud2 topics")
    if static_tf is None:
        static_tf = static_tf_for(reader, tasks)
    if pose_track is None:
        from replay.posetrack import PoseTrack

        pose_track = PoseTrack.from_log(
            reader, fix_topic=topics.fix, imu_topic=topics.imu, datum=tasks.datum
        )
    mapper = ObstacleMapper(params, vessel_from_sensor={})
    stats = RunStats()
    order = sorted(range(len(snapshot_ns)), key=lambda i: snapshot_ns[i])
    snaps: dict[int, ObstacleMap] = {}
    k = 0
    perception_s = 0.0
    for _topic, log_ns, rec in reader.messages(topics=lidar_topics):
        if not isinstance(rec, LidarScan):
            continue
        while k < len(order) and log_ns > snapshot_ns[order[k]]:
            t0 = time.perf_counter()
            snaps[order[k]] = mapper.obstacle_map(int(snapshot_ns[order[k]]))
            perception_s += time.perf_counter() - t0
            k += 1
        if stop_after_last_snapshot and snapshot_ns and k == len(order):
            break
        if rec.frame_id not in mapper.sensors:
            mapper.add_sensor(rec.frame_id, _lookup(static_tf, rec, reader))
        wfv = pose_track.world_from_vessel(rec.stamp_ns)
        t0 = time.perf_counter()
        scan_stats, pts = mapper.add_scan_points(rec, wfv)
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


def _lookup(static_tf: Any, scan: LidarScan, reader: Any) -> NDArray[np.float64]:
    try:
        return np.asarray(static_tf.lookup(VESSEL_FRAME, scan.frame_id), dtype=np.float64)
    except Exception as exc:  # the tf module raises its own LogError family; keep its message
        from replay.errors import LogError

        if isinstance(exc, LogError):
            raise
        raise TaskFileError(
            f"{getattr(reader, 'path', 'log')}: no transform {VESSEL_FRAME} <- {scan.frame_id} "
            f"for lidar topic {scan.topic} in /tf_static; add it to the log or an 'extrinsics' "
            f"entry to the task file ({exc})"
        ) from exc
