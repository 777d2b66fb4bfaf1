"""Scenario and plan formats: round trips, deterministic bytes, one-line validation errors."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from eval.errors import InputError
from eval.formats.plans import (
    load_obstacles,
    load_plan,
    load_scenario,
    obstacles_from_json,
    save_scenario,
    scenario_from_json,
    validate_plan_json,
    write_plan,
)
from planner.types import PlanResult, PlanStatus

SQUARE = [[10, 10], [14, 10], [14, 14], [10, 14]]


def base() -> dict[str, Any]:
    return {"bounds": [0, 0, 50, 40], "obstacles": [SQUARE, [[30, 5], [33, 5], [31, 9]]],
            "start": [2, 2, 0.0], "goal": [45, 35, 1.5],
            "turn_radius": 2.5, "d_min": 1.5, "d_safe": 5.0}


def good_plan() -> dict[str, Any]:
    res = PlanResult(status=PlanStatus.OPTIMAL, cost=1.0,
                     poses=np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]]),
                     first_path_s=0.01, total_s=0.02, stats={"nodes": 4, "edges": 3})
    return res.to_json()


# --- scenario ---------------------------------------------------------------------------------

def test_shipped_scenarios_round_trip(data_dir: Path, tmp_path: Path) -> None:
    files = sorted((data_dir / "scenarios").glob("simple_*.json"))
    assert len(files) >= 3
    for f in files:
        sc = load_scenario(f)
        assert sc.source == str(f)
        again = scenario_from_json(json.loads(json.dumps(sc.to_json())))
        assert again.to_json() == sc.to_json()
        out = tmp_path / f.name
        save_scenario(sc, out)
        assert out.read_bytes() == f.read_bytes()      # shipped files are in canonical form


def test_scenario_fields_defaults_extra_and_key_order() -> None:
    obj = base()
    del obj["d_safe"], obj["turn_radius"], obj["d_min"]
    obj["zz_note"] = {"why": "kept"}
    obj["name"] = "x"
    sc = scenario_from_json(obj, source="s.json")
    assert sc.params.d_min_m == 1.5 and sc.params.d_safe_m == 5.0 and sc.params.turn_radius_m == 2.5
    assert sc.bounds == (0.0, 0.0, 50.0, 40.0)
    assert sc.start.as_tuple() == (2.0, 2.0, 0.0)
    assert len(sc.obstacles) == 2 and sc.obstacles[0].area == pytest.approx(16.0)
    assert sc.extra == {"zz_note": {"why": "kept"}, "name": "x"}
    assert list(sc.to_json()) == ["bounds", "obstacles", "start", "goal", "turn_radius", "d_min",
                                  "d_safe", "zz_note", "name"]


def test_params_object_fallback() -> None:
    obj = base()
    del obj["d_min"], obj["turn_radius"]
    obj["params"] = {"d_min": 2.0, "turn_radius": 4.0, "budget_ms": 100}
    sc = scenario_from_json(obj)
    assert (sc.params.d_min_m, sc.params.turn_radius_m, sc.params.d_safe_m) == (2.0, 4.0, 5.0)
    obj["params"]["d_min"] = "x"
    with pytest.raises(InputError, match=r"params.d_min: expected a number"):
        scenario_from_json(obj)


def test_closing_point_optional() -> None:
    a = base()
    b = base()
    b["obstacles"][0] = [*SQUARE, SQUARE[0]]
    assert scenario_from_json(a).to_json() == scenario_from_json(b).to_json()


def test_save_scenario_deterministic(tmp_path: Path) -> None:
    sc = scenario_from_json(base())
    save_scenario(sc, tmp_path / "a.json")
    save_scenario(scenario_from_json(base()), tmp_path / "b.json")
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()
    assert load_scenario(tmp_path / "a.json").to_json() == sc.to_json()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "b.json"]   # no temp left


def test_self_intersecting_polygon_repaired_keeping_all_parts() -> None:
    obj = base()
    obj["obstacles"] = [[[20, 20], [24, 24], [24, 20], [20, 24]]]      # bow tie
    with pytest.warns(UserWarning, match=r"obstacles\[0\]: self-intersecting polygon repaired "
                                         r"into 2 part"):
        sc = scenario_from_json(obj, source="bow.json")
    assert len(sc.obstacles) == 2
    assert all(p.is_valid for p in sc.obstacles)
    assert sum(p.area for p in sc.obstacles) == pytest.approx(8.0)


def _mut(path: str, value: Any) -> dict[str, Any]:
    obj = base()
    if value is _DELETE:
        del obj[path]
        return obj
    target: Any = obj
    keys = path.split(".")
    for k in keys[:-1]:
        target = target[int(k)] if isinstance(target, list) else target[k]
    last = keys[-1]
    if isinstance(target, list):
        target[int(last)] = value
    else:
        target[last] = value
    return obj


_DELETE = object()


@pytest.mark.parametrize(
    "obj,field,words",
    [
        (_mut("bounds", _DELETE), "bounds", "missing key"),
        (_mut("start", _DELETE), "start", "missing key"),
        (_mut("bounds", [0, 0, 1]), "bounds", "[xmin, ymin, xmax, ymax]"),
        (_mut("bounds", "0 0 1 1"), "bounds", "got a string"),
        (_mut("bounds", [0, 0, 50, float("nan")]), "bounds[3]", "finite"),
        (_mut("bounds", [0, 0, 50, float("inf")]), "bounds[3]", "finite"),
        (_mut("bounds", [10, 0, 5, 40]), "bounds", "xmin < xmax"),
        (_mut("obstacles", {"a": 1}), "obstacles", "list of polygon rings"),
        (_mut("obstacles", [[[0, 0], [1, 1]]]), "obstacles[0]", "2 distinct vertices"),
        (_mut("obstacles", [[[0, 0], [1, 1], [0, 0], [1, 1]]]), "obstacles[0]", "distinct"),
        (_mut("obstacles", [[[0, 0], [1, 1], [2, 2]]]), "obstacles[0]", "zero area"),
        (_mut("obstacles", [[[0, 0], [1, "a"], [2, 0]]]), "obstacles[0][1][1]", "number"),
        (_mut("obstacles", [[[0, 0], [1, 0, 3], [2, 1]]]), "obstacles[0][1]", "[x, y]"),
        (_mut("obstacles", [5]), "obstacles[0]", "ring"),
        (_mut("start", [2, 2]), "start", "[x, y, heading_rad]"),
        (_mut("start", [True, 2, 0]), "start[0]", "boolean"),
        (_mut("goal", [45, 35, float("nan")]), "goal[2]", "finite"),
        (_mut("start", [-1, 2, 0]), "start", "outside bounds"),
        (_mut("goal", [45, 41, 0]), "goal", "outside bounds"),
        (_mut("goal", [12, 12, 0]), "goal", "inside obstacle 0"),
        (_mut("start", [31, 6, 0]), "start", "inside obstacle 1"),
        (_mut("start", [10, 12, 0]), "start", "inside obstacle 0"),      # on the boundary
        (_mut("d_min", 5.0), "d_min", "smaller than d_safe"),
        (_mut("d_min", 6.0), "d_min", "smaller than d_safe"),
        (_mut("d_min", 0.0), "d_min", "> 0"),
        (_mut("d_min", -1.0), "d_min", "> 0"),
        (_mut("turn_radius", 0), "turn_radius", "> 0"),
        (_mut("turn_radius", "2.5"), "turn_radius", "number"),
        (_mut("d_safe", None), "d_safe", "got null"),
        ([1, 2], None, "JSON object"),
    ],
)
def test_scenario_errors_name_file_and_field(obj: Any, field: str | None, words: str) -> None:
    with pytest.raises(InputError) as ei:
        scenario_from_json(obj, source="bad.json")
    msg = str(ei.value)
    assert msg.startswith("bad.json: "), msg
    assert "\n" not in msg
    if field is not None:
        assert ei.value.field == field, msg
        assert msg.startswith(f"bad.json: {field}: "), msg
    assert words in msg, msg


def test_load_scenario_file_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        load_scenario(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"bounds": [0, 0, 1, 1],\n "obstacles": [}')
    with pytest.raises(InputError, match=r"bad.json: not valid JSON \(line 2 column"):
        load_scenario(bad)


def test_load_obstacles(tmp_path: Path) -> None:
    f = tmp_path / "o.json"
    f.write_text(json.dumps(base()))
    assert len(load_obstacles(f)) == 2
    assert len(obstacles_from_json([SQUARE], source="x")) == 1
    with pytest.raises(InputError, match="missing key 'obstacles'"):
        obstacles_from_json({"bounds": []}, source="x")


# --- plan ------------------------------------------------------------------------------------

def test_plan_round_trip_and_deterministic_bytes(tmp_path: Path) -> None:
    plan = good_plan()
    plan["request"] = {"name": "dock"}             # extra keys are kept
    write_plan(tmp_path / "p.json", plan)
    write_plan(tmp_path / "q.json", copy.deepcopy(plan))
    assert (tmp_path / "p.json").read_bytes() == (tmp_path / "q.json").read_bytes()
    assert load_plan(tmp_path / "p.json") == plan
    # numpy arrays and scalars write the same bytes as plain lists and floats
    arr = dict(plan, poses=np.asarray(plan["poses"]), cost=np.float64(plan["cost"]))
    arr["stats"] = {k: np.int64(v) for k, v in plan["stats"].items()}
    write_plan(tmp_path / "r.json", arr)
    assert (tmp_path / "r.json").read_bytes() == (tmp_path / "p.json").read_bytes()
    text = (tmp_path / "p.json").read_text()
    assert text.count("\n") > len(plan["poses"]) + len(plan)   # one pose per line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.json", "q.json", "r.json"]


def test_write_plan_atomic_on_error(tmp_path: Path) -> None:
    f = tmp_path / "sub" / "p.json"
    write_plan(f, good_plan())
    before = f.read_bytes()
    with pytest.raises(ValueError):
        write_plan(f, dict(good_plan(), cost=math.nan))
    assert f.read_bytes() == before
    assert [p.name for p in f.parent.iterdir()] == ["p.json"]


def test_no_path_plan_is_valid_structure() -> None:
    plan = {"status": "no_path", "cost": None, "poses": [], "timing": {"first_path_s": None,
                                                                         "total_s": 0.1}}
    assert validate_plan_json(plan, source="p.json") is plan


@pytest.mark.parametrize(
    "change,field,words",
    [
        ({"status": _DELETE}, "status", "missing key"),
        ({"poses": _DELETE}, "poses", "missing key"),
        ({"status": "done"}, "status", "unknown status"),
        ({"cost": "12"}, "cost", "number or null"),
        ({"cost": -1.0}, "cost", ">= 0"),
        ({"cost": float("inf")}, "cost", "finite"),
        ({"poses": "abc"}, "poses", "list of"),
        ({"poses": [[0, 0, 0], [1, 2]]}, "poses[1]", "[x, y, heading_rad]"),
        ({"poses": [[0, 0, 0], [1, "a", 2]]}, "poses[1]", "[x, y, heading_rad]"),
        ({"poses": [[0, 0, 0], [1, 1, float("nan")]]}, "poses[1]", "non-finite"),
        ({"timing": [1]}, "timing", "object"),
        ({"timing": {"total_s": "x"}}, "timing.total_s", "number"),
        ({"stats": {"nodes": "many"}}, "stats.nodes", "number"),
        ({"iterations": [{"t_s": -1}]}, "iterations[0].t_s", ">= 0"),
        ({"iterations": [3]}, "iterations[0]", "object"),
    ],
)
def test_plan_errors(change: dict[str, Any], field: str, words: str) -> None:
    plan = good_plan()
    for k, v in change.items():
        if v is _DELETE:
            del plan[k]
        else:
            plan[k] = v
    with pytest.raises(InputError) as ei:
        validate_plan_json(plan, source="p.json")
    msg = str(ei.value)
    assert msg.startswith(f"p.json: {field}: "), msg
    assert words in msg, msg
    assert "\n" not in msg


def test_load_plan_not_an_object(tmp_path: Path) -> None:
    f = tmp_path / "p.json"
    f.write_text("[1, 2]")
    with pytest.raises(InputError, match="expected a JSON object"):
        load_plan(f)
