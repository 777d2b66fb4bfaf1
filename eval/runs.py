"""Many logs: each log gets DIR/<log stem>/ (one log: DIR itself) and they run through the one
executor (eval.executor: in this process, local worker processes or Ray); DIR/metrics.json and
DIR/manifest.json summarise the run; `summary_table` and `exit_code` report it.

Every output folder is checked before any work starts; a per-log run then only replaces what
that check allowed (eval.formats.manifest.check_run_dir). Ctrl-C: the workers finalise their run
folders, the logs not started are not started, and the top-level manifest says
"interrupted".
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from eval.errors import InputError
from eval.formats.manifest import (
    build_manifest,
    check_run_dir,
    finish_manifest,
    prepare_run_dir,
    write_json_atomic,
)
from eval.pipeline import (
    TOP_OUTPUTS,
    Components,
    LogOutcome,
    ReplayConfig,
    planned_outputs,
    replay_log,
)
from eval.progress import progress_bar


def _run_one(log_path: str, config: ReplayConfig, components: Components) -> LogOutcome:
    """Worker entry: replay one log; bad input and crashes become a failed LogOutcome."""
    from eval.errors import warning_channel
    from replay.errors import LogError

    try:
        # one concise line per warning, also in worker processes (no CLI around them)
        with warning_channel(f"vvplan replay: {Path(log_path).name}"):
            return replay_log(log_path, config, components=components)
    except (InputError, LogError) as exc:
        return LogOutcome(
            log=log_path,
            out_dir=str(config.out_dir),
            status="failed",
            error=str(exc),
            error_kind="input",
        )
    except KeyboardInterrupt:
        return LogOutcome(log=log_path, out_dir=str(config.out_dir), status="interrupted")
    except Exception as exc:  # a crash in one log must not lose the others
        return LogOutcome(
            log=log_path,
            out_dir=str(config.out_dir),
            status="failed",
            error=f"{type(exc).__name__}: {exc}",
            error_kind="crash",
        )


def _planned_for(log_path: str | Path, config: ReplayConfig) -> list[str]:
    """planned_outputs of a log, or the fixed files only when its task file cannot be read
    (replay_log then reports that error for the log)."""
    from eval.tasks import load_tasks, task_file_for
    from replay.errors import LogError

    try:
        tasks_path = config.tasks_path or task_file_for(Path(log_path))
        if tasks_path is None or not Path(tasks_path).exists():
            raise InputError("no task file")
        return planned_outputs(load_tasks(tasks_path), config)
    except (InputError, LogError, OSError):
        return planned_outputs(_NoRequests(), config)


class _NoRequests:
    requests: tuple[Any, ...] = ()


def log_out_dirs(log_paths: Sequence[str | Path], out_dir: Path) -> list[Path]:
    """DIR itself for one log; DIR/<log stem>/ each for many (stems must be unique)."""
    paths = [Path(p) for p in log_paths]
    if len(paths) == 1:
        return [out_dir]
    stems = [_stem(p) for p in paths]
    dup = sorted({s for s in stems if stems.count(s) > 1})
    if dup:
        raise InputError(
            f"several logs share the name {dup[0]!r}; their run directories would collide"
        )
    return [out_dir / s for s in stems]


def _stem(p: Path) -> str:
    name = p.name
    for suf in (".mcap", ".bag", ".db3"):
        if name.endswith(suf):
            return name[: -len(suf)]
    return name


def replay_logs(
    log_paths: Sequence[str | Path],
    config: ReplayConfig,
    *,
    workers: int = 1,
    executor: str = "local",
    address: str | None = None,
    components: Components | None = None,
) -> list[LogOutcome]:
    """Replay several logs (one run directory each), in parallel; returns outcomes in input
    order. A single log runs in-process and re-raises bad input."""
    components = components or Components()
    if workers < 1:
        raise InputError(f"--workers must be >= 1, got {workers}")
    if executor not in ("local", "ray"):
        raise InputError(f"--executor must be local or ray, got {executor!r}")
    outs = log_out_dirs(log_paths, Path(config.out_dir))
    top = Path(config.out_dir)
    _prepare_out_dirs(log_paths, config, outs)
    configs = [replace(config, out_dir=o, force=True) for o in outs]
    if len(outs) == 1 and executor == "local":
        return [replay_log(log_paths[0], configs[0], components=components)]
    manifest = build_manifest(
        command=config.command or sys.argv,
        params={
            "workers": workers,
            "executor": executor,
            "address": address,
            "budget_ms": config.budget_ms,
            "record": config.record,
            "replan_hz": config.replan_hz,
        },
        inputs=[Path(p) for p in log_paths],
        outputs=TOP_OUTPUTS,
    )
    write_json_atomic(top / "manifest.json", manifest)
    results: dict[int, LogOutcome] = {}
    status = "failed"
    bar = progress_bar(total=len(outs), desc="logs", unit="log", enabled=config.progress)
    inner = (
        [replace(c, progress=False) for c in configs]
        if workers > 1 or executor == "ray"
        else configs
    )
    try:
        with bar:
            _execute(log_paths, inner, workers=workers, executor=executor, address=address,
                     components=components, results=results, bar=bar)
        if any(o.status == "interrupted" for o in results.values()):
            raise KeyboardInterrupt  # a worker saw Ctrl-C: the run is interrupted, not ok
        status = "ok"
    except KeyboardInterrupt:
        status = "interrupted"
        raise
    finally:
        _write_run_summary(top, manifest, status, [results[i] for i in sorted(results)])
    return [results[i] for i in range(len(outs))]


def _prepare_out_dirs(log_paths: Sequence[str | Path], config: ReplayConfig,
                      outs: Sequence[Path]) -> None:
    """Output folders are checked (and earlier vvplan outputs removed) before any work starts;
    the per-log runs then only replace what this check allowed."""
    top = Path(config.out_dir)
    planned = [_planned_for(p, config) for p in log_paths]
    if len(outs) == 1:
        prepare_run_dir(top, planned[0], force=config.force)
        return
    nested = [f"{o.name}/{f}" for o, files in zip(outs, planned, strict=True) for f in files]
    for o in outs:  # a per-log folder that is a file, or the baseline, is refused too
        check_run_dir(o, [], force=True)
    prepare_run_dir(top, [*TOP_OUTPUTS, *nested], force=config.force)


def _write_run_summary(top: Path, manifest: dict[str, Any], status: str,
                       ordered: Sequence[LogOutcome]) -> None:
    """DIR/metrics.json (every log's metrics and plans) and the finished DIR/manifest.json."""
    logs = {
        Path(o.out_dir).name: {"log": o.log, "status": o.status, "error": o.error,
                               **o.log_metrics, "plans": o.plans}
        for o in ordered
    }
    write_json_atomic(top / "metrics.json", {"logs": logs})
    write_json_atomic(
        top / "manifest.json",
        finish_manifest(
            manifest,
            status=status,
            logs=[{"log": o.log, "out_dir": o.out_dir, "status": o.status, "error": o.error}
                  for o in ordered],
        ),
    )


def _run_one_item(item: tuple[str, ReplayConfig, Components]) -> LogOutcome:
    return _run_one(*item)


def _execute(log_paths: Sequence[str | Path], configs: Sequence[ReplayConfig], *, workers: int,
             executor: str, address: str | None, components: Components,
             results: dict[int, LogOutcome], bar: Any) -> None:
    """Every log through the one executor (eval.executor); outcomes into `results` by index.
    Workers see Ctrl-C and finalise their run folders (10 s grace); the logs not started are
    not started."""
    from eval.executor import Executor, LocalExecutor, RayExecutor

    ex: Executor = (
        RayExecutor(address, num_cpus=None if address else workers)
        if executor == "ray"
        else LocalExecutor(workers, worker_sigint=True, grace_s=10.0)
    )
    items = [(str(p), c, components) for p, c in zip(log_paths, configs, strict=True)]
    try:
        for r in ex.map(_run_one_item, items):
            results[r.index] = r.value if r.value is not None else LogOutcome(
                log=str(log_paths[r.index]),
                out_dir=str(configs[r.index].out_dir),
                status="failed",
                error=r.error,
                error_kind="crash",
            )
            bar.update(1)
            if results[r.index].status == "interrupted":
                break  # Ctrl-C stops the run
    finally:
        ex.close()


def exit_code(outcomes: Sequence[LogOutcome]) -> int:
    """CLI exit code: 2 bad input in any log, 1 a crash or a failed plan check, 3 a request
    without a path, 130 interrupted, else 0."""
    if any(o.status == "interrupted" for o in outcomes):
        return 130
    if any(o.error_kind == "input" for o in outcomes):
        return 2
    if any(o.status == "failed" or not o.checks_ok for o in outcomes):
        return 1
    if not all(o.all_found for o in outcomes):
        return 3
    return 0


def _ms(v: Any) -> str:
    return "-" if v is None else f"{1e3 * float(v):.1f}"


def _m(v: Any, spec: str = ".2f") -> str:
    return "-" if v is None else format(float(v), spec)


def summary_table(outcomes: Sequence[LogOutcome]) -> str:
    """One row per plan: status, time to first path, total time, cost, clearances, checks."""
    head = (
        f"{'log':<22} {'request':<12} {'status':<12} {'first ms':>9} {'total ms':>9} "
        f"{'cost m':>9} {'clr m':>6} {'true m':>6} {'objs':>5} {'nodes':>6} {'edges':>7} check"
    )
    lines = [head, "-" * len(head)]
    for o in outcomes:
        stem = Path(o.log).name
        if o.error:
            lines.append(f"{stem:<22} {'-':<12} {o.status:<12} error: {o.error}")
            continue
        for name, m in o.plans.items():
            chk = m.get("check")
            tchk = m.get("truth_check")
            verdict = "ok" if chk is None or chk["ok"] else "FAIL(" + ",".join(chk["rules"]) + ")"
            if not m.get("n_poses"):
                verdict = "no path to certify"
            elif tchk is not None:
                verdict += " truth:" + (
                    "ok" if tchk["ok"] else "FAIL(" + ",".join(tchk["rules"]) + ")"
                )
            lines.append(
                f"{stem:<22} {name:<12} {str(m.get('status')):<12} {_ms(m.get('first_path_s')):>9} "
                f"{_ms(m.get('total_s')):>9} {_m(m.get('cost_m')):>9} "
                f"{_m(m.get('min_clearance_perceived_m')):>6} {_m(m.get('min_clearance_true_m')):>6} "
                f"{str(m.get('objects_added', '-')):>5} {str(m.get('nodes', '-')):>6} "
                f"{str(m.get('edges', '-')):>7} {verdict}"
            )
        lm = o.log_metrics
        if lm.get("replay_x_realtime"):
            lines.append(
                f"{'':<22} replay {lm['replay_x_realtime']:.1f}x real time, perception "
                f"{_m(lm.get('perception_x_realtime'), '.1f')}x, {lm.get('scans')} scans, "
                f"{lm.get('duration_s', 0):.1f} s of log"
            )
        for name, r in (lm.get("replans") or {}).items():
            fr = r.get("stability_frechet_m") or {}
            misses = "no budget" if r.get("budget_misses") is None else (
                f"budget misses {r['budget_misses']}/{r['replans']}")
            lines.append(
                f"{'':<22} replan {name}: {r['replans']} replans at {r['rate_hz']:g} Hz "
                f"(t {_m(r.get('first_t_s'), '.1f')}-{_m(r.get('last_t_s'), '.1f')} s), "
                f"{r['paths_found']} with a path, {misses}, stability Fréchet median "
                f"{_m(fr.get('median'))} / max {_m(fr.get('max'))} m, check failures "
                f"{r['check_failures'] + r['truth_check_failures']}, goal "
                + ("not reached" if r.get("reached_goal_t_s") is None
                   else f"reached at {r['reached_goal_t_s']:.1f} s")
            )
    return "\n".join(lines)

