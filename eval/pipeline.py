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
4. every emitted plan is certified by eval.judges.check.check_plan against the perceived obstacles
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

Many logs: eval/runs.py (`replay_logs`, the summary table and exit code); planning one request
on one map: eval/planning.py.
"""

from __future__ import annotations

import contextlib
import re
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from eval.errors import InputError
from eval.formats.manifest import (
    build_manifest,
    finish_manifest,
    prepare_run_dir,
    write_json_atomic,
)
from eval.formats.plans import Scenario, write_plan
from eval.formats.recording import Recording, RecordingOptions
from eval.judges.check import check_plan
from eval.judges.metrics import MetricsFile, plan_metrics, throughput
from eval.planning import (
    PlanFn,
    RequestPlan,
    ReusingPlanner,
    budget_seconds,
    plan_bounds,
    plan_request,
    planner_params,
    request_chain,
)
from eval.progress import progress_bar
from planner.termination import MaxIterations, Never, TerminationCondition
from planner.types import PlannerParams, PlanStatus, Pose2D

if TYPE_CHECKING:
    from eval.job import Job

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
                     replaced, never other files (eval.formats.manifest.check_run_dir).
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
# Stages of one log: inputs (task file, truth, parameters, checked before any work) -> the run
# folder and its manifest -> the job (log through eval.job) -> one perception pass -> the
# requests, one by one -> the manifest's final status (also on a crash or Ctrl-C).


@dataclass(frozen=True)
class _LogInputs:
    """What one log is replayed from, read and checked before any work starts."""

    log_path: Path
    tasks_path: Path
    spec: Any  # eval.tasks.TaskSpec
    truth: Any | None  # eval.formats.truth.Truth
    truth_path: Path | None
    params: PlannerParams  # the task file's; a request's own "params" override them
    budget_s: float | None

    @property
    def truth_polys(self) -> list[Any] | None:
        return None if self.truth is None else [o.polygon for o in self.truth.obstacles]

    def request_params(
        self, req: Any, config: ReplayConfig
    ) -> tuple[PlannerParams, float | None]:
        """A request's own "params" override the task file's for planning (e.g. a docking
        d_min). The truth check keeps the task-level requirement."""
        if not req.params:
            return self.params, self.budget_s
        merged = {**self.spec.params, **req.params}
        return (
            planner_params(merged, source=str(self.tasks_path), variant=config.variant),
            budget_seconds(config.budget_ms, merged),
        )


@dataclass
class _LogState:
    """What a log's run has finished so far; the finally block of replay_log reports it."""

    plans_done: dict[str, dict[str, Any]] = field(default_factory=dict)
    metrics: MetricsFile | None = None


@dataclass(frozen=True)
class _PlanContext:
    """What every request of one log is planned and checked with."""

    config: ReplayConfig
    planner: PlanFn
    truth_polys: list[Any] | None
    truth_clear: float
    log_name: str
    spec: Any


def _read_inputs(log_path: Path, config: ReplayConfig) -> _LogInputs:
    """Stage 1: the task file (given or beside the log), its requests, truth and parameters."""
    from eval.job import resolve_tasks_path
    from eval.tasks import load_tasks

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
    return _LogInputs(log_path, Path(tasks_path), spec, truth, truth_path, params, budget_s)


def _open_run_folder(inputs: _LogInputs, config: ReplayConfig, out: Path) -> dict[str, Any]:
    """Stage 2: the run folder (one run; only files an earlier vvplan run wrote are replaced)
    and its manifest, written before the work starts."""
    outputs = planned_outputs(inputs.spec, config)
    prepare_run_dir(out, outputs, force=config.force)
    (out / "plans").mkdir(parents=True, exist_ok=True)
    manifest = build_manifest(
        command=config.command or sys.argv,
        params=_manifest_params(inputs.params, inputs.budget_s, config, inputs.spec),
        inputs=[p for p in (inputs.log_path, inputs.tasks_path, inputs.truth_path)
                if p is not None],
        outputs=outputs,
    )
    write_json_atomic(out / "manifest.json", manifest)
    return manifest


def replay_log(
    log_path: str | Path, config: ReplayConfig, *, components: Components = Components()
) -> LogOutcome:
    """Replay one log into config.out_dir (see module docstring). Raises InputError / LogError
    on bad input (after finalising the manifest) and KeyboardInterrupt on Ctrl-C."""
    from eval.job import open_job

    out = Path(config.out_dir)
    inputs = _read_inputs(Path(log_path), config)
    manifest = _open_run_folder(inputs, config, out)
    state = _LogState()
    status = "failed"
    error: BaseException | None = None
    try:
        with open_job(inputs.log_path, tasks_path=inputs.tasks_path, spec=inputs.spec,
                      budget_ms=config.budget_ms) as job:
            _replay_job(job, inputs, config, components, out, state)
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
        _finish_log(out, manifest, state, status, error)
    return LogOutcome(
        log=str(inputs.log_path),
        out_dir=str(out),
        status=status,
        plans=state.plans_done,
        log_metrics=dict(state.metrics.doc["log"]) if state.metrics is not None else {},
    )


def _finish_log(out: Path, manifest: dict[str, Any], state: _LogState, status: str,
                error: BaseException | None) -> None:
    """Last stage, also after a crash or Ctrl-C: the final status into metrics and manifest."""
    err_text = (
        None
        if error is None or isinstance(error, KeyboardInterrupt)
        else f"{type(error).__name__}: {error}"
    )
    if state.metrics is not None:
        with contextlib.suppress(Exception):
            state.metrics.update_log(status=status, error=err_text)
    with contextlib.suppress(Exception):
        write_json_atomic(
            out / "manifest.json",
            finish_manifest(manifest, status=status, error=err_text,
                            plans=sorted(state.plans_done)),
        )


def _replay_job(job: Job, inputs: _LogInputs, config: ReplayConfig, components: Components,
                out: Path, state: _LogState) -> None:
    """Stages 3-5 on an open job: the log's metrics, one perception pass, then the requests."""
    spec, log_path = inputs.spec, inputs.log_path
    start_ns, end_ns = job.start_ns, job.end_ns
    duration_s = (end_ns - start_ns) * 1e-9
    req_ns = _request_times(spec, start_ns, end_ns, tasks_path=inputs.tasks_path)
    log_info = {
        "log": str(log_path),
        "tasks": str(inputs.tasks_path),
        "truth": None if inputs.truth_path is None else str(inputs.truth_path),
        "status": "running",
        "duration_s": duration_s,
        "start_ns": start_ns,
        "end_ns": end_ns,
        "warnings": [*getattr(job.reader, "warnings", []), *job.warnings],
        **job.describe(),
    }
    metrics = state.metrics = MetricsFile(out / "metrics.json", log=log_info)
    ticks = _replan_ticks(spec, req_ns, end_ns, track=job.track, config=config,
                          tasks_path=inputs.tasks_path)
    names = [r.name for r in spec.requests]
    with _maybe_recording(config, out, f"vvplan:{log_path.stem}", names) as rec:
        if rec is not None:
            _record_static(rec, job.track, inputs.truth, start_ns, end_ns)
        snap_ns = _snapshot_times(req_ns, start_ns, end_ns, config.map_period_s if rec else None)
        snap_ns = sorted({*snap_ns, *(t for ts in ticks.values() for t in ts)})
        pas = _perception_pass(
            job,
            track=job.track,
            recording=rec,
            snapshot_ns=snap_ns,
            perceiver=components.perceiver(),
            progress=config.progress,
            desc=f"{log_path.stem}: scans",
        )
        metrics.update_log(
            warnings=[*getattr(job.reader, "warnings", []), *job.warnings],
            scans=pas.stats.get("scans"),
            replay_wall_s=pas.wall_s,
            perception_s=pas.perception_s,
            recording_s=pas.recording_s,
            replay_x_realtime=throughput(duration_s=duration_s, wall_s=pas.wall_s),
            perception_x_realtime=throughput(duration_s=duration_s, wall_s=pas.perception_s),
            perception=pas.stats,
            final_objects=pas.final_objects,
        )
        ctx = _PlanContext(
            config=config,
            planner=components.planner(),
            truth_polys=inputs.truth_polys,
            truth_clear=inputs.params.d_min_m - config.truth_margin_m,
            log_name=log_path.name,
            spec=spec,
        )
        _plan_requests(job, inputs, ctx, req_ns=req_ns, maps=pas.maps, ticks=ticks, rec=rec,
                       out=out, state=state)


def _plan_requests(job: Job, inputs: _LogInputs, ctx: _PlanContext, *, req_ns: Sequence[int],
                   maps: Mapping[int, Any], ticks: Mapping[str, Sequence[int]],
                   rec: Recording | None, out: Path, state: _LogState) -> None:
    """Stage 5: every request in task-file order on the map of its time; each plan is written
    (and metrics.json updated) as soon as it is finished; replanning when it is on."""
    assert state.metrics is not None
    config, spec = ctx.config, inputs.spec
    plan_bar = progress_bar(total=len(spec.requests), desc=f"{inputs.log_path.stem}: plans",
                            unit="plan", enabled=config.progress)
    replans: list[Any] = []
    with plan_bar:
        for req, t_ns in zip(spec.requests, req_ns, strict=True):
            # never a plan on an empty map for want of poses (two clocks, ...)
            job.check_scans_before(t_ns, what=f"request {req.name!r} at t_s = {req.t_s} s")
            omap = maps[t_ns]
            obstacles = omap.polygons()
            req_params, req_budget_s = inputs.request_params(req, config)
            rp, record = _plan_one(req, t_ns, obstacles=obstacles, omap=omap, track=job.track,
                                   params=req_params, budget_s=req_budget_s, ctx=ctx)
            _write_plan(out / "plans" / f"{req.name}.json", rp.plan)
            state.metrics.add_plan(req.name, record)
            state.plans_done[req.name] = record
            if rec is not None:
                bounds = tuple(rp.plan["bounds"]) if rp.plan.get("bounds") else None
                record_progression(rec, rp, obstacles=obstacles, params=req_params,
                                   bounds=bounds, planner=ctx.planner, stamp_ns=t_ns)
            if req.name in ticks:  # replanning along the log (eval/replan.py)
                _replan(
                    req, ticks[req.name], start_ns=job.start_ns, maps=maps, track=job.track,
                    params=req_params, budget_s=req_budget_s, config=config,
                    planner=ctx.planner, truth_polys=ctx.truth_polys,
                    previous=(obstacles, tuple(rp.plan["bounds"])), truth_clear=ctx.truth_clear,
                    rec=rec, spec=spec, out=out, metrics=state.metrics, done=replans)
            plan_bar.update(1)


def _request_start(req: Any, t_ns: int, track: Any, spec: Any) -> Pose2D:
    """The request's start, or the vessel pose at its time."""
    if req.start is not None:
        return Pose2D.from_seq(req.start)
    pose = track.pose_at(t_ns)
    if pose is None:
        raise InputError(
            f"request {req.name!r}: no vessel pose at t_s = {req.t_s} s (GPS dropout?); "
            "give an explicit 'start' or another t_s",
            path=str(spec.source) if spec.source else None,
            field="requests",
        )
    return Pose2D(float(pose.x), float(pose.y), float(pose.yaw_rad))


def _plan_one(
    req: Any,
    t_ns: int,
    *,
    obstacles: list[Any],
    omap: Any,
    track: Any,
    params: PlannerParams,
    budget_s: float | None,
    ctx: _PlanContext,
) -> tuple[RequestPlan, dict[str, Any]]:
    """Plan one request, annotate the plan file, check it (perceived map; truth when given)."""
    start = _request_start(req, t_ns, track, ctx.spec)
    bounds = plan_bounds(request_chain(req, start), obstacles,
                         margin_m=ctx.config.bounds_margin_m)
    rp = plan_request(req, obstacles=obstacles, start=start, params=params, budget_s=budget_s,
                      bounds=bounds, planner=ctx.planner)
    plan = rp.plan
    plan.update(
        {
            "request": _request_json(req),
            "log": ctx.log_name,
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
    scenario = Scenario(bounds=bounds, obstacles=tuple(obstacles), start=rp.start, goal=rp.goal,
                        params=params, extra={}, source=f"{ctx.log_name}:{req.name}")
    check = check_plan(scenario, plan)
    truth_check = None
    if ctx.truth_polys is not None:
        truth_check = check_plan(scenario, plan, min_clearance_m=ctx.truth_clear,
                                 obstacles=ctx.truth_polys)
    record = plan_metrics(
        plan,
        perceived=obstacles,
        truth=ctx.truth_polys,
        check=check,
        truth_check=truth_check,
        truth_clearance_m=ctx.truth_clear if ctx.truth_polys is not None else None,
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
    from eval.formats.truth import load_truth, truth_file_for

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


__all__ = [
    "TOP_OUTPUTS",
    "Components",
    "LogOutcome",
    "ReplayConfig",
    "RequestPlan",
    "planned_outputs",
    "record_progression",
    "replay_log",
]
