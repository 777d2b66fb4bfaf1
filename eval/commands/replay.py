"""`vvplan replay LOG...`: perceive, plan every request of the task file, write plans, metrics,
a rerun recording and a manifest."""

from __future__ import annotations

import argparse
import math
import sys

from eval.commands._common import add_force_argument

HELP = "replay logs: perceive obstacles, plan each task request, write plans/metrics/recording"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "logs", nargs="+", metavar="LOG", help="log file(s): .mcap, .bag, .db3 or a ROS2 bag folder"
    )
    parser.add_argument(
        "--tasks",
        metavar="TASKS.json",
        default=None,
        help="task file (default: <log>.tasks.json beside each log)",
    )
    parser.add_argument(
        "--out",
        metavar="DIR",
        default="runs/replay",
        help="run directory (default runs/replay; one DIR/<log stem>/ per log when several)",
    )
    parser.add_argument(
        "--budget-ms",
        type=float,
        default=None,
        metavar="MS",
        help="planning budget per plan in ms (default: the task file's budget_ms); 0 = no "
        "budget (run to completion)",
    )
    parser.add_argument(
        "--workers", type=int, default=1, metavar="N", help="logs replayed in parallel (default 1)"
    )
    parser.add_argument(
        "--executor",
        choices=("local", "ray"),
        default="local",
        help="local processes (default) or Ray tasks",
    )
    parser.add_argument(
        "--address", default=None, metavar="A", help="Ray cluster address (with --executor ray)"
    )
    parser.add_argument("--no-recording", action="store_true", help="do not write recording.rrd")
    parser.add_argument(
        "--replan-hz",
        type=float,
        default=None,
        metavar="H",
        help="also replan along the log: from each request's t_s until the vessel reaches the "
        "goal (or the log ends), H times per second of log time, from the vessel pose on the "
        "map of that moment (default: the task file's params.replan_hz, else off; 0 = off)",
    )
    add_force_argument(parser)
    parser.add_argument(
        "--map-period-s",
        type=float,
        default=10.0,
        metavar="S",
        help="bag-time period of obstacle maps in the recording (default 10 s; each map costs "
        "a full polygon extraction, ~0.4 s on the dock log)",
    )
    parser.add_argument(
        "--json", action="store_true", help="print the outcomes as JSON instead of a table"
    )
    parser.add_argument(
        "--variant",
        choices=("default", "paper"),
        default="default",
        help="planner variant: ours (default) or the paper's algorithm as written",
    )


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from eval.commands._common import budget_ms, check_ray_address
    from eval.errors import InputError
    from eval.formats.manifest import dumps_json
    from eval.pipeline import ReplayConfig
    from eval.runs import exit_code, replay_logs, summary_table

    if args.address and args.executor != "ray":
        raise InputError("--address needs --executor ray")
    if not args.map_period_s >= 0:
        raise InputError(f"--map-period-s must be >= 0, got {args.map_period_s}")
    budget_ms(args.budget_ms)  # the same meaning as in plan / bench / demo
    if args.replan_hz is not None and not (math.isfinite(args.replan_hz) and args.replan_hz >= 0):
        raise InputError(f"must be a rate >= 0 (0 = off), got {args.replan_hz:g}",
                         field="--replan-hz")
    if args.executor == "ray":
        check_ray_address(args.address)
    config = ReplayConfig(
        out_dir=Path(args.out),
        tasks_path=None if args.tasks is None else Path(args.tasks),
        budget_ms=args.budget_ms,
        record=not args.no_recording,
        map_period_s=args.map_period_s,
        command=tuple(sys.argv),
        variant=args.variant,
        force=args.force,
        replan_hz=args.replan_hz,
    )
    outcomes = replay_logs(
        args.logs, config, workers=args.workers, executor=args.executor, address=args.address
    )
    if args.json:
        sys.stdout.write(dumps_json([o.__dict__ for o in outcomes]))
    else:
        print(summary_table(outcomes))
        print(
            f"wrote {args.out}/ (plans/, metrics.json, manifest.json"
            f"{'' if args.no_recording else ', recording.rrd'})"
        )
    for o in outcomes:
        if o.error:
            print(f"vvplan replay: error: {o.log}: {o.error}", file=sys.stderr)
    return exit_code(outcomes)
