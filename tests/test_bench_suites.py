"""`vvplan bench --suite NAME -- ARGS`: the benchmarks of scripts/bench_*.py (eval/bench/suite_*.py)
through vvplan, and the scripts as thin wrappers around the same code."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from eval.bench.suites import SUITES
from eval.cli import main
from eval.commands.bench import SUITE_NAMES

REPO = Path(__file__).resolve().parents[1]
DOCK_LOG = REPO / "data" / "logs" / "robotx2018_dock.mcap"


def _noise_rows(path: Path) -> Path:
    rows = [{"scene": "dock", "noise": "ours", "seed": seed, "recall": 1.0, "precision": 1.0,
             "centroid_errors_m": [0.01, 0.02], "median_centroid_error_m": 0.015,
             "containment_rate": 1.0, "max_vertices_by_kind": {"dock": 60, "buoy": 9},
             "x_realtime_perception": 20.0, "gnss_bias_m": 0.01, "phantom_on_track": False,
             "all_valid": True} for seed in (11, 12)]
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return path


def test_suite_names_are_the_registry() -> None:
    assert SUITE_NAMES == tuple(SUITES)


def test_dubins_suite_through_vvplan(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "dubins.jsonl"
    assert main(["bench", "--suite", "dubins", "--", "--goals", "50", "--paths", "3",
                 "--repeats", "1", "--out", str(out)]) == 0
    row = json.loads(out.read_text())
    assert row["bench"] == "dubins" and row["shortest_lengths"]["n"] == 50
    assert {"git_sha", "git", "packages", "machine"} <= row.keys()
    assert "shortest_lengths: 1 start -> 50 goals" in capsys.readouterr().out


def test_noise_matrix_table_through_vvplan_and_the_script(tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    rows = _noise_rows(tmp_path / "runs.jsonl")
    assert main(["bench", "--suite", "noise-matrix", "--", "--from", str(rows)]) == 0
    table = capsys.readouterr().out
    assert "Seeds 11–12 (2 per cell)" in table and "| dock | ours:" in table
    script = subprocess.run([sys.executable, str(REPO / "scripts" / "bench_noise_matrix.py"),
                             "--from", str(rows)], capture_output=True, text=True, check=True,
                            cwd=tmp_path)
    assert script.stdout == table


def test_replay_suite_measures_in_a_child_of_this_tree(tmp_path: Path) -> None:
    """The per-log child process (`python -m eval.bench.suite_replay --child`) runs this source
    tree's code, through vvplan as through the script."""
    out = tmp_path / "replay.jsonl"
    assert main(["bench", "--suite", "replay", "--", str(DOCK_LOG), "--repeat", "1",
                 "--jsonl", str(out)]) == 0
    row = json.loads(out.read_text())
    assert row["bench"] == "replay" and row["scans"] > 0 and row["git_sha"]
    script = subprocess.run([sys.executable, str(REPO / "scripts" / "bench_replay.py"),
                             str(DOCK_LOG), "--repeat", "1"], capture_output=True, text=True,
                            cwd=tmp_path)
    assert script.returncode == 0, script.stderr
    assert "x real time" in script.stdout


@pytest.mark.parametrize(
    ("argv", "message"),
    [(["--suite", "dubins", "--quick"], "--quick does not apply to --suite"),
     (["--suite", "robotx", "--option", "groups_per_step=1"], "--option does not apply to --suite"),
     (["stray"], "unexpected argument 'stray'")],
)
def test_bad_suite_use_exits_2(argv: list[str], message: str,
                               capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err
