"""Timing of the planner on the RobotX scenes (issue 13 targets), as a recorded experiment.

Scenes: the hand-made docking scene (data/scenarios/robotx2018_dock.json, the `make demo`
docking plan's scene), the dock as perceived (tests/data/robotx2018_dock_perceived.json: 967 vertices)
and the nine obstacle-field legs as perceived (tests/data/field_legs/field_leg{1..9}.json, one
map). Figures, medians over --runs repetitions:

- dock_total_s        docking scene, planned cold to optimal;
- field_cold_total_s  the 9 legs, each on a new planner (sum);
- field_warm_total_s  the 9 legs on ONE planner.api.VVPlanner (the waypoint request as the
                      demo plans it), sum; field_warm_leg_s: its per-leg median after leg 1;
- first_path_median_s the 10 RobotX plans (perceived dock + 9 legs) planned cold one by one:
                      median of their time to first path;
- jagged_total_s      a 1000-vertex outline (±0.8 m radial noise, 24 m × 14 m), two queries
                      planned cold to optimal (sum) — tests/test_planner_fast.py's scene.

Prints one JSON line (git SHA and eval.formats.manifest.provenance, load average, params) per invocation.

    PYTHONPATH=$PWD python scripts/bench_robotx.py --runs 5
    vvplan bench --suite robotx -- --runs 5
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import shapely

from eval.formats.manifest import git_sha_text, provenance
from eval.formats.plans import load_scenario
from planner.api import VVPlanner
from planner.types import PlannerParams, Pose2D

REPO = Path(__file__).resolve().parents[2]

DOCK = REPO / "data" / "scenarios" / "robotx2018_dock.json"
DOCK_PERCEIVED = REPO / "tests" / "data" / "robotx2018_dock_perceived.json"
LEGS = [REPO / "tests" / "data" / "field_legs" / f"field_leg{i}.json" for i in range(1, 10)]


JAGGED_QUERIES = [(Pose2D(-25.0, 0.0, 0.0), Pose2D(25.0, 0.0, 0.0)),
                  (Pose2D(-25.0, -3.0, 0.5), Pose2D(0.0, -12.0, 0.0))]


def _jagged(n: int = 1000, seed: int = 3) -> shapely.Polygon:
    rng = np.random.default_rng(seed)
    th = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    rad = 12.0 + rng.uniform(-0.8, 0.8, n)
    return shapely.Polygon(np.c_[rad * np.cos(th), 0.6 * rad * np.sin(th)])


def _load(path: Path) -> Any:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return load_scenario(str(path))


def _cold(sc: Any) -> tuple[float, Any]:
    t = time.perf_counter()
    res = VVPlanner(list(sc.obstacles), sc.params, bounds=sc.bounds).plan(sc.start, sc.goal)
    return time.perf_counter() - t, res


def main(argv: list[str] | None = None, prog: str | None = None) -> int:
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args(argv)
    dock = _load(DOCK)
    perceived = _load(DOCK_PERCEIVED)
    legs = [_load(p) for p in LEGS]
    rows: dict[str, list[float]] = {k: [] for k in (
        "dock_total_s", "field_cold_total_s", "field_warm_total_s", "field_warm_leg_s",
        "first_path_median_s", "jagged_total_s")}
    costs: dict[str, list[float | None]] = {}
    for _ in range(args.runs):
        t, res = _cold(dock)
        rows["dock_total_s"].append(t)
        costs["dock"] = [res.cost]
        cold = [_cold(sc) for sc in legs]
        rows["field_cold_total_s"].append(sum(t for t, _ in cold))
        costs["field_cold"] = [r.cost for _, r in cold]
        vv = VVPlanner(list(legs[0].obstacles), legs[0].params, bounds=legs[0].bounds)
        warm_t, warm_c = [], []
        for sc in legs:
            t0 = time.perf_counter()
            r = vv.plan(sc.start, sc.goal)
            warm_t.append(time.perf_counter() - t0)
            warm_c.append(r.cost)
        rows["field_warm_total_s"].append(sum(warm_t))
        rows["field_warm_leg_s"].append(statistics.median(warm_t[1:]))
        costs["field_warm"] = warm_c
        firsts = []
        for sc in [perceived, *legs]:
            _, r = _cold(sc)
            firsts.append(r.first_path_s if r.first_path_s is not None else float("inf"))
        rows["first_path_median_s"].append(statistics.median(firsts))
        t0 = time.perf_counter()
        for s, g in JAGGED_QUERIES:
            r = VVPlanner([_jagged()], PlannerParams(), bounds=(-60, -60, 60, 60)).plan(s, g)
            costs.setdefault("jagged", []).append(r.cost)
        rows["jagged_total_s"].append(time.perf_counter() - t0)
        costs["jagged"] = costs["jagged"][-len(JAGGED_QUERIES):]
    prov = provenance()
    out = {"git_sha": git_sha_text(prov["git"]), **prov, "runs": args.runs,
           "loadavg": os.getloadavg(),
           **{k: round(statistics.median(v), 4) for k, v in rows.items()},
           "costs": {k: [None if c is None else round(c, 3) for c in v]
                     for k, v in costs.items()}}
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
