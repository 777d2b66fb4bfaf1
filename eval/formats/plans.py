"""Scenario and plan interchange formats (DESIGN.md "Interchange formats"), with validation.

Scenario (input of `vvplan plan` / `vvplan check`)::

    {"bounds": [xmin, ymin, xmax, ymax],
     "obstacles": [[[x, y], [x, y], ...], ...],      # exterior rings, closing point optional
     "start": [x, y, heading_rad], "goal": [x, y, heading_rad],
     "turn_radius": 2.5, "d_min": 1.5, "d_safe": 5.0}

The three parameter keys are optional: when absent they are read from a "params" object if
there is one (the plans written by `vvplan replay` embed their scenario that way), else the
paper's defaults d_min = 1.5 m, d_safe = 5 m, r = 2.5 m apply. Any other key is kept verbatim
in `Scenario.extra` and written back after the known keys. Obstacles are exterior rings: holes
of polygons built in code are not written by `Scenario.to_json`. Plan (output of `vvplan plan`)::

    {"status": "optimal" | "interrupted" | "no_path" (| "smoothing_failed" | "invalid_start" | "invalid_goal"),
     "cost": 123.4 | null, "poses": [[x, y, heading_rad], ...],
     "timing": {"first_path_s": ..., "total_s": ...}, "stats": {...}, "iterations": [...]}

Every problem is one `InputError` line: '<file>: <field>: what is wrong; what to do'.
Files are written deterministically (same value -> same bytes: fixed key order, repr floats,
one pose / obstacle per line) and atomically (temporary file in the same directory + rename).
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Polygon

from eval.errors import InputError
from planner.types import PlannerParams, PlanStatus, Pose2D

__all__ = [
    "PLAN_STATUSES",
    "Scenario",
    "load_obstacles",
    "load_plan",
    "load_scenario",
    "obstacles_from_json",
    "save_scenario",
    "scenario_from_json",
    "validate_plan_json",
    "write_plan",
]

_SCENARIO_KEYS = ("bounds", "obstacles", "start", "goal", "turn_radius", "d_min", "d_safe")
_DEFAULTS = PlannerParams()
PLAN_STATUSES: tuple[str, ...] = tuple(s.value for s in PlanStatus)


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _number(v: Any, *, source: str, fld: str, what: str = "a number") -> float:
    if not _is_number(v):
        raise InputError(f"expected {what}, got {_kind(v)}; write {what}", path=source, field=fld)
    f = float(v)
    if not math.isfinite(f):
        raise InputError(f"expected a finite number, got {v!r}; write a finite number",
                         path=source, field=fld)
    return f


def _kind(v: Any) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, str):
        return f"a string {v!r}" if len(v) <= 20 else "a string"
    if isinstance(v, (list, tuple)):
        return f"a list of {len(v)}"
    if isinstance(v, dict):
        return "an object"
    return repr(v) if _is_number(v) else type(v).__name__


def _numbers(v: Any, n: int, *, source: str, fld: str, what: str) -> tuple[float, ...]:
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise InputError(f"expected {what}, got {_kind(v)}; write {what}", path=source, field=fld)
    return tuple(_number(x, source=source, fld=f"{fld}[{i}]") for i, x in enumerate(v))


def _pose(v: Any, *, source: str, fld: str) -> Pose2D:
    x, y, h = _numbers(v, 3, source=source, fld=fld, what="[x, y, heading_rad]")
    return Pose2D(x, y, h)


def _polygon_parts(ring: Any, *, source: str, fld: str) -> list[Polygon]:
    """One obstacle ring -> valid polygon(s). Self-intersections are repaired by
    shapely.make_valid (all polygonal parts kept, holes filled) with a one-line warning."""
    if not isinstance(ring, (list, tuple)):
        raise InputError(f"expected a ring [[x, y], ...], got {_kind(ring)}; write the polygon's "
                         "exterior ring as a list of [x, y] points", path=source, field=fld)
    pts = np.array([_numbers(p, 2, source=source, fld=f"{fld}[{i}]", what="[x, y]")
                    for i, p in enumerate(ring)], dtype=np.float64).reshape(-1, 2)
    if len(pts) >= 2 and np.array_equal(pts[0], pts[-1]):
        pts = pts[:-1]                                     # closing point is optional
    if len(np.unique(pts, axis=0)) < 3:
        raise InputError(f"polygon has {len(np.unique(pts, axis=0))} distinct vertices; an "
                         "obstacle needs at least 3", path=source, field=fld)
    poly = Polygon(pts)
    if poly.is_valid and poly.area > 0.0:
        return [poly]
    repaired = shapely.make_valid(poly)
    parts = [g for g in shapely.get_parts(repaired)
             if isinstance(g, Polygon) and g.area > 0.0]
    if not parts:
        raise InputError("polygon has zero area (its vertices are collinear); give at least 3 "
                         "non-collinear vertices", path=source, field=fld)
    holes = any(len(p.interiors) for p in parts)
    parts = [Polygon(p.exterior) for p in parts]
    warnings.warn(f"{source}: {fld}: self-intersecting polygon repaired into {len(parts)} "
                  f"part(s){' (holes filled)' if holes else ''}", stacklevel=4)
    return parts


def _rings_to_polygons(rings: Any, *, source: str) -> list[Polygon]:
    if not isinstance(rings, (list, tuple)):
        raise InputError(f"expected a list of polygon rings, got {_kind(rings)}; write [] for "
                         "no obstacles", path=source, field="obstacles")
    obstacles: list[Polygon] = []
    for i, ring in enumerate(rings):
        fld = f"obstacles[{i}]"
        if isinstance(ring, dict):  # a truth file's object: {"id", "kind", "polygon": ring}
            if "polygon" not in ring:
                raise InputError("an obstacle object needs a 'polygon' ring [[x, y], ...]",
                                 path=source, field=fld)
            ring, fld = ring["polygon"], f"{fld}.polygon"
        obstacles.extend(_polygon_parts(ring, source=source, fld=fld))
    return obstacles


def obstacles_from_json(obj: Any, *, source: str) -> list[Polygon]:
    """Obstacle polygons from a JSON value: an object with an "obstacles" key (a scenario, a
    truth file, a plan written by a replay run) or a bare list. Each obstacle is a ring
    [[x, y], ...] or, as in a `<log>.truth.json`, an object whose "polygon" is the ring."""
    if isinstance(obj, dict):
        if "obstacles" not in obj:
            raise InputError("missing key 'obstacles'; give a file with an obstacles list",
                             path=source, field="obstacles")
        obj = obj["obstacles"]
    return _rings_to_polygons(obj, source=source)


def load_obstacles(path: str | Path) -> list[Polygon]:
    """Read obstacle polygons from a JSON file (see `obstacles_from_json`)."""
    return obstacles_from_json(_read_json(path), source=str(path))


@dataclass(frozen=True)
class Scenario:
    """A planning scenario: bounds, obstacle polygons, start and goal poses, parameters."""

    bounds: tuple[float, float, float, float]     # xmin, ymin, xmax, ymax (metres)
    obstacles: tuple[Polygon, ...]
    start: Pose2D
    goal: Pose2D
    params: PlannerParams                          # from keys d_min, d_safe, turn_radius
    extra: dict[str, Any] = field(default_factory=dict)
    source: str = "<scenario>"

    def to_json(self) -> dict[str, Any]:
        """The scenario format, keys in a fixed order (known keys first, then `extra`)."""
        out: dict[str, Any] = {
            "bounds": [float(v) for v in self.bounds],
            "obstacles": [
                [[float(x), float(y)] for x, y in np.asarray(p.exterior.coords)[:-1]]
                for p in self.obstacles
            ],
            "start": list(self.start.as_tuple()),
            "goal": list(self.goal.as_tuple()),
            "turn_radius": self.params.turn_radius_m,
            "d_min": self.params.d_min_m,
            "d_safe": self.params.d_safe_m,
        }
        for k, v in self.extra.items():
            if k not in out:
                out[k] = v
        return out


def scenario_from_json(obj: Any, *, source: str = "<scenario>") -> Scenario:
    """Validate a decoded scenario JSON value and build a Scenario (raises InputError)."""
    if not isinstance(obj, dict):
        raise InputError(f"expected a JSON object with keys {list(_SCENARIO_KEYS[:4])}, got "
                         f"{_kind(obj)}", path=source)
    for key in ("bounds", "obstacles", "start", "goal"):
        if key not in obj:
            raise InputError(f"missing key {key!r}; a scenario needs bounds, obstacles, start and "
                             "goal", path=source, field=key)
    xmin, ymin, xmax, ymax = _numbers(obj["bounds"], 4, source=source, fld="bounds",
                                      what="[xmin, ymin, xmax, ymax]")
    if not (xmin < xmax and ymin < ymax):
        raise InputError(f"empty box {[xmin, ymin, xmax, ymax]}; need xmin < xmax and "
                         "ymin < ymax", path=source, field="bounds")

    obstacles = _rings_to_polygons(obj["obstacles"], source=source)

    nested = obj.get("params")

    def param(key: str, default: float) -> float:
        if key in obj:
            return _number(obj[key], source=source, fld=key)
        if isinstance(nested, dict) and key in nested:       # plans written by `vvplan replay`
            return _number(nested[key], source=source, fld=f"params.{key}")
        return default

    r = param("turn_radius", _DEFAULTS.turn_radius_m)
    d_min = param("d_min", _DEFAULTS.d_min_m)
    d_safe = param("d_safe", _DEFAULTS.d_safe_m)
    if r <= 0:
        raise InputError(f"must be > 0 metres, got {r}", path=source, field="turn_radius")
    if d_min <= 0:
        raise InputError(f"must be > 0 metres, got {d_min}", path=source, field="d_min")
    if d_min >= d_safe:
        raise InputError(f"d_min ({d_min}) must be smaller than d_safe ({d_safe}); raise d_safe "
                         "or lower d_min", path=source, field="d_min")
    params = PlannerParams(d_min_m=d_min, d_safe_m=d_safe, turn_radius_m=r)

    poses = {}
    for key in ("start", "goal"):
        p = _pose(obj[key], source=source, fld=key)
        if not (xmin <= p.x <= xmax and ymin <= p.y <= ymax):
            raise InputError(f"({p.x}, {p.y}) is outside bounds {[xmin, ymin, xmax, ymax]}; move "
                             "it or widen the bounds", path=source, field=key)
        if obstacles:
            hit = np.flatnonzero(shapely.intersects_xy(np.asarray(obstacles, dtype=object),
                                                       p.x, p.y))
            if len(hit):
                raise InputError(f"({p.x}, {p.y}) is inside obstacle {int(hit[0])}; move it into "
                                 "open water", path=source, field=key)
        poses[key] = p

    extra = {k: v for k, v in obj.items() if k not in _SCENARIO_KEYS}
    return Scenario(bounds=(xmin, ymin, xmax, ymax), obstacles=tuple(obstacles),
                    start=poses["start"], goal=poses["goal"], params=params, extra=extra,
                    source=source)


def _read_json(path: str | Path) -> Any:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("no such file; check the path", path=str(p)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read ({exc.__class__.__name__}: {exc}); check the file",
                         path=str(p)) from exc
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"not valid JSON (line {exc.lineno} column {exc.colno}: {exc.msg}); "
                         "fix the file", path=str(p)) from exc


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario JSON file (InputError on any problem)."""
    return scenario_from_json(_read_json(path), source=str(path))


def _plain(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, PlanStatus):
        return v.value
    raise TypeError(f"cannot write {type(v).__name__} as JSON")


def _dumps(obj: dict[str, Any], one_per_line: tuple[str, ...]) -> str:
    """Deterministic JSON text: one top-level key per line, and the items of the lists named in
    one_per_line one per line (so a 10,000-pose plan stays readable and diffable)."""
    def enc(v: Any) -> str:
        return json.dumps(v, ensure_ascii=False, allow_nan=False, default=_plain)

    lines = []
    for k, v in obj.items():
        if isinstance(v, np.ndarray):
            v = v.tolist()
        if k in one_per_line and isinstance(v, (list, tuple)) and v:
            body = ",\n".join("    " + enc(item) for item in v)
            lines.append(f"  {enc(k)}: [\n{body}\n  ]")
        else:
            lines.append(f"  {enc(k)}: {enc(v)}")
    return "{\n" + ",\n".join(lines) + "\n}\n"


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write `text` to `path` atomically (temporary file in the same directory + os.replace)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        # mkstemp creates 0600; give the file the mode a plain open() would (0666 & ~umask).
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def save_scenario(scenario: Scenario, path: str | Path) -> None:
    """Write a scenario file (deterministic bytes, atomic)."""
    atomic_write_text(path, _dumps(scenario.to_json(), ("obstacles",)))


def _check_optional_number(v: Any, *, source: str, fld: str) -> None:
    if v is not None:
        x = _number(v, source=source, fld=fld, what="a number or null")
        if x < 0:
            raise InputError(f"must be >= 0, got {x}", path=source, field=fld)


def validate_plan_json(obj: Any, *, source: str) -> dict[str, Any]:
    """Check the structure of a decoded plan (types, finiteness); returns it unchanged.

    Semantic rules (poses vs status, clearance, curvature, ...) are `eval.judges.check`'s job.
    """
    if not isinstance(obj, dict):
        raise InputError(f"expected a JSON object with keys status, cost, poses, got "
                         f"{_kind(obj)}", path=source)
    for key in ("status", "cost", "poses"):
        if key not in obj:
            raise InputError(f"missing key {key!r}; a plan needs status, cost and poses",
                             path=source, field=key)
    if obj["status"] not in PLAN_STATUSES:
        raise InputError(f"unknown status {obj['status']!r}; use one of {list(PLAN_STATUSES)}",
                         path=source, field="status")
    if obj["cost"] is not None:
        c = _number(obj["cost"], source=source, fld="cost", what="a number or null")
        if c < 0:
            raise InputError(f"must be >= 0 metres, got {c}", path=source, field="cost")
    poses = obj["poses"]
    if not isinstance(poses, (list, tuple, np.ndarray)):
        raise InputError(f"expected a list of [x, y, heading_rad], got {_kind(poses)}",
                         path=source, field="poses")
    if len(poses):
        try:
            arr = np.asarray(poses)
        except ValueError:
            arr = np.empty(0, dtype=object)
        if arr.ndim != 2 or arr.shape[1] != 3 or arr.dtype.kind not in "iuf":
            bad = next((i for i, p in enumerate(poses)
                        if not (isinstance(p, (list, tuple, np.ndarray)) and len(p) == 3
                                and all(_is_number(v) or isinstance(v, np.number) for v in p))),
                       0)
            raise InputError(f"expected [x, y, heading_rad] numbers, got {_kind(poses[bad])}",
                             path=source, field=f"poses[{bad}]")
        finite = np.isfinite(arr.astype(np.float64)).all(axis=1)
        if not finite.all():
            bad = int(np.flatnonzero(~finite)[0])
            raise InputError("non-finite number; every pose must be finite", path=source,
                             field=f"poses[{bad}]")
    timing = obj.get("timing")
    if timing is not None:
        if not isinstance(timing, dict):
            raise InputError(f"expected an object, got {_kind(timing)}", path=source,
                             field="timing")
        for k in ("first_path_s", "total_s"):
            _check_optional_number(timing.get(k), source=source, fld=f"timing.{k}")
    stats = obj.get("stats")
    if stats is not None:
        if not isinstance(stats, dict):
            raise InputError(f"expected an object, got {_kind(stats)}", path=source, field="stats")
        for k, v in stats.items():
            _number(v, source=source, fld=f"stats.{k}")
    its = obj.get("iterations")
    if its is not None:
        if not isinstance(its, (list, tuple)):
            raise InputError(f"expected a list, got {_kind(its)}", path=source,
                             field="iterations")
        for i, it in enumerate(its):
            if not isinstance(it, dict):
                raise InputError(f"expected an object, got {_kind(it)}", path=source,
                                 field=f"iterations[{i}]")
            for k in ("t_s", "cost"):
                _check_optional_number(it.get(k), source=source, fld=f"iterations[{i}].{k}")
    return obj


def load_plan(path: str | Path) -> dict[str, Any]:
    """Read and structurally validate a plan JSON file (InputError on any problem)."""
    return validate_plan_json(_read_json(path), source=str(path))


def write_plan(path: str | Path, plan: dict[str, Any]) -> None:
    """Write a plan file: deterministic bytes (same dict -> same file), atomic (tmp + rename).

    numpy arrays / scalars are written as plain JSON; NaN or infinity raise ValueError.
    """
    atomic_write_text(path, _dumps(plan, ("poses", "iterations")))
