"""Ablation study (`vvplan bench --ablate`, issue 16): the paper's algorithm as written, ours, and
ours with each departure from the paper switched off one at a time.

Variants (`ablation_variants`): "default" (PlannerOptions.default()), "paper"
(PlannerOptions.paper()) and, for every option whose paper value differs from ours,
"default, <option>=<paper value>". Object order is the same in both (§4), so it has no row.

Scenes (`ablation_scenes`), in three sets:
- "§5.2 random": `counts` × `n_random` random scenarios of the paper's benchmark
  (eval/bench/scenarios.py, seed `scenario_seed(seed, count, i)` as in `vvplan bench`);
- "RobotX 2018": data/scenarios/robotx2018_dock.json (the paper's Fig. 8 scene, hand-made: the
  dock as three separate blocks), the docking request on the map PERCEIVED from
  data/logs/robotx2018_dock.mcap (tests/data/robotx2018_dock_perceived.json, a plan file kept
  from the baseline of commit 87e5cd8: the dock is one concave polygon of 967 vertices there, as
  perception wrote it before its 64-vertex planning polygons; kept fixed so that the table
  reproduces and the planner is timed on a 1000-vertex obstacle) and the nine obstacle-field
  legs perceived from data/logs/robotx2018_field.mcap (tests/data/field_legs/
  field_leg{1..9}.json, the files tests/test_planner_field.py plans);
- "hard families": `n_family` seeds of each family of eval/bench/families.py (docking bay,
  narrow channel, boxed-in start).

Every (scene, variant) is planned anytime to completion (a safety cap `cap_s` per plan, a
capped row counts as interrupted) and certified with eval.judges.check.check_plan (not timed). A row
records status, termination, cost, time to first path, time to the optimal path (the last
iteration that improved the cost), total time, objects added and the share of the path length
within d_safe of an obstacle (segment midpoints, exact distances). Rows come back in job order
whatever the worker count, so everything but the timings is reproducible.

`summarize_ablation` gives per (set, variant): scenes, solved, solved where the default did not
(+) / not where it did (−), median first path and optimal times over the solved scenes, the mean
cost ratio to the default over the scenes both solve, the mean share inside d_safe, check
failures; `format_ablation` renders the markdown tables of the README.
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import shapely

from planner.types import PlannerOptions

__all__ = [
    "AblationJob",
    "SceneSpec",
    "ablation_scenes",
    "ablation_variants",
    "format_ablation",
    "make_ablation_jobs",
    "run_ablation",
    "run_ablation_job",
    "summarize_ablation",
]

REPO = Path(__file__).resolve().parents[2]
DOCK_SCENE = REPO / "data" / "scenarios" / "robotx2018_dock.json"
DOCK_PERCEIVED = REPO / "tests" / "data" / "robotx2018_dock_perceived.json"
FIELD_LEGS = REPO / "tests" / "data" / "field_legs"
SETS = ("§5.2 random", "RobotX 2018", "hard families")


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return str(v).lower()
    return str(v)


def ablation_variants() -> list[tuple[str, PlannerOptions]]:
    """(label, options): default, paper, then default with each departure set to the paper's."""
    d, p = PlannerOptions.default(), PlannerOptions.paper()
    out = [("default", d), ("paper", p)]
    for f in fields(PlannerOptions):
        pv = getattr(p, f.name)
        if getattr(d, f.name) != pv:
            out.append((f"default, {f.name}={_fmt(pv)}", replace(d, **{f.name: pv})))
    return out


@dataclass(frozen=True)
class SceneSpec:
    """One scene, picklable: kind "random" (count, index, seed), "file" (path) or "family"
    (name, seed)."""

    set: str
    name: str
    kind: str
    path: str | None = None
    count: int = 0
    index: int = 0
    seed: int = 0
    family: str | None = None

    def scenario(self):  # -> eval.formats.plans.Scenario
        if self.kind == "random":
            from eval.bench.scenarios import random_scenario, scenario_seed

            return random_scenario(self.count,
                                   seed=scenario_seed(self.seed, self.count, self.index))
        if self.kind == "file":
            import warnings

            from eval.formats.plans import load_scenario

            with warnings.catch_warnings():     # a perceived outline repaired on every load
                warnings.simplefilter("ignore", UserWarning)
                return load_scenario(str(self.path))
        from eval.bench.families import family_scenario

        return family_scenario(str(self.family), self.seed)


def ablation_scenes(counts: Sequence[int], n_random: int, n_family: int, *, seed: int = 0,
                    robotx: bool = True) -> list[SceneSpec]:
    out = [SceneSpec(SETS[0], f"n{c}_{i}", "random", count=int(c), index=i, seed=seed)
           for c in counts for i in range(n_random)]
    if robotx:
        from eval.errors import InputError

        files = [DOCK_SCENE, DOCK_PERCEIVED] + [FIELD_LEGS / f"field_leg{i}.json"
                                                for i in range(1, 10)]
        for f in files:
            if not f.exists():
                raise InputError("RobotX scene missing (a vvplan source checkout ships it); "
                                 "run from the repository", path=str(f))
        names = ["robotx2018_dock", "robotx2018_dock_perceived"] + [f.stem for f in files[2:]]
        out += [SceneSpec(SETS[1], n, "file", path=str(f)) for n, f in zip(names, files,
                                                                           strict=True)]
    from eval.bench.families import FAMILIES

    out += [SceneSpec(SETS[2], f"{name}_{s}", "family", family=name, seed=s)
            for name in FAMILIES for s in range(n_family)]
    return out


@dataclass(frozen=True)
class AblationJob:
    scene: SceneSpec
    variant: str
    options: PlannerOptions
    cap_s: float | None = None


def make_ablation_jobs(scenes: Sequence[SceneSpec],
                       variants: Sequence[tuple[str, PlannerOptions]], *,
                       cap_s: float | None = None) -> list[AblationJob]:
    """Scene-major: every variant of a scene runs back to back (similar machine load)."""
    return [AblationJob(s, name, opts, cap_s) for s in scenes for name, opts in variants]


def inside_share(poses: np.ndarray, obstacles: Sequence[Any], d_safe_m: float) -> float | None:
    """Share of the path length whose segment midpoints lie closer than d_safe to an obstacle."""
    xy = np.asarray(poses, dtype=np.float64)[:, :2]
    if len(xy) < 2:
        return None
    seg = np.hypot(*np.diff(xy, axis=0).T)
    total = float(seg.sum())
    if total <= 0:
        return None
    if not len(obstacles):
        return 0.0
    mid = (xy[1:] + xy[:-1]) / 2.0
    tree = shapely.STRtree(list(obstacles))
    _, dist = tree.query_nearest(shapely.points(mid), return_distance=True, all_matches=False)
    return float(seg[dist < d_safe_m].sum() / total)


def _time_to_best(iterations: Sequence[Any], total_s: float) -> float:
    t_best, best = None, math.inf
    for ev in iterations:
        if ev.cost is not None and ev.cost < best:
            best, t_best = ev.cost, ev.t_s
    return float(t_best) if t_best is not None else float(total_s)


def run_ablation_job(job: AblationJob) -> dict[str, Any]:
    from eval.judges.check import check_plan
    from planner.api import plan
    from planner.termination import Deadline

    sc = job.scene.scenario()
    params = replace(sc.params, options=job.options)
    row: dict[str, Any] = {"set": job.scene.set, "scene": job.scene.name, "variant": job.variant,
                           "n_objects": len(sc.obstacles)}
    term = Deadline(job.cap_s) if job.cap_s is not None else None
    t0 = time.perf_counter()
    try:
        res = plan(list(sc.obstacles), sc.start, sc.goal, params=params, bounds=sc.bounds,
                   termination=term)
    except Exception as exc:  # noqa: BLE001 - recorded, the study goes on
        row.update(status="error", error=f"{type(exc).__name__}: {exc}", found=False)
        return row
    wall = time.perf_counter() - t0
    found = res.found
    plan_json = res.to_json()
    rep = check_plan(sc, plan_json)
    row.update(
        status=res.status.value, termination=res.termination.value, found=found,
        cost=res.cost, first_path_s=res.first_path_s,
        optimal_s=_time_to_best(res.iterations, res.total_s)
        if found and res.status.value == "optimal" else None,
        total_s=res.total_s, wall_s=wall,
        objects_added=int(res.stats.get("objects_added", 0)),
        inside_dsafe=inside_share(res.poses, sc.obstacles, sc.params.d_safe_m) if found else None,
        check_ok=bool(rep.ok), check_violations=sorted({v.rule for v in rep.violations}),
        error=None)
    return row


def run_ablation(jobs: Sequence[AblationJob], *, workers: int = 1) -> Iterator[dict[str, Any]]:
    """Rows in job order (in this process, or `workers` spawned processes)."""
    if workers <= 1:
        for j in jobs:
            yield run_ablation_job(j)
        return
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as ex:
        yield from ex.map(run_ablation_job, jobs, chunksize=1)


def _median_ms(vals: list[float]) -> float | None:
    return 1000.0 * statistics.median(vals) if vals else None


def summarize_ablation(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (set, variant) figures, sets and variants in first-seen order."""
    by_scene_default = {(r["set"], r["scene"]): r for r in rows if r["variant"] == "default"}
    keys: list[tuple[str, str]] = []
    for r in rows:
        k = (r["set"], r["variant"])
        if k not in keys:
            keys.append(k)
    out = []
    for set_name, variant in keys:
        rs = [r for r in rows if r["set"] == set_name and r["variant"] == variant]
        solved = [r for r in rs if r.get("found")]
        gained = lost = 0
        ratios = []
        for r in rs:
            d = by_scene_default.get((r["set"], r["scene"]))
            if d is None:
                continue
            gained += bool(r.get("found")) and not d.get("found")
            lost += bool(d.get("found")) and not r.get("found")
            if r.get("found") and d.get("found") and d["cost"]:
                ratios.append(r["cost"] / d["cost"])
        shares = [r["inside_dsafe"] for r in solved if r.get("inside_dsafe") is not None]
        out.append({
            "set": set_name, "variant": variant, "scenes": len(rs), "solved": len(solved),
            "gained": gained, "lost": lost,
            "early_no_path": sum(
                1 for r in rs if r.get("termination") == "no_path_proven"
                and by_scene_default.get((r["set"], r["scene"]), {}).get("found")),
            "first_path_ms_median": _median_ms([r["first_path_s"] for r in solved
                                                if r.get("first_path_s") is not None]),
            "optimal_ms_median": _median_ms([r["optimal_s"] for r in solved
                                             if r.get("optimal_s") is not None]),
            "total_ms_median": _median_ms([r["total_s"] for r in rs
                                           if r.get("total_s") is not None]),
            "cost_ratio_mean": statistics.fmean(ratios) if ratios else None,
            "cost_compared": len(ratios),
            "inside_dsafe_mean": statistics.fmean(shares) if shares else None,
            "check_failures": sum(1 for r in rs if r.get("found") and not r.get("check_ok")),
            "errors": sum(1 for r in rs if r.get("status") == "error"),
            "capped": sum(1 for r in rs if r.get("termination") == "deadline"),
        })
    return out


COLUMNS = ("variant", "success", "vs default", "first path ms (med)", "optimal ms (med)",
           "cost / default", "inside d_safe", "check fails")


def _cell(v: float | None, fmt: str) -> str:
    return "-" if v is None else format(v, fmt)


def format_ablation(summary: Sequence[dict[str, Any]]) -> str:
    """Markdown: one table per scene set."""
    lines: list[str] = []
    for set_name in dict.fromkeys(s["set"] for s in summary):
        rows = [s for s in summary if s["set"] == set_name]
        lines += ["", f"**{set_name}** ({rows[0]['scenes']} scenes)", "",
                  "| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
        for s in rows:
            cost = ("-" if s["cost_ratio_mean"] is None
                    else f"{s['cost_ratio_mean']:.3f} ({s['cost_compared']})")
            share = ("-" if s["inside_dsafe_mean"] is None
                     else f"{100.0 * s['inside_dsafe_mean']:.1f} %")
            extra = f"+{s['gained']} / −{s['lost']}"
            if s["early_no_path"]:
                extra += f" ({s['early_no_path']} early no_path)"
            if s["capped"]:
                extra += f", {s['capped']} capped"
            lines.append(
                f"| {s['variant']} | {s['solved']}/{s['scenes']} | {extra} | "
                f"{_cell(s['first_path_ms_median'], '.1f')} | "
                f"{_cell(s['optimal_ms_median'], '.1f')} | {cost} | {share} | "
                f"{s['check_failures'] + s['errors']} |")
    return "\n".join(lines).lstrip("\n")
