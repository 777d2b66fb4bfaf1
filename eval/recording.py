"""Rerun recordings of a replay run: the log, the perceived map and the anytime planner.

All rerun logging of vvplan lives in this module; algorithms never log (they emit events that the
pipeline forwards here). One `Recording` writes one .rrd file (or an in-memory buffer in tests)
through an explicit `rerun.RecordingStream` (never the global one). Rerun's own wall-clock
`log_time` and `log_tick` timelines are switched off, so every row carries only our timelines.

Timelines
---------
``bag_time``           (timestamp) the log's own stamps (ns since the epoch, as recorded).
``planner_iteration``  (sequence)  anytime iteration number of one request (Alg. 3 main loop);
                       for a waypoint request the legs follow each other on it (leg k starts
                       after the last iteration of leg k-1).

Entity paths (ENU metres: x east, y north, z up; 2D views draw +y downwards, i.e. north down)
------------------------------------------------------------------------------------------------
On ``bag_time``:
  /world                        ViewCoordinates RIGHT_HAND_Z_UP (static)
  /world/lidar/<name>           Points3D   world-frame lidar returns after perception's filters,
                                           every `lidar_every_n`-th scan of each lidar, voxel-
                                           thinned (`lidar_voxel_m`) and capped (`lidar_max_points`)
  /world/vessel                 Transform3D world_from_vessel (position + attitude), 10 Hz
  /world/vessel/hull            Boxes3D    hull footprint box (static)
  /world/trail                  LineStrips3D vessel track (static, whole log)
  /world/truth                  LineStrips3D true obstacle outlines at their heights (static)
  /map/vessel                   Arrows2D   vessel position + heading (3 m arrow), 10 Hz
  /map/trail                    LineStrips2D vessel track (static)
  /map/obstacles                LineStrips2D perceived obstacle polygons (labels = ids)
  /map/truth                    LineStrips2D true obstacle outlines (static; only with truth)
  /map/plans/<request>/path     LineStrips2D final smoothed path, at the request's time
  /map/plans/<request>/start|goal Arrows2D start / goal poses
  /metrics/perception/objects   Scalars    number of perceived obstacles
On ``planner_iteration`` (one subtree per request; waypoint legs under .../leg_<kk>/):
  /plans/<request>[/leg_<kk>]/obstacles     LineStrips2D obstacle polygons given to the planner
  /plans/<request>[/leg_<kk>]/safety_bounds LineStrips2D B polygons added so far (d_safe)
  /plans/<request>[/leg_<kk>]/min_bounds    LineStrips2D K polygons added so far (d_min)
  /plans/<request>[/leg_<kk>]/nodes         Points2D   roadmap nodes
  /plans/<request>[/leg_<kk>]/edges         LineStrips2D roadmap edges (visibility + Dubins)
  /plans/<request>[/leg_<kk>]/voronoi       LineStrips2D Voronoi edges V'
  /plans/<request>[/leg_<kk>]/best_path     LineStrips2D best (unsmoothed) path so far
  /plans/<request>/path                     LineStrips2D final smoothed path (after the last
                                            iteration)
  /plans/<request>/start|goal               Arrows2D start / goal poses
  /metrics/<request>/cost                   Scalars best cost so far (m; current leg's)
  /metrics/<request>/t_ms                   Scalars elapsed planning time (ms; current leg's)

The default blueprint: a map 2D view (/map, bag_time), a planner 2D view per request (/plans/...,
planner_iteration), a 3D view (/world) and a time series view (/metrics).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

BAG_TIME = "bag_time"
PLANNER_ITERATION = "planner_iteration"

# Colours (RGB) used consistently across views.
C_OBSTACLE = (255, 140, 0)
C_TRUTH = (160, 160, 160)
C_SAFETY = (70, 130, 230)
C_MIN = (220, 50, 50)
C_NODE = (240, 240, 240)
C_EDGE = (120, 120, 120)
C_VORONOI = (190, 80, 220)
C_BEST = (250, 220, 40)
C_PATH = (40, 210, 90)
C_VESSEL = (0, 200, 255)
C_START = (0, 255, 0)
C_GOAL = (255, 0, 255)
C_LIDAR = (200, 200, 255)


@dataclass(frozen=True, slots=True)
class RecordingOptions:
    """What goes into a recording and how much of it (memory / file size knobs).

    lidar_every_n:    log every n-th scan of each lidar topic (10 Hz lidars, n=5 -> 2 Hz).
    lidar_voxel_m:    keep one point per voxel of this edge length (metres) in logged scans.
    lidar_max_points: cap per logged scan after voxel thinning (deterministic stride).
    pose_period_s:    bag-time spacing of the logged vessel poses (the pipeline samples the
                      pose track at this period).
    snapshots:        log the anytime roadmap progression (RoadmapSnapshot per iteration).
    max_edge_strips:  cap of roadmap edges drawn per snapshot (deterministic stride beyond it).
    """

    lidar_every_n: int = 5
    lidar_voxel_m: float = 0.2
    lidar_max_points: int = 3000
    pose_period_s: float = 0.1
    snapshots: bool = True
    max_edge_strips: int = 20000


def _import_rerun() -> Any:
    import rerun as rr

    return rr


def polygon_rings(geoms: Iterable[Any]) -> list[NDArray[np.float64]]:
    """Closed (M, 2) rings of every exterior and interior of shapely (Multi)Polygons."""
    rings: list[NDArray[np.float64]] = []
    for g in geoms:
        if g is None or g.is_empty:
            continue
        for part in getattr(g, "geoms", [g]):
            if part.geom_type != "Polygon":
                continue
            rings.append(np.asarray(part.exterior.coords, dtype=np.float64)[:, :2])
            rings.extend(np.asarray(r.coords, dtype=np.float64)[:, :2] for r in part.interiors)
    return rings


def voxel_thin(points: NDArray[Any], *, voxel_m: float, max_points: int) -> NDArray[np.float32]:
    """One point per voxel of edge `voxel_m` (the first in input order), then a deterministic
    stride down to `max_points`. Vectorised (np.unique over packed int64 voxel keys; 21 bits
    per axis, i.e. unique within +-200 km at 0.2 m voxels)."""
    pts = np.asarray(points, dtype=np.float32)[:, :3]
    if len(pts) == 0:
        return pts.reshape(0, 3)
    if voxel_m > 0:
        k = np.floor(pts / np.float32(voxel_m)).astype(np.int64) & 0x1FFFFF  # 21 bits per axis
        keys = k[:, 0] | (k[:, 1] << 21) | (k[:, 2] << 42)  # one int64 key per voxel
        _, first = np.unique(keys, return_index=True)
        pts = pts[np.sort(first)]
    if max_points > 0 and len(pts) > max_points:
        step = math.ceil(len(pts) / max_points)
        pts = pts[::step]
    return pts


def lidar_entity_name(topic: str) -> str:
    """'/lidar/front/points' -> 'front'; other topics -> their path with '/' -> '_'."""
    parts = [p for p in topic.split("/") if p]
    if len(parts) >= 2 and parts[-1] in ("points", "point_cloud", "cloud"):
        parts = parts[:-1]
    if len(parts) >= 2 and parts[0] in ("lidar", "lidars"):
        parts = parts[1:]
    name = "_".join(parts) or "lidar"
    return re.sub(r"[^A-Za-z0-9_\-]", "_", name)


def entity_name(name: str) -> str:
    """A request or log name made safe as one entity path component."""
    return re.sub(r"[^A-Za-z0-9_\-]", "_", name) or "_"


def _quaternions_xyzw(
    roll: NDArray[np.float64], pitch: NDArray[np.float64], yaw: NDArray[np.float64]
) -> NDArray[np.float64]:
    """(N, 4) x, y, z, w of intrinsic Z-Y-X (yaw, pitch, roll) rotations, vectorised."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.column_stack(
        [
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy,
        ]
    )


def default_blueprint(request_names: Sequence[str] = ()) -> Any:
    """Map 2D view (bag_time), one planner 2D view per request, 3D view and time series."""
    import rerun.blueprint as rrb

    planner_views = [
        rrb.Spatial2DView(name=f"planner: {name}", origin=f"/plans/{entity_name(name)}")
        for name in request_names
    ] or [rrb.Spatial2DView(name="planner", origin="/plans")]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Tabs(rrb.Spatial2DView(name="map", origin="/map"), *planner_views),
            rrb.Vertical(
                rrb.Spatial3DView(name="3D", origin="/world"),
                rrb.TimeSeriesView(name="anytime cost / time", origin="/metrics"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


class Recording:
    """One rerun recording (a .rrd file, or memory when `path` is None).

    Use as a context manager or call `close()` (flush + disconnect) in a finally block.
    """

    def __init__(
        self,
        path: str | Path | None,
        *,
        recording_id: str,
        application_id: str = "vvplan",
        options: RecordingOptions = RecordingOptions(),
        request_names: Sequence[str] = (),
    ) -> None:
        rr = _import_rerun()
        self._rr = rr
        self.path = None if path is None else Path(path)
        self.options = options
        self.rec = rr.RecordingStream(application_id, recording_id=recording_id)
        rr.set_log_time_enabled(False, recording=self.rec)
        self.rec.set_log_tick_enabled(False)
        blueprint = default_blueprint(request_names)
        if self.path is None:
            self._memory = self.rec.memory_recording()
            self.rec.send_blueprint(blueprint, make_active=True)
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._memory = None
            self.rec.save(str(self.path), default_blueprint=blueprint)
        self._scan_count: dict[str, int] = {}
        self._closed = False
        self.counts: dict[str, int] = {}
        self.rec.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    # ------------------------------------------------------------------ time helpers
    def _bag_time(self, stamp_ns: int) -> None:
        self.rec.reset_time()
        self.rec.set_time(BAG_TIME, timestamp=np.datetime64(int(stamp_ns), "ns"))

    def _iteration(self, iteration: int) -> None:
        self.rec.reset_time()
        self.rec.set_time(PLANNER_ITERATION, sequence=int(iteration))

    def _count(self, key: str) -> None:
        self.counts[key] = self.counts.get(key, 0) + 1

    # ------------------------------------------------------------------ bag_time: the log
    def log_lidar(self, stamp_ns: int, topic: str, world_xyz: ArrayLike) -> bool:
        """Log a (subsampled) world-frame scan; returns whether this scan was logged."""
        n = self._scan_count.get(topic, 0)
        self._scan_count[topic] = n + 1
        if n % max(1, self.options.lidar_every_n):
            return False
        pts = voxel_thin(
            np.asarray(world_xyz),
            voxel_m=self.options.lidar_voxel_m,
            max_points=self.options.lidar_max_points,
        )
        self._bag_time(stamp_ns)
        self.rec.log(
            f"/world/lidar/{lidar_entity_name(topic)}",
            self._rr.Points3D(pts, radii=0.04, colors=[C_LIDAR]),
        )
        self._count("lidar")
        return True

    def log_vessel_track(
        self,
        stamps_ns: ArrayLike,
        *,
        x: ArrayLike,
        y: ArrayLike,
        z: ArrayLike | None = None,
        roll_rad: ArrayLike | None = None,
        pitch_rad: ArrayLike | None = None,
        yaw_rad: ArrayLike,
    ) -> int:
        """Vessel poses on bag_time in one columnar send: /world/vessel (Transform3D, position
        + attitude) and /map/vessel (3 m heading arrow). Returns the number of poses logged."""
        rr = self._rr
        t = np.asarray(stamps_ns, dtype=np.int64).reshape(-1)
        n = len(t)
        if n == 0:
            return 0

        def col(v: ArrayLike | None) -> NDArray[np.float64]:
            return np.zeros(n) if v is None else np.asarray(v, dtype=np.float64).reshape(n)

        xs, ys, zs = col(x), col(y), col(z)
        quat = _quaternions_xyzw(col(roll_rad), col(pitch_rad), col(yaw_rad))
        yaw = col(yaw_rad)
        index = [rr.TimeColumn(BAG_TIME, timestamp=t.astype("datetime64[ns]"))]
        self.rec.send_columns(
            "/world/vessel",
            indexes=index,
            columns=rr.Transform3D.columns(
                translation=np.column_stack([xs, ys, zs]), quaternion=quat
            ),
        )
        self.rec.send_columns(
            "/map/vessel",
            indexes=index,
            columns=rr.Arrows2D.columns(
                origins=np.column_stack([xs, ys]),
                vectors=3.0 * np.column_stack([np.cos(yaw), np.sin(yaw)]),
            ).partition(np.ones(n, dtype=np.int64)),
        )
        self.rec.log(
            "/map/vessel", rr.Arrows2D.from_fields(colors=[C_VESSEL], radii=0.15), static=True
        )
        self.counts["pose"] = self.counts.get("pose", 0) + n
        return n

    def log_vessel_static(
        self, *, trail_xy: ArrayLike | None, length_m: float = 4.9, width_m: float = 2.4
    ) -> None:
        """Hull box and the whole vessel track (both static: logged once)."""
        rr = self._rr
        self.rec.log(
            "/world/vessel/hull",
            rr.Boxes3D(half_sizes=[[length_m / 2, width_m / 2, 0.4]], colors=[C_VESSEL]),
            static=True,
        )
        if trail_xy is not None:
            xy = np.asarray(trail_xy, dtype=np.float64).reshape(-1, 2)
            if len(xy) >= 2:
                self.rec.log(
                    "/map/trail", rr.LineStrips2D([xy], colors=[C_VESSEL], radii=0.05), static=True
                )
                xyz = np.column_stack([xy, np.zeros(len(xy))])
                self.rec.log(
                    "/world/trail",
                    rr.LineStrips3D([xyz], colors=[C_VESSEL], radii=0.05),
                    static=True,
                )

    def log_truth(
        self, polygons: Sequence[Any], *, labels: Sequence[str], heights_m: Sequence[float]
    ) -> None:
        """True obstacle outlines (static): 2D on /map/truth, 3D at their height on /world/truth."""
        rr = self._rr
        strips2, strips3, labs = [], [], []
        for poly, lab, h in zip(polygons, labels, heights_m, strict=True):
            for ring in polygon_rings([poly]):
                strips2.append(ring)
                strips3.append(np.column_stack([ring, np.full(len(ring), float(h))]))
                labs.append(lab)
        if not strips2:
            return
        self.rec.log(
            "/map/truth",
            rr.LineStrips2D(strips2, colors=[C_TRUTH], radii=0.03, labels=labs),
            static=True,
        )
        self.rec.log(
            "/world/truth", rr.LineStrips3D(strips3, colors=[C_TRUTH], radii=0.03), static=True
        )

    def log_obstacle_map(self, stamp_ns: int, polygons: Sequence[Any], ids: Sequence[int]) -> None:
        """Perceived obstacle polygons at `stamp_ns` (labels = obstacle ids)."""
        rr = self._rr
        strips, labels = [], []
        for poly, oid in zip(polygons, ids, strict=True):
            for ring in polygon_rings([poly]):
                strips.append(ring)
                labels.append(str(oid))
        self._bag_time(stamp_ns)
        self.rec.log(
            "/map/obstacles",
            rr.LineStrips2D(strips, colors=[C_OBSTACLE], radii=0.06, labels=labels),
        )
        self.rec.log("/metrics/perception/objects", rr.Scalars(float(len(polygons))))
        self._count("obstacle_map")

    # ------------------------------------------------------------------ planner_iteration
    def planner_observer(
        self, request: str, *, leg: int | None = None, iteration_offset: int = 0
    ) -> PlannerObserver:
        """Callbacks (`on_iteration`, `on_snapshot`) that log one planner run of `request`."""
        return PlannerObserver(self, request, leg=leg, iteration_offset=iteration_offset)

    def log_planner_input(
        self, request: str, polygons: Sequence[Any], *, leg: int | None = None, iteration: int = 0
    ) -> None:
        self._iteration(iteration)
        self.rec.log(
            f"{_plan_root(request, leg)}/obstacles",
            self._rr.LineStrips2D(polygon_rings(polygons), colors=[C_OBSTACLE], radii=0.06),
        )

    def log_final_plan(
        self,
        request: str,
        *,
        poses: ArrayLike,
        start: Sequence[float],
        goal: Sequence[float],
        iteration: int,
        stamp_ns: int | None,
    ) -> None:
        """The final smoothed path and start/goal poses, on planner_iteration (after the last
        iteration) and, when `stamp_ns` is given, on bag_time under /map/plans/<request>."""
        rr = self._rr
        xy = np.asarray(poses, dtype=np.float64).reshape(-1, 3)[:, :2]
        root = f"/plans/{entity_name(request)}"

        def _emit(prefix: str) -> None:
            if len(xy) >= 2:
                self.rec.log(f"{prefix}/path", rr.LineStrips2D([xy], colors=[C_PATH], radii=0.12))
            for key, pose, col in (("start", start, C_START), ("goal", goal, C_GOAL)):
                x, y, h = (float(v) for v in pose)
                self.rec.log(
                    f"{prefix}/{key}",
                    rr.Arrows2D(
                        origins=[[x, y]],
                        vectors=[[3.0 * math.cos(h), 3.0 * math.sin(h)]],
                        colors=[col],
                        radii=0.15,
                        labels=[key],
                    ),
                )

        self._iteration(iteration)
        _emit(root)
        if stamp_ns is not None:
            self._bag_time(stamp_ns)
            _emit(f"/map/plans/{entity_name(request)}")
        self._count("final_plan")

    def close(self) -> None:
        """Flush and disconnect (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            self.rec.flush()
        finally:
            self.rec.disconnect()

    def memory_bytes(self) -> bytes:
        """RRD bytes of an in-memory recording (tests)."""
        if self._memory is None:
            raise ValueError("memory_bytes() is only available for in-memory recordings")
        self.rec.flush()
        return bytes(self._memory.drain_as_bytes())

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _plan_root(request: str, leg: int | None) -> str:
    root = f"/plans/{entity_name(request)}"
    return root if leg is None else f"{root}/leg_{leg:02d}"


class PlannerObserver:
    """Forwards planner events of one run to a Recording (planner_iteration timeline).

    `on_iteration(IterationEvent)` logs the cost / elapsed-time scalars; `on_snapshot(
    RoadmapSnapshot)` logs the roadmap so far (B, K, nodes, edges, V', best path).
    `last_iteration` is the highest timeline value used, so a following leg can continue after it.
    """

    def __init__(
        self, recording: Recording, request: str, *, leg: int | None, iteration_offset: int
    ):
        self.recording = recording
        self.request = request
        self.leg = leg
        self.offset = int(iteration_offset)
        self.last_iteration = self.offset
        self.root = _plan_root(request, leg)
        self.metrics_root = f"/metrics/{entity_name(request)}"

    def on_iteration(self, event: Any) -> None:
        rr = self.recording._rr
        it = self.offset + int(event.iteration)
        self.last_iteration = max(self.last_iteration, it)
        self.recording._iteration(it)
        if event.cost is not None and math.isfinite(event.cost):
            self.recording.rec.log(f"{self.metrics_root}/cost", rr.Scalars(float(event.cost)))
        self.recording.rec.log(f"{self.metrics_root}/t_ms", rr.Scalars(float(event.t_s) * 1e3))
        self.recording._count("iteration")

    def on_snapshot(self, snap: Any) -> None:
        if not self.recording.options.snapshots:
            return
        rr = self.recording._rr
        rec = self.recording.rec
        it = self.offset + int(snap.iteration)
        self.last_iteration = max(self.last_iteration, it)
        self.recording._iteration(it)
        rec.log(
            f"{self.root}/safety_bounds",
            rr.LineStrips2D(polygon_rings(snap.safety_bounds), colors=[C_SAFETY], radii=0.05),
        )
        rec.log(
            f"{self.root}/min_bounds",
            rr.LineStrips2D(polygon_rings(snap.min_bounds), colors=[C_MIN], radii=0.05),
        )
        nodes = np.asarray(snap.node_xy, dtype=np.float64).reshape(-1, 2)
        rec.log(f"{self.root}/nodes", rr.Points2D(nodes, radii=0.12, colors=[C_NODE]))
        edges = [np.asarray(s, dtype=np.float64).reshape(-1, 2) for s in snap.edge_strips]
        cap = self.recording.options.max_edge_strips
        if cap > 0 and len(edges) > cap:
            edges = edges[:: math.ceil(len(edges) / cap)]
        rec.log(f"{self.root}/edges", rr.LineStrips2D(edges, colors=[C_EDGE], radii=0.02))
        vor = [np.asarray(s, dtype=np.float64).reshape(-1, 2) for s in snap.voronoi_strips]
        rec.log(f"{self.root}/voronoi", rr.LineStrips2D(vor, colors=[C_VORONOI], radii=0.04))
        best = snap.best_path_xy
        if best is not None and len(best) >= 2:
            rec.log(
                f"{self.root}/best_path",
                rr.LineStrips2D(
                    [np.asarray(best, dtype=np.float64)[:, :2]], colors=[C_BEST], radii=0.1
                ),
            )
        self.recording._count("snapshot")
