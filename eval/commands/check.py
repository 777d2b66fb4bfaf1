"""`vvplan check SCENARIO [PLAN]`: certify a plan independently of the planner's geometry code."""

from __future__ import annotations

import argparse
import json
import math
import sys

HELP = "certify a plan against a scenario (clearance, curvature, heading, endpoints); exit 1 if invalid"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", metavar="SCENARIO", help="scenario JSON (bounds, obstacles, "
                        "start, goal, turn_radius, d_min, d_safe)")
    parser.add_argument("plan", metavar="PLAN", nargs="?", default=None,
                        help="plan JSON as written by `vvplan plan` (omit it when SCENARIO is a "
                             "plan of `vvplan replay`, which embeds its scenario)")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.add_argument("--min-clearance", type=float, default=None, metavar="M",
                        help="clearance threshold in metres (default: the scenario's d_min)")
    parser.add_argument("--obstacles", default=None, metavar="FILE",
                        help="certify against the obstacles of this scenario JSON instead (e.g. "
                             "the true obstacles of a synthetic log)")


def _fmt(v: float | None, spec: str = ".3f") -> str:
    return "-" if v is None else format(v, spec)


def run(args: argparse.Namespace) -> int:
    import warnings

    from eval.errors import InputError
    from eval.formats.plans import load_obstacles, load_plan, load_scenario
    from eval.judges.check import check_plan

    if args.min_clearance is not None and not (math.isfinite(args.min_clearance)
                                               and args.min_clearance >= 0):
        raise InputError(f"--min-clearance must be a finite number >= 0, got {args.min_clearance}")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scenario = load_scenario(args.scenario)
        plan = load_plan(args.scenario if args.plan is None else args.plan)
        obstacles = None if args.obstacles is None else load_obstacles(args.obstacles)
    for w in caught:
        print(f"vvplan check: warning: {w.message}", file=sys.stderr)
    report = check_plan(scenario, plan, min_clearance_m=args.min_clearance, obstacles=obstacles)

    if args.json:
        sys.stdout.write(json.dumps(report.to_json(), indent=2) + "\n")
        return 0 if report.ok else 1
    lim = report.limits
    verdict = "VALID" if report.ok else f"INVALID ({len(report.violations)} violation(s))"
    print(f"{args.scenario if args.plan is None else args.plan}: {verdict}")
    print(f"  status {report.status}, {report.n_poses} poses, length {_fmt(report.length_m)} m")
    if report.min_clearance_m is not None:
        print(f"  min clearance {report.min_clearance_m:.3f} m (limit {lim['min_clearance_m']:g})")
    if report.max_curvature_per_m is not None:
        print(f"  max curvature {report.max_curvature_per_m:.4f} 1/m "
              f"(limit {lim['max_curvature_per_m']:.4f})")
    for note in report.notes:
        print(f"  note: {note}")
    for v in report.violations:
        print(f"  {v.rule:<10} s={_fmt(v.s_m, '.2f'):>8} m  x={_fmt(v.x)} y={_fmt(v.y)}  "
              f"{v.message}")
    return 0 if report.ok else 1
