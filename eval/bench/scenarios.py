"""Random benchmark scenarios after the paper's §5.2 ("Simulated environment").

A scenario is an operating area OE of `size_m` × `size_m` (bounds (0, 0, size_m, size_m)) holding
`n_objects` non-overlapping regular polygons (16-gons by default) whose circumradius is uniform in
[r_min_m, r_max_m] and whose rotation is uniform, plus a random start and goal state (uniform
position in OE, uniform heading in [-π, π)).

Choices where the paper is silent (documented so results can be compared):
- "Non-overlapping" is enforced on the circumscribed circles: centres at least r_i + r_j apart.
  This is sufficient for the polygons not to overlap and at 500 objects in 500 m × 500 m rejects
  almost nothing (objects cover < 0.5 % of the area).
- Every object lies wholly inside OE: centres are uniform in [r, size_m − r].
- Start and goal must only be outside every obstacle polygon (exact shapely predicate), or at
  least `start_goal_clearance_m` away from it when that is > 0. By default they may lie inside
  K = buffer(O, d_min) or B = buffer(O, d_safe): the paper keeps scenarios where no solution
  exists (start/goal too close to an object), and so do we. Such queries come back as
  invalid_start / invalid_goal / no_path and are counted as "no solution" by the benchmark.

Placement is vectorised rejection sampling: candidates are drawn in batches; conflicts with the
objects accepted so far are found with a KD-tree (scipy cKDTree, query radius r + r_max), and
conflicts inside a batch with `query_pairs(2 r_max)`; of two conflicting candidates the later one
is dropped. Everything is drawn from one `numpy.random.default_rng(seed)` stream in a fixed order,
so the same arguments give the same scenario bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from planner.types import PlannerParams, Pose2D

__all__ = [
    "RandomLayout",
    "random_layout",
    "random_scenario",
    "scenario_seed",
]

_MAX_ROUNDS = 200  # rejection rounds before giving up (only reachable when the area is crowded)


@dataclass(frozen=True)
class RandomLayout:
    """The raw draw behind a random scenario.

    centers_m: (n, 2) object centres; radii_m: (n,) circumradii; rotations_rad: (n,) rotation of
    vertex 0; polygons: the n shapely Polygons (exterior rings, counter-clockwise);
    start / goal: free poses.
    """

    size_m: float
    centers_m: NDArray[np.float64]
    radii_m: NDArray[np.float64]
    rotations_rad: NDArray[np.float64]
    polygons: tuple[shapely.Polygon, ...]
    start: Pose2D
    goal: Pose2D


def scenario_seed(base_seed: int, n_objects: int, index: int) -> int:
    """Seed of scenario `index` at object count `n_objects` in a benchmark seeded `base_seed`.

    Derived with numpy's SeedSequence so scenarios are independent streams and a scenario does not
    depend on which other scenarios (counts, indices, workers) run with it.
    """
    ss = np.random.SeedSequence([int(base_seed), int(n_objects), int(index)])
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))  # non-negative int63


def _regular_polygons(
    centers: NDArray[np.float64], radii: NDArray[np.float64], rot: NDArray[np.float64], sides: int
) -> tuple[shapely.Polygon, ...]:
    k = np.arange(sides, dtype=np.float64) * (2.0 * math.pi / sides)
    ang = rot[:, None] + k[None, :]                                     # (n, sides)
    ring = np.empty((len(centers), sides + 1, 2), dtype=np.float64)
    ring[:, :sides, 0] = centers[:, 0:1] + radii[:, None] * np.cos(ang)
    ring[:, :sides, 1] = centers[:, 1:2] + radii[:, None] * np.sin(ang)
    ring[:, sides] = ring[:, 0]                                          # closed rings
    if len(centers) == 0:
        return ()
    return tuple(shapely.polygons(ring))


def _place_objects(
    rng: np.random.Generator, n: int, size_m: float, r_min_m: float, r_max_m: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    centers = np.empty((0, 2))
    radii = np.empty(0)
    for _ in range(_MAX_ROUNDS):
        need = n - len(radii)
        if need <= 0:
            break
        m = max(16, 2 * need)
        r = rng.uniform(r_min_m, r_max_m, m)
        c = rng.uniform(0.0, 1.0, (m, 2)) * (size_m - 2.0 * r[:, None]) + r[:, None]
        keep = np.ones(m, dtype=bool)
        if len(radii):
            tree = cKDTree(centers)
            hits = tree.query_ball_point(c, r + r_max_m)
            for i, js in enumerate(hits):  # lists of near neighbours (almost always empty)
                if js and np.any(np.hypot(*(centers[js] - c[i]).T) < radii[js] + r[i]):
                    keep[i] = False
        pairs = cKDTree(c).query_pairs(2.0 * r_max_m, output_type="ndarray")
        if len(pairs):
            i, j = pairs[:, 0], pairs[:, 1]
            clash = np.hypot(*(c[i] - c[j]).T) < r[i] + r[j]
            lo, hi = np.minimum(i, j)[clash], np.maximum(i, j)[clash]
            # Greedy in draw order: a candidate survives unless it clashes with an earlier
            # candidate of this batch that itself survives. Clashes are rare, so the loop is short.
            order = np.argsort(hi, kind="stable")
            for a, b in zip(lo[order], hi[order], strict=True):
                if keep[a]:
                    keep[b] = False
        ok = np.flatnonzero(keep)[:need]
        centers = np.vstack([centers, c[ok]])
        radii = np.concatenate([radii, r[ok]])
    if len(radii) < n:
        raise ValueError(
            f"random_scenario: could not place {n} non-overlapping objects of radius "
            f"{r_min_m}-{r_max_m} m in {size_m} m x {size_m} m; use fewer or smaller objects"
        )
    return centers, radii


def _free_poses(
    rng: np.random.Generator,
    tree: shapely.STRtree | None,
    size_m: float,
    clearance_m: float,
) -> tuple[Pose2D, Pose2D]:
    """Draw start then goal: uniform position in OE, uniform heading; redraw while in an obstacle."""
    poses: list[Pose2D] = []
    for _ in range(_MAX_ROUNDS):
        xy = rng.uniform(0.0, size_m, (8, 2))
        heading = rng.uniform(-math.pi, math.pi, 8)
        free = np.ones(8, dtype=bool)
        if tree is not None:
            pts = shapely.points(xy)
            if clearance_m > 0.0:
                pairs = tree.query(pts, predicate="dwithin", distance=clearance_m)
            else:
                pairs = tree.query(pts, predicate="intersects")
            free[pairs[0]] = False
        for i in np.flatnonzero(free):
            poses.append(Pose2D(float(xy[i, 0]), float(xy[i, 1]), float(heading[i])))
            if len(poses) == 2:
                return poses[0], poses[1]
    raise ValueError("random_scenario: found no free start/goal position; use fewer objects")


def random_layout(
    n_objects: int,
    *,
    seed: int,
    size_m: float = 500.0,
    r_min_m: float = 0.5,
    r_max_m: float = 2.0,
    sides: int = 16,
    start_goal_clearance_m: float = 0.0,
) -> RandomLayout:
    """Draw the objects, start and goal of one §5.2 scenario (see the module docstring)."""
    if n_objects < 0:
        raise ValueError(f"n_objects must be >= 0, got {n_objects}")
    if not (0.0 < r_min_m <= r_max_m) or not (2.0 * r_max_m < size_m):
        raise ValueError(
            f"need 0 < r_min_m <= r_max_m < size_m / 2, got {r_min_m}, {r_max_m}, {size_m}"
        )
    if sides < 3:
        raise ValueError(f"sides must be >= 3, got {sides}")
    if start_goal_clearance_m < 0.0:
        raise ValueError("start_goal_clearance_m must be >= 0")
    rng = np.random.default_rng(seed)
    centers, radii = _place_objects(rng, n_objects, size_m, r_min_m, r_max_m)
    rot = rng.uniform(0.0, 2.0 * math.pi / sides, n_objects)
    polys = _regular_polygons(centers, radii, rot, sides)
    tree = shapely.STRtree(polys) if polys else None
    start, goal = _free_poses(rng, tree, size_m, start_goal_clearance_m)
    return RandomLayout(
        size_m=float(size_m),
        centers_m=centers,
        radii_m=radii,
        rotations_rad=rot,
        polygons=polys,
        start=start,
        goal=goal,
    )


def random_scenario(
    n_objects: int,
    *,
    seed: int,
    size_m: float = 500.0,
    r_min_m: float = 0.5,
    r_max_m: float = 2.0,
    sides: int = 16,
    params: PlannerParams | None = None,
    start_goal_clearance_m: float = 0.0,
):  # -> eval.formats.plans.Scenario
    """One random §5.2 scenario as an `eval.formats.plans.Scenario` (bounds (0, 0, size_m, size_m)).

    `extra` records the generator arguments so a saved scenario says where it came from.
    """
    from eval.formats.plans import Scenario

    lay = random_layout(
        n_objects,
        seed=seed,
        size_m=size_m,
        r_min_m=r_min_m,
        r_max_m=r_max_m,
        sides=sides,
        start_goal_clearance_m=start_goal_clearance_m,
    )
    extra = {
        "generator": "vvplan.eval.bench.random_scenario",
        "seed": int(seed),
        "n_objects": int(n_objects),
        "size_m": float(size_m),
        "r_min_m": float(r_min_m),
        "r_max_m": float(r_max_m),
        "sides": int(sides),
        "start_goal_clearance_m": float(start_goal_clearance_m),
    }
    return Scenario(
        bounds=(0.0, 0.0, float(size_m), float(size_m)),
        obstacles=lay.polygons,
        start=lay.start,
        goal=lay.goal,
        params=params if params is not None else PlannerParams(),
        extra=extra,
        source=f"random_scenario(n={n_objects}, seed={seed})",
    )
