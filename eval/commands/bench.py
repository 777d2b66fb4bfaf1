"""`vvplan bench`: the paper's §5.2 random-scenario benchmark (issue 4).

Draws `--scenarios` random scenarios per object count (500 m × 500 m, non-overlapping regular
16-gons of circumradius 0.5–2 m, random free start and goal; eval/bench/scenarios.py), plans each
one (anytime or batch, optionally under a time budget) and writes into --out DIR:

- results.jsonl: one JSON row per scenario, written and flushed as it completes (Ctrl-C keeps the
  rows already written), with the per-scenario figures (status, found, cost, first_path_s,
  optimal_s, total_s, wall_s, overshoot_ms, objects_added m̃, nodes, edges, iterations) and the
  run metadata (seed, scenario seed, params, git SHA, package versions, CPU model, hostname);
- summary.json: per count n / solved / median, p90, p99, max, mean of the times, mean m̃; the
  quadratic fits with r²; overshoot of interrupted runs; peak RSS; the paper's figures;
- fig10_mean_times.png, fig11_worst_case.png (cf. the paper's Fig. 10 / 11).

A table (median, p90, p99, max per count, in ms) goes to stdout; a progress bar to stderr when it
is a terminal. Exit 0; 1 when a scenario raised an error or failed --check; 2 bad input; 130 on
Ctrl-C (after writing the summary of the rows done).

`--variant paper|default` plans with that option set (planner/types.py PlannerOptions);
`--option NAME=VALUE` (repeatable) then sets one PlannerOptions field on top of it (a departure
or a loop tuning constant), recorded in every row's params and in the manifest.
`--ablate` runs the ablation study instead (eval/bench/ablation.py): the §5.2 scenes (--counts,
default 100,300,500; --scenarios per count, default 10), the RobotX 2018 scenes and the hard
families (--family-seeds per family, default 5) with the paper variant, the default and the
default with each departure switched off; writes ablation.jsonl, ablation_summary.json and
ablation.md (the README's tables) into --out and prints the tables.

`--suite NAME -- ARGS` runs one of the other benchmarks instead (eval/bench/suites.py: dubins,
perception, replay, robotx, noise-matrix; the code of scripts/bench_*.py) with its own flags
ARGS; no other bench flag applies.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from eval.commands._common import add_force_argument, budget_ms, check_ray_address
from eval.errors import InputError
from eval.formats.plans import atomic_write_text

HELP = "Run the paper's §5.2 random-scenario benchmark (timings, summary, Fig. 10/11 plots)."

DEFAULT_COUNTS = (0, 25, 50, 100, 200, 250, 300, 400, 500)
ABLATE_COUNTS = (100, 300, 500)
ABLATE_SCENARIOS = 10
ABLATE_FAMILY_SEEDS = 5
QUICK_COUNTS = (0, 5, 25, 50)
QUICK_SCENARIOS = 2
OUTPUTS = ("manifest.json", "results.jsonl", "summary.json", "fig10_mean_times.png",
           "fig11_worst_case.png")
ABLATE_OUTPUTS = ("manifest.json", "ablation.jsonl", "ablation_summary.json", "ablation.md")
# eval/bench/suites.py SUITES (named here so that `vvplan --help` imports no benchmark code)
SUITE_NAMES = ("dubins", "perception", "replay", "robotx", "noise-matrix")


def _counts(text: str) -> tuple[int, ...]:
    try:
        vals = tuple(int(v) for v in text.replace(" ", "").split(",") if v != "")
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--counts: expected comma-separated integers like 0,25,50, got {text!r}"
        ) from None
    if not vals or any(v < 0 for v in vals):
        raise argparse.ArgumentTypeError(f"--counts: need one or more integers >= 0, got {text!r}")
    return vals


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--counts", type=_counts, default=None,
                   help="object counts, comma-separated (default 0,25,50,100,200,250,300,400,500)")
    p.add_argument("--scenarios", type=int, default=None, metavar="N",
                   help="scenarios per count (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="base seed (default 0)")
    p.add_argument("--budget-ms", type=float, default=None, metavar="MS",
                   help="time budget per plan; 0 = no budget (default: none = run to completion)")
    p.add_argument("--cap-s", type=float, default=None, metavar="S",
                   help="safety cap per plan in seconds (default none); rows that hit it are "
                        "marked capped and count as interrupted, not as optimal")
    p.add_argument("--mode", choices=("anytime", "batch"), default="anytime",
                   help="planner mode (default anytime)")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="parallel worker processes (local) or Ray CPUs (local Ray); default 1")
    p.add_argument("--executor", choices=("local", "ray"), default="local",
                   help="local processes (default) or Ray tasks")
    p.add_argument("--address", default=None, metavar="ADDR",
                   help="Ray cluster address for --executor ray (default: start a local Ray)")
    p.add_argument("--out", type=Path, default=Path("runs/bench"), metavar="DIR",
                   help="output directory (default runs/bench); refused when not empty unless "
                        "--force")
    add_force_argument(p)
    p.add_argument("--scenario-file", type=Path, action="append", default=None, metavar="FILE",
                   help="plan these scenario JSON files instead of random ones (repeatable)")
    p.add_argument("--quick", action="store_true",
                   help=f"smoke-test preset: counts {','.join(map(str, QUICK_COUNTS))}, "
                        f"{QUICK_SCENARIOS} scenarios each (explicit flags win)")
    p.add_argument("--check", action="store_true",
                   help="also certify every plan with the independent checker (not timed)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.add_argument("--d-min", type=float, default=None, metavar="M", help="d_min (default 1.5)")
    p.add_argument("--d-safe", type=float, default=None, metavar="M", help="d_safe (default 5)")
    p.add_argument("--turn-radius", type=float, default=None, metavar="M",
                   help="minimum turn radius r (default 2.5)")
    p.add_argument("--variant", choices=("default", "paper"), default="default",
                   help="planner variant: ours (default) or the paper's algorithm as written")
    p.add_argument("--option", action="append", default=None, metavar="NAME=VALUE",
                   help="set one planner option (a PlannerOptions field, e.g. "
                        "groups_per_step=1, defer_links=false) on top of --variant "
                        "(repeatable)")
    p.add_argument("--ablate", action="store_true",
                   help="run the ablation study (paper, default, default minus each departure) "
                        "on the §5.2 scenes (--counts, default "
                        f"{','.join(map(str, ABLATE_COUNTS))}; "
                        f"--scenarios, default {ABLATE_SCENARIOS}), the RobotX scenes and the hard "
                        "families")
    p.add_argument("--family-seeds", type=int, default=None, metavar="N",
                   help=f"--ablate: scenes per hard family (default {ABLATE_FAMILY_SEEDS})")
    p.add_argument("--no-robotx", action="store_true",
                   help="--ablate: leave out the RobotX scenes")
    p.add_argument("--robotx", action="store_true",
                   help="plan the 10 RobotX 2018 plans (the perceived dock and the 9 field legs "
                        "as perceived) instead of random draws (with --scenario-file: as well)")
    p.add_argument("--peer", choices=("ompl",), default=None,
                   help="also plan every scenario with OMPL's BIT* (Dubins space) for the "
                        "budget (--budget-ms, default 300 ms): peer_ompl.jsonl and a side-by-"
                        "side table (eval/bench/peer_ompl.py)")
    p.add_argument("--suite", choices=SUITE_NAMES, default=None,
                   help="run another benchmark instead (eval/bench/suites.py; the code of "
                        "scripts/bench_*.py) with its own flags after --, e.g. `vvplan bench "
                        "--suite dubins -- --repeats 9`; `-- --help` lists them")
    p.add_argument("suite_args", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)


def _parse_option_value(name: str, kind: type, text: str) -> Any:
    """One --option value as its field's type: bool true/false, int, float or str."""
    from planner.types import PlannerOptions

    hint = f"; e.g. --option {name}={str(getattr(PlannerOptions(), name)).lower()}"
    if kind is bool:
        if text.lower() in ("true", "false"):
            return text.lower() == "true"
        raise InputError(f"expected true or false, got {text!r}{hint}", field=f"--option {name}")
    if kind is int or kind is float:
        try:
            return kind(text)
        except ValueError:
            what = "an integer" if kind is int else "a number"
            raise InputError(f"expected {what}, got {text!r}{hint}",
                             field=f"--option {name}") from None
    return text


def _option_overrides(texts: list[str] | None) -> dict[str, Any]:
    """The --option NAME=VALUE pairs as {field: typed value} (a later pair for the same name
    wins); an unknown name or a value of the wrong type is bad input."""
    import typing

    from planner.types import PlannerOptions

    kinds = typing.get_type_hints(PlannerOptions)
    out: dict[str, Any] = {}
    for text in texts or ():
        name, sep, value = text.partition("=")
        name = name.strip()
        if not sep or not name:
            raise InputError(f"expected NAME=VALUE (e.g. groups_per_step=1), got {text!r}",
                             field="--option")
        if name not in kinds:
            raise InputError(f"unknown planner option {name!r}; use one of "
                             f"{', '.join(kinds)} (planner/types.py PlannerOptions)",
                             field="--option")
        out[name] = _parse_option_value(name, kinds[name], value.strip())
    return out


def _options(args: argparse.Namespace):  # -> PlannerOptions
    """The --variant's option set with the --option overrides applied."""
    from dataclasses import replace

    from planner.types import PlannerOptions

    try:
        return replace(PlannerOptions.for_variant(args.variant), **args.option_overrides)
    except ValueError as exc:
        names = ", ".join(args.option_overrides)
        raise InputError(f"{exc}; fix the value", field=f"--option {names}") from None


def _params(args: argparse.Namespace):  # -> PlannerParams
    from dataclasses import replace

    from planner.types import PlannerParams

    kw: dict[str, Any] = {}
    for flag, name in (("d_min", "d_min_m"), ("d_safe", "d_safe_m"),
                       ("turn_radius", "turn_radius_m")):
        v = getattr(args, flag)
        if v is not None:
            kw[name] = v
    try:
        params = PlannerParams.for_variant(args.variant, **kw)
    except ValueError as exc:
        raise InputError(f"{exc}; fix --d-min/--d-safe/--turn-radius", field="params") from None
    return replace(params, options=_options(args))


def _jobs(args: argparse.Namespace):  # -> list[BenchJob]
    from dataclasses import replace

    from eval.bench.runner import BenchJob, make_jobs

    params = _params(args)
    files = list(args.scenario_file or [])
    if args.robotx:
        from eval.bench.ablation import DOCK_PERCEIVED, FIELD_LEGS

        files += [DOCK_PERCEIVED] + [FIELD_LEGS / f"field_leg{i}.json" for i in range(1, 10)]
    if files:
        import warnings

        from eval.formats.plans import load_scenario

        jobs = []
        for i, path in enumerate(files):
            with warnings.catch_warnings():   # the perceived dock is repaired on every load
                if args.robotx:
                    warnings.simplefilter("ignore", UserWarning)
                scen = load_scenario(path)  # validates early: bad file -> InputError, exit 2
            jobs.append(BenchJob(count=len(scen.obstacles), index=i, seed=args.seed,
                                 mode=args.mode, budget_ms=args.budget_ms,
                                 params=replace(scen.params, options=params.options),
                                 scenario_path=str(path), check=args.check,
                                 cap_s=args.cap_s))
        return jobs
    counts = args.counts if args.counts is not None else (
        QUICK_COUNTS if args.quick else DEFAULT_COUNTS)
    n = args.scenarios if args.scenarios is not None else (
        QUICK_SCENARIOS if args.quick else 1000)
    return make_jobs(counts, n, seed=args.seed, mode=args.mode, budget_ms=args.budget_ms,
                     params=params, check=args.check, cap_s=args.cap_s)


def _validate_suite(args: argparse.Namespace) -> None:
    """--suite takes its own flags after --; a bench flag given with it, or an argument after
    `vvplan bench` without it, is bad input."""
    if args.suite_args[:1] == ["--"]:
        args.suite_args = args.suite_args[1:]
    if args.suite is None:
        if args.suite_args:
            raise InputError(f"unexpected argument {args.suite_args[0]!r}; arguments after -- "
                             "are a --suite's flags")
        return
    defaults = argparse.ArgumentParser()
    add_arguments(defaults)
    for action in defaults._actions:
        if action.dest in ("help", "suite", "suite_args") or not action.option_strings:
            continue
        if getattr(args, action.dest) != action.default:
            raise InputError(f"{action.option_strings[0]} does not apply to --suite (give the "
                             f"suite's own flags after --: `vvplan bench --suite {args.suite} -- "
                             "--help`)", field="--suite")


def _validate(args: argparse.Namespace) -> None:
    if args.scenarios is not None and args.scenarios < 1:
        raise InputError(f"must be >= 1, got {args.scenarios}", field="--scenarios")
    if args.workers < 1:
        raise InputError(f"must be >= 1, got {args.workers}", field="--workers")
    args.budget_ms = budget_ms(args.budget_ms)  # 0 = no budget, as in every command
    args.option_overrides = _option_overrides(args.option)
    _options(args)
    if args.cap_s is not None and not args.cap_s > 0:
        raise InputError(f"must be > 0 s, got {args.cap_s}", field="--cap-s")
    if args.peer and args.ablate:
        raise InputError("--peer does not apply to --ablate", field="--peer")
    if args.peer == "ompl":
        from eval.bench.peer_ompl import available

        if not available():
            raise InputError("OMPL's Python bindings are not installed (pip install ompl, "
                             "the dev extra)", field="--peer")
    if args.address and args.executor != "ray":
        raise InputError("--address needs --executor ray", field="--address")
    if args.family_seeds is not None and args.family_seeds < 0:
        raise InputError(f"must be >= 0, got {args.family_seeds}", field="--family-seeds")
    if args.ablate:
        for flag, bad in (("--executor ray", args.executor == "ray"),
                          ("--budget-ms", args.budget_ms is not None),
                          ("--mode batch", args.mode != "anytime"),
                          ("--scenario-file", bool(args.scenario_file)),
                          ("--robotx", args.robotx),
                          ("--variant", args.variant != "default"),
                          ("--option", bool(args.option))):
            if bad:
                raise InputError(f"{flag} does not apply to --ablate (it plans every variant "
                                 "anytime to completion, locally)", field="--ablate")
    if args.executor == "ray":
        check_ray_address(args.address)


def _peak_rss_mb(rows: list[dict[str, Any]]) -> dict[str, float | None]:
    import resource

    worker = [r["worker_peak_rss_mb"] for r in rows if r.get("worker_peak_rss_mb") is not None]
    return {
        "main_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "children_mb": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0,
        "worker_max_mb": max(worker) if worker else None,
    }


def run(args: argparse.Namespace) -> int:
    from eval.bench.report import summarize
    from eval.bench.runner import environment_info
    from eval.formats.manifest import finish_manifest, prepare_run_dir, write_json_atomic

    _validate_suite(args)
    if args.suite:
        from eval.bench.suites import run_suite

        return run_suite(args.suite, args.suite_args)
    _validate(args)
    if args.ablate:
        return _run_ablation(args)
    jobs = _jobs(args)
    outputs = OUTPUTS + (("peer_ompl.jsonl",) if args.peer else ())
    prepare_run_dir(args.out, outputs, force=args.force)  # before any work
    env = environment_info()
    manifest = _start_manifest(args, outputs)
    rows, interrupted = _plan_rows(args, jobs, env)
    peer_rows: list[dict[str, Any]] = []
    if args.peer and not interrupted:
        try:
            peer_rows = _run_peer(args, jobs, rows)
        except KeyboardInterrupt:
            interrupted = True
    write_json_atomic(args.out / "manifest.json", finish_manifest(
        manifest, status="interrupted" if interrupted else "ok"))
    summary = summarize(rows)
    summary.update(config=_config(args, jobs), environment=env, peak_rss=_peak_rss_mb(rows),
                   complete=not interrupted, rows=len(rows), jobs=len(jobs))
    atomic_write_text(args.out / "summary.json", json.dumps(summary, indent=2) + "\n")
    _print_report(args, summary, rows, peer_rows, len(jobs))
    if interrupted:
        raise KeyboardInterrupt
    return _exit_code(rows)


def _start_manifest(args: argparse.Namespace, outputs: tuple[str, ...]) -> dict[str, Any]:
    """The run's manifest (variant, --option overrides, resolved options), written at once."""
    from eval.formats.manifest import build_manifest, write_json_atomic

    manifest = build_manifest(command=sys.argv, params={"budget_ms": args.budget_ms,
                                                        "variant": args.variant,
                                                        "option_overrides": args.option_overrides,
                                                        "options": _options(args).to_json(),
                                                        "peer": args.peer},
                              inputs=[Path(p) for p in args.scenario_file or ()],
                              outputs=outputs)
    write_json_atomic(args.out / "manifest.json", manifest)
    return manifest


def _config(args: argparse.Namespace, jobs: list[Any]) -> dict[str, Any]:
    """The run configuration recorded in summary.json."""
    return {
        "counts": sorted({j.count for j in jobs}),
        "scenarios_per_count": max(
            (sum(j.count == c for j in jobs) for c in {j.count for j in jobs}), default=0),
        "seed": args.seed,
        "mode": args.mode,
        "variant": args.variant,
        "option_overrides": args.option_overrides,
        "options": _options(args).to_json(),
        "budget_ms": args.budget_ms,
        "cap_s": args.cap_s,
        "workers": args.workers,
        "executor": args.executor,
        "address": args.address,
        "scenario_files": [str(p) for p in args.scenario_file] if args.scenario_file else None,
        "robotx": args.robotx,
        "check": args.check,
        "argv": sys.argv,
    }


def _plan_rows(args: argparse.Namespace, jobs: list[Any], env: dict[str, Any]
               ) -> tuple[list[dict[str, Any]], bool]:
    """Plan every job on the chosen executor; each row (with the run metadata) is written to
    results.jsonl and flushed as it completes. Returns (rows, interrupted by Ctrl-C)."""
    from dataclasses import asdict

    from tqdm import tqdm

    from eval.bench.runner import LocalExecutor, RayExecutor, run_all

    executor = (RayExecutor(args.address, num_cpus=None if args.address else args.workers)
                if args.executor == "ray" else LocalExecutor(args.workers))
    rows: list[dict[str, Any]] = []
    interrupted = False
    bar = tqdm(total=len(jobs), desc="bench", unit="scen", disable=not sys.stderr.isatty(),
               file=sys.stderr, dynamic_ncols=True)
    try:
        with (args.out / "results.jsonl").open("w", encoding="utf-8") as fh:
            for row in run_all(executor, jobs):
                row.update(
                    seed=args.seed,
                    variant=jobs[len(rows)].params.variant,
                    params=asdict(jobs[len(rows)].params),
                    git_sha=env["git_sha"],
                    versions=env["versions"],
                    cpu_model=env["cpu_model"],
                    hostname=env["hostname"],
                )
                fh.write(json.dumps(row) + "\n")
                fh.flush()
                rows.append(row)
                bar.update(1)
                bar.set_postfix_str(f"count={row['count']} {row['status']}", refresh=False)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
    return rows, interrupted


def _print_report(args: argparse.Namespace, summary: dict[str, Any], rows: list[dict[str, Any]],
                  peer_rows: list[dict[str, Any]], n_jobs: int) -> None:
    """The table (and the peer table) on stdout, the figures, and the files written."""
    from eval.bench.report import format_table, plot_figures

    print(format_table(summary))
    if peer_rows:
        from eval.bench.report import format_peer_table

        print(format_peer_table(rows, peer_rows))
    figs = [] if args.no_plots or not rows else plot_figures(summary, args.out)
    print(f"wrote {args.out / 'results.jsonl'} ({len(rows)}/{n_jobs} rows), "
          f"{args.out / 'summary.json'}" + "".join(f", {p}" for p in figs))


def _exit_code(rows: list[dict[str, Any]]) -> int:
    """1 when a scenario raised an error or failed --check (the first ten named on stderr)."""
    bad = [r for r in rows if r.get("status") == "error" or r.get("check_ok") is False]
    for r in bad[:10]:
        what = r.get("error") or f"check failed: {', '.join(r.get('check_violations', []))}"
        print(f"scenario count={r['count']} index={r['index']} "
              f"seed={r.get('scenario_seed')}: {what}", file=sys.stderr)
    return 1 if bad else 0


def _run_peer(args: argparse.Namespace, jobs: list[Any], rows: list[dict[str, Any]]
              ) -> list[dict[str, Any]]:
    """The same scenarios with OMPL BIT* (after vvplan's rows, in this process, one by one)."""
    from eval.bench.peer_ompl import plan_ompl
    from eval.bench.runner import _job_scenario

    budget_s = (args.budget_ms if args.budget_ms is not None else 300.0) / 1000.0
    out: list[dict[str, Any]] = []
    with (args.out / "peer_ompl.jsonl").open("w", encoding="utf-8") as fh:
        for job, row in zip(jobs, rows, strict=False):
            scenario, scen_seed = _job_scenario(job)
            peer = plan_ompl(scenario, budget_s=budget_s, seed=args.seed)
            peer.update(count=job.count, index=job.index, scenario_seed=scen_seed,
                        scenario_file=job.scenario_path, budget_ms=1000.0 * budget_s,
                        vvplan_status=row.get("status"))
            fh.write(json.dumps(peer) + "\n")
            fh.flush()
            out.append(peer)
    return out


def _run_ablation(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from eval.bench.ablation import (
        ablation_scenes,
        ablation_variants,
        format_ablation,
        make_ablation_jobs,
        run_ablation,
        summarize_ablation,
    )
    from eval.bench.runner import environment_info
    from eval.formats.manifest import (
        build_manifest,
        finish_manifest,
        prepare_run_dir,
        write_json_atomic,
    )

    counts = args.counts if args.counts is not None else ABLATE_COUNTS
    n = args.scenarios if args.scenarios is not None else ABLATE_SCENARIOS
    fam = args.family_seeds if args.family_seeds is not None else ABLATE_FAMILY_SEEDS
    scenes = ablation_scenes(counts, n, fam, seed=args.seed, robotx=not args.no_robotx)
    variants = ablation_variants()
    jobs = make_ablation_jobs(scenes, variants, cap_s=args.cap_s)
    prepare_run_dir(args.out, ABLATE_OUTPUTS, force=args.force)  # before any work
    env = environment_info()
    manifest = build_manifest(
        command=sys.argv,
        params={"counts": list(counts), "scenarios_per_count": n, "family_seeds": fam,
                "cap_s": args.cap_s, "variants": {k: v.to_json() for k, v in variants}},
        inputs=sorted({s.path for s in scenes if s.path}), outputs=ABLATE_OUTPUTS)
    write_json_atomic(args.out / "manifest.json", manifest)
    rows: list[dict[str, Any]] = []
    bar = tqdm(total=len(jobs), desc="ablate", unit="plan", disable=not sys.stderr.isatty(),
               file=sys.stderr, dynamic_ncols=True)
    path = args.out / "ablation.jsonl"
    interrupted = False
    try:
        with path.open("w", encoding="utf-8") as fh:
            for job, row in zip(jobs, run_ablation(jobs, workers=args.workers), strict=False):
                row.update(options=job.options.to_json(), git_sha=env["git_sha"])
                fh.write(json.dumps(row) + "\n")
                fh.flush()
                rows.append(row)
                bar.update(1)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
    write_json_atomic(args.out / "manifest.json", finish_manifest(
        manifest, status="interrupted" if interrupted else "ok"))
    summary = summarize_ablation(rows)
    config = {"counts": list(counts), "scenarios_per_count": n, "family_seeds": fam,
              "robotx": not args.no_robotx, "seed": args.seed, "cap_s": args.cap_s,
              "workers": args.workers, "variants": {k: v.to_json() for k, v in variants},
              "argv": sys.argv}
    atomic_write_text(
        args.out / "ablation_summary.json",
        json.dumps({"config": config, "environment": env, "complete": not interrupted,
                    "rows": len(rows), "jobs": len(jobs), "summary": summary}, indent=2) + "\n")
    table = format_ablation(summary)
    atomic_write_text(args.out / "ablation.md", table + "\n")
    print(table)
    print(f"wrote {path} ({len(rows)}/{len(jobs)} plans), {args.out / 'ablation_summary.json'}, "
          f"{args.out / 'ablation.md'}")
    if interrupted:
        raise KeyboardInterrupt
    bad = [r for r in rows if r.get("status") == "error"
           or (r.get("found") and not r.get("check_ok"))]
    for r in bad[:10]:
        what = r.get("error") or f"check failed: {', '.join(r.get('check_violations', []))}"
        print(f"{r['set']} / {r['scene']} / {r['variant']}: {what}", file=sys.stderr)
    return 1 if bad else 0
