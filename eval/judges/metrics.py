"""Metrics of a replay run: per plan and per log, and the DIR/metrics.json file.

Per plan: status, termination, time to first path and total planning time (s), cost (m), number
of poses, minimum clearance of the pose polyline to the perceived obstacles and — with a truth
file — to the true ones (exact GEOS segment distances, vectorised over polygons; 0 when a pose
lies inside an obstacle), the planner's stats (objects added, nodes, edges, iterations) and the
results of the independent plan checks. Per log: duration, scans, wall time of the streaming
replay + perception pass and the "x real time" throughputs.

`MetricsFile` keeps the document in memory and rewrites it atomically after every update, so a
crash or Ctrl-C leaves a valid metrics.json describing the plans finished so far.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike

from eval.formats.manifest import write_json_atomic


def min_clearance_m(poses: ArrayLike, polygons: Sequence[Any]) -> float | None:
    """Minimum distance (m) from the polyline through `poses` (N, >=2) to any polygon.

    None when there is no path or no obstacle. A single pose is treated as a point."""
    xy = np.asarray(poses, dtype=np.float64)
    if xy.size == 0 or len(polygons) == 0:
        return None
    xy = xy.reshape(len(xy), -1)[:, :2]
    geom = shapely.points(xy[0]) if len(xy) == 1 else shapely.linestrings(xy)
    polys = np.asarray(list(polygons), dtype=object)
    d = shapely.distance(geom, polys)
    d = d[np.isfinite(d)]
    return float(d.min()) if d.size else None


def check_summary(report: Any | None, *, max_violations: int = 5) -> dict[str, Any] | None:
    """A compact JSON view of an eval.judges.check CheckReport (None stays None)."""
    if report is None:
        return None
    violations = list(getattr(report, "violations", ()))
    return {
        "ok": bool(report.ok),
        "n_violations": len(violations),
        "rules": sorted({v.rule for v in violations}),
        "violations": [
            {"rule": v.rule, "message": v.message, "s_m": v.s_m, "x": v.x, "y": v.y}
            for v in violations[:max_violations]
        ],
        "min_clearance_m": report.min_clearance_m,
        "max_curvature_per_m": getattr(report, "max_curvature_per_m", None),
    }


def plan_metrics(
    plan: Mapping[str, Any],
    *,
    perceived: Sequence[Any],
    truth: Sequence[Any] | None,
    check: Any | None,
    truth_check: Any | None,
    truth_clearance_m: float | None,
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The metrics record of one plan (a plan-format dict as written to plans/<request>.json)."""
    poses = plan.get("poses") or []
    stats = plan.get("stats") or {}
    timing = plan.get("timing") or {}
    out: dict[str, Any] = {
        "status": plan.get("status"),
        "termination": plan.get("termination"),
        "first_path_s": timing.get("first_path_s"),
        "total_s": timing.get("total_s"),
        "cost_m": plan.get("cost"),
        "n_poses": len(poses),
        "min_clearance_perceived_m": min_clearance_m(poses, perceived),
        "min_clearance_true_m": None if truth is None else min_clearance_m(poses, truth),
        "objects_added": stats.get("objects_added"),
        "nodes": stats.get("nodes"),
        "edges": stats.get("edges"),
        "iterations": stats.get("iterations"),
        "n_obstacles_perceived": len(perceived),
        "check": check_summary(check),
        "truth_check": check_summary(truth_check),
        "truth_clearance_required_m": None if truth is None else truth_clearance_m,
    }
    if extra:
        out.update(extra)
    return out


def throughput(*, duration_s: float, wall_s: float) -> float | None:
    """Log seconds replayed per wall-clock second ("x real time")."""
    if wall_s <= 0 or duration_s <= 0:
        return None
    return float(duration_s / wall_s)


class MetricsFile:
    """metrics.json of one log run: {"log": {...}, "plans": {request: {...}}}, rewritten
    atomically on every update."""

    def __init__(self, path: str | Path, *, log: Mapping[str, Any]):
        self.path = Path(path)
        self.doc: dict[str, Any] = {"log": dict(log), "plans": {}}
        self.write()

    def update_log(self, **fields: Any) -> None:
        self.doc["log"].update(fields)
        self.write()

    def add_plan(self, name: str, record: Mapping[str, Any]) -> None:
        self.doc["plans"][name] = dict(record)
        self.write()

    def write(self) -> None:
        write_json_atomic(self.path, self.doc)


def docking_report(
    poses: ArrayLike,
    *,
    goal: Sequence[float],
    gate_polygons: Sequence[Any],
    dock_polygon: Any | None,
    bay_width_m: float = 3.2,
) -> dict[str, Any]:
    """Does a docking path pass between the gate buoys and enter the bay?

    Gate: the path polyline must cross the segment joining the two gate buoys' centroids;
    reported with the crossing's distance from the gate midpoint. Bay: the bay centreline is the
    line through the goal along its heading; its entrance is where that line, followed back
    from the goal, leaves the dock's convex hull; the path must cross the entrance segment
    (bay_width_m wide, centred on the centreline). `bay_offset_m` is the signed lateral offset
    of that crossing from the centreline (m)."""
    arr = np.asarray(poses, dtype=np.float64)
    xy = arr.reshape(-1, 3)[:, :2] if arr.size else np.zeros((0, 2))
    out: dict[str, Any] = {
        "through_gate": None,
        "gate_offset_m": None,
        "enters_bay": None,
        "bay_offset_m": None,
    }
    if len(xy) < 2:
        return out
    path = shapely.LineString(xy)
    if len(gate_polygons) == 2:
        a, b = (np.array(p.centroid.coords[0]) for p in gate_polygons)
        gate = shapely.LineString([a, b])
        hit = path.intersection(gate)
        out["through_gate"] = not hit.is_empty
        if not hit.is_empty:
            mid = shapely.Point((a + b) / 2)
            out["gate_offset_m"] = float(min(mid.distance(g) for g in getattr(hit, "geoms", [hit])))
    if dock_polygon is not None:
        gx, gy, gh = (float(v) for v in goal)
        axis = np.array([np.cos(gh), np.sin(gh)])
        normal = np.array([-axis[1], axis[0]])
        g = np.array([gx, gy])
        back = shapely.LineString([g, g - 50.0 * axis])
        exits = back.intersection(dock_polygon.convex_hull.boundary)
        pts = [
            np.array(p.coords[0])
            for p in getattr(exits, "geoms", [exits])
            if not p.is_empty and p.geom_type == "Point"
        ]
        if pts:
            entrance = min(pts, key=lambda p: float(np.hypot(*(p - g))))
            half = bay_width_m / 2
            seg = shapely.LineString([entrance - half * normal, entrance + half * normal])
            hit = path.intersection(seg)
            out["enters_bay"] = not hit.is_empty
            if not hit.is_empty:
                pts_hit = [
                    np.array(p.coords[0])
                    for p in getattr(hit, "geoms", [hit])
                    if p.geom_type == "Point"
                ]
                if pts_hit:
                    out["bay_offset_m"] = float(np.dot(pts_hit[0] - entrance, normal))
            out["bay_entrance_xy"] = [float(entrance[0]), float(entrance[1])]
    return out
