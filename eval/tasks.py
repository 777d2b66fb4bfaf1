"""Replay task files: which topics carry what, and when to plan to where (DESIGN.md "Replay tasks").

```json
{"source": "robotx2018_dock.mcap",                       # optional, relative to the task file
 "datum": {"lat": 21.30996, "lon": -157.8901, "alt": 0.0},  # optional: default = first GPS fix
 "topics": {"lidar": ["/lidar/front/points"], "fix": "/gps/fix", "imu": "/imu/data",
            "odom": null, "tf_static": "/tf_static"},   # or a preset name: "vvplan" | "vrx",
                                                         # or {"preset": "vrx", "fix": "/my/fix"},
                                                         # or "auto" / left out: by message type
 "vessel_frame": "wamv/base_link",                       # optional, else found in /tf_static
 "params": {"d_min": 1.5, "d_safe": 5.0, "turn_radius": 2.5, "budget_ms": 1000},
 "extrinsics": {"lidar_front": {"parent": "base_link", "translation": [1.5, 0, 1.2],
                                "rotation_xyzw": [0, 0, 0, 1]}},   # optional, else /tf_static
 "requests": [{"name": "dock", "t_s": 12.5, "goal": [68.25, -342.5, 1.274]},
              {"name": "field", "t_s": 30.0, "start": [0, 0, 0], "waypoints": [[x, y, h], ...]}]}
```
Poses are [x_m, y_m, heading_rad] in local ENU about the datum. `t_s` is seconds after the first
message of the log. A request may carry its own `"params"` (same keys), which override the task's
for that request only (e.g. a docking d_min). Unknown top-level keys are kept in `TaskSpec.extra`. Every problem raises
TaskFileError naming the file, the field and what to do.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from replay.errors import LogError
from replay.topics import TopicMap


class TaskFileError(LogError):
    """A task file is missing, malformed, or refers to something that does not exist (a
    LogError, so the CLI reports it in one line with exit 2)."""


if TYPE_CHECKING:
    from replay.types import Datum

Pose3 = tuple[float, float, float]
KNOWN_KEYS = {"source", "datum", "topics", "params", "requests", "extrinsics", "vessel_frame"}
LOG_SUFFIXES = (".mcap", ".bag", ".db3")


@dataclass(frozen=True)
class Request:
    """One planning request at `t_s` seconds after the log start: to `goal`, or pairwise through
    `waypoints`; `start` defaults to the vessel pose at t_s."""

    name: str
    t_s: float
    goal: Pose3 | None = None
    start: Pose3 | None = None
    waypoints: tuple[Pose3, ...] | None = None
    params: dict[str, float] = field(default_factory=dict)   # overrides the task's params

    def stamp_ns(self, log_start_ns: int) -> int:
        """The log time of this request: t_s after the log's first message."""
        return int(log_start_ns) + int(round(self.t_s * 1e9))


@dataclass(frozen=True)
class TaskSpec:
    """A parsed task file. `params` holds numbers only (d_min, d_safe, turn_radius, budget_ms...)."""

    source: Path | None
    datum: Datum | None
    topics: TopicMap | None  # None: choose by message type (`replay.topics.choose_topics`)
    params: dict[str, float]
    requests: tuple[Request, ...]
    extrinsics: dict[str, Any] | None
    extra: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None
    vessel_frame: str | None = None  # None: the topics' preset's, else found in the static tree


class _Ctx:
    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, where: str, what: str) -> TaskFileError:
        return TaskFileError(f"{self.path}: {where}: {what}")


def _number(
    ctx: _Ctx, where: str, v: Any, *, positive: bool = False, nonneg: bool = False
) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise ctx.fail(where, f"expected a finite number, got {json.dumps(v)}")
    x = float(v)
    if positive and x <= 0:
        raise ctx.fail(where, f"must be > 0, got {x:g}")
    if nonneg and x < 0:
        raise ctx.fail(where, f"must be >= 0, got {x:g}")
    return x


def _pose(ctx: _Ctx, where: str, v: Any) -> Pose3:
    if not isinstance(v, (list, tuple)) or len(v) != 3:
        raise ctx.fail(where, f"expected [x_m, y_m, heading_rad], got {json.dumps(v)}")
    x, y, h = (_number(ctx, f"{where}[{i}]", c) for i, c in enumerate(v))
    return (x, y, h)


def _topic(ctx: _Ctx, where: str, v: Any, *, optional: bool = True) -> str | None:
    if v is None and optional:
        return None
    if not isinstance(v, str) or not v.strip():
        raise ctx.fail(
            where,
            f"expected a topic name string{' or null' if optional else ''}, got {json.dumps(v)}",
        )
    return v.strip()


def _topics(ctx: _Ctx, v: Any) -> TopicMap | None:
    from replay.topics import PRESETS

    def preset(name: Any, where: str) -> TopicMap:
        if not isinstance(name, str) or name not in PRESETS:
            raise ctx.fail(
                where,
                f"unknown topic preset {json.dumps(name)}; use one of {', '.join(sorted(PRESETS))} "
                '(or "auto": by message type)',
            )
        return PRESETS[name]

    if v is None or v == "auto":
        return None
    if isinstance(v, str):
        return preset(v, "topics")
    if not isinstance(v, dict):
        raise ctx.fail(
            "topics", "expected an object {lidar, fix, imu, odom, tf_static} or a preset name"
        )
    base = preset(v["preset"], "topics.preset") if "preset" in v else None
    unknown = set(v) - {"preset", "lidar", "fix", "imu", "odom", "tf_static", "vessel_frame"}
    if unknown:
        raise ctx.fail(
            f"topics.{sorted(unknown)[0]}",
            "unknown key; allowed: lidar, fix, imu, odom, tf_static, vessel_frame, preset",
        )
    if "lidar" in v:
        raw = v["lidar"]
        items = [raw] if isinstance(raw, str) else raw
        if not isinstance(items, list) or not items:
            raise ctx.fail("topics.lidar", "expected a non-empty list of topic names")
        lidar = tuple(
            _topic(ctx, f"topics.lidar[{i}]", t, optional=False) or "" for i, t in enumerate(items)
        )
    elif base is not None:
        lidar = base.lidar
    else:
        raise ctx.fail(
            "topics.lidar", "missing; list the lidar PointCloud2 topics (or give a preset)"
        )

    def role(name: str) -> str | None:
        if name in v:
            return _topic(ctx, f"topics.{name}", v[name])
        return getattr(base, name) if base is not None else None

    fix, imu, odom = role("fix"), role("imu"), role("odom")
    tf_static = (
        _topic(ctx, "topics.tf_static", v["tf_static"], optional=False)
        if "tf_static" in v
        else (base.tf_static if base is not None else "/tf_static")
    )
    if fix is None and odom is None:
        raise ctx.fail("topics", 'needs a pose source: set "fix" (NavSatFix) or "odom" (Odometry)')
    vessel_frame = (
        _topic(ctx, "topics.vessel_frame", v["vessel_frame"], optional=False)
        if "vessel_frame" in v
        else (base.vessel_frame if base is not None else None)
    )
    return TopicMap(
        lidar=lidar,
        fix=fix,
        imu=imu,
        odom=odom,
        tf_static=tf_static or "/tf_static",
        vessel_frame=vessel_frame,
    )


def _datum(ctx: _Ctx, v: Any) -> Datum | None:
    from replay.types import Datum

    if v is None:
        return None
    if not isinstance(v, dict) or "lat" not in v or "lon" not in v:
        raise ctx.fail("datum", 'expected {"lat": deg, "lon": deg, "alt": m} (or leave it out)')
    lat = _number(ctx, "datum.lat", v["lat"])
    lon = _number(ctx, "datum.lon", v["lon"])
    alt = _number(ctx, "datum.alt", v.get("alt", 0.0))
    if not -90.0 <= lat <= 90.0:
        raise ctx.fail("datum.lat", f"{lat:g} is not a latitude in [-90, 90] degrees")
    if not -180.0 <= lon <= 360.0:
        raise ctx.fail("datum.lon", f"{lon:g} is not a longitude in degrees")
    return Datum(lat, lon, alt)


def _params(ctx: _Ctx, v: Any, where: str = "params") -> dict[str, float]:
    if v is None:
        return {}
    if not isinstance(v, dict):
        raise ctx.fail(where, 'expected an object of numbers, e.g. {"d_min": 1.5}')
    out: dict[str, float] = {}
    for k, x in v.items():
        positive = k in ("d_min", "d_safe", "turn_radius")
        # budget_ms 0 = no budget, run to completion (as `--budget-ms 0`)
        out[str(k)] = _number(ctx, f"{where}.{k}", x, positive=positive,
                              nonneg=k == "budget_ms")
    return out


def _requests(ctx: _Ctx, v: Any) -> tuple[Request, ...]:
    if v is None:
        return ()
    if not isinstance(v, list):
        raise ctx.fail("requests", "expected a list of requests")
    out: list[Request] = []
    names: set[str] = set()
    for i, r in enumerate(v):
        where = f"requests[{i}]"
        if not isinstance(r, dict):
            raise ctx.fail(where, "expected an object {name, t_s, goal | waypoints}")
        name = r.get("name", f"request{i}")
        if not isinstance(name, str) or not name:
            raise ctx.fail(f"{where}.name", "expected a non-empty string")
        if name in names:
            raise ctx.fail(
                f"{where}.name", f"duplicate request name {name!r}; names must be unique"
            )
        names.add(name)
        if "t_s" not in r:
            raise ctx.fail(
                f"{where}.t_s", "missing; give the planning time in seconds after the log start"
            )
        t_s = _number(ctx, f"{where}.t_s", r["t_s"], nonneg=True)
        goal = _pose(ctx, f"{where}.goal", r["goal"]) if r.get("goal") is not None else None
        start = _pose(ctx, f"{where}.start", r["start"]) if r.get("start") is not None else None
        wps = None
        if r.get("waypoints") is not None:
            if not isinstance(r["waypoints"], list) or not r["waypoints"]:
                raise ctx.fail(
                    f"{where}.waypoints", "expected a non-empty list of [x_m, y_m, heading_rad]"
                )
            wps = tuple(
                _pose(ctx, f"{where}.waypoints[{j}]", w) for j, w in enumerate(r["waypoints"])
            )
        if goal is None and wps is None:
            raise ctx.fail(where, 'needs a "goal" [x_m, y_m, heading_rad] or "waypoints"')
        rparams = _params(ctx, r.get("params"), f"{where}.params")
        out.append(
            Request(name=name, t_s=t_s, goal=goal, start=start, waypoints=wps, params=rparams)
        )
    return tuple(out)


def _extrinsics(ctx: _Ctx, v: Any) -> dict[str, Any] | None:
    if v is None:
        return None
    if not isinstance(v, dict):
        raise ctx.fail("extrinsics", "expected {child_frame: {parent, translation, rotation_xyzw}}")
    for child, e in v.items():
        where = f"extrinsics.{child}"
        if not isinstance(e, dict):
            raise ctx.fail(
                where, 'expected {"parent", "translation": [x,y,z], "rotation_xyzw": [x,y,z,w]}'
            )
        t = e.get("translation")
        if not isinstance(t, list) or len(t) != 3:
            raise ctx.fail(f"{where}.translation", "expected [x_m, y_m, z_m]")
        for i, c in enumerate(t):
            _number(ctx, f"{where}.translation[{i}]", c)
        if "rotation_xyzw" in e:
            q = e["rotation_xyzw"]
            if not isinstance(q, list) or len(q) != 4:
                raise ctx.fail(f"{where}.rotation_xyzw", "expected [qx, qy, qz, qw]")
            qs = [_number(ctx, f"{where}.rotation_xyzw[{i}]", c) for i, c in enumerate(q)]
            if sum(c * c for c in qs) < 1e-12:
                raise ctx.fail(
                    f"{where}.rotation_xyzw", "zero quaternion; use [0, 0, 0, 1] for no rotation"
                )
        elif "rpy_rad" in e:
            r = e["rpy_rad"]
            if not isinstance(r, list) or len(r) != 3:
                raise ctx.fail(f"{where}.rpy_rad", "expected [roll_rad, pitch_rad, yaw_rad]")
            for i, c in enumerate(r):
                _number(ctx, f"{where}.rpy_rad[{i}]", c)
        parent = e.get("parent", "base_link")
        if not isinstance(parent, str) or not parent:
            raise ctx.fail(f"{where}.parent", "expected a frame name")
    return dict(v)


def load_tasks(path: str | Path) -> TaskSpec:
    """Parse and validate a task file (format in the module docstring)."""
    p = Path(path)
    ctx = _Ctx(p)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise TaskFileError(
            f"{p}: task file not found; pass --tasks or put <log>.tasks.json beside the log"
        ) from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise TaskFileError(f"{p}: cannot read the task file ({exc})") from exc
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise TaskFileError(
            f"{p}: line {exc.lineno} column {exc.colno}: invalid JSON ({exc.msg})"
        ) from exc
    if not isinstance(doc, dict):
        raise ctx.fail("(top level)", "expected a JSON object")
    source = None
    if doc.get("source") is not None:
        if not isinstance(doc["source"], str):
            raise ctx.fail("source", "expected the log path as a string")
        source = (
            (p.parent / doc["source"]).resolve()
            if not Path(doc["source"]).is_absolute()
            else Path(doc["source"])
        )
    return TaskSpec(
        source=source,
        datum=_datum(ctx, doc.get("datum")),
        topics=_topics(ctx, doc.get("topics")),
        params=_params(ctx, doc.get("params")),
        requests=_requests(ctx, doc.get("requests")),
        extrinsics=_extrinsics(ctx, doc.get("extrinsics")),
        extra={k: v for k, v in doc.items() if k not in KNOWN_KEYS},
        path=p,
        vessel_frame=(_topic(ctx, "vessel_frame", doc["vessel_frame"])
                      if doc.get("vessel_frame") is not None else None),
    )


def task_file_for(log_path: str | Path) -> Path | None:
    """The task file beside a log by convention: `<log stem>.tasks.json` (suffix .mcap/.bag/.db3
    stripped); for a ROS2 bag directory `<dir>.tasks.json` or `<dir>/tasks.json`. None if absent."""
    p = Path(log_path)
    candidates: list[Path] = []
    if p.is_dir():
        candidates += [p.with_name(p.name + ".tasks.json"), p / "tasks.json"]
    else:
        stem = p.name[: -len(p.suffix)] if p.suffix in LOG_SUFFIXES else p.name
        candidates.append(p.with_name(stem + ".tasks.json"))
        if p.parent.joinpath("metadata.yaml").is_file():  # a file inside a ROS2 bag directory
            candidates += [
                p.parent.with_name(p.parent.name + ".tasks.json"),
                p.parent / "tasks.json",
            ]
    return next((c for c in candidates if c.is_file()), None)
