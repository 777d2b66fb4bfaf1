"""`vvplan plan SCENARIO.json [-o PLAN.json] [--mode batch|anytime] [--budget-ms MS] [--profile]
[--variant default|paper]`.

Plans one scenario with the V–V planner and writes the plan format of DESIGN.md
(PlanResult.to_json()) plus "variant" and "planner_options" (the resolved PlannerOptions:
`--variant paper` is the paper's algorithm as written, planner/types.py). Without -o the plan
JSON goes to stdout (`-o -` too), so it pipes; the one-line summary and the --profile stage
table go to stderr. Exit codes: 0 a path was found, 3 no path (status no_path / invalid_start /
invalid_goal, or interrupted before any path; the plan file is still written), 2 bad input.
"""

from __future__ import annotations

import argparse
import sys

HELP = "plan a scenario with the anytime V-V Dubins planner and write the plan JSON"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", metavar="SCENARIO", help="scenario JSON (bounds, obstacles, "
                        "start, goal, turn_radius, d_min, d_safe)")
    parser.add_argument("-o", "--output", default="-", metavar="PLAN",
                        help="where to write the plan JSON (default: stdout)")
    parser.add_argument("--mode", choices=("anytime", "batch"), default="anytime",
                        help="anytime roadmap (Alg. 3, default) or batch roadmap (Alg. 2)")
    parser.add_argument("--budget-ms", type=float, default=None, metavar="MS",
                        help="planning time budget in milliseconds; 0 = no budget (default: run "
                             "to completion)")
    parser.add_argument("--variant", choices=("default", "paper"), default="default",
                        help="planner variant: ours (default) or the paper's algorithm as "
                             "written (d_SG = max(3r, d_safe) discs, §5.2 termination, ...)")
    parser.add_argument("--profile", action="store_true",
                        help="print the stage profile (seconds per stage) to stderr")


def run(args: argparse.Namespace) -> int:
    import json
    from dataclasses import replace

    from eval.commands._common import budget_ms
    from eval.formats.manifest import check_output_file
    from eval.formats.plans import load_scenario, write_plan
    from planner.api import plan
    from planner.termination import Deadline
    from planner.types import PlannerOptions, PlanStatus

    budget = budget_ms(args.budget_ms)
    if args.output != "-":  # an unusable output path fails now, not after the planning
        check_output_file(args.output, flag="-o")
    scen = load_scenario(args.scenario)
    params = replace(scen.params, options=PlannerOptions.for_variant(args.variant))
    term = None if budget is None else Deadline(budget / 1000.0)
    res = plan(list(scen.obstacles), scen.start, scen.goal, params=params, mode=args.mode,
               termination=term, bounds=scen.bounds)
    out = res.to_json()
    out["variant"] = params.variant
    out["planner_options"] = params.options.to_json()
    if args.output == "-":
        sys.stdout.write(json.dumps(out) + "\n")
    else:
        write_plan(args.output, out)
    cost = "-" if res.cost is None else f"{res.cost:.3f} m"
    first = "-" if res.first_path_s is None else f"{res.first_path_s * 1000:.1f} ms"
    print(f"vvplan plan [{params.variant}]: {res.status.value} ({res.termination.value}), "
          f"cost {cost}, first path "
          f"{first}, total {res.total_s * 1000:.1f} ms, objects added "
          f"{res.stats.get('objects_added', 0)}/{len(scen.obstacles)}, nodes "
          f"{res.stats.get('nodes', 0)}, edges {res.stats.get('edges', 0)}", file=sys.stderr)
    if args.profile:
        total = sum(res.profile.values())
        print(f"{'stage':<12} {'seconds':>9} {'share':>6}", file=sys.stderr)
        for stage, sec in sorted(res.profile.items(), key=lambda kv: -kv[1]):
            share = sec / total if total > 0 else 0.0
            print(f"{stage:<12} {sec:9.4f} {share:6.1%}", file=sys.stderr)
        print(f"{'wall total':<12} {res.total_s:9.4f}", file=sys.stderr)
    if res.status in (PlanStatus.OPTIMAL, PlanStatus.INTERRUPTED) and res.found:
        return 0
    return 3
