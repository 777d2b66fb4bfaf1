"""The vectorised building blocks of planner/voronoi.py against plain references: the diagram
read from pyvoronoi's cells vs its per-edge reader, the batch parabola sampler, segment
splitting, bridge pruning, row de-duplication, clipping and ports."""

from __future__ import annotations

import numpy as np
import pytest
import pyvoronoi
import shapely

from eval.bench.scenarios import random_scenario, scenario_seed
from planner import voronoi as V
from planner.types import PlannerParams


def _isegs(k: shapely.Geometry) -> np.ndarray:
    segs = V._site_segments(k)
    origin = np.round(segs.reshape(-1, 2).mean(axis=0))
    isegs = np.round((segs - origin) * V._SCALE).astype(np.int64)
    return isegs[np.any(isegs[:, 0] != isegs[:, 1], axis=1)]


def _site_sets() -> list[np.ndarray]:
    dock = shapely.Polygon([(0, 0), (12, 0), (12, 10), (8, 10), (8, 3), (4, 3), (4, 10),
                            (0, 10)])
    boxes = shapely.union_all([shapely.box(0, 0, 4, 4), shapely.box(5, 0, 9, 4)])
    annulus = shapely.Point(0, 0).buffer(10).difference(shapely.Point(0, 0).buffer(6))
    touching = shapely.union_all([shapely.box(0, 0, 4, 4), shapely.box(4, 4, 8, 8)])
    shapes = [dock.buffer(1.5, quad_segs=4), boxes.buffer(1.5, quad_segs=4),
              annulus.buffer(1.0, quad_segs=4), touching.buffer(0.5, quad_segs=2),
              shapely.box(0, 0, 3, 3)]
    params = PlannerParams()
    for i in range(2):
        sc = random_scenario(25, seed=scenario_seed(0, 25, i), params=params)
        polys = list(sc.obstacles)
        shapes.append(shapely.union_all(shapely.buffer(polys, params.d_min_m, quad_segs=4)))
    return [_isegs(k) for k in shapes]


@pytest.mark.parametrize("isegs", _site_sets())
def test_diagram_from_cells_matches_edge_reader(isegs: np.ndarray) -> None:
    d = V._diagram(isegs)
    assert d is not None
    pv = pyvoronoi.Pyvoronoi(1)
    for s in isegs.tolist():
        pv.AddSegment(s)
    pv.Construct()
    ref = V._diagram_by_edges(pv, d.vxy, d.cells)
    assert np.array_equal(d.vxy, [(v.X, v.Y) for v in pv.GetVertices()])
    assert np.array_equal(d.cells, [(c.site, c.contains_point, c.source_category)
                                    for c in pv.GetCells()])
    for name in ("start", "end", "twin", "cell", "primary", "linear"):
        assert np.array_equal(getattr(d, name), getattr(ref, name)), name
    assert (~d.primary).any()


def test_diagram_of_a_dock_has_curved_edges() -> None:
    d = V._diagram(_site_sets()[0])
    assert d is not None and (~d.linear).any() and (d.linear & d.primary).any()


def test_diagram_of_one_segment_is_empty() -> None:
    assert V._diagram(np.array([[[0, 0], [1000, 0]]])) is None


def test_parabolas_lie_on_their_curves() -> None:
    rng = np.random.default_rng(3)
    n = 200
    p0 = rng.uniform(-5e4, 5e4, (n, 2))
    ang = rng.uniform(0, 2 * np.pi, n)
    u = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    seg = np.stack([p0, p0 + u * rng.uniform(100, 5e4, n)[:, None]], axis=1)
    nrm = np.stack([-u[:, 1], u[:, 0]], axis=1)
    h = rng.uniform(10, 5e3, n) * rng.choice([-1.0, 1.0], n)      # focus on either side
    tp = rng.uniform(-1e4, 1e4, n)
    focus = p0 + tp[:, None] * u + h[:, None] * nrm

    def on_curve(t: np.ndarray) -> np.ndarray:
        y = ((t - tp) ** 2 + h * h) / (2 * h)
        return p0 + t[:, None] * u + y[:, None] * nrm

    ta = tp + rng.uniform(-2e4, 2e4, n)
    tb = tp + rng.uniform(-2e4, 2e4, n)
    a, b = on_curve(ta), on_curve(tb)
    max_err = 10.0
    count, pts = V._parabolas(focus, seg, a, b, max_err)
    assert len(pts) == count.sum() and (count >= 2).all() and (count <= 65).all()
    first = np.cumsum(count) - count
    assert np.array_equal(pts[first], a) and np.array_equal(pts[first + count - 1], b)
    k = np.repeat(np.arange(n), count)
    # every sample is equidistant from the focus and the directrix
    line_d = np.abs(np.einsum("ij,ij->i", pts - p0[k], nrm[k]))
    assert np.allclose(np.linalg.norm(pts - focus[k], axis=1), line_d, rtol=1e-7, atol=1e-6)
    # chord error: the curve point between two samples is within max_err of their chord
    # (up to the 64-point cap on very long arcs)
    same = np.flatnonzero(k[1:] == k[:-1])
    tt = np.einsum("ij,ij->i", (pts[same] + pts[same + 1]) / 2 - p0[k[same]], u[k[same]])
    y = ((tt - tp[k[same]]) ** 2 + h[k[same]] ** 2) / (2 * h[k[same]])
    curve_mid = p0[k[same]] + tt[:, None] * u[k[same]] + y[:, None] * nrm[k[same]]
    err = np.linalg.norm(curve_mid - (pts[same] + pts[same + 1]) / 2, axis=1)
    capped = count[k[same]] == 65
    assert (err[~capped] <= max_err * 1.01).all()


def test_degenerate_parabolas_are_chords() -> None:
    focus = np.array([[5.0, 0.0], [3.0, 3.0]])
    seg = np.array([[[0.0, 0.0], [10.0, 0.0]],     # focus on the line
                    [[1.0, 1.0], [1.0, 1.0]]])     # zero-length segment
    a = np.array([[0.0, 1.0], [2.0, 2.0]])
    b = np.array([[9.0, 1.0], [4.0, 5.0]])
    count, pts = V._parabolas(focus, seg, a, b, 1.0)
    assert count.tolist() == [2, 2]
    assert np.array_equal(pts, [a[0], b[0], a[1], b[1]])


def _split_reference(a, b, edges):
    """Plain all-pairs loop, the same crossing formula."""
    ts = [[] for _ in range(len(a))]
    for k in range(len(a)):
        for c, e in edges:
            lo, hi = np.minimum(a[k], b[k]), np.maximum(a[k], b[k])
            if not (np.all(lo <= np.maximum(c, e) + 1e-9)
                    and np.all(np.minimum(c, e) <= hi + 1e-9)):
                continue
            d, f, w = b[k] - a[k], e - c, c - a[k]
            den = d[0] * f[1] - d[1] * f[0]
            if abs(den) <= 1e-15:
                continue
            t = (w[0] * f[1] - w[1] * f[0]) / den
            u = (w[0] * d[1] - w[1] * d[0]) / den
            if 1e-9 < t < 1 - 1e-9 and 0 <= u <= 1:
                ts[k].append(t)
    pa = [a[k] for k in range(len(a)) if not ts[k]]
    pb = [b[k] for k in range(len(a)) if not ts[k]]
    ps = [k for k in range(len(a)) if not ts[k]]
    for k in range(len(a)):
        if ts[k]:
            tt = np.array([0.0, *sorted(ts[k]), 1.0])
            p = a[k][None, :] + (b[k] - a[k])[None, :] * tt[:, None]
            pa += list(p[:-1])
            pb += list(p[1:])
            ps += [k] * (len(tt) - 1)
    return np.array(pa), np.array(pb), np.array(ps)


def test_split_at_edges_matches_all_pairs_reference() -> None:
    rng = np.random.default_rng(5)
    a = rng.uniform(0, 20, (60, 2))
    b = a + rng.normal(0, 4, (60, 2))
    ring = np.asarray(shapely.Point(10, 10).buffer(6, quad_segs=4).exterior.coords)
    edges = np.concatenate([np.stack([ring[:-1], ring[1:]], axis=1),
                            rng.uniform(0, 20, (20, 2, 2))])
    a[0], b[0] = ring[2], ring[2] + [3.0, 0.0]          # starts on a vertex of the ring
    got = V._split_at_edges(a, b, edges)
    ref = _split_reference(a, b, edges)
    assert len(got[0]) > len(a)
    for g, r in zip(got, ref, strict=True):
        assert np.array_equal(g, r)


def _prune_reference(seg, bridge, on_b, n_pts):
    for _ in range(len(seg)):
        deg = np.bincount(seg.reshape(-1), minlength=n_pts)
        dead_pt = (deg == 1) & ~on_b
        dead = bridge & (dead_pt[seg[:, 0]] | dead_pt[seg[:, 1]])
        if not dead.any():
            break
        seg, bridge = seg[~dead], bridge[~dead]
    return seg, bridge


@pytest.mark.parametrize("seed", range(8))
def test_prune_bridges_matches_round_based_reference(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n_pts = 40
    seg = rng.integers(0, n_pts, (60, 2))
    seg = seg[seg[:, 0] != seg[:, 1]]
    # long dangling chains, as sampled parabolas make them
    chain_pts = np.arange(n_pts, n_pts + 15)
    seg = np.concatenate([seg, np.stack([np.r_[3, chain_pts[:-1]], chain_pts], axis=1)])
    n_pts += 15
    bridge = rng.random(len(seg)) < 0.7
    on_b = rng.random(n_pts) < 0.2
    pts = np.zeros((n_pts, 2))
    got = V._prune_bridges(pts, seg, bridge, on_b)
    ref = _prune_reference(seg, bridge, on_b, n_pts)
    assert np.array_equal(got[0], ref[0]) and np.array_equal(got[1], ref[1])


def test_unique_rows_matches_numpy() -> None:
    rng = np.random.default_rng(1)
    key = np.round(rng.integers(0, 6, (300, 2)) * 0.5 + 1e-7 * rng.integers(0, 2, (300, 2)), 6)
    for k in (key, np.concatenate([key, [[0.0, -0.0], [-0.0, 1.0], [0.0, 1.0]]])):
        uniq, inv = V._unique_rows(k)
        ref_u, ref_i = np.unique(k, axis=0, return_inverse=True)
        assert np.array_equal(uniq, ref_u) and np.array_equal(inv, ref_i.reshape(-1))


def test_clip_lines_matches_geos_intersection() -> None:
    rng = np.random.default_rng(2)
    region = shapely.Polygon([(0, 0), (30, 0), (30, 30), (18, 30), (18, 10), (12, 10),
                              (12, 30), (0, 30)], holes=[[(3, 3), (8, 3), (8, 8), (3, 8)]])
    count = rng.integers(2, 7, 150)
    start = rng.uniform(-5, 35, (150, 2))
    coords = np.repeat(start, count, axis=0) + rng.normal(0, 1.5, (count.sum(), 2))
    coords[1] = coords[0]                                  # a repeated point
    # (many of these random polylines cross themselves, which GEOS nodes)
    shapely.prepare(region)
    a, b = V._clip_lines(coords, count, region)
    lines = shapely.linestrings(coords, indices=np.repeat(np.arange(150), count))
    parts = shapely.get_parts(shapely.intersection(lines, region))
    parts = parts[shapely.get_type_id(parts) == 1]
    c, pidx = shapely.get_coordinates(parts, return_index=True)
    same = pidx[1:] == pidx[:-1]
    assert np.array_equal(a, c[:-1][same]) and np.array_equal(b, c[1:][same])


def test_ports() -> None:
    pts = np.zeros((6, 2))
    seg = np.array([[0, 1], [1, 2], [2, 3], [1, 4], [4, 5]])
    on_b = np.array([True, False, True, True, False, False])
    on_circle = np.array([False, False, False, False, True, False])
    # 0: ∂b, one neighbour → entry; 2: ∂b, two → two-way; 3: ∂b end → entry; 4: circle, two
    assert V._ports(pts, seg, on_b, on_circle) == ((0, (1,)), (2, (1, 3)), (3, (2,)),
                                                   (4, (1, 5)))
    assert V._ports(pts, seg, on_b, None) == ((0, (1,)), (2, (1, 3)), (3, (2,)))


def test_a_nan_vertex_drops_only_its_edges(monkeypatch: pytest.MonkeyPatch) -> None:
    """Boost returned one NaN vertex among 1797 in a 1000-object scene (§5.2 seed 0, batch):
    its edges crashed the parabola sampler. They are now left out like infinite edges, and
    every other V′ piece stays."""
    from planner.geometry import Obstacles
    from planner.types import Pose2D

    dock = shapely.Polygon([(0, 0), (12, 0), (12, 10), (8, 10), (8, 3), (4, 3), (4, 10),
                            (0, 10)])
    params = PlannerParams()
    obs = Obstacles([dock, shapely.box(16, 0, 19, 3)], params, Pose2D(-30, -30, 0.0),
                    Pose2D(40, 40, 0.0))
    grp = obs.group(0)
    polys = obs.polys[grp.objects]
    a0, b0, _ = V._clipped_pieces(grp, polys)
    assert len(a0)
    real = V._diagram

    def with_nan(isegs: np.ndarray) -> V._Diagram | None:
        d = real(isegs)
        assert d is not None
        # the vertex at the end of a kept piece (integer frame as in _clipped_pieces)
        origin = np.round(V._site_segments(grp.k).reshape(-1, 2).mean(axis=0))
        target = (b0[len(b0) // 2] - origin) * V._SCALE
        v = int(np.argmin(np.hypot(*(d.vxy - target).T)))
        vxy = d.vxy.copy()
        vxy[v] = np.nan
        return d._replace(vxy=vxy)

    monkeypatch.setattr(V, "_diagram", with_nan)
    a, b, _ = V._clipped_pieces(grp, polys)
    assert np.isfinite(a).all() and np.isfinite(b).all()
    assert 0 < len(a) < len(a0)
    # every piece left is one of the pieces without the NaN vertex
    key0 = {tuple(np.round(np.r_[p, q], 9)) for p, q in zip(a0, b0, strict=True)}
    assert all(tuple(np.round(np.r_[p, q], 9)) in key0 for p, q in zip(a, b, strict=True))
