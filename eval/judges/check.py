"""Independent plan certification (`vvplan check`).

Certifies a plan's pose polyline against a scenario WITHOUT the planner's geometry code: the
distances, point-in-polygon tests and curvature estimates below are this module's own numpy.
shapely's STRtree only selects candidate obstacles (a candidate set provably containing the
closest obstacle of every chunk of the polyline); it never decides a distance.

Rules (each violation carries rule, message, arc length s and x, y of its worst point):

- ``status``     "optimal", and "interrupted" with a cost, need poses; "interrupted" with cost
                 null and poses [] (budget ran out before a first path) and the no-path
                 statuses (no_path, smoothing_failed, invalid_start, invalid_goal) with poses [] and cost null
                 are valid with nothing to certify;
- ``start`` / ``goal``  first / last pose equal the scenario's start / goal within 1e-6 in x, y
                 and heading (mod 2 pi);
- ``bounds``     every pose inside the scenario bounds (1e-9 m);
- ``spacing``    consecutive poses at most 0.1 m apart (+1e-9 m);
- ``cost``       cost equals the polyline length within 0.5 %;
- ``clearance``  exact minimum distance from every polyline segment to every obstacle edge, 0 for
                 a pose inside an obstacle (even-odd crossing test); must not be below d_min (or
                 --min-clearance), with a 1e-9 m round-off allowance;
- ``curvature``  two estimates, each <= (1/r) (1 + 1 %): the Menger (three-point circle)
                 curvature of consecutive positions, and heading change per chord length. Each
                 estimate gets a round-off allowance for position noise 1e-9 m and heading noise
                 1e-9 rad, so very short segments (< ~1e-4 m) cannot fail it on noise alone;
- ``heading``    forward motion: the angle between each pose's heading and the direction to the
                 next pose (and from the previous pose) is at most (1 + 1 %) 0.05 m / r + 1e-6
                 rad, the chord-vs-tangent angle of 0.1 m spacing on an arc of radius r.

Per-pose rules report contiguous runs of offending poses (one violation per run, at its worst
point), at most 20 runs per rule.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from eval.formats.plans import Scenario

__all__ = ["CheckReport", "Violation", "check_plan", "MAX_SPACING_M"]

MAX_SPACING_M = 0.1
POSE_TOL = 1e-6                  # start/goal match, metres and radians
COST_REL_TOL = 0.005
CURVATURE_REL_TOL = 0.01
POS_NOISE_M = 1e-9
HEADING_NOISE_RAD = 1e-9
CLEARANCE_ROUNDOFF_M = 1e-9
MAX_RUNS_PER_RULE = 20
SKIP_MARGIN_M = 0.5              # chunks this much beyond the clearance limit are not computed
_CHUNK = 64                      # segments per candidate-selection chunk
_PAIR_BLOCK = 2_000_000          # segment-edge pairs evaluated per numpy block
_PATH_STATUSES = ("optimal", "interrupted")


@dataclass(frozen=True)
class Violation:
    rule: str
    message: str
    s_m: float | None
    x: float | None
    y: float | None

    def to_json(self) -> dict[str, Any]:
        return {"rule": self.rule, "message": self.message, "s_m": self.s_m, "x": self.x,
                "y": self.y}


@dataclass(frozen=True)
class CheckReport:
    ok: bool
    violations: tuple[Violation, ...]
    min_clearance_m: float | None      # None: no poses or no obstacles
    max_curvature_per_m: float | None  # None: fewer than 2 distinct poses
    length_m: float | None
    n_poses: int
    status: str = ""
    notes: tuple[str, ...] = ()
    limits: dict[str, float] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """Plain JSON (non-finite numbers, e.g. the curvature of a turn on the spot, -> null)."""
        return {
            "ok": self.ok,
            "status": self.status,
            "n_poses": self.n_poses,
            "length_m": _finite_or_none(self.length_m),
            "min_clearance_m": _finite_or_none(self.min_clearance_m),
            "max_curvature_per_m": _finite_or_none(self.max_curvature_per_m),
            "limits": dict(self.limits),
            "notes": list(self.notes),
            "violations": [v.to_json() for v in self.violations],
        }


def _finite_or_none(v: float | None) -> float | None:
    return None if v is None or not math.isfinite(v) else float(v)


def _wrap(a: NDArray[np.float64]) -> NDArray[np.float64]:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


# --- geometry kernels (own code; vectorised over pairs) ------------------------------------

def _point_segment2(
    px: NDArray[np.float64], py: NDArray[np.float64],
    ax: NDArray[np.float64], ay: NDArray[np.float64],
    vx: NDArray[np.float64], vy: NDArray[np.float64], vv: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Squared distance from points p to segments a + u v (vv = |v|^2), and the parameter u in
    [0, 1] of the closest point (0 for a zero-length segment)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        u = ((px - ax) * vx + (py - ay) * vy) / vv
    u = np.clip(np.nan_to_num(u, nan=0.0, posinf=0.0, neginf=0.0), 0.0, 1.0)
    ex = ax + u * vx - px
    ey = ay + u * vy - py
    return ex * ex + ey * ey, u


def _segment_segment(
    p0: NDArray[np.float64], p1: NDArray[np.float64],
    q0: NDArray[np.float64], q1: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exact distance between segments p0-p1 and q0-q1 (rows), and the parameter t along p of a
    closest point. Zero when they cross or touch (orientation test); otherwise the minimum of the
    four endpoint-to-segment distances."""
    p0x, p0y, p1x, p1y = p0[:, 0], p0[:, 1], p1[:, 0], p1[:, 1]
    q0x, q0y, q1x, q1y = q0[:, 0], q0[:, 1], q1[:, 0], q1[:, 1]
    rx, ry = p1x - p0x, p1y - p0y
    sx, sy = q1x - q0x, q1y - q0y
    o1 = rx * (q0y - p0y) - ry * (q0x - p0x)
    o2 = rx * (q1y - p0y) - ry * (q1x - p0x)
    o3 = sx * (p0y - q0y) - sy * (p0x - q0x)
    o4 = sx * (p1y - q0y) - sy * (p1x - q0x)
    cross = (o1 * o2 <= 0.0) & (o3 * o4 <= 0.0) & ~((o1 == 0.0) & (o2 == 0.0))
    rr, ss = rx * rx + ry * ry, sx * sx + sy * sy
    d2, _ = _point_segment2(p0x, p0y, q0x, q0y, sx, sy, ss)            # p0 to q: t = 0
    t = np.zeros_like(d2)
    e2, _ = _point_segment2(p1x, p1y, q0x, q0y, sx, sy, ss)            # p1 to q: t = 1
    better = e2 < d2
    d2 = np.where(better, e2, d2)
    t[better] = 1.0
    for qx, qy in ((q0x, q0y), (q1x, q1y)):                           # q ends to p: t = u
        e2, u = _point_segment2(qx, qy, p0x, p0y, rx, ry, rr)
        better = e2 < d2
        d2 = np.where(better, e2, d2)
        t = np.where(better, u, t)
    if cross.any():
        with np.errstate(divide="ignore", invalid="ignore"):
            t_cross = np.clip(np.nan_to_num(o3 / (o3 - o4), nan=0.0), 0.0, 1.0)
        t = np.where(cross, t_cross, t)
        d2 = np.where(cross, 0.0, d2)
    return np.sqrt(d2), t


@dataclass(frozen=True)
class _Edges:
    a: NDArray[np.float64]          # (E, 2) edge starts
    b: NDArray[np.float64]          # (E, 2) edge ends
    offsets: NDArray[np.int64]      # (O + 1,) edges of obstacle o: offsets[o]:offsets[o + 1]


def _obstacle_edges(obstacles: Sequence[Any]) -> _Edges:
    """Every edge of every ring (exterior and holes) of each obstacle."""
    a_parts, b_parts, counts = [], [], []
    for poly in obstacles:
        n = 0
        for ring in (poly.exterior, *poly.interiors):
            c = np.asarray(ring.coords, dtype=np.float64)[:, :2]
            a_parts.append(c[:-1])
            b_parts.append(c[1:])
            n += len(c) - 1
        counts.append(n)
    offsets = np.zeros(len(counts) + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    if not a_parts:
        return _Edges(np.empty((0, 2)), np.empty((0, 2)), offsets)
    return _Edges(np.concatenate(a_parts), np.concatenate(b_parts), offsets)


def _expand_pairs(
    left_start: NDArray[np.int64], left_count: NDArray[np.int64],
    right_start: NDArray[np.int64], right_count: NDArray[np.int64],
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """All (i, j) with i in [left_start, +left_count) x j in [right_start, +right_count), for
    each row of the four arrays, without a Python loop."""
    n = left_count * right_count
    total = int(n.sum())
    grp = np.repeat(np.arange(len(n)), n)
    local = np.arange(total, dtype=np.int64) - np.repeat(np.cumsum(n) - n, n)
    rc = right_count[grp]
    return left_start[grp] + local // rc, right_start[grp] + local % rc


def _inside(
    xy: NDArray[np.float64], vert: NDArray[np.int64], obs: NDArray[np.int64], edges: _Edges
) -> NDArray[np.bool_]:
    """Even-odd (crossing number) point-in-polygon for candidate pairs (vertex, obstacle)."""
    inside = np.zeros(len(vert), dtype=bool)
    if len(vert) == 0:
        return inside
    e_start = edges.offsets[obs]
    e_count = edges.offsets[obs + 1] - e_start
    step = max(1, _PAIR_BLOCK // max(1, int(e_count.max())))
    for lo in range(0, len(vert), step):
        sl = slice(lo, lo + step)
        pair, e = _expand_pairs(np.arange(len(vert))[sl], np.ones(len(vert[sl]), np.int64),
                                e_start[sl], e_count[sl])
        p = xy[vert[pair]]
        a, b = edges.a[e], edges.b[e]
        straddle = (a[:, 1] > p[:, 1]) != (b[:, 1] > p[:, 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            x_at = a[:, 0] + (p[:, 1] - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
        hits = straddle & (p[:, 0] < x_at)
        counts = np.bincount(pair, weights=hits, minlength=len(vert))
        inside |= (counts % 2) == 1
    return inside


def _clearance(
    xy: NDArray[np.float64], obstacles: Sequence[Any], *, horizon_m: float | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exact distance of each polyline segment to the nearest obstacle, and the parameter t of
    its closest point. A segment with an endpoint inside an obstacle has distance 0.

    Candidate selection (STRtree; GEOS distances only choose what to compute): the polyline is
    cut into chunks of 64 segments. With horizon_m = H, the candidates of a chunk are the
    obstacles within H + SKIP_MARGIN_M of it; chunks without any keep +inf (they are farther
    than H from every obstacle), so every distance below H and the global minimum are exact.
    When no chunk is that close, only the chunks within SKIP_MARGIN_M of the nearest one are
    computed (exact global minimum). horizon_m=None computes every segment exactly: U_c = the
    chunk's distance to its nearest obstacle, and each segment's nearest obstacle lies within
    U_c + the chunk's length of the chunk.
    """
    m = len(xy) - 1
    p0, p1 = xy[:-1], xy[1:]
    edges = _obstacle_edges(obstacles)
    tree = shapely.STRtree(list(obstacles))
    n_chunks = (m + _CHUNK - 1) // _CHUNK
    lo = np.arange(n_chunks) * _CHUNK
    hi = np.minimum(lo + _CHUNK, m)                     # chunk c: segments lo..hi-1
    take = np.concatenate([np.arange(a, b + 1) for a, b in zip(lo, hi, strict=True)])
    ids = np.repeat(np.arange(n_chunks), hi - lo + 1)
    chunk_lines = shapely.linestrings(xy[take], indices=ids)
    cand = _candidate_pairs(tree, chunk_lines, xy, lo, hi, horizon_m)
    best_d, best_t = _segment_distances(p0, p1, edges, cand, lo, hi)
    inside = _vertices_inside(xy, edges, cand, n_chunks)
    best_t = np.where(inside[:-1], 0.0, np.where(inside[1:] & ~inside[:-1], 1.0, best_t))
    best_d = np.where(inside[:-1] | inside[1:], 0.0, best_d)
    return best_d, best_t


def _candidate_pairs(tree: Any, chunk_lines: Any, xy: NDArray[np.float64],
                     lo: NDArray[np.int64], hi: NDArray[np.int64],
                     horizon_m: float | None) -> NDArray[np.int64]:
    """(chunk, obstacle) pairs that hold every segment's nearest obstacle (see _clearance)."""
    p0, p1 = xy[:-1], xy[1:]
    n_chunks = len(lo)
    near_c = near_o = np.zeros(0, dtype=np.int64)
    if horizon_m is not None:
        near_c, near_o = tree.query(chunk_lines, predicate="dwithin",
                                    distance=horizon_m + SKIP_MARGIN_M)
    if len(near_c):
        # chunks within the horizon (+ margin) hold every distance < H and the global minimum
        cand = np.stack([near_c, near_o], axis=1)
    else:
        # every segment (or, with a horizon, the nearest chunks): U_c = the chunk's distance to
        # its nearest obstacle; a segment's own nearest obstacle is within U_c + chunk length.
        (c_near, o_near), d_near = tree.query_nearest(chunk_lines, return_distance=True)
        upper = np.full(n_chunks, np.inf)
        np.minimum.at(upper, c_near, d_near)
        if horizon_m is None:
            seg_len = np.hypot(*(p1 - p0).T)
            cum = np.r_[0.0, np.cumsum(seg_len)]
            radius = upper + (cum[hi] - cum[lo])
            act = np.arange(n_chunks)
        else:
            act = np.flatnonzero(upper <= float(upper.min()) + SKIP_MARGIN_M)
            radius = upper
        cand_c, cand_o = tree.query(chunk_lines[act], predicate="dwithin",
                                    distance=radius[act] * (1 + 1e-9) + 1e-9)
        # the nearest obstacle of each chunk is always a candidate (guards GEOS round-off)
        keep = np.isin(c_near, act)
        cand = np.concatenate([np.stack([act[cand_c], cand_o], axis=1),
                               np.stack([c_near[keep], o_near[keep]], axis=1)])
    out: NDArray[np.int64] = np.unique(cand, axis=0)
    return out


def _segment_distances(p0: NDArray[np.float64], p1: NDArray[np.float64], edges: _Edges,
                       cand: NDArray[np.int64], lo: NDArray[np.int64], hi: NDArray[np.int64]
                       ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exact segment-edge distances over candidate (chunk, obstacle) pairs, in blocks: each
    segment's distance to its nearest edge and the parameter t of its closest point."""
    m = len(p0)
    best_d = np.full(m, np.inf)
    best_t = np.zeros(m)
    seg_start, seg_count = lo[cand[:, 0]], (hi - lo)[cand[:, 0]]
    e_start = edges.offsets[cand[:, 1]]
    e_count = edges.offsets[cand[:, 1] + 1] - e_start
    sizes = seg_count * e_count
    bounds = np.searchsorted(np.cumsum(sizes), np.arange(0, int(sizes.sum()) + 1, _PAIR_BLOCK),
                             side="right")
    splits = np.unique(np.r_[0, bounds, len(cand)])
    for a, b in zip(splits[:-1], splits[1:], strict=True):
        if a == b:
            continue
        seg, e = _expand_pairs(seg_start[a:b], seg_count[a:b], e_start[a:b], e_count[a:b])
        d, t = _segment_segment(p0[seg], p1[seg], edges.a[e], edges.b[e])
        blk = np.full(m, np.inf)
        np.minimum.at(blk, seg, d)
        at_min = d == blk[seg]
        blk_t = np.zeros(m)
        blk_t[seg[at_min]] = t[at_min]
        better = blk < best_d
        best_d[better] = blk[better]
        best_t[better] = blk_t[better]
    return best_d, best_t


def _vertices_inside(xy: NDArray[np.float64], edges: _Edges, cand: NDArray[np.int64],
                     n_chunks: int) -> NDArray[np.bool_]:
    """Which polyline vertices lie inside an obstacle."""
    # vertices inside an obstacle (even-odd test against their chunk's candidates): distance 0
    # for the segments they bound. Vertex v belongs to chunk v // 64 (the last one to the last
    # chunk); a vertex of a skipped chunk is outside every obstacle (U_c > 0).
    order = np.argsort(cand[:, 0], kind="stable")
    cand = cand[order]
    c_first = np.searchsorted(cand[:, 0], np.arange(n_chunks))
    c_last = np.searchsorted(cand[:, 0], np.arange(n_chunks), side="right")
    vc = np.minimum(np.arange(len(xy)) // _CHUNK, n_chunks - 1)
    v_cnt = c_last[vc] - c_first[vc]
    vert, k = _expand_pairs(np.arange(len(xy)), np.ones(len(xy), np.int64), c_first[vc], v_cnt)
    inside_pair = _inside(xy, vert, cand[k, 1], edges)
    inside = np.zeros(len(xy), dtype=bool)
    inside[vert[inside_pair]] = True
    return inside


def _polygon_parts(obstacles: Sequence[Any]) -> list[Any]:
    """Polygons and MultiPolygons -> their non-empty polygon parts (other types: TypeError)."""
    geoms = np.asarray(list(obstacles), dtype=object)
    if len(geoms) == 0:
        return []
    parts = shapely.get_parts(geoms)
    kinds = shapely.get_type_id(parts)
    if np.any(kinds != shapely.GeometryType.POLYGON):
        bad = parts[kinds != shapely.GeometryType.POLYGON][0]
        raise TypeError(f"obstacles must be polygons, got a {bad.geom_type}")
    return [p for p in parts if not p.is_empty]


# --- rules ---------------------------------------------------------------------------------

def _runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """[start, end) index ranges of the True runs of mask."""
    if not mask.any():
        return []
    d = np.diff(np.r_[0, mask.astype(np.int8), 0])
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(),
                    strict=True))


class _Collector:
    def __init__(self, s: NDArray[np.float64], xy: NDArray[np.float64]) -> None:
        self.s, self.xy = s, xy
        self.items: list[Violation] = []

    def add(self, rule: str, message: str, *, at: float | None = None) -> None:
        """One violation at pose index `at` (fractional: along the segment), or unlocated."""
        if at is None or len(self.xy) == 0:
            self.items.append(Violation(rule, message, None, None, None))
            return
        i = min(int(math.floor(at)), len(self.xy) - 1)
        f = at - i
        j = min(i + 1, len(self.xy) - 1)
        x, y = (1 - f) * self.xy[i] + f * self.xy[j]
        s = (1 - f) * self.s[i] + f * self.s[j]
        self.items.append(Violation(rule, message, float(s), float(x), float(y)))

    def runs(self, rule: str, mask: NDArray[np.bool_], score: NDArray[np.float64], fmt: Any,
             *, where: NDArray[np.floating[Any]] | None = None) -> None:
        """One violation per run of `mask` at the run's max `score`; fmt(worst, first, last, n)
        gives the message. `where` is each element's fractional pose index (default: index)."""
        runs = _runs(mask)
        for a, b in runs[:MAX_RUNS_PER_RULE]:
            k = a + int(np.argmax(score[a:b]))
            at = float(k if where is None else where[k])
            self.add(rule, fmt(k, a, b - 1, b - a), at=at)
        if len(runs) > MAX_RUNS_PER_RULE:
            self.add(rule, f"{len(runs) - MAX_RUNS_PER_RULE} more runs of this rule not listed")


def _pose_mismatch(p: NDArray[np.float64], q: tuple[float, float, float]) -> float:
    return float(max(abs(p[0] - q[0]), abs(p[1] - q[1]),
                     abs(_wrap(np.array(p[2] - q[2])))))


def check_plan(
    scenario: Scenario,
    plan: dict[str, Any],
    *,
    min_clearance_m: float | None = None,
    obstacles: Sequence[Any] | None = None,
) -> CheckReport:
    """Certify `plan` (a validated plan dict) against `scenario`.

    min_clearance_m: clearance threshold (default scenario d_min). obstacles: certify against
    these polygons instead of scenario.obstacles (e.g. the TRUE obstacles of a synthetic log).
    """
    r = scenario.params.turn_radius_m
    d_limit = scenario.params.d_min_m if min_clearance_m is None else float(min_clearance_m)
    k_limit = (1.0 / r) * (1.0 + CURVATURE_REL_TOL)
    h_tol = (1.0 + CURVATURE_REL_TOL) * 0.5 * MAX_SPACING_M / r + 1e-6
    limits = {"min_clearance_m": d_limit, "max_curvature_per_m": k_limit,
              "heading_tol_rad": h_tol, "max_spacing_m": MAX_SPACING_M,
              "cost_rel_tol": COST_REL_TOL, "pose_tol": POSE_TOL}
    obs = _polygon_parts(scenario.obstacles if obstacles is None else obstacles)
    status = str(plan.get("status", ""))
    cost = plan.get("cost")
    poses = np.asarray(plan.get("poses", []), dtype=np.float64).reshape(-1, 3)
    n = len(poses)
    xy = poses[:, :2]
    notes: list[str] = []

    ds = np.hypot(*np.diff(xy, axis=0).T) if n > 1 else np.zeros(0)
    s = np.r_[0.0, np.cumsum(ds)] if n else np.zeros(0)
    length = float(s[-1]) if n else None
    out = _Collector(s, xy)

    def report(min_clear: float | None, max_k: float | None) -> CheckReport:
        return CheckReport(ok=not out.items, violations=tuple(out.items),
                           min_clearance_m=min_clear, max_curvature_per_m=max_k,
                           length_m=length, n_poses=n, status=status, notes=tuple(notes),
                           limits=limits)

    if not _path_to_certify(out, notes, status, cost, n):
        return report(None, None)
    _check_ends_bounds_spacing(out, scenario, poses, ds)
    if cost is None:
        out.add("cost", f"cost is null but status is {status!r}; write the path length")
    elif abs(float(cost) - float(s[-1])) > COST_REL_TOL * float(s[-1]) + 1e-9:
        out.add("cost", f"cost {cost} != polyline length {s[-1]:.6g} m (tolerance "
                f"{100 * COST_REL_TOL:g} %)")
    min_clear = None
    if obs:
        min_clear = _check_clearance(out, xy, s, obs, d_limit)
    else:
        notes.append("no obstacles: clearance not checked")
    max_k = _check_curvature_heading(out, poses, ds, r, h_tol) if n > 1 else None
    return report(min_clear, max_k)


def _path_to_certify(out: _Collector, notes: list[str], status: str, cost: Any,
                     n: int) -> bool:
    """Status against poses and cost; False when there is no path to certify (or the plan
    contradicts itself about having one)."""
    if status not in _PATH_STATUSES:
        if n:
            out.add("status", f"status {status!r} says there is no path, but {n} poses are "
                    "given", at=0.0)
        if cost is not None:
            out.add("status", f"status {status!r} says there is no path, but cost is {cost}")
        if not out.items:
            notes.append(f"status {status!r}: no path, nothing to certify")
        return False
    if n == 0:
        if status == "interrupted" and cost is None:
            notes.append("status 'interrupted' before a first path (cost null, no poses): "
                         "nothing to certify")
        else:
            out.add("status", f"status {status!r} with cost {cost} says a path exists, but "
                    "poses is empty")
        return False
    return True


def _check_ends_bounds_spacing(out: _Collector, scenario: Scenario,
                               poses: NDArray[np.float64], ds: NDArray[np.float64]) -> None:
    """First/last pose on the scenario's start/goal, every pose inside the bounds, consecutive
    poses at most MAX_SPACING_M apart."""
    n, xy = len(poses), poses[:, :2]
    st, gl = scenario.start.as_tuple(), scenario.goal.as_tuple()
    err = _pose_mismatch(poses[0], st)
    if err > POSE_TOL:
        out.add("start", f"first pose {poses[0].tolist()} != start {list(st)} (off by {err:.3g})",
                at=0.0)
    err = _pose_mismatch(poses[-1], gl)
    if err > POSE_TOL:
        out.add("goal", f"last pose {poses[-1].tolist()} != goal {list(gl)} (off by {err:.3g})",
                at=float(n - 1))
    xmin, ymin, xmax, ymax = scenario.bounds
    outside = np.maximum.reduce([xmin - xy[:, 0], xy[:, 0] - xmax, ymin - xy[:, 1],
                                 xy[:, 1] - ymax])
    out.runs("bounds", outside > 1e-9, outside,
             lambda k, a, b, c: f"{c} pose(s) outside bounds {list(scenario.bounds)}, up to "
                                f"{outside[k]:.3g} m (poses {a}..{b})")
    if n > 1:
        out.runs("spacing", ds > MAX_SPACING_M + 1e-9, ds,
                 lambda k, a, b, c: f"pose spacing {ds[k]:.4g} m > {MAX_SPACING_M} m "
                                    f"({c} gap(s), segments {a}..{b})",
                 where=np.arange(len(ds)) + 0.5)


def _check_clearance(out: _Collector, xy: NDArray[np.float64], s: NDArray[np.float64],
                     obs: Sequence[Any], d_limit: float) -> float:
    """Exact segment-to-polygon clearance along the polyline; the minimum (m)."""
    n = len(xy)
    seg_xy = xy if n > 1 else np.vstack([xy, xy])
    d_seg, t_seg = _clearance(seg_xy, obs, horizon_m=d_limit)
    if n == 1:
        d_seg, t_seg = d_seg[:1], np.zeros(1)
    k = int(np.argmin(d_seg))
    min_clear = float(d_seg[k])
    where = np.arange(len(d_seg)) + t_seg
    out.runs("clearance", d_seg < d_limit - CLEARANCE_ROUNDOFF_M, -d_seg,
             lambda k, a, b, c: f"clearance {d_seg[k]:.4g} m < {d_limit:g} m"
                                f"{' (inside an obstacle)' if d_seg[k] == 0 else ''} over "
                                f"s = {s[a]:.2f}..{s[b + 1] if b + 1 < n else s[b]:.2f} m "
                                f"({c} segment(s))",
             where=where)
    return min_clear


def _check_curvature_heading(out: _Collector, poses: NDArray[np.float64],
                             ds: NDArray[np.float64], r: float, h_tol: float) -> float:
    """Curvature <= 1/r from the heading change per chord and from three consecutive distinct
    positions (Menger), and headings along the direction of travel; the largest curvature."""
    xy = poses[:, :2]
    k_max = 1.0 / r
    k_limit = k_max * (1.0 + CURVATURE_REL_TOL)
    heads = poses[:, 2]
    moving = ds > POS_NOISE_M
    idx_seg = np.flatnonzero(moving)
    # heading change per chord length, with a 1e-9 rad noise allowance
    dpsi = np.abs(_wrap(np.diff(heads)))
    with np.errstate(divide="ignore", invalid="ignore"):
        k_head = np.where(moving, dpsi / ds, np.where(dpsi > HEADING_NOISE_RAD, np.inf, 0.0))
        head_allow = np.where(moving, HEADING_NOISE_RAD / ds, 0.0)
    # Menger curvature of consecutive distinct positions: 4 area / (|ab| |bc| |ca|)
    keep = np.r_[0, idx_seg + 1]
    pts = xy[keep]
    if len(pts) >= 3:
        a, b, c = pts[:-2], pts[1:-1], pts[2:]
        ab = np.hypot(*(b - a).T)
        bc = np.hypot(*(c - b).T)
        ca = np.hypot(*(a - c).T)
        area2 = np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
        k_men = 2.0 * area2 / (ab * bc * ca)
        men_allow = 4.0 * POS_NOISE_M / (ab * bc)
    else:
        k_men = men_allow = np.zeros(0)
    max_k = float(max(k_head.max(initial=0.0), k_men.max(initial=0.0)))
    bad_h = k_head > k_limit + head_allow
    out.runs("curvature", bad_h, k_head,
             lambda k, a, b, c: f"heading turns {k_head[k]:.4g} rad/m > 1/r = {k_max:.4g} "
                                f"(+{100 * CURVATURE_REL_TOL:g} %) over {c} segment(s)",
             where=np.arange(len(k_head)) + 0.5)
    bad_m = k_men > k_limit + men_allow
    out.runs("curvature", bad_m, k_men,
             lambda k, a, b, c: f"path bends {k_men[k]:.4g} 1/m (three-point curvature) > "
                                f"1/r = {k_max:.4g} (+{100 * CURVATURE_REL_TOL:g} %) at "
                                f"{c} pose(s)",
             where=keep[1:-1].astype(np.float64) if len(keep) >= 3 else None)
    # heading consistent with the direction of travel (forward motion)
    seg_dir = np.arctan2(np.diff(xy[:, 1]), np.diff(xy[:, 0]))
    off_fwd = np.abs(_wrap(heads[:-1] - seg_dir))   # pose i vs direction to pose i+1
    off_bwd = np.abs(_wrap(heads[1:] - seg_dir))    # pose i+1 vs direction from pose i
    off = np.where(moving, np.maximum(off_fwd, off_bwd), 0.0)
    out.runs("heading", off > h_tol, off,
             lambda k, a, b, c: f"heading differs from the direction of travel by "
                                f"{math.degrees(off[k]):.3g} deg > "
                                f"{math.degrees(h_tol):.3g} deg"
                                f"{' (moving backwards)' if off[k] > math.pi / 2 else ''} "
                                f"over {c} segment(s)",
             where=np.arange(len(off)) + 0.5)
    return max_k
