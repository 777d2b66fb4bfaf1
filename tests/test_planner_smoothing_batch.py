"""The batched pieces of planner/smoothing.py against their plain definitions.

Each batched helper must reproduce, exactly, what the per-edge / per-waypoint formulation of the
greedy smoother computes (same candidate waypoints, same targets, same clearances): the smoothed
path is a pure function of these, so exact equality here keeps plans identical.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from planner import dubins
from planner.geometry import collision_step_m, dubins_polylines
from planner.smoothing import (
    _CAND_STEP_M,
    Smoother,
    _gap_offsets,
    _targets,
    _wrap,
)
from planner.types import PlannerParams

P = PlannerParams()


# -- targets ------------------------------------------------------------------------------
def _targets_plain(i: int, m: int) -> tuple[list[int], dict[int, list[int]]]:
    """Coarse targets i + 2^k (< m − 1) and m − 1; refinement of gap (lo, hi) at
    unique(round(linspace(lo, hi, 10))[1:-1]) strictly inside the gap."""
    coarse = sorted({i + (1 << k) for k in range(64) if i + (1 << k) < m - 1} | {m - 1})
    mids = {}
    for lo, hi in zip(coarse[:-1], coarse[1:], strict=True):
        mid = np.unique(np.linspace(lo, hi, 10).round().astype(np.int64)[1:-1])
        mids[lo] = [int(v) for v in mid if lo < v < hi]
    return coarse, mids


@pytest.mark.parametrize("m", [2, 3, 4, 5, 9, 17, 100, 513, 1000, 4097])
def test_targets_match_the_plain_definition(m: int) -> None:
    for i in sorted({0, 1, m // 3, m // 2, m - 3, m - 2} & set(range(m - 1))):
        js, nc, mid_off = _targets(i, m)
        coarse, mids = _targets_plain(i, m)
        assert js[:nc].tolist() == coarse
        for q, lo in enumerate(coarse[:-1]):
            assert js[nc + mid_off[q]:nc + mid_off[q + 1]].tolist() == mids[lo]
        assert len(js) == nc + mid_off[-1]


def test_gap_offsets_do_not_depend_on_where_the_gap_starts() -> None:
    rng = np.random.default_rng(3)
    for gap in [*range(1, 200), *rng.integers(200, 100_000, 300).tolist()]:
        for lo in (0, 1, 7, 1023, 65_536, int(rng.integers(0, 10**6))):
            mid = np.unique(np.linspace(lo, lo + gap, 10).round().astype(np.int64)[1:-1])
            want = [int(v) - lo for v in mid if lo < v < lo + gap]
            assert list(_gap_offsets(gap)) == want, (gap, lo)


# -- candidates ---------------------------------------------------------------------------
def _candidates_plain(raw: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One edge at a time: thin to round(linspace) samples, bisector heading at joins,
    arc length chord · (Δψ/2)/sin(Δψ/2), drop consecutive duplicates (keep the goal)."""
    parts, eidx, arcs = [], [], []
    prev_end_h = None
    for k, g in enumerate(raw):
        g = g.copy()
        if len(g) >= 2:
            L = np.linalg.norm(np.diff(g[:, :2], axis=0), axis=1).sum()
            n = max(1, int(math.ceil(L / _CAND_STEP_M)))
            take = np.unique(np.linspace(0, len(g) - 1, min(len(g), n + 1)).round()
                             ).astype(np.int64)
            g = g[take]
        chord = np.linalg.norm(np.diff(g[:, :2], axis=0), axis=1)
        half = np.abs(_wrap(np.diff(g[:, 2]))) / 2.0
        fac = np.where(half > 1e-9, half / np.maximum(np.sin(half), 1e-300), 1.0)
        arcs.append(chord * fac)
        if prev_end_h is not None:
            d = float(_wrap(np.array(g[0, 2] - prev_end_h)))
            if abs(d) > 1e-9:
                g[0, 2] = prev_end_h + d / 2.0
        prev_end_h = g[-1, 2]
        body = g if k == len(raw) - 1 else g[:-1]
        parts.append(body)
        eidx.append(np.full(len(body), k, dtype=np.int64))
    cand = np.concatenate(parts)
    edge_of = np.concatenate(eidx)
    s = np.concatenate([[0.0], np.cumsum(np.concatenate(arcs))])
    dup = np.zeros(len(cand), dtype=bool)
    dup[1:] = np.linalg.norm(np.diff(cand[:, :2], axis=0), axis=1) < 1e-9
    if len(cand) > 2 and dup[-1]:
        dup[-1] = False
        dup[-2] = True
    dup[0] = False
    return cand[~dup], edge_of[~dup], s[~dup]


def _random_raw(rng: np.random.Generator, n_edges: int, *, single: bool) -> list[np.ndarray]:
    """A chain of Dubins / straight edges (as Roadmap.edge_geometry samples them), with kinks,
    a zero-length edge and (optionally) one-sample edges."""
    raw = []
    pose = np.array([0.0, 0.0, 0.3])
    for k in range(n_edges):
        kind = rng.integers(0, 4)
        if single and kind == 0:
            raw.append(pose[None, :].copy())
            continue
        if kind == 1:                                      # zero-length straight
            raw.append(np.stack([pose, pose]))
            continue
        goal = np.array([*(pose[:2] + rng.uniform(-15, 15, 2)), rng.uniform(-np.pi, np.pi)])
        if kind == 2:                                      # straight at its own heading
            L = float(np.hypot(*(goal[:2] - pose[:2])))
            t = np.linspace(0.0, 1.0, max(1, math.ceil(L / 0.5)) + 1)
            xy = pose[None, :2] + (goal[:2] - pose[:2])[None, :] * t[:, None]
            h = math.atan2(goal[1] - pose[1], goal[0] - pose[0])
            g = np.column_stack([xy, np.full(len(t), h)])
        else:
            _, w, seg = dubins.shortest_lengths(pose, goal, turn_radius_m=2.5)
            g, _ = dubins.sample_batch(pose[None, :], w, seg, turn_radius_m=2.5, step_m=0.5)
        if k % 3 == 0:
            g = g.copy()
            g[0, 2] += rng.uniform(-1.0, 1.0)              # heading kink at the join
        raw.append(g)
        pose = g[-1].copy()
    return raw


@pytest.mark.parametrize("single", [False, True])
def test_candidates_match_the_per_edge_definition(single: bool) -> None:
    rng = np.random.default_rng(11)
    sm = Smoother(np.empty(0, dtype=object), P, lambda xy: np.ones(len(xy), dtype=bool))
    for n_edges in (1, 2, 3, 8, 25):
        for _ in range(15):
            raw = _random_raw(rng, n_edges, single=single)
            got = sm._candidates(raw)
            want = _candidates_plain(raw)
            for a, b in zip(got, want, strict=True):
                assert a.shape == b.shape
                assert np.array_equal(a, b)


# -- clearance ----------------------------------------------------------------------------
def test_clear_points_equal_nearest_distance_capped_at_d_safe() -> None:
    rng = np.random.default_rng(5)
    polys = np.array([shapely.Point(x, y).buffer(r, quad_segs=4)
                      for x, y, r in zip(rng.uniform(0, 60, 40), rng.uniform(0, 60, 40),
                                         rng.uniform(0.3, 3.0, 40), strict=True)]
                     + [shapely.box(10, 10, 14, 30)], dtype=object)
    sm = Smoother(polys, P, lambda xy: np.ones(len(xy), dtype=bool))
    xy = rng.uniform(-5, 65, (2000, 2))
    got = sm._clear_points(xy)
    want = np.minimum(shapely.distance(shapely.points(xy)[:, None], polys[None, :]).min(axis=1),
                      P.d_safe_m)
    assert np.array_equal(got, want)
    assert (got < P.d_safe_m).any() and (got == P.d_safe_m).any() and (got == 0).any()
    empty = Smoother(np.empty(0, dtype=object), P, lambda xy: np.ones(len(xy), dtype=bool))
    assert np.all(empty._clear_points(xy) == P.d_safe_m)


# -- polylines ----------------------------------------------------------------------------
def test_batched_collision_polylines_do_not_depend_on_the_batch() -> None:
    """A target's polyline (built with many others at once) is the one it gets alone."""
    rng = np.random.default_rng(8)
    a = np.array([3.0, -2.0, 0.7])
    b = np.column_stack([rng.uniform(-40, 40, (60, 2)), rng.uniform(-np.pi, np.pi, 60)])
    _, w, seg = dubins.shortest_lengths(a, b, turn_radius_m=P.turn_radius_m)
    starts = np.broadcast_to(a, (60, 3))
    step = collision_step_m(P.turn_radius_m)
    pts, off = dubins_polylines(starts, w, seg, turn_radius_m=P.turn_radius_m, step_m=step)
    for k in range(0, 60, 7):
        one, _ = dubins_polylines(starts[k:k + 1], w[k:k + 1], seg[k:k + 1],
                                  turn_radius_m=P.turn_radius_m, step_m=step)
        assert np.array_equal(one, pts[off[k]:off[k + 1]])


# -- end to end ---------------------------------------------------------------------------
def test_smooth_is_repeatable_and_keeps_d_min() -> None:
    """Same raw path twice on one Smoother (per-path caches) → identical result; the result
    keeps more than d_min from every obstacle and starts/ends at the raw end poses."""
    polys = np.array([shapely.Point(20, 1.5).buffer(2.0, quad_segs=4),
                      shapely.Point(45, -6.0).buffer(1.5, quad_segs=4)], dtype=object)
    start = np.array([0.0, -4.0, 0.0])
    goal = np.array([60.0, 3.0, 0.0])
    _, w, seg = dubins.shortest_lengths(start, np.array([30.0, -5.0, 0.0]),
                                        turn_radius_m=P.turn_radius_m)
    g1, _ = dubins.sample_batch(start[None, :], w, seg, turn_radius_m=P.turn_radius_m,
                                step_m=0.5)
    _, w2, seg2 = dubins.shortest_lengths(g1[-1], goal, turn_radius_m=P.turn_radius_m)
    g2, _ = dubins.sample_batch(g1[-1][None, :], w2, seg2, turn_radius_m=P.turn_radius_m,
                                step_m=0.5)
    sm = Smoother(polys, P, lambda xy: np.ones(len(xy), dtype=bool))
    r1 = sm.smooth([g1, g2])
    r2 = sm.smooth([g1, g2])
    assert r1.ok and r2.ok
    assert r1.cost == r2.cost and np.array_equal(r1.poses, r2.poses)
    assert np.array_equal(r1.poses[0], g1[0]) and np.array_equal(r1.poses[-1], g2[-1])
    d = shapely.distance(shapely.points(r1.poses[:, :2])[:, None], polys[None, :]).min()
    assert d > P.d_min_m
    assert r1.cost <= (float(np.sum(seg)) + float(np.sum(seg2))) * (1 + 1e-6) + 1e-6
    # a poll that fires stops between waypoints: interrupted, not a failure (no edge blamed)
    polls: list[int] = []

    def cancelled() -> bool:
        polls.append(1)
        return True

    r3 = sm.smooth([g1, g2], cancelled)
    assert polls                                # this path needs more than one waypoint
    assert r3.interrupted and not r3.ok and r3.fail_edge == -1 and not len(r3.poses)
    r4 = sm.smooth([g1, g2], lambda: False)
    assert r4.ok and not r4.interrupted and np.array_equal(r4.poses, r1.poses)
