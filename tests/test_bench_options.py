"""`vvplan bench --option NAME=VALUE`: one PlannerOptions field set on top of --variant, checked
before any work, recorded in the rows, the manifest and the summary."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from eval.bench.runner import TIMING_FIELDS
from eval.cli import main
from planner.types import PlannerOptions

OVERRIDES = {"groups_per_step": 1, "defer_links": False, "vprime_defer_factor": 3.0,
             "termination": "paper"}


def _rows(out: Path) -> list[dict]:
    return [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]


def _argv(options: dict) -> list[str]:
    return [a for k, v in options.items() for a in ("--option", f"{k}={str(v).lower()}")]


def test_option_reaches_the_planner_and_is_recorded(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    import planner.api

    real = planner.api.VVPlanner.plan
    seen: list[PlannerOptions] = []

    def spy(self, *args, **kwargs):
        seen.append(self.params.options)
        return real(self, *args, **kwargs)

    monkeypatch.setattr(planner.api.VVPlanner, "plan", spy)
    out = tmp_path / "o"
    assert main(["bench", "--counts", "0,10", "--scenarios", "1", "--out", str(out),
                 "--no-plots", *_argv(OVERRIDES)]) == 0
    expected = {**PlannerOptions.default().to_json(), **OVERRIDES}
    assert seen and all(o.to_json() == expected for o in seen)
    rows = _rows(out)
    assert len(rows) == 2
    assert all(r["params"]["options"] == expected and r["variant"] == "custom" for r in rows)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["params"]["variant"] == "default"
    assert manifest["params"]["option_overrides"] == OVERRIDES
    assert manifest["params"]["options"] == expected
    config = json.loads((out / "summary.json").read_text())["config"]
    assert config["option_overrides"] == OVERRIDES and config["options"] == expected


def test_options_spelling_out_the_paper_variant_plan_as_it(tmp_path: Path) -> None:
    """Every departure switched off by --option (bool, int, float and str fields) gives the
    --variant paper rows, named "paper"; the last --option for a name wins."""
    paper = PlannerOptions.paper().to_json()
    base = ["bench", "--counts", "0,10", "--scenarios", "1", "--no-plots"]
    assert main([*base, "--out", str(tmp_path / "p"), "--variant", "paper"]) == 0
    assert main([*base, "--out", str(tmp_path / "o"), "--option", "groups_per_step=3",
                 *_argv(paper)]) == 0

    def strip(rows: list[dict]) -> list[dict]:
        return [{k: v for k, v in r.items() if k not in TIMING_FIELDS} for r in rows]

    rows = _rows(tmp_path / "o")
    assert strip(rows) == strip(_rows(tmp_path / "p"))
    assert all(r["variant"] == "paper" for r in rows)


@pytest.mark.parametrize(
    ("argv", "message"),
    [(["--option", "no_such_option=1"], "--option: unknown planner option 'no_such_option'"),
     (["--option", "groups_per_step"], "--option: expected NAME=VALUE"),
     (["--option", "groups_per_step=two"], "--option groups_per_step: expected an integer"),
     (["--option", "groups_per_step=1.5"], "--option groups_per_step: expected an integer"),
     (["--option", "defer_links=yes"], "--option defer_links: expected true or false"),
     (["--option", "smoothing_grace_s=soon"], "--option smoothing_grace_s: expected a number"),
     (["--option", "groups_per_step=0"], "--option groups_per_step: PlannerOptions"),
     (["--option", "termination=never"], "--option termination: PlannerOptions"),
     (["--ablate", "--option", "groups_per_step=1"], "--option does not apply to --ablate")],
)
def test_bad_option_exits_2_before_any_work(argv: list[str], message: str, tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "o"
    assert main(["bench", "--quick", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("vvplan bench: error: ") and message in err, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()
