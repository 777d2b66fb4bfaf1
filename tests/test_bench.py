"""Tests of the §5.2 benchmark: random scenario generator, summary/plots, executors, `vvplan bench`."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest
import shapely

from eval.bench import report
from eval.bench.runner import TIMING_FIELDS, BenchJob, LocalExecutor, make_jobs, run_all
from eval.bench.scenarios import random_layout, random_scenario, scenario_seed
from eval.cli import main
from planner.types import PlannerParams

# ----------------------------------------------------------------------------- generator


def _layout_digest(lay) -> str:
    h = hashlib.sha256()
    for a in (lay.centers_m, lay.radii_m, lay.rotations_rad):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    h.update(np.asarray([*lay.start.as_tuple(), *lay.goal.as_tuple()]).tobytes())
    return h.hexdigest()


@pytest.mark.parametrize("n", [0, 1, 25, 500])
def test_same_seed_same_scenario_bit_for_bit(n: int) -> None:
    a, b = random_layout(n, seed=7), random_layout(n, seed=7)
    assert _layout_digest(a) == _layout_digest(b)
    assert [p.wkb for p in a.polygons] == [p.wkb for p in b.polygons]
    assert _layout_digest(a) != _layout_digest(random_layout(n, seed=8))


@pytest.mark.parametrize("seed", range(5))
def test_500_objects_are_regular_16gons_inside_area_and_disjoint(seed: int) -> None:
    lay = random_layout(500, seed=seed)
    assert len(lay.polygons) == 500
    polys = np.asarray(lay.polygons)
    assert shapely.is_valid(polys).all()
    xy = shapely.get_coordinates(polys).reshape(500, 17, 2)
    assert np.array_equal(xy[:, 0], xy[:, 16])                       # closed rings, 16 vertices
    d = np.linalg.norm(xy[:, :16] - lay.centers_m[:, None, :], axis=2)
    assert np.allclose(d, lay.radii_m[:, None], atol=1e-9)            # all on the circumcircle
    edge = np.linalg.norm(np.diff(xy, axis=1), axis=2)
    assert np.allclose(edge, 2 * lay.radii_m[:, None] * math.sin(math.pi / 16), atol=1e-9)
    assert (lay.radii_m >= 0.5).all() and (lay.radii_m <= 2.0).all()
    assert (xy >= 0).all() and (xy <= 500).all()
    tree = shapely.STRtree(polys)
    pairs = tree.query(polys, predicate="intersects")
    assert (pairs[0] == pairs[1]).all(), "two objects overlap or touch"


@pytest.mark.parametrize("seed", range(40))
def test_start_and_goal_free_inside_bounds(seed: int) -> None:
    n = [0, 25, 200, 500][seed % 4]
    lay = random_layout(n, seed=seed, size_m=120.0)  # dense: 500 objects in 120 m × 120 m
    for pose in (lay.start, lay.goal):
        assert 0 <= pose.x <= 120 and 0 <= pose.y <= 120
        assert -math.pi <= pose.heading_rad < math.pi
        if n:
            pt = shapely.Point(pose.x, pose.y)
            assert not shapely.intersects(np.asarray(lay.polygons), pt).any()


def test_start_goal_clearance_option() -> None:
    for seed in range(10):
        lay = random_layout(300, seed=seed, size_m=100.0, start_goal_clearance_m=5.0)
        polys = np.asarray(lay.polygons)
        for pose in (lay.start, lay.goal):
            assert shapely.distance(polys, shapely.Point(pose.x, pose.y)).min() >= 5.0


def test_default_keeps_start_goal_close_to_objects() -> None:
    """The paper keeps no-solution scenarios: starts within d_min of an object must occur."""
    close = 0
    for seed in range(30):
        lay = random_layout(150, seed=seed, size_m=60.0)
        d = shapely.distance(np.asarray(lay.polygons), shapely.Point(lay.start.x, lay.start.y))
        close += d.min() < 1.5
    assert close > 0


def test_distribution_matches_paper_setup() -> None:
    lay = random_layout(20000, seed=3, size_m=2000.0)
    r = lay.radii_m
    # uniform on [0.5, 2]: mean 1.25, sd 0.433; 20k draws -> standard error 0.003
    assert abs(r.mean() - 1.25) < 0.02 and abs(r.std() - 1.5 / math.sqrt(12)) < 0.02
    assert abs(lay.centers_m.mean(axis=0) - 1000).max() < 25       # se ≈ 4 m
    rot = lay.rotations_rad
    assert rot.min() >= 0 and rot.max() < 2 * math.pi / 16


def test_scenario_seed_is_stable_and_distinct() -> None:
    seeds = {scenario_seed(0, c, i) for c in (0, 25, 500) for i in range(50)}
    assert len(seeds) == 150
    assert scenario_seed(0, 500, 3) == scenario_seed(0, 500, 3) >= 0
    assert scenario_seed(1, 500, 3) != scenario_seed(0, 500, 3)


def test_generator_stream_is_pinned() -> None:
    """Changing the draw order silently changes every benchmark: update this digest knowingly."""
    assert _layout_digest(random_layout(25, seed=0))[:16] == PINNED_DIGEST


PINNED_DIGEST = "3a8629d410916c0e"


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="n_objects"):
        random_layout(-1, seed=0)
    with pytest.raises(ValueError, match="r_min_m"):
        random_layout(3, seed=0, r_min_m=3.0, r_max_m=2.0)
    with pytest.raises(ValueError, match="could not place"):
        random_layout(60, seed=0, size_m=8.0)


def test_random_scenario_round_trips_through_the_scenario_format(tmp_path: Path) -> None:
    from eval.formats.plans import load_scenario, save_scenario

    params = PlannerParams(d_min_m=1.0, d_safe_m=4.0, turn_radius_m=2.0)
    scen = random_scenario(50, seed=11, params=params)
    assert scen.bounds == (0.0, 0.0, 500.0, 500.0)
    assert len(scen.obstacles) == 50 and scen.params == params
    assert scen.extra["seed"] == 11 and scen.extra["n_objects"] == 50
    path = tmp_path / "s.json"
    save_scenario(scen, path)
    back = load_scenario(path)
    assert back.start == scen.start and back.goal == scen.goal and back.params == params
    for a, b in zip(back.obstacles, scen.obstacles, strict=True):
        assert a.equals_exact(b, 1e-9) or a.normalize().equals_exact(b.normalize(), 1e-9)


# ----------------------------------------------------------------------------- summary / plots


def _row(count: int, index: int, *, found=True, status="optimal", first=0.01, opt=0.02,
         total=0.03, overshoot=None, added=3) -> dict:
    return {"count": count, "index": index, "found": found, "status": status,
            "first_path_s": first if found else None, "optimal_s": opt if found else None,
            "total_s": total, "overshoot_ms": overshoot, "objects_added": added,
            "nodes": 10, "edges": 20}


def test_summary_statistics_and_quadratic_fit() -> None:
    rows = []
    for c in (0, 10, 20, 40):
        for i in range(11):
            t = 1e-4 * c * c + 1e-3 * c + 0.01 + 0.001 * (i - 5)   # mean exactly quadratic
            rows.append(_row(c, i, first=t / 2, opt=t, total=t))
    rows.append(_row(40, 11, found=False, status="no_path", total=0.5))
    s = report.summarize(rows)
    c40 = s["counts"]["40"]
    assert c40["n"] == 12 and c40["solved"] == 11 and c40["no_solution"] == 1
    assert c40["optimal_s"]["median"] == pytest.approx(0.16 + 0.04 + 0.01)
    assert c40["optimal_s"]["max"] == pytest.approx(0.215)
    assert c40["no_solution_total_s"]["n"] == 1 and c40["total_s"]["max"] == 0.5
    assert c40["optimal_s"]["p90"] == pytest.approx(np.percentile(
        [0.21 + 0.001 * (i - 5) for i in range(11)], 90))
    fit = s["fits"]["optimal_quadratic"]
    assert fit["r2"] == pytest.approx(1.0, abs=1e-9)
    assert fit["coefficients"] == pytest.approx([1e-4, 1e-3, 0.01], rel=1e-6)
    assert s["fits"]["no_solution_linear"] is None          # one count only: no fit
    table = report.format_table(s)
    assert "210.0" in table and table.count("\n") == 5


def test_fit_r2_below_one_for_noisy_data() -> None:
    x = np.arange(10.0)
    y = x**2 + np.where(x % 2 == 0, 3.0, -3.0)
    fit = report.fit_polynomial(x, y, 2)
    assert 0.9 < fit["r2"] < 1.0
    assert report.fit_polynomial([1, 2, 3], [1, 4, 9], 2) is None


def test_overshoot_summary_and_table() -> None:
    rows = [_row(5, i, status="interrupted", overshoot=float(i)) for i in range(5)]
    s = report.summarize(rows)
    assert s["overshoot_ms"]["median"] == 2.0 and s["overshoot_ms"]["max"] == 4.0
    assert "overshoot" in report.format_table(s)


def test_plots_are_written(tmp_path: Path) -> None:
    rows = [_row(c, i, total=0.01 * (1 + c), first=0.001 * (1 + c), opt=0.005 * (1 + c))
            for c in (0, 25, 50, 100) for i in range(3)]
    rows.append(_row(50, 9, found=False, status="no_path", total=0.02))
    paths = report.plot_figures(report.summarize(rows), tmp_path)
    assert [p.name for p in paths] == ["fig10_mean_times.png", "fig11_worst_case.png"]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000


# ----------------------------------------------------------------------------- runner / CLI


def _strip(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMING_FIELDS} for r in rows]


def test_rows_identical_across_local_workers() -> None:
    jobs = make_jobs([0, 10, 40], 3, seed=5)
    one = list(run_all(LocalExecutor(1), jobs))
    two = list(run_all(LocalExecutor(2), jobs))
    assert [(r["count"], r["index"]) for r in one] == [(j.count, j.index) for j in jobs]
    assert _strip(one) == _strip(two)
    assert all(r["status"] != "error" for r in one), [r["error"] for r in one]
    assert {r["worker_pid"] for r in two}.isdisjoint({r["worker_pid"] for r in one})


@pytest.mark.slow
def test_rows_identical_on_local_ray() -> None:
    from eval.bench.runner import RayExecutor

    jobs = make_jobs([0, 25], 2, seed=9)
    local = list(run_all(LocalExecutor(1), jobs))
    ray_rows = list(run_all(RayExecutor(num_cpus=2), jobs))
    assert _strip(local) == _strip(ray_rows)


def test_row_figures_are_consistent() -> None:
    rows = list(run_all(LocalExecutor(1), make_jobs([0, 50], 4, seed=1, check=True)))
    for r in rows:
        assert r["status"] in {"optimal", "no_path", "smoothing_failed", "invalid_start",
                               "invalid_goal"}, r
        assert r["total_s"] <= r["wall_s"] + 1e-9
        if r["found"]:
            assert r["cost"] > 0 and r["check_ok"], r
            assert 0 <= r["first_path_s"] <= r["optimal_s"] <= r["total_s"] + 1e-9
        else:
            assert r["cost"] is None and r["first_path_s"] is None
    zero = [r for r in rows if r["count"] == 0]
    assert all(r["found"] and r["objects_added"] == 0 for r in zero)


def test_bench_cli_quick(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "bench"
    rc = main(["bench", "--quick", "--counts", "0,10,30", "--scenarios", "2", "--seed", "3",
               "--out", str(out), "--check"])
    assert rc == 0
    lines = (out / "results.jsonl").read_text().splitlines()
    rows = [json.loads(x) for x in lines]
    assert [(r["count"], r["index"]) for r in rows] == [(c, i) for c in (0, 10, 30) for i in (0, 1)]
    for r in rows:
        for key in ("git_sha", "versions", "seed", "params", "cpu_model", "hostname",
                    "scenario_seed", "first_path_s", "optimal_s", "total_s", "objects_added",
                    "nodes", "edges", "cost", "status", "found"):
            assert key in r
        assert r["seed"] == 3 and r["params"]["d_safe_m"] == 5.0
        assert r["versions"]["shapely"] == shapely.__version__
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["counts"]) == {"0", "10", "30"} and summary["complete"] is True
    assert summary["peak_rss"]["main_mb"] > 0
    assert (out / "fig10_mean_times.png").exists() and (out / "fig11_worst_case.png").exists()
    text = capsys.readouterr().out
    assert "first path ms" in text and "results.jsonl" in text


def test_bench_cli_budget_and_batch(tmp_path: Path) -> None:
    out = tmp_path / "b"
    assert main(["bench", "--counts", "60", "--scenarios", "2", "--budget-ms", "1",
                 "--out", str(out), "--no-plots", "--check"]) == 0
    rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    assert all(r["budget_ms"] == 1.0 for r in rows)
    for r in rows:
        if r["status"] == "interrupted":
            assert r["overshoot_ms"] is not None
    again = ["bench", "--counts", "20", "--scenarios", "2", "--mode", "batch",
             "--out", str(out), "--no-plots"]
    assert main(again) == 2  # a used folder needs --force (issue 14)
    assert main([*again, "--force"]) == 0
    rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 2 and all(r["mode"] == "batch" for r in rows)


def test_safety_cap_marks_rows(tmp_path: Path) -> None:
    out = tmp_path / "cap"
    assert main(["bench", "--counts", "100", "--scenarios", "3", "--cap-s", "0.001",
                 "--out", str(out), "--no-plots"]) == 0
    rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    assert any(r["capped"] for r in rows)
    for r in rows:
        assert r["capped"] == (r["status"] == "interrupted")
        assert r["overshoot_ms"] is None and r["optimal_s"] is None or not r["capped"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["counts"]["100"]["capped"] == sum(r["capped"] for r in rows)


def test_bench_cli_scenario_file(tmp_path: Path) -> None:
    from eval.formats.plans import save_scenario

    files = []
    for i, n in enumerate((0, 15)):
        p = tmp_path / f"s{i}.json"
        save_scenario(random_scenario(n, seed=i), p)
        files += ["--scenario-file", str(p)]
    out = tmp_path / "o"
    assert main(["bench", *files, "--out", str(out), "--no-plots"]) == 0
    rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    assert [r["count"] for r in rows] == [0, 15]
    assert rows[1]["scenario_file"] == files[3]


def test_bench_cli_robotx(tmp_path: Path) -> None:
    """--robotx: the 10 RobotX plans (perceived dock, 9 field legs), each solved and certified."""
    out = tmp_path / "o"
    assert main(["bench", "--robotx", "--check", "--out", str(out), "--no-plots"]) == 0
    rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 10
    assert [Path(r["scenario_file"]).name for r in rows][:2] == ["robotx2018_dock_perceived.json", "field_leg1.json"]
    assert all(r["found"] and r["check_ok"] and r["status"] == "optimal" for r in rows), rows


@pytest.mark.parametrize(
    "argv",
    [["--counts", "a,b"], ["--scenarios", "0"], ["--workers", "0"], ["--budget-ms", "-1"],
     ["--address", "1.2.3.4:6379"], ["--scenario-file", "/nonexistent/x.json"],
     ["--cap-s", "0"]],
)
def test_bench_cli_bad_input_exits_2(argv: list[str], tmp_path: Path,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc_info:
        rc = main(["bench", *argv, "--out", str(tmp_path / "o")])
        raise SystemExit(rc)
    assert exc_info.value.code == 2
    err = capsys.readouterr().err
    assert "error" in err and "Traceback" not in err


def test_ctrl_c_keeps_rows_written(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import eval.bench.runner as runner

    real = runner.run_job
    done = []

    def interrupt_after_three(job: BenchJob) -> dict:
        if len(done) == 3:
            raise KeyboardInterrupt
        done.append(job)
        return real(job)

    monkeypatch.setattr(runner, "run_job", interrupt_after_three)
    out = tmp_path / "c"
    assert main(["bench", "--counts", "0,5", "--scenarios", "4", "--out", str(out),
                 "--no-plots"]) == 130
    rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 3
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and summary["rows"] == 3 and summary["jobs"] == 8


def test_planner_exception_becomes_error_row(tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    """Stand-in planner that raises: the run goes on, the row says why, the exit code is 1."""
    import planner.api

    def broken_plan(*args, **kwargs):
        raise RuntimeError("stand-in planner failure")

    monkeypatch.setattr(planner.api.VVPlanner, "plan", broken_plan)
    out = tmp_path / "e"
    assert main(["bench", "--counts", "3", "--scenarios", "2", "--out", str(out),
                 "--no-plots"]) == 1
    rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    assert [r["status"] for r in rows] == ["error", "error"]
    assert rows[0]["error"] == "RuntimeError: stand-in planner failure"
    assert json.loads((out / "summary.json").read_text())["counts"]["3"]["errors"] == 2


def test_worker_failure_is_raised_not_hung(tmp_path: Path) -> None:
    jobs = [BenchJob(count=0, index=0, seed=0, scenario_path=str(tmp_path / "missing.json"))]
    with pytest.raises(RuntimeError, match="count=0 index=0"):
        list(run_all(LocalExecutor(2), jobs))
