"""Issue 14 part 1: nothing a user has is lost, bad output paths fail before the work, Ctrl-C is
recorded as such, and the small CLI papercuts (truth files as --obstacles, short synthetic
logs, --budget-ms 0, raw warnings, Ray addresses, duplicate logs, --version).

The replays use the tiny real log and the stand-in perception / planner of test_pipeline."""

from __future__ import annotations

import json
import shutil
import socket
import warnings
from pathlib import Path

import numpy as np
import pytest
from test_pipeline import (
    FAKES,
    _cfg,
    _write_log,
    _write_tasks,
    _write_truth,
    fake_perceive,
    interrupting_plan,
)

from eval.cli import main
from eval.errors import InputError, warning_channel
from eval.formats.manifest import BASELINE_README_HEAD, check_run_dir, owned_outputs
from eval.pipeline import Components
from eval.runs import replay_logs


@pytest.fixture(scope="module")
def logdir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("logs")
    _write_log(d / "tiny.mcap")
    _write_tasks(d / "tiny.tasks.json")
    _write_truth(d / "tiny.truth.json")
    return d


def _one_line_error(capsys, *needles: str) -> str:
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    for n in needles:
        assert n in err, err
    return err


def _closed_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return int(port)


# ------------------------------------------------------------------ run folders
def test_used_folder_needs_force_and_keeps_user_files(logdir: Path, tmp_path: Path) -> None:
    log = logdir / "tiny.mcap"
    out = tmp_path / "run"
    replay_logs([log], _cfg(out), components=FAKES)
    man = json.loads((out / "manifest.json").read_text())
    assert {"plans/dock.json", "plans/field.json", "metrics.json", "recording.rrd"} <= set(
        man["outputs"]
    )
    (out / "plans" / "mine.json").write_text('{"my": "plan"}')
    (out / "notes.txt").write_text("keep me")
    before = (out / "plans" / "dock.json").stat().st_mtime_ns
    with pytest.raises(InputError, match="is not empty"):
        replay_logs([log], _cfg(out), components=FAKES)
    assert (out / "plans" / "dock.json").stat().st_mtime_ns == before  # nothing touched
    replay_logs([log], _cfg(out, force=True, record=False), components=FAKES)
    assert (out / "plans" / "mine.json").read_text() == '{"my": "plan"}'
    assert (out / "notes.txt").read_text() == "keep me"
    # the earlier run's recording was vvplan's own, so --force removed it (this run has none)
    assert not (out / "recording.rrd").exists()
    assert json.loads((out / "manifest.json").read_text())["status"] == "ok"


def test_force_never_replaces_a_file_vvplan_did_not_write(logdir: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    (out / "plans").mkdir(parents=True)
    (out / "plans" / "dock.json").write_text("the user's own dock plan")
    with pytest.raises(InputError, match="plans/dock.json was not written by vvplan"):
        replay_logs([logdir / "tiny.mcap"], _cfg(out, force=True), components=FAKES)
    assert (out / "plans" / "dock.json").read_text() == "the user's own dock plan"
    assert sorted(p.name for p in out.rglob("*")) == ["dock.json", "plans"]


def test_force_drops_stale_outputs_of_the_earlier_run(logdir: Path, tmp_path: Path) -> None:
    d = tmp_path / "logs"
    d.mkdir()
    (d / "tiny.mcap").symlink_to(logdir / "tiny.mcap")
    _write_tasks(d / "tiny.tasks.json", far_goal=True)  # requests dock, field, far
    out = tmp_path / "run"
    replay_logs([d / "tiny.mcap"], _cfg(out, record=False), components=FAKES)
    assert (out / "plans" / "far.json").exists()
    _write_tasks(d / "tiny.tasks.json")  # far is gone from the task file
    replay_logs([d / "tiny.mcap"], _cfg(out, record=False, force=True), components=FAKES)
    assert sorted(p.name for p in (out / "plans").iterdir()) == ["dock.json", "field.json"]


def test_many_log_folder_needs_force_too(logdir: Path, tmp_path: Path) -> None:
    d = tmp_path / "logs"
    d.mkdir()
    for stem in ("a", "b"):
        (d / f"{stem}.mcap").symlink_to(logdir / "tiny.mcap")
        (d / f"{stem}.tasks.json").symlink_to(logdir / "tiny.tasks.json")
    logs = [d / "a.mcap", d / "b.mcap"]
    out = tmp_path / "run"
    replay_logs(logs, _cfg(out, record=False), components=FAKES)
    assert {"a/plans/dock.json", "b/metrics.json", "metrics.json"} <= owned_outputs(out)
    (out / "a" / "plans" / "mine.json").write_text("{}")
    with pytest.raises(InputError, match="is not empty"):
        replay_logs(logs, _cfg(out, record=False), components=FAKES)
    res = replay_logs(logs, _cfg(out, record=False, force=True), components=FAKES)
    assert [r.status for r in res] == ["ok", "ok"]
    assert (out / "a" / "plans" / "mine.json").read_text() == "{}"


def test_the_baseline_is_never_a_run_folder(
    logdir: Path, tmp_path: Path, data_dir: Path, capsys
) -> None:
    base = tmp_path / "baseline"
    shutil.copytree(data_dir / "baseline", base)  # a copy: the real one is never at risk here
    assert (base / "README.md").read_text().startswith(BASELINE_README_HEAD)
    snapshot = {p: p.read_bytes() for p in base.rglob("*") if p.is_file()}
    log = str(logdir / "tiny.mcap")
    for argv in (
        ["replay", log, "--out", str(base), "--budget-ms", "1"],
        ["replay", log, "--out", str(base), "--budget-ms", "1", "--force"],
        ["replay", log, "--out", str(base / "robotx2018_dock"), "--force"],
        ["replay", log, "--out", str(base / "new_folder")],
        ["demo", "--out", str(base), "--force", "--no-recording"],
    ):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert "Traceback" not in err and "golden baseline" in err, err
    assert {p: p.read_bytes() for p in base.rglob("*") if p.is_file()} == snapshot
    with pytest.raises(InputError, match="golden baseline"):
        check_run_dir(data_dir / "baseline", ["plans/dock.json"], force=True)


# ------------------------------------------------------------------ unusable output paths
def test_plan_output_paths_are_checked_before_planning(
    tmp_path: Path, data_dir: Path, monkeypatch, capsys
) -> None:
    import planner.api

    def must_not_plan(*a, **k):
        raise AssertionError("planned before checking the output path")

    monkeypatch.setattr(planner.api, "plan", must_not_plan)
    scen = str(data_dir / "scenarios" / "simple_open.json")
    assert main(["plan", scen, "-o", "/proc/x/p.json"]) == 2
    _one_line_error(capsys, "/proc/x", "cannot write there")
    assert main(["plan", scen, "-o", str(tmp_path)]) == 2
    _one_line_error(capsys, "is a folder")


def test_run_output_paths_are_checked_before_the_work(
    logdir: Path, tmp_path: Path, capsys
) -> None:
    log = str(logdir / "tiny.mcap")
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    for argv, needle in (
        (["replay", log, "--out", "/proc/x"], "cannot write there"),
        (["replay", log, "--out", str(a_file)], "is a file, not a folder"),
        (["replay", log, log, "--out", str(a_file)], "share the name"),
        (["bench", "--quick", "--out", "/proc/x", "--no-plots"], "cannot write there"),
        (["bench", "--quick", "--out", str(a_file), "--no-plots"], "is a file, not a folder"),
        (["demo", "--out", "/proc/x", "--no-recording"], "cannot write there"),
    ):
        assert main(argv) == 2, argv
        _one_line_error(capsys, needle)
    assert a_file.read_text() == "x"


# ------------------------------------------------------------------ Ctrl-C
def test_ctrl_c_in_a_many_log_replay_is_interrupted_not_ok(logdir: Path, tmp_path: Path) -> None:
    d = tmp_path / "logs"
    d.mkdir()
    for stem, far in (("a", False), ("b", True), ("c", False)):
        (d / f"{stem}.mcap").symlink_to(logdir / "tiny.mcap")
        _write_tasks(d / f"{stem}.tasks.json", far_goal=far)
    out = tmp_path / "run"
    comps = Components(plan=interrupting_plan, perceive=fake_perceive)
    with pytest.raises(KeyboardInterrupt):
        replay_logs([d / "a.mcap", d / "b.mcap", d / "c.mcap"], _cfg(out, record=False),
                    components=comps)
    man = json.loads((out / "manifest.json").read_text())
    assert man["status"] == "interrupted"
    assert [entry["status"] for entry in man["logs"]] == ["ok", "interrupted"]
    assert not (out / "c").exists()  # the run stopped; c never started
    assert json.loads((out / "b" / "manifest.json").read_text())["status"] == "interrupted"


def test_interrupted_demo_stops_without_comparing(tmp_path: Path, monkeypatch, capsys) -> None:
    import eval.runs

    def ctrl_c(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(eval.runs, "replay_logs", ctrl_c)
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--no-recording"]) == 130
    cap = capsys.readouterr()
    assert "interrupted" in cap.err and "Compared with the baseline" not in cap.out
    assert "FAIL" not in cap.out and not (out / "compare.json").exists()


# ------------------------------------------------------------------ check / synth / budget
def test_check_accepts_a_truth_file_as_obstacles(data_dir: Path, capsys) -> None:
    plan = data_dir / "baseline" / "robotx2018_dock" / "plans" / "dock.json"
    truth = data_dir / "logs" / "robotx2018_dock.truth.json"
    assert main(["check", str(plan), "--obstacles", str(truth), "--min-clearance", "1.2"]) == 0
    assert "VALID" in capsys.readouterr().out
    # against the truth with a clearance the plan does not keep, it is a real certificate
    assert main(["check", str(plan), "--obstacles", str(truth), "--min-clearance", "3"]) == 1


def test_check_truth_object_without_polygon_is_one_line(tmp_path: Path, data_dir: Path,
                                                        capsys) -> None:
    bad = tmp_path / "t.truth.json"
    bad.write_text(json.dumps({"obstacles": [{"id": "x"}]}))
    plan = data_dir / "baseline" / "robotx2018_dock" / "plans" / "dock.json"
    assert main(["check", str(plan), "--obstacles", str(bad)]) == 2
    _one_line_error(capsys, "obstacles[0]", "'polygon'")


def test_short_synth_warns_and_its_replay_is_not_a_silent_success(tmp_path: Path,
                                                                  capsys) -> None:
    log = tmp_path / "short.mcap"
    assert main(["synth", "robotx2018-dock", "--duration-s", "1", "--azimuth-step-deg", "4",
                 "-o", str(log)]) == 0
    err = capsys.readouterr().err
    assert "vvplan synth: warning:" in err and "'dock' at t_s 60 s" in err
    assert json.loads((tmp_path / "short.tasks.json").read_text())["requests"] == []
    assert main(["replay", str(log), "--out", str(tmp_path / "run"), "--no-recording"]) == 2
    _one_line_error(capsys, "no requests")


def test_budget_ms_zero_means_no_budget_everywhere(tmp_path: Path, data_dir: Path,
                                                   capsys) -> None:
    from eval.commands._common import budget_ms
    from eval.planning import budget_seconds

    assert budget_ms(0) is None and budget_ms(float("inf")) is None and budget_ms(5) == 5
    assert budget_seconds(0, {}) is None
    scen = data_dir / "scenarios" / "simple_gate.json"
    p0, pn = tmp_path / "zero.json", tmp_path / "none.json"
    assert main(["plan", str(scen), "-o", str(p0), "--budget-ms", "0"]) == 0
    assert main(["plan", str(scen), "-o", str(pn)]) == 0
    a, b = json.loads(p0.read_text()), json.loads(pn.read_text())
    assert a["status"] == b["status"] == "optimal" and a["poses"] == b["poses"]
    capsys.readouterr()
    out = tmp_path / "bench"
    assert main(["bench", "--counts", "5", "--scenarios", "1", "--budget-ms", "0", "--out",
                 str(out), "--no-plots"]) == 0
    rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    assert rows and all(r["budget_ms"] is None for r in rows)
    for argv in (["plan", str(scen), "--budget-ms", "-1"],
                 ["bench", "--quick", "--budget-ms", "-1", "--out", str(tmp_path / "b2")],
                 ["replay", "x.mcap", "--budget-ms", "-1"],
                 ["demo", "--budget-ms", "-1", "--out", str(tmp_path / "d")]):
        capsys.readouterr()
        assert main(argv) == 2, argv
        _one_line_error(capsys, "--budget-ms", "0 = no budget")


# ------------------------------------------------------------------ warnings, ray, info, version
def test_warnings_are_one_concise_line(capsys) -> None:
    with warning_channel("vvplan test"):
        warnings.warn("polygon repaired", UserWarning, stacklevel=1)
        warnings.warn("polygon repaired", UserWarning, stacklevel=1)  # repeated: once
        with np.errstate(divide="warn"):
            np.log(np.zeros(1))
    err = capsys.readouterr().err.splitlines()
    assert err == ["vvplan test: warning: polygon repaired",
                   "vvplan test: warning: divide by zero encountered in log (RuntimeWarning)"]


def test_plan_warning_is_routed_through_the_channel(tmp_path: Path, capsys) -> None:
    scen = {"bounds": [0, 0, 100, 100],
            "obstacles": [[[40, 40], [60, 60], [60, 40], [40, 60]]],  # a bow tie: repaired
            "start": [5, 5, 0], "goal": [95, 95, 0]}
    path = tmp_path / "bowtie.json"
    path.write_text(json.dumps(scen))
    assert main(["plan", str(path), "-o", str(tmp_path / "p.json")]) == 0
    err = capsys.readouterr().err.splitlines()
    warn = [line for line in err if "warning" in line]
    assert len(warn) == 1 and warn[0].startswith("vvplan plan: warning: ")
    assert "self-intersecting polygon repaired" in warn[0]
    assert not any("UserWarning" in line or "warnings.warn" in line for line in err)


def test_unreachable_ray_address_is_one_line(logdir: Path, capsys) -> None:
    addr = f"127.0.0.1:{_closed_port()}"
    assert main(["bench", "--quick", "--executor", "ray", "--address", addr]) == 2
    _one_line_error(capsys, "cannot reach the Ray cluster", addr)
    assert main(["replay", str(logdir / "tiny.mcap"), "--executor", "ray", "--address", addr,
                 "--out", "/tmp/never-written"]) == 2
    _one_line_error(capsys, "cannot reach the Ray cluster")
    assert not Path("/tmp/never-written").exists()
    assert main(["bench", "--quick", "--executor", "ray", "--address", "nohost"]) == 2
    _one_line_error(capsys, "HOST:PORT")


def test_black_hole_ray_address_times_out(monkeypatch) -> None:
    from eval.commands import _common

    def slow(*a, timeout=None, **k):
        assert timeout == 0.2
        raise TimeoutError

    monkeypatch.setattr(socket, "create_connection", slow)
    with pytest.raises(InputError, match="within 0.2 s"):
        _common.check_ray_address("10.255.255.1:6379", timeout_s=0.2)


def test_info_counts_a_log_given_twice_once(logdir: Path, capsys) -> None:
    log = str(logdir / "tiny.mcap")
    assert main(["info", "--json", log]) == 0
    once = json.loads(capsys.readouterr().out)
    assert main(["info", "--json", log, log]) == 0
    cap = capsys.readouterr()
    twice = json.loads(cap.out)
    assert twice["message_count"] == once["message_count"] > 0
    assert "given more than once" in cap.err


def test_version(capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.startswith("vvplan ")
