"""Sound early no-path proof for the anytime planner: "n_s cannot get out" (paper §5.2).

The paper stops once the objects within 2r of n_s / n_g are in R and n_s (n_g) still has no
edge. Taken literally that can miss edges to FARTHER nodes, so we prove it instead:

1. Every roadmap edge out of n_s is a shortest Dubins curve to some node. A node farther than
   6r from n_s is reached by a CSC curve (the turning-circle centres are ≥ 4r apart, so CCC is
   not optimal), and that curve's first arc (angle α ∈ [0, 2π), left or right) followed by its
   straight crosses the circle of radius 4r around n_s before the final arc begins (the final
   arc stays within 2r of the target).
2. So if every prefix "arc α, then straight out to radius 4r" is blocked, no edge from n_s to
   any node farther than 6r can ever be valid. If, in addition, every group whose b comes
   within 6r of n_s is already in R and n_s has no out-edge, n_s never gets one: no path.
3. The prefixes are tested on a grid of α with step Δ (1°, then 0.25°, then 0.1° until one
   proves it: all prefixes share their first metres, so a small margin can decide). Two
   prefixes Δ/2 apart are at most 7r·Δ/2 apart (0.153 / 0.038 / 0.015 m for r = 2.5 m), so each is tested against B′ shrunk by a further
   7r·Δ/2 + 0.01 m (and the operating area grown by the same): "all grid prefixes blocked"
   then implies "every prefix blocked" for the real B′.

For n_g the same holds for the reversed motion (arrive at n_g = leave (x_g, y_g, ψ_g + π)).

Manoeuvre nodes (our addition, same in batch and anytime): when BOTH turning circles of n_s
(n_g) meet K or leave the operating area (`turning_circles_blocked`), every Dubins curve from it
starts with a constrained arc, and the shortest curves to the usual e_s / e_g targets are often
all blocked (a benchmark goal 1.3 m from the area's edge, facing two buoys, got its first e_g
edge only after 92 objects). For such a terminal the free prefixes "arc α, then straight out to
4r" of the test above (5° grid; the middle one of each run of free α, at most 4) become roadmap
nodes, joined to n_s by that motion (for n_g: the reversed motion "straight, then arc" into
n_g), re-checked against the true B′; they then take part in e_s / e_g like n_s / n_g. They only
add edges, so a path cost can only go down; on unconstrained terminals nothing changes.
"""

from __future__ import annotations

import math

import numpy as np
import shapely

from planner.clearance import EdgeIndex
from planner.geometry import Obstacles, collision_step_m, dubins_polylines
from planner.types import Pose2D

_GRIDS_RAD = tuple(math.radians(d) for d in (1.0, 0.25, 0.1))   # coarse → fine


def near_groups(obs: Obstacles, p: Pose2D, radius_m: float) -> np.ndarray:
    """Groups whose b may come within radius_m of p (conservative: object distance − db)."""
    if not obs.n:
        return np.empty(0, dtype=np.int64)
    d = obs.distances(p.x, p.y) - obs.db
    return np.unique(obs.group_of[d < radius_m])


def can_escape(obs: Obstacles, p: Pose2D, *, turn_radius_m: float,
               bounds: tuple[float, float, float, float] | None) -> bool:
    """False only if every forward curve leaving pose p as 'arc then straight' is blocked by B′
    before radius 4r (see module docstring). True means: not proven blocked.

    Grids 1°, 0.25°, 0.1°: a prefix free on a fine grid has a free coarse neighbour (Hausdorff
    bound), so each finer level only re-tests the α within Δ/2 of the previous level's free
    ones; the last level stops at the first free prefix."""
    turn = np.repeat(np.array([1.0, -1.0]), int(round(2 * math.pi / _GRIDS_RAD[0])))
    alpha = np.tile(np.arange(0.0, 2.0 * math.pi, _GRIDS_RAD[0]), 2)[: len(turn)]
    for level, step in enumerate(_GRIDS_RAD):
        last = level == len(_GRIDS_RAD) - 1
        if last:
            for c0 in range(0, len(alpha), 96):
                if _free(obs, p, turn_radius_m, bounds, step,
                         turn[c0:c0 + 96], alpha[c0:c0 + 96]).any():
                    return True
            return False
        free = _free(obs, p, turn_radius_m, bounds, step, turn, alpha)
        if not free.any():
            return False
        nxt = _GRIDS_RAD[level + 1]
        offs = np.arange(-step / 2.0, step / 2.0 + 1e-12, nxt)
        alpha = np.mod((alpha[free][:, None] + offs[None, :]).reshape(-1), 2.0 * math.pi)
        turn = np.repeat(turn[free], len(offs))
    return True


def _free(obs: Obstacles, p: Pose2D, turn_radius_m: float,
          bounds: tuple[float, float, float, float] | None, grid_rad: float,
          turn: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Which prefixes (turn ±1, arc angle a) miss B′ shrunk by the grid's Hausdorff bound."""
    r = turn_radius_m
    rho = 4.0 * r
    extra = 7.0 * r * grid_rad / 2.0 + 0.01
    m = len(a)
    starts = np.tile(np.array(p.as_tuple()), (m, 1))
    words = np.where(turn > 0, 0, 1).astype(np.int8)                 # LSL / RSR: arc, straight
    h0 = p.heading_rad
    ex = turn * r * (np.sin(h0 + turn * a) - math.sin(h0))
    ey = -turn * r * (np.cos(h0 + turn * a) - math.cos(h0))
    ux, uy = np.cos(h0 + turn * a), np.sin(h0 + turn * a)
    eu = ex * ux + ey * uy
    t = -eu + np.sqrt(np.maximum(eu * eu - (ex * ex + ey * ey) + rho * rho, 0.0))
    segs = np.stack([r * a, t, np.zeros_like(a)], axis=1)
    pts, off = dubins_polylines(starts, words, segs, turn_radius_m=r,
                                step_m=collision_step_m(r))
    blocked = np.zeros(m, dtype=bool)
    owner_pt = np.repeat(np.arange(m), np.diff(off))
    if bounds is not None:
        x0, y0, x1, y1 = bounds
        out = ((pts[:, 0] < x0 - extra) | (pts[:, 0] > x1 + extra)
               | (pts[:, 1] < y0 - extra) | (pts[:, 1] > y1 + extra))
        blocked[np.unique(owner_pt[out])] = True
    gids = near_groups(obs, p, rho + 1.0)
    if len(gids):
        # B′ cut to the square of half-side ρ + 1 m around p before it is shrunk: every
        # motion lies within ρ of p, and the clip edges (≥ ρ + 1 − extra away) stay out of
        # reach, so the test is the same while a large group's B′ is not shrunk whole
        x, y, h = p.x, p.y, rho + 1.0
        box = shapely.box(x - h, y - h, x + h, y + h)
        polys = [shapely.intersection(obs.group(int(g)).b_prime, box).buffer(-extra)
                 for g in gids]
        polys = [q for q in polys if not q.is_empty]
        # each polygon's compiled edge index (planner/clearance.py) against the whole
        # polylines still free: the same segments as GEOS's intersects (an answer can differ
        # only for a motion within rounding error of touching)
        for q in polys:
            EdgeIndex(np.array([q], dtype=object), 0.0).hits(pts, off, ~blocked, blocked)
    return ~blocked


# -- terminal manoeuvre nodes ----------------------------------------------------------------

_MANOEUVRE_GRID_RAD = math.radians(5.0)
_MANOEUVRE_MAX = 4


def turning_circles_blocked(obs: Obstacles, p: Pose2D, *, turn_radius_m: float,
                            bounds: tuple[float, float, float, float] | None) -> bool:
    """True when BOTH turning circles of pose p (radius r, tangent at p) meet K or leave the
    operating area: every Dubins curve from p then starts with a constrained arc, and the
    shortest curves to far nodes are often all blocked (a goal 1.3 m from the area's edge,
    facing two buoys, waits for ~90 objects before any e_g is free)."""
    r = turn_radius_m
    dk = obs.params.d_min_m
    near = np.empty(0, dtype=np.int64)
    if obs.n:
        # objects that can reach a circle through p (centre within r of p): |p o| ≤ 2r + d_min
        near = np.flatnonzero(obs.distances(p.x, p.y) <= 2.0 * r + dk)
    polys = obs.polys[near]
    nx, ny = -math.sin(p.heading_rad), math.cos(p.heading_rad)
    for side in (1.0, -1.0):
        cx, cy = p.x + side * r * nx, p.y + side * r * ny
        blocked = False
        if bounds is not None:
            x0, y0, x1, y1 = bounds
            blocked = cx - r < x0 or cx + r > x1 or cy - r < y0 or cy + r > y1
        if not blocked and len(near):
            # the circle meets K = buffer(O, d_min) iff some object has a point at a distance
            # in [r − d_min, r + d_min] from the centre: nearest point ≤ r + d_min and farthest
            # point (a vertex) ≥ r − d_min (the object is connected)
            c = shapely.Point(cx, cy)
            dmin = shapely.distance(polys, c)
            xy, idx = shapely.get_coordinates(polys, return_index=True)
            dmax = np.zeros(len(near))
            np.maximum.at(dmax, idx, np.hypot(xy[:, 0] - cx, xy[:, 1] - cy))
            blocked = bool(np.any((dmin <= r + dk) & (dmax >= r - dk)))
        if not blocked:
            return False
    return True


def manoeuvres(obs: Obstacles, p: Pose2D, *, turn_radius_m: float,
               bounds: tuple[float, float, float, float] | None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Representative free 'arc α then straight out to radius 4r' motions from pose p (the
    prefixes of the escape test on a 5° grid): the middle prefix of each run of consecutive
    free α per turn direction, at most `_MANOEUVRE_MAX` (longest runs first, ties by turn and
    α). Returns (turn ±1 (k,), arc length r·α (k,), straight length (k,)); the caller
    re-checks every motion against the true B′ before using it."""
    n = int(round(2.0 * math.pi / _MANOEUVRE_GRID_RAD))
    alpha_grid = np.arange(n) * _MANOEUVRE_GRID_RAD
    turn = np.repeat(np.array([1.0, -1.0]), n)
    alpha = np.tile(alpha_grid, 2)
    free = _free(obs, p, turn_radius_m, bounds, 0.0, turn, alpha).reshape(2, n)
    picks: list[tuple[int, int, int]] = []           # (-run length, side, index)
    for side in range(2):
        f = free[side]
        if not f.any():
            continue
        if f.all():
            picks.append((-n, side, 0))
            continue
        start = int(np.flatnonzero(~f)[0]) + 1        # rotate so a run never wraps
        g = np.roll(f, -start)
        k = 0
        while k < n:
            if g[k]:
                j = k
                while j + 1 < n and g[j + 1]:
                    j += 1
                picks.append((-(j - k + 1), side, (start + (k + j) // 2) % n))
                k = j + 1
            else:
                k += 1
    picks.sort()
    picks = picks[:_MANOEUVRE_MAX]
    if not picks:
        return np.empty(0), np.empty(0), np.empty(0)
    t_sign = np.array([1.0 if s == 0 else -1.0 for _, s, _ in picks])
    a = np.array([alpha_grid[i] for _, _, i in picks])
    r = turn_radius_m
    h0 = p.heading_rad
    ex = t_sign * r * (np.sin(h0 + t_sign * a) - math.sin(h0))
    ey = -t_sign * r * (np.cos(h0 + t_sign * a) - math.cos(h0))
    ux, uy = np.cos(h0 + t_sign * a), np.sin(h0 + t_sign * a)
    eu = ex * ux + ey * uy
    rho = 4.0 * r
    t = -eu + np.sqrt(np.maximum(eu * eu - (ex * ex + ey * ey) + rho * rho, 0.0))
    return t_sign, r * a, t
