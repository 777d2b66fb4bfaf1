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
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pyvoronoi
import shapely
from numpy.typing import NDArray

from planner.geometry import Group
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
    segs = []
    for poly in getattr(k, "geoms", [k]):
        if poly.geom_type != "Polygon" or poly.is_empty:
            continue
        for ring in [poly.exterior, *poly.interiors]:
            c = np.asarray(ring.coords)[:, :2]
            segs.append(np.stack([c[:-1], c[1:]], axis=1))
    return np.concatenate(segs) if segs else np.empty((0, 2, 2))


_NO_SEGMENTS = (np.empty((0, 2)), np.empty((0, 2)), np.empty(0, dtype=bool))


def build_vprime(group: Group, polys: NDArray[np.object_], relief: shapely.Geometry, *,
                 cache: dict[int, tuple[NDArray[np.float64], NDArray[np.float64]]] | None = None
                 ) -> VPrime:
    """V′ of one group (see module docstring). `polys` are the group's original objects.

    `relief` is the (slightly shrunk) start/goal relief region SG: V′ is split where it crosses
    its boundary and those crossings become ports. `cache` (keyed by group id) keeps the
    query-independent part — the Voronoi pieces clipped to b — between queries on the same
    map; the relief split and ports are per query.
    """
    if cache is not None and group.gid in cache:
        a, b, bridge = cache[group.gid]
    else:
        a, b, bridge = _clipped_pieces(group, polys)
        if cache is not None:
            cache[group.gid] = (a, b, bridge)
    if not len(a):
        return EMPTY
    return _finish(group, a, b, bridge, relief)


def _clipped_pieces(group: Group, polys: NDArray[np.object_]
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Straight pieces (a[i] → b[i]) of the group's V′ clipped to b (query-independent)."""
    if len(group.objects) < 2 and group.k.area >= 0.999 * group.k.convex_hull.area:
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

    pv = pyvoronoi.Pyvoronoi(1)
    for a, b in isegs.tolist():
        pv.AddSegment([a, b])
    pv.Construct()
    edges = pv.GetEdges()
    verts = pv.GetVertices()
    cells = pv.GetCells()
    vxy = np.array([[v.X, v.Y] for v in verts], dtype=np.float64).reshape(-1, 2)
    if not len(edges) or not len(vxy):
        return _NO_SEGMENTS
    ed = np.array([(e.start, e.end, e.is_primary, e.twin, e.cell, e.is_linear) for e in edges],
                  dtype=np.int64)
    cd = np.array([(c.site, c.contains_point, c.source_category) for c in cells],
                  dtype=np.int64)
    idx = np.arange(len(ed))
    keep = (ed[:, 0] >= 0) & (ed[:, 1] >= 0) & (ed[:, 2] == 1) & (idx < ed[:, 3])
    c1 = ed[:, 4]
    c2 = ed[ed[:, 3], 4]
    same = owner[cd[c1, 0]] == owner[cd[c2, 0]]
    chk = np.flatnonzero(keep & same)
    if len(chk):
        # A concavity of ONE object (a dock's bay) is a gap too when its two sites face each
        # other (θ-medial-axis criterion, planner/medial.py); spokes of convex corners are not.
        mxy = (vxy[ed[chk, 0]] + vxy[ed[chk, 1]]) * 0.5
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
    a_xy = vxy[ed[cand, 0]] / _SCALE + origin
    b_xy = vxy[ed[cand, 1]] / _SCALE + origin
    inside = (shapely.contains_xy(region, a_xy[:, 0], a_xy[:, 1])
              | shapely.contains_xy(region, b_xy[:, 0], b_xy[:, 1]))
    out = np.flatnonzero(~inside)
    if len(out):
        chords = shapely.linestrings(np.stack([a_xy[out], b_xy[out]], axis=1))
        inside[out] = shapely.intersects(chords, region)
    cand = cand[inside]
    if not len(cand):
        return _NO_SEGMENTS
    # Straight chords for every candidate at once; only the parabolic edges (a point site
    # facing a segment site) are sampled one by one.
    ends = vxy[ed[cand][:, [0, 1]]]                       # (n, 2, 2) in the integer frame
    chords_xy = ends / _SCALE + origin
    lines: list[NDArray[np.float64]] = list(chords_xy)
    mid = chords_xy.mean(axis=1)
    p1, p2 = ed[cand, 4], ed[ed[cand, 3], 4]
    p1_point = cd[p1, 1] == 1
    pc = np.where(p1_point, p1, p2)
    sc = np.where(p1_point, p2, p1)
    curved = (ed[cand, 5] == 0) & (cd[pc, 1] == 1) & (cd[sc, 1] == 0)
    for j in np.flatnonzero(curved).tolist():
        ps = isegs[cd[pc[j], 0]]
        focus = ps[0] if cd[pc[j], 2] == 1 else ps[1]
        pts = _parabola(focus.astype(np.float64), isegs[cd[sc[j], 0]].astype(np.float64),
                        ends[j, 0], ends[j, 1], _CURVE_MAX_DIST_M * _SCALE)
        ln = pts / _SCALE + origin
        lines[j] = ln
        mid[j] = ln[len(ln) // 2] if len(ln) > 2 else ln.mean(axis=0)
    outside = ~shapely.contains_xy(group.k, mid[:, 0], mid[:, 1])
    lines = [ln for ln, ok in zip(lines, outside, strict=True) if ok]
    if not lines:
        return _NO_SEGMENTS
    geoms = shapely.linestrings(np.concatenate(lines),
                                indices=np.repeat(np.arange(len(lines)), [len(x) for x in lines]))
    clipped = shapely.intersection(geoms, region)
    parts = shapely.get_parts(clipped)
    parts = parts[shapely.get_type_id(parts) == 1]  # LineStrings only
    if not len(parts):
        return _NO_SEGMENTS
    coords, pidx = shapely.get_coordinates(parts, return_index=True)
    same = pidx[1:] == pidx[:-1]
    a, b = coords[:-1][same], coords[1:][same]
    if region is group.b:
        return a, b, np.zeros(len(a), dtype=bool)
    a, b, _ = _split_at_edges(a, b, _ring_edges(group.b))
    mid = (a + b) / 2.0
    bridge = ~shapely.contains_xy(group.b, mid[:, 0], mid[:, 1])
    return a, b, bridge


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
    uniq, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    sa, sb = inv[: len(a)], inv[len(a):]
    seg = np.stack([np.minimum(sa, sb), np.maximum(sa, sb)], axis=1)
    nz = seg[:, 0] != seg[:, 1]
    seg, bridge = seg[nz], bridge[nz]
    seg, first = np.unique(seg, axis=0, return_index=True)
    bridge = bridge[first]
    pts = uniq.astype(np.float64)
    # exact check against K (shrunk by the touch epsilon)
    if len(seg):
        lines_g = shapely.linestrings(np.stack([pts[seg[:, 0]], pts[seg[:, 1]]], axis=1))
        ok = ~shapely.intersects(lines_g, group.k_check)
        seg, bridge = seg[ok], bridge[ok]
    if bridge.any():
        seg, bridge = _prune_bridges(pts, seg, bridge, group.b)
    if not len(seg):
        return EMPTY
    ports = _ports(pts, seg, group.b, relief if len(edges) else None)
    relief_pts = np.empty(0, np.int64)
    if len(edges):
        inside = shapely.intersects_xy(relief, pts[:, 0], pts[:, 1])
        relief_pts = np.flatnonzero(inside & np.isin(np.arange(len(pts)), seg.reshape(-1)))
    return VPrime(points=pts, segments=seg, ports=ports, relief_points=relief_pts,
                  bridge=bridge)


def _prune_bridges(pts: NDArray[np.float64], seg: NDArray[np.int64], bridge: NDArray[np.bool_],
                   b: shapely.Geometry) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """Keep the V pieces OUTSIDE b (inside its hull) only where they bridge two points of ∂b:
    repeatedly drop bridge segments that end in a dead end off ∂b (vectorised per round)."""
    on_b = shapely.distance(b.boundary, shapely.points(pts)) < 1e-6
    for _ in range(len(seg)):
        deg = np.bincount(seg.reshape(-1), minlength=len(pts))
        dead_pt = (deg == 1) & ~on_b
        dead = bridge & (dead_pt[seg[:, 0]] | dead_pt[seg[:, 1]])
        if not dead.any():
            break
        seg, bridge = seg[~dead], bridge[~dead]
    return seg, bridge


def _parabola(focus: NDArray[np.float64], seg: NDArray[np.float64], a: NDArray[np.float64],
              b: NDArray[np.float64], max_err: float) -> NDArray[np.float64]:
    """Points of the Voronoi parabola between a point site `focus` and the line of segment
    `seg`, from a to b (both on it), with chord error ≤ max_err (same units)."""
    u = seg[1] - seg[0]
    ln = float(np.hypot(u[0], u[1]))
    if ln == 0:
        return np.stack([a, b])
    u = u / ln
    nrm = np.array([-u[1], u[0]])
    h = float((focus - seg[0]) @ nrm)
    if abs(h) < 1e-9:
        return np.stack([a, b])
    if h < 0:
        nrm, h = -nrm, -h
    tp = float((focus - seg[0]) @ u)
    ta = float((a - seg[0]) @ u)
    tb = float((b - seg[0]) @ u)
    # curvature ≤ 1/h: chord error ≈ dt² / (8 h) ≤ max_err
    n = int(min(64, max(1, np.ceil(abs(tb - ta) / np.sqrt(8 * h * max_err)))))
    t = np.linspace(ta, tb, n + 1)
    y = ((t - tp) ** 2 + h * h) / (2 * h)
    pts = seg[0][None, :] + t[:, None] * u[None, :] + y[:, None] * nrm[None, :]
    pts[0], pts[-1] = a, b
    return pts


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
    pre-filtered by bounding boxes). Also returns the source segment of every piece."""
    if not len(edges) or not len(a):
        return a, b, np.arange(len(a))
    c, e = edges[:, 0], edges[:, 1]
    lo = np.minimum(a, b)[:, None, :]
    hi = np.maximum(a, b)[:, None, :]
    elo = np.minimum(c, e)[None, :, :]
    ehi = np.maximum(c, e)[None, :, :]
    near = np.all((lo <= ehi + 1e-9) & (elo <= hi + 1e-9), axis=2)
    i, j = np.nonzero(near)
    ts: list[list[float]] = [[] for _ in range(len(a))]
    if len(i):
        d = b[i] - a[i]
        f = e[j] - c[j]
        w = c[j] - a[i]
        den = d[:, 0] * f[:, 1] - d[:, 1] * f[:, 0]
        ok = np.abs(den) > 1e-15
        den = np.where(ok, den, 1.0)
        t = (w[:, 0] * f[:, 1] - w[:, 1] * f[:, 0]) / den
        u = (w[:, 0] * d[:, 1] - w[:, 1] * d[:, 0]) / den
        hit = ok & (t > 1e-9) & (t < 1 - 1e-9) & (u >= 0) & (u <= 1)
        for k, tk in zip(i[hit].tolist(), t[hit].tolist(), strict=True):
            ts[k].append(tk)
    split = np.array([bool(x) for x in ts], dtype=bool)
    pa, pb, ps = [a[~split]], [b[~split]], [np.flatnonzero(~split)]
    for k in np.flatnonzero(split).tolist():
        tt = np.array([0.0, *sorted(ts[k]), 1.0])
        pts = a[k][None, :] + (b[k] - a[k])[None, :] * tt[:, None]
        pa.append(pts[:-1])
        pb.append(pts[1:])
        ps.append(np.full(len(tt) - 1, k))
    return np.concatenate(pa), np.concatenate(pb), np.concatenate(ps).astype(np.int64)


def _ports(pts: NDArray[np.float64], seg: NDArray[np.int64], b: shapely.Geometry,
           relief: shapely.Geometry | None) -> tuple[tuple[int, tuple[int, ...]], ...]:
    nbrs: dict[int, list[int]] = {}
    for u, v in seg.tolist():
        nbrs.setdefault(u, []).append(v)
        nbrs.setdefault(v, []).append(u)
    deg = np.zeros(len(pts), dtype=np.int64)
    np.add.at(deg, seg.reshape(-1), 1)
    on_boundary = shapely.distance(b.boundary, shapely.points(pts)) < 1e-6
    if relief is not None:
        on_circle = shapely.distance(relief.boundary, shapely.points(pts)) < 1e-6
    else:
        on_circle = np.zeros(len(pts), dtype=bool)
    out = []
    for p in range(len(pts)):
        if deg[p] == 1 and on_boundary[p]:
            out.append((p, tuple(nbrs[p])))
        elif deg[p] >= 2 and (on_circle[p] or on_boundary[p]):
            out.append((p, tuple(sorted(nbrs[p]))))
    return tuple(out)
