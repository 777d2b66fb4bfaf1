"""The benchmark suites of `vvplan bench --suite NAME -- ARGS`: one module each under eval/bench/
(the code of scripts/bench_*.py, which are thin wrappers around the same `main`).

    dubins        planner.dubins: one start -> many goals, sample_batch (suite_dubins.py)
    perception    perception/: speed, quality, segmentation, memory, dock accuracy (suite_perception.py)
    replay        replay throughput and peak RSS, per log in a child process (suite_replay.py)
    robotx        the planner on the RobotX scenes (suite_robotx.py)
    noise-matrix  perception over scene x noise x seed; --from JSONL for the table (suite_noise_matrix.py)

ARGS are the suite's own flags (`vvplan bench --suite NAME -- --help` lists them).
"""

from __future__ import annotations

import importlib
import os
import statistics
import time
from collections.abc import Callable, Sequence
from pathlib import Path

SUITES: dict[str, str] = {
    "dubins": "eval.bench.suite_dubins",
    "perception": "eval.bench.suite_perception",
    "replay": "eval.bench.suite_replay",
    "robotx": "eval.bench.suite_robotx",
    "noise-matrix": "eval.bench.suite_noise_matrix",
}


def run_suite(name: str, argv: Sequence[str]) -> int:
    """Run suite `name` with its own command-line arguments; its exit code."""
    mod = importlib.import_module(SUITES[name])
    return int(mod.main(list(argv), prog=f"vvplan bench --suite {name} --") or 0)


def child_process_env() -> dict[str, str]:
    """The environment for a suite's child process (`python -m eval.bench.suite_...`): this
    source tree first on PYTHONPATH, so that the child runs the same code as its parent."""
    root = str(Path(__file__).resolve().parents[2])
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
    return env


def median_wall_cpu(fn: Callable[[], object], repeats: int) -> tuple[float, float]:
    """Median wall time and median CPU time (process_time: less sensitive to a busy machine) of
    `repeats` calls of fn after one warm-up call, in seconds."""
    fn()  # warm-up
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), statistics.median(cpu)
