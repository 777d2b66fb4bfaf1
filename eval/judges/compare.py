"""Regression comparison of two replay runs (`vvplan compare BASE_DIR CAND_DIR`).

Plans are matched by request: every ``plans/<request>.json`` under a run directory is keyed by
its path relative to the run with the ``plans/`` component dropped (``dock`` for a single-log run,
``robotx2018_dock/dock`` for a many-log run), so runs of both layouts compare.

Per matched request:
- status change: a path found in one run and not in the other is a violation; optimal <->
  interrupted (a timing effect on a loaded machine) is only a warning unless `strict_status`;
- cost delta: |cost_cand - cost_base| / cost_base > `cost_rtol` is a violation;
- path deviation: discrete Fréchet distance (Eiter & Mannila 1994) between the two pose
  polylines, both resampled at equal arc-length steps of at most `resample_step_m` (so the
  discrete value is within one step of the continuous Fréchet distance), computed by a dynamic
  programme vectorised along anti-diagonals (O(n·m) time, O(n+m) memory); the symmetric Hausdorff
  distance of the resampled points (cKDTree) is reported too. Fréchet > `max_deviation_m` is a
  violation;
- time ratio: total planning time cand / base > `time_ratio` is a warning (a violation only with
  `fail_on_time`; machines are noisy).
A request in BASE but not in CAND is a violation; one only in CAND is a warning.

Replan runs (`vvplan replay --replan-hz`, eval/replan.py) also carry ``replans.json``; their
replans are matched by request and tick (`compare_replans`):
- replanning of a request missing in CAND, or a different number of ticks (another rate or
  log), is a violation; replanning only in CAND is a warning;
- per tick: a path found in one run and not in the other is a violation; a cost change >
  `cost_rtol` or a Fréchet distance > `max_deviation_m` between the two ticks' paths is a
  violation when both replans are optimal, a warning otherwise (an interrupted replan depends on
  the machine's speed);
- a failed plan check in CAND is a violation; more budget misses in CAND only warn.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from eval.errors import InputError

FOUND = ("optimal", "interrupted")


@dataclass(frozen=True, slots=True)
class CompareTolerances:
    """cost_rtol: relative cost change allowed; max_deviation_m: Fréchet distance allowed (m);
    time_ratio: cand/base total time above which we warn (or fail with fail_on_time)."""

    cost_rtol: float = 0.01
    max_deviation_m: float = 0.5
    time_ratio: float = 2.0
    fail_on_time: bool = False
    strict_status: bool = False
    resample_step_m: float = 0.25
    max_resample_points: int = 4000


@dataclass(frozen=True)
class RequestDiff:
    key: str
    base_status: str | None
    cand_status: str | None
    base_cost_m: float | None
    cand_cost_m: float | None
    cost_delta_m: float | None
    cost_rel: float | None
    frechet_m: float | None
    hausdorff_m: float | None
    base_total_s: float | None
    cand_total_s: float | None
    time_ratio: float | None
    violations: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        return not self.violations


@dataclass(frozen=True)
class ReplanDiff:
    """Replans of one request in two runs (eval/replan.py), matched tick by tick."""

    key: str
    base_replans: int | None
    cand_replans: int | None
    ticks_compared: int
    base_budget_misses: int | None
    cand_budget_misses: int | None
    max_cost_rel: float | None
    max_frechet_m: float | None
    base_stability_m: float | None  # median Fréchet between consecutive plans
    cand_stability_m: float | None
    violations: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        return not self.violations


@dataclass(frozen=True)
class CompareReport:
    base_dir: str
    cand_dir: str
    tolerances: CompareTolerances
    diffs: tuple[RequestDiff, ...] = field(default_factory=tuple)
    replans: tuple[ReplanDiff, ...] = field(default_factory=tuple)

    @property
    def ok(self) -> bool:
        return all(d.ok for d in self.diffs) and all(r.ok for r in self.replans)

    @property
    def n_violations(self) -> int:
        return sum(len(d.violations) for d in self._all())

    @property
    def n_warnings(self) -> int:
        return sum(len(d.warnings) for d in self._all())

    def _all(self) -> tuple[RequestDiff | ReplanDiff, ...]:
        return (*self.diffs, *self.replans)

    def to_json(self) -> dict[str, Any]:
        return {
            "base_dir": self.base_dir,
            "cand_dir": self.cand_dir,
            "ok": self.ok,
            "n_violations": self.n_violations,
            "n_warnings": self.n_warnings,
            "tolerances": asdict(self.tolerances),
            "requests": [{**{k: v for k, v in asdict(d).items()}, "ok": d.ok} for d in self.diffs],
            "replans": [{**asdict(r), "ok": r.ok} for r in self.replans],
        }


# ------------------------------------------------------------------------------ geometry
def resample_polyline(xy: ArrayLike, *, step_m: float, max_points: int) -> NDArray[np.float64]:
    """Points at equal arc-length spacing <= step_m along the polyline (first and last kept)."""
    p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    if len(p) < 2:
        return p.copy()
    seg = np.hypot(*np.diff(p, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    total = float(s[-1])
    if total <= 0:
        return p[:1].copy()
    n = max(2, min(max_points, math.ceil(total / step_m) + 1))
    t = np.linspace(0.0, total, n)
    return np.column_stack([np.interp(t, s, p[:, 0]), np.interp(t, s, p[:, 1])])


def discrete_frechet_m(a: ArrayLike, b: ArrayLike) -> float:
    """Discrete Fréchet distance between point sequences a (n,2) and b (m,2).

    Dynamic programme C[i,j] = max(d(a_i, b_j), min(C[i-1,j], C[i,j-1], C[i-1,j-1])), evaluated
    one anti-diagonal (i + j = k) at a time with numpy, keeping only the last two diagonals."""
    p = np.asarray(a, dtype=np.float64).reshape(-1, 2)
    q = np.asarray(b, dtype=np.float64).reshape(-1, 2)
    n, m = len(p), len(q)
    if n == 0 or m == 0:
        raise ValueError("discrete_frechet_m needs two non-empty point sequences")
    inf = np.inf
    prev2 = np.full(n, inf)  # diagonal k-2, indexed by i
    prev1 = np.full(n, inf)  # diagonal k-1
    for k in range(n + m - 1):
        lo, hi = max(0, k - m + 1), min(k, n - 1)
        i = np.arange(lo, hi + 1)
        j = k - i
        d = np.hypot(p[i, 0] - q[j, 0], p[i, 1] - q[j, 1])
        cur = np.full(n, inf)
        if k == 0:
            cur[0] = d[0]
        else:
            im1 = np.maximum(i - 1, 0)
            up = np.where(i >= 1, prev1[im1], inf)  # (i-1, j)
            left = np.where(j >= 1, prev1[i], inf)  # (i, j-1)
            diag = np.where((i >= 1) & (j >= 1), prev2[im1], inf)  # (i-1, j-1)
            cur[i] = np.maximum(d, np.minimum(np.minimum(up, left), diag))
        prev2, prev1 = prev1, cur
    return float(prev1[n - 1])


def hausdorff_m(a: ArrayLike, b: ArrayLike) -> float:
    """Symmetric Hausdorff distance between two point sets (scipy cKDTree)."""
    from scipy.spatial import cKDTree

    p = np.asarray(a, dtype=np.float64).reshape(-1, 2)
    q = np.asarray(b, dtype=np.float64).reshape(-1, 2)
    d_pq, _ = cKDTree(q).query(p)
    d_qp, _ = cKDTree(p).query(q)
    return float(max(d_pq.max(), d_qp.max()))


# ------------------------------------------------------------------------------ run dirs
def find_plans(run_dir: str | Path) -> dict[str, Path]:
    """{request key: plan path} for every plans/<request>.json under `run_dir`."""
    root = Path(run_dir)
    if not root.is_dir():
        raise InputError(
            "not a directory; give a run directory written by `vvplan replay`", path=str(root)
        )
    out: dict[str, Path] = {}
    for p in sorted(root.rglob("plans/*.json")):
        rel = p.relative_to(root).parts
        key = "/".join([*rel[:-2], p.stem])
        out[key] = p
    if not out:
        raise InputError(
            "no plans/<request>.json found; give a run directory written by `vvplan replay`",
            path=str(root),
        )
    return out


def _load_plan(path: Path) -> dict[str, Any]:
    try:
        obj = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read plan: {exc}", path=str(path)) from exc
    except json.JSONDecodeError as exc:
        raise InputError(f"not valid JSON (line {exc.lineno}): {exc.msg}", path=str(path)) from exc
    if not isinstance(obj, dict):
        raise InputError("a plan must be a JSON object", path=str(path))
    if not isinstance(obj.get("status"), str):
        raise InputError("missing or non-string 'status'", path=str(path), field="status")
    poses = obj.get("poses", [])
    try:
        arr = (
            np.asarray(poses, dtype=np.float64).reshape(len(poses), -1)
            if poses
            else np.zeros((0, 3))
        )
    except (TypeError, ValueError) as exc:
        raise InputError(
            "'poses' must be a list of [x, y, heading_rad]", path=str(path), field="poses"
        ) from exc
    if arr.ndim != 2 or (len(arr) and arr.shape[1] < 2) or not np.isfinite(arr).all():
        raise InputError(
            "'poses' must be a list of finite [x, y, heading_rad]", path=str(path), field="poses"
        )
    cost = obj.get("cost")
    if cost is not None and not (isinstance(cost, (int, float)) and math.isfinite(cost)):
        raise InputError("'cost' must be a finite number or null", path=str(path), field="cost")
    obj["_poses"] = arr
    return obj


def _total_s(plan: Mapping[str, Any]) -> float | None:
    t = (plan.get("timing") or {}).get("total_s")
    return float(t) if isinstance(t, (int, float)) else None


def compare_plans(
    key: str, base: Mapping[str, Any], cand: Mapping[str, Any], tol: CompareTolerances
) -> RequestDiff:
    viol: list[str] = []
    warn: list[str] = []
    bs, cs = base["status"], cand["status"]
    if bs != cs:
        if (bs in FOUND) != (cs in FOUND):
            viol.append(f"status {bs} -> {cs}")
        elif tol.strict_status:
            viol.append(f"status {bs} -> {cs}")
        else:
            warn.append(f"status {bs} -> {cs} (timing-dependent)")
    bc, cc = base.get("cost"), cand.get("cost")
    delta = rel = None
    if bc is not None and cc is not None:
        delta = float(cc) - float(bc)
        rel = abs(delta) / max(abs(float(bc)), 1e-9)
        if rel > tol.cost_rtol:
            viol.append(
                f"cost {bc:.3f} -> {cc:.3f} m ({100 * rel:.2f}% > {100 * tol.cost_rtol:g}%)"
            )
    frechet = haus = None
    bp, cp = base["_poses"], cand["_poses"]
    if len(bp) and len(cp):
        ra = resample_polyline(
            bp[:, :2], step_m=tol.resample_step_m, max_points=tol.max_resample_points
        )
        rb = resample_polyline(
            cp[:, :2], step_m=tol.resample_step_m, max_points=tol.max_resample_points
        )
        frechet = discrete_frechet_m(ra, rb)
        haus = hausdorff_m(ra, rb)
        if frechet > tol.max_deviation_m:
            viol.append(f"path deviation (Fréchet) {frechet:.3f} m > {tol.max_deviation_m:g} m")
    bt, ct = _total_s(base), _total_s(cand)
    ratio = None
    if bt is not None and ct is not None and bt > 0:
        ratio = ct / bt
        if ratio > tol.time_ratio:
            msg = f"time {1e3 * bt:.1f} -> {1e3 * ct:.1f} ms (x{ratio:.2f} > x{tol.time_ratio:g})"
            (viol if tol.fail_on_time else warn).append(msg)
    return RequestDiff(
        key=key,
        base_status=bs,
        cand_status=cs,
        base_cost_m=None if bc is None else float(bc),
        cand_cost_m=None if cc is None else float(cc),
        cost_delta_m=delta,
        cost_rel=rel,
        frechet_m=frechet,
        hausdorff_m=haus,
        base_total_s=bt,
        cand_total_s=ct,
        time_ratio=ratio,
        violations=tuple(viol),
        warnings=tuple(warn),
    )


def find_replans(run_dir: str | Path) -> dict[str, dict[str, Any]]:
    """{request key: {"summary", "replans"}} from every replans.json under `run_dir` (keys as
    in `find_plans`)."""
    root = Path(run_dir)
    out: dict[str, dict[str, Any]] = {}
    for p in sorted(root.rglob("replans.json")):
        try:
            doc = json.loads(p.read_text(encoding="utf-8"))
            reqs = doc["requests"]
            if not isinstance(reqs, dict):
                raise TypeError("requests is not an object")
        except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as exc:
            raise InputError(f"not a replans file of `vvplan replay --replan-hz` ({exc})",
                             path=str(p)) from None
        prefix = "/".join(p.relative_to(root).parts[:-1])
        for name, entry in reqs.items():
            out["/".join([prefix, name]) if prefix else name] = entry
    return out


def _replan_xy(r: Mapping[str, Any]) -> NDArray[np.float64]:
    poses = r.get("poses") or []
    return np.asarray(poses, dtype=np.float64).reshape(-1, 3)[:, :2] if poses else np.zeros((0, 2))


def compare_replans(
    key: str, base: Mapping[str, Any], cand: Mapping[str, Any], tol: CompareTolerances
) -> ReplanDiff:
    """One request's replans in two runs (rules in the module docstring)."""
    viol: list[str] = []
    warn: list[str] = []
    bs, cs = base.get("summary") or {}, cand.get("summary") or {}
    br, cr = list(base.get("replans") or []), list(cand.get("replans") or [])
    if len(br) != len(cr):
        viol.append(f"replan ticks {len(br)} -> {len(cr)} (rate {bs.get('rate_hz')} -> "
                    f"{cs.get('rate_hz')} Hz)")
    max_rel: float | None = None
    max_fr: float | None = None
    for b, c in zip(br, cr, strict=False):
        tick = f"tick {b.get('tick')} (t {b.get('t_s')} s)"
        bf, cf = b.get("cost_m") is not None, c.get("cost_m") is not None
        if bf != cf:
            viol.append(f"{tick}: path {'lost' if bf else 'gained'} ({b.get('status')} -> "
                        f"{c.get('status')})")
            continue
        if not bf:
            continue
        strict = b.get("status") == c.get("status") == "optimal"
        rel = abs(float(c["cost_m"]) - float(b["cost_m"])) / max(abs(float(b["cost_m"])), 1e-9)
        max_rel = rel if max_rel is None else max(max_rel, rel)
        ra = resample_polyline(_replan_xy(b), step_m=tol.resample_step_m,
                               max_points=tol.max_resample_points)
        rb = resample_polyline(_replan_xy(c), step_m=tol.resample_step_m,
                               max_points=tol.max_resample_points)
        fr = discrete_frechet_m(ra, rb) if len(ra) and len(rb) else None
        if fr is not None:
            max_fr = fr if max_fr is None else max(max_fr, fr)
        if rel > tol.cost_rtol:
            (viol if strict else warn).append(
                f"{tick}: cost {b['cost_m']:.3f} -> {c['cost_m']:.3f} m ({100 * rel:.2f}%)"
                + ("" if strict else f", {b.get('status')} -> {c.get('status')}"))
        if fr is not None and fr > tol.max_deviation_m:
            (viol if strict else warn).append(
                f"{tick}: path deviation (Fréchet) {fr:.3f} m > {tol.max_deviation_m:g} m")
    if (cs.get("check_failures") or 0) + (cs.get("truth_check_failures") or 0):
        viol.append(f"{cs.get('check_failures', 0)} replan(s) fail the plan check, "
                    f"{cs.get('truth_check_failures', 0)} the truth check")
    bm, cm = bs.get("budget_misses"), cs.get("budget_misses")
    if bm is not None and cm is not None and cm > bm:
        warn.append(f"budget misses {bm} -> {cm} (timing-dependent)")

    def _median(s: Mapping[str, Any]) -> float | None:
        v = (s.get("stability_frechet_m") or {}).get("median")
        return None if v is None else float(v)

    return ReplanDiff(key, len(br), len(cr), min(len(br), len(cr)), bm, cm, max_rel, max_fr,
                      _median(bs), _median(cs), tuple(viol), tuple(warn))


def compare_runs(
    base_dir: str | Path, cand_dir: str | Path, tol: CompareTolerances = CompareTolerances()
) -> CompareReport:
    """Compare every request of two run directories (see module docstring)."""
    base = find_plans(base_dir)
    cand = find_plans(cand_dir)
    diffs: list[RequestDiff] = []
    for key in sorted(set(base) | set(cand)):
        if key not in cand:
            b = _load_plan(base[key])
            diffs.append(
                RequestDiff(
                    key,
                    b["status"],
                    None,
                    b.get("cost"),
                    None,
                    None,
                    None,
                    None,
                    None,
                    _total_s(b),
                    None,
                    None,
                    violations=("missing in candidate",),
                )
            )
            continue
        if key not in base:
            c = _load_plan(cand[key])
            diffs.append(
                RequestDiff(
                    key,
                    None,
                    c["status"],
                    None,
                    c.get("cost"),
                    None,
                    None,
                    None,
                    None,
                    None,
                    _total_s(c),
                    None,
                    warnings=("new in candidate (no baseline)",),
                )
            )
            continue
        diffs.append(compare_plans(key, _load_plan(base[key]), _load_plan(cand[key]), tol))
    rb, rc = find_replans(base_dir), find_replans(cand_dir)
    rdiffs: list[ReplanDiff] = []
    for key in sorted(set(rb) | set(rc)):
        if key not in rc:
            rdiffs.append(ReplanDiff(key, len(rb[key].get("replans") or []), None, 0, None,
                                     None, None, None, None, None,
                                     violations=("replanning missing in candidate",)))
        elif key not in rb:
            rdiffs.append(ReplanDiff(key, None, len(rc[key].get("replans") or []), 0, None,
                                     None, None, None, None, None,
                                     warnings=("replanning new in candidate (no baseline)",)))
        else:
            rdiffs.append(compare_replans(key, rb[key], rc[key], tol))
    return CompareReport(str(base_dir), str(cand_dir), tol, tuple(diffs), tuple(rdiffs))


def _fmt(v: float | None, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def _fmt_int(v: int | None) -> str:
    return "-" if v is None else str(v)


def format_table(report: CompareReport) -> str:
    """A fixed-width table, one row per request, then the violations and warnings."""
    head = f"{'request':<28} {'status':<24} {'cost m':>17} {'Δcost':>8} {'Fréchet':>8} {'time ms':>17} {'':>4}"
    lines = [head, "-" * len(head)]
    for d in report.diffs:
        status = (
            d.base_status if d.base_status == d.cand_status else f"{d.base_status}->{d.cand_status}"
        )
        cost = f"{_fmt(d.base_cost_m, '.2f')}/{_fmt(d.cand_cost_m, '.2f')}"
        dc = "-" if d.cost_rel is None else f"{100 * d.cost_rel:.2f}%"
        t = (
            f"{_fmt(None if d.base_total_s is None else 1e3 * d.base_total_s, '.1f')}/"
            f"{_fmt(None if d.cand_total_s is None else 1e3 * d.cand_total_s, '.1f')}"
        )
        flag = "FAIL" if d.violations else ("warn" if d.warnings else "ok")
        lines.append(
            f"{d.key:<28} {str(status):<24} {cost:>17} {dc:>8} {_fmt(d.frechet_m, '.3f'):>8} {t:>17} {flag:>4}"
        )
    if report.replans:
        lines.append(f"{'replanning':<28} {'replans':>9} {'budget misses':>14} "
                     f"{'max Δcost':>10} {'max Fréchet':>12} {'stability m':>13}")
        for r in report.replans:
            flag = "FAIL" if r.violations else ("warn" if r.warnings else "ok")
            lines.append(
                f"{r.key:<28} {_fmt_int(r.base_replans)}/{_fmt_int(r.cand_replans):<4} "
                f"{_fmt_int(r.base_budget_misses):>6}/{_fmt_int(r.cand_budget_misses):<7} "
                f"{'-' if r.max_cost_rel is None else f'{100 * r.max_cost_rel:.2f}%':>10} "
                f"{_fmt(r.max_frechet_m, '.3f'):>12} "
                f"{_fmt(r.base_stability_m, '.2f'):>6}/{_fmt(r.cand_stability_m, '.2f'):<6} "
                f"{flag:>4}")
    for item in report._all():
        lines.extend(f"  FAIL {item.key}: {v}" for v in item.violations)
        lines.extend(f"  warn {item.key}: {w}" for w in item.warnings)
    verdict = "OK" if report.ok else "FAILED"
    replans = f", {len(report.replans)} replanned" if report.replans else ""
    lines.append(
        f"{verdict}: {len(report.diffs)} requests{replans}, {report.n_violations} violations, "
        f"{report.n_warnings} warnings"
    )
    return "\n".join(lines)
