"""`vvplan demo` (what `make demo` runs): replay the two shipped RobotX 2018 logs, plan the
docking request and the 9-leg obstacle-field lawn-mower, check every plan, compare to the
shipped baseline and print the figures next to the paper's.

Outputs: runs/demo/<log stem>/{plans/, metrics.json, manifest.json, recording.rrd} (one
recording per log), runs/demo/{metrics.json, manifest.json, compare.json}.
`--update-baseline` rewrites data/baseline/ from this run, only from a clean checkout (its README
names the commit that reproduces it) and only when every check passes and every plan is optimal
(finished within its budget, so the baseline does not depend on machine speed); nothing else
ever writes there.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from eval.commands._common import add_force_argument

HELP = "replay the shipped RobotX 2018 logs, plan, check, compare to the baseline, print the paper's figures"

REPO = Path(__file__).resolve().parents[2]
LOG_STEMS = ("robotx2018_dock", "robotx2018_field")
# The paper's figures (§5.1, i7-8650U, single thread): log stem -> (what, seconds).
PAPER_FIGURES: dict[str, tuple[str, float]] = {
    "robotx2018_dock": ("docking plan", 0.114),
    "robotx2018_field": ("obstacle field, 9 plans in total", 0.451),
}
TRUTH_MARGIN_M = 0.3  # truth check: d_min - 0.3 m (= 1.2 m) of perception error allowance


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out", metavar="DIR", default="runs/demo", help="output directory (default runs/demo)"
    )
    parser.add_argument(
        "--logs-dir",
        metavar="DIR",
        default=str(REPO / "data" / "logs"),
        help="where the shipped logs are (default data/logs)",
    )
    parser.add_argument(
        "--baseline",
        metavar="DIR",
        default=str(REPO / "data" / "baseline"),
        help="baseline run to compare with (default data/baseline)",
    )
    parser.add_argument(
        "--update-baseline",
        action="store_true",
        help="rewrite the baseline from this run (refused unless every check passes)",
    )
    parser.add_argument(
        "--budget-ms",
        type=float,
        default=None,
        metavar="MS",
        help="planning budget per plan in ms (default: the task files' budget_ms); 0 = no "
        "budget (run to completion)",
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=1,
        metavar="N",
        help="logs replayed in parallel (default 1: cleaner planner timings)",
    )
    parser.add_argument("--no-recording", action="store_true", help="skip the rerun recordings")
    add_force_argument(parser)
    parser.add_argument(
        "--variant",
        choices=("default", "paper"),
        default="default",
        help="planner variant (default: ours; paper: the paper's algorithm as written — the "
        "baseline comparison is then shown but does not fail the demo)",
    )


def _ms(v: Any) -> str:
    return "-" if v is None else f"{1e3 * float(v):.1f} ms"


def _clearance(value: float | None, check: dict[str, Any] | None) -> str:
    text = "no path to certify" if value is None else f"min clearance {value:.2f} m"
    if check is not None and not check["ok"]:
        text += f", violations: {', '.join(check['rules'])}"
    return text


def demo_checks(outcomes: list[Any]) -> list[tuple[str, bool, str]]:
    """(what, passed, detail) for every demo requirement: each plan found and passing the plan
    check (d_min, perceived map) and the truth check (d_min - 0.3 m, true obstacles); the docking
    plan passes between the gate buoys and enters the bay."""
    import json

    from eval.formats.truth import load_truth, truth_file_for
    from eval.judges.metrics import docking_report

    rows: list[tuple[str, bool, str]] = []
    for o in outcomes:
        stem = Path(o.out_dir).name
        if o.error:
            rows.append((f"{stem}: replay", False, o.error))
            continue
        for name, m in o.plans.items():
            found = bool(m.get("n_poses"))
            rows.append(
                (
                    f"{stem}/{name}: path found",
                    found,
                    f"status {m['status']}" + ("" if found else ", no path"),
                )
            )
            c, t = m.get("check"), m.get("truth_check")
            rows.append(
                (
                    f"{stem}/{name}: check vs perceived map (d_min)",
                    bool(c and c["ok"]),
                    _clearance(m.get("min_clearance_perceived_m"), c),
                )
            )
            if t is not None:
                rows.append(
                    (
                        f"{stem}/{name}: check vs TRUE obstacles ({m['truth_clearance_required_m']:.1f} m)",
                        bool(t["ok"]),
                        _clearance(m.get("min_clearance_true_m"), t),
                    )
                )
        tp = truth_file_for(o.log)
        dock_plan = Path(o.out_dir) / "plans" / "dock.json"
        if tp is not None and dock_plan.exists():
            truth = load_truth(tp)
            gates = [ob.polygon for ob in truth.obstacles if ob.id.startswith("gate")]
            docks = [ob.polygon for ob in truth.obstacles if ob.kind == "dock"]
            plan = json.loads(dock_plan.read_text())
            bay_w = float((truth.extra.get("scene_extra") or {}).get("bay_width_m", 3.2))
            rep = docking_report(
                plan["poses"],
                goal=plan["goal"],
                gate_polygons=gates,
                dock_polygon=docks[0] if docks else None,
                bay_width_m=bay_w,
            )
            if rep["through_gate"] is not None:
                rows.append(
                    (
                        f"{stem}/dock: passes between the gate buoys",
                        bool(rep["through_gate"]),
                        ""
                        if rep["gate_offset_m"] is None
                        else f"{rep['gate_offset_m']:.2f} m from the gate centre",
                    )
                )
            if rep["enters_bay"] is not None:
                rows.append(
                    (
                        f"{stem}/dock: enters the bay ({bay_w:.1f} m wide)",
                        bool(rep["enters_bay"]),
                        ""
                        if rep["bay_offset_m"] is None
                        else f"{rep['bay_offset_m']:+.2f} m from the bay centreline",
                    )
                )
    return rows


def paper_table(outcomes: list[Any]) -> str:
    lines = [
        "",
        "Planning time next to the paper (paper: i7-8650U, one thread; here: this machine, see manifest.json)",
        f"  {'':<36} {'this run: total':>16} {'first path':>12} {'status':>12}   paper",
    ]
    for o in outcomes:
        stem = Path(o.out_dir).name
        what, paper_s = PAPER_FIGURES.get(stem, (stem, None))
        for _name, m in o.plans.items():
            legs = m.get("legs") or 1
            label = what if stem in PAPER_FIGURES else f"{stem} ({legs} plans)"
            lines.append(
                f"  {label:<36} {_ms(m.get('total_s')):>16} {_ms(m.get('first_path_s')):>12} "
                f"{str(m.get('status')):>12}   {_ms(paper_s)}"
            )
    return "\n".join(lines)


def _update_baseline(out: Path, baseline: Path, outcomes: list[Any]) -> None:
    import shutil

    from eval.formats.manifest import git_info, utc_now_iso

    tmp = baseline.with_name(baseline.name + ".new")
    if tmp.exists():
        shutil.rmtree(tmp)
    for o in outcomes:
        stem = Path(o.out_dir).name
        (tmp / stem / "plans").mkdir(parents=True)
        for p in sorted((Path(o.out_dir) / "plans").glob("*.json")):
            shutil.copy2(p, tmp / stem / "plans" / p.name)
        shutil.copy2(Path(o.out_dir) / "metrics.json", tmp / stem / "metrics.json")
    g = git_info()
    (tmp / "README.md").write_text(
        "# Baseline plans of `vvplan demo`\n\n"
        "Written by `vvplan demo --update-baseline` (never by hand, never silently). "
        "`vvplan demo` and tests/test_demo.py compare each new demo run against these plans "
        "with `vvplan compare` (cost, discrete Fréchet path deviation, status; time only warns).\n\n"
        f"- generated: {utc_now_iso()}\n- git: {g['sha']}{' (with local changes)' if g['dirty'] else ''}\n"
        f"- command: `{' '.join(sys.argv) if sys.argv else 'vvplan demo --update-baseline'}`\n"
        "- layout: <log stem>/plans/<request>.json (plan format + request + obstacles used), "
        "<log stem>/metrics.json\n"
    )
    if baseline.exists():
        shutil.rmtree(baseline)
    tmp.rename(baseline)


def run(args: argparse.Namespace) -> int:
    from eval.commands._common import budget_ms
    from eval.pipeline import ReplayConfig
    from eval.runs import replay_logs, summary_table

    budget_ms(args.budget_ms)  # 0 = no budget, as in every command
    logs = _shipped_logs(Path(args.logs_dir))
    out = Path(args.out)
    config = ReplayConfig(
        out_dir=out,
        budget_ms=args.budget_ms,
        record=not args.no_recording,
        truth_margin_m=TRUTH_MARGIN_M,
        command=tuple(sys.argv),
        variant=args.variant,
        force=args.force,
    )
    _check_update_baseline(args)
    print(f"vvplan demo: replaying {', '.join(p.name for p in logs)} -> {out}/", flush=True)
    outcomes = replay_logs(logs, config, workers=args.workers)
    print(summary_table(outcomes))
    print(paper_table(outcomes))
    checks_ok = _print_demo_checks(outcomes)
    rc = 0 if checks_ok else 1
    baseline = Path(args.baseline)
    if args.update_baseline:
        if not _update_baseline_if_sound(out, baseline, outcomes, checks_ok):
            return 1
    elif baseline.is_dir():
        rc = _compare_with_baseline(args, baseline, out, rc)
    else:
        print(f"\nno baseline at {baseline}/; create it with `vvplan demo --update-baseline`")
    if not args.no_recording:
        recs = " ".join(str(Path(o.out_dir) / "recording.rrd") for o in outcomes)
        print(f"\nOpen the recordings (one per log) with:\n  rerun {recs}")
    return rc


def _shipped_logs(logs_dir: Path) -> list[Path]:
    """The shipped logs; a missing one is bad input naming the command that regenerates it."""
    from eval.errors import InputError

    logs = [logs_dir / f"{s}.mcap" for s in LOG_STEMS]
    for p in logs:
        if not p.exists():
            scene = p.stem.replace("_", "-")
            raise InputError(
                f"shipped log missing; regenerate it with `vvplan synth {scene} -o {p}`",
                path=str(p),
            )
    return logs


def _check_update_baseline(args: argparse.Namespace) -> None:
    """--update-baseline needs the default variant and a committed source tree."""
    from eval.errors import InputError

    if args.update_baseline and args.variant != "default":
        raise InputError("the baseline holds the default variant's plans; drop --variant")
    if args.update_baseline:
        from eval.formats.manifest import git_info

        if git_info()["dirty"]:
            raise InputError(
                "the source tree has uncommitted changes, so no commit would reproduce the new "
                "baseline; commit them first (the baseline's README names the commit)"
            )


def _print_demo_checks(outcomes: list[Any]) -> bool:
    """Print the demo checks; True when all passed."""
    rows = demo_checks(outcomes)
    print("\nDemo checks")
    for what, ok, detail in rows:
        print(f"  [{'ok' if ok else 'FAIL'}] {what}" + (f" — {detail}" if detail else ""))
    return all(ok for _, ok, _ in rows)


def _update_baseline_if_sound(out: Path, baseline: Path, outcomes: list[Any],
                              checks_ok: bool) -> bool:
    """Replace the baseline with this run's plans, unless a demo check failed or a plan did not
    finish within the budget (the baseline would then depend on machine speed)."""
    if not checks_ok:
        print(
            f"\nbaseline NOT updated: some demo checks failed (see above); {baseline} unchanged"
        )
        return False
    partial = [
        f"{Path(o.out_dir).name}/{n}"
        for o in outcomes
        for n, m in o.plans.items()
        if m.get("status") != "optimal"
    ]
    if partial:
        print(
            f"\nbaseline NOT updated: {', '.join(partial)} did not finish within the budget "
            "(status not optimal), so the baseline would depend on machine speed; "
            f"rerun with a larger --budget-ms (0 = to completion); {baseline} unchanged"
        )
        return False
    _update_baseline(out, baseline, outcomes)
    print(f"\nbaseline updated: {baseline}/ (review and commit it)")
    return True


def _compare_with_baseline(args: argparse.Namespace, baseline: Path, out: Path, rc: int) -> int:
    """`vvplan compare BASELINE OUT` into compare.json and a table; the exit code `rc` becomes 1
    on a difference for the default variant (other variants are expected to differ)."""
    from eval.formats.manifest import write_json_atomic
    from eval.judges.compare import compare_runs, format_table

    report = compare_runs(baseline, out)
    write_json_atomic(out / "compare.json", report.to_json())
    print(f"\nCompared with the baseline {baseline}/ (vvplan compare {baseline} {out}):")
    print(format_table(report))
    if not report.ok and args.variant == "default":
        return 1
    if args.variant != "default":
        print(f"(variant {args.variant}: differences from the default's baseline are expected "
              "and do not fail the demo)")
    return rc
