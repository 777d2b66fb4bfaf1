"""planner/geometry.py: the 2·d_safe groups, lazy group geometry and the collision checker
against straightforward references (buffer every object, test every pair / every polygon), over
the benchmark draws, the RobotX field map and a catalogue of awkward shapes."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import shapely
import shapely.affinity
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from eval.bench.scenarios import random_scenario, scenario_seed
from eval.formats.plans import load_scenario
from planner import geometry
from planner.geometry import (
    _TOUCH_EPS_M,
    _TURNS,
    CollisionChecker,
    DubinsLayout,
    Obstacles,
    _min_label_components,
    boundary_rings,
    dubins_polylines,
    make_ring,
    split_pieces,
)
from planner.types import PlannerParams, Pose2D

LEGS = Path(__file__).parent / "data" / "field_legs"
S0 = Pose2D(-500.0, -500.0, 0.0)      # far from every shape below: no start/goal relief
G0 = Pose2D(-520.0, -500.0, 0.0)


def reference_groups(polys, db: float, channel_m: float, quad_segs: int) -> np.ndarray:
    """The channel rule as stated: buffer everything, STRtree dwithin on the buffers."""
    b = shapely.buffer(np.asarray(polys, dtype=object), db, quad_segs=quad_segs)
    pairs = shapely.STRtree(b).query(b, predicate="dwithin", distance=channel_m)
    n = len(b)
    adj = coo_matrix((np.ones(pairs.shape[1]), (pairs[0], pairs[1])), shape=(n, n))
    _, labels = connected_components(adj, directed=False)
    first = np.full(labels.max() + 1, n)
    np.minimum.at(first, labels, np.arange(n))
    return np.unique(first[labels], return_inverse=True)[1]


def assert_groups(polys, params: PlannerParams, start: Pose2D = S0, goal: Pose2D = G0) -> None:
    obs = Obstacles(list(polys), params, start, goal)
    ref = reference_groups(polys, obs.db, obs.channel_m, params.buffer_quad_segs)
    np.testing.assert_array_equal(obs.group_of, ref)
    assert obs.n_groups == (ref.max() + 1 if len(ref) else 0)


def regular(cx: float, cy: float, r: float, sides: int, rot: float = 0.0) -> shapely.Polygon:
    a = rot + np.arange(sides) * 2 * math.pi / sides
    return shapely.Polygon(np.c_[cx + r * np.cos(a), cy + r * np.sin(a)])


def catalogue() -> list[shapely.Geometry]:
    """Awkward shapes, each roughly within 3 m of the origin."""
    ell = shapely.Polygon([(0, 0), (3, 0), (3, 1), (1, 1), (1, 3), (0, 3)])
    ring = shapely.Polygon([(-3, -3), (3, -3), (3, 3), (-3, 3)], [[(-2, -2), (-2, 2), (2, 2), (2, -2)]])
    comb = shapely.Polygon([(0, 0), (4, 0), (4, 1), (3.02, 1.0), (3, 0.95), (2.98, 1.0), (2, 1),
                            (1.99, 0.97), (1.98, 1.0), (0, 1)])            # shallow notches
    return [
        regular(0, 0, 1.0, 16, 0.3),
        regular(0, 0, 2.0, 3),                                   # sharp corners: 2-chord fillets
        regular(0, 0, 1.5, 5, 0.1),
        shapely.reverse(regular(0, 0, 1.2, 7)),                         # clockwise exterior
        shapely.Polygon([(0, 0), (3, 0.02), (0, 0.04)]),         # sliver
        shapely.Polygon([(0, 0), (1, 0), (1, 0), (1, 1), (0, 1)]),  # repeated vertex
        shapely.Polygon([(0, 0), (2, 0), (2, 1), (2, 2), (0, 2)]),  # collinear vertex
        ell, ring, comb,
        shapely.MultiPolygon([shapely.box(0, 0, 1, 1), shapely.box(2.5, 0, 3.5, 1)]),
        shapely.LineString([(0, 0), (2, 1)]),
        shapely.Point(0.5, 0.5),
        shapely.box(-1, -1, 1, 1),
    ]


@pytest.mark.parametrize("n", [25, 250, 500, 1000])
def test_groups_match_reference_on_benchmark_draws(n: int) -> None:
    params = PlannerParams()
    for i in range(3):
        sc = random_scenario(n, seed=scenario_seed(7, n, i), params=params)
        assert_groups(sc.obstacles, params, sc.start, sc.goal)


def test_groups_match_reference_on_robotx_field() -> None:
    for leg in (1, 5):
        scen = load_scenario(LEGS / f"field_leg{leg}.json")
        assert_groups(scen.obstacles, scen.params, scen.start, scen.goal)


@pytest.mark.parametrize("quad_segs", [1, 2, 4, 8])
def test_groups_match_reference_across_the_decision_band(quad_segs: int) -> None:
    """Pairs of catalogue shapes whose gap sweeps 2·db·cos(…) + channel … 2·db + channel: the
    pairs that the cheap bounds may not decide and the exact buffer test must."""
    params = PlannerParams(buffer_quad_segs=quad_segs)
    obs = Obstacles([], params, S0, G0)
    shapes = catalogue()
    lo = 2 * obs.db * math.cos(3 * math.pi / (8 * quad_segs)) + obs.channel_m - 0.05
    hi = 2 * obs.db + obs.channel_m + 0.05
    rng = np.random.default_rng(quad_segs)
    polys = []
    x = 0.0
    for k in range(60):
        a, b = shapes[k % len(shapes)], shapes[int(rng.integers(len(shapes)))]
        gap = lo + (hi - lo) * (k / 59)
        a = shapely.affinity.translate(a, x - shapely.bounds(a)[2], 0.0)
        # place b to the right of a at exactly `gap` (distances of the objects themselves)
        b = shapely.affinity.translate(b, x + 10.0 - shapely.bounds(b)[0], rng.uniform(-1, 1))
        d = shapely.distance(a, b)
        b = shapely.affinity.translate(b, gap - d, 0.0)
        polys += [a, b]
        x += 60.0
    assert_groups(polys, params)


def test_groups_match_reference_on_a_dense_mixed_field() -> None:
    params = PlannerParams()
    rng = np.random.default_rng(11)
    shapes = catalogue()
    polys = [shapely.affinity.rotate(
        shapely.affinity.translate(shapes[int(rng.integers(len(shapes)))], *rng.uniform(0, 150, 2)),
        rng.uniform(0, 360)) for _ in range(250)]
    polys.append(shapely.Polygon())                           # an empty geometry: its own group
    assert_groups(polys, params)


@pytest.mark.parametrize("quad_segs", [1, 2, 3, 4, 6, 8])
def test_convex_buffer_bounds_hold(quad_segs: int) -> None:
    """The containment facts group_labels relies on, for convex polygons: the GEOS buffer lies
    within db of the polygon and holds its db·cos(widest chord / 2) offset."""
    from planner.geometry import _discs

    db = 5.1
    rng = np.random.default_rng(quad_segs)
    polys = [regular(0, 0, rng.uniform(0.3, 3), int(rng.integers(3, 40)), rng.uniform(0, 6))
             for _ in range(60)]
    polys += [shapely.convex_hull(shapely.MultiPoint(rng.normal(0, 2, (int(rng.integers(3, 20)), 2))))
              for _ in range(60)]
    polys = [p for p in polys if p.geom_type == "Polygon" and p.area > 1e-3]
    arr = np.asarray(polys, dtype=object)
    cen, r_out, r_inner, chord = _discs(arr, quad_segs)
    assert np.isfinite(r_inner).all()                          # all recognised as convex
    buf = shapely.buffer(arr, db, quad_segs=quad_segs)
    inner = shapely.distance(arr, shapely.boundary(buf))
    assert (inner >= db * np.cos(chord / 2) - 1e-9).all()
    assert (shapely.hausdorff_distance(buf, arr) <= db + 1e-9).all()
    # the discs: c ± r_inner inside the polygon, the polygon inside c ± r_out
    pts = shapely.points(cen)
    assert (shapely.distance(pts, shapely.boundary(arr)) >= r_inner - 1e-9).all()
    assert shapely.contains(arr, pts).all()
    assert (shapely.hausdorff_distance(pts, arr) <= r_out + 1e-9).all()


def test_min_label_components_matches_scipy() -> None:
    rng = np.random.default_rng(3)
    for n in (1, 2, 10, 300):
        for m in (0, 1, n // 2, 3 * n):
            i, j = rng.integers(0, n, m), rng.integers(0, n, m)
            lab = _min_label_components(n, i, j)
            adj = coo_matrix((np.ones(m), (i, j)), shape=(n, n))
            _, ref = connected_components(adj, directed=False)
            first = np.full(ref.max() + 1, n)
            np.minimum.at(first, ref, np.arange(n))
            np.testing.assert_array_equal(lab, first[ref])
    chain = np.arange(999)
    np.testing.assert_array_equal(_min_label_components(1000, chain[::-1] + 1, chain[::-1]),
                                  np.zeros(1000))


def full_b_prime(obs: Obstacles, g: int) -> shapely.Geometry:
    """B′ by its definition ((b − SG) ∪ K_relieved) shrunk by ε, without shortcuts."""
    grp = obs.group(g)
    b_minus = grp.b.difference(obs.sg)
    return shapely.union_all([b_minus, grp.k_relieved]).buffer(
        -_TOUCH_EPS_M, quad_segs=obs.params.buffer_quad_segs)


def test_lazy_group_geometry_matches_definition() -> None:
    params = PlannerParams()
    rng = np.random.default_rng(5)
    shapes = catalogue()[:11]
    polys = [shapely.affinity.translate(shapes[int(rng.integers(len(shapes)))], *rng.uniform(0, 80, 2))
             for _ in range(60)]
    start, goal = Pose2D(40.0, 40.0, 0.3), Pose2D(10.0, 70.0, -2.0)
    polys = [p for p in polys if shapely.distance(p, shapely.Point(40, 40)) > 2
             and shapely.distance(p, shapely.Point(10, 70)) > 2]
    obs = Obstacles(polys, params, start, goal)
    for g in range(obs.n_groups):
        grp = obs.group(g)
        idx = obs.members[g]
        b = shapely.union_all(shapely.buffer(obs.polys[idx], obs.db, quad_segs=4))
        assert shapely.equals(grp.b, b)
        assert shapely.equals(grp.k, shapely.union_all(shapely.buffer(obs.polys[idx], obs.dk,
                                                                      quad_segs=4)))
        assert shapely.normalize(grp.b_prime).equals_exact(shapely.normalize(full_b_prime(obs, g)), 0)
        ref = [make_ring(np.asarray(r.coords)[:-1]) for poly in getattr(grp.b, "geoms", [grp.b])
               for r in (lambda o: [o.exterior, *o.interiors])(shapely.orient_polygons(poly))]
        got = grp.rings
        assert len(got) == len(ref)
        for a, r in zip(got, ref, strict=True):
            np.testing.assert_array_equal(a.xy, r.xy)
            np.testing.assert_array_equal(a.heading_rad, r.heading_rad)
            np.testing.assert_array_equal(a.convex, r.convex)


def test_boundary_rings_of_nothing_and_collections() -> None:
    assert boundary_rings(shapely.Polygon()) == []
    gc = shapely.GeometryCollection([shapely.box(0, 0, 1, 1), shapely.LineString([(0, 0), (1, 1)])])
    rings = boundary_rings(gc)
    assert len(rings) == 1 and rings[0].convex.all() and len(rings[0].xy) == 4


def test_base_reuse_shares_static_parts() -> None:
    params = PlannerParams()
    sc = random_scenario(200, seed=scenario_seed(1, 200, 0), params=params)
    first = Obstacles(list(sc.obstacles), params, sc.start, sc.goal)
    g = int(first.group_of[0])
    first.group(g)
    other = Obstacles(list(sc.obstacles), params, sc.goal, sc.start, base=first)
    assert other.group_of is first.group_of and other.aabb_tree is first.aabb_tree
    assert other.b_of(first.members[g])[0] is first.b_of(first.members[g])[0]  # buffers shared
    assert not other.is_refined(g)                                               # SG differs
    np.testing.assert_allclose(other.lower_bounds(sc.goal, sc.start),
                               first.lower_bounds(sc.start, sc.goal))
    assert other.clearance(sc.start.x, sc.start.y) == first.clearance(sc.start.x, sc.start.y)


def random_curves_and_brute_force(obs: Obstacles, box: tuple[float, float, float, float],
                                  n: int, *, seed: int, max_seg_m: float):
    """n random Dubins-shaped polylines in box, their lines, and the brute-force answer of
    free_polylines: True where a line misses the union of every group's B′ (a single point
    has no segment to check)."""
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = box
    starts = np.c_[rng.uniform(x0, x1, n), rng.uniform(y0, y1, n),
                   rng.uniform(-math.pi, math.pi, n)]
    words = rng.integers(0, len(_TURNS), n).astype(np.int8)
    segs = rng.uniform(0, max_seg_m, (n, 3)) * (rng.random((n, 3)) < 0.8)
    pts, off = dubins_polylines(starts, words, segs, turn_radius_m=2.5, step_m=0.4)
    bp = shapely.union_all([obs.group(g).b_prime for g in range(obs.n_groups)])
    lines = np.asarray([shapely.LineString(pts[a:b]) if b - a > 1 else shapely.Point(pts[a])
                        for a, b in zip(off[:-1], off[1:], strict=True)], dtype=object)
    ref = ~shapely.intersects(bp, lines) | (np.diff(off) < 2)
    return pts, off, lines, ref


def test_checker_matches_brute_force_and_refines_only_what_it_meets() -> None:
    params = PlannerParams()
    sc = random_scenario(300, seed=scenario_seed(2, 300, 0), params=params)
    obs = Obstacles(list(sc.obstacles), params, sc.start, sc.goal)
    lazy = CollisionChecker(obs, refine_all=False, bounds=sc.bounds)
    batch = CollisionChecker(obs, refine_all=True, bounds=sc.bounds)
    pts, off, lines, ref = random_curves_and_brute_force(obs, (0.0, 0.0, 500.0, 500.0), 400,
                                                          seed=0, max_seg_m=40.0)
    for _ in range(2):                            # second round: everything refined already
        np.testing.assert_array_equal(lazy.free_polylines(pts, off), ref)
    np.testing.assert_array_equal(batch.free_polylines(pts, off), ref)
    # only groups whose AABB some line meets are refined, and for every free line all of them
    # (an accepted edge has been checked against the true B′ of everything it comes near)
    reach = shapely.STRtree(obs.aabb).query(lines, predicate="intersects")
    refined = lazy._refined
    assert set(np.flatnonzero(refined)) <= set(obs.group_of[reach[1]].tolist())
    free_line = ref[reach[0]] & (np.diff(off) >= 2)[reach[0]]
    assert refined[obs.group_of[reach[1][free_line]]].all()
    assert 0 < refined.sum() < obs.n_groups


def test_checker_on_few_groups_tests_whole_lines_like_the_brute_force() -> None:
    """With at most _INDEX_GROUPS refined groups (the RobotX field map: one), free_polylines
    tests whole lines by the B′ edge indices (no pieces, no tree): the same answers as the
    brute force, before and after the groups are refined."""
    sc = load_scenario(str(LEGS / "field_leg3.json"))
    obs = Obstacles(list(sc.obstacles), sc.params, sc.start, sc.goal)
    assert 1 <= obs.n_groups <= geometry._INDEX_GROUPS
    pts, off, _, ref = random_curves_and_brute_force(obs, sc.bounds, 600, seed=9,
                                                      max_seg_m=25.0)
    assert 0.05 < ref.mean() < 0.95
    lazy = CollisionChecker(obs, refine_all=False, bounds=sc.bounds)
    for _ in range(2):                  # the first call refines, the second has all refined
        np.testing.assert_array_equal(lazy.free_polylines(pts, off), ref)
    assert lazy._refined.all()
    batch = CollisionChecker(obs, refine_all=True, bounds=sc.bounds)
    np.testing.assert_array_equal(batch.free_polylines(pts, off), ref)


def test_split_pieces_cover_each_polyline() -> None:
    rng = np.random.default_rng(4)
    cnt = rng.integers(0, 9, 80)
    cnt[:3] = (0, 1, 2)
    off = np.r_[0, np.cumsum(cnt)]
    pts = np.cumsum(rng.normal(0, 6, (off[-1], 2)), axis=0)
    pieces, owner = split_pieces(pts, off, 10.0)
    assert np.all(np.diff(owner) >= 0)
    for i, (a, b) in enumerate(zip(off[:-1], off[1:], strict=True)):
        mine = pieces[owner == i]
        if b - a < 2:
            assert not len(mine)
            continue
        line = shapely.LineString(pts[a:b])
        assert abs(shapely.length(mine).sum() - line.length) < 1e-9
        assert shapely.union_all(mine).buffer(1e-9).covers(line)
        assert (shapely.length(mine) <= 2 * 10.0 + 1e-9).all()      # ≤ piece_m + one segment
    assert split_pieces(np.empty((0, 2)), np.array([0]), 10.0)[0].shape == (0,)


def _advance(pose: np.ndarray, turn: np.ndarray, d_m: np.ndarray, r: float) -> np.ndarray:
    """Reference pose after d_m along a straight (turn 0) or an arc of radius r (turn ±1),
    the arc by rotating about its turning centre."""
    x, y, h = pose[:, 0], pose[:, 1], pose[:, 2]
    t = turn.astype(float)
    h2 = h + t * d_m / r
    cx, cy = x - t * r * np.sin(h), y + t * r * np.cos(h)
    arc_x, arc_y = cx + t * r * np.sin(h2), cy - t * r * np.cos(h2)
    straight = turn == 0
    return np.stack([np.where(straight, x + d_m * np.cos(h), arc_x),
                     np.where(straight, y + d_m * np.sin(h), arc_y), h2], axis=1)


def test_dubins_polylines_matches_per_sample_advance() -> None:
    rng = np.random.default_rng(6)
    n = 200
    starts = np.c_[rng.uniform(-50, 50, (n, 2)), rng.uniform(-4, 4, n)]
    words = rng.integers(0, len(_TURNS), n).astype(np.int8)
    segs = rng.uniform(0, 12, (n, 3)) * (rng.random((n, 3)) < 0.8)
    r, step = 2.5, 0.45
    pts, off = dubins_polylines(starts, words, segs, turn_radius_m=r, step_m=step)
    for i in range(n):
        ref = [starts[i, :2]]
        pose = starts[i:i + 1]
        for k in range(3):
            t, L = _TURNS[words[i], k], segs[i, k]
            if L <= 0:
                continue
            m = 1 if t == 0 else int(math.ceil(L / step))
            for s in range(1, m + 1):
                ref.append(_advance(pose, np.array([t]), np.array([L * s / m]), r)[0, :2])
            pose = _advance(pose, np.array([t]), np.array([L]), r)
        np.testing.assert_allclose(pts[off[i]:off[i + 1]], np.array(ref), rtol=0, atol=1e-9)


def test_dubins_layout_probe_and_take_give_the_polylines_own_vertices() -> None:
    """The probe points are vertices of the full polylines, bit for bit (so a probe inside B′
    means the polyline meets B′), and a layout restricted to some paths gives their
    polylines unchanged."""
    rng = np.random.default_rng(11)
    n = 300
    starts = np.c_[rng.uniform(-50, 50, (n, 2)), rng.uniform(-4, 4, n)]
    words = rng.integers(0, len(_TURNS), n).astype(np.int8)
    segs = rng.uniform(0, 12, (n, 3)) * (rng.random((n, 3)) < 0.8)
    lay = DubinsLayout(starts, words, segs, turn_radius_m=2.5, step_m=0.45)
    pts, off = lay.polylines()
    probe, owner = lay.probe()
    assert np.all(np.diff(np.sort(owner)) >= 0) and set(owner.tolist()) <= set(range(n))
    # every path with a non-empty segment is probed: its end point at least
    assert set(owner.tolist()) == set(np.flatnonzero(np.diff(off) > 1).tolist())
    bits = pts.view(np.int64)
    for p, i in zip(probe.view(np.int64), owner, strict=True):
        assert (bits[off[i]:off[i + 1]] == p).all(axis=1).any()
    idx = np.array([5, 0, 17, 299, 42])
    sub_pts, sub_off = lay.take(idx).polylines()
    for j, i in enumerate(idx):
        np.testing.assert_array_equal(sub_pts[sub_off[j]:sub_off[j + 1]], pts[off[i]:off[i + 1]])


def test_checker_inside_is_the_interior_of_refined_b_prime() -> None:
    params = PlannerParams()
    sc = random_scenario(300, seed=scenario_seed(2, 300, 0), params=params)
    obs = Obstacles(list(sc.obstacles), params, sc.start, sc.goal)
    chk = CollisionChecker(obs, refine_all=False, bounds=sc.bounds)
    rng = np.random.default_rng(2)
    xy = rng.uniform(0, 500, (20000, 2))
    assert not chk.inside(xy).any()                 # nothing refined: nothing looked at
    # a few groups (pairs from the numpy box test), then many (from the STRtree)
    for gids in (np.arange(0, 60, 6), np.arange(0, obs.n_groups, 3)):
        chk.refine(gids)
        done = np.flatnonzero(chk._refined)
        bp = shapely.union_all([obs.group(g).b_prime for g in done])
        ref = shapely.contains_xy(bp, xy[:, 0], xy[:, 1])
        assert ref.sum() > 20
        np.testing.assert_array_equal(chk.inside(xy), ref)
    assert len(done) > geometry._INDEX_GROUPS


def test_probed_dubins_checks_equal_the_full_check() -> None:
    """Roadmap._check_some (probe, then the full polylines of the curves it left) gives the
    validity the full polylines give, on the RobotX field map with its groups refined."""
    from planner import dubins
    from planner.roadmap import Roadmap

    sc = load_scenario(str(LEGS / "field_leg3.json"))
    obs = Obstacles(list(sc.obstacles), sc.params, sc.start, sc.goal)
    chk = CollisionChecker(obs, refine_all=True, bounds=sc.bounds)
    rm = Roadmap(obs, chk, sc.params, sc.start, sc.goal, profile={}, clock=lambda: 0.0)
    rng = np.random.default_rng(5)
    x0, y0, x1, y1 = sc.bounds
    n = 1500
    a = np.c_[rng.uniform(x0, x1, n), rng.uniform(y0, y1, n), rng.uniform(-4, 4, n)]
    b = np.c_[a[:, :2] + rng.normal(0, 12, (n, 2)), rng.uniform(-4, 4, n)]
    _, word, seg = dubins.shortest_lengths(a, b, turn_radius_m=rm.r)
    got, _ = rm._check_some(a, word, seg, 0.0)
    # reference by brute force: every sample in bounds and the whole line off the union of B′
    pts, off = dubins_polylines(a, word, seg, turn_radius_m=rm.r, step_m=rm.step)
    inb = np.logical_and.reduceat(chk.in_bounds(pts), off[:-1])
    bp = shapely.union_all([obs.group(g).b_prime for g in range(obs.n_groups)])
    lines = np.asarray([shapely.LineString(pts[p:q]) if q - p > 1 else shapely.Point(pts[p])
                        for p, q in zip(off[:-1], off[1:], strict=True)], dtype=object)
    ref = inb & (~shapely.intersects(bp, lines) | (np.diff(off) < 2))
    np.testing.assert_array_equal(got, ref)
    assert 0.05 < ref.mean() < 0.95
    # the probe decided a good share of the invalid ones by itself
    probe, owner = DubinsLayout(a, word, seg, turn_radius_m=rm.r, step_m=rm.step).probe()
    early = np.zeros(n, dtype=bool)
    early[owner[chk.inside(probe)]] = True
    assert not (early & ref).any()
    assert early.sum() > 0.3 * (~ref).sum()


def test_planner_reuse_gives_the_plans_of_fresh_planners() -> None:
    """Several queries on one VVPlanner share buffers, groups and group geometry (`base=`);
    each plan equals the one a fresh planner makes."""
    from planner import VVPlanner, plan

    params = PlannerParams()
    sc = random_scenario(120, seed=scenario_seed(3, 120, 0), params=params)
    rng = np.random.default_rng(8)
    pl = VVPlanner(list(sc.obstacles), params, bounds=sc.bounds)
    poses = [sc.start, sc.goal] + [Pose2D(*rng.uniform(20, 480, 2), rng.uniform(-3, 3))
                                   for _ in range(3)]
    for s, g in zip(poses, poses[1:] + poses[:1], strict=True):
        shared = pl.plan(s, g)
        fresh = plan(list(sc.obstacles), s, g, params=params, bounds=sc.bounds)
        assert shared.status == fresh.status
        if fresh.cost is not None:
            assert shared.cost == fresh.cost
            np.testing.assert_array_equal(shared.poses, fresh.poses)
