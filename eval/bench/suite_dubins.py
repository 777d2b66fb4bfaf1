"""Benchmark of planner.dubins: one start -> many goals (shortest_lengths) and sample_batch.

Prints medians over --repeats runs and peak RSS, and appends one JSON line per run of this
script to --out (git SHA, versions, seed, parameters, machine) when given.

    .venv/bin/python scripts/bench_dubins.py --goals 10000 --paths 1000 --step 0.1 --repeats 9
    vvplan bench --suite dubins -- --goals 10000 --paths 1000 --step 0.1 --repeats 9
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
from pathlib import Path

import numpy as np

from eval.bench.suites import median_wall_cpu
from eval.formats.manifest import git_sha_text, provenance
from planner.dubins import sample_batch, shortest_lengths


def main(argv: list[str] | None = None, prog: str | None = None) -> int:
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    ap.add_argument("--goals", type=int, default=10_000, help="goals for one start (default 10000)")
    ap.add_argument("--paths", type=int, default=1_000, help="paths to sample (default 1000)")
    ap.add_argument("--step", type=float, default=0.1, help="sample step, metres (default 0.1)")
    ap.add_argument("--span", type=float, default=100.0, help="goal box half-size, metres")
    ap.add_argument("--turn-radius", type=float, default=2.5, help="metres (default 2.5)")
    ap.add_argument("--repeats", type=int, default=9, help="timed runs, median reported (>= 7)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None, help="append a JSON line here")
    args = ap.parse_args(argv)

    rng = np.random.default_rng(args.seed)
    r = args.turn_radius
    start = np.array([0.0, 0.0, 0.3])
    goals = np.c_[rng.uniform(-args.span, args.span, (args.goals, 2)),
                  rng.uniform(-np.pi, np.pi, args.goals)]
    t_len, c_len = median_wall_cpu(lambda: shortest_lengths(start, goals, turn_radius_m=r), args.repeats)

    starts = np.c_[rng.uniform(-args.span, args.span, (args.paths, 2)),
                   rng.uniform(-np.pi, np.pi, args.paths)]
    ends = starts + np.c_[rng.uniform(-20, 20, (args.paths, 2)), rng.uniform(-3, 3, args.paths)]
    lengths, words, seg = shortest_lengths(starts, ends, turn_radius_m=r)
    n_points = len(sample_batch(starts, words, seg, turn_radius_m=r, step_m=args.step)[0])
    t_smp, c_smp = median_wall_cpu(
        lambda: sample_batch(starts, words, seg, turn_radius_m=r, step_m=args.step), args.repeats)

    peak_rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    prov = provenance()
    row = {
        "bench": "dubins",
        "git_sha": git_sha_text(prov["git"]),
        **prov,
        "seed": args.seed,
        "turn_radius_m": r,
        "repeats": args.repeats,
        "shortest_lengths": {"n": args.goals, "median_s": t_len, "median_cpu_s": c_len,
                             "per_pair_us": 1e6 * t_len / args.goals},
        "sample_batch": {"n_paths": args.paths, "step_m": args.step, "n_points": n_points,
                         "mean_length_m": float(lengths.mean()), "median_s": t_smp,
                         "median_cpu_s": c_smp,
                         "per_point_ns": 1e9 * t_smp / n_points},
        "peak_rss_mb": peak_rss_mb,
    }
    print(f"shortest_lengths: 1 start -> {args.goals} goals: median {1e3 * t_len:.2f} ms "
          f"(cpu {1e3 * c_len:.2f} ms; {row['shortest_lengths']['per_pair_us']:.3f} us/pair, "
          f"{args.repeats} runs)")
    print(f"sample_batch: {args.paths} paths at {args.step} m -> {n_points} poses: median "
          f"{1e3 * t_smp:.2f} ms (cpu {1e3 * c_smp:.2f} ms; "
          f"{row['sample_batch']['per_point_ns']:.1f} ns/pose)")
    print(f"peak RSS {peak_rss_mb:.1f} MB")
    if args.out is not None:
        with args.out.open("a", encoding="utf-8") as fh:
            fh.write(json.dumps(row, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
