"""Benchmark executors: run §5.2 scenarios through the planner, one result row per scenario.

A `BenchJob` names one scenario (random: count + index + base seed, or a scenario file) and how to
plan it (mode, budget). `run_job` is a pure function of the job except for timings: it draws the
scenario (eval.bench.scenarios, seed derived with `scenario_seed`), calls `planner.api.plan` and
returns the per-scenario figures. Executors map jobs to rows IN JOB ORDER, so `results.jsonl` is
the same file (timing fields aside) whichever executor or worker count produced it:

- `LocalExecutor(workers=1)` runs in this process (the timing reference);
- `LocalExecutor(workers=N)` uses N spawned worker processes (SIGINT ignored in workers so
  Ctrl-C is handled once, by the parent, which then terminates them);
- `RayExecutor(address=None)` submits tasks to a Ray cluster (`ray.init(address=...)`) or to a
  local Ray instance when no address is given.
The executors are eval.executor's, shared with `vvplan replay`.

Timings: `first_path_s` and `total_s` come from the planner's PlanResult; `optimal_s` is the
elapsed time of the last iteration that improved the best cost (when the optimal path was found;
only for completed runs with a path), `wall_s` the wall time around the whole `plan()` call and
`overshoot_ms` = 1000 · wall_s − budget_ms for interrupted runs.
"""

from __future__ import annotations

import math
import os
import platform
import resource
import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from typing import Any, Literal

from eval.executor import Executor, LocalExecutor, RayExecutor
from planner.types import PlannerParams

__all__ = [
    "TIMING_FIELDS",
    "BenchJob",
    "Executor",
    "LocalExecutor",
    "RayExecutor",
    "environment_info",
    "make_jobs",
    "run_job",
]

# Fields of a result row that legitimately differ between two runs of the same job.
TIMING_FIELDS = frozenset(
    {"first_path_s", "optimal_s", "total_s", "wall_s", "overshoot_ms", "worker_peak_rss_mb",
     "worker_pid", "profile"}
)

_VERSION_PACKAGES = ("vvplan", "numpy", "scipy", "shapely", "pyvoronoi")

Mode = Literal["anytime", "batch"]    # planner.api.plan's modes


@dataclass(frozen=True)
class BenchJob:
    """One benchmark scenario to plan.

    count/index: object count and scenario index (for a scenario file: its obstacle count and
    position in the file list); seed: the benchmark's base seed; scenario_path: a JSON scenario
    file instead of a random draw; budget_ms: None = run to completion; check: also certify the
    plan with eval.judges.check.check_plan (not timed); cap_s: a safety cap on one plan's run time
    (seconds, a Deadline like the budget; a row that hits it has status "interrupted" and
    capped = true, so pathological scenarios cannot stall a benchmark — and are visible).
    """

    count: int
    index: int
    seed: int
    mode: Mode = "anytime"
    budget_ms: float | None = None
    params: PlannerParams = field(default_factory=PlannerParams)
    scenario_path: str | None = None
    check: bool = False
    cap_s: float | None = None


def make_jobs(
    counts: Sequence[int],
    n_scenarios: int,
    *,
    seed: int,
    mode: Mode = "anytime",
    budget_ms: float | None = None,
    params: PlannerParams | None = None,
    check: bool = False,
    cap_s: float | None = None,
) -> list[BenchJob]:
    """Jobs for every (count, index), count-major: all scenarios of the first count come first."""
    p = params if params is not None else PlannerParams()
    return [
        BenchJob(count=int(c), index=i, seed=int(seed), mode=mode, budget_ms=budget_ms,
                 params=p, check=check, cap_s=cap_s)
        for c in counts
        for i in range(n_scenarios)
    ]


def _job_scenario(job: BenchJob):  # -> eval.formats.plans.Scenario
    from eval.bench.scenarios import random_scenario, scenario_seed

    if job.scenario_path is not None:
        from eval.formats.plans import load_scenario

        return load_scenario(job.scenario_path), None
    s = scenario_seed(job.seed, job.count, job.index)
    return random_scenario(job.count, seed=s, params=job.params), s


def _time_to_best(iterations: Sequence[Any], total_s: float) -> float:
    """Elapsed time of the last iteration that improved the best cost (total_s if no events)."""
    t_best = None
    best = math.inf
    for ev in iterations:
        if ev.cost is not None and ev.cost < best:
            best = ev.cost
            t_best = ev.t_s
    return float(t_best) if t_best is not None else float(total_s)


_warmed_pids: set[int] = set()


def _warm_up(params: PlannerParams) -> None:
    """Plan one small throw-away scenario once per process, so that lazy imports and first-call
    costs inside the planner are not charged to the first timed scenario of each worker."""
    if os.getpid() in _warmed_pids:
        return
    from eval.bench.scenarios import random_scenario
    from planner.api import plan

    s = random_scenario(8, seed=0, size_m=40.0, params=params)
    try:
        plan(list(s.obstacles), s.start, s.goal, params=s.params, bounds=s.bounds)
        plan(list(s.obstacles), s.start, s.goal, params=s.params, bounds=s.bounds, mode="batch")
    except Exception:  # noqa: BLE001 - a broken planner shows up in the timed rows instead
        pass
    _warmed_pids.add(os.getpid())


def run_job(job: BenchJob) -> dict[str, Any]:
    """Plan one scenario and return its figures (a result row without the run metadata).

    A planner exception does not stop the benchmark: the row gets status "error" and the message.
    A build the query left running when its budget ran out (planner.geometry.Builds) finishes
    after the timed call, before the row is returned: it would otherwise run during the next
    row's timing (up to ~100 ms at 1000–2000 objects).
    """
    from planner.api import VVPlanner
    from planner.termination import Deadline

    _warm_up(job.params)
    scenario, scen_seed = _job_scenario(job)
    row: dict[str, Any] = {
        "count": job.count,
        "index": job.index,
        "scenario_seed": scen_seed,
        "scenario_file": job.scenario_path,
        "mode": job.mode,
        "budget_ms": job.budget_ms,
    }
    limits = [v for v in (None if job.budget_ms is None else job.budget_ms / 1000.0, job.cap_s)
              if v is not None]
    termination = Deadline(min(limits)) if limits else None
    capped_limit = job.cap_s is not None and (
        job.budget_ms is None or job.cap_s < job.budget_ms / 1000.0)
    t0 = time.perf_counter()
    vv = None
    try:
        vv = VVPlanner(list(scenario.obstacles), scenario.params, bounds=scenario.bounds)
        res = vv.plan(scenario.start, scenario.goal, mode=job.mode, termination=termination)
    except Exception as exc:  # noqa: BLE001 - recorded, the benchmark goes on
        wall_s = time.perf_counter() - t0
        if vv is not None:
            vv.wait_builds()
        row.update(
            status="error", found=False, error=f"{type(exc).__name__}: {exc}", cost=None,
            first_path_s=None, optimal_s=None, total_s=None, wall_s=wall_s, overshoot_ms=None,
            objects_added=None, nodes=None, edges=None, iterations=None, termination=None,
            capped=False,
        )
        return _finish(row)
    wall_s = time.perf_counter() - t0
    vv.wait_builds()
    found = res.cost is not None and len(res.poses) > 0
    status = res.status.value
    row.update(
        status=status,
        found=found,
        error=None,
        cost=None if res.cost is None else float(res.cost),
        first_path_s=res.first_path_s,
        optimal_s=_time_to_best(res.iterations, res.total_s)
        if found and status == "optimal" else None,
        total_s=float(res.total_s),
        wall_s=wall_s,
        overshoot_ms=(1000.0 * wall_s - job.budget_ms)
        if job.budget_ms is not None and status == "interrupted" and not capped_limit else None,
        objects_added=int(res.stats.get("objects_added", 0)),
        nodes=int(res.stats.get("nodes", 0)),
        edges=int(res.stats.get("edges", 0)),
        iterations=int(res.stats.get("iterations", len(res.iterations))),
        termination=res.termination.value,
        capped=bool(capped_limit and status == "interrupted"),
        profile={k: float(v) for k, v in res.profile.items()},
    )
    from eval.bench.ablation import inside_share

    row["d_safe_share"] = (inside_share(res.poses, scenario.obstacles, scenario.params.d_safe_m)
                           if found else None)
    if job.check:
        from eval.judges.check import check_plan

        rep = check_plan(scenario, res.to_json())
        row["check_ok"] = bool(rep.ok)
        row["check_violations"] = sorted({v.rule for v in rep.violations})
    return _finish(row)


def _finish(row: dict[str, Any]) -> dict[str, Any]:
    row["worker_pid"] = os.getpid()
    row["worker_peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return row


# --------------------------------------------------------------------------- run metadata


@lru_cache(maxsize=1)
def environment_info() -> dict[str, Any]:
    """Where and with what a benchmark ran (git SHA, package versions, CPU model, host): the
    run manifests' provenance (eval.formats.manifest.provenance) in the benchmark rows' shape."""
    from eval.formats.manifest import git_sha_text, provenance

    prov = provenance()
    machine = prov["machine"]
    versions: dict[str, str | None] = {"python": machine["python"]}
    versions.update({name: prov["packages"].get(name) for name in _VERSION_PACKAGES})
    return {
        "git_sha": git_sha_text(prov["git"]),
        "versions": versions,
        "cpu_model": machine["cpu"] or platform.processor() or platform.machine(),
        "cpu_count": machine["cpu_count"],
        "hostname": machine["hostname"],
        "platform": machine["platform"],
    }


def params_json(params: PlannerParams) -> dict[str, Any]:
    return asdict(params)


# --------------------------------------------------------------------------- executors
# The executors are eval.executor's (the same ones replay uses); rows come back in job order.


def run_all(executor: Executor, jobs: Iterable[BenchJob]) -> Iterator[dict[str, Any]]:
    """Rows of `jobs` through `executor`, in job order (closing it at the end or on error). A
    job that raised in a worker process raises RuntimeError naming its scenario."""
    jobs = list(jobs)
    try:
        for r in executor.map(run_job, jobs):
            if r.error is not None:
                j = jobs[r.index]
                raise RuntimeError(f"scenario count={j.count} index={j.index}: {r.error}")
            assert r.value is not None
            yield r.value
    finally:
        executor.close()
