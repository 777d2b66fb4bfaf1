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
"""

from __future__ import annotations

import math

import numpy as np
import shapely

from planner.geometry import Obstacles, collision_step_m, dubins_polylines, split_pieces
from planner.types import Pose2D

_GRIDS_RAD = tuple(math.radians(d) for d in (1.0, 0.25, 0.1))   # coarse → fine


def near_groups(obs: Obstacles, p: Pose2D, radius_m: float) -> np.ndarray:
    """Groups whose b may come within radius_m of p (conservative: object distance − db)."""
    if not obs.n:
        return np.empty(0, dtype=np.int64)
    d = shapely.distance(obs.polys, shapely.Point(p.x, p.y)) - obs.db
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
        polys = [obs.group(int(g)).b_prime.buffer(-extra) for g in gids]
        polys = [q for q in polys if not q.is_empty]
        if polys:
            tree = shapely.STRtree(polys)
            pieces, owner = split_pieces(pts, off, 5.0)
            hit = tree.query(pieces, predicate="intersects")
            blocked[np.unique(owner[hit[0]])] = True
    return ~blocked
