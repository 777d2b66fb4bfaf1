"""Ground-truth files written beside synthetic logs (`<stem>.truth.json`).

Format (JSON):
    {"scene": "robotx2018-dock", "seed": 0,
     "datum": {"lat": 21.30996, "lon": -157.8901, "alt": 0.0},
     "obstacles": [{"id": "dock", "kind": "dock", "polygon": [[x, y], ...], "height_m": 0.25}, ...],
     "trajectory": [[t_s, x, y, yaw_rad], ...],      # true base_link pose at 10 Hz, t_s since log start
     "vessel": {"length_m": 4.9, "width_m": 2.4}, "lidars": {...}, "notes": "..."}
Polygons are exterior rings in local ENU metres (closing point omitted); height_m is the top of
the object above the waterline. Other keys are kept in `Truth.extra`.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Polygon

from eval.errors import InputError
from eval.formats.plans import atomic_write_text

_LOG_SUFFIXES = (".mcap", ".bag", ".db3")


@dataclass(frozen=True)
class TruthObstacle:
    """One true object: id, kind (dock, marker, buoy, can, light_buoy), outline, height (m)."""

    id: str
    kind: str
    polygon: Polygon
    height_m: float


@dataclass(frozen=True)
class Truth:
    """Contents of a truth file. trajectory is (N, 4): t_s, x, y, yaw_rad."""

    scene: str
    seed: int
    datum: dict[str, float]
    obstacles: tuple[TruthObstacle, ...]
    trajectory: NDArray[np.float64]
    extra: dict[str, Any] = field(default_factory=dict)

    def polygons(self) -> list[Polygon]:
        return [o.polygon for o in self.obstacles]

    def pose_at(self, t_s: float) -> tuple[float, float, float]:
        """True (x, y, yaw_rad) at t_s, linear / shortest-arc interpolation of the trajectory."""
        tr = self.trajectory
        if not len(tr):
            raise ValueError("truth has no trajectory")
        x = float(np.interp(t_s, tr[:, 0], tr[:, 1]))
        y = float(np.interp(t_s, tr[:, 0], tr[:, 2]))
        yaw = float(np.interp(t_s, tr[:, 0], np.unwrap(tr[:, 3])))
        return x, y, math.atan2(math.sin(yaw), math.cos(yaw))


def truth_file_for(log_path: str | Path) -> Path | None:
    """`<stem>.truth.json` beside a log (strip .mcap/.bag/.db3; for a ROS2 bag folder
    `<dir>.truth.json` beside it, or `<dir>/truth.json`). None if there is none."""
    p = Path(log_path)
    candidates = []
    if p.suffix in _LOG_SUFFIXES:
        candidates.append(p.with_suffix(".truth.json"))
        if p.suffix == ".db3":  # a storage file inside a bag folder
            candidates.append(p.parent.with_name(p.parent.name + ".truth.json"))
    else:
        candidates.append(p.with_name(p.name + ".truth.json"))
        if p.is_dir():
            candidates.append(p / "truth.json")
    for c in candidates:
        if c.is_file():
            return c
    return None


def truth_path_for_output(log_path: str | Path) -> Path:
    """Where `vvplan synth` writes the truth file for a log it writes at `log_path`."""
    p = Path(log_path)
    if p.suffix in _LOG_SUFFIXES:
        return p.with_suffix(".truth.json")
    return p.with_name(p.name + ".truth.json")


def _fail(path: Path, fld: str, msg: str) -> InputError:
    return InputError(f"{msg}; regenerate it with `vvplan synth`", path=str(path), field=fld)


def load_truth(path: str | Path) -> Truth:
    """Read a truth file. Bad content -> InputError naming the file and field."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text())
    except FileNotFoundError as exc:
        raise InputError("no such truth file", path=str(p)) from exc
    except (OSError, ValueError) as exc:
        raise InputError(f"not a readable JSON truth file ({exc})", path=str(p)) from exc
    if not isinstance(doc, dict):
        raise _fail(p, "(top level)", "must be a JSON object")
    for key in ("scene", "datum", "obstacles", "trajectory"):
        if key not in doc:
            raise _fail(p, key, "missing")
    datum = doc["datum"]
    if not isinstance(datum, dict) or not {"lat", "lon"} <= set(datum):
        raise _fail(p, "datum", "needs lat and lon")
    obstacles = []
    for i, ob in enumerate(doc["obstacles"]):
        try:
            ring = np.asarray(ob["polygon"], dtype=np.float64)
            if ring.ndim != 2 or ring.shape[1] != 2 or len(ring) < 3:
                raise ValueError("polygon needs >= 3 [x, y] points")
            poly = Polygon(ring)
            if not poly.is_valid:
                raise ValueError(shapely.is_valid_reason(poly))
            obstacles.append(
                TruthObstacle(str(ob["id"]), str(ob.get("kind", "")), poly, float(ob.get("height_m", 0.0)))
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise _fail(p, f"obstacles[{i}]", f"bad obstacle ({exc})") from exc
    try:
        traj = np.asarray(doc["trajectory"], dtype=np.float64).reshape(-1, 4)
    except (TypeError, ValueError) as exc:
        raise _fail(p, "trajectory", "must be a list of [t_s, x, y, yaw_rad]") from exc
    known = {"scene", "seed", "datum", "obstacles", "trajectory"}
    return Truth(
        scene=str(doc["scene"]),
        seed=int(doc.get("seed", 0)),
        datum={k: float(v) for k, v in datum.items()},
        obstacles=tuple(obstacles),
        trajectory=traj,
        extra={k: v for k, v in doc.items() if k not in known},
    )


def _r(v: float, nd: int = 6) -> float:
    return round(float(v), nd)


def truth_document(
    *,
    scene: str,
    seed: int,
    datum: dict[str, float],
    obstacles: Sequence[TruthObstacle],
    trajectory: NDArray[np.float64],
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The JSON document for a truth file (coordinates rounded to 1 µm, yaw to 1e-6 rad)."""
    obs = []
    for o in obstacles:
        ring = np.asarray(o.polygon.exterior.coords)[:-1]
        obs.append(
            {
                "id": o.id,
                "kind": o.kind,
                "polygon": [[_r(x), _r(y)] for x, y in ring],
                "height_m": _r(o.height_m, 4),
            }
        )
    traj = [[_r(v) for v in row] for row in np.asarray(trajectory, dtype=np.float64)]
    doc: dict[str, Any] = {"scene": scene, "seed": int(seed), "datum": dict(datum), "obstacles": obs,
                           "trajectory": traj}
    doc.update(extra or {})
    return doc


def save_truth(path: str | Path, truth: Truth) -> None:
    """Write a truth file (deterministic JSON, one trajectory row per line)."""
    doc = truth_document(
        scene=truth.scene, seed=truth.seed, datum=truth.datum, obstacles=truth.obstacles,
        trajectory=truth.trajectory, extra=truth.extra,
    )
    write_json(path, doc)


def write_json(path: str | Path, doc: dict[str, Any]) -> None:
    """Deterministic, readable JSON: lists of numbers stay on one line each."""
    text = json.dumps(doc, indent=1, sort_keys=False)
    # Collapse innermost numeric lists ([x, y] / trajectory rows) onto single lines.
    text = re.sub(
        r"\[\s+(-?[\d.eE+-]+(?:,\s+-?[\d.eE+-]+)*)\s+\]",
        lambda m: "[" + ", ".join(s.strip() for s in m.group(1).split(",")) + "]",
        text,
    )
    atomic_write_text(path, text + "\n")
