"""Issue 3: every plan's cost is at least the Dubins distance and at least the shortest
EUCLIDEAN path around K (computed here independently: a visibility graph over the vertices of
buffer(O, d_min) and Dijkstra). Shapely's polygonal buffer is inscribed in the true offset, so a
path with clearance > d_min avoids it and the graph distance is a valid lower bound."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from eval.bench.scenarios import random_scenario
from planner import PlanStatus, plan
from planner.dubins import shortest_path


def euclidean_around(k_polys: list[shapely.Polygon], a: tuple[float, float],
                     b: tuple[float, float]) -> float:
    """Length of the shortest straight-line path from a to b that does not enter any polygon's
    interior (visibility graph over all polygon vertices)."""
    pts = [a, b]
    for k in k_polys:
        for ring in [k.exterior, *k.interiors]:
            pts.extend(tuple(c) for c in np.asarray(ring.coords)[:-1])
    xy = np.asarray(pts, dtype=np.float64)
    n = len(xy)
    i, j = np.triu_indices(n, 1)
    segs = shapely.linestrings(np.stack([xy[i], xy[j]], axis=1))
    blocked = np.zeros(len(segs), dtype=bool)
    if k_polys:
        inner = [k.buffer(-1e-6) for k in k_polys]
        tree = shapely.STRtree(inner)
        hits = tree.query(segs, predicate="intersects")
        blocked[np.unique(hits[0])] = True
    d = np.linalg.norm(xy[i] - xy[j], axis=1)
    ok = ~blocked
    g = csr_matrix((np.r_[d[ok], d[ok]], (np.r_[i[ok], j[ok]], np.r_[j[ok], i[ok]])), shape=(n, n))
    return float(dijkstra(g, indices=0)[1])


CASES = [(n, seed) for n in (3, 6, 10, 15) for seed in range(10)]


@pytest.mark.parametrize(("n", "seed"), CASES)
def test_cost_is_at_least_dubins_and_euclidean_around_k(n: int, seed: int) -> None:
    sc = random_scenario(n, seed=seed, size_m=60.0, start_goal_clearance_m=2.0)
    res = plan(list(sc.obstacles), sc.start, sc.goal, params=sc.params, bounds=sc.bounds)
    if res.status is not PlanStatus.OPTIMAL:
        pytest.skip(f"no path for this draw ({res.status.value})")
    dubins = shortest_path(sc.start, sc.goal, turn_radius_m=sc.params.turn_radius_m).length_m
    k = [o.buffer(sc.params.d_min_m, quad_segs=sc.params.buffer_quad_segs) for o in sc.obstacles]
    k_union = shapely.union_all(k)
    k_polys = list(getattr(k_union, "geoms", [k_union]))
    around = euclidean_around(k_polys, (sc.start.x, sc.start.y), (sc.goal.x, sc.goal.y))
    assert math.isfinite(around)
    assert res.cost >= dubins - 1e-6
    assert res.cost >= around - 1e-6


def test_euclidean_around_goes_round_a_square() -> None:
    square = shapely.box(-1, -1, 1, 1)
    got = euclidean_around([square], (-3.0, 0.0), (3.0, 0.0))
    assert got == pytest.approx(2 * math.hypot(2.0, 1.0) + 2.0)  # corner, top edge, corner
