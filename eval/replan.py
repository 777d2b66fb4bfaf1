"""Replanning along the log (`vvplan replay --replan-hz H`, or `"replan_hz"` in a task file's
or a request's params): the anytime planner used as the vessel would have used it.

For a request with replanning on, ticks fall every 1/H s of log time from the request's t_s
until the vessel reaches its goal (within `goal_tolerance_m` of the last pose of the request's
chain) or the log ends. At every tick the planner runs

- from the vessel pose at that tick (the pose track; a tick without a pose, in a GPS dropout,
  is skipped and recorded as such),
- on the obstacle map as perceived at that tick (the perception pass takes a map snapshot at
  every tick),
- through the request's waypoints the vessel has not reached yet (a goal request has one),
- under the request's budget (the same Deadline per leg as the request's own plan).

Reuse: when the map of a tick has the same polygons as the previous tick's (exact equality of
the coordinates), the previous polygon objects and planning bounds are passed again, so
ReusingPlanner (eval/planning.py) keeps its VVPlanner with the buffers and groups it built; the
bounds are recomputed only when the start, the goal or an obstacle leaves them.

Every replan plan is certified by eval.judges.check.check_plan against the tick's perceived map
(d_min) and, with a truth file, against the true obstacles (d_min - truth margin).

Outputs in the run folder (REPLAN_OUTPUTS):
- replans.csv: one row per replan (columns `CSV_COLUMNS`): request, tick, log time t_s, status,
  cost_m, first_path_ms, total_ms, objects_added, met_budget, frechet_prev_m, map_changed,
  reused, n_obstacles, distance_to_goal_m, check_ok, truth_check_ok;
- replans.json: per request the summary (`summarize`: replans, budget misses, paths found,
  check failures, plan stability = median / p90 / max Fréchet distance between consecutive
  plans, goal reached and when) and every replan with its poses (what `vvplan compare` reads).

`frechet_prev_m` is the discrete Fréchet distance (eval.judges.compare, paths resampled at 0.25 m)
between this plan and the part of the previous plan still ahead of the vessel: the previous
plan cut at its pose nearest to this tick's start. It is how far the intended path moved.

`met_budget`: a path was found and the planner returned within the budget (each leg's total
time <= the budget, which is per leg as for the request's own plan); None when the request has
no budget (run to completion).

Recording (`log_replans`, timeline `replan_tick` = tick index, each row also stamped on
`bag_time` at the tick's log time):
- /map/replan/<request>/path      LineStrips2D, the replan's path;
- /map/replan/<request>/start     Points2D, the vessel pose the replan started from;
- /map/replan/<request>/obstacles LineStrips2D, the perceived map the replan used;
- /metrics/replan/<request>/cost_m, /total_ms, /frechet_prev_m   Scalars per replan.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely

from eval.errors import InputError
from planner.types import PlannerParams, Pose2D

REPLAN_OUTPUTS = ("replans.csv", "replans.json")
REPLAN_TICK = "replan_tick"
CSV_COLUMNS = (
    "request",
    "tick",
    "t_s",
    "status",
    "cost_m",
    "first_path_ms",
    "total_ms",
    "objects_added",
    "met_budget",
    "frechet_prev_m",
    "map_changed",
    "reused",
    "n_obstacles",
    "distance_to_goal_m",
    "check_ok",
    "truth_check_ok",
)
DEFAULT_GOAL_TOLERANCE_M = 2.0
FRECHET_STEP_M = 0.25


def replan_rate_hz(
    config_hz: float | None, params: Mapping[str, Any], *, source: str | None = None
) -> float | None:
    """The replanning rate (Hz) or None when off: the flag wins over the (request's, then
    task's) params "replan_hz"; 0 = off."""
    hz = config_hz if config_hz is not None else params.get("replan_hz")
    if hz is None:
        return None
    hz = float(hz)
    if not (math.isfinite(hz) and hz >= 0):
        raise InputError(f"replan_hz must be a rate >= 0 (0 = off), got {hz:g}", path=source,
                         field="params.replan_hz")
    return hz if hz > 0 else None


def _dist(a: Pose2D, b: Pose2D) -> float:
    return math.hypot(a.x - b.x, a.y - b.y)


def _pose_at(track: Any, t_ns: int) -> Pose2D | None:
    p = track.pose_at(int(t_ns))
    return None if p is None else Pose2D(float(p.x), float(p.y), float(p.yaw_rad))


def replan_ticks(
    track: Any,
    *,
    t0_ns: int,
    end_ns: int,
    hz: float,
    goal: Pose2D,
    goal_tolerance_m: float = DEFAULT_GOAL_TOLERANCE_M,
) -> list[int]:
    """Tick times (ns): every 1/hz s from t0_ns while <= end_ns, up to and including the first
    tick at which the vessel is within goal_tolerance_m of the goal (it is then there)."""
    step = max(1, int(round(1e9 / hz)))
    ticks: list[int] = []
    t = int(t0_ns)
    while t <= end_ns:
        ticks.append(t)
        pose = _pose_at(track, t)
        if pose is not None and _dist(pose, goal) <= goal_tolerance_m:
            break
        t += step
    return ticks


@dataclass
class _Tick:
    """What the pipeline needs per replan."""

    row: dict[str, Any]
    poses: list[list[float]]
    obstacles_xy: list[Any]
    start: Pose2D | None
    t_ns: int


@dataclass
class RequestReplans:
    """All replans of one request."""

    request: str
    budget_ms: float | None
    rate_hz: float
    ticks: list[_Tick] = field(default_factory=list)
    reached_goal_t_s: float | None = None

    @property
    def rows(self) -> list[dict[str, Any]]:
        return [t.row for t in self.ticks]


def _cut_ahead(prev_xy: np.ndarray, start: Pose2D) -> np.ndarray:
    """The previous path from its pose nearest to the new start onwards."""
    if len(prev_xy) < 2:
        return prev_xy
    d = np.hypot(prev_xy[:, 0] - start.x, prev_xy[:, 1] - start.y)
    return prev_xy[int(np.argmin(d)):]


def _same_polygons(a: Sequence[Any], b: Sequence[Any]) -> bool:
    if len(a) != len(b):
        return False
    return bool(np.all(shapely.equals_exact(np.asarray(a, dtype=object),
                                            np.asarray(b, dtype=object), tolerance=0.0)))


def _inside(bounds: tuple[float, float, float, float], poses: Sequence[Pose2D],
            obstacles: Sequence[Any], margin_m: float) -> bool:
    x0, y0, x1, y1 = bounds
    for p in poses:
        if not (x0 + margin_m <= p.x <= x1 - margin_m and y0 + margin_m <= p.y <= y1 - margin_m):
            return False
    if len(obstacles):
        b = shapely.bounds(np.asarray(list(obstacles), dtype=object))
        if (b[:, 0] < x0).any() or (b[:, 1] < y0).any() or (b[:, 2] > x1).any() or (
                b[:, 3] > y1).any():
            return False
    return True


def _rings_xy(polys: Sequence[Any]) -> list[np.ndarray]:
    out = []
    for p in polys:
        for part in getattr(p, "geoms", [p]):
            if part.geom_type == "Polygon" and not part.is_empty:
                out.append(np.asarray(part.exterior.coords, dtype=np.float64)[:, :2])
    return out


def replan_request(
    request: Any,
    *,
    ticks_ns: Sequence[int],
    start_ns: int,
    maps: Mapping[int, Any],
    track: Any,
    params: PlannerParams,
    budget_s: float | None,
    rate_hz: float,
    planner: Callable[..., Any],
    bounds_margin_m: float,
    truth_polys: list[Any] | None,
    truth_clear_m: float,
    goal_tolerance_m: float = DEFAULT_GOAL_TOLERANCE_M,
    previous: tuple[Sequence[Any], tuple[float, float, float, float]] | None = None,
) -> RequestReplans:
    """Replan one request at every tick (see the module docstring) with `planner` (a PlanFn:
    ReusingPlanner, or a stand-in in tests). `previous` = (obstacles, bounds) of the planner's
    last call (the request's own plan), so that the first tick can reuse it too."""
    wps = [Pose2D.from_seq(w) for w in (request.waypoints or [])]
    goal = wps[-1] if wps else Pose2D.from_seq(request.goal)
    remaining = list(wps)
    out = RequestReplans(request=request.name,
                         budget_ms=None if budget_s is None else budget_s * 1e3, rate_hz=rate_hz)
    prev_polys: list[Any] | None = None if previous is None else list(previous[0])
    prev_bounds: tuple[float, float, float, float] | None = None
    if previous is not None:
        x0, y0, x1, y1 = previous[1]
        prev_bounds = (x0, y0, x1, y1)
    prev_xy: np.ndarray | None = None
    for k, t_ns in enumerate(ticks_ns):
        t_s = (t_ns - start_ns) * 1e-9
        start = _pose_at(track, t_ns)
        omap = maps[t_ns]
        polys = omap.polygons()
        if start is None:
            out.ticks.append(_Tick(_row(request.name, k, t_s, "no_pose", n_obstacles=len(polys)),
                                   [], [], None, int(t_ns)))
            continue
        # waypoints the vessel has come within tolerance of are done (the goal stays)
        while len(remaining) > 1 and _dist(start, remaining[0]) <= goal_tolerance_m:
            remaining.pop(0)
        same = prev_polys is not None and _same_polygons(prev_polys, polys)
        if same and prev_polys is not None:
            polys = prev_polys  # the same objects: ReusingPlanner keeps its roadmap base
        changed = k == 0 or not same  # against the previous replan (the first has none)
        sub = _SubRequest(request.name, None if remaining else request.goal,
                          [list(p.as_tuple()) for p in remaining] if remaining else None)
        chain = [start, *remaining] if remaining else [start, goal]
        bounds = _tick_bounds(prev_bounds, chain, polys, bounds_margin_m)
        reused = same and bounds == prev_bounds  # the planner's previous call had these
        tick, poses = _plan_tick(
            sub, k, t_s, int(t_ns), start=start, goal=goal, polys=polys, bounds=bounds,
            params=params, budget_s=budget_s, planner=planner, truth_polys=truth_polys,
            truth_clear_m=truth_clear_m, prev_xy=prev_xy, map_changed=changed, reused=reused)
        out.ticks.append(tick)
        if len(poses):
            prev_xy = poses[:, :2]
        if _dist(start, goal) <= goal_tolerance_m and out.reached_goal_t_s is None:
            out.reached_goal_t_s = t_s
        prev_polys, prev_bounds = polys, bounds
    return out


def _plan_tick(sub: _SubRequest, k: int, t_s: float, t_ns: int, *, start: Pose2D, goal: Pose2D,
               polys: Sequence[Any], bounds: tuple[float, float, float, float],
               params: PlannerParams, budget_s: float | None, planner: Callable[..., Any],
               truth_polys: list[Any] | None, truth_clear_m: float,
               prev_xy: np.ndarray | None, map_changed: bool, reused: bool
               ) -> tuple[_Tick, np.ndarray]:
    """Plan tick k from `start` on its map, check the plan (map and truth) and measure it
    against the previous replan's path: (the tick, its poses (N, 3))."""
    from eval.planning import plan_request

    rp = plan_request(sub, obstacles=polys, start=start, params=params, budget_s=budget_s,
                      bounds=bounds, planner=planner)
    plan = rp.plan
    check_ok, truth_ok = _tick_checks(rp, bounds, polys, params, truth_polys, truth_clear_m,
                                      source=f"{sub.name}@{t_s:.2f}s")
    poses = np.asarray(plan["poses"], dtype=np.float64).reshape(-1, 3)
    found = bool(len(poses))
    row = _row(
        sub.name, k, t_s, str(plan["status"]),
        **_plan_figures(plan, rp.legs, budget_s, found=found),
        frechet_prev_m=_frechet_to_previous(poses, prev_xy, start),
        map_changed=map_changed,
        reused=reused,
        n_obstacles=len(polys),
        distance_to_goal_m=_dist(start, goal),
        check_ok=check_ok if found else None,
        truth_check_ok=truth_ok if found else None,
    )
    tick = _Tick(row, [[float(v) for v in p] for p in poses], _rings_xy(polys), start, t_ns)
    return tick, poses


def _tick_checks(rp: Any, bounds: tuple[float, float, float, float], polys: Sequence[Any],
                 params: PlannerParams, truth_polys: list[Any] | None, truth_clear_m: float, *,
                 source: str) -> tuple[bool, bool | None]:
    """The independent check of a replan against the perceived map, and against the truth with
    the truth clearance when there is one (None without)."""
    from eval.formats.plans import Scenario
    from eval.judges.check import check_plan

    scen = Scenario(bounds=bounds, obstacles=tuple(polys), start=rp.start, goal=rp.goal,
                    params=params, extra={}, source=source)
    check_ok = bool(check_plan(scen, rp.plan).ok)
    if truth_polys is None:
        return check_ok, None
    return check_ok, bool(check_plan(scen, rp.plan, min_clearance_m=truth_clear_m,
                                     obstacles=truth_polys).ok)


def _tick_bounds(prev: tuple[float, float, float, float] | None, chain: Sequence[Pose2D],
                 polys: Sequence[Any], margin_m: float) -> tuple[float, float, float, float]:
    """The previous tick's planning bounds while the chain and the obstacles stay well inside
    them (half the margin), so that the planner's roadmap base can be reused; else new ones."""
    from eval.planning import plan_bounds

    if prev is not None and _inside(prev, chain, polys, 0.5 * margin_m):
        return prev
    return plan_bounds(chain, polys, margin_m=margin_m)


def _frechet_to_previous(poses: np.ndarray, prev_xy: np.ndarray | None,
                         start: Pose2D) -> float | None:
    """Discrete Fréchet distance (m) between this plan and the part of the previous plan still
    ahead of the vessel; None for the first plan or without a path."""
    from eval.judges.compare import discrete_frechet_m, resample_polyline

    if not len(poses) or prev_xy is None or not len(prev_xy):
        return None
    a = resample_polyline(poses[:, :2], step_m=FRECHET_STEP_M, max_points=4000)
    b = resample_polyline(_cut_ahead(prev_xy, start), step_m=FRECHET_STEP_M, max_points=4000)
    return float(discrete_frechet_m(a, b))


def _plan_figures(plan: Mapping[str, Any], legs: Sequence[Any], budget_s: float | None, *,
                  found: bool) -> dict[str, Any]:
    """Cost, timings, objects added and whether the budget held (per leg, as for the request's
    own plan: every leg within it)."""
    timing = plan.get("timing") or {}
    total_s = timing.get("total_s")
    first_s = timing.get("first_path_s")
    return {
        "cost_m": plan.get("cost"),
        "first_path_ms": None if first_s is None else 1e3 * first_s,
        "total_ms": None if total_s is None else 1e3 * total_s,
        "objects_added": int((plan.get("stats") or {}).get("objects_added", 0)),
        "met_budget": None if budget_s is None else bool(
            found and all(float(leg.total_s) <= budget_s for leg in legs)),
    }


@dataclass(frozen=True)
class _SubRequest:
    """The part of a request still ahead: what eval.planning.plan_request needs."""

    name: str
    goal: Any
    waypoints: Any


def _row(request: str, tick: int, t_s: float, status: str, **kw: Any) -> dict[str, Any]:
    row: dict[str, Any] = dict.fromkeys(CSV_COLUMNS)
    row.update(request=request, tick=tick, t_s=round(t_s, 6), status=status, **kw)
    return row


def _quantile(vals: list[float], q: float) -> float | None:
    return float(np.quantile(vals, q)) if vals else None


def summarize(rp: RequestReplans) -> dict[str, Any]:
    """Budget misses and plan stability of one request's replans."""
    rows = [r for r in rp.rows if r["status"] != "no_pose"]
    found = [r for r in rows if r["cost_m"] is not None]
    fr = [float(r["frechet_prev_m"]) for r in rows if r["frechet_prev_m"] is not None]
    totals = [float(r["total_ms"]) for r in rows if r["total_ms"] is not None]
    return {
        "request": rp.request,
        "rate_hz": rp.rate_hz,
        "budget_ms": rp.budget_ms,
        "replans": len(rows),
        "ticks_without_pose": len(rp.rows) - len(rows),
        "paths_found": len(found),
        "budget_misses": None if rp.budget_ms is None
        else sum(1 for r in rows if r["met_budget"] is False),
        "check_failures": sum(1 for r in rows if r["check_ok"] is False),
        "truth_check_failures": sum(1 for r in rows if r["truth_check_ok"] is False),
        "maps_changed": sum(1 for r in rows if r["map_changed"]),
        "roadmaps_reused": sum(1 for r in rows if r["reused"]),
        "total_ms": {"median": _quantile(totals, 0.5), "max": max(totals) if totals else None},
        "stability_frechet_m": {
            "median": _quantile(fr, 0.5),
            "p90": _quantile(fr, 0.9),
            "max": max(fr) if fr else None,
        },
        "reached_goal_t_s": rp.reached_goal_t_s,
        "first_t_s": rp.rows[0]["t_s"] if rp.rows else None,
        "last_t_s": rp.rows[-1]["t_s"] if rp.rows else None,
    }


def csv_text(all_rows: Sequence[Mapping[str, Any]]) -> str:
    """replans.csv: a header and one line per replan (empty cell = null)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(CSV_COLUMNS), lineterminator="\n")
    w.writeheader()
    for r in all_rows:
        w.writerow({k: ("" if r.get(k) is None else _cell(r[k])) for k in CSV_COLUMNS})
    return buf.getvalue()


def _cell(v: Any) -> Any:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:.6g}" if abs(v) < 1e6 else repr(v)
    return v


def document(replans: Sequence[RequestReplans]) -> dict[str, Any]:
    """replans.json: per request its summary and every replan (row + poses)."""
    return {
        "format": "vvplan replans 1",
        "requests": {
            rp.request: {
                "summary": summarize(rp),
                "replans": [{**t.row, "poses": t.poses} for t in rp.ticks],
            }
            for rp in replans
        },
    }


def write_outputs(out_dir: Any, replans: Sequence[RequestReplans]) -> None:
    """Write replans.csv and replans.json atomically."""
    from pathlib import Path

    from eval.formats.manifest import write_json_atomic
    from eval.formats.plans import atomic_write_text

    out = Path(out_dir)
    atomic_write_text(out / "replans.csv", csv_text([r for rp in replans for r in rp.rows]))
    write_json_atomic(out / "replans.json", document(replans))


def log_replans(rec: Any, rp: RequestReplans) -> None:
    """Log one request's replans to a rerun RecordingStream (entity paths in the module
    docstring): timeline `replan_tick` = tick index, plus `bag_time` at the tick's log time."""
    import rerun as rr

    base = f"/map/replan/{rp.request}"
    metrics = f"/metrics/replan/{rp.request}"
    for t in rp.ticks:
        row = t.row
        rec.reset_time()
        rec.set_time(REPLAN_TICK, sequence=int(row["tick"]))
        rec.set_time("bag_time", timestamp=np.datetime64(int(t.t_ns), "ns"))
        if t.start is not None:
            rec.log(f"{base}/start", rr.Points2D([[t.start.x, t.start.y]], radii=0.6,
                                                 colors=[255, 200, 0],
                                                 labels=[f"replan {row['tick']}"]))
        if t.obstacles_xy:
            rec.log(f"{base}/obstacles", rr.LineStrips2D(t.obstacles_xy, colors=[200, 80, 80],
                                                         radii=0.08))
        if t.poses:
            xy = np.asarray(t.poses, dtype=np.float64)[:, :2]
            colour = [0, 200, 255] if row["met_budget"] is not False else [255, 60, 60]
            rec.log(f"{base}/path", rr.LineStrips2D([xy], colors=[colour], radii=0.15,
                                                    labels=[f"{row['status']} "
                                                            f"{row['cost_m']:.1f} m"]))
        else:
            rec.log(f"{base}/path", rr.Clear(recursive=False))
        for name in ("cost_m", "total_ms", "frechet_prev_m"):
            if row.get(name) is not None:
                rec.log(f"{metrics}/{name}", rr.Scalars(float(row[name])))
    rec.reset_time()


__all__ = [
    "CSV_COLUMNS",
    "REPLAN_OUTPUTS",
    "REPLAN_TICK",
    "RequestReplans",
    "csv_text",
    "document",
    "log_replans",
    "replan_rate_hz",
    "replan_request",
    "replan_ticks",
    "summarize",
    "write_outputs",
]
