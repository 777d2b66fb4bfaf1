"""Batch paths of planner.dubins: results do not depend on how pairs and samples are batched."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.dubins import WORDS, DubinsPath, all_paths, sample_batch, shortest_lengths
from planner.types import Pose2D

R = 2.5


def _poses(n: int, seed: int, span_m: float) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.c_[rng.uniform(-span_m, span_m, (n, 2)), rng.uniform(-4, 4, n)]


def _ccc_centre_gaps(a: np.ndarray, b: np.ndarray, r: float) -> np.ndarray:
    """|c1 - c0| of the right (RLR) and left (LRL) end circles, (N, 2)."""
    def centres(p: np.ndarray, side: float) -> np.ndarray:  # side -1 right, +1 left
        return p[:, :2] + side * r * np.c_[-np.sin(p[:, 2]), np.cos(p[:, 2])]
    return np.c_[np.linalg.norm(centres(b, -1) - centres(a, -1), axis=1),
                 np.linalg.norm(centres(b, 1) - centres(a, 1), axis=1)]


@pytest.mark.parametrize("span_m", [3.0, 12.0, 60.0])   # all / some / few pairs CCC-feasible
def test_batch_equals_one_pair_at_a_time_to_the_bit(span_m: float) -> None:
    a, b = _poses(300, 1, span_m), _poses(300, 2, span_m)
    lengths, words, seg = shortest_lengths(a, b, turn_radius_m=R)
    one_many = shortest_lengths(a[0], b, turn_radius_m=R)
    for i in range(len(a)):
        li, wi, si = shortest_lengths(a[i], b[i], turn_radius_m=R)
        assert li[0] == lengths[i] and wi[0] == words[i]
        np.testing.assert_array_equal(si[0], seg[i])
    li, wi, si = shortest_lengths(np.repeat(a[:1], len(b), 0), b, turn_radius_m=R)
    for x, y in zip(one_many, (li, wi, si), strict=True):
        np.testing.assert_array_equal(x, y)
    assert seg.flags.c_contiguous and words.dtype == np.int8


def test_ccc_words_exactly_where_the_end_circles_are_close() -> None:
    a, b = _poses(400, 3, 8.0), _poses(400, 4, 8.0)
    gaps = _ccc_centre_gaps(a, b, R)
    assert (gaps <= 4 * R).any(axis=1).mean() > 0.2 and (gaps > 4 * R).all(axis=1).mean() > 0.2
    for i in range(len(a)):
        words = {p.word for p in all_paths(Pose2D.from_seq(a[i]), Pose2D.from_seq(b[i]),
                                           turn_radius_m=R)}
        for w, gap in zip(("RLR", "LRL"), gaps[i], strict=True):
            if abs(gap - 4 * R) > 1e-9:
                assert (w in words) == (gap < 4 * R), (i, w, gap)


def test_ties_go_to_the_lower_word_id() -> None:
    # straight ahead: LSL and RSR are both the bare straight segment
    start, goal = Pose2D(0.0, 0.0, 0.0), Pose2D(10.0, 0.0, 0.0)
    lengths = {p.word: p.length_m for p in all_paths(start, goal, turn_radius_m=R)}
    assert lengths["LSL"] == lengths["RSR"] == 10.0
    _, words, _ = shortest_lengths(start.as_tuple(), goal.as_tuple(), turn_radius_m=R)
    assert WORDS[words[0]] == "LSL"


def test_sample_batch_matches_pose_at_to_the_bit() -> None:
    a = _poses(40, 5, 20.0)
    _, words, seg = shortest_lengths(a, _poses(40, 6, 20.0), turn_radius_m=R)
    pts, off = sample_batch(a, words, seg, turn_radius_m=R, step_m=0.3)
    for i in range(len(a)):
        path = DubinsPath(Pose2D.from_seq(a[i]), WORDS[words[i]], tuple(seg[i]), R)
        n = off[i + 1] - off[i] - 1
        for j in range(1, n):
            s = j * (path.length_m / n)
            np.testing.assert_array_equal(pts[off[i] + j], path.pose_at(s).as_tuple())
        np.testing.assert_array_equal(pts[off[i + 1] - 1], path.end().as_tuple())


def test_straight_samples_keep_the_heading_exactly() -> None:
    h = 0.7
    pts, _ = sample_batch([[1.0, 2.0, h]], [0], [[0.0, 10.0, 0.0]], turn_radius_m=R, step_m=0.5)
    assert len(pts) == 21 and np.all(pts[:, 2] == h)
    s = np.arange(21) * 0.5
    np.testing.assert_allclose(pts[:, :2], np.c_[1.0 + s * math.cos(h), 2.0 + s * math.sin(h)],
                               rtol=0, atol=1e-12)


def test_pairs_that_do_not_broadcast_raise() -> None:
    with pytest.raises(ValueError):
        shortest_lengths(np.zeros((2, 3)), np.zeros((3, 3)), turn_radius_m=R)
