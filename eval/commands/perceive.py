"""`vvplan perceive LOG [--tasks T] [--at SECONDS] -o obstacles.geojson`: the perceived map."""

from __future__ import annotations

import argparse
from typing import Any, NamedTuple

HELP = "replay a log's lidar scans into obstacle polygons (clustered, Douglas-Peucker simplified) as GeoJSON"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("log", help="ROS1 .bag, ROS2 bag directory, .db3 or .mcap")
    parser.add_argument(
        "--tasks",
        help="task file (default: <log stem>.tasks.json beside the log; without one, topics "
        "and frames are chosen from message types and /tf_static)",
    )
    parser.add_argument(
        "--at",
        type=float,
        metavar="SECONDS",
        help="map from the scans up to this many seconds after the log's first message "
        "(default: the end of the log)",
    )
    parser.add_argument(
        "-o", "--output", required=True,
        help="GeoJSON FeatureCollection to write (local ENU metres); '-' for stdout",
    )
    parser.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override a perception parameter, e.g. --param cell_size_m=0.15 (repeatable; "
        "names and defaults: perception/params.py)",
    )
    parser.add_argument("--raw", action="store_true", help="write the unsimplified outlines")
    parser.add_argument(
        "--eval",
        action="store_true",
        help="score the map against the truth file (<log stem>.truth.json or --truth): recall, "
        "precision, centroid error, containment; exit 1 on a violation",
    )
    parser.add_argument("--truth", help="truth file for --eval")
    parser.add_argument("-q", "--quiet", action="store_true", help="no summary on stderr")


def _parse_params(items: list[str], base=None):
    from dataclasses import fields

    from eval.errors import InputError
    from perception import PerceptionParams

    kinds = {f.name: f.type for f in fields(PerceptionParams)}
    values: dict[str, Any] = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or name not in kinds:
            raise InputError(
                f"expected NAME=VALUE with NAME one of {', '.join(sorted(kinds))}",
                field=f"--param {item}",
            )
        default = getattr(PerceptionParams(), name)
        try:
            if isinstance(default, bool):
                if text.lower() not in ("true", "false", "1", "0"):
                    raise ValueError(text)
                values[name] = text.lower() in ("true", "1")
            elif isinstance(default, int):
                values[name] = int(text)
            elif isinstance(default, float):
                values[name] = float(text)
            else:
                values[name] = text
        except ValueError:
            raise InputError(
                f"cannot read {text!r} as a {type(default).__name__}", field=f"--param {name}"
            ) from None
    try:
        if base is not None:
            from dataclasses import replace

            return replace(base, **values)
        return PerceptionParams(**values)
    except ValueError as exc:
        raise InputError(str(exc), field="--param") from None


class _Perceived(NamedTuple):
    """What one perception pass gives the output: its run, the map, the scores, the map time."""

    run: Any                # perception.PerceptionRun
    omap: Any               # the ObstacleMap written
    metrics: Any | None     # eval.judges.perception_eval metrics (--eval), else None
    t_s: float              # the map's time after the log's first message


def run(args: argparse.Namespace) -> int:
    import sys
    import warnings

    from replay.base import LogWarning

    log_path, tasks_path, params, out = _inputs(args)
    with warnings.catch_warnings():
        if args.quiet:
            warnings.simplefilter("ignore", LogWarning)
        if args.eval:
            got = _perceive_and_evaluate(args, log_path, tasks_path, params)
        else:
            got = _perceive(args, log_path, tasks_path, params)
    _write_map(args, out, got, params)
    if not args.quiet:
        _print_summary(args, got)
    if got.metrics is not None:
        bad = got.metrics.violations()
        for v in bad:
            print(f"  violation: {v}", file=sys.stderr)
        return 1 if bad else 0
    return 0


def _inputs(args: argparse.Namespace) -> tuple[Any, Any, Any, Any]:
    """Every check before the log is read: (log path, task file path or None, perception
    params: the task file's declared sensors and d_min, then --param; output path or None for
    stdout)."""
    import math
    from pathlib import Path

    from eval.errors import InputError
    from eval.job import perception_params_for, resolve_tasks_path
    from eval.tasks import load_tasks

    _parse_params(args.param)  # flag errors first
    if args.at is not None and (not math.isfinite(args.at) or args.at < 0):
        raise InputError("must be a number of seconds >= 0", field="--at")
    log_path = Path(args.log)
    if not log_path.exists():
        raise InputError("no such file or directory; check the log path", path=str(log_path))
    tasks_path = resolve_tasks_path(log_path, args.tasks, required=args.eval)
    declared = perception_params_for(load_tasks(tasks_path) if tasks_path is not None else None)
    params = _parse_params(args.param, declared)
    out = None if args.output == "-" else Path(args.output)
    if out is not None and not out.parent.exists():
        raise InputError("output directory does not exist", path=str(out))
    return log_path, tasks_path, params, out


def _perceive_and_evaluate(args: argparse.Namespace, log_path: Any, tasks_path: Any,
                           params: Any) -> _Perceived:
    """--eval: the map at --at (or the end) scored against the truth file."""
    from eval.judges.perception_eval import evaluate_log

    ev = evaluate_log(log_path, tasks_path=tasks_path, truth_path=args.truth,
                      params=params, at_s=args.at)
    omap = ev.run.snapshots[0] if args.at is not None else ev.run.final
    return _Perceived(ev.run, omap, ev.metrics, ev.t_s)


def _perceive(args: argparse.Namespace, log_path: Any, tasks_path: Any,
              params: Any) -> _Perceived:
    """The map at --at (perception stops there) or at the end of the log; a map made before
    the first pose, and the job's warnings (unless -q), on stderr."""
    import sys

    from eval.errors import InputError
    from eval.job import open_job
    from perception import perceive_scans

    with open_job(log_path, tasks_path=tasks_path, tasks_required=False,
                  perception_params=params) as job:
        duration_s = (job.end_ns - job.start_ns) * 1e-9
        if args.at is not None and args.at > duration_s + 1e-9:
            raise InputError(
                f"{args.at} s is after the end of the log ({duration_s:.3f} s)", field="--at"
            )
        snaps = () if args.at is None else (job.start_ns + int(round(args.at * 1e9)),)
        run_ = perceive_scans(job.posed_scans(), vessel_from_sensor=job.vessel_from_scan,
                              params=params, snapshot_ns=snaps,
                              stop_after_last_snapshot=bool(snaps))
        omap = run_.snapshots[0] if snaps else run_.final
        t_s = (omap.stamp_ns - job.start_ns) * 1e-9
        at_ns = snaps[0] if snaps else job.end_ns
        if job.first_posed_log_ns is None or job.first_posed_log_ns > at_ns:
            print(f"vvplan perceive: warning: {job.no_pose_cause(at_ns)}", file=sys.stderr)
        if not args.quiet:
            for w in job.warnings:
                print(f"vvplan perceive: warning: {w}", file=sys.stderr)
    return _Perceived(run_, omap, None, t_s)


def _write_map(args: argparse.Namespace, out: Any, got: _Perceived, params: Any) -> None:
    """The GeoJSON map with the perception params and stats (and the scores with --eval)."""
    import json
    import sys

    from eval.errors import InputError

    doc = got.omap.to_geojson(raw=args.raw)
    doc["perception"] = {"params": params.to_dict(), "stats": got.run.stats.to_dict()}
    if got.metrics is not None:
        doc["evaluation"] = got.metrics.to_dict()
    text = json.dumps(doc, separators=(",", ":"))
    if out is None:
        sys.stdout.write(text + "\n")
    else:
        try:
            out.write_text(text + "\n", encoding="utf-8")
        except OSError as exc:
            raise InputError(f"cannot write the output ({exc.strerror})", path=str(out)) from None


def _print_summary(args: argparse.Namespace, got: _Perceived) -> None:
    """One line on the map and the scans (and one on the scores with --eval) to stderr."""
    import sys

    st, metrics = got.run.stats, got.metrics
    rate = st.log_s / st.perception_s if st.perception_s > 0 else float("inf")
    print(
        f"vvplan perceive: {len(got.omap)} obstacles at t={got.t_s:.2f} s "
        f"from {st.scans_used}/{st.scans} scans ({st.scans_no_pose} without pose), "
        f"perception {rate:.0f}x real time -> {args.output}",
        file=sys.stderr,
    )
    if metrics is not None:
        med = metrics.median_centroid_error_m
        print(
            f"  recall {metrics.recall:.3f} precision {metrics.precision:.3f} "
            f"median centroid error {med if med is None else round(med, 3)} m "
            f"containment {metrics.containment_rate:.3f} vertex reduction "
            f"{100 * metrics.vertex_reduction:.0f}% ({metrics.n_truth_considered} objects considered)",
            file=sys.stderr,
        )
