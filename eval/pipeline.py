"""The replay pipeline: log -> perception -> anytime planner -> plans, metrics, recording.

Per log (`replay_log`):
1. load the task file (given, or <log>.tasks.json beside it) and open the log through the one
   seam, `eval.job.open_job`: reader, topic map (named or by message type), time base, static
   tree, vessel frame, lidar mounts, the vessel PoseTrack and the typed parameters;
2. ONE streaming perception pass over the whole log (perception.perceive_scans over the job's
   posed scans) with an obstacle
   map snapshot at every request's time t_s (the map from the scans stamped <= t_s) and, when
   recording, every `map_period_s` of bag time for the recording's map view;
3. per request, in task-file order: start = the request's start or the vessel pose at t_s
   (x, y, yaw), the planner parameters from the task file (d_min, d_safe, turn_radius), the
   anytime planner under a Deadline of budget_ms (task file; --budget-ms overrides). A waypoint
   request (the lawn-mower) plans every consecutive pair [start,] w0 -> w1 -> ... separately,
   each leg with the full budget, and concatenates the legs into one plan (the shared waypoint
   pose appears once, so poses stay continuous with spacing <= the planner's sample step);
4. every emitted plan is certified by eval.check.check_plan against the perceived obstacles
   (clearance d_min) and, when a truth file lies beside the log, against the true obstacles
   with clearance d_min - `truth_margin_m` (perception error allowance, 0.3 m by default);
5. outputs in the run directory: plans/<request>.json (plan format + "request", "start", "goal",
   "params", "bounds", "obstacles" used, "legs" for waypoint requests), metrics.json,
   recording.rrd and manifest.json. Each plan is written atomically as soon as it is finished,
   metrics.json after every plan, the manifest at the start and in a finally block, so a crash
   or Ctrl-C keeps what was finished.

Timing honesty: the plan's timings come from a planner run with no callbacks. When the
recording is on, the roadmap progression (RoadmapSnapshot per iteration) is re-derived by a
second, untimed run of the same (deterministic) planner capped at the same number of
iterations, so recording never inflates the reported times.

Many logs (`replay_logs`): each log gets DIR/<log stem>/ and they run in parallel in local
processes (`workers`) or as Ray tasks (`executor="ray"`, `address`); DIR/metrics.json and
DIR/manifest.json summarise the run.
"""

from __future__ import annotations

import contextlib
import math
import re
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely

from eval.errors import InputError
from eval.manifest import (
    build_manifest,
    check_run_dir,
    finish_manifest,
    prepare_run_dir,
    write_json_atomic,
)
from eval.metrics import MetricsFile, plan_metrics, throughput
from eval.progress import progress_bar
from eval.recording import Recording, RecordingOptions
from planner.termination import Deadline, MaxIterations, Never, TerminationCondition
from planner.types import PlannerParams, PlanResult, PlanStatus, Pose2D, TerminationReason

if TYPE_CHECKING:
    from eval.job import Job

PlanFn = Callable[..., PlanResult]
_SAFE_NAME = re.compile(r"[A-Za-z0-9_\-][A-Za-z0-9_.\-]*")


@dataclass(frozen=True)
class ReplayConfig:
    """Options of one replay run (CLI flags). Frozen and picklable (sent to worker processes).

    out_dir:         run directory (one log) or parent of DIR/<log stem>/ (many logs).
    tasks_path:      task file; None = <log>.tasks.json beside each log.
    budget_ms:       planning budget per plan (per leg for waypoint requests); None = task file's
                     params.budget_ms; 0 or inf = run to completion.
    record:          write recording.rrd.
    map_period_s:    bag-time period of the obstacle maps logged to the recording (s).
    truth_margin_m:  the truth check requires clearance d_min - truth_margin_m (m).
    bounds_margin_m: planning/check bounds = bounding box of start, goals, waypoints and
                     obstacles grown by this (m).
    progress:        tqdm bars (None = only on a TTY).
    command:         the command line, for the manifest.
    variant:         planner variant, "default" or "paper" (planner.types.PlannerOptions).
    force:           a run folder that is not empty is refused unless force; with force only
                     the files an earlier vvplan run wrote (its manifest's "outputs") are
                     replaced, never other files (eval.manifest.check_run_dir).
    replan_hz:       replan along the log at this rate (eval/replan.py); None = off.
    """

    out_dir: Path
    tasks_path: Path | None = None
    budget_ms: float | None = None
    record: bool = True
    recording: RecordingOptions = RecordingOptions()
    map_period_s: float = 10.0
    truth_margin_m: float = 0.3
    bounds_margin_m: float = 30.0
    progress: bool | None = None
    command: tuple[str, ...] = ()
    variant: str = "default"
    force: bool = False
    replan_hz: float | None = None


@dataclass(frozen=True)
class Components:
    """The pieces the pipeline ties together; None = the real implementation (tests inject
    small fakes). plan: planner.plan signature; perceive: perception.perceive_scans signature."""

    plan: PlanFn | None = None
    perceive: Callable[..., Any] | None = None

    def planner(self) -> PlanFn:
        if self.plan is not None:
            return self.plan
        return ReusingPlanner()

    def perceiver(self) -> Callable[..., Any]:
        if self.perceive is not None:
            return self.perceive
        from perception import perceive_scans

        return perceive_scans


class ReusingPlanner:
    """The real planner as a PlanFn that keeps one planner.api.VVPlanner per obstacle set, so
    the legs of a waypoint request (same map) share its buffers and groups, as the planner's
    design intends; a different obstacle list, params or bounds builds a new one."""

    def __init__(self) -> None:
        self._obstacles: list[Any] | None = None
        self._key: tuple[Any, ...] | None = None
        self._vv: Any = None

    def __call__(
        self,
        obstacles: Sequence[Any],
        start: Pose2D,
        goal: Pose2D,
        *,
        params: PlannerParams,
        mode: str = "anytime",
        termination: TerminationCondition | None = None,
        bounds: tuple[float, float, float, float] | None = None,
        on_iteration: Callable[..., None] | None = None,
        on_snapshot: Callable[..., None] | None = None,
    ) -> PlanResult:
        from planner.api import VVPlanner

        obstacles = list(obstacles)
        same = (
            self._obstacles is not None
            and len(self._obstacles) == len(obstacles)
            and all(a is b for a, b in zip(self._obstacles, obstacles, strict=True))
            and self._key == (params, bounds)
        )
        if not same:
            self._vv = VVPlanner(obstacles, params, bounds=bounds)
            self._obstacles = obstacles
            self._key = (params, bounds)
        return self._vv.plan(
            start,
            goal,
            mode=mode,
            termination=termination,
            on_iteration=on_iteration,
            on_snapshot=on_snapshot,
        )


@dataclass(frozen=True)
class RequestPlan:
    """The outcome of one request: the plan-format dict written to plans/<name>.json, the
    resolved start/goal and the per-leg planner results (one leg unless waypoints)."""

    name: str
    plan: dict[str, Any]
    start: Pose2D
    goal: Pose2D
    chain: tuple[Pose2D, ...]
    legs: tuple[PlanResult, ...]

    @property
    def found(self) -> bool:
        return bool(self.plan["poses"])


@dataclass(frozen=True)
class LogOutcome:
    """Summary of one replayed log (returned by workers; plain data only)."""

    log: str
    out_dir: str
    status: str  # ok | interrupted | failed
    error: str | None = None
    error_kind: str | None = None  # "input" (bad input) | "crash"
    plans: dict[str, dict[str, Any]] = field(default_factory=dict)
    log_metrics: dict[str, Any] = field(default_factory=dict)

    @property
    def checks_ok(self) -> bool:
        """All checks of the plans WITH a path passed (a plan without one has nothing to
        certify; it counts as "no path")."""
        for m in self.plans.values():
            if not m.get("n_poses"):
                continue
            for key in ("check", "truth_check"):
                c = m.get(key)
                if c is not None and not c["ok"]:
                    return False
        for r in (self.log_metrics.get("replans") or {}).values():  # eval/replan.py
            if r.get("check_failures") or r.get("truth_check_failures"):
                return False
        return True

    @property
    def all_found(self) -> bool:
        return all(m.get("n_poses") for m in self.plans.values())


# ------------------------------------------------------------------------------ helpers
def planner_params(
    params: Mapping[str, Any], *, source: str, variant: str = "default"
) -> PlannerParams:
    """PlannerParams from a task file's params (d_min, d_safe, turn_radius; defaults §5.1) with
    the option set of `variant`."""
    kw: dict[str, float] = {}
    for key, attr in (
        ("d_min", "d_min_m"),
        ("d_safe", "d_safe_m"),
        ("turn_radius", "turn_radius_m"),
    ):
        if params.get(key) is not None:
            kw[attr] = float(params[key])
    try:
        return PlannerParams.for_variant(variant, **kw)
    except ValueError as exc:
        raise InputError(str(exc), path=source, field="params") from exc


def budget_seconds(config_budget_ms: float | None, params: Mapping[str, Any]) -> float | None:
    """Budget in seconds (None = run to completion): the flag wins over the task file."""
    ms = config_budget_ms if config_budget_ms is not None else params.get("budget_ms")
    if ms is None:
        return None
    ms = float(ms)
    if not ms >= 0:
        raise InputError(f"planning budget must be >= 0 ms, got {ms}", field="budget_ms")
    if ms == 0 or math.isinf(ms):
        return None
    return ms / 1e3


def plan_bounds(
    poses: Sequence[Pose2D], obstacles: Sequence[Any], *, margin_m: float
) -> tuple[float, float, float, float]:
    """Axis-aligned operating area: bbox of the poses and obstacles, grown by margin_m."""
    xy = np.array([[p.x, p.y] for p in poses], dtype=np.float64).reshape(-1, 2)
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    if len(obstacles):
        b = shapely.bounds(np.asarray(list(obstacles), dtype=object))
        b = b[np.isfinite(b).all(axis=1)]
        if len(b):
            lo = np.minimum(lo, b[:, :2].min(axis=0))
            hi = np.maximum(hi, b[:, 2:].max(axis=0))
    return (
        float(lo[0] - margin_m),
        float(lo[1] - margin_m),
        float(hi[0] + margin_m),
        float(hi[1] + margin_m),
    )


def _same_pose(a: Pose2D, b: Pose2D, tol: float = 1e-6) -> bool:
    dh = (a.heading_rad - b.heading_rad + math.pi) % (2 * math.pi) - math.pi
    return abs(a.x - b.x) <= tol and abs(a.y - b.y) <= tol and abs(dh) <= tol


def request_chain(request: Any, start: Pose2D) -> tuple[Pose2D, ...]:
    """The poses a request visits: (start, goal), or for waypoints [start,] w0, w1, ... (start is
    prepended only when it differs from w0)."""
    if request.waypoints:
        wps = tuple(Pose2D.from_seq(w) for w in request.waypoints)
        return wps if _same_pose(start, wps[0]) else (start, *wps)
    if request.goal is None:
        raise InputError(
            f"request {request.name!r} has neither goal nor waypoints", field="requests"
        )
    return (start, Pose2D.from_seq(request.goal))


def _termination(budget_s: float | None) -> TerminationCondition | None:
    return None if budget_s is None else Deadline(budget_s)


_STATUS_RANK = {
    PlanStatus.OPTIMAL: 0,
    PlanStatus.INTERRUPTED: 1,
    PlanStatus.NO_PATH: 2,
    PlanStatus.INVALID_START: 3,
    PlanStatus.INVALID_GOAL: 3,
}


def concatenate_legs(legs: Sequence[PlanResult], chain: Sequence[Pose2D]) -> dict[str, Any]:
    """One plan-format dict from consecutive legs (leg k goes chain[k] -> chain[k+1]).

    poses: leg poses joined, dropping each later leg's first pose (= the previous leg's last
    pose, the shared waypoint); cost and times are sums (first_path_s = the sum of the legs'
    times to a first path); status: optimal if all legs are optimal, interrupted if all found a
    path, otherwise the first leg without a path gives the status (no_path, invalid_*, or
    interrupted = the budget ran out before a first path) with no poses and cost null. Iterations are
    numbered on across legs, t_s offset by the earlier legs' total time, and carry "leg"."""
    if len(legs) != len(chain) - 1 or not legs:
        raise ValueError("concatenate_legs: need len(chain) - 1 >= 1 legs")
    found = all(r.found for r in legs)
    if found:
        parts = [np.asarray(legs[0].poses, dtype=np.float64).reshape(-1, 3)]
        for r in legs[1:]:
            p = np.asarray(r.poses, dtype=np.float64).reshape(-1, 3)
            prev = parts[-1][-1]
            if len(p) and np.allclose(p[0, :2], prev[:2], atol=1e-6):
                p = p[1:]
            parts.append(p)
        poses = np.concatenate(parts)
        cost: float | None = float(sum(float(r.cost or 0.0) for r in legs))
        status = (
            PlanStatus.INTERRUPTED
            if any(r.status == PlanStatus.INTERRUPTED for r in legs)
            else PlanStatus.OPTIMAL
        )
        fps = [r.first_path_s for r in legs]
        first_path_s = float(sum(fps)) if all(v is not None for v in fps) else None
    else:
        poses = np.zeros((0, 3))
        cost = None
        status = next(r.status for r in legs if not r.found)
        first_path_s = None
    termination = max((r.termination for r in legs), key=lambda t: t != TerminationReason.COMPLETED)
    stats: dict[str, int] = {}
    for r in legs:
        for k, v in r.stats.items():
            stats[k] = stats.get(k, 0) + int(v)
    iterations: list[dict[str, Any]] = []
    t_off = 0.0
    it_off = 0
    leg_info: list[dict[str, Any]] = []
    i0 = 0
    for k, r in enumerate(legs):
        for ev in r.iterations:
            iterations.append(
                {
                    "iteration": it_off + ev.iteration,
                    "t_s": t_off + ev.t_s,
                    "cost": ev.cost,
                    "objects_added": ev.objects_added,
                    "nodes": ev.nodes,
                    "edges": ev.edges,
                    "leg": k,
                }
            )
        a = 0 if k == 0 else i0 - 1  # the shared waypoint pose belongs to both legs
        leg_info.append(
            {
                "leg": k,
                "from": list(chain[k].as_tuple()),
                "to": list(chain[k + 1].as_tuple()),
                "status": r.status.value,
                "termination": r.termination.value,
                "cost": None if r.cost is None else float(r.cost),
                "timing": {"first_path_s": r.first_path_s, "total_s": r.total_s},
                "stats": {kk: int(v) for kk, v in r.stats.items()},
                "pose_range": [a, a + len(r.poses)] if found else None,
            }
        )
        i0 = a + len(r.poses)
        t_off += r.total_s
        it_off += len(r.iterations)
    return {
        "status": status.value,
        "cost": cost,
        "poses": [[float(a), float(b), float(c)] for a, b, c in poses],
        "timing": {"first_path_s": first_path_s, "total_s": float(sum(r.total_s for r in legs))},
        "stats": stats,
        "iterations": iterations,
        "termination": termination.value,
        "legs": leg_info,
    }


def plan_request(
    request: Any,
    *,
    obstacles: Sequence[Any],
    start: Pose2D,
    params: PlannerParams,
    budget_s: float | None,
    bounds: tuple[float, float, float, float] | None,
    planner: PlanFn,
) -> RequestPlan:
    """Plan one request (see module docstring). Timed runs have no callbacks."""
    chain = request_chain(request, start)
    legs: list[PlanResult] = []
    for a, b in zip(chain[:-1], chain[1:], strict=True):
        legs.append(
            planner(
                list(obstacles),
                a,
                b,
                params=params,
                mode="anytime",
                termination=_termination(budget_s),
                bounds=bounds,
            )
        )
    if request.waypoints:
        plan = concatenate_legs(legs, chain)
    else:
        r = legs[0]
        plan = r.to_json()
        plan["termination"] = r.termination.value
    return RequestPlan(
        name=request.name, plan=plan, start=chain[0], goal=chain[-1], chain=chain, legs=tuple(legs)
    )


def record_progression(
    recording: Recording,
    rp: RequestPlan,
    *,
    obstacles: Sequence[Any],
    params: PlannerParams,
    bounds: tuple[float, float, float, float] | None,
    planner: PlanFn,
    stamp_ns: int | None,
) -> None:
    """Log one request's anytime progression and final path to the recording: the scalars from
    the timed run's IterationEvents, the roadmap snapshots from an untimed re-run capped at the
    same iteration count (Never() when the timed run completed)."""
    multi = len(rp.legs) > 1
    request = recording.begin_request(
        rp.name,
        stamp_ns=stamp_ns,
        chain=[p.as_tuple() for p in rp.chain],
        obstacles=obstacles,
    )
    for k, (a, b, res) in enumerate(zip(rp.chain[:-1], rp.chain[1:], rp.legs, strict=True)):
        obs = request.leg(k + 1 if multi else None)
        for ev in res.iterations:
            obs.on_iteration(ev)
        if recording.options.snapshots and res.iterations:
            cond: TerminationCondition = (
                Never() if res.status == PlanStatus.OPTIMAL else MaxIterations(len(res.iterations))
            )
            planner(
                list(obstacles),
                a,
                b,
                params=params,
                mode="anytime",
                termination=cond,
                bounds=bounds,
                on_snapshot=obs.on_snapshot,
            )
        obs.finish(poses=res.poses, cost=res.cost, total_s=res.total_s)
    request.finish(poses=np.asarray(rp.plan["poses"], dtype=np.float64).reshape(-1, 3))


def _rings(polys: Sequence[Any]) -> list[list[list[float]]]:
    out = []
    for p in polys:
        for part in getattr(p, "geoms", [p]):
            if part.geom_type == "Polygon" and not part.is_empty:
                out.append(
                    [[round(float(x), 4), round(float(y), 4)] for x, y in part.exterior.coords[:-1]]
                )
    return out


def _request_json(request: Any) -> dict[str, Any]:
    return {
        "name": request.name,
        "t_s": request.t_s,
        "start": None if request.start is None else list(request.start),
        "goal": None if request.goal is None else list(request.goal),
        "waypoints": None if not request.waypoints else [list(w) for w in request.waypoints],
    }


def _write_plan(path: Path, plan: dict[str, Any]) -> None:
    from eval.formats import write_plan

    write_plan(path, plan)


@contextlib.contextmanager
def _maybe_recording(
    config: ReplayConfig, out: Path, recording_id: str, names: Sequence[str]
) -> Iterator[Recording | None]:
    if not config.record:
        yield None
        return
    rec = Recording(
        out / "recording.rrd",
        recording_id=recording_id,
        options=config.recording,
        request_names=names,
    )
    try:
        yield rec
    finally:
        rec.close()


def _snapshot_times(
    request_ns: Sequence[int], start_ns: int, end_ns: int, period_s: float | None
) -> list[int]:
    times = set(int(t) for t in request_ns)
    if period_s and period_s > 0:
        step = int(period_s * 1e9)
        times.update(range(start_ns + step, end_ns + 1, step))
    return sorted(times)


def _manifest_params(
    params: PlannerParams, budget_s: float | None, config: ReplayConfig, spec: Any
) -> dict[str, Any]:
    from dataclasses import asdict

    return {
        "planner": {
            "d_min_m": params.d_min_m,
            "d_safe_m": params.d_safe_m,
            "turn_radius_m": params.turn_radius_m,
            "d_sg_m": params.d_sg_m,
            "buffer_quad_segs": params.buffer_quad_segs,
            "sample_step_m": params.sample_step_m,
            "variant": params.variant,
            "options": params.options.to_json(),
        },
        "budget_ms": None if budget_s is None else budget_s * 1e3,
        "truth_clearance_m": params.d_min_m - config.truth_margin_m,
        "bounds_margin_m": config.bounds_margin_m,
        "record": config.record,
        "map_period_s": config.map_period_s,
        "recording": asdict(config.recording),
        "task_params": dict(spec.params),
    }


def _request_times(spec: Any, start_ns: int, end_ns: int, *, tasks_path: Any) -> list[int]:
    """Log time (ns) of every request; InputError when a t_s lies outside the log."""
    out = []
    duration_s = (end_ns - start_ns) * 1e-9
    for i, req in enumerate(spec.requests):
        t_ns = start_ns + int(round(float(req.t_s) * 1e9))
        if not start_ns <= t_ns <= end_ns:
            raise InputError(
                f"t_s = {req.t_s} s is outside the log (0 .. {duration_s:.3f} s); "
                "give a time within the log",
                path=str(tasks_path),
                field=f"requests[{i}].t_s",
            )
        out.append(t_ns)
    return out


@dataclass(frozen=True)
class _PassResult:
    maps: dict[int, Any]  # snapshot log time (ns) -> ObstacleMap
    stats: dict[str, Any]  # perception RunStats as a dict
    wall_s: float  # the whole streaming pass (read + decode + perceive + record)
    perception_s: float  # perception's own compute time
    recording_s: float  # time spent logging lidar points to the recording
    final_objects: int


def _perception_pass(
    job: Job,
    *,
    track: Any,
    recording: Recording | None,
    snapshot_ns: Sequence[int],
    perceiver: Callable[..., Any],
    progress: bool | None,
    desc: str,
) -> _PassResult:
    """The one streaming pass over the log: perception with map snapshots, lidar points to the
    recording (subsampled), a progress bar of scans; then the snapshot maps to the recording."""
    lidar = set(job.topics.lidar)
    scan_total = sum(info.count for name, info in job.reader.topics().items() if name in lidar)
    bar = progress_bar(total=scan_total or None, desc=desc, unit="scan", enabled=progress)
    rec_s = 0.0

    def on_scan(scan: Any, world_xyz: Any) -> None:
        nonlocal rec_s
        bar.update(1)
        if recording is not None:
            t = time.perf_counter()
            recording.log_lidar(scan.stamp_ns, scan.topic, world_xyz)
            rec_s += time.perf_counter() - t

    wall0 = time.perf_counter()
    with bar:
        run = perceiver(
            job.posed_scans(),
            vessel_from_sensor=job.vessel_from_scan,
            params=job.perception_params,
            snapshot_ns=list(snapshot_ns),
            on_scan=on_scan,
        )
    wall_s = time.perf_counter() - wall0
    maps = dict(zip(snapshot_ns, run.snapshots, strict=True))
    if recording is not None:
        for t_ns in snapshot_ns:
            m = maps[t_ns]
            recording.log_obstacle_map(t_ns, m.polygons(), [o.id for o in m.obstacles])
    stats = run.stats.to_dict() if hasattr(run.stats, "to_dict") else dict(run.stats)
    return _PassResult(
        maps=maps,
        stats=stats,
        wall_s=wall_s,
        perception_s=float(stats.get("perception_s") or 0.0),
        recording_s=rec_s,
        final_objects=len(run.final.obstacles),
    )


# ------------------------------------------------------------------------------ one log
def replay_log(
    log_path: str | Path, config: ReplayConfig, *, components: Components = Components()
) -> LogOutcome:
    """Replay one log into config.out_dir (see module docstring). Raises InputError / LogError
    on bad input (after finalising the manifest) and KeyboardInterrupt on Ctrl-C."""
    from eval.check import check_plan
    from eval.formats import Scenario
    from eval.job import open_job, resolve_tasks_path
    from eval.tasks import load_tasks

    log_path = Path(log_path)
    out = Path(config.out_dir)
    if not log_path.exists():
        raise InputError("log file not found", path=str(log_path))
    tasks_path = resolve_tasks_path(log_path, config.tasks_path, required=True)
    assert tasks_path is not None
    spec = load_tasks(tasks_path)
    truth, truth_path = _load_truth_beside(log_path)
    params = planner_params(spec.params, source=str(tasks_path), variant=config.variant)
    budget_s = budget_seconds(config.budget_ms, spec.params)
    if not spec.requests:
        raise InputError(
            "the task file has no requests, so there is nothing to plan (a log written by "
            "`vvplan synth --duration-s` shorter than a request's t_s has none); add a request",
            path=str(tasks_path),
            field="requests",
        )
    for i, req in enumerate(spec.requests):
        if not _SAFE_NAME.fullmatch(req.name):
            raise InputError(
                f"request name {req.name!r} cannot be a file name; use letters, digits, '_', '-', '.'",
                path=str(tasks_path),
                field=f"requests[{i}].name",
            )
    # a run folder holds one run: only files an earlier vvplan run wrote are replaced
    outputs = planned_outputs(spec, config)
    prepare_run_dir(out, outputs, force=config.force)
    (out / "plans").mkdir(parents=True, exist_ok=True)
    manifest = build_manifest(
        command=config.command or sys.argv,
        params=_manifest_params(params, budget_s, config, spec),
        inputs=[p for p in (log_path, Path(tasks_path), truth_path) if p is not None],
        outputs=outputs,
    )
    write_json_atomic(out / "manifest.json", manifest)
    planner = components.planner()
    truth_polys = None if truth is None else [o.polygon for o in truth.obstacles]
    truth_clear = params.d_min_m - config.truth_margin_m
    plans_done: dict[str, dict[str, Any]] = {}
    log_info: dict[str, Any] = {}
    status = "failed"
    error: BaseException | None = None
    metrics: MetricsFile | None = None
    try:
        with open_job(log_path, tasks_path=tasks_path, spec=spec,
                      budget_ms=config.budget_ms) as job:
            reader = job.reader
            start_ns, end_ns = job.start_ns, job.end_ns
            duration_s = (end_ns - start_ns) * 1e-9
            req_ns = _request_times(spec, start_ns, end_ns, tasks_path=tasks_path)
            track = job.track
            log_info = {
                "log": str(log_path),
                "tasks": str(tasks_path),
                "truth": None if truth_path is None else str(truth_path),
                "status": "running",
                "duration_s": duration_s,
                "start_ns": start_ns,
                "end_ns": end_ns,
                "warnings": [*getattr(reader, "warnings", []), *job.warnings],
                **job.describe(),
            }
            metrics = MetricsFile(out / "metrics.json", log=log_info)
            names = [r.name for r in spec.requests]
            ticks = _replan_ticks(spec, req_ns, end_ns, track=track, config=config,
                                  tasks_path=tasks_path)
            replans: list[Any] = []
            with _maybe_recording(config, out, f"vvplan:{log_path.stem}", names) as rec:
                if rec is not None:
                    _record_static(rec, track, truth, start_ns, end_ns)
                snap_ns = _snapshot_times(
                    req_ns, start_ns, end_ns, config.map_period_s if rec else None
                )
                snap_ns = sorted({*snap_ns, *(t for ts in ticks.values() for t in ts)})
                pas = _perception_pass(
                    job,
                    track=track,
                    recording=rec,
                    snapshot_ns=snap_ns,
                    perceiver=components.perceiver(),
                    progress=config.progress,
                    desc=f"{log_path.stem}: scans",
                )
                maps = pas.maps
                metrics.update_log(
                    warnings=[*getattr(reader, "warnings", []), *job.warnings],
                    scans=pas.stats.get("scans"),
                    replay_wall_s=pas.wall_s,
                    perception_s=pas.perception_s,
                    recording_s=pas.recording_s,
                    replay_x_realtime=throughput(duration_s=duration_s, wall_s=pas.wall_s),
                    perception_x_realtime=throughput(
                        duration_s=duration_s, wall_s=pas.perception_s
                    ),
                    perception=pas.stats,
                    final_objects=pas.final_objects,
                )
                plan_bar = progress_bar(
                    total=len(spec.requests),
                    desc=f"{log_path.stem}: plans",
                    unit="plan",
                    enabled=config.progress,
                )
                with plan_bar:
                    for req, t_ns in zip(spec.requests, req_ns, strict=True):
                        # never a plan on an empty map for want of poses (two clocks, ...)
                        job.check_scans_before(
                            t_ns, what=f"request {req.name!r} at t_s = {req.t_s} s"
                        )
                        omap = maps[t_ns]
                        obstacles = omap.polygons()
                        # A request's own "params" override the task file's for planning (e.g.
                        # a docking d_min). The truth check keeps the task-level requirement.
                        req_params, req_budget_s = params, budget_s
                        if req.params:
                            merged = {**spec.params, **req.params}
                            req_params = planner_params(
                                merged, source=str(tasks_path), variant=config.variant
                            )
                            req_budget_s = budget_seconds(config.budget_ms, merged)
                        rp, record = _plan_one(
                            req,
                            t_ns,
                            obstacles=obstacles,
                            omap=omap,
                            track=track,
                            params=req_params,
                            budget_s=req_budget_s,
                            config=config,
                            planner=planner,
                            check_plan=check_plan,
                            scenario_cls=Scenario,
                            truth_polys=truth_polys,
                            truth_clear=truth_clear,
                            log_name=log_path.name,
                            spec=spec,
                        )
                        _write_plan(out / "plans" / f"{req.name}.json", rp.plan)
                        metrics.add_plan(req.name, record)
                        plans_done[req.name] = record
                        if rec is not None:
                            bounds = tuple(rp.plan["bounds"]) if rp.plan.get("bounds") else None
                            record_progression(
                                rec,
                                rp,
                                obstacles=obstacles,
                                params=req_params,
                                bounds=bounds,
                                planner=planner,
                                stamp_ns=t_ns,
                            )
                        if req.name in ticks:  # replanning along the log (eval/replan.py)
                            _replan(
                                req, ticks[req.name], start_ns=start_ns, maps=maps, track=track,
                                params=req_params, budget_s=req_budget_s, config=config,
                                planner=planner, truth_polys=truth_polys,
                                previous=(obstacles, tuple(rp.plan["bounds"])), truth_clear=truth_clear, rec=rec,
                                spec=spec, out=out, metrics=metrics, done=replans)
                        plan_bar.update(1)
        status = "ok"
    except KeyboardInterrupt as exc:
        status = "interrupted"
        error = exc
        raise
    except BaseException as exc:
        status = "failed"
        error = exc
        raise
    finally:
        err_text = (
            None
            if error is None or isinstance(error, KeyboardInterrupt)
            else f"{type(error).__name__}: {error}"
        )
        if metrics is not None:
            with contextlib.suppress(Exception):
                metrics.update_log(status=status, error=err_text)
        with contextlib.suppress(Exception):
            write_json_atomic(
                out / "manifest.json",
                finish_manifest(manifest, status=status, error=err_text, plans=sorted(plans_done)),
            )
    return LogOutcome(
        log=str(log_path),
        out_dir=str(out),
        status=status,
        plans=plans_done,
        log_metrics=dict(metrics.doc["log"]) if metrics is not None else {},
    )


def _plan_one(
    req: Any,
    t_ns: int,
    *,
    obstacles: list[Any],
    omap: Any,
    track: Any,
    params: PlannerParams,
    budget_s: float | None,
    config: ReplayConfig,
    planner: PlanFn,
    check_plan: Callable[..., Any],
    scenario_cls: Any,
    truth_polys: list[Any] | None,
    truth_clear: float,
    log_name: str,
    spec: Any,
) -> tuple[RequestPlan, dict[str, Any]]:
    if req.start is not None:
        start = Pose2D.from_seq(req.start)
    else:
        pose = track.pose_at(t_ns)
        if pose is None:
            raise InputError(
                f"request {req.name!r}: no vessel pose at t_s = {req.t_s} s (GPS dropout?); "
                "give an explicit 'start' or another t_s",
                path=str(spec.source) if spec.source else None,
                field="requests",
            )
        start = Pose2D(float(pose.x), float(pose.y), float(pose.yaw_rad))
    chain = request_chain(req, start)
    bounds = plan_bounds(chain, obstacles, margin_m=config.bounds_margin_m)
    rp = plan_request(
        req,
        obstacles=obstacles,
        start=start,
        params=params,
        budget_s=budget_s,
        bounds=bounds,
        planner=planner,
    )
    plan = rp.plan
    plan.update(
        {
            "request": _request_json(req),
            "log": log_name,
            "map_stamp_ns": int(getattr(omap, "stamp_ns", t_ns)),
            "start": list(rp.start.as_tuple()),
            "goal": list(rp.goal.as_tuple()),
            "params": {
                "d_min": params.d_min_m,
                "d_safe": params.d_safe_m,
                "turn_radius": params.turn_radius_m,
                "budget_ms": None if budget_s is None else budget_s * 1e3,
            },
            "variant": params.variant,
            "planner_options": params.options.to_json(),
            "bounds": list(bounds),
            "obstacles": _rings(obstacles),
            "obstacle_ids": [int(o.id) for o in getattr(omap, "obstacles", ())],
        }
    )
    scenario = scenario_cls(
        bounds=bounds,
        obstacles=tuple(obstacles),
        start=rp.start,
        goal=rp.goal,
        params=params,
        extra={},
        source=f"{log_name}:{req.name}",
    )
    check = check_plan(scenario, plan)
    truth_check = None
    if truth_polys is not None:
        truth_check = check_plan(scenario, plan, min_clearance_m=truth_clear, obstacles=truth_polys)
    record = plan_metrics(
        plan,
        perceived=obstacles,
        truth=truth_polys,
        check=check,
        truth_check=truth_check,
        truth_clearance_m=truth_clear if truth_polys is not None else None,
        extra={
            "legs": len(rp.legs),
            "t_s": req.t_s,
            "leg_total_s": [r.total_s for r in rp.legs] if len(rp.legs) > 1 else None,
        },
    )
    return rp, record


def _replan_ticks(
    spec: Any, req_ns: Sequence[int], end_ns: int, *, track: Any, config: ReplayConfig,
    tasks_path: Any,
) -> dict[str, list[int]]:
    """{request name: replan tick times} for the requests with replanning on."""
    from eval.replan import replan_rate_hz, replan_ticks

    out: dict[str, list[int]] = {}
    for req, t_ns in zip(spec.requests, req_ns, strict=True):
        hz = replan_rate_hz(config.replan_hz, {**spec.params, **(req.params or {})},
                            source=str(tasks_path))
        if hz is None:
            continue
        goal = req.waypoints[-1] if req.waypoints else req.goal
        if goal is None:
            continue  # request_chain reports it
        out[req.name] = replan_ticks(track, t0_ns=t_ns, end_ns=end_ns, hz=hz,
                                     goal=Pose2D.from_seq(goal))
    return out


def _replan(
    req: Any, ticks: Sequence[int], *, start_ns: int, maps: Mapping[int, Any], track: Any,
    params: PlannerParams, budget_s: float | None, config: ReplayConfig, planner: PlanFn,
    truth_polys: list[Any] | None,
    truth_clear: float, rec: Recording | None, spec: Any, out: Path, metrics: MetricsFile,
    done: list[Any], previous: tuple[Sequence[Any], tuple[float, float, float, float]],
) -> None:
    """Replan one request along the log; write replans.csv/json, the summary to metrics.json
    and the replans to the recording."""
    from eval import replan as rpl

    hz = rpl.replan_rate_hz(config.replan_hz, {**spec.params, **(req.params or {})})
    wall0 = time.perf_counter()
    res = rpl.replan_request(
        req, ticks_ns=ticks, start_ns=start_ns, maps=maps, track=track, params=params,
        budget_s=budget_s, rate_hz=float(hz or 0.0), planner=planner,
        bounds_margin_m=config.bounds_margin_m, truth_polys=truth_polys,
        truth_clear_m=truth_clear, previous=previous,
    )
    wall_s = time.perf_counter() - wall0
    done.append(res)
    rpl.write_outputs(out, done)
    summaries = dict(metrics.doc["log"].get("replans") or {})
    summaries[req.name] = {**rpl.summarize(res), "wall_s": wall_s}
    metrics.update_log(replans=summaries)
    if rec is not None:
        rpl.log_replans(rec.rec, res)
        rec.note_replans(req.name)


def _load_truth_beside(log_path: Path) -> tuple[Any | None, Path | None]:
    try:
        from eval.truth import load_truth, truth_file_for
    except ImportError:  # the truth module is optional for replay
        return None, None
    p = truth_file_for(log_path)
    if p is None or not Path(p).exists():
        return None, None
    return load_truth(p), Path(p)


def _record_static(
    rec: Recording, track: Any, truth: Any | None, start_ns: int, end_ns: int
) -> None:
    """The vessel track (poses on bag_time, sampled every pose_period_s, plus the static
    trail), the hull box and the true obstacles."""
    period_ns = max(1, int(rec.options.pose_period_s * 1e9))
    stamps = np.arange(start_ns, end_ns + 1, period_ns, dtype=np.int64)
    trail = None
    if len(stamps):
        s = track.sample(stamps)
        valid = np.asarray(s.valid, dtype=bool)
        rec.log_vessel_track(
            stamps[valid],
            x=np.asarray(s.x)[valid],
            y=np.asarray(s.y)[valid],
            z=np.asarray(s.z)[valid],
            roll_rad=np.asarray(s.roll_rad)[valid],
            pitch_rad=np.asarray(s.pitch_rad)[valid],
            yaw_rad=np.asarray(s.yaw_rad)[valid],
        )
        trail = np.column_stack([np.asarray(s.x)[valid], np.asarray(s.y)[valid]])
    vessel = (getattr(truth, "extra", None) or {}).get("vessel") or {}
    rec.log_vessel_static(
        trail_xy=trail,
        length_m=float(vessel.get("length_m", 4.9)) if isinstance(vessel, dict) else 4.9,
        width_m=float(vessel.get("width_m", 2.4)) if isinstance(vessel, dict) else 2.4,
    )
    if truth is not None:
        rec.log_truth(
            [o.polygon for o in truth.obstacles],
            labels=[str(o.id) for o in truth.obstacles],
            heights_m=[float(getattr(o, "height_m", 0.0) or 0.0) for o in truth.obstacles],
        )


# ------------------------------------------------------------------------------ many logs
def _run_one(log_path: str, config: ReplayConfig, components: Components) -> LogOutcome:
    """Worker entry: replay one log; bad input and crashes become a failed LogOutcome."""
    from eval.errors import warning_channel
    from replay.errors import LogError

    try:
        # one concise line per warning, also in worker processes (no CLI around them)
        with warning_channel(f"vvplan replay: {Path(log_path).name}"):
            return replay_log(log_path, config, components=components)
    except (InputError, LogError) as exc:
        return LogOutcome(
            log=log_path,
            out_dir=str(config.out_dir),
            status="failed",
            error=str(exc),
            error_kind="input",
        )
    except KeyboardInterrupt:
        return LogOutcome(log=log_path, out_dir=str(config.out_dir), status="interrupted")
    except Exception as exc:  # a crash in one log must not lose the others
        return LogOutcome(
            log=log_path,
            out_dir=str(config.out_dir),
            status="failed",
            error=f"{type(exc).__name__}: {exc}",
            error_kind="crash",
        )


TOP_OUTPUTS = ("manifest.json", "metrics.json", "compare.json")


def planned_outputs(spec: Any, config: ReplayConfig) -> list[str]:
    """The files a replay of one log writes, relative to its run folder."""
    files = ["manifest.json", "metrics.json", "compare.json"]
    files += [f"plans/{r.name}.json" for r in spec.requests]
    if config.record:
        files.append("recording.rrd")
    from eval.replan import REPLAN_OUTPUTS  # listed even when off: an earlier run's are stale

    files += list(REPLAN_OUTPUTS)
    return files


def _planned_for(log_path: str | Path, config: ReplayConfig) -> list[str]:
    """planned_outputs of a log, or the fixed files only when its task file cannot be read
    (replay_log then reports that error for the log)."""
    from eval.tasks import load_tasks, task_file_for
    from replay.errors import LogError

    try:
        tasks_path = config.tasks_path or task_file_for(Path(log_path))
        if tasks_path is None or not Path(tasks_path).exists():
            raise InputError("no task file")
        return planned_outputs(load_tasks(tasks_path), config)
    except (InputError, LogError, OSError):
        return planned_outputs(_NoRequests(), config)


class _NoRequests:
    requests: tuple[Any, ...] = ()


def log_out_dirs(log_paths: Sequence[str | Path], out_dir: Path) -> list[Path]:
    """DIR itself for one log; DIR/<log stem>/ each for many (stems must be unique)."""
    paths = [Path(p) for p in log_paths]
    if len(paths) == 1:
        return [out_dir]
    stems = [_stem(p) for p in paths]
    dup = sorted({s for s in stems if stems.count(s) > 1})
    if dup:
        raise InputError(
            f"several logs share the name {dup[0]!r}; their run directories would collide"
        )
    return [out_dir / s for s in stems]


def _stem(p: Path) -> str:
    name = p.name
    for suf in (".mcap", ".bag", ".db3"):
        if name.endswith(suf):
            return name[: -len(suf)]
    return name


def replay_logs(
    log_paths: Sequence[str | Path],
    config: ReplayConfig,
    *,
    workers: int = 1,
    executor: str = "local",
    address: str | None = None,
    components: Components = Components(),
) -> list[LogOutcome]:
    """Replay several logs (one run directory each), in parallel; returns outcomes in input
    order. A single log runs in-process and re-raises bad input."""
    if workers < 1:
        raise InputError(f"--workers must be >= 1, got {workers}")
    if executor not in ("local", "ray"):
        raise InputError(f"--executor must be local or ray, got {executor!r}")
    outs = log_out_dirs(log_paths, Path(config.out_dir))
    # Output folders are checked (and earlier vvplan outputs removed) before any work starts;
    # the per-log runs then only replace what this check allowed.
    top = Path(config.out_dir)
    planned = [_planned_for(p, config) for p in log_paths]
    if len(outs) == 1:
        prepare_run_dir(top, planned[0], force=config.force)
    else:
        nested = [f"{o.name}/{f}" for o, files in zip(outs, planned, strict=True) for f in files]
        for o in outs:  # a per-log folder that is a file, or the baseline, is refused too
            check_run_dir(o, [], force=True)
        prepare_run_dir(top, [*TOP_OUTPUTS, *nested], force=config.force)
    configs = [replace(config, out_dir=o, force=True) for o in outs]
    if len(outs) == 1 and executor == "local":
        return [replay_log(log_paths[0], configs[0], components=components)]
    manifest = build_manifest(
        command=config.command or sys.argv,
        params={
            "workers": workers,
            "executor": executor,
            "address": address,
            "budget_ms": config.budget_ms,
            "record": config.record,
            "replan_hz": config.replan_hz,
        },
        inputs=[Path(p) for p in log_paths],
        outputs=TOP_OUTPUTS,
    )
    write_json_atomic(top / "manifest.json", manifest)
    results: dict[int, LogOutcome] = {}
    status = "failed"
    bar = progress_bar(total=len(outs), desc="logs", unit="log", enabled=config.progress)
    inner = (
        [replace(c, progress=False) for c in configs]
        if workers > 1 or executor == "ray"
        else configs
    )
    try:
        with bar:
            if executor == "ray":
                _run_ray(log_paths, inner, workers, address, components, results, bar)
            elif workers == 1:
                for i, (p, c) in enumerate(zip(log_paths, inner, strict=True)):
                    results[i] = _run_one(str(p), c, components)
                    bar.update(1)
                    if results[i].status == "interrupted":
                        break  # Ctrl-C stops the run; the logs not started are not started
            else:
                _run_processes(log_paths, inner, workers, components, results, bar)
        if any(o.status == "interrupted" for o in results.values()):
            raise KeyboardInterrupt  # a worker saw Ctrl-C: the run is interrupted, not ok
        status = "ok"
    except KeyboardInterrupt:
        status = "interrupted"
        raise
    finally:
        ordered = [results[i] for i in sorted(results)]
        write_json_atomic(
            top / "metrics.json",
            {
                "logs": {
                    Path(o.out_dir).name: {
                        "log": o.log,
                        "status": o.status,
                        "error": o.error,
                        **o.log_metrics,
                        "plans": o.plans,
                    }
                    for o in ordered
                },
            },
        )
        write_json_atomic(
            top / "manifest.json",
            finish_manifest(
                manifest,
                status=status,
                logs=[
                    {"log": o.log, "out_dir": o.out_dir, "status": o.status, "error": o.error}
                    for o in ordered
                ],
            ),
        )
    return [results[i] for i in range(len(outs))]


def _run_processes(
    log_paths: Sequence[str | Path],
    configs: Sequence[ReplayConfig],
    workers: int,
    components: Components,
    results: dict[int, LogOutcome],
    bar: Any,
) -> None:
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    ctx = mp.get_context("spawn")  # fork is unsafe with rerun / ray / BLAS threads
    pool = ProcessPoolExecutor(max_workers=min(workers, len(configs)), mp_context=ctx)
    try:
        futs = {
            pool.submit(_run_one, str(p), c, components): i
            for i, (p, c) in enumerate(zip(log_paths, configs, strict=True))
        }
        for fut in as_completed(futs):
            results[futs[fut]] = fut.result()
            bar.update(1)
    except KeyboardInterrupt:
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    finally:
        pool.shutdown(wait=True)


def _run_ray(
    log_paths: Sequence[str | Path],
    configs: Sequence[ReplayConfig],
    workers: int,
    address: str | None,
    components: Components,
    results: dict[int, LogOutcome],
    bar: Any,
) -> None:
    try:
        import ray
    except ImportError as exc:
        raise InputError(
            "--executor ray needs the 'ray' package (pip install 'vvplan[ray]')"
        ) from exc
    started = False
    if not ray.is_initialized():
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        started = True
    try:
        remote = ray.remote(num_cpus=1)(_run_one)
        refs = {
            remote.remote(str(p), c, components): i
            for i, (p, c) in enumerate(zip(log_paths, configs, strict=True))
        }
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                i = refs[ref]
                try:
                    results[i] = ray.get(ref)
                except ray.exceptions.RayError as exc:  # worker died / could not run the task
                    results[i] = LogOutcome(
                        log=str(log_paths[i]),
                        out_dir=str(configs[i].out_dir),
                        status="failed",
                        error=f"ray: {exc}",
                        error_kind="crash",
                    )
                bar.update(1)
    except KeyboardInterrupt:
        for ref in refs:
            ray.cancel(ref, force=True)
        raise
    finally:
        if started:
            ray.shutdown()


def exit_code(outcomes: Sequence[LogOutcome]) -> int:
    """CLI exit code: 2 bad input in any log, 1 a crash or a failed plan check, 3 a request
    without a path, 130 interrupted, else 0."""
    if any(o.status == "interrupted" for o in outcomes):
        return 130
    if any(o.error_kind == "input" for o in outcomes):
        return 2
    if any(o.status == "failed" or not o.checks_ok for o in outcomes):
        return 1
    if not all(o.all_found for o in outcomes):
        return 3
    return 0


def _ms(v: Any) -> str:
    return "-" if v is None else f"{1e3 * float(v):.1f}"


def _m(v: Any, spec: str = ".2f") -> str:
    return "-" if v is None else format(float(v), spec)


def summary_table(outcomes: Sequence[LogOutcome]) -> str:
    """One row per plan: status, time to first path, total time, cost, clearances, checks."""
    head = (
        f"{'log':<22} {'request':<12} {'status':<12} {'first ms':>9} {'total ms':>9} "
        f"{'cost m':>9} {'clr m':>6} {'true m':>6} {'objs':>5} {'nodes':>6} {'edges':>7} check"
    )
    lines = [head, "-" * len(head)]
    for o in outcomes:
        stem = Path(o.log).name
        if o.error:
            lines.append(f"{stem:<22} {'-':<12} {o.status:<12} error: {o.error}")
            continue
        for name, m in o.plans.items():
            chk = m.get("check")
            tchk = m.get("truth_check")
            verdict = "ok" if chk is None or chk["ok"] else "FAIL(" + ",".join(chk["rules"]) + ")"
            if not m.get("n_poses"):
                verdict = "no path to certify"
            elif tchk is not None:
                verdict += " truth:" + (
                    "ok" if tchk["ok"] else "FAIL(" + ",".join(tchk["rules"]) + ")"
                )
            lines.append(
                f"{stem:<22} {name:<12} {str(m.get('status')):<12} {_ms(m.get('first_path_s')):>9} "
                f"{_ms(m.get('total_s')):>9} {_m(m.get('cost_m')):>9} "
                f"{_m(m.get('min_clearance_perceived_m')):>6} {_m(m.get('min_clearance_true_m')):>6} "
                f"{str(m.get('objects_added', '-')):>5} {str(m.get('nodes', '-')):>6} "
                f"{str(m.get('edges', '-')):>7} {verdict}"
            )
        lm = o.log_metrics
        if lm.get("replay_x_realtime"):
            lines.append(
                f"{'':<22} replay {lm['replay_x_realtime']:.1f}x real time, perception "
                f"{_m(lm.get('perception_x_realtime'), '.1f')}x, {lm.get('scans')} scans, "
                f"{lm.get('duration_s', 0):.1f} s of log"
            )
        for name, r in (lm.get("replans") or {}).items():
            fr = r.get("stability_frechet_m") or {}
            misses = "no budget" if r.get("budget_misses") is None else (
                f"budget misses {r['budget_misses']}/{r['replans']}")
            lines.append(
                f"{'':<22} replan {name}: {r['replans']} replans at {r['rate_hz']:g} Hz "
                f"(t {_m(r.get('first_t_s'), '.1f')}-{_m(r.get('last_t_s'), '.1f')} s), "
                f"{r['paths_found']} with a path, {misses}, stability Fréchet median "
                f"{_m(fr.get('median'))} / max {_m(fr.get('max'))} m, check failures "
                f"{r['check_failures'] + r['truth_check_failures']}, goal "
                + ("not reached" if r.get("reached_goal_t_s") is None
                   else f"reached at {r['reached_goal_t_s']:.1f} s")
            )
    return "\n".join(lines)


__all__ = [
    "Components",
    "LogOutcome",
    "ReplayConfig",
    "RequestPlan",
    "concatenate_legs",
    "exit_code",
    "plan_bounds",
    "plan_request",
    "planner_params",
    "record_progression",
    "replay_log",
    "replay_logs",
    "request_chain",
    "summary_table",
]
