"""Benchmark summary, text table and figures after the paper's Fig. 10 (mean times vs object count
with quadratic least-squares fits and their r²) and Fig. 11 (worst case).

Statistics per object count (over the rows of that count):
- n, solved (a path was returned), no_solution (no_path / invalid_start / invalid_goal),
  interrupted, capped (interrupted by the benchmark's safety cap, not by the budget), errors;
- first_path_s: over solved rows; optimal_s: over rows that completed with a path (time at which
  the optimal path was found); total_s: over all rows (completion time); no_solution_total_s:
  completion time of the no-solution rows (the paper's "no solution" line);
  each as {n, median, p90, p99, max, mean} in seconds (percentiles: numpy "linear" method);
- objects_added_mean (m̃, over solved rows), nodes_mean, edges_mean;
- profile_mean_s: mean seconds per planner stage (PlanResult.profile), over all rows;
- overshoot_ms of interrupted runs (returned time − budget).

The paper's published numbers (i7-8650U, single thread, 1000 scenarios per count) that we can read
from its text are drawn for comparison: 500 objects — mean first path ≈ 0.25 s ("250 ms average",
approximate), worst first path 1.17 s, worst optimal 6.27 s; fit quality r² = 0.998 (completion,
quadratic), 0.996 (first path), 0.998 (optimal), 0.916 (no solution, linear). The curves of
Fig. 10/11 themselves are not in the text, so no other paper points are drawn.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "PAPER",
    "fit_polynomial",
    "format_table",
    "plot_figures",
    "summarize",
]

NO_SOLUTION_STATUSES = frozenset({"no_path", "smoothing_failed", "invalid_start",
                                  "invalid_goal"})

# Figures read from the paper's §5.2 text (Fig. 10/11 captions and discussion).
PAPER: dict[str, Any] = {
    "cpu": "Intel i7-8650U @ 1.9 GHz, single thread",
    "scenarios_per_count": 1000,
    "mean_first_path_s": {500: 0.25},      # "250 ms average time" (approximate)
    "worst_first_path_s": {500: 1.17},
    "worst_optimal_s": {500: 6.27},
    "r2": {"total_quadratic": 0.998, "first_path_quadratic": 0.996,
           "optimal_quadratic": 0.998, "no_solution_linear": 0.916},
}


def _stats(values: Iterable[float | None]) -> dict[str, float | int | None]:
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=np.float64)
    if v.size == 0:
        return {"n": 0, "median": None, "p90": None, "p99": None, "max": None, "mean": None}
    p50, p90, p99 = np.percentile(v, [50.0, 90.0, 99.0])
    return {"n": int(v.size), "median": float(p50), "p90": float(p90), "p99": float(p99),
            "max": float(v.max()), "mean": float(v.mean())}


def _mean(values: Iterable[Any]) -> float | None:
    v = [float(x) for x in values if x is not None]
    return float(np.mean(v)) if v else None


def _profile_mean(rows: Sequence[dict[str, Any]]) -> dict[str, float]:
    """Mean seconds per planner stage (PlanResult.profile) over the rows that report it."""
    profs = [r["profile"] for r in rows if r.get("profile")]
    keys = sorted({k for p in profs for k in p})
    return {k: float(np.mean([p.get(k, 0.0) for p in profs])) for k in keys}


def fit_polynomial(x: Sequence[float], y: Sequence[float], degree: int) -> dict[str, Any] | None:
    """Least-squares polynomial fit (numpy.polyfit) and its coefficient of determination r².

    Returns None when there are not more points than coefficients (a fit would be exact and its
    r² meaningless).
    """
    xa, ya = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(xa) & np.isfinite(ya)
    xa, ya = xa[ok], ya[ok]
    if xa.size <= degree + 1:
        return None
    coef = np.polyfit(xa, ya, degree)
    pred = np.polyval(coef, xa)
    ss_tot = float(np.sum((ya - ya.mean()) ** 2))
    ss_res = float(np.sum((ya - pred) ** 2))
    r2 = 1.0 - ss_res / ss_tot if ss_tot > 0 else 1.0
    return {"degree": degree, "coefficients": [float(c) for c in coef], "r2": r2}


def summarize(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per-count statistics (see the module docstring) and the Fig. 10 fits."""
    counts = sorted({int(r["count"]) for r in rows})
    per: dict[str, Any] = {}
    for c in counts:
        rs = [r for r in rows if int(r["count"]) == c]
        solved = [r for r in rs if r.get("found")]
        nosol = [r for r in rs if r.get("status") in NO_SOLUTION_STATUSES]
        per[str(c)] = {
            "n": len(rs),
            "solved": len(solved),
            "no_solution": len(nosol),
            "interrupted": sum(r.get("status") == "interrupted" for r in rs),
            "capped": sum(bool(r.get("capped")) for r in rs),
            "errors": sum(r.get("status") == "error" for r in rs),
            "check_failed": sum(r.get("check_ok") is False for r in rs),
            "first_path_s": _stats(r.get("first_path_s") for r in solved),
            "optimal_s": _stats(r.get("optimal_s") for r in solved),
            "total_s": _stats(r.get("total_s") for r in rs),
            "no_solution_total_s": _stats(r.get("total_s") for r in nosol),
            "overshoot_ms": _stats(r.get("overshoot_ms") for r in rs),
            "objects_added_mean": _mean(r.get("objects_added") for r in solved),
            "nodes_mean": _mean(r.get("nodes") for r in solved),
            "edges_mean": _mean(r.get("edges") for r in solved),
            "profile_mean_s": _profile_mean(rs),
        }
    fits: dict[str, Any] = {}
    for key, stat, deg in (("total_quadratic", "total_s", 2),
                           ("first_path_quadratic", "first_path_s", 2),
                           ("optimal_quadratic", "optimal_s", 2),
                           ("no_solution_linear", "no_solution_total_s", 1)):
        xs = [c for c in counts if per[str(c)][stat]["mean"] is not None]
        fits[key] = fit_polynomial(xs, [per[str(c)][stat]["mean"] for c in xs], deg)
    all_over = _stats(r.get("overshoot_ms") for r in rows)
    return {"counts": per, "fits": fits, "overshoot_ms": all_over, "paper": PAPER}


def _ms(v: float | None) -> str:
    return "-" if v is None else f"{1000.0 * v:.1f}"


def format_table(summary: dict[str, Any]) -> str:
    """Plain-text table: per count, n / solved / m̃ and median, p90, p99, max (ms) of the times."""
    head = (f"{'count':>5} {'n':>5} {'solved':>6} {'capped':>6} {'m~':>6} | "
            f"{'first path ms: med':>18} {'p90':>7} {'p99':>7} {'max':>7} | "
            f"{'optimal ms: med':>15} {'p90':>7} {'p99':>7} {'max':>7} | "
            f"{'total ms: med':>13} {'p90':>7} {'p99':>7} {'max':>7}")
    lines = [head, "-" * len(head)]
    for c, s in summary["counts"].items():
        m = s["objects_added_mean"]
        cells = [f"{c:>5} {s['n']:>5} {s['solved']:>6} {s.get('capped', 0):>6} "
                 f"{'-' if m is None else f'{m:.1f}':>6}"]
        for key, w in (("first_path_s", 18), ("optimal_s", 15), ("total_s", 13)):
            st = s[key]
            cells.append(f"{_ms(st['median']):>{w}} {_ms(st['p90']):>7} {_ms(st['p99']):>7} "
                         f"{_ms(st['max']):>7}")
        lines.append(" | ".join(cells))
    ov = summary.get("overshoot_ms") or {}
    if ov.get("n"):
        lines.append(
            f"interrupted runs: {ov['n']}; overshoot (returned - budget) ms: median "
            f"{ov['median']:.2f}, p90 {ov['p90']:.2f}, p99 {ov['p99']:.2f}, max {ov['max']:.2f}"
        )
    return "\n".join(lines)


def plot_figures(summary: dict[str, Any], out_dir: str | Path) -> list[Path]:
    """Write fig10_mean_times.png and fig11_worst_case.png into `out_dir`; return their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    per = summary["counts"]
    counts = [int(c) for c in per]
    paths: list[Path] = []

    def series(stat: str, field: str) -> tuple[list[int], list[float]]:
        xs = [c for c in counts if per[str(c)][stat][field] is not None]
        return xs, [per[str(c)][stat][field] for c in xs]

    xfine = np.linspace(0, max(counts) if counts else 1, 200)
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=120)
    for stat, label, color, key in (
        ("total_s", "completion, all scenarios", "tab:blue", "total_quadratic"),
        ("optimal_s", "optimal path (solution exists)", "tab:orange", "optimal_quadratic"),
        ("first_path_s", "first path (solution exists)", "tab:red", "first_path_quadratic"),
        ("no_solution_total_s", "completion, no solution", "tab:gray", "no_solution_linear"),
    ):
        xs, ys = series(stat, "mean")
        if not xs:
            continue
        fit = summary["fits"].get(key)
        lab = label + (f" (fit r²={fit['r2']:.3f})" if fit else "")
        ax.plot(xs, ys, "o", color=color, label=lab)
        if fit:
            ax.plot(xfine, np.polyval(fit["coefficients"], xfine), "-", color=color, lw=1)
    for c, v in PAPER["mean_first_path_s"].items():
        ax.plot([c], [v], "*", ms=12, color="tab:red", mec="k",
                label=f"paper: mean first path ≈ {v * 1000:.0f} ms at {c}")
    ax.set_xlabel("number of objects")
    ax.set_ylabel("mean time [s]")
    ax.set_title("Mean planning time vs object count (cf. paper Fig. 10)\n"
                 f"paper r²: completion {PAPER['r2']['total_quadratic']}, first "
                 f"{PAPER['r2']['first_path_quadratic']}, optimal "
                 f"{PAPER['r2']['optimal_quadratic']}, no solution "
                 f"{PAPER['r2']['no_solution_linear']} (linear)", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    p = out / "fig10_mean_times.png"
    fig.savefig(p)
    plt.close(fig)
    paths.append(p)

    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=120)
    for stat, label, color in (("optimal_s", "worst time to optimal path", "tab:orange"),
                               ("first_path_s", "worst time to first path", "tab:red"),
                               ("total_s", "worst completion time", "tab:blue")):
        xs, ys = series(stat, "max")
        if xs:
            ax.plot(xs, ys, "o-", color=color, label=label)
    for c, v in PAPER["worst_optimal_s"].items():
        ax.plot([c], [v], "*", ms=12, color="tab:orange", mec="k",
                label=f"paper: worst optimal {v} s at {c}")
    for c, v in PAPER["worst_first_path_s"].items():
        ax.plot([c], [v], "*", ms=12, color="tab:red", mec="k",
                label=f"paper: worst first path {v} s at {c}")
    ax.set_xlabel("number of objects")
    ax.set_ylabel("worst-case time [s]")
    ax.set_yscale("log")
    ax.set_title("Worst-case planning time vs object count (cf. paper Fig. 11)", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    p = out / "fig11_worst_case.png"
    fig.savefig(p)
    plt.close(fig)
    paths.append(p)
    return paths


def format_peer_table(rows: list[dict[str, Any]], peer_rows: list[dict[str, Any]]) -> str:
    """vvplan next to the peer (OMPL BIT*) on the same scenarios: solved, time to the first
    valid path (median / max, ms), final cost (median over the scenarios both solved), share of
    the path length inside d_safe (median), overshoot past the budget (max, ms; vvplan: of its
    interrupted runs), peak RSS (MB)."""
    def med(v: list[float]) -> str:
        return f"{float(np.median(v)):.1f}" if v else "-"

    def mx(v: list[float]) -> str:
        return f"{max(v):.1f}" if v else "-"

    both = [(a, b) for a, b in zip(rows, peer_rows, strict=False)
            if a.get("found") and b.get("found")]
    out = [f"{'planner':<14} {'solved':>9} {'first ms med':>12} {'max':>8} "
           f"{'cost m med':>10} {'in d_safe':>9} {'overshoot ms':>12} {'RSS MB':>7}"]
    for name, rs, side in (("vvplan", rows, 0), ("ompl BIT*", peer_rows, 1)):
        valid = [r for r in rs if r.get("found") and r.get("check_ok", True)]
        first = [1000.0 * r["first_path_s"] for r in valid if r.get("first_path_s") is not None]
        cost = [float(pair[side]["cost"]) for pair in both]
        share = [float(r["d_safe_share"]) for r in valid if r.get("d_safe_share") is not None]
        over = [float(r["overshoot_ms"]) for r in rs if r.get("overshoot_ms") is not None]
        rss = [float(r.get("peak_rss_mb") or r.get("worker_peak_rss_mb") or 0.0) for r in rs]
        out.append(f"{name:<14} {len(valid):>4}/{len(rs):<4} {med(first):>12} {mx(first):>8} "
                   f"{med(cost):>10} {med(share):>9} {mx(over):>12} {mx(rss):>7}")
    return "\n".join(out)

