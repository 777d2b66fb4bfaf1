"""Obstacle geometry for the V–V roadmap: buffers K and B, 2·d_safe groups, boundary vertices,
tangency tests and the collision checker with AABB refinement (paper §3.2, §3.4, §4).

Buffers are polygons INSCRIBED in the true offset curve: with shapely `quad_segs = q` an arc
chord of a buffer of distance d spans one quantum π/(2q) and has its midpoint at d·cos(π/(4q))
(0.981·d for q = 4). So that the polygons contain the true offset regions, every buffer here
uses the distance

    d' = d / cos(π/(4q)) + margin_m,

where `margin_m` (default `_MARGIN_M` = 0.015 m) also covers the chord error of sampled Dubins
curves during collision checks (sagitta ≤ 0.01 m, see `collision_step_m`) and the 1e-3 m
shrink of the collision polygons. A point outside a K polygon is then more than d_min from every
obstacle — except near corners that turn by more than one quantum but less than 1.5: GEOS
gives a corner turning by θ round(θ / quantum) chords (at least one), so there one chord spans
θ and dips to d'·cos(θ/2), down to d'·cos(3π/(8q)) (a regular 12-gon at q = 4: K reaches 1.49 m
of the 1.5 m d_min). The final path is re-checked with exact distances to the ORIGINAL
obstacles (planner/smoothing.py), which keeps the d_min guarantee.

Groups: objects whose d_safe buffers (polygons) intersect — or leave between them a free
channel narrower than `channel_width_m` (1 m; 0 in the paper variant) — form one group, and
one b ∈ B is the union of the group's buffers (connected components, computed once up front; b may then be a MultiPolygon).
The pairs are decided from the objects themselves where bounds on the buffers settle them, and
by the buffer polygons only in a narrow band (`group_labels`), so setup buffers a few objects;
the others are buffered when their group is refined (`Obstacles.b_of`). B polygons of different
groups never overlap. Why the channel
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
their end points do not count as collisions. When b_g misses SG, B′_g is b_g shrunk (K ⊂ b), so
a group refined only for collision checks never builds K. The anytime checker (Alg. 3) starts
from every object's AABB grown by the B buffer distance; an edge that misses the refined
polygons but hits an unrefined AABB refines that object's whole group (AABB → B′ polygon) and
is checked against it, so an accepted edge is always free of the TRUE B′ (AABB ⊇ polygon) and
the accepted edge set equals the batch one.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from functools import cached_property
from typing import Any, TypeVar, cast

import numpy as np
import shapely
from numpy.typing import NDArray

from planner._jit import kernels as _kernels
from planner.clearance import EdgeIndex
from planner.types import PlannerParams, Pose2D

_MARGIN_M = 0.015        # extra buffer distance (m): sampled-curve chord error + shrink + slack
_TOUCH_EPS_M = 1e-3      # collision polygons are shrunk by this (m): touching is not colliding
_SG_QUAD_SEGS = 16       # relief discs: inscribed 64-gon (removes slightly LESS than the disc)
_T = TypeVar("_T")


def buffer_distance(d_m: float, quad_segs: int, margin_m: float = _MARGIN_M) -> float:
    """Buffer distance whose polygon contains the true d-offset (see module docstring)."""
    return d_m / math.cos(math.pi / (4 * quad_segs)) + margin_m


# Objects with more vertices than this (perceived outlines: the RobotX dock has 990) are grown
# in two steps, buffer(buffer(o, s), d − s) with s = _FIRST_GROW_M: GEOS's offset of a jagged
# outline by the full d nodes every pair of overlapping offset pieces (a 1000-vertex outline:
# 0.87 s for d_safe), the small first step fills the jags finer than s (0.03 s), after which
# the rest is cheap (0.09 s). Each step contains the true offset by its distance (inscribed
# joins, `buffer_distance`), so the result contains the true d-offset as a one-step buffer
# does; objects with few vertices (16-gon balls, hand-made scenes) are buffered in one step.
_JAGGED_VERTICES = 64
_FIRST_GROW_M = 0.3
# Groups of more objects than this unite their buffers chunk by chunk, polling the termination
# condition in between (issue 13 part 4: a 1500-object group of a 2000-object map takes ~0.25 s
# per union, which a 300 ms budget cannot wait for).
_UNION_SINGLE = 128    # a group of up to this many objects is united in one call (exactly as
                       # one union_all: same rings, same plans)
_UNION_CHUNK = 32      # objects per piece of a larger group's union (a few ms each)
_UNION_FAN = 4         # pieces united at a time, level by level


class BuildCancelled(Exception):
    """The termination condition fired while a group's geometry was being built."""


def _never() -> bool:
    return False


_BUILD_POLL_S = 0.002    # how often a query polls its termination condition during a build


def _wait_s(cancelled: Callable[[], bool]) -> float | None:
    """`TerminationCondition.max_wait_s` of the condition (None for a plain callable)."""
    f = getattr(cancelled, "max_wait_s", None)
    return None if f is None else cast(Callable[[], "float | None"], f)()


class Builds:
    """The long builds of one map — the obstacle set (buffers, groups), a group's V′ pieces
    (a pyvoronoi call: ~150 ms for a 60-object group) and their per-query finishing, the unions
    of a large group's buffers — run on one worker thread of the map while the query waits for
    them and watches its termination condition (issue 13 part 4; pyvoronoi and GEOS release
    the GIL): it looks again at the condition's deadline (`TerminationCondition.max_wait_s`),
    or every `_BUILD_POLL_S` when that is unknown. A condition that cannot fire during a build
    (Never, MaxIterations, batch's `_never`) runs the build inline, with no thread. A query
    that stops waiting leaves the build running; the build stores its own result (the map's
    base, the V′ cache, the union's levels), and the next query on the map first waits for
    what is still running (`drain`), so two threads never work on one map at a time. The
    results are those of an inline run. That rule is also what keeps GEOS safe: one PREPARED
    geometry used by two threads at once crashes the process (shapely 2.2 / GEOS 3.14.1,
    prepared `intersects` from two threads: segmentation fault; unprepared is fine), and the
    builds prepare group geometry (b, K shrunk, ∂b). Work beside a running build (the next
    query's quick route, before `drain`) touches only the outlines, which nothing prepares."""

    def __init__(self) -> None:
        self._pool: ThreadPoolExecutor | None = None
        self._pending: dict[Hashable, Future[Any]] = {}

    def run(self, key: Hashable, fn: Callable[[], _T], cancelled: Callable[[], bool]) -> _T:
        """fn() (or the pending build under `key`), polling `cancelled`; raises
        BuildCancelled when it fires first."""
        fut = self._pending.get(key)
        if fut is None:
            if cancelled is _never or _wait_s(cancelled) == math.inf:
                return fn()             # nothing to poll for: inline, no thread
            if self._pool is None:
                self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="vvplan-build")
            fut = self._pool.submit(fn)
            self._pending[key] = fut
        return cast(_T, self._wait(key, fut, cancelled))

    def drain(self, cancelled: Callable[[], bool]) -> None:
        """Wait for the builds an earlier (cancelled) query left running."""
        for key, fut in list(self._pending.items()):
            self._wait(key, fut, cancelled)

    def wait_idle(self) -> None:
        """Wait, without a condition, until no build runs. A build that failed is dropped
        silently: the next query that needs it builds it again and gets the error."""
        for key, fut in list(self._pending.items()):
            try:
                self._wait(key, fut, _never)
            except Exception:  # noqa: BLE001 - see the docstring
                self._pending.pop(key, None)

    def _wait(self, key: Hashable, fut: Future[Any], cancelled: Callable[[], bool]) -> Any:
        while True:
            w = math.inf if cancelled is _never else _wait_s(cancelled)
            timeout = _BUILD_POLL_S if w is None else (None if w == math.inf else w + 1e-4)
            try:
                out = fut.result(timeout=timeout)
            except TimeoutError:
                if cancelled():
                    raise BuildCancelled from None
                continue
            except BaseException:
                if fut.done():          # the build's own error (not a Ctrl-C while waiting)
                    self._pending.pop(key, None)
                raise
            self._pending.pop(key, None)
            return out


def grow(polys: NDArray[np.object_], d_m: float, quad_segs: int) -> NDArray[np.object_]:
    """buffer(polys, d_m), in two steps for objects with many vertices (see above)."""
    polys = np.asarray(polys, dtype=object)
    out = np.empty(len(polys), dtype=object)
    many = shapely.get_num_coordinates(polys) > _JAGGED_VERTICES + 1
    two = many & (d_m > 2.0 * _FIRST_GROW_M)
    if (~two).any():
        out[~two] = shapely.buffer(polys[~two], d_m, quad_segs=quad_segs)
    if two.any():
        first = shapely.buffer(polys[two], _FIRST_GROW_M, quad_segs=quad_segs)
        out[two] = shapely.buffer(first, d_m - _FIRST_GROW_M, quad_segs=quad_segs)
    return out


def working_outlines(polys: Sequence[shapely.Geometry], tolerance_m: float
                     ) -> list[shapely.Geometry]:
    """The polygons the planner works with: an object of more than `_JAGGED_VERTICES`
    vertices is replaced by its Douglas–Peucker simplification (tolerance_m, topology kept)
    grown by tolerance_m with mitred joins — a polygon of few vertices that CONTAINS the object
    (every point of the outline lies within tolerance_m of the simplified one), so every
    clearance the planner certifies against it holds for the object. The RobotX dock as
    perceived: 952 vertices → 396 at 0.01 m. Other objects, and tolerance_m = 0, unchanged."""
    out = list(polys)
    if tolerance_m <= 0 or not out:
        return out
    arr = np.asarray(out, dtype=object)
    many = np.flatnonzero(shapely.get_num_coordinates(arr) > _JAGGED_VERTICES + 1)
    if len(many):
        simple = shapely.simplify(arr[many], tolerance_m, preserve_topology=True)
        cover = shapely.buffer(simple, tolerance_m * (1.0 + 1e-6), join_style="mitre",
                               mitre_limit=5.0)
        for i, c in zip(many.tolist(), cover, strict=True):
            out[i] = c
    return out


def channel_width_m(params: PlannerParams) -> float:
    """Free channels narrower than this between two b's join their groups:
    `options.channel_width_m` (1 m ours, 0 = the paper's overlapping buffers only), capped at r
    (measured: joining up to r = 2.5 m made V′ ~30 % slower at 500 random objects for no gain on
    the RobotX field, whose slivers are 0.3–0.45 m wide at their narrowest)."""
    return min(params.options.channel_width_m, params.turn_radius_m)


def relief_discs(params: PlannerParams, start: Pose2D, goal: Pose2D
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Centres (k, 2) and radii (k,) of the discs whose polygons make up `relief_region`."""
    r_sg = params.d_sg_m / 2.0
    r = params.turn_radius_m
    r_turn = r / math.cos(math.pi / (4 * _SG_QUAD_SEGS)) + _TOUCH_EPS_M
    centres: list[tuple[float, float]] = []
    radii: list[float] = []
    for p in (start, goal):
        if r_sg > 0:
            centres.append((p.x, p.y))
            radii.append(r_sg)
        if r > 0 and params.options.sg_turning_discs:
            nx, ny = -math.sin(p.heading_rad), math.cos(p.heading_rad)
            for side in (1.0, -1.0):
                centres.append((p.x + side * r * nx, p.y + side * r * ny))
                radii.append(r_turn)
    return np.array(centres, dtype=np.float64).reshape(-1, 2), np.array(radii, dtype=np.float64)


def relief_region(params: PlannerParams, start: Pose2D, goal: Pose2D) -> shapely.Geometry:
    """SG of §3.4 for the Dubins motion model: at n_s and at n_g the disc of diameter d_SG
    (inscribed 64-gon: removes slightly LESS than the disc) united with the vessel's two
    turning discs (radius r, tangent to the pose, i.e. centred r to port and r to starboard).

    §3.4 sizes SG as "two circular regions with diameter d_SG centered on n_s and n_g, where
    d_SG is the larger value of 3 * r … and d_safe", and notes that SG "should be dependent on
    the chosen motion curve". Ours (PlannerParams.d_sg_m, PlannerOptions.sg_diameter_r and
    sg_turning_discs) uses max(4r, d_safe) and the turning discs; the paper variant the bare
    discs of max(3r, d_safe). Every Dubins curve leaving n_s (arriving at n_g)
    starts (ends) with an arc on one of the two turning circles, which reach 2r from the pose —
    outside a 1.5r disc. With a start deep inside b (docking, the lawn-mower waypoints of the
    RobotX field) the only feasible first manoeuvre can be such a turn, which the bare disc
    forbids although it never comes near K. The turning discs are CIRCUMSCRIBED polygons
    (radius r / cos(π/64) + 1 mm) so that an arc on the turning circle lies inside them. K is
    never relieved: B′ = (B − SG) ∪ K keeps the d_min guarantee."""
    centres, radii = relief_discs(params, start, goal)
    if not len(centres):
        return shapely.Polygon()
    parts = shapely.buffer(shapely.points(centres), radii, quad_segs=_SG_QUAD_SEGS)
    return shapely.union_all(parts)


def collision_step_m(turn_radius_m: float, sagitta_m: float = 0.01) -> float:
    """Sampling step for collision checks of curves: chord sagitta step²/(8 r) ≤ sagitta_m."""
    return min(0.5, math.sqrt(8.0 * turn_radius_m * sagitta_m))


@dataclass
class Ring:
    """One oriented ring of a b polygon (material on the left), without the closing point."""

    xy: NDArray[np.float64]          # (n, 2)
    convex: NDArray[np.bool_]        # (n,) convex w.r.t. the material (candidate tangent point)
    heading_rad: NDArray[np.float64]  # (n,) tangent heading for travel direction +1


class Group:
    """One b ∈ B: its objects, b and B′ polygons (built on refinement); K, the K check polygon
    and the boundary rings are built on first use — a group refined only because an edge met
    its AABB needs B′ alone (see `Obstacles._build_group`). The query-independent parts (b, K,
    rings, b and K shrunk by ε) are kept in `static`, which Obstacles built with `base=` share:
    several queries on one map build them once."""

    def __init__(self, obs: Obstacles, gid: int, objects: NDArray[np.int64],
                 static: dict[str, object]):
        self._obs = obs
        self._static = static
        self.gid = gid
        self.objects = objects
        self.b_prime: shapely.Geometry = shapely.Polygon()   # ((b − SG) ∪ K) shrunk by ε

    def _get(self, key: str, make: Callable[[], _T]) -> _T:
        if key not in self._static:
            self._static[key] = make()
        return cast(_T, self._static[key])

    def _union(self, key: str, n: int, part: Callable[[int, int], NDArray[np.object_]]
               ) -> shapely.Geometry:
        """union_all of the n parts `part(0, n)`. A group of more than `_UNION_SINGLE` objects
        is united in pieces so that `Obstacles.cancelled` is polled every few ms (raises
        BuildCancelled): parts are made and united `_UNION_CHUNK` at a time, then those unions
        `_UNION_FAN` at a time, level by level, until one is left. The levels done are kept in
        `static`, so the next query on the map goes on from there."""
        if n <= _UNION_SINGLE:
            parts = part(0, n)
            return shapely.union_all(parts) if n > 1 else parts[0]
        st = cast(dict[str, Any], self._static.setdefault(key + "_chunks",
                                                         {"pos": 0, "levels": [[]]}))
        levels = cast(list[list[shapely.Geometry]], st["levels"])
        cancelled = self._obs.cancelled
        builds = self._obs.builds
        # each union runs on the map's worker (`Builds`: the upper levels unite big pieces, up
        # to ~80 ms at 2000 objects) and records itself in `st`, so a union a cancelled query
        # left running still counts
        while st["pos"] < n:
            if cancelled():
                raise BuildCancelled
            lo = int(st["pos"])
            hi = min(n, lo + _UNION_CHUNK)

            def first(lo: int = lo, hi: int = hi) -> None:
                levels[0].append(shapely.union_all(part(lo, hi)))
                st["pos"] = hi

            builds.run((self.gid, key, 0, lo), first, cancelled)
        k = 0
        while len(levels[k]) > 1:
            if k + 1 == len(levels):
                levels.append([])
            cur, nxt = levels[k], levels[k + 1]
            while len(nxt) < -(-len(cur) // _UNION_FAN):
                if cancelled():
                    raise BuildCancelled
                i = len(nxt) * _UNION_FAN

                def up(cur: list[shapely.Geometry] = cur, nxt: list[shapely.Geometry] = nxt,
                       i: int = i) -> None:
                    nxt.append(shapely.union_all(np.asarray(cur[i:i + _UNION_FAN],
                                                            dtype=object)))

                builds.run((self.gid, key, k + 1, i), up, cancelled)
            k += 1
        del self._static[key + "_chunks"]
        return levels[k][0]

    @property
    def b(self) -> shapely.Geometry:
        """Union of the objects' d_safe buffers."""
        def make() -> shapely.Geometry:
            return self._union("b", len(self.objects),
                               lambda lo, hi: self._obs.b_of(self.objects[lo:hi]))
        return self._get("b", make)

    @property
    def b_boundary(self) -> shapely.Geometry:
        """∂b (kept with b: V′ ports are the V′ points on it)."""
        return self._get("b_boundary", lambda: self.b.boundary)

    @property
    def k(self) -> shapely.Geometry:
        """Union of the K buffers (Voronoi sites)."""
        obs = self._obs
        return self._get("k", lambda: self._union("k", len(self.objects), lambda lo, hi: grow(
            obs.polys[self.objects[lo:hi]], obs.dk, obs.params.buffer_quad_segs)))

    @cached_property
    def k_relieved(self) -> shapely.Geometry:
        """K minus the exact-safe discs at n_s / n_g (`Obstacles.k_relief`)."""
        relief = self._obs.k_relief_geom
        if relief is not None and self.k.intersects(relief):
            return self.k.difference(relief)
        return self.k

    @cached_property
    def k_check(self) -> shapely.Geometry:
        """K (relieved) shrunk by _TOUCH_EPS_M: for V′ edges, which live in b."""
        q = self._obs.params.buffer_quad_segs
        if self.k_relieved is self.k:
            return self._get("k_shrunk", lambda: self.k.buffer(-_TOUCH_EPS_M, quad_segs=q))
        return self.k_relieved.buffer(-_TOUCH_EPS_M, quad_segs=q)

    @property
    def b_shrunk(self) -> shapely.Geometry:
        """b shrunk by _TOUCH_EPS_M (B′ when b misses SG, see `Obstacles._build_group`)."""
        q = self._obs.params.buffer_quad_segs
        return self._get("b_shrunk", lambda: self.b.buffer(-_TOUCH_EPS_M, quad_segs=q))

    @property
    def rings(self) -> list[Ring]:
        """The oriented boundary rings of b (material on the left)."""
        return self._get("rings", lambda: boundary_rings(self.b))


def boundary_rings(geom: shapely.Geometry) -> list[Ring]:
    """Every ring (exterior, then holes) of every polygon of `geom`, oriented with the material
    on the left and without the closing point, with convexity and tangent headings (see
    `make_ring`); rings of fewer than 3 points are dropped. Vectorised over all rings."""
    parts = shapely.get_parts(geom)
    parts = parts[(shapely.get_type_id(parts) == 3) & ~shapely.is_empty(parts)]
    if not len(parts):
        return []
    rings = shapely.get_rings(shapely.orient_polygons(parts, exterior_cw=False))
    coords, owner = shapely.get_coordinates(rings, return_index=True)
    cnt = np.bincount(owner, minlength=len(rings))
    keep = np.ones(len(coords), dtype=bool)
    keep[np.cumsum(cnt) - 1] = False                 # the closing point of every ring
    xy, owner = coords[keep], owner[keep]
    n = cnt - 1
    # previous / next vertex within the ring (np.roll by ±1 on each ring)
    head = np.r_[0, np.cumsum(n)[:-1]]
    pos = np.arange(len(xy)) - head[owner]
    size = n[owner]
    prev = xy[head[owner] + (pos - 1) % size]
    nxt = xy[head[owner] + (pos + 1) % size]
    convex, heading = _ring_geometry(xy, prev, nxt)
    return [Ring(xy=xy[s:s + k], convex=convex[s:s + k], heading_rad=heading[s:s + k])
            for s, k in zip(head.tolist(), n.tolist(), strict=True) if k >= 3]


def _ring_geometry(xy: NDArray[np.float64], prev: NDArray[np.float64], nxt: NDArray[np.float64]
                   ) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    e_in = xy - prev
    e_out = nxt - xy
    cross = e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0]
    n_in = e_in / np.maximum(np.linalg.norm(e_in, axis=1), 1e-12)[:, None]
    n_out = e_out / np.maximum(np.linalg.norm(e_out, axis=1), 1e-12)[:, None]
    t = n_in + n_out
    return cross > 1e-12, np.arctan2(t[:, 1], t[:, 0])


def make_ring(xy: NDArray[np.float64]) -> Ring:
    """Convexity and tangent headings of an oriented ring (material on the left)."""
    convex, heading = _ring_geometry(xy, np.roll(xy, 1, axis=0), np.roll(xy, -1, axis=0))
    return Ring(xy=xy, convex=convex, heading_rad=heading)


_BOUND_SLACK_M = 1e-3    # slack (m) on the buffer containment bounds used by group_labels


def group_labels(polys: NDArray[np.object_], aabb: NDArray[np.object_],
                 aabb_tree: shapely.STRtree, *, db: float, channel_m: float, quad_segs: int,
                 b_of: Callable[[NDArray[np.int64]], NDArray[np.object_]]
                 ) -> NDArray[np.int64]:
    """Groups of the channel rule (module docstring): i and j are joined when their buffer
    POLYGONS b_i = buffer(o_i, db) come within `channel_m` (GEOS prepared distance-within,
    either way round: the predicate of an STRtree `dwithin` query over the b's). Returns per
    object the smallest object index of its connected component.

    Same partition as buffering every object and running that query, but most pairs are
    decided from the objects themselves. The bounds (s = `_BOUND_SLACK_M`):
    - every b_i ⊂ buffer(hull(o_i), db + s): GEOS only fills shallow concavities of its input
      before offsetting, and arc vertices lie on the circle of radius db. So the AABBs (grown
      by db) of a joined pair come within `channel_m` (+ 2s): candidate pairs come from the
      AABB tree; and with R_i the radius of a disc about c_i holding o_i,
      d(b_i, b_j) ≥ |c_i c_j| − R_i − R_j − 2·(db + s): farther than `channel_m`, never joined;
    - for a convex polygon, b_i ⊃ buffer(o_i, r_in,i), r_in,i = db·cos(w_i / 2) − s with w_i
      the widest chord angle at its corners (`_discs`: under 1.5 quanta π/(2·quad_segs)). With
      ρ_i the radius of a disc about c_i inside o_i, d(b_i, b_j) ≤ max(0, d(o_i, o_j) − r_in,i −
      r_in,j) ≤ |c_i c_j| − ρ_i − ρ_j − r_in,i − r_in,j: within `channel_m`, joined;
    - two convex polygons that the discs leave open get their exact distance d(o_i, o_j)
      against the same two thresholds; a pair still between them (for 16-gons at the
      defaults a band ~0.2 m wide) or with a non-convex object gets the buffer test itself,
      buffering only those objects.
    The buffer bounds are checked over a catalogue of shapes in
    tests/test_planner_geometry_groups.py.
    """
    n = len(polys)
    empty = shapely.is_empty(polys)
    reach_out = 2.0 * (db + _BOUND_SLACK_M) + channel_m
    # candidates: AABBs (grown by db) closer than channel_m (+ slack)
    grow = channel_m + 2.0 * _BOUND_SLACK_M
    bb = shapely.bounds(aabb)
    near = aabb_tree.query(shapely.box(bb[:, 0] - grow, bb[:, 1] - grow,
                                       bb[:, 2] + grow, bb[:, 3] + grow))
    i, j = near[:, near[0] < near[1]]
    keep = ~(empty[i] | empty[j])
    i, j = i[keep], j[keep]
    if len(i):
        need = np.unique(np.concatenate([i, j]))
        cen, r_out, r_inner, chord = (np.empty((n, 2)), np.empty(n), np.empty(n), np.empty(n))
        cen[need], r_out[need], r_inner[need], chord[need] = _discs(polys[need], quad_segs)
        # inner buffer radius of each convex polygon (nan otherwise: never "surely joined")
        r_in = np.where(np.isfinite(r_inner), db * np.cos(np.minimum(chord, math.pi) / 2.0)
                        - _BOUND_SLACK_M, np.nan)
        dc = np.hypot(cen[i, 0] - cen[j, 0], cen[i, 1] - cen[j, 1])
        keep = dc - r_out[i] - r_out[j] <= reach_out
        i, j, dc = i[keep], j[keep], dc[keep]
        reach_in = r_in[i] + r_in[j] + channel_m                  # nan unless both convex
        join = dc - r_inner[i] - r_inner[j] <= reach_in
        test = ~join
        ex = np.flatnonzero(test & np.isfinite(reach_in))
        if len(ex):
            d = shapely.distance(polys[i[ex]], polys[j[ex]])
            join[ex] = d <= reach_in[ex]
            test[ex] = (d > reach_in[ex]) & (d <= reach_out)
        bt = np.flatnonzero(test)
        if len(bt):
            bi, bj = b_of(i[bt]), b_of(j[bt])
            shapely.prepare(bi)
            shapely.prepare(bj)
            join[bt] = (shapely.dwithin(bi, bj, channel_m)
                        | shapely.dwithin(bj, bi, channel_m))
        i, j = i[join], j[join]
    return _min_label_components(n, i, j)


def _discs(polys: NDArray[np.object_], quad_segs: int
           ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64],
                      NDArray[np.float64]]:
    """Per geometry: centre c (mean of its vertices), radius of the disc about c that holds
    it, and for convex polygons without holes the radius of the disc about c inside it (min
    distance to the edge lines; −inf for every other geometry) and an upper bound on the angle
    (rad) that one GEOS buffer chord spans at its corners (round joins, `quad_segs`). GEOS
    gives a corner turning by θ max(1, round(θ / quantum)) chords, quantum = π/(2·quad_segs):
    a corner with θ < 1.5 quanta gets one chord of θ, any other one chords of < 1.25 quanta.
    Vectorised: polygons in blocks of equal vertex count, any other geometry over its flat
    vertex list."""
    n = len(polys)
    xy = shapely.get_coordinates(polys)
    cnt = shapely.get_num_coordinates(polys)
    head = np.cumsum(cnt) - cnt
    xs, ys = xy[:, 0].copy(), xy[:, 1].copy()
    cen = np.zeros((n, 2))
    r_out = np.zeros(n)
    r_inner = np.full(n, -np.inf)
    chord = np.full(n, np.inf)
    quantum = math.pi / (2.0 * quad_segs)
    cos_one = math.cos(1.5 * quantum + 1e-6)         # corners turning less: a single chord
    simple = ((shapely.get_type_id(polys) == 3) & (shapely.get_num_interior_rings(polys) == 0)
              & (cnt >= 4))
    for k in np.unique(cnt[simple]):
        rows = np.flatnonzero(simple & (cnt == k))
        m = k - 1                                   # vertices per ring (k repeats the first)
        # the ring and its second vertex once more (columns 0..m+1): edge e_i and the next
        # edge e_{i+1} are plain slices for every vertex i + 1
        at = head[rows][:, None] + np.r_[0:k, 1]
        x, y = xs[at], ys[at]
        c = np.stack([x[:, :m].sum(axis=1), y[:, :m].sum(axis=1)], axis=1) / m
        x -= c[:, 0, None]
        y -= c[:, 1, None]
        ex, ey = x[:, 1:] - x[:, :-1], y[:, 1:] - y[:, :-1]       # (rows, m + 1), e_m = e_0
        e0x, e0y, e1x, e1y = ex[:, :-1], ey[:, :-1], ex[:, 1:], ey[:, 1:]
        cross = e0x * e1y - e0y * e1x
        # convex: every corner turns the same way (strictly: a collinear or repeated vertex or
        # a reversal makes the polygon "not convex" here, which only costs an exact test), and
        # the edge direction passes angle 0 once (the ring winds once; with monotone turns the
        # passes up equal the passes down)
        left = (cross > 0).all(axis=1)
        right = (cross < 0).all(axis=1)
        low = (ey < 0) | ((ey == 0) & (ex < 0))
        convex = (left | right) & ((low[:, :-1] & ~low[:, 1:]).sum(axis=1) == 1)
        l0 = np.sqrt(e0x * e0x + e0y * e0y)
        l1 = np.concatenate([l0[:, 1:], l0[:, :1]], axis=1)
        xm, ym = x[:, :m], y[:, :m]
        # distance of c to each edge line (c − vertex = −(x, y)), positive inside
        sign = np.where(left, 1.0, -1.0)[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            rho = (sign * (xm * e0y - ym * e0x) / l0).min(axis=1)
            cos_t = (e0x * e1x + e0y * e1y) / (l0 * l1)
        one = cos_t > cos_one
        widest = np.arccos(np.clip(np.where(one, cos_t, 1.0).min(axis=1), -1.0, 1.0))
        widest = np.where(one.all(axis=1), widest, np.maximum(widest, 1.25 * quantum)) + 1e-6
        cen[rows] = c
        r_out[rows] = np.sqrt((xm * xm + ym * ym).max(axis=1))
        ok = convex & (rho > 0) & np.isfinite(rho)
        r_inner[rows[ok]] = rho[ok]
        chord[rows[ok]] = widest[ok]
    rest = ~simple & (cnt > 0)
    if rest.any():
        owner = np.repeat(np.arange(n), cnt)
        sel = rest[owner]
        o, v = owner[sel], xy[sel]
        k = np.maximum(cnt, 1)
        cen[rest] = (np.stack([np.bincount(o, v[:, 0], n), np.bincount(o, v[:, 1], n)], axis=1)
                     / k[:, None])[rest]
        np.maximum.at(r_out, o, np.hypot(v[:, 0] - cen[o, 0], v[:, 1] - cen[o, 1]))
    return cen, r_out, r_inner, chord


def _min_label_components(n: int, i: NDArray[np.int64], j: NDArray[np.int64]
                          ) -> NDArray[np.int64]:
    """Connected components of the graph with edges i–j: per node the smallest node index of
    its component (min-label propagation with pointer jumping; converges in a few rounds)."""
    lab = np.arange(n)
    if not len(i):
        return lab
    while True:
        m = np.minimum(lab[i], lab[j])
        new = lab.copy()
        np.minimum.at(new, i, m)
        np.minimum.at(new, j, m)
        new = new[new]
        if np.array_equal(new, lab):
            return lab
        lab = new


class Obstacles:
    """The obstacle set with its groups; builds group geometry lazily (refinement)."""

    def __init__(self, obstacles: Sequence[shapely.Geometry], params: PlannerParams,
                 start: Pose2D, goal: Pose2D, *, base: Obstacles | None = None,
                 builds: Builds | None = None):
        """`base`: an Obstacles on the same obstacles and params whose query-independent parts
        (buffers, groups, AABBs, trees, group geometry that does not depend on SG) are reused
        (several queries on one map). `builds`: the map's worker for long builds (`Builds`;
        taken from `base` when given)."""
        self.params = params
        # polled while large groups are built (Group._union); the query sets it
        self.cancelled: Callable[[], bool] = _never
        q = params.buffer_quad_segs
        self.dk = buffer_distance(params.d_min_m, q)
        self.db = buffer_distance(params.d_safe_m, q)
        self.channel_m = channel_width_m(params)
        # K ⊂ b for every group: a K buffer lies within ~1.01·dk of its object (GEOS fills
        # shallow concavities of the input), a b buffer holds the object's offset by
        # db·cos(3π/(8q)) (widest GEOS chord, see group_labels); with a wide margin
        self._k_in_b = 1.05 * self.dk + 0.01 < self.db * math.cos(3.0 * math.pi / (8.0 * q))
        self.start = start
        self.goal = goal
        if base is not None:
            for name in ("polys", "n", "tree", "_b_each", "group_of", "n_groups", "aabb",
                         "aabb_tree", "members", "vprime_cache", "_group_static", "builds"):
                setattr(self, name, getattr(base, name))
        else:
            self.builds = builds if builds is not None else Builds()
            self.polys = np.asarray(list(obstacles), dtype=object)
            self.n = len(self.polys)
            self.tree = shapely.STRtree(self.polys) if self.n else None
            self.vprime_cache: dict[int, Any] = {}  # group id -> V′ pieces clipped to b (voronoi.py)
            self._group_static: dict[int, dict[str, object]] = {}    # see Group
            self._static(q)
        self._query_parts(params, start, goal)

    def _static(self, q: int) -> None:
        # b_each[i] = buffer(o_i, db), built on demand (`b_of`): only the objects whose group
        # is refined, or whose grouping the cheap bounds of `group_labels` cannot decide
        self._b_each = np.full(self.n, None, dtype=object)
        if self.n:
            bounds = shapely.bounds(self.polys)
            self.aabb = shapely.box(bounds[:, 0] - self.db, bounds[:, 1] - self.db,
                                    bounds[:, 2] + self.db, bounds[:, 3] + self.db)
            self.aabb_tree: shapely.STRtree | None = shapely.STRtree(self.aabb)
            first = group_labels(self.polys, self.aabb, self.aabb_tree, db=self.db,
                                 channel_m=self.channel_m, quad_segs=q, b_of=self.b_of)
            # canonical group ids: ordered by the smallest object index of each group
            _, labels = np.unique(first, return_inverse=True)
            self.group_of = labels.astype(np.int64)
            self.n_groups = int(labels.max()) + 1
        else:
            self.group_of = np.empty(0, dtype=np.int64)
            self.n_groups = 0
            self.aabb = np.empty(0, dtype=object)
            self.aabb_tree = None
        order = np.argsort(self.group_of, kind="stable")
        cuts = np.searchsorted(self.group_of[order], np.arange(self.n_groups + 1))
        self.members = [order[cuts[g]:cuts[g + 1]] for g in range(self.n_groups)]

    def b_of(self, idx: NDArray[np.int64]) -> NDArray[np.object_]:
        """buffer(o_i, db) for the objects `idx` (built once, shared with `base` users)."""
        idx = np.asarray(idx, dtype=np.int64)
        have = self._b_each[idx]
        miss = np.flatnonzero(shapely.is_missing(have))
        if len(miss):
            todo = np.unique(idx[miss])
            self._b_each[todo] = grow(self.polys[todo], self.db, self.params.buffer_quad_segs)
            have = self._b_each[idx]
        return have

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
        # exact distances of every object to n_s and n_g (also for clearance / lower_bounds)
        self._dist_to: dict[tuple[float, float], NDArray[np.float64]] = {}
        if self.n:
            for p in (start, goal):
                d = float(self.distances(p.x, p.y).min())
                rad = d - params.d_min_m - 2 * _TOUCH_EPS_M
                if rad > 0:
                    self.k_relief.append(shapely.Point(p.x, p.y).buffer(rad, quad_segs=16))
        self.k_relief_geom = shapely.union_all(self.k_relief) if self.k_relief else None

    # -- distances -------------------------------------------------------------------------
    def distances(self, x: float, y: float) -> NDArray[np.float64]:
        """Exact distance (m) of every object to the point (shapely.distance); kept for n_s and
        n_g, so the array may be shared: do not modify it."""
        key = (float(x), float(y))
        d = self._dist_to.get(key)
        if d is None:
            d = shapely.distance(self.polys, shapely.Point(x, y))
            if key in ((self.start.x, self.start.y), (self.goal.x, self.goal.y)):
                self._dist_to[key] = d
        return d

    def clearance(self, x: float, y: float) -> float:
        """Exact distance (m) from a point to the nearest obstacle (inf without obstacles)."""
        if not self.n:
            return math.inf
        return float(self.distances(x, y).min())

    def lower_bounds(self, start: Pose2D, goal: Pose2D) -> NDArray[np.float64]:
        """Admissible per-object bound dist(n_s, b_o) + dist(b_o, n_g) ≤ cost of any path that
        touches the object's buffer (b ⊂ buffer(o, db))."""
        ds = self.distances(start.x, start.y)
        dg = self.distances(goal.x, goal.y)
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
        """b and B′ of group g. B′ = ((b − SG) ∪ K_relieved) shrunk by ε; when b misses SG
        and K ⊂ b (`_k_in_b`), that is b shrunk by ε, and K is not needed."""
        grp = Group(self, g, self.members[g], self._group_static.setdefault(g, {}))
        b = grp.b
        if self._k_in_b and not b.intersects(self.sg):
            grp.b_prime = grp.b_shrunk
        else:
            b_minus = b.difference(self.sg) if b.intersects(self.sg) else b
            grp.b_prime = shapely.union_all([b_minus, grp.k_relieved]).buffer(
                -_TOUCH_EPS_M, quad_segs=self.params.buffer_quad_segs)
        return grp


class BoundsTest:
    """xy (n, 2) → inside the operating area (xmin, ymin, xmax, ymax), 1e-9 m slack; all True
    without bounds."""

    def __init__(self, bounds: tuple[float, float, float, float] | None) -> None:
        self.bounds = bounds
        if bounds is not None:
            tol = 1e-9
            x0, y0, x1, y1 = bounds
            self._lo = np.array([x0 - tol, y0 - tol])
            self._hi = np.array([x1 + tol, y1 + tol])

    def __call__(self, xy: NDArray[np.float64]) -> NDArray[np.bool_]:
        if self.bounds is None:
            return np.ones(len(xy), dtype=bool)
        return np.asarray(((xy >= self._lo) & (xy <= self._hi)).all(axis=1))


# `CollisionChecker`: with every group refined and at most this many groups (the RobotX field
# after its first leg), lines and points are tested against each B′ by its compiled edge index
# (planner/clearance.py; candidate (line, group) pairs from a numpy box test); otherwise pieces
# and points go through an STRtree of the B′ polygons to GEOS's prepared predicates
_INDEX_GROUPS = 32


class CollisionChecker:
    """Edge validity against B′ with lazy AABB → polygon refinement (Alg. 3, CD).

    Once every group is refined and there are few (`_INDEX_GROUPS`), lines and points go to
    each B′'s compiled edge index (planner/clearance.py) instead of the trees below.

    `refine_all=True` (batch) refines every group up front; the accepted edge sets are identical
    either way, because an edge is only accepted when it misses every refined B′ polygon and
    every unrefined AABB (which contains its group's polygon).

    An STRtree over the refined B′ polygons gives the candidate (piece, group) pairs for the
    refined groups, which are tested exactly against the prepared polygons; the pieces of the
    lines still free then go to the AABB tree, whose hits on unrefined groups (tested exactly:
    GEOS's rectangle fast path) are the groups to refine, and those pairs are tested against
    their B′. A piece that meets B′_g meets an AABB of g's objects (b_o and K_o lie inside
    bounds(o) ± db, and B′ is shrunk by _TOUCH_EPS_M), so no other pair can collide.
    """

    def __init__(self, obstacles: Obstacles, *, refine_all: bool,
                 bounds: tuple[float, float, float, float] | None):
        self.obs = obstacles
        self.bounds = bounds
        self.in_bounds = BoundsTest(bounds)
        self._aabb_tree = obstacles.aabb_tree
        self.piece_m = max(10.0, 5.0 * obstacles.db)   # measured best of 10 / 25 / 50 m
        self._refined = np.zeros(obstacles.n_groups, dtype=bool)
        self._b_prime = np.full(obstacles.n_groups, None, dtype=object)   # prepared B′
        self._poly_tree: tuple[shapely.STRtree, NDArray[np.int64]] | None = None
        self._poly_boxes: NDArray[np.float64] | None = None
        self._b_index: dict[int, EdgeIndex] = {}      # compiled edge index of a refined B′
        self.refinements = 0
        if refine_all:
            self.refine(list(range(obstacles.n_groups)))

    def refine(self, gids: Sequence[int] | NDArray[np.int64]) -> None:
        """Replace the AABBs of these groups by their B′ polygons."""
        new = sorted({int(g) for g in gids if not self._refined[int(g)]})
        if not new:
            return
        for i, g in enumerate(new):
            if i and self.obs.cancelled():
                # (a query out of time, issue 13 part 4: a bitangent batch can meet dozens of
                # unrefined groups; `run` returns the interrupted result)
                raise BuildCancelled
            bp = self.obs.group(g).b_prime
            shapely.prepare(bp)
            self._b_prime[g] = bp
        self._refined[new] = True
        self._poly_tree = None
        self.refinements += len(new)

    def free_polylines(self, points_xy: NDArray[np.float64], offsets: NDArray[np.int64]
                       ) -> NDArray[np.bool_]:
        """True for every polyline (points[offsets[i]:offsets[i+1]]) that misses the true B′
        of every group. Lines are cut into pieces ≤ `piece_m` so that STRtree envelopes stay
        tight (long bitangents would otherwise meet hundreds of candidate boxes).

        Pieces are tested against the refined groups first; the unrefined groups met by lines
        still free are then refined (only those: the refinements of re-querying after each
        step) and their pairs tested."""
        n_lines = len(offsets) - 1
        ok = np.ones(n_lines, dtype=bool)
        if self._aabb_tree is None:
            return ok
        if self.indexed():
            return self.free_indexed(points_xy, offsets, ok)
        pieces, owner = split_pieces(points_xy, offsets, self.piece_m)
        if not len(pieces):
            return ok
        tree, gids = self._refined_tree()
        c = tree.query(pieces)
        if c.shape[1]:
            hit = shapely.intersects(self._b_prime[gids[c[1]]], pieces[c[0]])
            ok[owner[c[0][hit]]] = False
        sel = np.flatnonzero(ok[owner])
        if not len(sel):
            return ok
        pair = self._unrefined_pairs(pieces[sel])
        if pair is not None:
            piece, gid = pair
            self.refine(np.unique(gid))
            hit = shapely.intersects(self._b_prime[gid], pieces[sel][piece])
            ok[owner[sel][piece[hit]]] = False
        return ok

    def _unrefined_pairs(self, pieces: NDArray[np.object_]
                         ) -> tuple[NDArray[np.int64], NDArray[np.int64]] | None:
        """(piece, group) pairs of the pieces that meet an AABB of an unrefined group (the
        exact box test: GEOS takes its rectangle fast path, cheaper than the tree's predicate,
        which prepares every piece), de-duplicated; None if there are none."""
        group_of = self.obs.group_of
        assert self._aabb_tree is not None            # (free_polylines returns before)
        c = self._aabb_tree.query(pieces)
        c = c[:, ~self._refined[group_of[c[1]]]]
        c = c[:, shapely.intersects(self.obs.aabb[c[1]], pieces[c[0]])]
        if not c.shape[1]:
            return None
        n_groups = self.obs.n_groups
        pair = np.unique(c[0] * n_groups + group_of[c[1]])
        return pair // n_groups, pair % n_groups

    def indexed(self) -> bool:
        """Lines and points go to the B′ edge indices (`free_indexed`; else: pieces, trees and
        GEOS) once every group is refined and there are at most `_INDEX_GROUPS` (measured: on
        a map still being refined, the per-group indices and the AABB stage cost more than
        they save)."""
        return (self._aabb_tree is not None and self.obs.n_groups <= _INDEX_GROUPS
                and bool(self._refined.all()))

    def _index(self, g: int) -> EdgeIndex:
        idx = self._b_index.get(g)
        if idx is None:
            idx = self._b_index[g] = EdgeIndex(np.array([self._b_prime[g]], dtype=object), 0.0)
        return idx

    def free_indexed(self, points_xy: NDArray[np.float64], offsets: NDArray[np.int64],
                     ok: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """free_polylines with every group refined and few groups (`indexed`), for the lines
        still `ok` (ok &= free): every line whole against each B′ whose box its box meets, by
        the compiled edge index (no pieces, no tree). The same segments as the GEOS path;
        only a line within rounding error of touching B′ could get another answer."""
        counts = np.diff(offsets)
        seg = counts >= 2                            # a single point has no segment to check
        if not seg.any():
            return ok
        x, y = points_xy[:, 0], points_xy[:, 1]
        first = np.minimum(offsets[:-1], max(len(points_xy) - 1, 0))
        lo_x, hi_x = np.minimum.reduceat(x, first), np.maximum.reduceat(x, first)
        lo_y, hi_y = np.minimum.reduceat(y, first), np.maximum.reduceat(y, first)
        hit = np.zeros(len(ok), dtype=bool)
        _, gids = self._refined_tree()
        for g, (x0, y0, x1, y1) in zip(gids.tolist(), self._refined_boxes().tolist(),
                                       strict=True):
            near = ok & seg & ~hit & (hi_x >= x0) & (lo_x <= x1) & (hi_y >= y0) & (lo_y <= y1)
            if near.any():
                self._index(g).hits(points_xy, offsets, near, hit)
        ok &= ~hit
        return ok

    def inside(self, xy: NDArray[np.float64]) -> NDArray[np.bool_]:
        """True for every point in the interior of the B′ of a REFINED group (unrefined groups
        are not looked at): a polyline with such a vertex meets B′, so `free_polylines` would
        reject it — a cheap exact early reject (issue 13: most candidate curves are invalid)."""
        out = np.zeros(len(xy), dtype=bool)
        if not len(xy) or not self._refined.any():
            return out
        tree, gids = self._refined_tree()
        if self.indexed():
            # by each B′'s compiled edge index, for the points in its box (the RobotX field:
            # one group); a point on ∂B′ may fall either way
            box = self._refined_boxes()
            x, y = xy[:, 0], xy[:, 1]
            for g, (x0, y0, x1, y1) in zip(gids.tolist(), box.tolist(), strict=True):
                near = np.flatnonzero((x >= x0) & (x <= x1) & (y >= y0) & (y <= y1) & ~out)
                if len(near):
                    sub = np.zeros(len(near), dtype=bool)
                    self._index(g).inside(xy[near], sub)
                    out[near[sub]] = True
            return out
        pt, gi = tree.query(shapely.points(xy))
        if len(pt):
            hit = shapely.contains_xy(self._b_prime[gids[gi]], xy[pt, 0], xy[pt, 1])
            out[pt[hit]] = True
        return out

    def _refined_boxes(self) -> NDArray[np.float64]:
        """(G, 4) bounds of the refined B′ polygons, in `_refined_tree` order."""
        _, gids = self._refined_tree()
        if self._poly_boxes is None or len(self._poly_boxes) != len(gids):
            self._poly_boxes = shapely.bounds(self._b_prime[gids])
        return self._poly_boxes

    def _refined_tree(self) -> tuple[shapely.STRtree, NDArray[np.int64]]:
        if self._poly_tree is None:
            gids = np.flatnonzero(self._refined)
            self._poly_tree = (shapely.STRtree(self._b_prime[gids]), gids)
            self._poly_boxes = None
        return self._poly_tree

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
    offsets = np.asarray(offsets, dtype=np.int64)
    n_pts = len(points_xy)
    # segments: consecutive points of one polyline (drop the pairs across a line boundary)
    cut = offsets[1:-1] - 1
    cut = cut[(cut >= 0) & (cut < n_pts - 1)]
    if len(cut):
        same = np.ones(max(n_pts - 1, 0), dtype=bool)
        same[cut] = False
        a = points_xy[:-1][same]
        b = points_xy[1:][same]
    else:
        a = points_xy[:-1]
        b = points_xy[1:]
    if not len(a):
        return np.empty(0, dtype=object), np.empty(0, dtype=np.int64)
    own = np.repeat(np.arange(len(offsets) - 1), np.maximum(np.diff(offsets) - 1, 0))
    d = b - a
    length = np.hypot(d[:, 0], d[:, 1])
    k = np.ceil(length / piece_m)
    long = np.flatnonzero(k > 1)
    if len(long):
        k = np.maximum(1, k).astype(np.int64)
        rep = np.repeat(np.arange(len(a)), k)
        first = np.cumsum(k) - k
        j = np.arange(len(rep)) - first[rep]
        kr = k[rep]
        t0 = (j / kr)[:, None]
        t1 = ((j + 1) / kr)[:, None]
        d = d[rep]
        a0 = a[rep]
        a, b, own = a0 + d * t0, a0 + d * t1, own[rep]
        length = length[rep] / kr
    # arc position of each segment start within its polyline -> piece index
    cum = np.cumsum(length)
    start = cum - length
    line_start = np.empty(len(own), dtype=bool)
    line_start[0] = True
    np.not_equal(own[1:], own[:-1], out=line_start[1:])
    base = np.maximum.accumulate(np.where(line_start, start, 0.0))
    kk = np.floor((start - base) / piece_m)
    new_piece = line_start.copy()
    new_piece[1:] |= kk[1:] != kk[:-1]
    last = np.empty_like(new_piece)
    last[:-1] = new_piece[1:]
    last[-1] = True
    # coordinates: every segment's start point, and the end point of a piece's last segment
    cnt = 1 + last
    row = np.repeat(np.arange(len(a)), cnt)
    coords = a[row]
    coords[np.cumsum(cnt)[last] - 1] = b[last]
    pid = np.cumsum(new_piece) - 1
    pieces = shapely.linestrings(coords, indices=pid[row])
    return pieces, own[new_piece]


def _turn_table() -> NDArray[np.int8]:
    from planner.dubins import WORDS

    return np.array([[{"L": 1, "S": 0, "R": -1}[c] for c in w] for w in WORDS], dtype=np.int8)


_TURNS = _turn_table()


class DubinsLayout:
    """The sample layout of Dubins paths for collision checks (`dubins_polylines`): arcs
    sampled every ≤ step_m, straight pieces by their end point only; zero-length segments have
    no samples. Sample k (0-based) of segment j lies at the fraction (k + 1) / cnt[j] of it.
    `xy` computes any subset of the samples with one formula, so a probe of a few samples
    (`probe`) gives bit for bit the vertices the full polylines have there."""

    def __init__(self, starts: NDArray[np.float64], words: NDArray[np.int8],
                 segments_m: NDArray[np.float64], *, turn_radius_m: float, step_m: float):
        st = np.asarray(starts, dtype=np.float64).reshape(-1, 3)
        n = len(st)
        turns = _TURNS[np.asarray(words, dtype=np.int64)]            # (n, 3)
        seg = np.ascontiguousarray(segments_m, dtype=np.float64).reshape(-1, 3)
        r = float(turn_radius_m)
        # samples per segment (arcs ceil(L/step), straights 1 (its end point), zero-length 0),
        # segment start poses (closed-form straight / arc advance) and their heading's sin /
        # cos (each segment's are the previous one's end values): planner/_kernels.py
        cnt = np.empty((n, 3), dtype=np.int64)
        s0 = np.empty((3 * n, 3))
        sin0, cos0 = np.empty(3 * n), np.empty(3 * n)
        _kernels().layout_init(np.ascontiguousarray(st), np.ascontiguousarray(turns),
                             np.ascontiguousarray(seg), r, float(step_m), cnt, s0, sin0, cos0)
        self.n = n
        self.r = r
        self.starts = st
        self.cnt = cnt                                   # (n, 3)
        self.flat_cnt = cnt.reshape(-1)
        self.seg_flat = seg.reshape(-1)
        self.t_seg = turns.reshape(-1).astype(np.float64)
        self.s0 = s0
        self.sin0, self.cos0 = sin0, cos0

    def take(self, idx: NDArray[np.int64]) -> DubinsLayout:
        """The layout of paths idx only (same floats)."""
        sub = object.__new__(DubinsLayout)
        flat = (3 * np.asarray(idx, dtype=np.int64)[:, None] + np.arange(3)).reshape(-1)
        sub.n, sub.r = len(idx), self.r
        sub.starts, sub.cnt = self.starts[idx], self.cnt[idx]
        sub.flat_cnt, sub.seg_flat, sub.t_seg = (self.flat_cnt[flat], self.seg_flat[flat],
                                                 self.t_seg[flat])
        sub.s0, sub.sin0, sub.cos0 = self.s0[flat], self.sin0[flat], self.cos0[flat]
        return sub

    def xy(self, rep: NDArray[np.int64], k_in: NDArray[np.int64]
           ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Samples k_in of the flat segments rep (path i, segment j: rep = 3 i + j): x, y.
        The start heading's sin / cos once per segment, the arc terms for arc samples only."""
        out = np.empty((len(rep), 2))
        _kernels().layout_xy(np.ascontiguousarray(rep, dtype=np.int64),
                           np.ascontiguousarray(k_in, dtype=np.int64), self.flat_cnt,
                           self.seg_flat, self.t_seg, self.s0, self.sin0, self.cos0, self.r, out)
        px, py = out[:, 0], out[:, 1]
        return px, py

    def polylines(self) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """(points (T, 2), offsets (N + 1,)): path i = points[offsets[i]:offsets[i+1]], its
        start position, then its samples in segment order."""
        per_path = self.cnt.sum(axis=1) + 1
        offsets = np.concatenate([[0], np.cumsum(per_path)]).astype(np.int64)
        pts = np.empty((int(offsets[-1]), 2))
        _kernels().layout_polylines(np.ascontiguousarray(self.starts), self.flat_cnt,
                                  self.seg_flat, self.t_seg, self.s0, self.sin0, self.cos0,
                                  self.r, offsets, pts)
        return pts, offsets

    def probe(self) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """A few of the samples of every path — each segment's middle and last sample — as
        (points (P, 2), owning path (P,)): vertices of `polylines()` (same floats)."""
        seg = np.flatnonzero(self.flat_cnt > 0)
        c = self.flat_cnt[seg]
        mid = (c - 1) // 2
        two = mid < c - 1
        rep = np.concatenate([seg, seg[two]])
        k_in = np.concatenate([c - 1, mid[two]])
        px, py = self.xy(rep, k_in)
        return np.stack([px, py], axis=1), rep // 3


def dubins_polylines(starts: NDArray[np.float64], words: NDArray[np.int8],
                     segments_m: NDArray[np.float64], *, turn_radius_m: float, step_m: float
                     ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Sparse polylines of Dubins paths for collision checks: arcs sampled every ≤ step_m,
    straight pieces by their two end points only (exact). Returns (points (T, 2), offsets
    (N + 1,)); path i = points[offsets[i]:offsets[i+1]], starting at its start position.

    Same geometry as planner.dubins (closed-form arc advance), but far fewer points for the
    long, mostly straight curves of e_s / e_g / tangent edges. (`DubinsLayout`)
    """
    return DubinsLayout(starts, words, segments_m, turn_radius_m=turn_radius_m,
                        step_m=step_m).polylines()
