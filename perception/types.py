"""Value types of perception: obstacles with ids, maps at a time, per-scan and per-run stats."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import shapely
from shapely.geometry import Polygon, mapping

FRAME = "local ENU (x east, y north), metres, about the log datum"


@dataclass(frozen=True)
class Obstacle:
    """One perceived object.

    `polygon` is the simplified outline the planner uses (valid, covering the raw one, within
    `simplify_tolerance_m` of it: perception.outline, with the tolerance the vertex budget
    needed; None when unknown); `raw_polygon` the
    outline before simplification (its grid cells cut back to their returns, completed for
    occlusion when small, face fitted when large: perception.segment, perception.faces).
    `n_hits` counts the lidar returns in its cells; first/last_seen_ns are scan stamps.
    """

    id: int
    polygon: Polygon
    raw_polygon: Polygon
    n_hits: int
    first_seen_ns: int
    last_seen_ns: int
    simplify_tolerance_m: float | None = None

    @property
    def centroid_xy(self) -> tuple[float, float]:
        c = self.raw_polygon.centroid
        return (float(c.x), float(c.y))


@dataclass(frozen=True)
class ObstacleMap:
    """All obstacles perceived from the scans up to `stamp_ns`, sorted by id."""

    stamp_ns: int
    obstacles: tuple[Obstacle, ...]

    def polygons(self) -> list[Polygon]:
        """The simplified polygons, in id order: exactly what planner/ takes."""
        return [o.polygon for o in self.obstacles]

    def __len__(self) -> int:
        return len(self.obstacles)

    def to_geojson(self, *, raw: bool = False) -> dict[str, Any]:
        """A GeoJSON FeatureCollection. Coordinates are local ENU metres (see "frame"), not
        WGS-84, so a "crs" member names that; `raw=True` writes the unsimplified outlines."""
        features = []
        for o in self.obstacles:
            geom = o.raw_polygon if raw else o.polygon
            features.append(
                {
                    "type": "Feature",
                    "id": o.id,
                    "geometry": _round_geometry(mapping(geom)),
                    "properties": {
                        "id": o.id,
                        "n_hits": o.n_hits,
                        "first_seen_ns": o.first_seen_ns,
                        "last_seen_ns": o.last_seen_ns,
                        "n_vertices": len(geom.exterior.coords) - 1,
                        "area_m2": round(float(geom.area), 4),
                        **({"simplify_tolerance_m": round(o.simplify_tolerance_m, 4)}
                           if o.simplify_tolerance_m is not None and not raw else {}),
                    },
                }
            )
        return {
            "type": "FeatureCollection",
            "frame": FRAME,
            "crs": {"type": "name", "properties": {"name": "local-ENU-metres"}},
            "stamp_ns": self.stamp_ns,
            "features": features,
        }

    @classmethod
    def from_geojson(cls, doc: dict[str, Any]) -> ObstacleMap:
        """Inverse of to_geojson (raw_polygon = polygon: the raw outline is not stored)."""
        obstacles = []
        for f in doc.get("features", []):
            poly = shapely.geometry.shape(f["geometry"])
            p = f.get("properties", {})
            obstacles.append(
                Obstacle(
                    id=int(p["id"]),
                    polygon=poly,
                    raw_polygon=poly,
                    n_hits=int(p.get("n_hits", 0)),
                    first_seen_ns=int(p.get("first_seen_ns", 0)),
                    last_seen_ns=int(p.get("last_seen_ns", 0)),
                )
            )
        return cls(stamp_ns=int(doc.get("stamp_ns", 0)), obstacles=tuple(obstacles))


def _round_geometry(geo: Any, ndigits: int = 4) -> Any:
    """Round GeoJSON coordinates to 0.1 mm so files are stable and small."""
    if isinstance(geo, dict):
        return {k: _round_geometry(v, ndigits) for k, v in geo.items()}
    if isinstance(geo, (list, tuple)):
        return [_round_geometry(v, ndigits) for v in geo]
    if isinstance(geo, float):
        return round(geo, ndigits)
    return geo


@dataclass(frozen=True)
class ScanStats:
    """What happened to one scan's points. `skipped` names why a whole scan was ignored
    ("no_pose" inside a GPS dropout, "empty")."""

    stamp_ns: int
    topic: str
    n_points: int
    n_nonfinite: int = 0
    n_range: int = 0
    n_self: int = 0
    n_height: int = 0
    n_used: int = 0
    skipped: str | None = None


@dataclass
class RunStats:
    """Totals of one perceive_scans pass (mutable accumulator; frozen copies are handed out)."""

    scans: int = 0
    scans_used: int = 0
    scans_no_pose: int = 0
    scans_empty: int = 0
    points_in: int = 0
    points_used: int = 0
    points_self: int = 0
    points_height: int = 0
    points_range: int = 0
    points_nonfinite: int = 0
    scans_by_topic: dict[str, int] = field(default_factory=dict)
    first_stamp_ns: int | None = None
    last_stamp_ns: int | None = None
    wall_s: float = 0.0
    perception_s: float = 0.0
    peak_tiles: int = 0
    peak_grid_bytes: int = 0

    def add(self, s: ScanStats) -> None:
        self.scans += 1
        self.scans_by_topic[s.topic] = self.scans_by_topic.get(s.topic, 0) + 1
        self.points_in += s.n_points
        self.points_nonfinite += s.n_nonfinite
        self.points_range += s.n_range
        self.points_self += s.n_self
        self.points_height += s.n_height
        self.points_used += s.n_used
        if s.skipped == "no_pose":
            self.scans_no_pose += 1
        elif s.skipped == "empty":
            self.scans_empty += 1
        else:
            self.scans_used += 1
        if self.first_stamp_ns is None or s.stamp_ns < self.first_stamp_ns:
            self.first_stamp_ns = s.stamp_ns
        if self.last_stamp_ns is None or s.stamp_ns > self.last_stamp_ns:
            self.last_stamp_ns = s.stamp_ns

    @property
    def log_s(self) -> float:
        if self.first_stamp_ns is None or self.last_stamp_ns is None:
            return 0.0
        return (self.last_stamp_ns - self.first_stamp_ns) * 1e-9

    def to_dict(self) -> dict[str, Any]:
        d = {k: v for k, v in self.__dict__.items()}
        d["scans_by_topic"] = dict(sorted(self.scans_by_topic.items()))
        d["log_s"] = self.log_s
        return d


@dataclass(frozen=True)
class PerceptionRun:
    """Result of perceive_scans: one map per requested snapshot time (same order; each built from
    the scans stamped at or before it), the final map after the last scan, and run totals."""

    snapshots: tuple[ObstacleMap, ...]
    final: ObstacleMap
    stats: RunStats
