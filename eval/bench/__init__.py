"""The paper's §5.2 random-scenario benchmark: scenario generator, executors, summary and plots.

    from eval.bench import random_scenario, make_jobs, LocalExecutor, summarize
"""

from __future__ import annotations

from eval.bench.report import PAPER, fit_polynomial, format_table, plot_figures, summarize
from eval.bench.runner import (
    TIMING_FIELDS,
    BenchJob,
    LocalExecutor,
    RayExecutor,
    environment_info,
    make_jobs,
    run_all,
    run_job,
)
from eval.bench.scenarios import RandomLayout, random_layout, random_scenario, scenario_seed

__all__ = [
    "PAPER",
    "TIMING_FIELDS",
    "BenchJob",
    "LocalExecutor",
    "RandomLayout",
    "RayExecutor",
    "environment_info",
    "fit_polynomial",
    "format_table",
    "make_jobs",
    "plot_figures",
    "random_layout",
    "random_scenario",
    "run_all",
    "run_job",
    "scenario_seed",
    "summarize",
]
