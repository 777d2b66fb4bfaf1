"""The two shipped scenes of the 2018 Maritime RobotX Challenge (Sand Island, Honolulu).

Coordinates are local ENU metres about the Sand Island datum 21.30996 N, 157.8901 W; headings are
ENU yaw (0 = east, CCW), which is how we read the paper's headings (it never states them).

robotx2018-dock: the paper's docking request n_s = {90, -405, 6 deg}, n_g = {68.25, -342.5,
  73 deg}. H-shaped floating dock of 2 m x 2 m x 0.4 m blocks (0.25 m freeboard): two 16 m
  posts of 8 blocks, 3.2 m apart (the paper's bay width), joined in the middle by a 2 m
  crossbar; 7.2 m x 16 m overall; bay depth 7 m. The dock's long axis heads 73 deg and the goal is
  the centre of the south-west bay, whose opening faces the approach. Gate buoys (Sur-Mark
  950410-like, r 0.2 m) at (84, -394) and (93, -389.5); a light buoy (r 0.75 m) and three
  Polyform balls moored around. The vessel drives a counter-clockwise loop around the area at
  1.5 m/s; it passes the dock's opening at ~14 m and reaches n_s heading 6 deg at t = 60 s.

robotx2018-field: VRX 2018 obstacle field (robotx_2018_qualifying_avoid_obstacles) centred on
  the ENU origin (offset 0, 0): four white Sur-Mark 46104 cans (r 0.13 m) at (+-20, +-20) and
  Polyform A-3/A-5/A-7 balls. The vessel drives a lawn-mower: up x = -27 (outside the square),
  down the free lane x = 5.3 through the field, up x = 27, then back around the north side;
  fillet radius 5 m (3.5 m at the west U-turn); >= 2 m from every object. The request is the 10
  lawn-mower waypoints (planned pairwise: start -> w1 -> ... -> w9, 9 plans) at t = 100 s, when
  the vessel has seen the whole field.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Polygon

from eval.synth.vessel import FilletPath

SAND_ISLAND_DATUM = {"lat": 21.30996, "lon": -157.8901, "alt": 0.0}

DOCK_START = (90.0, -405.0, float(np.radians(6.0)))
DOCK_GOAL = (68.25, -342.5, float(np.radians(73.0)))


@dataclass(frozen=True)
class Box:
    """Box part: centre (cx, cy), yaw about z, footprint size (m), vertical extent (m)."""

    cx: float
    cy: float
    yaw_rad: float
    size_x_m: float
    size_y_m: float
    zmin_m: float
    zmax_m: float

    def footprint(self) -> Polygon:
        hx, hy = self.size_x_m / 2, self.size_y_m / 2
        c, s = np.cos(self.yaw_rad), np.sin(self.yaw_rad)
        local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
        world = local @ np.array([[c, s], [-s, c]]) + (self.cx, self.cy)
        return Polygon(world)


@dataclass(frozen=True)
class Cylinder:
    """Vertical cylinder part (cans, marker buoys), z from zmin_m to zmax_m."""

    cx: float
    cy: float
    radius_m: float
    zmin_m: float
    zmax_m: float

    def footprint(self) -> Polygon:
        return shapely.Point(self.cx, self.cy).buffer(self.radius_m, quad_segs=16)


@dataclass(frozen=True)
class Sphere:
    """Sphere part (Polyform balls), centre at height cz_m (> 0: more than half above water)."""

    cx: float
    cy: float
    cz_m: float
    radius_m: float

    def footprint(self) -> Polygon:
        r = self.radius_m if self.cz_m >= 0 else np.sqrt(max(self.radius_m**2 - self.cz_m**2, 0))
        return shapely.Point(self.cx, self.cy).buffer(r, quad_segs=16)

    @property
    def zmax_m(self) -> float:
        return self.cz_m + self.radius_m


Part = Box | Cylinder | Sphere


@dataclass(frozen=True)
class SceneObject:
    """One physical object: its parts (meshes for the ray caster) and lidar reflectivity 0..1."""

    id: str
    kind: str
    parts: tuple[Part, ...]
    reflectivity: float
    outline: Polygon | None = None

    def footprint(self) -> Polygon:
        """Top-view outline above the waterline: `outline` if given (built exactly, e.g. the
        dock in its own frame), else the union of the part footprints."""
        if self.outline is not None:
            return self.outline
        u = shapely.union_all([p.footprint() for p in self.parts])
        return shapely.normalize(u)

    @property
    def height_m(self) -> float:
        """Height of the top above the waterline (m)."""
        return float(max(p.zmax_m for p in self.parts))


@dataclass(frozen=True)
class Scene:
    """A scene: objects, the vessel path, when the request is made, and the task requests."""

    name: str
    datum: dict[str, float]
    objects: tuple[SceneObject, ...]
    path: FilletPath
    speed_m_s: float
    s_at_request_m: float
    t_request_s: float
    default_duration_s: float
    requests: tuple[dict[str, Any], ...]
    min_clearance_m: float
    notes: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def s_start_m(self) -> float:
        """Path arc length at t = 0 (the log start)."""
        return self.s_at_request_m - self.speed_m_s * self.t_request_s

    def footprints(self) -> list[Polygon]:
        return [o.footprint() for o in self.objects]

    def path_clearance_m(self, duration_s: float | None = None) -> float:
        """Smallest distance (m) from the vessel centre track over [0, duration] to any object."""
        d = self.default_duration_s if duration_s is None else duration_s
        t = np.arange(0.0, d + 0.05, 0.05)
        x, y, _, _ = self.path.sample(self.s_start_m + self.speed_m_s * t)
        pts = shapely.points(np.column_stack([x, y]))
        union = shapely.union_all(self.footprints())
        return float(np.min(shapely.distance(pts, union)))


# -- robotx2018-dock --------------------------------------------------------------------------


def _polyform(oid: str, model: str, x: float, y: float) -> SceneObject:
    """Polyform A-series ball: A-3 0.43 m, A-5 0.69 m, A-7 0.99 m diameter; centre 0.25 r above
    the water (the rope eye and lower quarter submerged)."""
    diameter = {"A-3": 0.43, "A-5": 0.69, "A-7": 0.99}[model]
    r = diameter / 2
    return SceneObject(oid, "buoy", (Sphere(x, y, 0.25 * r, r),), reflectivity=0.7)


def dock_blocks(
    centre: tuple[float, float], axis_rad: float, *, bay_width_m: float = 3.2
) -> tuple[tuple[Box, ...], Polygon]:
    """The H dock as 2 m x 2 m x 0.4 m blocks (z -0.15..0.25): two posts of 8 blocks along the
    axis at +-(bay/2 + 1) m, and a crossbar of two overlapping blocks filling the 3.2 m gap.
    Returns (blocks, exact outline polygon; union built in the dock frame, then placed)."""
    c, s = np.cos(axis_rad), np.sin(axis_rad)
    u_hat = np.array([c, s])
    v_hat = np.array([-s, c])
    o = np.asarray(centre)
    offset_v = bay_width_m / 2 + 1.0
    cells = [(float(u), sv * offset_v) for sv in (-1, 1) for u in np.arange(-7.0, 8.0, 2.0)]
    half_gap = bay_width_m / 2 - 1.0
    cells += [(0.0, -half_gap), (0.0, half_gap)]
    blocks = []
    for u, v in cells:
        p = o + u * u_hat + v * v_hat
        blocks.append(Box(float(p[0]), float(p[1]), axis_rad, 2.0, 2.0, -0.15, 0.25))
    local = shapely.union_all([shapely.box(u - 1, v - 1, u + 1, v + 1) for u, v in cells])
    local = local.simplify(0.0)
    ring = np.asarray(local.exterior.coords)
    world = o + ring[:, :1] * u_hat + ring[:, 1:2] * v_hat
    return tuple(blocks), shapely.normalize(Polygon(world))


def dock_scene() -> Scene:
    gx, gy, gh = DOCK_GOAL
    # Goal = centre of the bay u in [-8, -1] (depth 7 m), entered heading +u = 73 deg.
    centre = (gx + 4.5 * np.cos(gh), gy + 4.5 * np.sin(gh))
    blocks, outline = dock_blocks(centre, gh)
    objects = (
        SceneObject("dock", "dock", blocks, reflectivity=0.5, outline=outline),
        SceneObject("gate_red", "marker", (Cylinder(84.0, -394.0, 0.2, -0.4, 1.0),), 0.8),
        SceneObject("gate_green", "marker", (Cylinder(93.0, -389.5, 0.2, -0.4, 1.0),), 0.8),
        SceneObject("light_buoy", "light_buoy", (Cylinder(104.0, -380.0, 0.75, -0.5, 1.5),), 0.6),
        _polyform("ball_1", "A-5", 77.5, -372.0),
        _polyform("ball_2", "A-3", 58.0, -372.0),
        _polyform("ball_3", "A-7", 96.0, -366.0),
    )
    sx, sy, sh = DOCK_START
    d = np.array([np.cos(sh), np.sin(sh)])
    se = np.array([sx, sy]) + 22.0 * d
    sw = np.array([sx, sy]) - 40.0 * d
    vertices = [tuple(sw), tuple(se), (113.0, -360.0), (48.0, -362.0)]
    path = FilletPath.from_vertices(vertices, radius_m=5.0, closed=True)
    s_req = path.project(sx, sy)
    t_req = 60.0
    # The docking request plans with the paper's d_min = 1.5 m: the bay centre is 1.6 m from the
    # true walls, so perceived walls must be within 0.1 m (see data/logs/README.md).
    requests = ({"name": "dock", "t_s": t_req, "goal": [gx, gy, gh]},)
    return Scene(
        name="robotx2018-dock",
        datum=dict(SAND_ISLAND_DATUM),
        objects=objects,
        path=path,
        speed_m_s=1.5,
        s_at_request_m=s_req,
        t_request_s=t_req,
        default_duration_s=70.0,
        requests=requests,
        min_clearance_m=3.0,
        notes=(
            "Synthetic RobotX 2018 docking scene (paper Fig. 6 request). Headings are ENU yaw "
            "(0 = east, CCW), our reading of the paper's convention. At t_s the vessel is at "
            "n_s = (90, -405, 6 deg); the goal is the centre of the SW bay (3.2 m wide) of an "
            "H dock whose axis heads 73 deg. Dock blocks 2 x 2 x 0.4 m, 0.25 m freeboard."
        ),
        extra={"dock_centre": [float(centre[0]), float(centre[1])], "bay_width_m": 3.2},
    )


# -- robotx2018-field -------------------------------------------------------------------------

FIELD_CANS = ((-20.0, -20.0), (20.0, -20.0), (20.0, 20.0), (-20.0, 20.0))
FIELD_BALLS = {
    "A-3": ((-9.52, -13.65), (-8.87, -1.63), (-7.16, 0.74), (-9.52, 19.04), (9.31, -15.39),
            (-4.55, 5.14)),
    "A-5": ((-15.00, 19.34), (-2.27, 11.58), (11.76, -5.55), (-3.36, 3.37), (10.41, -12.49),
            (-8.47, 6.81), (-0.01, -12.86)),
    "A-7": ((-3.47, -12.03), (1.27, 13.29), (-12.59, 18.29), (-2.98, 0.16), (0.42, -19.37),
            (9.27, 19.73), (-13.48, -14.93)),
}
FIELD_OFFSET = (0.0, 0.0)

# Boustrophedon across the field: 5 columns, alternately north- and south-bound; each >= 3 m from
# every object surface (checked in tests).
FIELD_WAYPOINTS = (
    (-17.0, -18.0, np.pi / 2),
    (-16.0, 15.0, np.pi / 2),
    (-6.0, 16.0, -np.pi / 2),
    (-6.0, -16.0, -np.pi / 2),
    (4.0, -16.0, np.pi / 2),
    (4.5, 17.0, np.pi / 2),
    (14.0, 16.0, -np.pi / 2),
    (14.0, -17.0, -np.pi / 2),
    (24.0, -17.0, np.pi / 2),
    (24.0, 17.0, np.pi / 2),
)


def field_scene() -> Scene:
    ox, oy = FIELD_OFFSET
    objects: list[SceneObject] = []
    for i, (x, y) in enumerate(FIELD_CANS):
        objects.append(
            SceneObject(f"can_{i + 1}", "can", (Cylinder(x + ox, y + oy, 0.13, -0.3, 0.9),), 0.9)
        )
    for model, coords in FIELD_BALLS.items():
        for i, (x, y) in enumerate(coords):
            objects.append(_polyform(f"{model.lower()}_{i + 1}", model, x + ox, y + oy))
    vertices = [(-27, -28), (-27, 28), (5.3, 28), (5.3, -28), (27, -28), (27, 35), (-34, 35), (-34, -28)]
    radii = [3.5, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 3.5]
    path = FilletPath.from_vertices(
        [(x + ox, y + oy) for x, y in vertices], radius_m=radii, closed=True
    )
    t_req = 100.0
    # t = 0 where the path leaves the west U-turn, heading north up x = -27.
    s_start = path.project(-27.0 + ox, -24.0 + oy)
    wps = [[float(x + ox), float(y + oy), float(h)] for x, y, h in FIELD_WAYPOINTS]
    requests = ({"name": "field", "t_s": t_req, "start": wps[0], "waypoints": wps[1:]},)
    return Scene(
        name="robotx2018-field",
        datum=dict(SAND_ISLAND_DATUM),
        objects=tuple(objects),
        path=path,
        speed_m_s=1.5,
        s_at_request_m=s_start + 1.5 * t_req,
        t_request_s=t_req,
        default_duration_s=105.0,
        requests=requests,
        min_clearance_m=2.0,
        notes=(
            "Synthetic VRX 2018 obstacle field (robotx_2018_qualifying_avoid_obstacles) centred "
            f"at local ENU offset {FIELD_OFFSET}. Request 'field': start = first lawn-mower "
            "waypoint, 'waypoints' = the other 9, planned pairwise (start->w1->...->w9). "
            "Headings are ENU yaw (0 = east, CCW)."
        ),
        extra={"field_offset": list(FIELD_OFFSET)},
    )


SCENES: dict[str, Callable[[], Scene]] = {
    "robotx2018-dock": dock_scene,
    "robotx2018-field": field_scene,
}


def get_scene(name: str) -> Scene:
    """Build a scene by name (KeyError -> the caller names the choices)."""
    return SCENES[name]()
