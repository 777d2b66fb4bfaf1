"""Dubins curves: shortest forward paths of bounded curvature (Dubins 1957).

A Dubins path from pose a to pose b, for minimum turn radius r, is one of six words of three
segments (Shkel & Lumelsky 2001 classification): CSC words LSL, RSR, LSR, RSL and CCC words RLR,
LRL, where L is a left (counter-clockwise) arc of radius r, R a right (clockwise) arc and S a
straight segment. This module builds every word from its turning circles:

- CSC: the common tangent of the start and goal circles (outer tangent for LSL / RSR, inner
  tangent for LSR / RSL, which needs the circle centres >= 2 r apart);
- CCC: a middle circle tangent to both end circles (centres <= 4 r apart); both mirror-image
  middle circles are tried and the shorter kept.

Heading convention: radians, 0 along +x, counter-clockwise positive. Headings produced along a
path are continuous (start heading plus the signed turning so far), so compare them with a goal
heading modulo 2 pi. Arc angles are reduced modulo 2 pi to [0, 2 pi); values within 1e-10 rad
below 2 pi are round-off of a zero arc and are set to 0. A goal within 1e-9 m and 1e-9 rad of
the start is the start (length = the 1e-9 m offset). Beyond that the shortest length is honest
about the Dubins discontinuity: turning on the spot by 1e-7 rad costs a full loop (OMPL's
DubinsStateSpace instead returns 0 for offsets below its DUBINS_EPS = 1e-6).

Everything batch-shaped is vectorised over numpy arrays (no Python loop per pair or per sample):
`shortest_lengths` for one-to-many distance queries and `sample_batch` for collision checking
many candidate curves at once. Every arc sample uses the chord formula (a chord of length
2 r sin(phi/2) along heading h + k phi/2), which stays accurate for tiny arcs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.types import Pose2D

__all__ = [
    "WORDS",
    "DubinsMotionModel",
    "DubinsPath",
    "all_paths",
    "sample_batch",
    "shortest_lengths",
    "shortest_path",
]

WORDS: tuple[str, ...] = ("LSL", "RSR", "LSR", "RSL", "RLR", "LRL")
"""Dubins words; a word id is the index into this tuple."""

_TWO_PI = 2.0 * math.pi
_ZERO_ARC_TOL_RAD = 1e-10   # an arc within this of 2 pi is a zero arc disturbed by round-off
_SAME_CENTRE_TOL = 1e-12    # relative to r: circle centres closer than this coincide
_SAME_POSE_TOL = 1e-9       # metres and radians: a goal this close to the start is the start

# Signed turn direction of each segment: +1 left (CCW), 0 straight, -1 right (CW).
_TURNS: NDArray[np.int8] = np.array(
    [[1, 0, 1], [-1, 0, -1], [1, 0, -1], [-1, 0, 1], [-1, 1, -1], [1, -1, 1]], dtype=np.int8
)
_TURN_OF = {"L": 1, "S": 0, "R": -1}


def _mod2pi(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """a mod 2 pi in [0, 2 pi), with values in (2 pi - 1e-10, 2 pi] snapped to 0."""
    m = np.mod(a, _TWO_PI)
    return np.where(m > _TWO_PI - _ZERO_ARC_TOL_RAD, 0.0, m)


def _check_radius(turn_radius_m: float) -> float:
    r = float(turn_radius_m)
    if not (math.isfinite(r) and r > 0.0):
        raise ValueError(f"turn_radius_m must be a finite number > 0, got {turn_radius_m!r}")
    return r


def _as_poses(a: ArrayLike, name: str) -> NDArray[np.float64]:
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (3,) or (N, 3), got {np.shape(a)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    return arr


def _candidates(
    starts: NDArray[np.float64], goals: NDArray[np.float64], r: float
) -> NDArray[np.float64]:
    """Segment lengths in metres (N, 6, 3) of the shortest path of each word; inf = infeasible.

    Computed in coordinates relative to the start position, so large absolute coordinates do
    not cost precision.
    """
    dx = goals[:, 0] - starts[:, 0]
    dy = goals[:, 1] - starts[:, 1]
    h0 = starts[:, 2]
    h1 = goals[:, 2]
    s0, c0 = np.sin(h0), np.cos(h0)
    s1, c1 = np.sin(h1), np.cos(h1)
    # Differences of sines / cosines without cancellation when h1 ~ h0.
    hm = 0.5 * (h0 + h1)
    hd = np.sin(0.5 * (h1 - h0))
    ds = 2.0 * np.cos(hm) * hd      # s1 - s0
    dc = -2.0 * np.sin(hm) * hd     # c1 - c0
    n = dx.shape[0]
    out = np.full((n, 6, 3), np.inf)
    same_tol = _SAME_CENTRE_TOL * r

    def tangent_dir(vx: NDArray[np.float64], vy: NDArray[np.float64], d: NDArray[np.float64]
                    ) -> NDArray[np.float64]:
        # Direction of the centre line; when the centres coincide any direction works and the
        # start heading makes the first arc zero.
        return np.where(d > same_tol, np.arctan2(vy, vx), h0)

    # LSL: left centres c = p + r(-sin h, cos h); outer tangent parallel to the centre line.
    vx, vy = dx - r * ds, dy + r * dc
    d = np.hypot(vx, vy)
    phi = tangent_dir(vx, vy, d)
    out[:, 0, 0] = r * _mod2pi(phi - h0)
    out[:, 0, 1] = d
    out[:, 0, 2] = r * _mod2pi(h1 - phi)

    # RSR: right centres c = p + r(sin h, -cos h).
    vx, vy = dx + r * ds, dy - r * dc
    d = np.hypot(vx, vy)
    phi = tangent_dir(vx, vy, d)
    out[:, 1, 0] = r * _mod2pi(h0 - phi)
    out[:, 1, 1] = d
    out[:, 1, 2] = r * _mod2pi(phi - h1)

    # LSR: left start circle to right goal circle; inner tangent, centre distance >= 2 r.
    # In the tangent's frame the centre line is (L, -2r), so phi = theta + atan2(2r, L).
    vx, vy = dx + r * (s1 + s0), dy - r * (c1 + c0)
    d2 = vx * vx + vy * vy
    ok = d2 >= 4.0 * r * r * (1.0 - 1e-12)
    lin = np.sqrt(np.maximum(d2 - 4.0 * r * r, 0.0))
    phi = np.arctan2(vy, vx) + np.arctan2(2.0 * r, lin)
    out[:, 2, 0] = np.where(ok, r * _mod2pi(phi - h0), np.inf)
    out[:, 2, 1] = np.where(ok, lin, np.inf)
    out[:, 2, 2] = np.where(ok, r * _mod2pi(phi - h1), np.inf)

    # RSL: right start circle to left goal circle; centre line is (L, 2r) in the tangent frame.
    vx, vy = dx - r * (s1 + s0), dy + r * (c1 + c0)
    d2 = vx * vx + vy * vy
    ok = d2 >= 4.0 * r * r * (1.0 - 1e-12)
    lin = np.sqrt(np.maximum(d2 - 4.0 * r * r, 0.0))
    phi = np.arctan2(vy, vx) - np.arctan2(2.0 * r, lin)
    out[:, 3, 0] = np.where(ok, r * _mod2pi(h0 - phi), np.inf)
    out[:, 3, 1] = np.where(ok, lin, np.inf)
    out[:, 3, 2] = np.where(ok, r * _mod2pi(h1 - phi), np.inf)

    # CCC words: middle circle c2 with |c2 - c0| = |c2 - c1| = 2 r (centre distance <= 4 r).
    for w, (ax, ay, bx, by), sign in (
        (4, (r * s0, -r * c0, dx + r * s1, dy - r * c1), -1.0),   # RLR: right end circles
        (5, (-r * s0, r * c0, dx - r * s1, dy + r * c1), 1.0),    # LRL: left end circles
    ):
        vx, vy = bx - ax, by - ay
        d = np.hypot(vx, vy)
        ok = d <= 4.0 * r * (1.0 + 1e-12)
        coincide = d <= same_tol
        ux = np.where(coincide, 1.0, vx / np.where(coincide, 1.0, d))
        uy = np.where(coincide, 0.0, vy / np.where(coincide, 1.0, d))
        off = np.sqrt(np.maximum(4.0 * r * r - 0.25 * d * d, 0.0))
        best = np.full((n, 3), np.inf)
        for side in (1.0, -1.0):
            mx = ax + 0.5 * vx - side * off * uy
            my = ay + 0.5 * vy + side * off * ux
            # Heading at a contact point on circle c with turn k: angle(point - c) + k pi/2.
            psi1 = np.arctan2(my - ay, mx - ax) + sign * 0.5 * math.pi
            psi2 = np.arctan2(my - by, mx - bx) + sign * 0.5 * math.pi
            seg = np.stack(
                [
                    r * _mod2pi(sign * (psi1 - h0)),
                    r * _mod2pi(-sign * (psi2 - psi1)),
                    r * _mod2pi(sign * (h1 - psi2)),
                ],
                axis=1,
            )
            better = seg.sum(axis=1) < best.sum(axis=1)
            best = np.where(better[:, None], seg, best)
        out[:, w, :] = np.where(ok[:, None], best, np.inf)

    # Same pose (within 1e-9 m and 1e-9 rad): the exact answer is either 0 or a full loop,
    # decided by round-off; take the straight segment of length |goal - start| instead.
    dist = np.hypot(dx, dy)
    same = (dist <= _SAME_POSE_TOL) & (
        np.abs(np.mod(h1 - h0 + math.pi, _TWO_PI) - math.pi) <= _SAME_POSE_TOL
    )
    out[same, 0, :] = np.stack([np.zeros_like(dist), dist, np.zeros_like(dist)], axis=1)[same]
    return out


def _advance(
    x: NDArray[np.float64],
    y: NDArray[np.float64],
    h: NDArray[np.float64],
    turn: NDArray[np.int8] | NDArray[np.float64],
    length_m: NDArray[np.float64],
    r: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Move poses (x, y, h) along one segment of signed turn k in {-1, 0, 1} by length_m.

    Arcs use the chord formula: chord 2 r sin(phi / 2) along h + k phi / 2, phi = length / r.
    """
    k = np.asarray(turn, dtype=np.float64)
    phi = length_m / r
    arc = k != 0.0
    chord = np.where(arc, 2.0 * r * np.sin(0.5 * phi), length_m)
    mid = h + 0.5 * k * phi
    return x + chord * np.cos(mid), y + chord * np.sin(mid), h + k * phi


def _poses_at(
    starts: NDArray[np.float64],
    turns: NDArray[np.int8],
    segments_m: NDArray[np.float64],
    s_m: NDArray[np.float64],
    r: float,
    path_index: NDArray[np.int64] | None = None,
) -> NDArray[np.float64]:
    """Poses (M, 3) at arc length s_m along paths given by rows of starts/turns/segments_m.

    Path of sample m is row path_index[m] (default: row m). Each sample is advanced once, from the
    start pose of the segment it lies on.
    """
    n = len(starts)
    knots = np.empty((n, 3, 3))                   # pose at the start of each segment
    knots[:, 0] = starts
    x, y, h = starts[:, 0], starts[:, 1], starts[:, 2]
    for j in range(2):
        x, y, h = _advance(x, y, h, turns[:, j], segments_m[:, j], r)
        knots[:, j + 1, 0], knots[:, j + 1, 1], knots[:, j + 1, 2] = x, y, h
    cum = np.cumsum(segments_m, axis=1)           # arc length at the end of each segment
    idx = np.arange(n) if path_index is None else path_index
    c = cum[idx]
    seg_j = (s_m > c[:, 0]).astype(np.int64) + (s_m > c[:, 1])
    rows = np.arange(len(idx))
    before = np.where(seg_j == 0, 0.0, c[rows, np.maximum(seg_j - 1, 0)])
    local = np.clip(s_m - before, 0.0, segments_m[idx, seg_j])
    k0 = knots[idx, seg_j]
    x, y, h = _advance(k0[:, 0], k0[:, 1], k0[:, 2], turns[idx, seg_j], local, r)
    return np.stack([x, y, h], axis=1)


def _end_poses(
    starts: NDArray[np.float64], turns: NDArray[np.int8], segments_m: NDArray[np.float64], r: float
) -> NDArray[np.float64]:
    x, y, h = starts[:, 0], starts[:, 1], starts[:, 2]
    for j in range(3):
        x, y, h = _advance(x, y, h, turns[:, j], segments_m[:, j], r)
    return np.stack([x, y, h], axis=1)


@dataclass(frozen=True, slots=True)
class DubinsPath:
    """One Dubins path: a word of three segments from `start` for turn radius `turn_radius_m`.

    segments_m holds the arc length in metres of each segment (>= 0). Headings along the path are
    continuous (not wrapped): start heading plus signed turning.
    """

    start: Pose2D
    word: str
    segments_m: tuple[float, float, float]
    turn_radius_m: float

    def __post_init__(self) -> None:
        if self.word not in WORDS:
            raise ValueError(f"DubinsPath.word must be one of {WORDS}, got {self.word!r}")
        if len(self.segments_m) != 3 or not all(
            math.isfinite(v) and v >= 0.0 for v in self.segments_m
        ):
            raise ValueError(f"DubinsPath.segments_m must be 3 finite lengths >= 0, got "
                             f"{self.segments_m!r}")
        _check_radius(self.turn_radius_m)

    @property
    def word_id(self) -> int:
        return WORDS.index(self.word)

    @property
    def length_m(self) -> float:
        return float(self.segments_m[0] + self.segments_m[1] + self.segments_m[2])

    def _arrays(self) -> tuple[NDArray[np.float64], NDArray[np.int8], NDArray[np.float64]]:
        start = np.array([self.start.as_tuple()], dtype=np.float64)
        turns = np.array([[_TURN_OF[c] for c in self.word]], dtype=np.int8)
        seg = np.array([self.segments_m], dtype=np.float64)
        return start, turns, seg

    def end(self) -> Pose2D:
        """The analytic pose after the three segments."""
        start, turns, seg = self._arrays()
        x, y, h = _end_poses(start, turns, seg, self.turn_radius_m)[0]
        return Pose2D(float(x), float(y), float(h))

    def pose_at(self, s_m: float) -> Pose2D:
        """Pose at arc length s_m, clamped to [0, length_m] (s_m >= length_m gives end())."""
        if s_m >= self.length_m:
            return self.end()
        start, turns, seg = self._arrays()
        x, y, h = _poses_at(start, turns, seg, np.array([max(float(s_m), 0.0)]),
                            self.turn_radius_m)[0]
        return Pose2D(float(x), float(y), float(h))

    def sample(self, step_m: float) -> NDArray[np.float64]:
        """Poses (N, 3) x, y, heading at uniform arc-length spacing <= step_m.

        The first row is the start and the last row the analytic end pose, exactly. A zero-length
        path gives a single row.
        """
        start, turns, seg = self._arrays()
        pts, _ = _sample(start, turns, seg, self.turn_radius_m, step_m)
        return pts


def _sample(
    starts: NDArray[np.float64],
    turns: NDArray[np.int8],
    segments_m: NDArray[np.float64],
    r: float,
    step_m: float,
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    step = float(step_m)
    if not (math.isfinite(step) and step > 0.0):
        raise ValueError(f"step_m must be a finite number > 0, got {step_m!r}")
    lengths = segments_m.sum(axis=1)
    n_int = np.ceil(lengths / step).astype(np.int64)
    # ceil() of a ratio that rounded down may leave spacing an ulp above step: add one interval.
    with np.errstate(divide="ignore", invalid="ignore"):
        n_int += (lengths / np.maximum(n_int, 1) > step).astype(np.int64)
    counts = n_int + (lengths > 0.0)            # a zero-length path is one point
    counts = np.maximum(counts, 1)
    offsets = np.zeros(len(lengths) + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    idx = np.repeat(np.arange(len(lengths)), counts)
    j = np.arange(offsets[-1], dtype=np.int64) - offsets[idx]
    spacing = np.where(n_int > 0, lengths / np.maximum(n_int, 1), 0.0)
    s = np.asarray(j * spacing[idx], dtype=np.float64)
    pts = _poses_at(starts, turns, segments_m, s, r, path_index=idx)
    pts[offsets[1:] - 1] = _end_poses(starts, turns, segments_m, r)
    pts[offsets[:-1]] = starts
    return pts, offsets


def shortest_lengths(
    starts: ArrayLike, goals: ArrayLike, *, turn_radius_m: float
) -> tuple[NDArray[np.float64], NDArray[np.int8], NDArray[np.float64]]:
    """Shortest Dubins paths for many start/goal pairs at once.

    starts, goals: (3,) or (N, 3) rows x, y, heading_rad, numpy-broadcast against each other
    (one-to-many, many-to-one or pairwise). Returns (lengths_m (N,), word ids (N,) into WORDS,
    segments_m (N, 3)). Ties between words go to the lower word id.
    """
    r = _check_radius(turn_radius_m)
    a, b = np.broadcast_arrays(_as_poses(starts, "starts"), _as_poses(goals, "goals"))
    cand = _candidates(np.ascontiguousarray(a), np.ascontiguousarray(b), r)
    totals = cand.sum(axis=2)
    words = np.argmin(totals, axis=1)
    rows = np.arange(len(words))
    return totals[rows, words], words.astype(np.int8), cand[rows, words]


def sample_batch(
    starts: ArrayLike,
    words: ArrayLike,
    segments_m: ArrayLike,
    *,
    turn_radius_m: float,
    step_m: float,
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Sample many Dubins paths at once (vectorised).

    starts (N, 3), words (N,) ids into WORDS, segments_m (N, 3) as from `shortest_lengths`.
    Returns (points (T, 3) x, y, heading, offsets (N + 1,)): path i is
    points[offsets[i]:offsets[i + 1]], starting at its exact start pose and ending at its
    analytic end pose, with arc-length spacing <= step_m.
    """
    r = _check_radius(turn_radius_m)
    st = _as_poses(starts, "starts")
    w = np.asarray(words, dtype=np.int64).reshape(-1)
    seg = np.asarray(segments_m, dtype=np.float64).reshape(-1, 3)
    if not (len(st) == len(w) == len(seg)):
        raise ValueError(f"starts, words and segments_m must have the same length, got "
                         f"{len(st)}, {len(w)}, {len(seg)}")
    if np.any((w < 0) | (w >= len(WORDS))):
        raise ValueError("words must be ids into WORDS (0..5)")
    if not np.all(np.isfinite(seg) & (seg >= 0.0)):
        raise ValueError("segments_m must be finite and >= 0")
    return _sample(st, _TURNS[w], seg, r, step_m)


def all_paths(start: Pose2D, goal: Pose2D, *, turn_radius_m: float) -> list[DubinsPath]:
    """The shortest path of every feasible word from start to goal, shortest first."""
    r = _check_radius(turn_radius_m)
    cand = _candidates(
        np.array([start.as_tuple()], dtype=np.float64),
        np.array([goal.as_tuple()], dtype=np.float64),
        r,
    )[0]
    totals = cand.sum(axis=1)
    order = np.argsort(totals, kind="stable")
    return [
        DubinsPath(start, WORDS[i], (float(cand[i, 0]), float(cand[i, 1]), float(cand[i, 2])), r)
        for i in order
        if np.isfinite(totals[i])
    ]


def shortest_path(start: Pose2D, goal: Pose2D, *, turn_radius_m: float) -> DubinsPath:
    """The shortest Dubins path from start to goal for minimum turn radius turn_radius_m."""
    r = _check_radius(turn_radius_m)
    _, words, seg = shortest_lengths(start.as_tuple(), goal.as_tuple(), turn_radius_m=r)
    return DubinsPath(start, WORDS[int(words[0])],
                      (float(seg[0, 0]), float(seg[0, 1]), float(seg[0, 2])), r)


@dataclass(frozen=True)
class DubinsMotionModel:
    """OMPL-style motion model: forward-only Dubins car of minimum turn radius turn_radius_m."""

    turn_radius_m: float

    def __post_init__(self) -> None:
        _check_radius(self.turn_radius_m)

    def distance(self, a: Pose2D, b: Pose2D) -> float:
        """Shortest Dubins path length from a to b, metres (not symmetric in a and b)."""
        lengths, _, _ = shortest_lengths(a.as_tuple(), b.as_tuple(),
                                         turn_radius_m=self.turn_radius_m)
        return float(lengths[0])

    def distances(self, starts: ArrayLike, goals: ArrayLike) -> NDArray[np.float64]:
        """Vectorised `distance` over broadcast (N, 3) arrays of poses."""
        return shortest_lengths(starts, goals, turn_radius_m=self.turn_radius_m)[0]

    def path(self, a: Pose2D, b: Pose2D) -> DubinsPath:
        return shortest_path(a, b, turn_radius_m=self.turn_radius_m)
