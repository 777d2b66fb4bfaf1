"""`vvplan bench --peer ompl` (issue 13, part 7): OMPL BIT* (Dubins space) on the same
scenarios in the same run; its paths are certified like vvplan's."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from eval.bench.scenarios import random_scenario
from eval.cli import main

LEGS = Path(__file__).parent / "data" / "field_legs"


def test_bench_peer_ompl_rows_and_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                        ) -> None:
    from eval.formats.plans import save_scenario

    files = []
    for i, n in enumerate((0, 20)):
        p = tmp_path / f"s{i}.json"
        save_scenario(random_scenario(n, seed=i), p)
        files += ["--scenario-file", str(p)]
    files += ["--scenario-file", str(LEGS / "field_leg9.json")]
    out = tmp_path / "o"
    assert main(["bench", *files, "--peer", "ompl", "--budget-ms", "60", "--check",
                 "--no-plots", "--out", str(out)]) == 0
    rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    peer = [json.loads(x) for x in (out / "peer_ompl.jsonl").read_text().splitlines()]
    assert len(peer) == len(rows) == 3
    assert all(r["d_safe_share"] is None or 0.0 <= r["d_safe_share"] <= 1.0 for r in rows)
    for r in peer:
        assert r["planner"] == "ompl_bitstar" and r["check_ok"], r
        assert r["total_s"] >= 0.06 * 0.9        # BIT* runs for the whole budget
        if r["found"]:
            assert r["cost"] > 0 and 0 <= r["first_path_s"] <= r["total_s"]
    assert peer[0]["found"]                     # no obstacles: found within 60 ms
    manifest = json.loads((out / "manifest.json").read_text())
    assert "peer_ompl.jsonl" in json.dumps(manifest)
    text = capsys.readouterr().out
    assert "ompl BIT*" in text and "vvplan" in text


def test_bench_peer_refuses_ablate(tmp_path: Path) -> None:
    assert main(["bench", "--ablate", "--peer", "ompl", "--out", str(tmp_path / "o")]) == 2
