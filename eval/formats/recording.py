"""Rerun recordings of a replay run: the log, the perceived map and the anytime planner.

All rerun logging of vvplan lives in this module; algorithms never log (they emit events that the
pipeline forwards here). One `Recording` writes one .rrd file (or an in-memory buffer in tests)
through an explicit `rerun.RecordingStream` (never the global one). Rerun's own wall-clock
`log_time` and `log_tick` timelines are switched off, so every row carries only our timelines.

This docstring is the one place where entity paths and timelines are documented (README.md
points here and summarises it).

Timelines
---------
``bag_time``           (timestamp) the log's own stamps (ns since the epoch, as recorded). The
                       planner's rows sit on it too: an iteration that finished t_s seconds into
                       planning is at (request time + t_s); the legs of a waypoint request follow
                       each other (leg k starts when leg k-1 finished). So the end of bag_time
                       shows the final map, every plan and the last roadmap.
``planner_iteration``  (sequence)  anytime iterations (Alg. 3 main loop) of the whole run: the
                       requests follow each other in task-file order and the legs of a waypoint
                       request follow each other (leg k starts after leg k-1's last iteration).
                       A request's first value carries its input (obstacles, start pose).

Entity paths (ENU metres: x east, y north, z up)
------------------------------------------------
The 2-D views draw north up: `/map` and `/plans` carry a static Transform3D that mirrors y for
display (rerun's 2-D y axis points down). The logged data stay in ENU; the mirror is a view
transform only (a hovered position in a 2-D view shows -y).

On ``bag_time`` (log data):
  /world                        ViewCoordinates RIGHT_HAND_Z_UP (static)
  /world/lidar/<name>           Points3D   world-frame lidar returns after perception's filters,
                                           one colour per lidar, every `lidar_every_n`-th scan,
                                           voxel-thinned (`lidar_voxel_m`), capped
                                           (`lidar_max_points`); the 3-D view accumulates the
                                           last `lidar_accumulate_s` seconds
  /world/vessel                 Transform3D world_from_vessel (position + attitude), 10 Hz; on
                                           planner_iteration: the request's start pose
  /world/vessel/hull|heading    Boxes3D / Arrows3D hull box and heading arrow (static)
  /world/trail                  LineStrips3D vessel track (static, whole log)
  /world/truth                  LineStrips3D true obstacle outlines at their heights (static)
  /map/vessel                   Transform3D map_from_vessel (x, y, yaw), 10 Hz; on
                                           planner_iteration: the request's start pose
  /map/vessel/hull|heading      LineStrips2D / Arrows2D hull outline and 6 m heading arrow
  /map/trail                    LineStrips2D vessel track (static)
  /map/obstacles                LineStrips2D perceived obstacle polygons (labels = ids, hidden
                                           when a truth file names the obstacles)
  /map/truth                    LineStrips2D true obstacle outlines with names (static)
  /map/plans/<request>/path     LineStrips2D final smoothed path (all legs), when planned
  /map/plans/<request>/start|goal Arrows2D start / goal poses
  /map/plans/<request>/waypoints  Arrows2D  intermediate waypoints, numbered 1..n-1 (the goal
                                           is waypoint n)
  /metrics/perception/objects   Scalars    number of perceived obstacles
On ``planner_iteration`` and ``bag_time`` (the planner; waypoint legs under .../leg_<kk>/):
  /plans/<request>/obstacles                the obstacle polygons given to the planner
  /plans/<request>/start|goal|waypoints     Arrows2D start, goal and numbered waypoints
  /plans/<request>[/leg_<kk>]/safety_bounds LineStrips2D B polygons added so far (d_safe)
  /plans/<request>[/leg_<kk>]/min_bounds    LineStrips2D K polygons added so far (d_min)
  /plans/<request>[/leg_<kk>]/nodes         Points2D   roadmap nodes
  /plans/<request>[/leg_<kk>]/edges         LineStrips2D roadmap edges (visibility + Dubins)
  /plans/<request>[/leg_<kk>]/voronoi       LineStrips2D Voronoi edges V'
  /plans/<request>[/leg_<kk>]/best_path     LineStrips2D best (unsmoothed) path so far
                                            (a leg's roadmap is cleared when the next leg starts)
  /plans/<request>/path                     LineStrips2D final smoothed path (one-leg request)
  /plans/<request>/path/leg_<kk>            LineStrips2D final smoothed path of leg kk (waypoint
                                            request; one entity per leg, toggleable)
  /metrics/<request>[/leg_<kk>]/cost        Scalars best cost so far (m) of the request / leg
  /metrics/<request>[/leg_<kk>]/t_ms        Scalars elapsed planning time (ms; planner_iteration
                                            only: on bag_time it is the x axis already)
  /metrics/<request>/legs/cost_m|time_ms    BarChart per-leg cost (m) / planning time (ms) of
                                            the legs so far (a row as each leg finishes)

Replanning along the log (eval/replan.py, `log_replans`) adds /map/replan/<request>/... and
/metrics/replan/<request>/{cost_m,total_ms,frechet_prev_m} on its own `replan_tick` timeline
(and bag_time); the pipeline tells the Recording (`note_replans`) so the blueprint plots them.

The blueprint (sent when the recording closes, so it knows the request times and extents):
a tab per 2-D view (map, then a planner view per request; north up, zoomed on the content), a
3-D view that follows the vessel, and plot tabs (per request: best cost against planning time;
per waypoint request: cost and time per leg as bars; per replanned request: cost, planning
time and Fréchet distance, one plot each; perceived objects). The time panel is on bag_time,
following, so the viewer opens at the end of the log with everything visible.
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

from replay.rotation import rpy_to_quat

BAG_TIME = "bag_time"
PLANNER_ITERATION = "planner_iteration"

# Colours (RGB / RGBA) used consistently across views.
C_OBSTACLE = (255, 140, 0)
C_TRUTH = (175, 175, 175)
C_SAFETY = (80, 140, 240, 220)
C_MIN = (220, 60, 60, 200)
C_NODE = (200, 200, 200, 200)
C_EDGE = (150, 150, 150, 40)
C_VORONOI = (215, 90, 255)
C_BEST = (250, 220, 40)
C_PATH = (40, 210, 90)
C_PATH_ALT = (170, 240, 60)  # every other leg of a waypoint request
C_VESSEL = (0, 200, 255)
C_START = (0, 255, 0)
C_GOAL = (255, 0, 255)
C_WAYPOINT = (255, 255, 255)
LIDAR_PALETTE = (
    (255, 120, 100),
    (240, 200, 60),
    (110, 170, 255),
    (200, 130, 255),
    (120, 230, 200),
    (255, 160, 220),
)

# 2-D draw order: higher is drawn on top.
Z_TRAIL = 1.0
Z_SAFETY = 2.0
Z_MIN = 3.0
Z_TRUTH = 4.0
Z_OBSTACLE = 5.0
Z_EDGE = 6.0
Z_NODE = 7.0
Z_VORONOI = 8.0
Z_BEST = 9.0
Z_PATH = 10.0
Z_POSES = 11.0
Z_VESSEL = 12.0

# Display transform of the 2-D roots: mirror y so that north is up in rerun's 2-D views.
NORTH_UP = ((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 1.0))
ARROW_M = 3.0  # start / goal / waypoint arrow length


@dataclass(frozen=True, slots=True)
class RecordingOptions:
    """What goes into a recording and how much of it (memory / file size knobs).

    lidar_every_n:      log every n-th scan of each lidar topic (10 Hz lidars, n=5 -> 2 Hz).
    lidar_voxel_m:      keep one point per voxel of this edge length (metres) in logged scans.
    lidar_max_points:   cap per logged scan after voxel thinning (deterministic stride).
    lidar_accumulate_s: the 3-D view shows the scans of the last this many seconds (view
                        setting: nothing is duplicated in the file).
    pose_period_s:      bag-time spacing of the logged vessel poses (the pipeline samples the
                        pose track at this period).
    snapshots:          log the anytime roadmap progression (RoadmapSnapshot per iteration).
    max_edge_strips:    cap of roadmap edges drawn per snapshot (deterministic stride beyond it).
    """

    lidar_every_n: int = 5
    lidar_voxel_m: float = 0.2
    lidar_max_points: int = 3000
    lidar_accumulate_s: float = 3.0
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


class Extent:
    """Axis-aligned bounds (metres, ENU) of what a 2-D view shows; grown as data are logged."""

    def __init__(self) -> None:
        self.lo = np.array([np.inf, np.inf])
        self.hi = np.array([-np.inf, -np.inf])

    def add(self, xy: ArrayLike) -> None:
        pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        pts = pts[np.isfinite(pts).all(axis=1)]
        if len(pts):
            self.lo = np.minimum(self.lo, pts.min(axis=0))
            self.hi = np.maximum(self.hi, pts.max(axis=0))

    def add_rings(self, rings: Iterable[NDArray[np.float64]]) -> None:
        for r in rings:
            self.add(r)

    def bounds(self, pad_m: float = 8.0) -> tuple[float, float, float, float] | None:
        """(xmin, ymin, xmax, ymax) padded by `pad_m`, or None when nothing was added."""
        if not np.isfinite(self.lo).all():
            return None
        lo, hi = self.lo - pad_m, self.hi + pad_m
        return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))


@dataclass(frozen=True, slots=True)
class RequestView:
    """What the blueprint needs to know about one recorded request."""

    name: str
    stamp_ns: int | None = None  # the request's bag time (map stamp)
    planning_s: float = 0.0  # total planning time of the request (all legs)
    legs: int = 1
    bounds: tuple[float, float, float, float] | None = None  # ENU extent of its planner view


@dataclass(frozen=True, slots=True)
class BlueprintLayout:
    """Inputs of `build_blueprint`: requests, the map's extent, the vessel's last pose."""

    requests: tuple[RequestView, ...] = ()
    map_bounds: tuple[float, float, float, float] | None = None
    vessel_pose: tuple[float, float, float] | None = None  # x, y, yaw_rad (last logged)
    lidar_accumulate_s: float = 3.0
    replans: tuple[str, ...] = ()  # requests replanned along the log (eval/replan.py)


def _north_up_bounds(bounds: tuple[float, float, float, float] | None) -> Any:
    """VisualBounds2D of an ENU box in the mirrored (north-up) view space."""
    import rerun.blueprint as rrb

    if bounds is None:
        return None
    xmin, ymin, xmax, ymax = bounds
    return rrb.VisualBounds2D(x_range=(xmin, xmax), y_range=(-ymax, -ymin))


def build_blueprint(layout: BlueprintLayout) -> Any:
    """The viewer layout: 2-D tabs (map, a planner view per request), a 3-D view following the
    vessel (lidar of the last few seconds) and plot tabs; time panel on bag_time, following."""
    import rerun.blueprint as rrb

    planner_views = [
        rrb.Spatial2DView(
            name=f"planner: {r.name}",
            origin="/",
            contents=[f"/plans/{entity_name(r.name)}/**"],
            visual_bounds=_north_up_bounds(r.bounds),
        )
        for r in layout.requests
    ]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Tabs(
                rrb.Spatial2DView(
                    name="map",
                    origin="/",
                    contents=["/map/**"],
                    visual_bounds=_north_up_bounds(layout.map_bounds),
                ),
                *planner_views,
            ),
            rrb.Vertical(_view_3d(layout), rrb.Tabs(*_plot_views(layout)), row_shares=[1, 1]),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline=BAG_TIME, play_state="following", state="collapsed"),
        collapse_panels=True,
    )


def _plot_views(layout: BlueprintLayout) -> list[Any]:
    """Per request: best cost against planning time (per leg for waypoint requests, with bar
    charts of cost and time per leg); per replanned request its three figures; perception."""
    import rerun.blueprint as rrb

    plots: list[Any] = []
    for r in layout.requests:
        e = entity_name(r.name)
        if r.legs > 1:
            plots.append(
                rrb.BarChartView(
                    name=f"{r.name}: cost per leg (m)", origin=f"/metrics/{e}/legs/cost_m"
                )
            )
            plots.append(
                rrb.BarChartView(
                    name=f"{r.name}: planning time per leg (ms)",
                    origin=f"/metrics/{e}/legs/time_ms",
                )
            )
            series = [f"/metrics/{e}/leg_{k:02d}/cost" for k in range(1, r.legs + 1)]
            title = f"{r.name}: best cost per leg (m) vs planning time"
        else:
            series = [f"/metrics/{e}/cost"]
            title = f"{r.name}: best cost (m) vs planning time"
        plots.append(rrb.TimeSeriesView(name=title, origin=f"/metrics/{e}", contents=series))
    for name in layout.replans:  # eval.replan.log_replans: one series per figure
        for leaf, what in (
            ("cost_m", "cost (m)"),
            ("total_ms", "planning time (ms)"),
            ("frechet_prev_m", "Fréchet to the previous plan (m)"),
        ):
            plots.append(
                rrb.TimeSeriesView(
                    name=f"replans: {name} {what}",
                    origin=f"/metrics/replan/{name}",
                    contents=[f"/metrics/replan/{name}/{leaf}"],
                )
            )
    plots.append(rrb.TimeSeriesView(name="perceived objects", origin="/metrics/perception"))
    return plots


def _view_3d(layout: BlueprintLayout) -> Any:
    """3-D view of /world following the vessel, showing the lidar of the last few seconds."""
    import rerun.blueprint as rrb

    eye = None
    if layout.vessel_pose is not None:
        # from the south and above (north away from the viewer, like the map), following the
        # vessel at a distance that shows the map around it
        x, y, _ = layout.vessel_pose
        size = 60.0
        if layout.map_bounds is not None:
            xmin, ymin, xmax, ymax = layout.map_bounds
            size = min(max(xmax - xmin, ymax - ymin, 30.0), 120.0)
        eye = rrb.EyeControls3D(
            position=[x, y - 0.3 * size, 0.45 * size],
            look_target=[x, y, 0.0],
            eye_up=[0.0, 0.0, 1.0],
            tracking_entity="/world/vessel",
        )
    acc = max(0.0, float(layout.lidar_accumulate_s))
    view3d = rrb.Spatial3DView(
        name=f"3D (lidar of the last {acc:g} s)",
        origin="/world",
        eye_controls=eye,
        time_ranges=rrb.VisibleTimeRange(
            BAG_TIME,
            start=rrb.TimeRangeBoundary.cursor_relative(seconds=-acc),
            end=rrb.TimeRangeBoundary.cursor_relative(),
        ),
    )
    return view3d


def _arrows(poses: Sequence[Sequence[float]]) -> tuple[list[list[float]], list[list[float]]]:
    origins, vectors = [], []
    for x, y, h in ((float(a), float(b), float(c)) for a, b, c in poses):
        origins.append([x, y])
        vectors.append([ARROW_M * math.cos(h), ARROW_M * math.sin(h)])
    return origins, vectors


def _hull_outline(length_m: float, width_m: float) -> NDArray[np.float64]:
    """Closed hull outline in the vessel frame (x forward): a box with a pointed bow."""
    hl, hw = length_m / 2, width_m / 2
    return np.array([[hl, 0], [hl / 2, hw], [-hl, hw], [-hl, -hw], [hl / 2, -hw], [hl, 0]], float)


class Recording:
    """One rerun recording (a .rrd file, or memory when `path` is None).

    Use as a context manager or call `close()` (flush + disconnect) in a finally block. The
    final blueprint is sent on close (see the module docstring).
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
        if self.path is None:
            self._memory = self.rec.memory_recording()
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._memory = None
            self.rec.save(str(self.path))
        self._scan_count: dict[str, int] = {}
        self._lidar_colors: dict[str, tuple[int, int, int]] = {}
        self._closed = False
        self._has_truth = False
        self._next_iteration = 0
        self._requests: dict[str, RequestView] = {n: RequestView(n) for n in request_names}
        self._vessel_pose: tuple[float, float, float] | None = None
        self._replans: list[str] = []
        self.map_extent = Extent()
        self.counts: dict[str, int] = {}
        self.rec.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for root in ("/map", "/plans"):
            self.rec.log(root, rr.Transform3D(mat3x3=NORTH_UP), static=True)

    # ------------------------------------------------------------------ time helpers
    def _bag_time(self, stamp_ns: int) -> None:
        self._at(iteration=None, stamp_ns=stamp_ns)

    def _iteration(self, iteration: int) -> None:
        self._at(iteration=iteration, stamp_ns=None)

    def _at(self, *, iteration: int | None, stamp_ns: int | None) -> None:
        """The time of the next rows: a planner_iteration value, a bag_time stamp, or both."""
        self.rec.reset_time()
        if iteration is not None:
            self.rec.set_time(PLANNER_ITERATION, sequence=int(iteration))
        if stamp_ns is not None:
            self.rec.set_time(BAG_TIME, timestamp=np.datetime64(int(stamp_ns), "ns"))

    def _count(self, key: str) -> None:
        self.counts[key] = self.counts.get(key, 0) + 1

    # ------------------------------------------------------------------ bag_time: the log
    def lidar_color(self, topic: str) -> tuple[int, int, int]:
        """One palette colour per lidar, in order of first appearance."""
        name = lidar_entity_name(topic)
        if name not in self._lidar_colors:
            self._lidar_colors[name] = LIDAR_PALETTE[len(self._lidar_colors) % len(LIDAR_PALETTE)]
        return self._lidar_colors[name]

    def log_lidar(self, stamp_ns: int, topic: str, world_xyz: ArrayLike) -> bool:
        """Log a (subsampled) world-frame scan; returns whether this scan was logged."""
        color = self.lidar_color(topic)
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
            self._rr.Points3D(pts, radii=self._rr.Radius.ui_points(2.0), colors=[color]),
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
        + attitude) and /map/vessel (Transform3D, x, y, yaw). Returns the number of poses."""
        rr = self._rr
        t = np.asarray(stamps_ns, dtype=np.int64).reshape(-1)
        n = len(t)
        if n == 0:
            return 0

        def col(v: ArrayLike | None) -> NDArray[np.float64]:
            return np.zeros(n) if v is None else np.asarray(v, dtype=np.float64).reshape(n)

        xs, ys, zs, yaw = col(x), col(y), col(z), col(yaw_rad)
        quat = rpy_to_quat(col(roll_rad), col(pitch_rad), yaw)
        index = [rr.TimeColumn(BAG_TIME, timestamp=t.astype("datetime64[ns]"))]
        self.rec.send_columns(
            "/world/vessel",
            indexes=index,
            columns=rr.Transform3D.columns(
                translation=np.column_stack([xs, ys, zs]), quaternion=quat
            ),
        )
        zero = np.zeros(n)
        self.rec.send_columns(
            "/map/vessel",
            indexes=index,
            columns=rr.Transform3D.columns(
                translation=np.column_stack([xs, ys, zero]),
                quaternion=rpy_to_quat(zero, zero, yaw),
            ),
        )
        self._vessel_pose = (float(xs[-1]), float(ys[-1]), float(yaw[-1]))
        self.map_extent.add(np.column_stack([xs, ys]))
        self.counts["pose"] = self.counts.get("pose", 0) + n
        return n

    def _log_vessel_pose(self, pose: Sequence[float], *, iteration: int) -> None:
        """The vessel at `pose` (x, y, yaw) on planner_iteration (both roots)."""
        rr = self._rr
        x, y, h = (float(v) for v in pose)
        self._iteration(iteration)
        q = rpy_to_quat(np.zeros(1), np.zeros(1), np.array([h]))[0]
        for root in ("/world/vessel", "/map/vessel"):
            self.rec.log(root, rr.Transform3D(translation=[x, y, 0.0], quaternion=q))

    def log_vessel_static(
        self, *, trail_xy: ArrayLike | None, length_m: float = 4.9, width_m: float = 2.4
    ) -> None:
        """Hull box / outline with a heading arrow (3-D and 2-D, in the vessel frame) and the
        whole vessel track (all static: logged once)."""
        rr = self._rr
        self.rec.log(
            "/world/vessel/hull",
            rr.Boxes3D(
                half_sizes=[[length_m / 2, width_m / 2, 0.4]],
                colors=[C_VESSEL],
                fill_mode="solid",
            ),
            static=True,
        )
        self.rec.log(
            "/world/vessel/heading",
            rr.Arrows3D(
                origins=[[0.0, 0.0, 0.6]],
                vectors=[[6.0, 0.0, 0.0]],
                colors=[C_VESSEL],
                radii=0.15,
                labels=["vessel"],
            ),
            static=True,
        )
        self.rec.log(
            "/map/vessel/hull",
            rr.LineStrips2D(
                [_hull_outline(length_m, width_m)],
                colors=[C_VESSEL],
                radii=0.15,
                draw_order=Z_VESSEL,
            ),
            static=True,
        )
        self.rec.log(
            "/map/vessel/heading",
            rr.Arrows2D(
                origins=[[0.0, 0.0]],
                vectors=[[6.0, 0.0]],
                colors=[C_VESSEL],
                radii=0.2,
                labels=["vessel"],
                draw_order=Z_VESSEL,
            ),
            static=True,
        )
        if trail_xy is not None:
            xy = np.asarray(trail_xy, dtype=np.float64).reshape(-1, 2)
            if len(xy) >= 2:
                self.map_extent.add(xy)
                self.rec.log(
                    "/map/trail",
                    rr.LineStrips2D(
                        [xy], colors=[(*C_VESSEL, 110)], radii=0.05, draw_order=Z_TRAIL
                    ),
                    static=True,
                )
                xyz = np.column_stack([xy, np.zeros(len(xy))])
                self.rec.log(
                    "/world/trail",
                    rr.LineStrips3D([xyz], colors=[(*C_VESSEL, 110)], radii=0.05),
                    static=True,
                )

    def log_truth(
        self, polygons: Sequence[Any], *, labels: Sequence[str], heights_m: Sequence[float]
    ) -> None:
        """True obstacle outlines (static): 2D on /map/truth (named), 3D at their height on
        /world/truth. Once truth is logged, perceived ids are no longer drawn over the names."""
        rr = self._rr
        strips2, strips3, labs = [], [], []
        for poly, lab, h in zip(polygons, labels, heights_m, strict=True):
            for ring in polygon_rings([poly]):
                strips2.append(ring)
                strips3.append(np.column_stack([ring, np.full(len(ring), float(h))]))
                labs.append(lab)
        if not strips2:
            return
        self._has_truth = True
        self.map_extent.add_rings(strips2)
        self.rec.log(
            "/map/truth",
            rr.LineStrips2D(strips2, colors=[C_TRUTH], radii=0.04, labels=labs, draw_order=Z_TRUTH),
            static=True,
        )
        self.rec.log(
            "/world/truth", rr.LineStrips3D(strips3, colors=[C_TRUTH], radii=0.03), static=True
        )

    def log_obstacle_map(self, stamp_ns: int, polygons: Sequence[Any], ids: Sequence[int]) -> None:
        """Perceived obstacle polygons at `stamp_ns` (labels = obstacle ids; hidden when truth
        names are drawn)."""
        rr = self._rr
        strips, labels = [], []
        for poly, oid in zip(polygons, ids, strict=True):
            for ring in polygon_rings([poly]):
                strips.append(ring)
                labels.append(str(oid))
        self.map_extent.add_rings(strips)
        self._bag_time(stamp_ns)
        self.rec.log(
            "/map/obstacles",
            rr.LineStrips2D(
                strips,
                colors=[C_OBSTACLE],
                radii=0.08,
                labels=labels,
                show_labels=not self._has_truth,
                draw_order=Z_OBSTACLE,
            ),
        )
        self.rec.log("/metrics/perception/objects", rr.Scalars(float(len(polygons))))
        self._count("obstacle_map")

    # ------------------------------------------------------------------ the planner
    def begin_request(
        self,
        request: str,
        *,
        stamp_ns: int | None,
        chain: Sequence[Sequence[float]],
        obstacles: Sequence[Any] = (),
    ) -> RequestRecorder:
        """Start recording one request: `chain` = start, [waypoints...,] goal poses (x, y,
        yaw); its rows begin after every earlier request's on planner_iteration."""
        return RequestRecorder(self, request, stamp_ns=stamp_ns, chain=chain, obstacles=obstacles)

    def planner_observer(
        self, request: str, *, leg: int | None = None, iteration_offset: int = 0
    ) -> PlannerObserver:
        """Callbacks (`on_iteration`, `on_snapshot`) that log one planner run of `request` on
        planner_iteration only (no request context; `begin_request` is the full form)."""
        return PlannerObserver(self, request, leg=leg, iteration_offset=iteration_offset)

    def log_planner_input(
        self, request: str, polygons: Sequence[Any], *, leg: int | None = None, iteration: int = 0
    ) -> None:
        """The obstacle polygons given to the planner, at `iteration`."""
        self._iteration(iteration)
        self.rec.log(
            f"{_plan_root(request, leg)}/obstacles",
            self._rr.LineStrips2D(
                polygon_rings(polygons), colors=[C_OBSTACLE], radii=0.08, draw_order=Z_OBSTACLE
            ),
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
        """The final smoothed path and start/goal poses of a one-leg request, on
        planner_iteration (after the last iteration) and, when `stamp_ns` is given, on
        bag_time under /map/plans/<request>."""
        xy = np.asarray(poses, dtype=np.float64).reshape(-1, 3)[:, :2]
        root = f"/plans/{entity_name(request)}"
        self._iteration(iteration)
        if len(xy) >= 2:
            self._log_path(f"{root}/path", [xy])
        self._log_poses(root, [start, goal])
        if stamp_ns is not None:
            self._log_map_plan(request, xy, [start, goal], stamp_ns=stamp_ns)
        self._count("final_plan")

    # ------------------------------------------------------------------ drawing helpers
    def _log_path(
        self, entity: str, strips: Sequence[NDArray[np.float64]], *, alt: bool = False
    ) -> None:
        self.rec.log(
            entity,
            self._rr.LineStrips2D(
                list(strips), colors=[C_PATH_ALT if alt else C_PATH], radii=0.15, draw_order=Z_PATH
            ),
        )

    def _log_poses(self, root: str, chain: Sequence[Sequence[float]]) -> None:
        """start / goal arrows, and for a waypoint chain the intermediate waypoints numbered."""
        rr = self._rr
        multi = len(chain) > 2
        for key, pose, col, lab in (
            ("start", chain[0], C_START, "start"),
            ("goal", chain[-1], C_GOAL, f"{len(chain) - 1} (goal)" if multi else "goal"),
        ):
            o, v = _arrows([pose])
            self.rec.log(
                f"{root}/{key}",
                rr.Arrows2D(
                    origins=o, vectors=v, colors=[col], radii=0.18, labels=[lab], draw_order=Z_POSES
                ),
            )
        if multi:
            o, v = _arrows(chain[1:-1])
            self.rec.log(
                f"{root}/waypoints",
                rr.Arrows2D(
                    origins=o,
                    vectors=v,
                    colors=[C_WAYPOINT],
                    radii=0.15,
                    labels=[str(k) for k in range(1, len(chain) - 1)],
                    draw_order=Z_POSES,
                ),
            )

    def _log_map_plan(
        self,
        request: str,
        xy: NDArray[np.float64],
        chain: Sequence[Sequence[float]],
        *,
        stamp_ns: int,
        iteration: int | None = None,
    ) -> None:
        """The plan on the map at `stamp_ns` (and, given `iteration`, on planner_iteration)."""
        root = f"/map/plans/{entity_name(request)}"
        self._at(iteration=iteration, stamp_ns=stamp_ns)
        if len(xy) >= 2:
            self.map_extent.add(xy)
            self._log_path(f"{root}/path", [xy])
        self._log_poses(root, chain)

    # ------------------------------------------------------------------ closing
    def blueprint_layout(self) -> BlueprintLayout:
        """What the final blueprint is built from (also for tests)."""
        return BlueprintLayout(
            requests=tuple(self._requests.values()),
            map_bounds=self.map_extent.bounds(),
            vessel_pose=self._vessel_pose,
            lidar_accumulate_s=self.options.lidar_accumulate_s,
            replans=tuple(self._replans),
        )

    def note_replans(self, request: str) -> None:
        """`request`'s replans were logged (eval.replan.log_replans): give them plot views."""
        if request not in self._replans:
            self._replans.append(request)

    def close(self) -> None:
        """Send the final blueprint, flush and disconnect (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            self.rec.send_blueprint(
                build_blueprint(self.blueprint_layout()), make_active=True, make_default=True
            )
            self.rec.flush()
        finally:
            self.rec.disconnect()

    def memory_bytes(self) -> bytes:
        """RRD bytes of an in-memory recording (tests); sends the final blueprint first."""
        if self._memory is None:
            raise ValueError("memory_bytes() is only available for in-memory recordings")
        self.rec.send_blueprint(
            build_blueprint(self.blueprint_layout()), make_active=True, make_default=True
        )
        self.rec.flush()
        return bytes(self._memory.drain_as_bytes())

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _plan_root(request: str, leg: int | None) -> str:
    root = f"/plans/{entity_name(request)}"
    return root if leg is None else f"{root}/leg_{leg:02d}"


class RequestRecorder:
    """Records one request: its input, its legs' anytime runs (`leg()` observers) and the final
    plan (`finish()`). Created by `Recording.begin_request`.

    On planner_iteration the request starts after every earlier request (`base_iteration` holds
    the input and the start pose); on bag_time its rows are placed at the request's stamp plus
    the planning time so far (legs one after the other).
    """

    def __init__(
        self,
        recording: Recording,
        request: str,
        *,
        stamp_ns: int | None,
        chain: Sequence[Sequence[float]],
        obstacles: Sequence[Any],
    ) -> None:
        if len(chain) < 2:
            raise ValueError("begin_request: chain needs a start and a goal pose")
        rr = recording._rr
        self.recording = recording
        self.request = request
        self.entity = entity_name(request)
        self.root = f"/plans/{self.entity}"
        self.metrics_root = f"/metrics/{self.entity}"
        self.stamp_ns = None if stamp_ns is None else int(stamp_ns)
        self.chain = [tuple(float(v) for v in p) for p in chain]
        self.multi = len(self.chain) > 2
        self.base_iteration = recording._next_iteration
        self.next_offset = self.base_iteration  # planner_iteration offset of the next leg
        self.elapsed_s = 0.0  # planning time of the legs finished so far
        self.extent = Extent()
        self.leg_results: list[tuple[int, float | None, float]] = []  # (leg, cost, total_s)
        self.prev_leg_root: str | None = None
        self._finished = False
        rings = polygon_rings(obstacles)
        self.extent.add_rings(rings)
        self.extent.add([p[:2] for p in self.chain])
        recording._at(iteration=self.base_iteration, stamp_ns=self.stamp_ns)
        recording.rec.log(
            f"{self.root}/obstacles",
            rr.LineStrips2D(rings, colors=[C_OBSTACLE], radii=0.08, draw_order=Z_OBSTACLE),
        )
        recording._log_poses(self.root, self.chain)
        recording._log_vessel_pose(self.chain[0], iteration=self.base_iteration)
        self._register()

    def stamp(self, t_s: float) -> int | None:
        """bag_time of a moment `t_s` seconds into the current leg's planning."""
        if self.stamp_ns is None:
            return None
        return self.stamp_ns + int(round((self.elapsed_s + float(t_s)) * 1e9))

    def leg(self, leg: int | None = None) -> PlannerObserver:
        """Observer of the next leg's planner run (leg None for a one-leg request)."""
        return PlannerObserver(
            self.recording,
            self.request,
            leg=leg if self.multi else None,
            iteration_offset=self.next_offset,
            context=self,
        )

    def _register(self) -> None:
        self.recording._requests[self.request] = RequestView(
            name=self.request,
            stamp_ns=self.stamp_ns,
            planning_s=self.elapsed_s,
            legs=len(self.chain) - 1,
            bounds=self.extent.bounds(),
        )

    def log_leg_bars(self) -> None:
        """Per-leg cost (m) and planning time (ms) bars of the legs finished so far (a waypoint
        request), at the current time: the charts fill in leg by leg."""
        if not self.multi or not self.leg_results:
            return
        rr = self.recording._rr
        # abscissa = left bar edges: bar k spans [k - 0.5, k + 0.5], centred on tick k
        legs = np.array([k for k, _, _ in self.leg_results], dtype=np.float64) - 0.5
        cost = np.array([np.nan if c is None else c for _, c, _ in self.leg_results])
        ms = np.array([t * 1e3 for _, _, t in self.leg_results])
        self.recording.rec.log(
            f"{self.metrics_root}/legs/cost_m", rr.BarChart(cost, abscissa=legs, color=C_PATH)
        )
        self.recording.rec.log(
            f"{self.metrics_root}/legs/time_ms", rr.BarChart(ms, abscissa=legs, color=C_BEST)
        )

    def finish(self, *, poses: ArrayLike) -> None:
        """The final smoothed path of the whole request (all legs), after its last iteration,
        and the plan on the map at stamp + planning time."""
        if self._finished:
            return
        self._finished = True
        rec = self.recording
        xy = np.asarray(poses, dtype=np.float64).reshape(-1, 3)[:, :2]
        final_it = self.next_offset + 1
        stamp = self.stamp(0.0)
        rec._at(iteration=final_it, stamp_ns=stamp)
        self.extent.add(xy)
        if not self.multi and len(xy) >= 2:
            rec._log_path(f"{self.root}/path", [xy])
        if stamp is not None:
            rec._log_map_plan(self.request, xy, self.chain, stamp_ns=stamp, iteration=final_it)
        rec._next_iteration = final_it + 1
        self._register()
        rec._count("final_plan")


class PlannerObserver:
    """Forwards planner events of one run (one leg) to a Recording.

    `on_iteration(IterationEvent)` logs the cost / elapsed-time scalars; `on_snapshot(
    RoadmapSnapshot)` logs the roadmap so far (B, K, nodes, edges, V', best path); `finish()`
    logs the leg's result. With a request context (from `RequestRecorder.leg`) the rows are on
    bag_time too, and the previous leg's roadmap is cleared when this one starts.
    `last_iteration` is the highest planner_iteration value used.
    """

    def __init__(
        self,
        recording: Recording,
        request: str,
        *,
        leg: int | None,
        iteration_offset: int,
        context: RequestRecorder | None = None,
    ):
        self.recording = recording
        self.request = request
        self.leg = leg
        self.offset = int(iteration_offset)
        self.last_iteration = self.offset
        self.context = context
        self.root = _plan_root(request, leg)
        metrics = f"/metrics/{entity_name(request)}"
        self.metrics_root = metrics if leg is None else f"{metrics}/leg_{leg:02d}"
        self._event_t_s: dict[int, float] = {}
        self._events = 0
        self._started = False
        rr = recording._rr
        name = "best cost (m)" if leg is None else f"leg {leg}"
        recording.rec.log(
            f"{self.metrics_root}/cost",
            rr.SeriesLines(names=name),
            rr.SeriesPoints(names=name, marker_sizes=3.0),
            static=True,
        )

    def _at(self, iteration: int, t_s: float) -> None:
        """Time of the next rows; the first row of a leg also clears the previous leg."""
        rec = self.recording
        stamp = None if self.context is None else self.context.stamp(t_s)
        rec._at(iteration=iteration, stamp_ns=stamp)
        if not self._started:
            self._started = True
            prev = None if self.context is None else self.context.prev_leg_root
            if prev is not None and prev != self.root:
                rec.rec.log(prev, rec._rr.Clear(recursive=True))

    def on_iteration(self, event: Any) -> None:
        rr = self.recording._rr
        it = self.offset + int(event.iteration)
        self.last_iteration = max(self.last_iteration, it)
        self._events += 1
        self._event_t_s[int(event.iteration)] = float(event.t_s)
        self._at(it, float(event.t_s))
        if event.cost is not None and math.isfinite(event.cost):
            self.recording.rec.log(f"{self.metrics_root}/cost", rr.Scalars(float(event.cost)))
        self.recording._iteration(it)  # t_ms on planner_iteration only
        self.recording.rec.log(f"{self.metrics_root}/t_ms", rr.Scalars(float(event.t_s) * 1e3))
        self.recording._count("iteration")

    def on_snapshot(self, snap: Any) -> None:
        if not self.recording.options.snapshots:
            return
        rr = self.recording._rr
        rec = self.recording.rec
        it = self.offset + int(snap.iteration)
        self.last_iteration = max(self.last_iteration, it)
        # bag_time: when the timed run finished this iteration (the snapshot run is untimed)
        self._at(it, self._event_t_s.get(int(snap.iteration), float(snap.t_s)))
        safety = polygon_rings(snap.safety_bounds)
        if self.context is not None:
            self.context.extent.add_rings(safety)
        rec.log(
            f"{self.root}/safety_bounds",
            rr.LineStrips2D(safety, colors=[C_SAFETY], radii=0.05, draw_order=Z_SAFETY),
        )
        rec.log(
            f"{self.root}/min_bounds",
            rr.LineStrips2D(
                polygon_rings(snap.min_bounds), colors=[C_MIN], radii=0.05, draw_order=Z_MIN
            ),
        )
        nodes = np.asarray(snap.node_xy, dtype=np.float64).reshape(-1, 2)
        rec.log(
            f"{self.root}/nodes",
            rr.Points2D(nodes, radii=0.1, colors=[C_NODE], draw_order=Z_NODE),
        )
        edges = [np.asarray(s, dtype=np.float64).reshape(-1, 2) for s in snap.edge_strips]
        cap = self.recording.options.max_edge_strips
        if cap > 0 and len(edges) > cap:
            edges = edges[:: math.ceil(len(edges) / cap)]
        rec.log(
            f"{self.root}/edges",
            rr.LineStrips2D(edges, colors=[C_EDGE], radii=0.03, draw_order=Z_EDGE),
        )
        vor = [np.asarray(s, dtype=np.float64).reshape(-1, 2) for s in snap.voronoi_strips]
        rec.log(
            f"{self.root}/voronoi",
            rr.LineStrips2D(vor, colors=[C_VORONOI], radii=0.09, draw_order=Z_VORONOI),
        )
        best = snap.best_path_xy
        if best is not None and len(best) >= 2:
            rec.log(
                f"{self.root}/best_path",
                rr.LineStrips2D(
                    [np.asarray(best, dtype=np.float64)[:, :2]],
                    colors=[C_BEST],
                    radii=0.1,
                    draw_order=Z_BEST,
                ),
            )
        self.recording._count("snapshot")

    def finish(self, *, poses: ArrayLike, cost: float | None, total_s: float) -> None:
        """The leg is done: its smoothed path (waypoint request: /plans/<request>/path/leg_kk)
        at its last iteration; the request context moves on to the next leg."""
        ctx = self.context
        if ctx is None:
            return
        xy = np.asarray(poses, dtype=np.float64).reshape(-1, 3)[:, :2]
        self._at(self.last_iteration, float(total_s))
        if self.leg is not None and len(xy) >= 2:
            self.recording._log_path(
                f"{ctx.root}/path/leg_{self.leg:02d}", [xy], alt=self.leg % 2 == 0
            )
        ctx.extent.add(xy)
        ctx.leg_results.append((self.leg or 1, cost, float(total_s)))
        ctx.log_leg_bars()
        ctx.elapsed_s += float(total_s)
        ctx.next_offset = max(self.last_iteration, self.offset + self._events)
        ctx.prev_leg_root = self.root if self.leg is not None else None
