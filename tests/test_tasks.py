"""Task files (eval.tasks), topic presets and the task <-> log topic check (eval.job)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from test_replay_logs import write_log

from eval.job import check_topics as _check_topics
from eval.tasks import TaskFileError, load_tasks, task_file_for
from replay import (
    PRESETS,
    Datum,
    LogFormatError,
    MissingTopicError,
    TopicMap,
    guess_preset,
    open_log,
)
from replay.topics import preset_for


def check_topics(spec: Any, reader: Any) -> None:
    _check_topics(spec.topics, reader, tasks_path=spec.path)


DOC: dict[str, Any] = {
    "datum": {"lat": 21.30996, "lon": -157.8901, "alt": 0.0},
    "topics": {
        "lidar": ["/lidar/front/points"],
        "fix": "/gps/fix",
        "imu": "/imu/data",
        "odom": None,
    },
    "params": {"d_min": 1.5, "d_safe": 5.0, "turn_radius": 2.5, "budget_ms": 1000},
    "requests": [
        {"name": "dock", "t_s": 12.5, "goal": [68.25, -342.5, 1.274]},
        {"name": "field", "t_s": 30.0, "start": [0, 0, 0], "waypoints": [[1, 2, 0.5], [3, 4, -1]]},
    ],
    "scene": "robotx2018-dock",
}


def _write(tmp_path: Path, doc: Any, name: str = "log.tasks.json") -> Path:
    p = tmp_path / name
    p.write_text(json.dumps(doc) if not isinstance(doc, str) else doc)
    return p


def test_load_the_design_example(tmp_path: Path) -> None:
    spec = load_tasks(_write(tmp_path, DOC))
    assert spec.datum == Datum(21.30996, -157.8901, 0.0)
    assert spec.topics == TopicMap(
        ("/lidar/front/points",), "/gps/fix", "/imu/data", None, "/tf_static"
    )
    assert spec.params == {"d_min": 1.5, "d_safe": 5.0, "turn_radius": 2.5, "budget_ms": 1000.0}
    dock, field = spec.requests
    assert (dock.name, dock.t_s, dock.goal, dock.start, dock.waypoints) == (
        "dock",
        12.5,
        (68.25, -342.5, 1.274),
        None,
        None,
    )
    assert field.start == (0.0, 0.0, 0.0) and field.waypoints == ((1.0, 2.0, 0.5), (3.0, 4.0, -1.0))
    assert (
        spec.extra == {"scene": "robotx2018-dock"}
        and spec.extrinsics is None
        and spec.source is None
    )


def test_presets_and_defaults(tmp_path: Path) -> None:
    assert load_tasks(_write(tmp_path, {"topics": "vrx", "requests": []})).topics == PRESETS["vrx"]
    spec = load_tasks(_write(tmp_path, {"requests": [{"t_s": 1, "goal": [0, 0, 0]}]}))
    assert (
        spec.topics is None  # no topics: chosen by message type when the log is opened
        and spec.datum is None
        and spec.requests[0].name == "request0"
    )
    spec = load_tasks(_write(tmp_path, {"topics": {"preset": "vrx", "fix": "/my/fix"}}))
    assert spec.topics.fix == "/my/fix" and spec.topics.lidar == PRESETS["vrx"].lidar
    spec = load_tasks(
        _write(
            tmp_path, {"source": "log.mcap", "topics": {"lidar": "/l", "fix": None, "odom": "/o"}}
        )
    )
    assert spec.source == (tmp_path / "log.mcap").resolve() and spec.topics.lidar == ("/l",)


def test_guess_preset() -> None:
    assert guess_preset(PRESETS["vvplan"].required()) == "vvplan"
    assert (
        guess_preset(["/wamv/sensors/lidars/lidar_wamv_sensor/points", "/wamv/sensors/gps/gps/fix"])
        == "vrx"
    )
    assert guess_preset(["/lidar/front/points", "/gps/fix", "/rosout"]) == "vvplan"
    assert guess_preset(["/gps/fix"]) is None and guess_preset([]) is None
    tm = preset_for(["/lidar/front/points", "/lidar/port/points", "/gps/fix", "/tf_static"])
    assert (
        tm is not None
        and tm.lidar == ("/lidar/front/points", "/lidar/port/points")
        and tm.imu is None
    )


@pytest.mark.parametrize(
    ("doc", "field"),
    [
        ("{not json", "line 1 column 2"),
        ([1, 2], "top level"),
        ({"datum": {"lat": 91, "lon": 0}}, "datum.lat"),
        ({"datum": {"lat": "x", "lon": 0}}, "datum.lat"),
        ({"datum": [1, 2]}, "datum"),
        ({"topics": "nope"}, "topics"),
        ({"topics": {"fix": "/gps/fix"}}, "topics.lidar"),
        ({"topics": {"lidar": [], "fix": "/f"}}, "topics.lidar"),
        ({"topics": {"lidar": ["/l"], "fix": None}}, "topics"),
        ({"topics": {"lidar": ["/l"], "fix": "/f", "gps": "/g"}}, "topics.gps"),
        ({"params": {"d_min": -1}}, "params.d_min"),
        ({"params": {"budget_ms": "fast"}}, "params.budget_ms"),
        ({"params": {"budget_ms": -5}}, "params.budget_ms"),
        ({"requests": {"a": 1}}, "requests"),
        ({"requests": [{"name": "a", "goal": [0, 0, 0]}]}, "requests[0].t_s"),
        ({"requests": [{"name": "a", "t_s": -1, "goal": [0, 0, 0]}]}, "requests[0].t_s"),
        ({"requests": [{"name": "a", "t_s": 1}]}, "requests[0]"),
        ({"requests": [{"name": "a", "t_s": 1, "goal": [0, 0]}]}, "requests[0].goal"),
        (
            {"requests": [{"name": "a", "t_s": 1, "goal": [0, 0, float("nan")]}]},
            "requests[0].goal[2]",
        ),
        ({"requests": [{"name": "a", "t_s": 1, "waypoints": []}]}, "requests[0].waypoints"),
        (
            {
                "requests": [
                    {"name": "a", "t_s": 1, "goal": [0, 0, 0]},
                    {"name": "a", "t_s": 2, "goal": [0, 0, 0]},
                ]
            },
            "requests[1].name",
        ),
        ({"extrinsics": {"lidar_a": {"translation": [0, 0]}}}, "extrinsics.lidar_a.translation"),
        (
            {"extrinsics": {"lidar_a": {"translation": [0, 0, 0], "rotation_xyzw": [0, 0, 0, 0]}}},
            "rotation_xyzw",
        ),
    ],
)
def test_bad_task_files_name_file_and_field(tmp_path: Path, doc: Any, field: str) -> None:
    p = _write(tmp_path, doc)
    with pytest.raises(TaskFileError) as exc:
        load_tasks(p)
    msg = str(exc.value)
    assert msg.startswith(str(p)) and field in msg and "\n" not in msg


def test_budget_ms_0_in_a_task_file_means_no_budget(tmp_path: Path) -> None:
    """As `--budget-ms 0`: run to completion."""
    from eval.planning import budget_seconds

    spec = load_tasks(_write(tmp_path, dict(DOC, params={"budget_ms": 0})))
    assert spec.params == {"budget_ms": 0.0}
    assert budget_seconds(None, spec.params) is None


def test_missing_task_file(tmp_path: Path) -> None:
    with pytest.raises(TaskFileError, match="not found"):
        load_tasks(tmp_path / "nope.tasks.json")


def test_task_file_for(tmp_path: Path) -> None:
    log = tmp_path / "run.mcap"
    log.touch()
    assert task_file_for(log) is None
    t = _write(tmp_path, DOC, "run.tasks.json")
    assert task_file_for(log) == t
    bag_dir = tmp_path / "bag2"
    bag_dir.mkdir()
    (bag_dir / "metadata.yaml").touch()
    inner = _write(bag_dir, DOC, "tasks.json")
    assert task_file_for(bag_dir) == inner
    beside = _write(tmp_path, DOC, "bag2.tasks.json")
    assert task_file_for(bag_dir) == beside  # beside the directory wins
    (bag_dir / "bag2_0.mcap").touch()
    assert task_file_for(bag_dir / "bag2_0.mcap") == beside


def test_check_topics(tmp_path: Path) -> None:
    path, _ = write_log(tmp_path / "log", "mcap")
    spec = load_tasks(_write(tmp_path, DOC))
    with open_log(path) as reader:
        check_topics(spec, reader)  # all present
        bad = load_tasks(_write(tmp_path, {**DOC, "topics": "vvplan"}))
        with pytest.raises(MissingTopicError) as exc:
            check_topics(bad, reader)
        msg = str(exc.value)
        assert "/lidar/rear/points" in msg and "the log has: /gps/fix" in msg and str(path) in msg
        assert "preset" not in msg  # it already uses the preset that fits best
        vrx = load_tasks(_write(tmp_path, {**DOC, "topics": "vrx"}))
        with pytest.raises(MissingTopicError, match="/wamv/sensors/gps/gps/fix") as exc:
            check_topics(vrx, reader)
        assert 'matches topic preset "vvplan"' in str(exc.value)
        wrong = load_tasks(
            _write(tmp_path, {**DOC, "topics": {**DOC["topics"], "fix": "/imu/data"}})
        )
        with pytest.raises(LogFormatError, match="/imu/data has type sensor_msgs/msg/Imu"):
            check_topics(wrong, reader)
        ext = {
            "lidar_front": {
                "parent": "base_link",
                "translation": [1, 0, 1],
                "rotation_xyzw": [0, 0, 0, 1],
            }
        }
        no_tf = load_tasks(
            _write(
                tmp_path,
                {**DOC, "topics": {**DOC["topics"], "tf_static": "/none"}, "extrinsics": ext},
            )
        )
        check_topics(no_tf, reader)  # /tf_static is optional (extrinsics may replace it)
    assert load_tasks(_write(tmp_path, {**DOC, "topics": "auto"})).topics is None


def test_vessel_frame_and_request_stamp(tmp_path: Path) -> None:
    assert (
        PRESETS["vrx"].vessel_frame == "wamv/base_link"
        and PRESETS["vvplan"].vessel_frame == "base_link"
    )
    spec = load_tasks(
        _write(tmp_path, {**DOC, "topics": {**DOC["topics"], "vessel_frame": "hull"}})
    )
    assert spec.topics.vessel_frame == "hull"
    assert spec.requests[0].stamp_ns(1_000_000_000) == 1_000_000_000 + 12_500_000_000


def test_static_tf_for_task(tmp_path: Path) -> None:
    from replay import LogError, StaticTf

    path, _ = write_log(tmp_path / "log", "mcap")
    ext = {
        "lidar_front": {
            "parent": "base_link",
            "translation": [9, 0, 0],
            "rotation_xyzw": [0, 0, 0, 1],
        }
    }
    with open_log(path) as reader:
        plain = StaticTf.for_log(reader)
        assert plain.lookup("base_link", "lidar_front")[0, 3] == 1.5
        over = StaticTf.for_log(reader, extrinsics=ext)
        assert over.lookup("base_link", "lidar_front")[0, 3] == 9.0 and "gps" in over.frames
        none = StaticTf.for_log(reader, topic="/nope")
        assert not none.frames
        with pytest.raises(LogError, match="extrinsics"):
            none.lookup("base_link", "lidar_front")


def test_request_params_override(tmp_path) -> None:
    import json

    from eval.tasks import load_tasks

    doc = {
        "topics": "vvplan",
        "params": {"d_min": 1.5, "d_safe": 5.0},
        "requests": [
            {"name": "dock", "t_s": 1.0, "goal": [0, 0, 0], "params": {"d_min": 1.4}},
            {"name": "plain", "t_s": 2.0, "goal": [1, 0, 0]},
        ],
    }
    p = tmp_path / "t.tasks.json"
    p.write_text(json.dumps(doc))
    spec = load_tasks(p)
    assert spec.requests[0].params == {"d_min": 1.4}
    assert spec.requests[1].params == {}
    doc["requests"][0]["params"] = {"d_min": -1}
    p.write_text(json.dumps(doc))
    import pytest

    with pytest.raises(TaskFileError, match=r"requests\[0\]\.params\.d_min"):
        load_tasks(p)
