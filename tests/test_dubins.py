"""Dubins motion model: exact endpoints, curvature bound, vectorised == scalar, OMPL agreement."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from planner.dubins import (
    WORDS,
    DubinsMotionModel,
    DubinsPath,
    all_paths,
    sample_batch,
    shortest_lengths,
    shortest_path,
)
from planner.types import Pose2D

R = 2.5


def _wrap(a: np.ndarray | float) -> np.ndarray:
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def _random_pairs(n: int, seed: int, span_m: float = 15.0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    starts = np.c_[rng.uniform(-span_m, span_m, (n, 2)), rng.uniform(-4, 4, n)]
    goals = np.c_[rng.uniform(-span_m, span_m, (n, 2)), rng.uniform(-4, 4, n)]
    return starts, goals


def _assert_pose_close(p: np.ndarray, q: np.ndarray, tol: float = 1e-9) -> None:
    p, q = np.atleast_2d(p), np.atleast_2d(q)
    assert np.max(np.abs(p[:, :2] - q[:, :2])) <= tol
    assert np.max(np.abs(_wrap(p[:, 2] - q[:, 2]))) <= tol


def _menger_curvature(xy: np.ndarray) -> np.ndarray:
    """Curvature of the circle through each three consecutive points, 1/m."""
    a, b, c = xy[:-2], xy[1:-1], xy[2:]
    ab = np.linalg.norm(b - a, axis=1)
    bc = np.linalg.norm(c - b, axis=1)
    ca = np.linalg.norm(a - c, axis=1)
    cross = (b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]
    return 2.0 * np.abs(cross) / (ab * bc * ca)


# --- endpoints and sampling ---------------------------------------------------------------------

def test_endpoints_exact_and_sampling_batch() -> None:
    starts, goals = _random_pairs(2000, seed=1)
    lengths, words, seg = shortest_lengths(starts, goals, turn_radius_m=R)
    pts, off = sample_batch(starts, words, seg, turn_radius_m=R, step_m=0.1)
    assert off.shape == (2001,) and off[0] == 0 and off[-1] == len(pts)
    np.testing.assert_array_equal(pts[off[:-1]], starts)           # first row == start exactly
    _assert_pose_close(pts[off[1:] - 1], goals)                     # last row == goal
    # spacing along each path (arc length >= chord) never exceeds the step
    d = np.linalg.norm(np.diff(pts[:, :2], axis=0), axis=1)
    inner = np.ones(len(d), dtype=bool)
    inner[off[1:-1] - 1] = False                                     # drop path-to-path jumps
    assert d[inner].max() <= 0.1 + 1e-12
    # the polyline length approaches the arc length from below
    poly = np.add.reduceat(np.r_[np.where(inner, d, 0.0), 0.0], off[:-1])
    assert np.all(poly <= lengths + 1e-9)
    assert np.all(poly >= lengths * (1 - 1e-3) - 1e-9)


def test_sampled_curvature_bounded() -> None:
    starts, goals = _random_pairs(300, seed=2)
    for step in (0.1, 0.013):
        lengths, words, seg = shortest_lengths(starts, goals, turn_radius_m=R)
        pts, off = sample_batch(starts, words, seg, turn_radius_m=R, step_m=step)
        for i in range(len(starts)):
            p = pts[off[i]:off[i + 1]]
            if len(p) < 3:
                continue
            assert _menger_curvature(p[:, :2]).max() <= (1 / R) * (1 + 1e-6)
            ds = np.linalg.norm(np.diff(p[:, :2], axis=0), axis=1)
            dh = np.abs(np.diff(p[:, 2]))
            # heading turn per chord length: phi / (2 r sin(phi/2)) <= 1/r (1 + phi^2/24 ...)
            assert np.max(dh / ds) <= (1 / R) * (1 + 1e-3)


def test_path_sample_matches_pose_at_and_end() -> None:
    p = shortest_path(Pose2D(1.0, -2.0, 0.4), Pose2D(-3.0, 4.0, -2.0), turn_radius_m=R)
    pts = p.sample(0.07)
    assert np.diff(np.linalg.norm(np.diff(pts[:, :2], axis=0), axis=1)).std() < 1e-6
    np.testing.assert_array_equal(pts[0], p.start.as_tuple())
    np.testing.assert_array_equal(pts[-1], p.end().as_tuple())
    n = len(pts) - 1
    for j in (0, 1, n // 3, n // 2, n - 1):
        q = p.pose_at(j * p.length_m / n)
        np.testing.assert_allclose(pts[j], q.as_tuple(), atol=1e-12)
    assert p.pose_at(p.length_m + 5.0) == p.end()
    assert p.pose_at(-1.0) == p.start


def test_sample_batch_equals_per_path_sample() -> None:
    starts, goals = _random_pairs(50, seed=3)
    _, words, seg = shortest_lengths(starts, goals, turn_radius_m=R)
    pts, off = sample_batch(starts, words, seg, turn_radius_m=R, step_m=0.25)
    for i in range(50):
        path = DubinsPath(Pose2D.from_seq(starts[i]), WORDS[words[i]], tuple(seg[i]), R)
        np.testing.assert_allclose(pts[off[i]:off[i + 1]], path.sample(0.25), atol=1e-12)


# --- lengths --------------------------------------------------------------------------------

def test_vectorised_equals_scalar_and_broadcasting() -> None:
    starts, goals = _random_pairs(300, seed=4)
    lengths, words, seg = shortest_lengths(starts, goals, turn_radius_m=R)
    for i in range(300):
        p = shortest_path(Pose2D.from_seq(starts[i]), Pose2D.from_seq(goals[i]), turn_radius_m=R)
        assert p.word == WORDS[words[i]]
        assert p.length_m == pytest.approx(lengths[i], abs=1e-12)
        _assert_pose_close(np.array(p.end().as_tuple()), goals[i])
    one_many, _, _ = shortest_lengths(starts[0], goals, turn_radius_m=R)
    np.testing.assert_array_equal(
        one_many, shortest_lengths(np.repeat(starts[:1], 300, 0), goals, turn_radius_m=R)[0])
    many_one, _, _ = shortest_lengths(starts, goals[7], turn_radius_m=R)
    np.testing.assert_array_equal(
        many_one, shortest_lengths(starts, np.repeat(goals[7:8], 300, 0), turn_radius_m=R)[0])
    assert shortest_lengths(starts[0], goals[0], turn_radius_m=R)[0].shape == (1,)


def test_length_at_least_euclidean_and_all_paths_sorted() -> None:
    starts, goals = _random_pairs(500, seed=5)
    lengths, _, seg = shortest_lengths(starts, goals, turn_radius_m=R)
    assert np.all(seg >= 0)
    np.testing.assert_allclose(seg.sum(axis=1), lengths)
    assert np.all(lengths >= np.hypot(*(goals[:, :2] - starts[:, :2]).T) - 1e-12)
    for i in range(40):
        paths = all_paths(Pose2D.from_seq(starts[i]), Pose2D.from_seq(goals[i]), turn_radius_m=R)
        assert {"LSL", "RSR"} <= {p.word for p in paths}
        assert [p.length_m for p in paths] == sorted(p.length_m for p in paths)
        assert paths[0].length_m == pytest.approx(lengths[i], abs=1e-12)
        for p in paths:
            _assert_pose_close(np.array(p.end().as_tuple()), goals[i])


# --- degenerate cases ------------------------------------------------------------------------

def test_same_pose_is_zero_length() -> None:
    for h in (0.0, 1.0, -3.0, math.pi, 7.5):
        a = Pose2D(3.0, -1.0, h)
        p = shortest_path(a, a, turn_radius_m=R)
        assert p.length_m == 0.0
        assert p.sample(0.1).shape == (1, 3)
        np.testing.assert_array_equal(p.sample(0.1)[0], a.as_tuple())
    # within 1e-9 m / 1e-9 rad is the same pose; 1e-7 rad on the spot is an honest full loop
    assert shortest_path(Pose2D(0, 0, 0), Pose2D(1e-10, 0, 5e-10), turn_radius_m=R).length_m < 1e-9
    assert shortest_path(Pose2D(0, 0, 0), Pose2D(0, 0, 1e-7), turn_radius_m=R).length_m > 15.0
    # heading equal modulo 2 pi is the same pose
    p = shortest_path(Pose2D(0, 0, 0.3), Pose2D(0, 0, 0.3 + 2 * math.pi), turn_radius_m=R)
    assert p.length_m == pytest.approx(0.0, abs=1e-9)


def test_straight_ahead_and_quarter_turn() -> None:
    p = shortest_path(Pose2D(0, 0, 0.7), Pose2D(10 * math.cos(0.7), 10 * math.sin(0.7), 0.7),
                      turn_radius_m=R)
    assert p.length_m == pytest.approx(10.0, abs=1e-9)
    assert p.segments_m[0] == pytest.approx(0, abs=1e-9)
    q = shortest_path(Pose2D(0, 0, 0), Pose2D(R, R, math.pi / 2), turn_radius_m=R)
    assert q.length_m == pytest.approx(math.pi * R / 2, abs=1e-9)
    assert q.word[0] == "L"
    q = shortest_path(Pose2D(0, 0, 0), Pose2D(R, -R, -math.pi / 2), turn_radius_m=R)
    assert q.length_m == pytest.approx(math.pi * R / 2, abs=1e-9)
    assert q.pose_at(q.length_m / 2).y < -0.5      # a right turn (word LSR or RSR, both exact)


def test_goal_close_behind_and_opposite_headings() -> None:
    # goal 1 m behind, same heading: needs a CCC loop, length > 2 pi r - a bit
    start = Pose2D(0, 0, 0)
    for goal in (Pose2D(-1.0, 0, 0), Pose2D(-1.0, 0.3, 0), Pose2D(0.5, 0.0, 0.0 + 1e-9),
                 Pose2D(0, 0, math.pi), Pose2D(0, 2 * R, math.pi), Pose2D(0, -2 * R, math.pi),
                 Pose2D(3.0, 0.0, math.pi), Pose2D(0, 4 * R, 0), Pose2D(0, 0, -math.pi / 2)):
        paths = all_paths(start, goal, turn_radius_m=R)
        best = shortest_path(start, goal, turn_radius_m=R)
        assert best.length_m == pytest.approx(paths[0].length_m, abs=1e-12)
        _assert_pose_close(np.array(best.end().as_tuple()), np.array(goal.as_tuple()))
        pts = best.sample(0.05)
        if len(pts) >= 3:
            assert _menger_curvature(pts[:, :2]).max() <= (1 / R) * (1 + 1e-6)
    # U-turn onto the adjacent lane 2r away: a half circle
    u = shortest_path(start, Pose2D(0, 2 * R, math.pi), turn_radius_m=R)
    assert u.length_m == pytest.approx(math.pi * R, abs=1e-9)
    # turning on the spot to the opposite heading takes more than a half circle
    assert shortest_path(start, Pose2D(0, 0, math.pi), turn_radius_m=R).length_m > math.pi * R


def test_large_coordinates_keep_precision() -> None:
    off = np.array([4.0e5, -3.0e6, 0.0])
    starts, goals = _random_pairs(200, seed=6)
    l0, _, _ = shortest_lengths(starts, goals, turn_radius_m=R)
    l1, w, seg = shortest_lengths(starts + off, goals + off, turn_radius_m=R)
    np.testing.assert_allclose(l1, l0, atol=1e-6)
    pts, o = sample_batch(starts + off, w, seg, turn_radius_m=R, step_m=0.1)
    _assert_pose_close(pts[o[1:] - 1], goals + off, tol=1e-6)


def test_empty_batches() -> None:
    lengths, words, seg = shortest_lengths(np.zeros(3), np.zeros((0, 3)), turn_radius_m=R)
    assert lengths.shape == (0,) and words.shape == (0,) and seg.shape == (0, 3)
    pts, off = sample_batch(np.zeros((0, 3)), words, seg, turn_radius_m=R, step_m=0.1)
    assert pts.shape == (0, 3) and off.tolist() == [0]


def test_bad_arguments_raise() -> None:
    with pytest.raises(ValueError):
        shortest_lengths([0, 0, 0], [1, 1, 1], turn_radius_m=0.0)
    with pytest.raises(ValueError):
        shortest_lengths([0, 0], [1, 1, 1], turn_radius_m=1.0)
    with pytest.raises(ValueError):
        shortest_lengths([0, 0, np.nan], [1, 1, 1], turn_radius_m=1.0)
    with pytest.raises(ValueError):
        DubinsPath(Pose2D(0, 0, 0), "SSS", (1.0, 1.0, 1.0), 1.0)
    with pytest.raises(ValueError):
        DubinsPath(Pose2D(0, 0, 0), "LSL", (1.0, -1.0, 1.0), 1.0)
    with pytest.raises(ValueError):
        sample_batch(np.zeros((2, 3)), [0], np.zeros((2, 3)), turn_radius_m=1.0, step_m=0.1)
    with pytest.raises(ValueError):
        shortest_path(Pose2D(0, 0, 0), Pose2D(1, 0, 0), turn_radius_m=1.0).sample(0.0)


def test_motion_model() -> None:
    m = DubinsMotionModel(turn_radius_m=R)
    a, b = Pose2D(0, 0, 0), Pose2D(-5, 3, 2.0)
    assert m.distance(a, b) == pytest.approx(m.path(a, b).length_m)
    assert m.distances([0, 0, 0], [[-5, 3, 2.0], [1, 0, 0]]) == pytest.approx(
        [m.distance(a, b), 1.0])
    with pytest.raises(ValueError):
        DubinsMotionModel(turn_radius_m=-1.0)


# --- cross-check against OMPL --------------------------------------------------------------------

def _ompl_distances(starts: np.ndarray, goals: np.ndarray, r: float) -> np.ndarray:
    import ompl.base as ob  # the dev extra installs OMPL: a missing one is an error, not a skip
    space = ob.DubinsStateSpace(r)     # isSymmetric=False: the true forward Dubins distance
    a, b = space.allocState(), space.allocState()
    out = np.empty(len(starts))
    for i, (p, q) in enumerate(zip(starts, goals, strict=True)):
        a.setX(p[0])
        a.setY(p[1])
        a.setYaw(p[2])
        b.setX(q[0])
        b.setY(q[1])
        b.setYaw(q[2])
        out[i] = space.distance(a, b)
    return out


@pytest.mark.parametrize("r,span", [(2.5, 15.0), (1.0, 3.0), (7.0, 60.0)])
def test_matches_ompl_dubins_state_space(r: float, span: float) -> None:
    starts, goals = _random_pairs(2000, seed=int(r * 10), span_m=span)
    ours, _, _ = shortest_lengths(starts, goals, turn_radius_m=r)
    theirs = _ompl_distances(starts, goals, r)
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-6)


# --- property tests -----------------------------------------------------------------------------

coord = st.floats(-30, 30, allow_nan=False, allow_infinity=False)
heading = st.floats(-7, 7, allow_nan=False, allow_infinity=False)
pose = st.builds(Pose2D, coord, coord, heading)
radius = st.floats(0.5, 10.0)


@settings(max_examples=200, deadline=None)
@given(pose, pose, radius)
def test_property_endpoint_and_bounds(a: Pose2D, b: Pose2D, r: float) -> None:
    p = shortest_path(a, b, turn_radius_m=r)
    _assert_pose_close(np.array(p.end().as_tuple()), np.array(b.as_tuple()), tol=1e-8)
    assert p.length_m >= a.distance_to(b) - 1e-9
    # the shortest path never needs more than a straight run plus two full-turn detours
    assert p.length_m <= a.distance_to(b) + 4 * math.pi * r + 1e-9
    pts = p.sample(0.2 * r)
    np.testing.assert_array_equal(pts[-1], p.end().as_tuple())
    if len(pts) >= 3:
        assert _menger_curvature(pts[:, :2]).max() <= (1 / r) * (1 + 1e-6)


@settings(max_examples=100, deadline=None)
@given(pose, pose, pose)
def test_property_triangle_inequality(a: Pose2D, b: Pose2D, c: Pose2D) -> None:
    m = DubinsMotionModel(turn_radius_m=R)
    assert m.distance(a, c) <= m.distance(a, b) + m.distance(b, c) + 1e-7


@settings(max_examples=150, deadline=None)
@given(pose, pose)
def test_property_matches_ompl(a: Pose2D, b: Pose2D) -> None:
    # OMPL returns 0 whenever |goal - start| / r and the heading offset are below its
    # DUBINS_EPS = 1e-6; the true Dubins length there is a full loop (see planner.dubins).
    dh = abs(float(_wrap(b.heading_rad - a.heading_rad)))
    same_pose = a.distance_to(b) <= 1e-9 and dh <= 1e-9
    assume(same_pose or not (a.distance_to(b) / R < 1e-6 and dh < 1e-6))
    ours = shortest_path(a, b, turn_radius_m=R).length_m
    theirs = _ompl_distances(np.array([a.as_tuple()]), np.array([b.as_tuple()]), R)[0]
    assert ours == pytest.approx(theirs, abs=1e-6)
