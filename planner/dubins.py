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
many candidate curves at once. Batches of tens of pairs cost mostly numpy's per-call overhead,
so `shortest_lengths` stacks the words along an array axis (one call per formula step for the
four CSC words, one for both CCC words and both of their middle circles) and evaluates the CCC
words only for the pairs whose end circles are <= 4 r apart for at least one of them. Every arc
sample uses the chord formula (a chord of length 2 r sin(phi/2) along heading h + k phi/2),
which stays accurate for tiny arcs; `sample_batch` advances each sample once from the start
pose of its segment, and samples on a straight segment share its heading's sin / cos.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner._jit import kernels as _kernels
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
    """a mod 2 pi in [0, 2 pi), with values in (2 pi - 1e-10, 2 pi] snapped to 0; in place."""
    np.mod(a, _TWO_PI, out=a)
    np.copyto(a, 0.0, where=a > _TWO_PI - _ZERO_ARC_TOL_RAD)
    return a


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
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite")
    return arr


# Sign tables of the word-stacked formulas in `_candidates` / `_ccc`. Multiplying by +-1 and
# negating are exact, so e.g. x + (-1) * y == x - y and (-1) * (a - b) == b - a to the last bit.
# CSC words LSL, RSR, LSR, RSL: centre line (x, y) = (dx, dy) + sign * r (s1 - s0, c1 - c0) for
# LSL / RSR and (dx, dy) + sign * r (s1 + s0, c1 + c0) for LSR / RSL ...
_CSC_TERM = np.array([0, 0, 1, 1])
_CSC_LINE_SIGN = np.array([[-1.0, 1.0, 1.0, -1.0], [1.0, -1.0, -1.0, 1.0]])[:, :, None]
# ... first / last arc r mod2pi(sign * (phi - h0)), r mod2pi(sign * (h1 - phi)).
_CSC_ARC_SIGN = np.array([[1.0, -1.0, 1.0, -1.0], [1.0, -1.0, -1.0, 1.0]])[:, :, None]
_TWO_MINUS_TWO = np.array([[2.0], [-2.0]])
# CCC words RLR, LRL: end circle centres p + r (sign sin h, sign cos h) (right circles for RLR,
# left for LRL); k = turn of the end arcs; arcs r mod2pi(k (psi1 - h0)), r mod2pi(-k (psi2 -
# psi1)), r mod2pi(k (h1 - psi2)).
_CCC_CENTRE_SIGN = np.array([[1.0, -1.0], [-1.0, 1.0]])[:, :, None]
_CCC_TURN = np.array([-1.0, 1.0])
_CCC_ARC_SIGN = np.array([_CCC_TURN, -_CCC_TURN, _CCC_TURN])[:, None, :, None]
_CCC_CONTACT = (_CCC_TURN * 0.5 * math.pi)[:, None]    # heading at a contact: angle + k pi / 2
_PERP_SIGN = np.array([-1.0, 1.0])[:, None, None]      # (x, y) -> (-y, x)
_UNIT_X = np.array([1.0, 0.0])[:, None, None]


def _candidates(
    starts: NDArray[np.float64], goals: NDArray[np.float64], r: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Totals (6, N) and segment lengths (3, 6, N) in metres of the shortest path of each word
    (axis 1: word id); inf = infeasible. starts / goals: (N, 3) or (1, 3), broadcast.

    Computed in coordinates relative to the start position, so large absolute coordinates do
    not cost precision. The words are stacked along an axis so that each step is one numpy call
    for all of them; the CCC words are only evaluated for the pairs where at least one of them is
    feasible (end circle centres <= 4 r apart).
    """
    dxy = (goals[:, :2] - starts[:, :2]).T             # (2, N) goal position rel. to the start
    n = dxy.shape[1]
    # work rows: h0, h1, hm = (h0 + h1) / 2, hd = (h1 - h0) / 2, then the CCC inputs that are
    # subset together (centres a, b, centre line v = b - a and its length, for RLR and LRL)
    work = np.empty((18, n))
    h0, h1 = work[0], work[1]
    h0[:] = starts[:, 2]
    h1[:] = goals[:, 2]
    np.add(h0, h1, out=work[2])
    np.subtract(h1, h0, out=work[3])
    work[2:4] *= 0.5
    trig = np.empty((2, 4, n))          # [sin, cos] x [h0, h1, hm, hd] (cos hd unused)
    np.sin(work[:4], out=trig[0])
    np.cos(work[:3], out=trig[1, :3])
    # Differences of sines / cosines without cancellation when h1 ~ h0:
    # s1 - s0 = 2 cos(hm) sin(hd), c1 - c0 = -2 sin(hm) sin(hd).
    # q = r [[s1 - s0, s1 + s0], [c1 - c0, c1 + c0]].
    q = np.empty((2, 2, n))
    np.multiply(trig[::-1, 2], _TWO_MINUS_TWO, out=q[:, 0])
    q[:, 0] *= trig[0, 3]
    np.add(trig[:, 0], trig[:, 1], out=q[:, 1])
    q *= r
    seg = np.empty((3, 6, n))

    # CSC words (axis 1: LSL, RSR, LSR, RSL); left centres p + r(-sin h, cos h), right centres
    # p + r(sin h, -cos h). LSL / RSR: outer tangent parallel to the centre line. LSR / RSL:
    # inner tangent, centre distance >= 2 r; in the tangent's frame the centre line is
    # (L, -2r) for LSR and (L, 2r) for RSL, so phi = theta +- atan2(2r, L).
    line = q[:, _CSC_TERM] * _CSC_LINE_SIGN
    line += dxy[:, None]
    phi = np.arctan2(line[1], line[0])                  # (4, N)
    d_outer = np.hypot(line[0, :2], line[1, :2])
    sq = np.square(line[:, 2:])
    d2_inner = sq[0] + sq[1]
    inner_ok = d2_inner >= 4.0 * r * r * (1.0 - 1e-12)
    lin = np.maximum(d2_inner - 4.0 * r * r, 0.0)
    np.sqrt(lin, out=lin)
    beta = np.arctan2(2.0 * r, lin)
    phi[2] += beta[0]
    phi[3] -= beta[1]
    # Coinciding outer centres: any direction works; the start heading makes the first arc 0.
    np.copyto(phi[:2], h0, where=d_outer <= _SAME_CENTRE_TOL * r)
    arcs = np.empty((2, 4, n))
    np.subtract(phi, h0, out=arcs[0])
    np.subtract(h1, phi, out=arcs[1])
    arcs *= _CSC_ARC_SIGN
    np.multiply(_mod2pi(arcs), r, out=seg[0:3:2, :4])
    seg[1, :2] = d_outer
    seg[1, 2:4] = lin
    np.copyto(seg[:, 2:4], np.inf, where=~inner_ok)

    # CCC words (axis: RLR, LRL): a middle circle c2 with |c2 - a| = |c2 - b| = 2 r for end
    # circle centres a, b (centre distance <= 4 r). Only pairs where one of the two words is
    # feasible are evaluated.
    rt = r * trig[:, :2]                                # [[r s0, r s1], [r c0, r c1]]
    a = work[4:8].reshape(2, 2, n)                      # [x, y] x [RLR, LRL]
    b = work[8:12].reshape(2, 2, n)
    v = work[12:16].reshape(2, 2, n)
    np.multiply(rt[:, 0, None], _CCC_CENTRE_SIGN, out=a)
    np.multiply(rt[:, 1, None], _CCC_CENTRE_SIGN, out=b)
    b += dxy[:, None]
    np.subtract(b, a, out=v)
    np.hypot(v[0], v[1], out=work[16:18])
    near = work[16:18] <= 4.0 * r * (1.0 + 1e-12)
    cols = np.flatnonzero(near[0] | near[1])
    if len(cols) == n:
        seg[:, 4:] = _ccc(work, r)
    else:
        seg[:, 4:] = np.inf
        if len(cols):
            seg[:, 4:, cols] = _ccc(work[:, cols], r)

    # Same pose (within 1e-9 m and 1e-9 rad): the exact answer is either 0 or a full loop,
    # decided by round-off; take the straight segment of length |goal - start| instead.
    dist = np.hypot(dxy[0], dxy[1])
    close = dist <= _SAME_POSE_TOL
    if close.any():
        same = close & (np.abs(np.mod(h1 - h0 + math.pi, _TWO_PI) - math.pi) <= _SAME_POSE_TOL)
        seg[0::2, 0, same] = 0.0
        seg[1, 0, same] = dist[same]
    totals = seg[0] + seg[1]
    totals += seg[2]
    return totals, seg


def _ccc(work: NDArray[np.float64], r: float) -> NDArray[np.float64]:
    """Segment lengths (3, 2, M) of the shortest RLR and LRL paths from the work rows of
    `_candidates` (h0, h1, centres a, b, centre line v, its length d); inf = infeasible.
    Both mirror-image middle circles are tried and the shorter kept (the first on ties)."""
    m = work.shape[1]
    h0, h1 = work[0], work[1]
    ab = work[4:12].reshape(2, 2, 2, m)                 # [a, b] x [x, y] x [RLR, LRL]
    v = work[12:16].reshape(2, 2, m)
    d = work[16:18]
    coincide = d <= _SAME_CENTRE_TOL * r
    u = v / np.where(coincide, 1.0, d)                  # unit centre line; any when coinciding
    np.copyto(u, _UNIT_X, where=coincide)
    off = 0.25 * d                                      # middle centre's offset from the
    off *= d                                            # midpoint of a b: sqrt(4r^2 - d^2/4)
    np.subtract(4.0 * r * r, off, out=off)
    np.maximum(off, 0.0, out=off)
    np.sqrt(off, out=off)
    mid = 0.5 * v
    mid += ab[0]
    perp = u[::-1] * _PERP_SIGN
    perp *= off
    centre = np.empty((2, 2, 2, m))                     # middle circle of side +1, -1
    np.add(mid, perp, out=centre[0])
    np.subtract(mid, perp, out=centre[1])
    rel = centre[None] - ab[:, None]                    # [from a, from b] x side x [x, y] x word
    # Heading at a contact point on end circle c with turn k: angle(point - c) + k pi / 2.
    psi = np.arctan2(rel[:, :, 1], rel[:, :, 0])
    psi += _CCC_CONTACT
    arcs = np.empty((3, 2, 2, m))
    np.subtract(psi[0], h0, out=arcs[0])
    np.subtract(psi[1], psi[0], out=arcs[1])
    np.subtract(h1, psi[1], out=arcs[2])
    arcs *= _CCC_ARC_SIGN
    _mod2pi(arcs)
    arcs *= r
    total = arcs[0] + arcs[1]
    total += arcs[2]
    best = np.where(total[1] < total[0], arcs[:, 1], arcs[:, 0])
    np.copyto(best, np.inf, where=d > 4.0 * r * (1.0 + 1e-12))
    return best


def _knots(
    starts: NDArray[np.float64], turns: NDArray[np.int8], segments_m: NDArray[np.float64], r: float
) -> NDArray[np.float64]:
    """Poses (3, N, 4): x, y, heading at the start of each of the three segments and at the end.

    A segment of signed turn k in {-1, 0, 1} and length L moves the pose (x, y, h) by a chord
    of length 2 r sin(phi / 2) (L on a straight) along h + k phi / 2 and turns it by k phi,
    phi = L / r. The three segments are stacked; the running sums along them are cumsums.
    """
    n = len(starts)
    k = turns.T.astype(np.float64)                # (3, N)
    seg = segments_m.T
    phi = seg / r
    steps = np.empty((3, 4, n))                   # [x, y, h] x [start pose, 3 increments]
    steps[:, 0] = starts.T
    np.multiply(k, phi, out=steps[2, 1:])
    heading = np.cumsum(steps[2], axis=0, out=steps[2])
    chord = 0.5 * phi
    np.sin(chord, out=chord)
    chord *= 2.0 * r
    np.copyto(chord, seg, where=k == 0.0)
    mid = 0.5 * k
    mid *= phi
    mid += heading[:3]
    np.multiply(chord, np.cos(mid), out=steps[0, 1:])
    np.multiply(chord, np.sin(mid), out=steps[1, 1:])
    np.cumsum(steps[:2], axis=1, out=steps[:2])
    return np.ascontiguousarray(steps.transpose(0, 2, 1))


def _poses_on(
    knots: NDArray[np.float64],
    turns: NDArray[np.int8],
    segments_m: NDArray[np.float64],
    s_m: NDArray[np.float64],
    path_index: NDArray[np.int64],
    r: float,
) -> NDArray[np.float64]:
    """Poses (M, 3) at arc length s_m along path path_index[m] (rows of knots (from `_knots`),
    turns and segments_m). Each sample is advanced from the start pose of the segment it lies on
    by the one-segment step of `_knots`; on straight segments the heading's sin / cos are taken
    once per segment, and only arc samples pay for the chord and mid-chord trigonometry."""
    n = len(segments_m)
    cum = np.cumsum(segments_m, axis=1)           # arc length at the end of each segment
    # per (path, segment) tables, flattened with 4 columns per path: f = 4 path + segment
    table = np.zeros((3, n, 4))
    table[0, :, 1:3] = cum[:, :2]                 # arc length before the segment
    table[1, :, :3] = segments_m
    table[2, :, :3] = turns
    before, seg_len, turn = table.reshape(3, -1)
    f = path_index * 4
    buf = cum[:, 0].take(path_index)
    f += s_m > buf
    cum[:, 1].take(path_index, out=buf)
    f += s_m > buf
    local = before.take(f)
    np.subtract(s_m, local, out=local)
    np.clip(local, 0.0, seg_len.take(f, out=buf), out=local)
    on_arc = turn.take(f, out=buf) != 0.0
    kx, ky, kh = knots.reshape(3, -1)
    out = np.empty((len(s_m), 3))
    arc = np.flatnonzero(on_arc)
    if len(arc) < len(f):
        line = np.flatnonzero(~on_arc)
        fl, dl = f[line], local[line]
        hl = kh + 0.0                             # heading + 0 * phi (turns -0.0 into 0.0)
        out[line, 2] = hl.take(fl)
        out[line, 0] = kx.take(fl) + dl * np.cos(hl).take(fl)
        out[line, 1] = ky.take(fl) + dl * np.sin(hl).take(fl)
    if len(arc):
        fa = f[arc]
        phi = local[arc]
        phi /= r
        h = kh.take(fa)
        k = turn.take(fa)
        mid = 0.5 * k
        mid *= phi
        mid += h
        k *= phi
        k += h
        out[arc, 2] = k
        chord = 0.5 * phi                         # phi / 2 -> chord 2 r sin(phi / 2)
        np.sin(chord, out=chord)
        chord *= 2.0 * r
        h = np.cos(mid, out=h)
        h *= chord
        out[arc, 0] = kx.take(fa) + h
        np.sin(mid, out=mid)
        mid *= chord
        out[arc, 1] = ky.take(fa) + mid
    return out


def _poses_at(
    starts: NDArray[np.float64],
    turns: NDArray[np.int8],
    segments_m: NDArray[np.float64],
    s_m: NDArray[np.float64],
    r: float,
    path_index: NDArray[np.int64] | None = None,
) -> NDArray[np.float64]:
    """Poses (M, 3) at arc length s_m along paths given by rows of starts/turns/segments_m.

    Path of sample m is row path_index[m] (default: row m).
    """
    idx = np.arange(len(starts)) if path_index is None else path_index
    return _poses_on(_knots(starts, turns, segments_m, r), turns, segments_m, s_m, idx, r)


def _end_poses(
    starts: NDArray[np.float64], turns: NDArray[np.int8], segments_m: NDArray[np.float64], r: float
) -> NDArray[np.float64]:
    return _knots(starts, turns, segments_m, r)[:, :, 3].T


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


def _spacing(segments_m: NDArray[np.float64], step_m: float
             ) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]:
    """Uniform sample spacing of each path (<= step_m), its sample counts and offsets."""
    step = float(step_m)
    if not (math.isfinite(step) and step > 0.0):
        raise ValueError(f"step_m must be a finite number > 0, got {step_m!r}")
    lengths = segments_m.sum(axis=1)
    n_int = np.ceil(lengths / step).astype(np.int64)
    # ceil() of a ratio that rounded down may leave spacing an ulp above step: add one interval.
    n_int += lengths / np.maximum(n_int, 1) > step
    counts = n_int + (lengths > 0.0)            # a zero-length path is one point
    counts = np.maximum(counts, 1)
    offsets = np.zeros(len(lengths) + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    spacing = np.where(n_int > 0, lengths / np.maximum(n_int, 1), 0.0)
    return spacing, counts, offsets


def _sample(
    starts: NDArray[np.float64],
    turns: NDArray[np.int8],
    segments_m: NDArray[np.float64],
    r: float,
    step_m: float,
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Poses of every path at its uniform spacing (`_spacing`), each sample advanced from the
    start pose of its segment (`_knots`, `_poses_on`): their compiled loop (planner/_kernels.py;
    the same floats, tests/test_kernels.py)."""
    spacing, _, offsets = _spacing(segments_m, step_m)
    pts = np.empty((int(offsets[-1]), 3))
    _kernels().sample_paths(np.ascontiguousarray(starts, dtype=np.float64),
                          np.ascontiguousarray(turns, dtype=np.int8),
                          np.ascontiguousarray(segments_m, dtype=np.float64), r, spacing,
                          offsets, pts)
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
    a, b = _as_poses(starts, "starts"), _as_poses(goals, "goals")
    if len(a) != len(b) and 1 not in (len(a), len(b)):
        raise ValueError(f"starts and goals cannot be broadcast together: {len(a)} and {len(b)} "
                         "rows")
    n = len(b) if len(a) == 1 else len(a)   # numpy broadcasting of the rows
    length, word, seg = np.empty(n), np.empty(n, dtype=np.int8), np.empty((n, 3))
    # the compiled loop of `_candidates` + argmin (planner/_kernels.py; the same floats,
    # tests/test_kernels.py)
    _kernels().dubins_shortest(np.ascontiguousarray(a), np.ascontiguousarray(b), r, length,
                             word, seg)
    return length, word, seg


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
    if ((w < 0) | (w >= len(WORDS))).any():
        raise ValueError("words must be ids into WORDS (0..5)")
    if not (np.isfinite(seg) & (seg >= 0.0)).all():
        raise ValueError("segments_m must be finite and >= 0")
    return _sample(st, _TURNS[w], seg, r, step_m)


def all_paths(start: Pose2D, goal: Pose2D, *, turn_radius_m: float) -> list[DubinsPath]:
    """The shortest path of every feasible word from start to goal, shortest first."""
    r = _check_radius(turn_radius_m)
    totals, seg = _candidates(
        np.array([start.as_tuple()], dtype=np.float64),
        np.array([goal.as_tuple()], dtype=np.float64),
        r,
    )
    totals, seg = totals[:, 0], seg[:, :, 0]
    order = np.argsort(totals, kind="stable")
    return [
        DubinsPath(start, WORDS[i], (float(seg[0, i]), float(seg[1, i]), float(seg[2, i])), r)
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
