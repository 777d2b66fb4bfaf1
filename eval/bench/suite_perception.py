"""Benchmark of perception/: speed (× real time), quality against truth, segmentation choice,
and peak memory over log length.

Speed: the log's scans and poses are decoded once, then ObstacleMapper.add_scan over every scan
plus an obstacle map at each task request and at the end is timed --repeats times (median wall
and CPU time; CPU time is less sensitive to a machine shared with other jobs). A full
perceive_scans pass over the job's posed scans (reading + decoding + pose lookup + perception) is
timed as well.
× real time = log duration / time.

    .venv/bin/python scripts/bench_perception.py                        # shipped logs
    .venv/bin/python scripts/bench_perception.py LOG ... --repeats 7 --param cell_size_m=0.15
    .venv/bin/python scripts/bench_perception.py --compare-segmentation
    .venv/bin/python scripts/bench_perception.py --memory short.mcap long.mcap
    .venv/bin/python scripts/bench_perception.py --dock-accuracy [DOCK_LOG ...]   # levers, F2 / #6
    vvplan bench --suite perception -- --repeats 3                      # any of the above

Appends one JSON line per log and mode to --out (git SHA, versions, params, machine) when given.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from eval.bench.suites import child_process_env, median_wall_cpu
from perception import ObstacleMapper, PerceptionParams

REPO = Path(__file__).resolve().parents[2]

DEFAULT_LOGS = [REPO / "data/logs/robotx2018_dock.mcap", REPO / "data/logs/robotx2018_field.mcap"]


def _env() -> dict[str, Any]:
    """The rows' provenance: eval.formats.manifest.provenance() (git, package versions, machine) and
    the git SHA as the other benchmarks record it."""
    from eval.formats.manifest import git_sha_text, provenance

    prov = provenance()
    return {"git_sha": git_sha_text(prov["git"]), **prov}


def _params(items: list[str]) -> PerceptionParams:
    from eval.commands.perceive import _parse_params

    return _parse_params(items)


def _load(log: Path) -> tuple[Any, list[Any], list[Any], dict[str, Any], list[int], float]:
    """(tasks, scans, poses, extrinsics, request stamps, log duration s), decoded once."""
    from eval.job import open_job

    with open_job(log, tasks_path=_task_file(log)) as job:
        posed = list(job.posed_scans())
        tasks = job.spec
        start_ns, dur_s = job.start_ns, (job.end_ns - job.start_ns) * 1e-9
        scans = [p.scan for p in posed]
        poses = [p.world_from_vessel for p in posed]
        ext = {f: job.vessel_from_sensor(f) for f in sorted({s.frame_id for s in scans})}
    req = [start_ns + int(q.t_s * 1e9) for q in tasks.requests]
    return tasks, scans, poses, ext, req, dur_s


def _task_file(log: Path) -> Path:
    from eval.tasks import task_file_for

    p = task_file_for(log)
    if p is None:
        raise SystemExit(f"{log}: no <stem>.tasks.json beside the log")
    return p


def bench_speed(log: Path, params: PerceptionParams, repeats: int) -> dict[str, Any]:
    from eval.job import open_job
    from eval.judges.perception_eval import evaluate_log
    from perception import perceive_scans

    tasks, scans, poses, ext, req, dur_s = _load(log)
    n_points = int(sum(s.points.shape[0] for s in scans))

    def perception_only() -> None:
        m = ObstacleMapper(params, vessel_from_sensor=ext)
        pending = sorted(req)
        for s, w in zip(scans, poses, strict=True):
            while pending and s.stamp_ns > pending[0]:
                m.obstacle_map(pending.pop(0))
            m.add_scan(s, w)
        m.obstacle_map()

    def full_pass() -> None:  # open the log, decode, pose lookup, perception
        with open_job(log, tasks_path=_task_file(log), perception_params=params) as job:
            perceive_scans(job.posed_scans(), vessel_from_sensor=job.vessel_from_scan,
                           params=params, snapshot_ns=req)

    wall, cpu = median_wall_cpu(perception_only, repeats)
    fwall, fcpu = median_wall_cpu(full_pass, max(1, repeats // 2))
    m = ObstacleMapper(params, vessel_from_sensor=ext)
    for s, w in zip(scans, poses, strict=True):
        m.add_scan(s, w)
    t0 = time.perf_counter()
    omap = m.obstacle_map()
    map_s = time.perf_counter() - t0
    row: dict[str, Any] = {
        "bench": "perception_speed", "log": log.name, "log_s": dur_s, "scans": len(scans),
        "points": n_points, "lidars": len(ext), "repeats": repeats,
        "perception_wall_s": wall, "perception_cpu_s": cpu,
        "x_realtime_wall": dur_s / wall, "x_realtime_cpu": dur_s / cpu,
        "full_pass_wall_s": fwall, "full_pass_cpu_s": fcpu,
        "full_x_realtime_wall": dur_s / fwall, "full_x_realtime_cpu": dur_s / fcpu,
        "obstacle_map_s": map_s, "obstacles": len(omap), "peak_tiles": m.peak_tiles,
        "peak_grid_mb": m.peak_grid_bytes / 2**20,
    }
    try:
        ev = evaluate_log(log, params=params, at_s=tasks.requests[0].t_s if tasks.requests else None)
        q = ev.metrics
        row["quality"] = {
            "t_s": ev.t_s, "truth_considered": q.n_truth_considered, "recall": q.recall,
            "precision": q.precision, "median_centroid_error_m": q.median_centroid_error_m,
            "max_centroid_error_m": q.max_centroid_error_m, "containment_rate": q.containment_rate,
            "max_excess_m": q.max_excess_m, "min_pocket_width_free_m": q.min_pocket_width_free_m,
            "vertex_reduction": q.vertex_reduction, "vertices_raw": q.n_vertices_raw,
            "vertices_simplified": q.n_vertices_simplified,
            "max_simplify_hausdorff_m": q.max_simplify_hausdorff_m,
            "violations": q.violations(),
        }
    except Exception as exc:  # noqa: BLE001 - no truth file: speed only
        row["quality"] = {"error": str(exc)}
    return row


def compare_segmentation(log: Path, params: PerceptionParams, repeats: int) -> list[dict[str, Any]]:
    from dataclasses import replace

    from eval.judges.perception_eval import evaluate_log

    tasks, scans, poses, ext, req, dur_s = _load(log)
    rows = []
    for seg in ("components", "dbscan"):
        p = replace(params, segmentation=seg)
        m = ObstacleMapper(p, vessel_from_sensor=ext)
        for s, w in zip(scans, poses, strict=True):
            m.add_scan(s, w)
        wall, cpu = median_wall_cpu(m.obstacle_map, repeats)
        q = evaluate_log(log, params=p, at_s=tasks.requests[0].t_s if tasks.requests else None).metrics
        rows.append({
            "bench": "perception_segmentation", "log": log.name, "segmentation": seg,
            "obstacle_map_wall_s": wall, "obstacle_map_cpu_s": cpu, "recall": q.recall,
            "precision": q.precision, "median_centroid_error_m": q.median_centroid_error_m,
            "containment_rate": q.containment_rate, "obstacles": q.n_detected,
            "min_pocket_width_free_m": q.min_pocket_width_free_m,
        })
    return rows


def _child_rss(log: Path, params: PerceptionParams) -> dict[str, Any]:
    from eval.job import open_job
    from perception import perceive_scans

    t0 = time.perf_counter()
    with open_job(log, tasks_path=_task_file(log), perception_params=params) as job:
        run = perceive_scans(job.posed_scans(), vessel_from_sensor=job.vessel_from_scan,
                             params=params)
    return {
        "log": log.name, "log_s": run.stats.log_s, "scans": run.stats.scans,
        "wall_s": time.perf_counter() - t0, "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "peak_tiles": run.stats.peak_tiles, "peak_grid_mb": run.stats.peak_grid_bytes / 2**20,
        "obstacles": len(run.final),
    }


def bench_memory(logs: list[Path], param_items: list[str]) -> list[dict[str, Any]]:
    rows = []
    for log in logs:
        cmd = [sys.executable, "-m", __name__, "--child-rss", str(log)]
        for item in param_items:
            cmd += ["--param", item]
        out = subprocess.run(cmd, capture_output=True, text=True, check=True,
                             env=child_process_env())
        rows.append({"bench": "perception_memory", **json.loads(out.stdout.strip().splitlines()[-1])})
    base = rows[0]["peak_rss_mb"]
    for r in rows:
        r["rss_ratio_to_first"] = r["peak_rss_mb"] / base
    return rows


DOCK_GOAL = (68.25, -342.5, 1.2740903539558606)
ACCURACY_VARIANTS: dict[str, dict[str, Any]] = {
    "cells, DP 0.1 (before F2)": {"edge_fit": False, "face_fit": False, "simplify_tolerance_m": 0.1},
    "cells, DP 0.05": {"edge_fit": False, "face_fit": False, "simplify_tolerance_m": 0.05},
    "edge fit, no face fit (before #6)": {"face_fit": False},
    "face fit, seen faces not trimmed": {"pose_sigma_m": 0.0, "heading_sigma_deg": 0.0},
    "face fit, hidden faces not grown": {"face_hidden_gaps": 0.0},
    "face fit, hidden faces +0.3 m": {"face_hidden_gaps": 100.0},
    "face fit, pool 0.4 m": {"face_pool_radius_m": 0.4},
    "face fit, DP 0.1": {"simplify_tolerance_m": 0.1},
    "face fit, DP 0.05 (default)": {},
}


def dock_accuracy(log: Path, base: dict[str, Any]) -> list[dict[str, Any]]:
    """Perceived clearance at the docking goal (true 1.6 m) and its minimum along the bay axis
    over the last 5 m, with the issue-6 metrics, for each lever in ACCURACY_VARIANTS."""
    import shapely

    from eval.judges.perception_eval import evaluate_log

    gx, gy, gh = DOCK_GOAL
    back = np.linspace(0.0, 5.0, 51)
    pts = shapely.points(gx - back * np.cos(gh), gy - back * np.sin(gh))
    rows = []
    for name, kw in ACCURACY_VARIANTS.items():
        params = PerceptionParams.from_dict({**base, **kw})
        e = evaluate_log(log, params=params, at_s=60.0)
        d = shapely.distance(pts, shapely.union_all(e.run.snapshots[0].polygons()))
        m = e.metrics
        rows.append({"log": log.name, "variant": name, "goal_clearance_m": float(d[0]),
                     "axis_min_clearance_m": float(d.min()), "recall": m.recall,
                     "precision": m.precision, "median_centroid_error_m": m.median_centroid_error_m,
                     "containment_rate": m.containment_rate, "max_excess_m": m.max_excess_m,
                     "vertex_reduction": m.vertex_reduction,
                     "max_simplify_hausdorff_m": m.max_simplify_hausdorff_m})
    return rows


def main(argv: list[str] | None = None, prog: str | None = None) -> int:
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    ap.add_argument("logs", nargs="*", type=Path, help="logs (default: the shipped ones)")
    ap.add_argument("--repeats", type=int, default=5, help="timed runs, median reported")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument("--compare-segmentation", action="store_true",
                    help="connected components vs open3d DBSCAN: map time and quality")
    ap.add_argument("--memory", action="store_true",
                    help="peak RSS of a perceive_scans pass per log (fresh process each); ratio to the first")
    ap.add_argument("--dock-accuracy", action="store_true",
                    help="dock logs: goal / bay-axis clearance and metrics per accuracy lever")
    ap.add_argument("--child-rss", type=Path, help=argparse.SUPPRESS)
    ap.add_argument("--out", type=Path, help="append JSON lines here")
    args = ap.parse_args(argv)
    params = _params(args.param)
    if args.child_rss:
        print(json.dumps(_child_rss(args.child_rss, params)))
        return 0
    logs = args.logs or DEFAULT_LOGS
    env = _env()
    rows: list[dict[str, Any]] = []
    if args.dock_accuracy:
        base = params.to_dict()
        for log in args.logs or DEFAULT_LOGS[:1]:
            rows += dock_accuracy(log, base)
        for r in rows:
            print(f"{r['log']:24s} {r['variant']:32s} goal {r['goal_clearance_m']:.3f} m  axis min "
                  f"{r['axis_min_clearance_m']:.3f} m  R {r['recall']:.2f} P {r['precision']:.2f} "
                  f"med {r['median_centroid_error_m']:.3f}  cont {r['containment_rate']:.2f} "
                  f"(excess {r['max_excess_m']:.3f})  vtx -{100 * r['vertex_reduction']:.0f}% "
                  f"H {r['max_simplify_hausdorff_m']:.3f}")
        if len({r["log"] for r in rows}) > 1:
            print("over all logs:")
            for name in ACCURACY_VARIANTS:
                vr = [r for r in rows if r["variant"] == name]
                print(f"  {name:34s} goal min {min(r['goal_clearance_m'] for r in vr):.3f} m  axis min "
                      f"{min(r['axis_min_clearance_m'] for r in vr):.3f} m  contained "
                      f"{sum(r['containment_rate'] == 1.0 for r in vr)}/{len(vr)}  max excess "
                      f"{max(r['max_excess_m'] or 0.0 for r in vr):.3f} m")
    elif args.memory:
        rows = bench_memory(logs, args.param)
        for r in rows:
            print(f"{r['log']:28s} {r['log_s']:7.1f} s log  peak RSS {r['peak_rss_mb']:7.1f} MB "
                  f"(x{r['rss_ratio_to_first']:.2f})  grid peak {r['peak_grid_mb']:.1f} MB / "
                  f"{r['peak_tiles']} tiles  {r['obstacles']} obstacles  {r['wall_s']:.1f} s")
    elif args.compare_segmentation:
        for log in logs:
            rows += compare_segmentation(log, params, args.repeats)
        for r in rows:
            print(f"{r['log']:28s} {r['segmentation']:10s} map {1e3 * r['obstacle_map_cpu_s']:7.1f} ms cpu "
                  f"({1e3 * r['obstacle_map_wall_s']:.1f} wall)  R {r['recall']:.3f} P {r['precision']:.3f} "
                  f"med {r['median_centroid_error_m']:.3f} m  cont {r['containment_rate']:.2f}  "
                  f"objects {r['obstacles']}  bay free {r['min_pocket_width_free_m']}")
    else:
        for log in logs:
            r = bench_speed(log, params, args.repeats)
            rows.append(r)
            q = r["quality"]
            print(f"{r['log']:28s} {r['log_s']:6.1f} s, {r['scans']} scans from {r['lidars']} lidars, "
                  f"{r['points'] / max(r['scans'], 1):.0f} pts/scan")
            print(f"  perception only: {r['x_realtime_cpu']:6.1f}x real time (cpu {r['perception_cpu_s']:.2f} s), "
                  f"{r['x_realtime_wall']:6.1f}x (wall {r['perception_wall_s']:.2f} s), median of {r['repeats']}")
            print(f"  full pass (read+decode+perceive): {r['full_x_realtime_cpu']:6.1f}x cpu, "
                  f"{r['full_x_realtime_wall']:6.1f}x wall; final map {1e3 * r['obstacle_map_s']:.1f} ms, "
                  f"{r['obstacles']} obstacles, grid peak {r['peak_grid_mb']:.1f} MB")
            if "recall" in q:
                print(f"  quality at t={q['t_s']:.1f} s: recall {q['recall']:.3f} precision {q['precision']:.3f} "
                      f"median centroid {q['median_centroid_error_m']:.3f} m (max {q['max_centroid_error_m']:.3f}) "
                      f"containment {q['containment_rate']:.2f} (max excess {q['max_excess_m']:.3f} m) "
                      f"vertices {q['vertices_raw']} -> {q['vertices_simplified']} "
                      f"(-{100 * q['vertex_reduction']:.0f}%, Hausdorff {q['max_simplify_hausdorff_m']:.3f} m)"
                      + (f" bay free {q['min_pocket_width_free_m']:.2f} m" if q['min_pocket_width_free_m'] else "")
                      + (f" VIOLATIONS {q['violations']}" if q["violations"] else ""))
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak RSS of this process: {peak:.0f} MB")
    if args.out:
        with args.out.open("a", encoding="utf-8") as f:
            for r in rows:
                f.write(json.dumps({**r, "params": params.to_dict(), "env": env}) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
