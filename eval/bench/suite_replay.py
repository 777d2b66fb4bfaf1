"""Replay throughput and memory benchmark (issue 5 targets: >= 50x real time, flat peak RSS).

For each log: open it, build the PoseTrack (fix + imu) and the static TF tree, then decode every
lidar scan and transform its points into the world frame (world_from_vessel(stamp) @
base_link_from_lidar). Each log is measured in its own child process so that peak RSS
(resource.getrusage ru_maxrss) belongs to that log alone; the wall time is the median of
--repeat runs inside the child.

    .venv/bin/python scripts/bench_replay.py data/logs/robotx2018_dock.mcap data/logs/robotx2018_field.mcap
    .venv/bin/python scripts/bench_replay.py --synth-minutes 1 10 --points 2000   # streaming check
    ... --jsonl bench/replay.jsonl   # append one JSON row per log (git SHA, versions, machine)
    vvplan bench --suite replay -- data/logs/robotx2018_dock.mcap   # the same, through vvplan

Synthetic logs (--synth-minutes) come from the real synthesizer (`vvplan synth`, eval/synth): the
dock scene driven for that many minutes, four 10 Hz lidars with about --points rays a scan, GNSS,
IMU and /tf_static, written as plain MCAP.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from eval.bench.suites import child_process_env


def write_synthetic_log(path: Path, *, minutes: float, rays: int, seed: int = 0) -> Path:
    """The real synthesizer (`vvplan synth`, eval/synth) on the dock scene for `minutes` of log:
    four 10 Hz lidars whose scan pattern has about `rays` rays (16 beams; the azimuth step set
    to match), GNSS and IMU, streamed to a plain MCAP."""
    from dataclasses import replace

    from eval.synth.generate import synthesize
    from eval.synth.suites import get_suite

    base = get_suite("vvplan").pattern
    az_step = base.n_beams * base.hfov_deg / max(1, rays)
    synthesize("robotx2018-dock", path, fmt="mcap", seed=seed, duration_s=minutes * 60.0,
               pattern=replace(base, az_step_deg=az_step))
    return path


def measure(log: Path, *, repeat: int) -> dict[str, Any]:
    """One child-process measurement (see module docstring)."""
    import warnings

    from eval.job import open_job
    from eval.tasks import task_file_for

    warnings.simplefilter("ignore")
    task = task_file_for(log)
    walls, cpus, pose_s, scan_s = [], [], [], []
    n_scans = n_points = n_invalid = n_pose_msgs = 0
    duration_s = 0.0
    for _ in range(repeat):
        n_scans = n_points = n_invalid = 0
        t_start = time.perf_counter()
        c_start = time.process_time()
        # the seam: reader, topics (task file, else by message type), tree, vessel frame, track
        with open_job(log, tasks_path=task, tasks_required=False) as job:
            duration_s = (job.end_ns - job.start_ns) / 1e9
            have = job.reader.topics()
            n_pose_msgs = sum(have[t].count for t in job.topics.pose_topics() if t in have)
            t_pose = time.perf_counter()
            for posed in job.posed_scans():
                n_scans += 1
                if posed.world_from_vessel is None:
                    n_invalid += 1
                    continue
                m = posed.world_from_vessel @ job.vessel_from_scan(posed.scan)
                xyz = posed.scan.points[:, :3].astype(np.float64) @ m[:3, :3].T + m[:3, 3]
                n_points += xyz.shape[0]
        t_end = time.perf_counter()
        cpus.append(time.process_time() - c_start)
        walls.append(t_end - t_start)
        pose_s.append(t_pose - t_start)
        scan_s.append(t_end - t_pose)
    wall = statistics.median(walls)
    peak_rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return {
        "log": str(log),
        "size_mb": round(log.stat().st_size / 2**20, 2) if log.is_file() else None,
        "duration_s": round(duration_s, 3),
        "repeat": repeat,
        "wall_s_median": round(wall, 4),
        "wall_s_all": [round(x, 4) for x in walls],
        "pose_track_s": round(statistics.median(pose_s), 4),
        "scans_s": round(statistics.median(scan_s), 4),
        "x_real_time": round(duration_s / wall, 1) if wall > 0 else None,
        "cpu_s_median": round(statistics.median(cpus), 4),
        "x_real_time_cpu": round(duration_s / statistics.median(cpus), 1)
        if statistics.median(cpus) > 0
        else None,
        "messages": n_scans + n_pose_msgs,
        "messages_per_s": round((n_scans + n_pose_msgs) / wall, 1),
        "scans": n_scans,
        "scans_without_pose": n_invalid,
        "points_per_s": round(n_points / wall, 1),
        "peak_rss_mb": round(peak_rss_mb, 1),
    }


def _provenance() -> dict[str, Any]:
    """The run manifests' provenance (eval.formats.manifest.provenance) plus the time of this run."""
    from eval.formats.manifest import git_sha_text, provenance, utc_now_iso

    prov = provenance()
    return {"git_sha": git_sha_text(prov["git"]), **prov, "time_utc": utc_now_iso()}


def _parser(prog: str | None) -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    ap.add_argument("logs", nargs="*", type=Path, help="logs to replay (any format open_log reads)")
    ap.add_argument(
        "--synth-minutes",
        type=float,
        nargs="*",
        default=[],
        help="also benchmark synthetic logs of these lengths",
    )
    ap.add_argument(
        "--points", type=int, default=1500,
        help="rays per synthetic scan (default 1500; returns are fewer: water rays give none)"
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--repeat", type=int, default=3, help="runs per log; the median wall time is reported"
    )
    ap.add_argument("--jsonl", type=Path, help="append one JSON row per log to this file")
    ap.add_argument(
        "--workdir", type=Path, help="where synthetic logs go (default: a temp dir, deleted)"
    )
    ap.add_argument("--child", type=Path, help=argparse.SUPPRESS)
    ap.add_argument("--synth-child", nargs=2, metavar=("PATH", "MINUTES"), help=argparse.SUPPRESS)
    return ap


def _synthetic_logs(args: argparse.Namespace, workdir: Path) -> list[Path]:
    """The --synth-minutes logs in workdir (written unless they exist already)."""
    logs = []
    for minutes in args.synth_minutes:
        workdir.mkdir(parents=True, exist_ok=True)
        p = workdir / f"synthetic_{minutes:g}min_{args.points}pts.mcap"
        if not p.exists():
            t = time.perf_counter()
            # in a child process of its own: Linux carries a process's peak RSS over into the
            # children it starts, so the parent stays small for the measurements below
            subprocess.run([sys.executable, "-m", __name__, "--synth-child", str(p), str(minutes),
                            "--points", str(args.points), "--seed", str(args.seed)], check=True,
                           env=child_process_env())
            print(
                f"wrote {p} ({p.stat().st_size / 2**20:.1f} MiB) in {time.perf_counter() - t:.1f} s",
                file=sys.stderr,
            )
        logs.append(p)
    return logs


def main(argv: list[str] | None = None, prog: str | None = None) -> int:
    ap = _parser(prog)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(measure(args.child, repeat=args.repeat)))
        return 0
    if args.synth_child:
        write_synthetic_log(Path(args.synth_child[0]), minutes=float(args.synth_child[1]),
                            rays=args.points, seed=args.seed)
        return 0
    if not args.logs and not args.synth_minutes:
        ap.error("give LOG paths and/or --synth-minutes")
    tmp = None
    workdir = args.workdir
    if args.synth_minutes and workdir is None:
        tmp = tempfile.TemporaryDirectory(prefix="bench_replay_")
        workdir = Path(tmp.name)
    logs = list(args.logs)
    if args.synth_minutes:
        assert workdir is not None
        logs += _synthetic_logs(args, workdir)
    prov = _provenance()
    rows = []
    for log in logs:
        out = subprocess.run(
            [sys.executable, "-m", __name__, "--child", str(log), "--repeat", str(args.repeat)],
            capture_output=True,
            text=True,
            check=False,
            env=child_process_env(),
        )
        if out.returncode != 0:
            print(f"{log}: benchmark failed:\n{out.stderr.strip()}", file=sys.stderr)
            return 2
        row = json.loads(out.stdout.strip().splitlines()[-1])
        rows.append(row)
        print(
            f"{row['log']}: {row['duration_s']:.1f} s of log in {row['wall_s_median']:.3f} s "
            f"(median of {row['repeat']}) = {row['x_real_time']}x real time "
            f"(CPU {row['cpu_s_median']:.3f} s = {row['x_real_time_cpu']}x); "
            f"{row['messages_per_s']:.0f} msg/s, {row['points_per_s'] / 1e6:.2f} Mpts/s; "
            f"pose track {row['pose_track_s']:.3f} s, scans {row['scans_s']:.3f} s; "
            f"peak RSS {row['peak_rss_mb']:.0f} MB"
        )
        if args.jsonl:
            args.jsonl.parent.mkdir(parents=True, exist_ok=True)
            with args.jsonl.open("a") as f:
                f.write(
                    json.dumps(
                        {**prov, "bench": "replay", "seed": args.seed, "points": args.points, **row}
                    )
                    + "\n"
                )
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
