"""V′: the segment Voronoi diagram of a group's K boundary, restricted to inside b and outside K,
between DIFFERENT objects (paper Alg. 2 l.3–4) — the medial axis through gaps < 2·d_safe.

Sites are the edges of every ring (exterior and holes) of the group's K union (so segments only
touch at end points), rounded to a 1 mm grid (`_SCALE` = 1000) around the group's centre and
fed to pyvoronoi (Boost.Polygon). A Voronoi edge is kept when

- it is primary and finite,
- the source segments of its two cells belong to different objects (owner = the object nearest
  the segment's midpoint) — this drops the stubs between neighbouring sites of one object —
  or, within one non-convex object, the two sites face each other across a gap (θ-medial-axis
  criterion of planner/medial.py: a dock's bay gets its centreline, convex corners get nothing),
- its middle point lies outside K (edges inside K are the medial axis of K itself).

Curved (parabolic) edges — between a point site (a K vertex) and a segment site — are sampled
from their focus/directrix form with chord error ≤ 0.01 m (pyvoronoi's own DiscretizeCurvedEdge
was measured at up to 0.9 s for one group). Only edges reaching into the keep region are kept
and clipped to it: b itself, or b's convex hull when b is concave. A clipped point on ∂b is an
ENTRY point n_{B,V′}.

Bridges: where b is concave (a group whose buffers leave channels and inlets of free water
between its objects — the RobotX field), the Voronoi pieces OUTSIDE b but inside its hull are
kept only where they join two points of ∂b (dead ends off ∂b are pruned, `_prune_bridges`).
They are the medial axis through free slivers too narrow for a Dubins turn from one V′ port into
the next; the roadmap checks them against B′ like any other edge (they lie outside b). Every
point where V′ meets ∂b is a port: one neighbour → entry (in / out), more → two-way.

Start/goal relief: segments are split where they cross the boundary of the relief region SG
(geometry.relief_region, shrunk by 2 mm so the split points lie strictly inside SG); those
crossings are ports, and the pieces inside SG are subdivided to `_RELIEF_STEP_M` = 0.5 m so a
start or goal inside b (docking, lawn-mower waypoints) can join / leave V′ anywhere in SG
(`VPrime.relief_points`). Every segment is finally checked against the group's (shrunk) K.

Cost: pyvoronoi's Construct() is the floor (~2 ms for a 64-site group; over half of it is
Boost's exact multiprecision fallback for circle events of nearly collinear sites — K's buffer
arcs). Around it everything is vectorised and gives the same arrays as the per-edge formulation
it replaced (tests/test_planner_voronoi_parts.py checks each against a plain reference): the
diagram is read from pyvoronoi's cells rather than its slower per-edge reader (`_diagram`),
all parabolic edges are sampled in one pass (`_parabolas`), polylines properly inside the keep
region skip GEOS intersection (`_clip_lines`), crossings with ∂b / ∂SG are found through an
STRtree (`_split_at_edges`), and dead-end bridges are peeled from a stack (`_prune_bridges`).
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass, field
from itertools import chain
from typing import NamedTuple

import numpy as np
import pyvoronoi
import shapely
from numpy.typing import NDArray

from planner.geometry import Builds, Group
from planner.medial import opposite_sites

_SCALE = 1000.0          # pyvoronoi integer grid: 1 mm
_CURVE_MAX_DIST_M = 0.01  # chord error of discretised parabolic edges (m)
_RELIEF_STEP_M = 0.5      # V′ inside the relief region SG is subdivided this finely (m)
_MERGE_DIGITS = 6         # points closer than ~1e-6 m are merged


@dataclass(frozen=True)
class VPrime:
    """V′ of one group: points (P, 2), undirected segments (S, 2) into points, and ports.

    ports: tuple of (point index, neighbour point indices) for entry points (1 neighbour) and
    relief-circle crossings (2 neighbours).
    """

    points: NDArray[np.float64]
    segments: NDArray[np.int64]
    ports: tuple[tuple[int, tuple[int, ...]], ...]
    relief_points: NDArray[np.int64] = field(default_factory=lambda: np.empty(0, np.int64))
    bridge: NDArray[np.bool_] = field(default_factory=lambda: np.empty(0, dtype=bool))

    @property
    def empty(self) -> bool:
        return len(self.segments) == 0


EMPTY = VPrime(np.empty((0, 2)), np.empty((0, 2), dtype=np.int64), ())


def _site_segments(k: shapely.Geometry) -> NDArray[np.float64]:
    """Edges (E, 2, 2) of every ring (exterior, then holes) of every polygon of k, in order."""
    rings = _rings(k)
    if not rings:
        return np.empty((0, 2, 2))
    return np.concatenate([np.stack([c[:-1], c[1:]], axis=1) for c in rings])


_U32 = struct.Struct("<I")


def _rings(geom: shapely.Geometry) -> list[NDArray[np.float64]]:
    """Coordinates (closed) of every ring of every non-empty polygon part of geom, in order.

    A Polygon / MultiPolygon is read from its little-endian 2-D WKB (ring sizes and the raw
    doubles: no part or ring objects are made, which cost more than the rest of a call);
    anything else goes through shapely's get_parts / get_rings."""
    w = shapely.to_wkb(geom, output_dimension=2, byte_order=1)
    kind = _U32.unpack_from(w, 1)[0]
    if kind not in (3, 6):
        parts = shapely.get_parts(geom)
        parts = parts[(shapely.get_type_id(parts) == 3) & ~shapely.is_empty(parts)]
        return [shapely.get_coordinates(r) for r in shapely.get_rings(parts)]
    n_poly, pos = (1, 0) if kind == 3 else (_U32.unpack_from(w, 5)[0], 9)
    out = []
    for _ in range(n_poly):
        n_ring = _U32.unpack_from(w, pos + 5)[0]        # after byte order and type
        pos += 9
        for _ in range(n_ring):
            n = _U32.unpack_from(w, pos)[0]
            out.append(np.frombuffer(w, np.float64, 2 * n, pos + 4).reshape(-1, 2))
            pos += 4 + 16 * n
    return out


_NO_SEGMENTS = (np.empty((0, 2)), np.empty((0, 2)), np.empty(0, dtype=bool))
# groups of at least this many objects build V′ on the map's worker (~2-3 ms per object)
_WORKER_MIN_OBJECTS = 4


def build_vprime(group: Group, polys: NDArray[np.object_], relief: shapely.Geometry, *,
                 cache: dict[int, tuple[NDArray[np.float64], NDArray[np.float64],
                                        NDArray[np.bool_]]] | None = None,
                 concavity: bool = True, builds: Builds | None = None,
                 cancelled: Callable[[], bool] | None = None) -> VPrime:
    """V′ of one group (see module docstring). `polys` are the group's original objects.

    `relief` is the (slightly shrunk) start/goal relief region SG: V′ is split where it crosses
    its boundary and those crossings become ports. `cache` (keyed by group id) keeps the
    query-independent part — the Voronoi pieces clipped to b — between queries on the same
    map; the relief split and ports are per query. `concavity=False` (the paper variant,
    PlannerOptions.concavity_vprime) keeps only edges between different objects.
    """
    # a group of a few objects is built inline (its V′ takes a few ms; a worker round trip
    # costs ~50 µs), a larger one on the map's worker
    on_worker = (builds is not None and cancelled is not None
                 and len(group.objects) >= _WORKER_MIN_OBJECTS)
    if cache is not None and group.gid in cache:
        a, b, bridge = cache[group.gid]
    else:
        def make() -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
            out = _clipped_pieces(group, polys, concavity=concavity)
            if cache is not None:
                cache[group.gid] = out
            return out

        if not on_worker:
            a, b, bridge = make()
        else:
            # K and b first, here: their unions poll `cancelled` themselves and may use the
            # worker (which must not wait on itself); the diagram and the clipping on the
            # map's worker, polled (planner.geometry.Builds)
            assert builds is not None and cancelled is not None
            _ = group.k, group.b
            a, b, bridge = builds.run(("vprime", group.gid), make, cancelled)
    if not len(a):
        return EMPTY
    if not on_worker:
        return _finish(group, a, b, bridge, relief)
    assert builds is not None and cancelled is not None
    _ = group.k, group.b          # (built: the worker must not start a union)
    return builds.run(("finish", group.gid), lambda: _finish(group, a, b, bridge, relief),
                      cancelled)


def _clipped_pieces(group: Group, polys: NDArray[np.object_], *, concavity: bool = True
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Straight pieces (a[i] → b[i]) of the group's V′ clipped to b, and their bridge flags
    (query-independent)."""
    if len(group.objects) < 2 and (not concavity
                                   or group.k.area >= 0.999 * group.k.convex_hull.area):
        return _NO_SEGMENTS  # one convex object: no gap, no V′
    segs = _site_segments(group.k)
    if len(segs) < 2:
        return _NO_SEGMENTS
    origin = np.round(segs.reshape(-1, 2).mean(axis=0))
    isegs = np.round((segs - origin) * _SCALE).astype(np.int64)
    keep = np.any(isegs[:, 0] != isegs[:, 1], axis=1)
    isegs = isegs[keep]
    segs = segs[keep]
    mids = shapely.points(segs.mean(axis=1))
    owner = shapely.STRtree(polys).query_nearest(mids, all_matches=False)[1]

    dia = _diagram(isegs)
    if dia is None:
        return _NO_SEGMENTS
    vxy, start, end, cd = dia.vxy, dia.start, dia.end, dia.cells
    keep = (start >= 0) & (end >= 0) & dia.primary & (np.arange(len(start)) < dia.twin)
    # Boost can return a vertex as NaN (seen once: 1 of the 1797 vertices of a 466-site group,
    # §5.2 seed 0 at 1000 objects): its edges are left out like infinite ones
    finite = np.isfinite(vxy[:, 0]) & np.isfinite(vxy[:, 1])
    if not finite.all():
        idx = np.flatnonzero(keep)
        keep[idx] = finite[start[idx]] & finite[end[idx]]
    c1 = dia.cell
    c2 = dia.cell[dia.twin]
    same = owner[cd[c1, 0]] == owner[cd[c2, 0]]
    chk = np.flatnonzero(keep & same) if concavity else np.empty(0, dtype=np.int64)
    if len(chk):
        # A concavity of ONE object (a dock's bay) is a gap too when its two sites face each
        # other (θ-medial-axis criterion, planner/medial.py); spokes of convex corners are not.
        mxy = (vxy[start[chk]] + vxy[end[chk]]) * 0.5
        s1, s2 = cd[c1[chk]], cd[c2[chk]]
        end1 = np.where(s1[:, 1] == 1, np.where(s1[:, 2] == 1, 0, 1), -1)
        end2 = np.where(s2[:, 1] == 1, np.where(s2[:, 2] == 1, 0, 1), -1)
        gap = opposite_sites(mxy, isegs[s1[:, 0]].astype(np.float64), end1,
                             isegs[s2[:, 0]].astype(np.float64), end2)
        same[chk[gap]] = False
    keep &= ~same
    cand = np.flatnonzero(keep)
    if not len(cand):
        return _NO_SEGMENTS
    # only edges that reach into the region (an end point inside, or the chord crossing it)
    region = _bridge_region(group.b)
    shapely.prepare(region)
    a_xy = vxy[start[cand]] / _SCALE + origin
    b_xy = vxy[end[cand]] / _SCALE + origin
    inside = (shapely.contains_xy(region, a_xy[:, 0], a_xy[:, 1])
              | shapely.contains_xy(region, b_xy[:, 0], b_xy[:, 1]))
    out = np.flatnonzero(~inside)
    if len(out):
        chords = shapely.linestrings(np.stack([a_xy[out], b_xy[out]], axis=1))
        inside[out] = shapely.intersects(chords, region)
    cand = cand[inside]
    if not len(cand):
        return _NO_SEGMENTS
    # Every candidate is its chord, except the parabolic edges (a point site facing a segment
    # site), which are sampled — all at once — from their focus / directrix form.
    ends = np.stack([vxy[start[cand]], vxy[end[cand]]], axis=1)     # (n, 2, 2), integer frame
    chords_xy = ends / _SCALE + origin
    mid = chords_xy.mean(axis=1)
    p1, p2 = c1[cand], c2[cand]
    p1_point = cd[p1, 1] == 1
    pc = np.where(p1_point, p1, p2)
    sc = np.where(p1_point, p2, p1)
    curved = np.flatnonzero(~dia.linear[cand] & (cd[pc, 1] == 1) & (cd[sc, 1] == 0))
    count = np.full(len(cand), 2, dtype=np.int64)
    coords = chords_xy.reshape(-1, 2)
    if len(curved):
        ps = isegs[cd[pc[curved], 0]]
        focus = np.where((cd[pc[curved], 2] == 1)[:, None], ps[:, 0], ps[:, 1])
        n_pts, pts = _parabolas(focus.astype(np.float64),
                                isegs[cd[sc[curved], 0]].astype(np.float64),
                                ends[curved, 0], ends[curved, 1], _CURVE_MAX_DIST_M * _SCALE)
        ln = pts / _SCALE + origin
        first = np.cumsum(n_pts) - n_pts
        long = n_pts > 2
        mid[curved[long]] = ln[first[long] + n_pts[long] // 2]
        count[curved] = n_pts
        # splice the sampled points in place of the chords of the curved edges
        is_curved = np.zeros(len(cand), dtype=bool)
        is_curved[curved] = True
        coords = np.empty((int(count.sum()), 2))
        pos = np.cumsum(count) - count
        straight = np.flatnonzero(~is_curved)
        coords[pos[straight]] = chords_xy[straight, 0]
        coords[pos[straight] + 1] = chords_xy[straight, 1]
        coords[np.repeat(pos[curved] - first, n_pts) + np.arange(len(ln))] = ln
    outside = ~shapely.contains_xy(group.k, mid[:, 0], mid[:, 1])
    if not outside.any():
        return _NO_SEGMENTS
    coords = coords[np.repeat(outside, count)]
    a, b = _clip_lines(coords, count[outside], region)
    if not len(a):
        return _NO_SEGMENTS
    if region is group.b:
        return a, b, np.zeros(len(a), dtype=bool)
    a, b, _ = _split_at_edges(a, b, _ring_edges(group.b))
    mid = (a + b) / 2.0
    bridge = ~shapely.contains_xy(group.b, mid[:, 0], mid[:, 1])
    return a, b, bridge


class _Diagram(NamedTuple):
    """A segment Voronoi diagram as arrays (indices as pyvoronoi numbers them)."""

    vxy: NDArray[np.float64]      # (V, 2) vertices, integer frame
    start: NDArray[np.int64]      # (E,) start vertex of each half-edge, -1 at infinity
    end: NDArray[np.int64]        # (E,) end vertex
    twin: NDArray[np.int64]       # (E,) the opposite half-edge
    cell: NDArray[np.int64]       # (E,) the cell the half-edge bounds
    primary: NDArray[np.bool_]    # (E,) Boost's is_primary
    linear: NDArray[np.bool_]     # (E,) Boost's is_linear
    cells: NDArray[np.int64]      # (C, 3) site index, contains_point, source_category


def _diagram(isegs: NDArray[np.int64]) -> _Diagram | None:
    """Segment Voronoi diagram of the integer sites (pyvoronoi / Boost.Polygon); None when it
    has no vertex or no edge.

    Construct() itself is the floor (~2 ms for 64 sites: over half of it in Boost's exact
    multiprecision fallback for circle events of nearly collinear sites — K's buffer arcs).
    The half-edges are read from the cells (each lists its edge cycle and the start vertex of
    every edge), which is cheaper than pyvoronoi's per-edge reader: Boost stores twins as pairs
    (2k, 2k + 1), an edge ends where its twin starts, and an edge is secondary — linear, not
    primary — exactly when it separates a segment from one of its own end points (Boost's
    is_primary_edge / is_linear_edge). Should a cell's listing not give one start vertex per
    edge (pyvoronoi drops a repeated start, which only an edge infinite at both ends has), the
    per-edge reader is used."""
    pv = pyvoronoi.Pyvoronoi(1)
    add = pv.AddSegment
    for s in isegs.tolist():
        add(s)
    pv.Construct()
    n_v, n_e = pv.CountVertices(), pv.CountEdges()
    if not n_v or not n_e:
        return None
    vxy = np.fromiter(chain.from_iterable((v.X, v.Y) for v in pv.GetVertices()),
                      dtype=np.float64, count=2 * n_v).reshape(-1, 2)
    cells = pv.GetCells()
    cd = np.array([(c.site, c.contains_point, c.source_category, len(c.edges)) for c in cells],
                  dtype=np.int64).reshape(-1, 4)
    eid = np.fromiter(chain.from_iterable(c.edges for c in cells), dtype=np.int64)
    v0 = np.fromiter(chain.from_iterable(c.vertices[:-1] for c in cells), dtype=np.int64)
    seen = np.zeros(n_e, dtype=bool)
    seen[eid] = True
    if n_e % 2 or len(eid) != n_e or len(v0) != n_e or not seen.all():
        return _diagram_by_edges(pv, vxy, cd[:, :3])
    cell = np.empty(n_e, dtype=np.int64)
    cell[eid] = np.repeat(np.arange(len(cells)), cd[:, 3])
    start = np.empty(n_e, dtype=np.int64)
    start[eid] = v0
    twin = np.arange(n_e) ^ 1
    is_pt = cd[:, 1] == 1
    mixed = is_pt[cell] != is_pt[cell[twin]]
    pc = np.where(is_pt[cell], cell, cell[twin])[mixed]
    sc = np.where(is_pt[cell], cell[twin], cell)[mixed]
    p = isegs[cd[pc, 0], np.where(cd[pc, 2] == 1, 0, 1)]   # the point site: an end point
    s = isegs[cd[sc, 0]]
    secondary = np.zeros(n_e, dtype=bool)
    secondary[mixed] = np.all(p == s[:, 0], axis=1) | np.all(p == s[:, 1], axis=1)
    return _Diagram(vxy=vxy, start=start, end=start[twin], twin=twin, cell=cell,
                    primary=~secondary, linear=secondary | ~mixed, cells=cd[:, :3])


def _diagram_by_edges(pv: pyvoronoi.Pyvoronoi, vxy: NDArray[np.float64],
                      cd: NDArray[np.int64]) -> _Diagram:
    """`_diagram` through pyvoronoi's per-edge reader."""
    ed = np.array([(e.start, e.end, e.is_primary, e.twin, e.cell, e.is_linear)
                   for e in pv.GetEdges()], dtype=np.int64).reshape(-1, 6)
    return _Diagram(vxy=vxy, start=ed[:, 0], end=ed[:, 1], twin=ed[:, 3], cell=ed[:, 4],
                    primary=ed[:, 2] == 1, linear=ed[:, 5] == 1, cells=cd)


def _clip_lines(coords: NDArray[np.float64], count: NDArray[np.int64],
                region: shapely.Geometry) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Straight pieces (a → b) of the polylines (`count` points each, concatenated in `coords`)
    clipped to the (prepared) region, in polyline order, as GEOS intersection gives them. A
    simple polyline without repeated points that lies properly inside the region is its own
    clip; only the others go through GEOS (whose overlay nodes self-crossings and drops
    repeated points)."""
    line = np.repeat(np.arange(len(count)), count)
    geoms = shapely.linestrings(coords, indices=line)
    inner = shapely.contains_properly(region, geoms)
    rep = np.flatnonzero((line[1:] == line[:-1]) & np.all(coords[1:] == coords[:-1], axis=1))
    inner[line[rep]] = False
    multi = np.flatnonzero(inner & (count > 2))     # two distinct points are always simple
    inner[multi] = shapely.is_simple(geoms[multi])
    pair = np.flatnonzero((line[1:] == line[:-1]) & inner[line[:-1]])
    a_in, b_in, l_in = coords[pair], coords[pair + 1], line[pair]
    cross = np.flatnonzero(~inner)
    if not len(cross):
        return a_in, b_in
    parts, of = shapely.get_parts(shapely.intersection(geoms[cross], region), return_index=True)
    lines_only = shapely.get_type_id(parts) == 1                    # LineStrings only
    parts, of = parts[lines_only], cross[of[lines_only]]
    c, pidx = shapely.get_coordinates(parts, return_index=True)
    same = np.flatnonzero(pidx[1:] == pidx[:-1])
    a = np.concatenate([a_in, c[same]])
    b = np.concatenate([b_in, c[same + 1]])
    order = np.argsort(np.concatenate([l_in, of[pidx[same]]]), kind="stable")
    return a[order], b[order]


def _bridge_region(b: shapely.Geometry) -> shapely.Geometry:
    """Where V is kept: b itself, or — when b has several parts (a group joined across free
    channels narrower than r, geometry.channel_width_m) — b's convex hull, so the medial axis
    through the channels is kept (see `_prune_bridges`)."""
    if b.geom_type != "MultiPolygon":
        return b
    hull = b.convex_hull
    if hull.area - b.area <= 1e-6 * max(1.0, hull.area):
        return b
    return hull


def _finish(group: Group, a: NDArray[np.float64], b: NDArray[np.float64],
            bridge: NDArray[np.bool_], relief: shapely.Geometry) -> VPrime:
    edges = _ring_edges(relief) if relief is not None and not relief.is_empty \
        and relief.intersects(group.b) else np.empty((0, 2, 2))
    a, b, src = _split_at_edges(a, b, edges)
    bridge = bridge[src]
    if len(edges):
        a, b, src = _subdivide_inside(a, b, relief, _RELIEF_STEP_M)
        bridge = bridge[src]
    allp = np.concatenate([a, b])
    key = np.round(allp, _MERGE_DIGITS)
    uniq, inv = _unique_rows(key)
    sa, sb = inv[: len(a)], inv[len(a):]
    lo, hi = np.minimum(sa, sb), np.maximum(sa, sb)
    nz = lo != hi
    code, first = np.unique(lo[nz] * len(uniq) + hi[nz], return_index=True)
    seg = np.stack([code // len(uniq), code % len(uniq)], axis=1) if len(code) \
        else np.empty((0, 2), dtype=np.int64)
    bridge = bridge[nz][first]
    pts = uniq.astype(np.float64)
    # exact check against K (shrunk by the touch epsilon)
    if len(seg):
        lines_g = shapely.linestrings(np.stack([pts[seg[:, 0]], pts[seg[:, 1]]], axis=1))
        shapely.prepare(group.k_check)
        ok = ~shapely.intersects(group.k_check, lines_g)
        seg, bridge = seg[ok], bridge[ok]
    if not len(seg):
        return EMPTY
    on_b = _on_boundary(group.b, pts, np.unique(seg), group.b_boundary)
    if bridge.any():
        seg, bridge = _prune_bridges(pts, seg, bridge, on_b)
    if not len(seg):
        return EMPTY
    used = np.unique(seg)
    on_circle = _on_boundary(relief, pts, used) if len(edges) else None
    ports = _ports(pts, seg, on_b, on_circle)
    relief_pts = np.empty(0, np.int64)
    if len(edges):
        inside = shapely.intersects_xy(relief, pts[used, 0], pts[used, 1])
        relief_pts = used[inside]
    return VPrime(points=pts, segments=seg, ports=ports, relief_points=relief_pts,
                  bridge=bridge)


def _unique_rows(key: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """np.unique(key, axis=0, return_inverse=True) for (N, 2) float rows, by a lexsort (rows
    compare as numpy's structured sort does: ±0 equal). With a signed zero in the data the
    representative of {0, −0} would depend on the sort, so that case defers to np.unique."""
    if not len(key) or (np.signbit(key) & (key == 0)).any():
        uniq, inv = np.unique(key, axis=0, return_inverse=True)
        return uniq, inv.reshape(-1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    srt = key[order]
    new = np.empty(len(key), dtype=bool)
    new[0] = True
    new[1:] = np.any(srt[1:] != srt[:-1], axis=1)
    inv = np.empty(len(key), dtype=np.int64)
    inv[order] = np.cumsum(new) - 1
    return srt[new], inv


def _on_boundary(geom: shapely.Geometry, pts: NDArray[np.float64], idx: NDArray[np.int64],
                 boundary: shapely.Geometry | None = None) -> NDArray[np.bool_]:
    """distance(∂geom, pts[i]) < 1e-6 for i in idx, False elsewhere (`boundary`: ∂geom if
    known). A prepared `dwithin` screens the points; the exact distance decides the few near."""
    out = np.zeros(len(pts), dtype=bool)
    if len(idx):
        bd = geom.boundary if boundary is None else boundary
        shapely.prepare(bd)
        p = shapely.points(pts[idx])
        near = shapely.dwithin(bd, p, 2e-6)
        sel = np.flatnonzero(near)
        if len(sel):
            near[sel] = shapely.distance(bd, p[sel]) < 1e-6
        out[idx] = near
    return out


def _prune_bridges(pts: NDArray[np.float64], seg: NDArray[np.int64], bridge: NDArray[np.bool_],
                   on_b: NDArray[np.bool_]) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """Keep the V pieces OUTSIDE b (inside its hull) only where they bridge two points of ∂b:
    repeatedly drop bridge segments that end in a dead end (a point of degree 1) off ∂b
    (`on_b`). Dropping never revives a segment, so the result is the largest subgraph without
    such dead ends, whatever the order: dead ends are peeled one at a time from a stack."""
    deg = np.bincount(seg.reshape(-1), minlength=len(pts))
    dead_pt = (deg == 1) & ~on_b
    if not (bridge & (dead_pt[seg[:, 0]] | dead_pt[seg[:, 1]])).any():
        return seg, bridge
    n = len(seg)
    ends = seg.reshape(-1)
    order = np.argsort(ends, kind="stable")            # half-edge 2s + j: end j of segment s
    first = np.concatenate([[0], np.cumsum(np.bincount(ends, minlength=len(pts)))])
    inc = (order // 2).tolist()
    first_l, deg_l = first.tolist(), deg.tolist()
    ends_l, bridge_l, on_b_l = ends.tolist(), bridge.tolist(), on_b.tolist()
    alive = [True] * n
    stack = np.flatnonzero(dead_pt).tolist()
    while stack:
        p = stack.pop()
        if deg_l[p] != 1:
            continue
        s = next(s for s in inc[first_l[p]:first_l[p + 1]] if alive[s])
        if not bridge_l[s]:
            continue
        alive[s] = False
        q = ends_l[2 * s] + ends_l[2 * s + 1] - p
        deg_l[p] -= 1
        deg_l[q] -= 1
        if deg_l[q] == 1 and not on_b_l[q]:
            stack.append(q)
    keep = np.array(alive, dtype=bool)
    return seg[keep], bridge[keep]


def _parabolas(focus: NDArray[np.float64], seg: NDArray[np.float64], a: NDArray[np.float64],
               b: NDArray[np.float64], max_err: float
               ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Points of the Voronoi parabolas between point sites `focus` (n, 2) and the lines of
    segments `seg` (n, 2, 2), from a[i] to b[i] (both on it), with chord error ≤ max_err (same
    units), for all n edges at once. Returns the number of points of each (≥ 2, end points
    a[i] and b[i] exactly) and the points, concatenated. A degenerate edge (zero-length
    segment, focus on the line) is its chord."""
    u = seg[:, 1] - seg[:, 0]
    ln = np.hypot(u[:, 0], u[:, 1])
    ok = ln != 0
    u = u / np.where(ok, ln, 1.0)[:, None]
    nrm = np.stack([-u[:, 1], u[:, 0]], axis=1)
    d = focus - seg[:, 0]
    h = d[:, 0] * nrm[:, 0] + d[:, 1] * nrm[:, 1]
    ok &= np.abs(h) >= 1e-9
    flip = h < 0
    nrm = np.where(flip[:, None], -nrm, nrm)
    h = np.where(ok, np.where(flip, -h, h), 1.0)
    tp = d[:, 0] * u[:, 0] + d[:, 1] * u[:, 1]
    da, db = a - seg[:, 0], b - seg[:, 0]
    ta = da[:, 0] * u[:, 0] + da[:, 1] * u[:, 1]
    tb = db[:, 0] * u[:, 0] + db[:, 1] * u[:, 1]
    # curvature ≤ 1/h: chord error ≈ dt² / (8 h) ≤ max_err
    n = np.clip(np.ceil(np.abs(tb - ta) / np.sqrt(8 * h * max_err)), 1, 64)
    n = np.where(ok, n, 1).astype(np.int64)
    # t = linspace(ta, tb, n + 1), as numpy computes it: i · (tb − ta) / n + ta
    k = np.repeat(np.arange(len(n)), n + 1)
    first = np.cumsum(n + 1) - (n + 1)
    i = (np.arange(len(k)) - first[k]).astype(np.float64)
    t = i * ((tb - ta) / n)[k] + ta[k]
    y = ((t - tp[k]) ** 2 + (h * h)[k]) / (2 * h)[k]
    pts = seg[k, 0] + t[:, None] * u[k] + y[:, None] * nrm[k]
    pts[first] = a
    pts[first + n] = b
    return n + 1, pts


def _ring_edges(geom: shapely.Geometry) -> NDArray[np.float64]:
    """All boundary edges (E, 2, 2) of a polygon / multipolygon (exterior and holes)."""
    return _site_segments(geom)


def _subdivide_inside(a: NDArray[np.float64], b: NDArray[np.float64], region: shapely.Geometry,
                      step_m: float
                      ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """Cut the segments whose midpoint lies in `region` into pieces ≤ step_m (vectorised).
    Also returns the source segment of every piece."""
    mid = (a + b) / 2.0
    ins = shapely.intersects_xy(region, mid[:, 0], mid[:, 1])
    length = np.hypot(*(b - a).T)
    k = np.where(ins, np.maximum(1, np.ceil(length / step_m)), 1).astype(np.int64)
    rep = np.repeat(np.arange(len(a)), k)
    if (k == 1).all():
        return a, b, rep
    j = np.arange(len(rep)) - np.repeat(np.cumsum(k) - k, k)
    t0 = (j / k[rep])[:, None]
    t1 = ((j + 1) / k[rep])[:, None]
    d = (b - a)[rep]
    return a[rep] + d * t0, a[rep] + d * t1, rep


def _split_at_edges(a: NDArray[np.float64], b: NDArray[np.float64], edges: NDArray[np.float64]
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """Split segments a→b where they cross any of the given edges (vectorised; the pairs are
    pre-filtered by bounding boxes within 1e-9, found with an STRtree). Also returns the source
    segment of every piece: unsplit segments first, then the pieces of the split ones."""
    if not len(edges) or not len(a):
        return a, b, np.arange(len(a))
    c, e = edges[:, 0], edges[:, 1]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    elo, ehi = np.minimum(c, e), np.maximum(c, e)
    # candidates: boxes within 1e-6 (STRtree), then the exact 1e-9 box test
    tree = shapely.STRtree(shapely.box(elo[:, 0], elo[:, 1], ehi[:, 0], ehi[:, 1]))
    i, j = tree.query(shapely.box(lo[:, 0] - 1e-6, lo[:, 1] - 1e-6,
                                  hi[:, 0] + 1e-6, hi[:, 1] + 1e-6))
    near = np.all((lo[i] <= ehi[j] + 1e-9) & (elo[j] <= hi[i] + 1e-9), axis=1)
    i, j = i[near], j[near]
    d = b[i] - a[i]
    f = e[j] - c[j]
    w = c[j] - a[i]
    den = d[:, 0] * f[:, 1] - d[:, 1] * f[:, 0]
    ok = np.abs(den) > 1e-15
    den = np.where(ok, den, 1.0)
    t = (w[:, 0] * f[:, 1] - w[:, 1] * f[:, 0]) / den
    u = (w[:, 0] * d[:, 1] - w[:, 1] * d[:, 0]) / den
    hit = ok & (t > 1e-9) & (t < 1 - 1e-9) & (u >= 0) & (u <= 1)
    k, t = i[hit], t[hit]
    if not len(k):
        return a, b, np.arange(len(a))
    split = np.zeros(len(a), dtype=bool)
    split[k] = True
    # per split segment: t = 0, its crossings in increasing order, 1
    order = np.lexsort((t, k))
    k, t = k[order], t[order]
    ks = np.flatnonzero(split)
    n_cut = np.bincount(k, minlength=len(a))[ks]
    src = np.repeat(ks, n_cut + 2)
    pos = np.cumsum(n_cut + 2) - (n_cut + 2)
    tt = np.empty(len(src))
    tt[pos] = 0.0
    tt[pos + n_cut + 1] = 1.0
    inner = np.ones(len(src), dtype=bool)
    inner[pos] = False
    inner[pos + n_cut + 1] = False
    tt[inner] = t
    p = a[src] + (b[src] - a[src]) * tt[:, None]
    last = np.zeros(len(src), dtype=bool)
    last[pos + n_cut + 1] = True
    pa, pb, ps = p[:-1][~last[:-1]], p[1:][~last[:-1]], src[:-1][~last[:-1]]
    return (np.concatenate([a[~split], pa]), np.concatenate([b[~split], pb]),
            np.concatenate([np.flatnonzero(~split), ps]).astype(np.int64))


def _ports(pts: NDArray[np.float64], seg: NDArray[np.int64], on_boundary: NDArray[np.bool_],
           on_circle: NDArray[np.bool_] | None) -> tuple[tuple[int, tuple[int, ...]], ...]:
    """Ports: points of ∂b with one neighbour (entries, (p, (q,))) and points of ∂b or of the
    relief circle with more ((p, sorted neighbours)), by point index."""
    deg = np.bincount(seg.reshape(-1), minlength=len(pts))
    if on_circle is None:
        on_circle = np.zeros(len(pts), dtype=bool)
    port = ((deg == 1) & on_boundary) | ((deg >= 2) & (on_circle | on_boundary))
    if not port.any():
        return ()
    src = np.concatenate([seg[:, 0], seg[:, 1]])
    dst = np.concatenate([seg[:, 1], seg[:, 0]])
    order = np.lexsort((dst, src))
    nb = dst[order].tolist()
    first = np.concatenate([[0], np.cumsum(deg)]).tolist()
    return tuple((p, tuple(nb[first[p]:first[p + 1]])) for p in np.flatnonzero(port).tolist())
