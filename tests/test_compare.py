"""eval.judges.compare and `vvplan compare`: matching, tolerances, Fréchet distance, exit codes."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from eval.cli import main
from eval.judges.compare import (
    CompareTolerances,
    compare_runs,
    discrete_frechet_m,
    hausdorff_m,
    resample_polyline,
)


def _line_plan(
    *,
    y: float = 0.0,
    length: float = 20.0,
    status: str = "optimal",
    total_s: float = 0.1,
    cost: float | None = None,
    reverse: bool = False,
) -> dict:
    x = np.arange(0.0, length + 1e-9, 0.05)
    poses = np.column_stack([x, np.full_like(x, y), np.zeros_like(x)])
    if reverse:
        poses = poses[::-1].copy()
        poses[:, 2] = math.pi
    return {
        "status": status,
        "cost": float(length) if cost is None else cost,
        "poses": poses.tolist(),
        "timing": {"first_path_s": total_s / 2, "total_s": total_s},
        "stats": {"objects_added": 1, "nodes": 10, "edges": 20, "iterations": 1},
        "iterations": [],
    }


def _no_path() -> dict:
    return {
        "status": "no_path",
        "cost": None,
        "poses": [],
        "timing": {"first_path_s": None, "total_s": 0.01},
        "stats": {},
        "iterations": [],
    }


def _write_run(root: Path, plans: dict[str, dict]) -> Path:
    for key, plan in plans.items():
        *logs, name = key.split("/")
        d = root.joinpath(*logs, "plans")
        d.mkdir(parents=True, exist_ok=True)
        (d / f"{name}.json").write_text(json.dumps(plan))
    return root


def _frechet_bruteforce(p: np.ndarray, q: np.ndarray) -> float:
    n, m = len(p), len(q)
    c = np.full((n, m), np.inf)
    for i in range(n):
        for j in range(m):
            d = float(np.hypot(*(p[i] - q[j])))
            if i == 0 and j == 0:
                c[i, j] = d
            else:
                best = min(
                    c[i - 1, j] if i else np.inf,
                    c[i, j - 1] if j else np.inf,
                    c[i - 1, j - 1] if i and j else np.inf,
                )
                c[i, j] = max(d, best)
    return float(c[-1, -1])


def test_frechet_matches_bruteforce() -> None:
    rng = np.random.default_rng(7)
    for n, m in [(1, 1), (1, 5), (6, 1), (7, 9), (15, 4), (20, 20)]:
        p, q = rng.random((n, 2)) * 10, rng.random((m, 2)) * 10
        assert discrete_frechet_m(p, q) == pytest.approx(_frechet_bruteforce(p, q), abs=1e-12)
    with pytest.raises(ValueError):
        discrete_frechet_m(np.zeros((0, 2)), np.zeros((3, 2)))


def test_frechet_sees_direction_hausdorff_does_not() -> None:
    a = resample_polyline([[0, 0], [10, 0]], step_m=0.25, max_points=1000)
    assert len(a) == 41 and np.allclose(np.diff(a[:, 0]), 0.25)
    b = a[::-1]
    assert hausdorff_m(a, b) == pytest.approx(0.0)
    assert discrete_frechet_m(a, b) == pytest.approx(10.0)
    shifted = a + [0.0, 1.0]
    assert discrete_frechet_m(a, shifted) == pytest.approx(1.0)
    assert hausdorff_m(a, shifted) == pytest.approx(1.0)
    assert len(resample_polyline(np.zeros((5, 2)), step_m=0.25, max_points=10)) == 1


def test_identical_runs_pass(tmp_path: Path, capsys) -> None:
    plans = {"dock": _line_plan(), "field": _line_plan(y=3.0, length=40.0), "blocked": _no_path()}
    base = _write_run(tmp_path / "base", plans)
    cand = _write_run(tmp_path / "cand", plans)
    assert main(["compare", str(base), str(cand)]) == 0
    out = capsys.readouterr().out
    assert "dock" in out and "OK: 3 requests, 0 violations" in out
    doc = json.loads((cand / "compare.json").read_text())
    assert doc["ok"] and {r["key"] for r in doc["requests"]} == {"dock", "field", "blocked"}
    assert all(r["frechet_m"] in (None, 0.0) for r in doc["requests"])


def test_many_log_layout_and_json(tmp_path: Path, capsys) -> None:
    base = _write_run(tmp_path / "base", {"logA/dock": _line_plan(), "logB/field": _line_plan(y=1)})
    cand = _write_run(
        tmp_path / "cand", {"logA/dock": _line_plan(), "logB/field": _line_plan(y=1.2)}
    )
    assert main(["compare", str(base), str(cand), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    by_key = {r["key"]: r for r in doc["requests"]}
    assert set(by_key) == {"logA/dock", "logB/field"}
    assert by_key["logB/field"]["frechet_m"] == pytest.approx(0.2)


def test_violations(tmp_path: Path) -> None:
    base = _write_run(
        tmp_path / "base",
        {
            "cost": _line_plan(),
            "dev": _line_plan(),
            "lost": _line_plan(),
            "gone": _line_plan(),
            "interrupted": _line_plan(),
            "slow": _line_plan(total_s=0.1),
        },
    )
    cand = _write_run(
        tmp_path / "cand",
        {
            "cost": _line_plan(cost=20.5),  # +2.5 % cost
            "dev": _line_plan(y=0.8),  # 0.8 m away
            "lost": _no_path(),  # path found -> no path
            "interrupted": _line_plan(status="interrupted"),  # warning only
            "slow": _line_plan(total_s=0.5),  # x5 time: warning only
            "extra": _line_plan(),  # new request: warning
        },
    )
    rep = compare_runs(base, cand)
    d = {x.key: x for x in rep.diffs}
    assert not rep.ok
    assert d["cost"].violations and d["cost"].cost_rel == pytest.approx(0.025)
    assert d["dev"].violations and d["dev"].frechet_m == pytest.approx(0.8)
    assert any("status optimal -> no_path" in v for v in d["lost"].violations)
    assert d["gone"].violations == ("missing in candidate",)
    assert d["interrupted"].ok and d["interrupted"].warnings
    assert d["slow"].ok and d["slow"].time_ratio == pytest.approx(5.0) and d["slow"].warnings
    assert d["extra"].ok and d["extra"].warnings
    strict = compare_runs(
        base,
        cand,
        CompareTolerances(
            strict_status=True, fail_on_time=True, cost_rtol=0.05, max_deviation_m=1.0
        ),
    )
    s = {x.key: x for x in strict.diffs}
    assert s["cost"].ok and s["dev"].ok
    assert not s["interrupted"].ok and not s["slow"].ok
    assert main(["compare", str(base), str(cand)]) == 1
    assert main(["compare", str(base), str(cand), "--cost-rtol", "0.05"]) == 1


def test_bad_input_exits_2(tmp_path: Path, capsys) -> None:
    base = _write_run(tmp_path / "base", {"dock": _line_plan()})
    assert main(["compare", str(base), str(tmp_path / "nope")]) == 2
    assert "not a directory" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["compare", str(base), str(tmp_path / "empty")]) == 2
    bad = _write_run(tmp_path / "bad", {"dock": _line_plan()})
    (bad / "plans" / "dock.json").write_text("{not json")
    assert main(["compare", str(base), str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 2 and "dock.json" in err and "Traceback" not in err
    (bad / "plans" / "dock.json").write_text(
        json.dumps({"status": "optimal", "poses": [[0, "a", 0]]})
    )
    assert main(["compare", str(base), str(bad)]) == 2
    assert main(["compare", str(base), str(base), "--cost-rtol", "-1"]) == 2
