"""Hard scenario families for the ablation study (`vvplan bench --ablate`).

The §5.2 random scenes rarely put an object near the start or the goal, so they say little about
the parts of the planner that matter in harbours: relief at the terminals, V′ through gaps and
concavities, early no-path stops. Three seeded families do (d_min 1.5 m, d_safe 5 m, r 2.5 m
unless `params` says otherwise; every start and goal is more than d_min + 0.3 m from every
obstacle — the docking goal excepted: it keeps half the bay width, 1.6–2.0 m, as in the paper's
3.2 m bay — so a scene is never invalid by construction):

- `docking_bay`: a U-shaped floating dock as ONE polygon (2 m thick walls, bay 3.2–4.0 m wide and
  6 m deep, random orientation), the goal at the bay centre facing in, the start 30–45 m in front
  of the bay within ±60° of its axis with a random heading, and 2–4 buoys (r 0.25–0.6 m) between.
  Like the paper's Fig. 8, the goal lies deep inside b.
- `narrow_channel`: a barrier across the whole operating area (two polygons) pierced by one
  straight channel 4–8 m wide (inside 2·d_safe, so V′ runs along it) and 16–24 m long, slanted
  by up to ±25°, start left of the barrier and goal right of it (random positions within ±15 m
  of the channel's line, headings within ±45° of east), 3–6 buoys on either side.
- `boxed_start`: the start inside a ring of 5–8 buoys (r 0.3–0.8 m) on a circle of radius
  4.5–6.5 m with ONE opening (a missing sector of 70–110°) in a random direction, the start
  heading random, the goal 40–60 m away, 6–12 buoys elsewhere. Some draws cannot be left (the
  opening too narrow for a Dubins turn): those are no_path for every variant.

Each scene is drawn from `numpy.random.default_rng([family index, seed])`, so the same
arguments give the same scene bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import shapely
from shapely import affinity

from planner.types import PlannerParams, Pose2D

__all__ = ["FAMILIES", "boxed_start", "docking_bay", "family_scenario", "narrow_channel"]

_CLEAR_M = 1.8      # terminals keep d_min (1.5 m) + 0.3 m from every obstacle


def _buoy(x: float, y: float, r: float) -> shapely.Polygon:
    return shapely.Point(x, y).buffer(r, quad_segs=4)


def _scenario(name: str, seed: int, bounds: tuple[float, float, float, float],
              obstacles: list[shapely.Polygon], start: Pose2D, goal: Pose2D,
              params: PlannerParams | None):  # -> eval.formats.plans.Scenario
    from eval.formats.plans import Scenario

    return Scenario(bounds=bounds, obstacles=tuple(obstacles), start=start, goal=goal,
                    params=params if params is not None else PlannerParams(),
                    extra={"generator": f"vvplan.eval.bench.families.{name}", "seed": int(seed)},
                    source=f"{name}(seed={seed})")


def _add_buoys(rng: np.random.Generator, obstacles: list[shapely.Polygon], n: int,
               box: tuple[float, float, float, float], keep_clear: list[Pose2D],
               r_range: tuple[float, float] = (0.25, 0.6)) -> None:
    """Add up to n buoys uniformly in `box`, disjoint from the others (1 m gap) and at least
    `_CLEAR_M` + 1 m from the poses in keep_clear (a fixed number of draws, so deterministic)."""
    for _ in range(20 * n):
        if n <= 0:
            return
        r = float(rng.uniform(*r_range))
        x = float(rng.uniform(box[0] + r, box[2] - r))
        y = float(rng.uniform(box[1] + r, box[3] - r))
        if any(math.hypot(x - p.x, y - p.y) < r + _CLEAR_M + 1.0 for p in keep_clear):
            continue
        b = _buoy(x, y, r)
        if obstacles and min(o.distance(b) for o in obstacles) < 1.0:
            continue
        obstacles.append(b)
        n -= 1


def docking_bay(seed: int, *, params: PlannerParams | None = None):
    rng = np.random.default_rng([0, seed])
    w = float(rng.uniform(3.2, 4.0))          # bay width
    depth, wall, length = 6.0, 2.0, 9.0
    # dock frame: bay axis along +x, opening at x = 0, bay centre at (depth / 2, 0)
    half = w / 2.0 + wall
    u = shapely.union_all([
        shapely.box(0.0, w / 2.0, length, half),          # upper wall
        shapely.box(0.0, -half, length, -w / 2.0),        # lower wall
        shapely.box(depth, -half, length, half),          # back
    ])
    theta = float(rng.uniform(-math.pi, math.pi))
    cx, cy = 60.0, 60.0
    gx, gy = depth / 2.0, 0.0
    dock = affinity.translate(affinity.rotate(u, theta, origin=(gx, gy), use_radians=True),
                              cx - gx, cy - gy)
    goal = Pose2D(cx, cy, theta)                          # at the bay centre, facing in
    a = theta + math.pi + float(rng.uniform(-math.pi / 3, math.pi / 3))
    d = float(rng.uniform(30.0, 45.0))
    start = Pose2D(cx + d * math.cos(a), cy + d * math.sin(a),
                   float(rng.uniform(-math.pi, math.pi)))
    obstacles = [dock]
    lo_x, hi_x = sorted((start.x, cx))
    lo_y, hi_y = sorted((start.y, cy))
    _add_buoys(rng, obstacles, int(rng.integers(2, 5)),
               (lo_x - 5.0, lo_y - 5.0, hi_x + 5.0, hi_y + 5.0), [start, goal])
    bounds = (min(start.x, cx) - 25.0, min(start.y, cy) - 25.0,
              max(start.x, cx) + 25.0, max(start.y, cy) + 25.0)
    return _scenario("docking_bay", seed, bounds, obstacles, start, goal, params)


def narrow_channel(seed: int, *, params: PlannerParams | None = None):
    rng = np.random.default_rng([1, seed])
    w = float(rng.uniform(4.0, 8.0))
    length = float(rng.uniform(16.0, 24.0))
    slant = float(rng.uniform(-math.radians(25.0), math.radians(25.0)))
    bounds = (0.0, 0.0, 100.0, 80.0)
    cx, cy = 50.0, 40.0
    barrier = shapely.box(cx - length / 2.0, bounds[1], cx + length / 2.0, bounds[3])
    # the channel: a strip of width w through (cx, cy) at angle `slant`, long enough to cross
    strip = affinity.rotate(shapely.box(cx - 60.0, cy - w / 2.0, cx + 60.0, cy + w / 2.0),
                            slant, origin=(cx, cy), use_radians=True)
    walls = barrier.difference(strip)
    obstacles = [g for g in getattr(walls, "geoms", [walls]) if g.area > 1.0]

    def side(x0: float, x1: float) -> Pose2D:
        x = float(rng.uniform(x0, x1))
        y = cy + (x - cx) * math.tan(slant) + float(rng.uniform(-15.0, 15.0))
        y = min(max(y, 8.0), 72.0)
        return Pose2D(x, y, float(rng.uniform(-math.pi / 4, math.pi / 4)))

    start = side(8.0, cx - length / 2.0 - 10.0)
    goal = side(cx + length / 2.0 + 10.0, 92.0)
    _add_buoys(rng, obstacles, int(rng.integers(3, 7)), (2.0, 2.0, 98.0, 78.0), [start, goal])
    return _scenario("narrow_channel", seed, bounds, obstacles, start, goal, params)


def boxed_start(seed: int, *, params: PlannerParams | None = None):
    rng = np.random.default_rng([2, seed])
    sx, sy = 30.0, 40.0
    rho = float(rng.uniform(4.5, 6.5))
    opening = float(rng.uniform(math.radians(70.0), math.radians(110.0)))
    towards = float(rng.uniform(-math.pi, math.pi))
    n = int(rng.integers(5, 9))
    # n buoys evenly over the closed arc (2π − opening), centred opposite the opening
    span = 2.0 * math.pi - opening
    ang = towards + opening / 2.0 + (np.arange(n) + 0.5) * span / n
    obstacles: list[shapely.Polygon] = []
    for a in ang:
        r = float(rng.uniform(0.3, 0.8))
        obstacles.append(_buoy(sx + rho * math.cos(a), sy + rho * math.sin(a), r))
    start = Pose2D(sx, sy, float(rng.uniform(-math.pi, math.pi)))
    ga = float(rng.uniform(-math.pi, math.pi))
    gd = float(rng.uniform(40.0, 60.0))
    bounds = (-30.0, -20.0, 90.0, 100.0)
    gx = min(max(sx + gd * math.cos(ga), bounds[0] + 5.0), bounds[2] - 5.0)
    gy = min(max(sy + gd * math.sin(ga), bounds[1] + 5.0), bounds[3] - 5.0)
    goal = Pose2D(gx, gy, float(rng.uniform(-math.pi, math.pi)))
    ring = shapely.Point(sx, sy).buffer(rho + 2.0)
    others: list[shapely.Polygon] = []
    _add_buoys(rng, others, int(rng.integers(6, 13)),
               (bounds[0] + 2, bounds[1] + 2, bounds[2] - 2, bounds[3] - 2), [start, goal],
               r_range=(0.3, 1.2))
    obstacles += [o for o in others if not o.intersects(ring)]
    return _scenario("boxed_start", seed, bounds, obstacles, start, goal, params)


FAMILIES: dict[str, Callable[..., Any]] = {
    "docking_bay": docking_bay,
    "narrow_channel": narrow_channel,
    "boxed_start": boxed_start,
}


def family_scenario(name: str, seed: int, *, params: PlannerParams | None = None):
    """The scene `seed` of the family `name` (an eval.formats.plans.Scenario)."""
    try:
        make = FAMILIES[name]
    except KeyError:
        raise ValueError(f"unknown family {name!r}; use one of {', '.join(FAMILIES)}") from None
    return make(seed, params=params)
