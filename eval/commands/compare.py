"""`vvplan compare BASE_DIR CAND_DIR`: regression comparison of two replay runs."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HELP = "compare the plans of two replay runs (status, cost, path deviation, time); exit 1 on regressions"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "base_dir", metavar="BASE_DIR", help="baseline run directory (e.g. data/baseline)"
    )
    parser.add_argument(
        "cand_dir",
        metavar="CAND_DIR",
        help="candidate run directory (compare.json is written here)",
    )
    parser.add_argument(
        "--cost-rtol",
        type=float,
        default=0.01,
        metavar="R",
        help="relative cost change allowed (default 0.01 = 1%%)",
    )
    parser.add_argument(
        "--max-deviation-m",
        type=float,
        default=0.5,
        metavar="M",
        help="discrete Fréchet distance allowed between the paths, metres (default 0.5)",
    )
    parser.add_argument(
        "--time-ratio",
        type=float,
        default=2.0,
        metavar="X",
        help="warn when candidate planning time exceeds X times the baseline (default 2)",
    )
    parser.add_argument(
        "--fail-on-time", action="store_true", help="make the time ratio a violation, not a warning"
    )
    parser.add_argument(
        "--strict-status",
        action="store_true",
        help="treat optimal <-> interrupted as a violation (default: warning)",
    )
    parser.add_argument(
        "--json", action="store_true", help="print the report as JSON instead of a table"
    )


def _check_compare_json(path: Path) -> None:
    """compare.json is replaced only when vvplan wrote it (a report of ours, or listed in the
    run's manifest); a user's file of that name is never overwritten."""
    import json

    from eval.errors import InputError
    from eval.formats.manifest import owned_outputs

    if not path.exists() and not path.is_symlink():
        return
    if "compare.json" in owned_outputs(path.parent):
        return
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        ours = isinstance(doc, dict) and {"base_dir", "cand_dir", "tolerances"} <= set(doc)
    except (OSError, UnicodeDecodeError, ValueError):
        ours = False
    if not ours:
        raise InputError("exists and was not written by vvplan; move it away", path=str(path))


def run(args: argparse.Namespace) -> int:
    from eval.errors import InputError
    from eval.formats.manifest import dumps_json, write_json_atomic
    from eval.judges.compare import CompareTolerances, compare_runs, format_table

    for name in ("cost_rtol", "max_deviation_m", "time_ratio"):
        v = getattr(args, name)
        if not v >= 0:
            raise InputError(f"--{name.replace('_', '-')} must be >= 0, got {v}")
    tol = CompareTolerances(
        cost_rtol=args.cost_rtol,
        max_deviation_m=args.max_deviation_m,
        time_ratio=args.time_ratio,
        fail_on_time=args.fail_on_time,
        strict_status=args.strict_status,
    )
    _check_compare_json(Path(args.cand_dir) / "compare.json")
    report = compare_runs(args.base_dir, args.cand_dir, tol)
    doc = report.to_json()
    write_json_atomic(f"{args.cand_dir}/compare.json", doc)
    if args.json:
        sys.stdout.write(dumps_json(doc))
    else:
        print(format_table(report))
        print(f"wrote {args.cand_dir}/compare.json")
    return 0 if report.ok else 1
