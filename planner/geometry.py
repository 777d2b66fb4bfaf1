"""Obstacle geometry for the V–V roadmap: buffers K and B, 2·d_safe groups, boundary vertices,
tangency tests and the collision checker with AABB refinement (paper §3.2, §3.4, §4).

Buffers are polygons INSCRIBED in the true offset curve: with shapely `quad_segs = q` every arc
chord of a buffer of distance d has its midpoint at d·cos(π/(4q)) (0.981·d for q = 4). So that
the polygons CONTAIN the true offset regions, every buffer here uses the distance

    d' = d / cos(π/(4q)) + margin_m,

where `margin_m` (default `_MARGIN_M` = 0.015 m) also covers the chord error of sampled Dubins
curves during collision checks (sagitta ≤ 0.01 m, see `collision_step_m`) and the 1e-3 m
shrink of the collision polygons. A point outside a K polygon is therefore more than d_min from
every obstacle; the final path is still re-checked with exact distances to the ORIGINAL
obstacles (planner/smoothing.py).

Groups: objects whose d_safe buffers (polygons) intersect — or leave between them a free
channel narrower than `channel_width_m` (1 m) — form one group, and one b ∈ B is the union of the
group's buffers (connected components over an STRtree `dwithin` query, computed once up front;
b may then be a MultiPolygon). B polygons of different groups never overlap. Why the channel
rule: in a field of objects ~2·d_safe apart (RobotX 2018) neighbouring buffers miss each other
by centimetres, leaving slivers of free water in which no Dubins curve (turn radius r) can turn
from one group's V′ port into the next one's; with the groups joined, the medial axis through
the sliver is part of the group's Voronoi diagram (voronoi.py keeps such "bridges"), so the path
follows it, as the paper's Fig. 9 path does. Unions may have holes; every ring (exterior and
interior) is an obstacle boundary. Rings are oriented with the obstacle material on the LEFT
(exterior counter-clockwise, holes clockwise), so travel direction +1 along a ring keeps the
obstacle to port, −1 to starboard.

Collision geometry (§3.4): B′_g = (b_g − SG) ∪ K_g with SG the two relief discs of diameter
d_SG at n_s and n_g, shrunk by `_TOUCH_EPS_M` = 1e-3 m so edges that run along ∂b or touch it at
their end points do not count as collisions. The anytime checker (Alg. 3) starts from every
object's AABB grown by the B buffer distance; an edge whose candidate survives the refined
polygons but hits an unrefined AABB refines that object's whole group (AABB → B′ polygon) and
is checked again, so an accepted edge is always free of the TRUE B′ (AABB ⊇ polygon) and the
accepted edge set equals the batch one.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from planner.types import PlannerParams, Pose2D

_MARGIN_M = 0.015        # extra buffer distance (m): sampled-curve chord error + shrink + slack
_TOUCH_EPS_M = 1e-3      # collision polygons are shrunk by this (m): touching is not colliding
_SG_QUAD_SEGS = 16       # relief discs: inscribed 64-gon (removes slightly LESS than the disc)


def buffer_distance(d_m: float, quad_segs: int, margin_m: float = _MARGIN_M) -> float:
    """Buffer distance whose polygon contains the true d-offset (see module docstring)."""
    return d_m / math.cos(math.pi / (4 * quad_segs)) + margin_m


_CHANNEL_M = 1.0         # free slivers narrower than this between two b's join their groups


def channel_width_m(params: PlannerParams) -> float:
    """Free channels narrower than this between two b's join their groups: `_CHANNEL_M` = 1 m,
    capped at r (measured: joining up to r = 2.5 m made V′ ~30 % slower at 500 random objects
    for no gain on the RobotX field, whose slivers are 0.3–0.45 m wide at their narrowest)."""
    return min(_CHANNEL_M, params.turn_radius_m)


def relief_region(params: PlannerParams, start: Pose2D, goal: Pose2D) -> shapely.Geometry:
    """SG of §3.4 for the Dubins motion model: at n_s and at n_g the disc of diameter d_SG
    (inscribed 64-gon: removes slightly LESS than the disc) united with the vessel's two
    turning discs (radius r, tangent to the pose, i.e. centred r to port and r to starboard).

    Our reading sizes SG as a disc of diameter max(4r, d_safe) (PlannerParams.d_sg_m; the
    paper's formula is lost in our copy) and the paper notes that SG "should be
    dependent on the chosen motion curve". Every Dubins curve leaving n_s (arriving at n_g)
    starts (ends) with an arc on one of the two turning circles, which reach 2r from the pose —
    outside a 1.5r disc. With a start deep inside b (docking, the lawn-mower waypoints of the
    RobotX field) the only feasible first manoeuvre can be such a turn, which the bare disc
    forbids although it never comes near K. The turning discs are CIRCUMSCRIBED polygons
    (radius r / cos(π/64) + 1 mm) so that an arc on the turning circle lies inside them. K is
    never relieved: B′ = (B − SG) ∪ K keeps the d_min guarantee."""
    r_sg = params.d_sg_m / 2.0
    r = params.turn_radius_m
    r_turn = r / math.cos(math.pi / (4 * _SG_QUAD_SEGS)) + _TOUCH_EPS_M
    parts = []
    for p in (start, goal):
        if r_sg > 0:
            parts.append(shapely.Point(p.x, p.y).buffer(r_sg, quad_segs=_SG_QUAD_SEGS))
        if r > 0:
            nx, ny = -math.sin(p.heading_rad), math.cos(p.heading_rad)
            for side in (1.0, -1.0):
                parts.append(shapely.Point(p.x + side * r * nx, p.y + side * r * ny)
                             .buffer(r_turn, quad_segs=_SG_QUAD_SEGS))
    return shapely.union_all(parts) if parts else shapely.Polygon()


def collision_step_m(turn_radius_m: float, sagitta_m: float = 0.01) -> float:
    """Sampling step for collision checks of curves: chord sagitta step²/(8 r) ≤ sagitta_m."""
    return min(0.5, math.sqrt(8.0 * turn_radius_m * sagitta_m))


def lines_from_points(points_xy: NDArray[np.float64], offsets: NDArray[np.int64]
                      ) -> NDArray[np.object_]:
    """Polylines from concatenated points: path i = points[offsets[i]:offsets[i+1]] (≥ 2 pts)."""
    counts = np.diff(offsets)
    idx = np.repeat(np.arange(len(counts)), counts)
    return shapely.linestrings(points_xy, indices=idx)


@dataclass
class Ring:
    """One oriented ring of a b polygon (material on the left), without the closing point."""

    xy: NDArray[np.float64]          # (n, 2)
    convex: NDArray[np.bool_]        # (n,) convex w.r.t. the material (candidate tangent point)
    heading_rad: NDArray[np.float64]  # (n,) tangent heading for travel direction +1


@dataclass
class Group:
    """One b ∈ B: its objects, K and B′ polygons and boundary rings (built on refinement)."""

    gid: int
    objects: NDArray[np.int64]
    b: shapely.Geometry
    k: shapely.Geometry              # union of the K buffers (Voronoi sites)
    k_check: shapely.Geometry        # K shrunk by _TOUCH_EPS_M (for V′ edges, which live in b)
    b_prime: shapely.Geometry        # ((b − SG) ∪ K) shrunk by _TOUCH_EPS_M
    rings: list[Ring] = field(default_factory=list)


def _orient_rings(geom: shapely.Geometry) -> list[NDArray[np.float64]]:
    out = []
    for poly in getattr(geom, "geoms", [geom]):
        if poly.is_empty or poly.geom_type != "Polygon":
            continue
        poly = shapely.orient_polygons(poly, exterior_cw=False)
        for ring in [poly.exterior, *poly.interiors]:
            c = np.asarray(ring.coords)[:-1, :2]
            if len(c) >= 3:
                out.append(c)
    return out


def make_ring(xy: NDArray[np.float64]) -> Ring:
    """Convexity and tangent headings of an oriented ring (material on the left)."""
    prev = np.roll(xy, 1, axis=0)
    nxt = np.roll(xy, -1, axis=0)
    e_in = xy - prev
    e_out = nxt - xy
    cross = e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0]
    n_in = e_in / np.maximum(np.linalg.norm(e_in, axis=1), 1e-12)[:, None]
    n_out = e_out / np.maximum(np.linalg.norm(e_out, axis=1), 1e-12)[:, None]
    t = n_in + n_out
    heading = np.arctan2(t[:, 1], t[:, 0])
    return Ring(xy=xy, convex=cross > 1e-12, heading_rad=heading)


class Obstacles:
    """The obstacle set with its groups; builds group geometry lazily (refinement)."""

    def __init__(self, obstacles: Sequence[shapely.Geometry], params: PlannerParams,
                 start: Pose2D, goal: Pose2D, *, base: Obstacles | None = None):
        """`base`: an Obstacles on the same obstacles and params whose query-independent parts
        (buffers, groups, AABBs, trees) are reused (several queries on one map)."""
        self.params = params
        q = params.buffer_quad_segs
        self.dk = buffer_distance(params.d_min_m, q)
        self.db = buffer_distance(params.d_safe_m, q)
        self.channel_m = channel_width_m(params)
        self.start = start
        self.goal = goal
        if base is not None:
            for name in ("polys", "n", "tree", "b_each", "group_of", "n_groups", "aabb",
                         "members", "vprime_cache"):
                setattr(self, name, getattr(base, name))
        else:
            self.polys = np.asarray(list(obstacles), dtype=object)
            self.n = len(self.polys)
            self.tree = shapely.STRtree(self.polys) if self.n else None
            self.vprime_cache: dict = {}     # group id -> V′ pieces clipped to b (voronoi.py)
            self._static(q)
        self._query_parts(params, start, goal)

    def _static(self, q: int) -> None:
        if self.n:
            self.b_each = shapely.buffer(self.polys, self.db, quad_segs=q)
            # one group per connected set of b's closer than `channel_m` (module docstring)
            pairs = shapely.STRtree(self.b_each).query(self.b_each, predicate="dwithin",
                                                        distance=self.channel_m)
            adj = coo_matrix((np.ones(pairs.shape[1]), (pairs[0], pairs[1])),
                             shape=(self.n, self.n))
            _, labels = connected_components(adj, directed=False)
            # canonical group ids: ordered by the smallest object index of each group
            first = np.full(labels.max() + 1, self.n, dtype=np.int64)
            np.minimum.at(first, labels, np.arange(self.n))
            order = np.argsort(first, kind="stable")
            relabel = np.empty_like(order)
            relabel[order] = np.arange(len(order))
            self.group_of = relabel[labels].astype(np.int64)
            self.n_groups = int(len(order))
            bounds = shapely.bounds(self.polys)
            self.aabb = shapely.box(bounds[:, 0] - self.db, bounds[:, 1] - self.db,
                                    bounds[:, 2] + self.db, bounds[:, 3] + self.db)
        else:
            self.b_each = np.empty(0, dtype=object)
            self.group_of = np.empty(0, dtype=np.int64)
            self.n_groups = 0
            self.aabb = np.empty(0, dtype=object)
        order = np.argsort(self.group_of, kind="stable")
        cuts = np.searchsorted(self.group_of[order], np.arange(self.n_groups + 1))
        self.members = [order[cuts[g]:cuts[g + 1]] for g in range(self.n_groups)]

    def _query_parts(self, params: PlannerParams, start: Pose2D, goal: Pose2D) -> None:
        self._groups: dict[int, Group] = {}
        self.sg = relief_region(params, start, goal)
        # V′ is split into relief ports on the boundary of SG shrunk by 2·_TOUCH_EPS_M, so a
        # port lies strictly inside SG (a curve ending there from inside SG misses b − SG).
        self.sg_ports = (self.sg.buffer(-2.0 * _TOUCH_EPS_M, quad_segs=_SG_QUAD_SEGS)
                         if not self.sg.is_empty else self.sg)
        # Exact-safe discs around start/goal removed from K: every point of such a disc is more
        # than d_min from every obstacle (triangle inequality), so K there is only the polygon's
        # inscribed-chord over-approximation.
        self.k_relief = []
        if self.n:
            for p in (start, goal):
                d = float(shapely.distance(self.polys, shapely.Point(p.x, p.y)).min())
                rad = d - params.d_min_m - 2 * _TOUCH_EPS_M
                if rad > 0:
                    self.k_relief.append(shapely.Point(p.x, p.y).buffer(rad, quad_segs=16))
        self.k_relief_geom = shapely.union_all(self.k_relief) if self.k_relief else None

    # -- distances -------------------------------------------------------------------------
    def clearance(self, x: float, y: float) -> float:
        """Exact distance (m) from a point to the nearest obstacle (inf without obstacles)."""
        if not self.n:
            return math.inf
        return float(shapely.distance(self.polys, shapely.Point(x, y)).min())

    def lower_bounds(self, start: Pose2D, goal: Pose2D) -> NDArray[np.float64]:
        """Admissible per-object bound dist(n_s, b_o) + dist(b_o, n_g) ≤ cost of any path that
        touches the object's buffer (b ⊂ buffer(o, db))."""
        ds = shapely.distance(self.polys, shapely.Point(start.x, start.y))
        dg = shapely.distance(self.polys, shapely.Point(goal.x, goal.y))
        return np.maximum(0.0, ds - self.db) + np.maximum(0.0, dg - self.db)

    # -- group geometry (refinement) ------------------------------------------------------
    def group(self, g: int) -> Group:
        grp = self._groups.get(g)
        if grp is None:
            grp = self._build_group(g)
            self._groups[g] = grp
        return grp

    def is_refined(self, g: int) -> bool:
        return g in self._groups

    def _build_group(self, g: int) -> Group:
        q = self.params.buffer_quad_segs
        idx = self.members[g]
        polys = self.polys[idx]
        b = shapely.union_all(self.b_each[idx]) if len(idx) > 1 else self.b_each[idx[0]]
        k = shapely.union_all(shapely.buffer(polys, self.dk, quad_segs=q))
        k_rel = k
        if self.k_relief_geom is not None and k.intersects(self.k_relief_geom):
            k_rel = k.difference(self.k_relief_geom)
        b_minus = b.difference(self.sg) if b.intersects(self.sg) else b
        b_prime = shapely.union_all([b_minus, k_rel]).buffer(-_TOUCH_EPS_M, quad_segs=q)
        k_check = k_rel.buffer(-_TOUCH_EPS_M, quad_segs=q)
        rings = [make_ring(c) for c in _orient_rings(b)]
        return Group(gid=g, objects=idx, b=b, k=k, k_check=k_check, b_prime=b_prime, rings=rings)


class CollisionChecker:
    """Edge validity against B′ with lazy AABB → polygon refinement (Alg. 3, CD).

    `refine_all=True` (batch) refines every group up front; the accepted edge sets are identical
    either way, because an edge is only accepted when it misses every refined B′ polygon and
    every unrefined AABB (which contains its group's polygon).
    """

    def __init__(self, obstacles: Obstacles, *, refine_all: bool,
                 bounds: tuple[float, float, float, float] | None):
        self.obs = obstacles
        self.bounds = bounds
        self._aabb_tree = shapely.STRtree(obstacles.aabb) if obstacles.n else None
        self.piece_m = max(10.0, 5.0 * obstacles.db)   # measured best of 10 / 25 / 50 m
        self._refined: list[int] = []
        self._refined_set: set[int] = set()
        self._poly_tree: shapely.STRtree | None = None
        self._poly_gid = np.empty(0, dtype=np.int64)
        self.refinements = 0
        if refine_all:
            self.refine(list(range(obstacles.n_groups)))

    def refine(self, gids: Sequence[int]) -> None:
        """Replace the AABBs of these groups by their B′ polygons."""
        new = sorted({int(g) for g in gids} - self._refined_set)
        if not new:
            return
        for g in new:
            self.obs.group(g)
        self._refined.extend(new)
        self._refined_set.update(new)
        self.refinements += len(new)
        gids_all = np.array(self._refined, dtype=np.int64)
        polys = np.array([self.obs.group(int(g)).b_prime for g in gids_all], dtype=object)
        shapely.prepare(polys)
        self._polys = polys
        self._poly_tree = shapely.STRtree(polys)
        self._poly_gid = gids_all

    def in_bounds(self, xy: NDArray[np.float64]) -> NDArray[np.bool_]:
        if self.bounds is None:
            return np.ones(len(xy), dtype=bool)
        x0, y0, x1, y1 = self.bounds
        tol = 1e-9
        return ((xy[:, 0] >= x0 - tol) & (xy[:, 0] <= x1 + tol)
                & (xy[:, 1] >= y0 - tol) & (xy[:, 1] <= y1 + tol))

    def _blocked_by_polys(self, pieces: NDArray[np.object_], owner: NDArray[np.int64],
                          n_lines: int) -> NDArray[np.bool_]:
        blocked = np.zeros(n_lines, dtype=bool)
        if self._poly_tree is not None and len(pieces):
            if len(pieces) > 4 * len(self._polys):
                # many pieces, few (possibly large) polygons: index the pieces and query with
                # the PREPARED polygons (GEOS prepared intersects is far faster on big unions)
                hit = shapely.STRtree(pieces).query(self._polys, predicate="intersects")
                blocked[owner[hit[1]]] = True
            else:
                hit = self._poly_tree.query(pieces, predicate="intersects")
                blocked[owner[hit[0]]] = True
        return blocked

    def free_polylines(self, points_xy: NDArray[np.float64], offsets: NDArray[np.int64]
                       ) -> NDArray[np.bool_]:
        """True for every polyline (points[offsets[i]:offsets[i+1]]) that misses the true B′
        of every group. Lines are cut into pieces ≤ `piece_m` so that STRtree envelopes stay
        tight (long bitangents would otherwise meet hundreds of candidate boxes)."""
        n_lines = len(offsets) - 1
        pieces, owner = split_pieces(points_xy, offsets, self.piece_m)
        ok = ~self._blocked_by_polys(pieces, owner, n_lines)
        if self._aabb_tree is None:
            return ok
        while True:
            sel = ok[owner]
            if not sel.any():
                return ok
            hit = self._aabb_tree.query(pieces[sel], predicate="intersects")
            if not hit.shape[1]:
                return ok
            gids = np.unique(self.obs.group_of[hit[1]])
            unrefined = [int(g) for g in gids if int(g) not in self._refined_set]
            if not unrefined:
                return ok
            self.refine(unrefined)
            idx = np.flatnonzero(sel)
            blocked = self._blocked_by_polys(pieces[idx], owner[idx], n_lines)
            ok &= ~blocked

    def free_segments(self, p: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.bool_]:
        """free_polylines for straight segments p[i] → q[i]."""
        n = len(p)
        pts = np.empty((2 * n, 2))
        pts[0::2] = p
        pts[1::2] = q
        return self.free_polylines(pts, np.arange(0, 2 * n + 1, 2, dtype=np.int64))


def split_pieces(points_xy: NDArray[np.float64], offsets: NDArray[np.int64], piece_m: float
                 ) -> tuple[NDArray[np.object_], NDArray[np.int64]]:
    """Cut polylines into pieces of arc length ≤ ~piece_m (vectorised): long straight segments
    are subdivided, runs of short ones (sampled arcs) stay together in one piece. Returns
    (pieces as shapely LineStrings, index of the owning polyline per piece)."""
    n_lines = len(offsets) - 1
    line_of_pt = np.repeat(np.arange(n_lines), np.diff(offsets))
    same = line_of_pt[:-1] == line_of_pt[1:]
    a = points_xy[:-1][same]
    b = points_xy[1:][same]
    own = line_of_pt[:-1][same]
    if not len(a):
        return np.empty(0, dtype=object), np.empty(0, dtype=np.int64)
    length = np.hypot(b[:, 0] - a[:, 0], b[:, 1] - a[:, 1])
    k = np.maximum(1, np.ceil(length / piece_m)).astype(np.int64)
    if (k > 1).any():
        rep = np.repeat(np.arange(len(a)), k)
        first = np.concatenate([[0], np.cumsum(k)[:-1]])
        j = np.arange(len(rep)) - np.repeat(first, k)
        t0 = (j / k[rep])[:, None]
        t1 = ((j + 1) / k[rep])[:, None]
        d = (b - a)[rep]
        a, b, own = a[rep] + d * t0, a[rep] + d * t1, own[rep]
        length = length[rep] / k[rep]
    # arc position of each segment start within its polyline -> piece index
    cum = np.cumsum(length)
    line_start = np.r_[True, own[1:] != own[:-1]]
    base = np.maximum.accumulate(np.where(line_start, cum - length, 0.0))
    kk = np.floor((cum - length - base) / piece_m).astype(np.int64)
    new_piece = np.r_[True, (own[1:] != own[:-1]) | (kk[1:] != kk[:-1])]
    pid = np.cumsum(new_piece) - 1
    last = np.r_[new_piece[1:], True]
    cnt = 1 + last.astype(np.int64)
    row = np.repeat(np.arange(len(a)), cnt)
    coords = a[row]
    pos_b = (np.cumsum(cnt) - cnt)[last] + 1
    coords[pos_b] = b[last]
    pieces = shapely.linestrings(coords, indices=pid[row])
    return pieces, own[new_piece]


def _turn_table() -> NDArray[np.int8]:
    from planner.dubins import WORDS

    return np.array([[{"L": 1, "S": 0, "R": -1}[c] for c in w] for w in WORDS], dtype=np.int8)


_TURNS = _turn_table()


def dubins_polylines(starts: NDArray[np.float64], words: NDArray[np.int8],
                     segments_m: NDArray[np.float64], *, turn_radius_m: float, step_m: float
                     ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Sparse polylines of Dubins paths for collision checks: arcs sampled every ≤ step_m,
    straight pieces by their two end points only (exact). Returns (points (T, 2), offsets
    (N + 1,)); path i = points[offsets[i]:offsets[i+1]], starting at its start position.

    Same geometry as planner.dubins (closed-form arc advance), but far fewer points for the
    long, mostly straight curves of e_s / e_g / tangent edges.
    """
    st = np.asarray(starts, dtype=np.float64).reshape(-1, 3)
    n = len(st)
    turns = _TURNS[np.asarray(words, dtype=np.int64)]            # (n, 3)
    seg = np.asarray(segments_m, dtype=np.float64).reshape(-1, 3)
    r = float(turn_radius_m)
    # samples per segment: arcs ceil(L/step), straights 1 (its end point); zero-length: 0
    cnt = np.where(turns == 0, 1, np.ceil(seg / step_m)).astype(np.int64)
    cnt[seg <= 0] = 0
    # segment start poses
    seg_start = np.empty((n, 3, 3))
    pose = st.copy()
    for k in range(3):
        seg_start[:, k] = pose
        pose = _advance(pose, turns[:, k], seg[:, k], r)
    per_path = cnt.sum(axis=1) + 1
    offsets = np.concatenate([[0], np.cumsum(per_path)]).astype(np.int64)
    total = int(offsets[-1])
    pts = np.empty((total, 2))
    pts[offsets[:-1]] = st[:, :2]
    flat_cnt = cnt.reshape(-1)
    rep = np.repeat(np.arange(3 * n), flat_cnt)
    if len(rep):
        first = np.concatenate([[0], np.cumsum(flat_cnt)[:-1]])
        k_in = np.arange(len(rep)) - np.repeat(first, flat_cnt)    # 0..cnt-1 within segment
        path = rep // 3
        kseg = rep % 3
        frac = (k_in + 1) / flat_cnt[rep]
        d = seg[path, kseg] * frac
        p = _advance(seg_start[path, kseg], turns[path, kseg], d, r)
        # destination slots: after the path's start point, in segment order
        before = np.concatenate([np.zeros((n, 1), np.int64), np.cumsum(cnt, axis=1)[:, :-1]],
                                axis=1).reshape(-1)
        slot = offsets[path] + 1 + before[rep] + k_in
        pts[slot] = p[:, :2]
    return pts, offsets


def _advance(pose: NDArray[np.float64], turn: NDArray[np.int8], d_m: NDArray[np.float64],
             r: float) -> NDArray[np.float64]:
    """Pose after travelling d_m along a straight (turn 0) or an arc of radius r (turn ±1)."""
    x, y, h = pose[:, 0], pose[:, 1], pose[:, 2]
    t = turn.astype(np.float64)
    h2 = h + t * d_m / r
    straight = turn == 0
    x2 = np.where(straight, x + d_m * np.cos(h), x + t * r * (np.sin(h2) - np.sin(h)))
    y2 = np.where(straight, y + d_m * np.sin(h), y - t * r * (np.cos(h2) - np.cos(h)))
    return np.stack([x2, y2, h2], axis=1)
