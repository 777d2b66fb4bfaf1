"""The compiled loops (planner/_kernels.py) give the same floats as the numpy formulas they
replace, to the last bit: Dubins shortest words (`_shortest_numpy` below), uniform
sampling (`_sample_numpy` below) and the collision sample layout (`_Layout` below: the numpy
DubinsLayout the kernels replaced). Random poses in a few spans, plus the degenerate cases the
formulas treat specially (same pose, coinciding circle centres, the 2r / 4r centre distances,
zero-length segments, large coordinates)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.typing import NDArray

from planner import dubins
from planner.geometry import DubinsLayout, collision_step_m

R = 2.5


def _poses(n: int, rng: np.random.Generator, span: float, centre: float = 0.0
           ) -> NDArray[np.float64]:
    return np.column_stack([rng.uniform(-span, span, n) + centre,
                            rng.uniform(-span, span, n) - centre,
                            rng.uniform(-2 * math.pi, 2 * math.pi, n)])


def _degenerate(rng: np.random.Generator) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Pairs on the special cases of the formulas."""
    a = _poses(400, rng, 30.0, 300.0)
    b = a.copy()
    k = np.arange(400)
    b[k % 8 == 0] = a[k % 8 == 0]                                   # same pose
    sel = k % 8 == 1                                                # straight ahead
    d = rng.uniform(0, 3 * R, sel.sum())
    b[sel, 0] = a[sel, 0] + d * np.cos(a[sel, 2])
    b[sel, 1] = a[sel, 1] + d * np.sin(a[sel, 2])
    sel = k % 8 == 2                                                # tiny heading change
    b[sel, 2] = a[sel, 2] + rng.choice([1e-12, -1e-9, 1e-7, 2 * math.pi], sel.sum())
    for m, dist in ((3, 2 * R), (4, 4 * R), (5, 4 * R * (1 + 1e-13))):
        sel = k % 8 == m                                            # centre distances 2r / 4r
        ang = rng.uniform(-math.pi, math.pi, sel.sum())
        # left circle centres of a and b `dist` apart, same heading
        ca = a[sel, :2] + R * np.column_stack([-np.sin(a[sel, 2]), np.cos(a[sel, 2])])
        cb = ca + dist * np.column_stack([np.cos(ang), np.sin(ang)])
        h = a[sel, 2] + rng.choice([0.0, math.pi], sel.sum())
        b[sel, :2] = cb - R * np.column_stack([-np.sin(h), np.cos(h)])
        b[sel, 2] = h
    sel = k % 8 == 6                                                # goal just behind
    b[sel, 0] = a[sel, 0] - 1e-3 * np.cos(a[sel, 2])
    b[sel, 1] = a[sel, 1] - 1e-3 * np.sin(a[sel, 2])
    return a, b


def _pairs(seed: int) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    rng = np.random.default_rng(seed)
    out = [(_poses(500, rng, s, c), _poses(500, rng, s, c))
           for s, c in ((3.0, 0.0), (20.0, 90.0), (200.0, 5e4))]
    out.append(_degenerate(rng))
    a = _poses(1, rng, 10.0)
    out.append((a, _poses(300, rng, 10.0)))                         # one to many
    out.append((_poses(300, rng, 10.0), a))                         # many to one
    out.append((a, a.copy()))
    return out


def _assert_same(got: tuple[NDArray[np.generic], ...], ref: tuple[NDArray[np.generic], ...]
                 ) -> None:
    for g, r in zip(got, ref, strict=True):
        assert g.dtype == r.dtype and g.shape == r.shape
        np.testing.assert_array_equal(g, r)         # bitwise (NaN-free, signed zeros aside)
        assert g.tobytes() == r.tobytes()


def _shortest_numpy(a: NDArray[np.float64], b: NDArray[np.float64], r: float
                    ) -> tuple[NDArray[np.float64], NDArray[np.int8], NDArray[np.float64]]:
    """planner.dubins `shortest_lengths` in numpy (`_candidates` + argmin, its formula before
    the kernel): the reference."""
    totals, seg = dubins._candidates(a, b, r)
    words = totals.argmin(axis=0)
    flat = words * len(words) + np.arange(len(words))
    return (totals.ravel().take(flat), words.astype(np.int8),
            seg.reshape(3, -1).take(flat, axis=1).T.copy())


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_shortest_lengths_bitwise_equal_to_numpy(seed: int) -> None:
    for r in (R, 0.7):
        for a, b in _pairs(seed):
            got = dubins.shortest_lengths(a, b, turn_radius_m=r)
            _assert_same(got, _shortest_numpy(a, b, r))


def test_shortest_lengths_degenerate_cases_are_exercised() -> None:
    """The degenerate draw reaches the special branches the bitwise test is meant to cover:
    the same pose gives its tiny straight (<= 1e-9 m), and the poses with end circles 2r and
    4r apart get words of each family (CSC inner tangents LSR / RSL, CCC words)."""
    a, b = _degenerate(np.random.default_rng(0))
    length, word, _ = dubins.shortest_lengths(a, b, turn_radius_m=R)
    k = np.arange(len(a))
    assert np.all(length[k % 8 == 0] <= 1e-9)
    special = np.isin(k % 8, [3, 4, 5])
    assert np.isin(word[special], [2, 3]).any() and np.isin(word[special], [4, 5]).any()


def _sample_numpy(starts: NDArray[np.float64], turns: NDArray[np.int8],
                  segments_m: NDArray[np.float64], r: float, step_m: float
                  ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """planner.dubins `_sample` in numpy (its formula before the kernel): the reference."""
    spacing, counts, offsets = dubins._spacing(segments_m, step_m)
    idx = np.repeat(np.arange(len(counts)), counts)
    j = np.arange(offsets[-1], dtype=np.int64)
    j -= np.repeat(offsets[:-1], counts)
    s = j * np.repeat(spacing, counts)
    knots = dubins._knots(starts, turns, segments_m, r)
    pts = dubins._poses_on(knots, turns, segments_m, s, idx, r)
    pts[offsets[1:] - 1] = knots[:, :, 3].T
    pts[offsets[:-1]] = starts
    return pts, offsets


@pytest.mark.parametrize("step", [0.05, 0.5, 3.0])
def test_sample_batch_bitwise_equal_to_numpy(step: float) -> None:
    for a, b in _pairs(3):
        length, word, seg = dubins.shortest_lengths(a, b, turn_radius_m=R)
        if len(word) != len(a):
            a = np.broadcast_to(a, (len(word), 3)).copy()
        turns = dubins._TURNS[word.astype(np.int64)]
        got = dubins._sample(a, turns, seg, R, step)
        _assert_same(got, _sample_numpy(a, turns, seg, R, step))


class _Layout:
    """The numpy DubinsLayout (before the kernels): the reference."""

    def __init__(self, st: NDArray[np.float64], words: NDArray[np.int8],
                 seg: NDArray[np.float64], r: float, step_m: float) -> None:
        n = len(st)
        turns = dubins._TURNS[np.asarray(words, dtype=np.int64)]
        cnt = np.where(turns == 0, 1, np.ceil(seg / step_m)).astype(np.int64)
        cnt[seg <= 0] = 0
        seg_start = np.empty((n, 3, 3))
        trig = np.empty((2, n, 3))
        x, y, h = st[:, 0].copy(), st[:, 1].copy(), st[:, 2].copy()
        sh, ch = np.sin(h), np.cos(h)
        for k in range(3):
            seg_start[:, k, 0], seg_start[:, k, 1], seg_start[:, k, 2] = x, y, h
            trig[0, :, k], trig[1, :, k] = sh, ch
            t = turns[:, k].astype(np.float64)
            d = seg[:, k]
            h2 = h + t * d / r
            sh2, ch2 = np.sin(h2), np.cos(h2)
            straight = turns[:, k] == 0
            x = np.where(straight, x + d * ch, x + t * r * (sh2 - sh))
            y = np.where(straight, y + d * sh, y - t * r * (ch2 - ch))
            h, sh, ch = h2, sh2, ch2
        self.r, self.starts, self.cnt = r, st, cnt
        self.flat_cnt, self.seg_flat = cnt.reshape(-1), seg.reshape(-1)
        self.t_seg = turns.reshape(-1).astype(np.float64)
        self.s0 = seg_start.reshape(-1, 3)
        self.sin0, self.cos0 = trig[0].reshape(-1), trig[1].reshape(-1)

    def xy(self, rep: NDArray[np.int64], k_in: NDArray[np.int64]
           ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        r = self.r
        d = self.seg_flat[rep] * ((k_in + 1) / self.flat_cnt[rep])
        x0, y0 = self.s0[rep, 0], self.s0[rep, 1]
        px = x0 + d * self.cos0[rep]
        py = y0 + d * self.sin0[rep]
        arc = np.flatnonzero(self.t_seg[rep] != 0)
        ra = rep[arc]
        t = self.t_seg[ra]
        h2 = self.s0[ra, 2] + t * d[arc] / r
        px[arc] = x0[arc] + t * r * (np.sin(h2) - self.sin0[ra])
        py[arc] = y0[arc] - t * r * (np.cos(h2) - self.cos0[ra])
        return px, py

    def polylines(self) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        n = len(self.starts)
        offsets = np.concatenate([[0], np.cumsum(self.cnt.sum(axis=1) + 1)]).astype(np.int64)
        pts = np.empty((int(offsets[-1]), 2))
        pts[offsets[:-1]] = self.starts[:, :2]
        rep = np.repeat(np.arange(3 * n), self.flat_cnt)
        if len(rep):
            first = np.concatenate([[0], np.cumsum(self.flat_cnt)[:-1]])
            k_in = np.arange(len(rep)) - np.repeat(first, self.flat_cnt)
            px, py = self.xy(rep, k_in)
            before = np.concatenate([np.zeros((n, 1), np.int64),
                                     np.cumsum(self.cnt, axis=1)[:, :-1]], axis=1).reshape(-1)
            slot = offsets[rep // 3] + 1 + before[rep] + k_in
            pts[slot, 0], pts[slot, 1] = px, py
        return pts, offsets


@pytest.mark.parametrize("seed", [4, 5])
def test_layout_bitwise_equal_to_numpy(seed: int) -> None:
    step = collision_step_m(R)
    rng = np.random.default_rng(seed)
    zero = False
    for a, b in _pairs(seed):
        _, word, seg = dubins.shortest_lengths(a, b, turn_radius_m=R)
        if len(word) != len(a):
            a = np.broadcast_to(a, (len(word), 3)).copy()
        lay = DubinsLayout(a, word, seg, turn_radius_m=R, step_m=step)
        ref = _Layout(a, word, seg, R, step)
        assert np.array_equal(lay.cnt, ref.cnt)
        for name in ("s0", "sin0", "cos0", "flat_cnt", "seg_flat", "t_seg"):
            assert getattr(lay, name).tobytes() == getattr(ref, name).tobytes(), name
        _assert_same(lay.polylines(), ref.polylines())
        # a random subset of the samples, in random order
        live = np.flatnonzero(lay.flat_cnt > 0)
        if not len(live):
            continue
        rep = rng.choice(live, 300)
        k_in = (rng.random(300) * lay.flat_cnt[rep]).astype(np.int64)
        _assert_same(lay.xy(rep, k_in), ref.xy(rep, k_in))
        zero |= bool((lay.flat_cnt == 0).any())
    assert zero                     # zero-length segments were part of the draw


def test_layout_of_zero_paths() -> None:
    lay = DubinsLayout(np.zeros((0, 3)), np.zeros(0, np.int8), np.zeros((0, 3)),
                       turn_radius_m=R, step_m=0.1)
    pts, off = lay.polylines()
    assert pts.shape == (0, 2) and off.tolist() == [0]
