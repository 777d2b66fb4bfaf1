"""V′: the segment Voronoi diagram of a group's K boundary, restricted to inside b and outside K,
between DIFFERENT objects (paper Alg. 2 l.3–4) — the medial axis through gaps < 2·d_safe.

Sites are the edges of every ring (exterior and holes) of the group's K union (so segments only
touch at end points), rounded to a 1 mm grid (`_SCALE` = 1000) around the group's centre and
fed to pyvoronoi (Boost.Polygon). A Voronoi edge is kept when

- it is primary and finite,
- the source segments of its two cells belong to different objects (owner = the object nearest
  the segment's midpoint) — this drops the stubs between neighbouring sites of one object,
- its middle point lies outside K (edges inside K are the medial axis of K itself).

Curved (parabolic) edges — between a point site (a K vertex) and a segment site — are sampled
from their focus/directrix form with chord error ≤ 0.01 m (pyvoronoi's own DiscretizeCurvedEdge
was measured at up to 0.9 s for one group). Only edges reaching into b are kept. The kept
polylines are clipped to b; a clipped end point on ∂b is an ENTRY point n_{B,V′}. Segments are
also split where they cross a start/goal relief circle (radius d_SG/2): those SG points are ports
too, so a start or goal inside b (docking) can be joined to V′ by a short Dubins curve. Every
segment is finally checked against the group's (shrunk) K polygon.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyvoronoi
import shapely
from numpy.typing import NDArray

from planner.geometry import Group

_SCALE = 1000.0          # pyvoronoi integer grid: 1 mm
_CURVE_MAX_DIST_M = 0.01  # chord error of discretised parabolic edges (m)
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


_NO_SEGMENTS = (np.empty((0, 2)), np.empty((0, 2)))


def build_vprime(group: Group, polys: NDArray[np.object_],
                 sg_centres: NDArray[np.float64], sg_radius_m: float, *,
                 cache: dict[int, tuple[NDArray[np.float64], NDArray[np.float64]]] | None = None
                 ) -> VPrime:
    """V′ of one group (see module docstring). `polys` are the group's original objects.

    `cache` (keyed by group id) keeps the query-independent part — the Voronoi pieces clipped
    to b — between queries on the same map; the relief-circle split and ports are per query.
    """
    if cache is not None and group.gid in cache:
        a, b = cache[group.gid]
    else:
        a, b = _clipped_pieces(group, polys)
        if cache is not None:
            cache[group.gid] = (a, b)
    if not len(a):
        return EMPTY
    return _finish(group, a, b, sg_centres, sg_radius_m)


def _clipped_pieces(group: Group, polys: NDArray[np.object_]
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Straight pieces (a[i] → b[i]) of the group's V′ clipped to b (query-independent)."""
    if len(group.objects) < 2:
        return _NO_SEGMENTS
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
    keep &= owner[cd[c1, 0]] != owner[cd[c2, 0]]
    cand = np.flatnonzero(keep)
    if not len(cand):
        return _NO_SEGMENTS
    # only edges that reach into b (an end point inside, or the chord crossing ∂b)
    a_xy = vxy[ed[cand, 0]] / _SCALE + origin
    b_xy = vxy[ed[cand, 1]] / _SCALE + origin
    inside = (shapely.contains_xy(group.b, a_xy[:, 0], a_xy[:, 1])
              | shapely.contains_xy(group.b, b_xy[:, 0], b_xy[:, 1]))
    out = np.flatnonzero(~inside)
    if len(out):
        chords = shapely.linestrings(np.stack([a_xy[out], b_xy[out]], axis=1))
        inside[out] = shapely.intersects(chords, group.b)
    cand = cand[inside]
    lines: list[NDArray[np.float64]] = []
    for i in cand.tolist():
        pts = vxy[ed[i, [0, 1]]]
        if not ed[i, 5]:
            p1, p2 = ed[i, 4], ed[ed[i, 3], 4]
            pc, sc = (p1, p2) if cd[p1, 1] else (p2, p1)
            if cd[pc, 1] and not cd[sc, 1]:
                ps = isegs[cd[pc, 0]]
                focus = ps[0] if cd[pc, 2] == 1 else ps[1]
                pts = _parabola(focus.astype(np.float64), isegs[cd[sc, 0]].astype(np.float64),
                                pts[0], pts[1], _CURVE_MAX_DIST_M * _SCALE)
        lines.append(pts / _SCALE + origin)
    if not lines:
        return _NO_SEGMENTS
    mid = np.array([ln[len(ln) // 2] if len(ln) > 2 else ln.mean(axis=0) for ln in lines])
    outside = ~shapely.contains_xy(group.k, mid[:, 0], mid[:, 1])
    lines = [ln for ln, ok in zip(lines, outside, strict=True) if ok]
    if not lines:
        return _NO_SEGMENTS
    geoms = shapely.linestrings(np.concatenate(lines),
                                indices=np.repeat(np.arange(len(lines)), [len(x) for x in lines]))
    clipped = shapely.intersection(geoms, group.b)
    parts = shapely.get_parts(clipped)
    parts = parts[shapely.get_type_id(parts) == 1]  # LineStrings only
    if not len(parts):
        return _NO_SEGMENTS
    coords, pidx = shapely.get_coordinates(parts, return_index=True)
    same = pidx[1:] == pidx[:-1]
    return coords[:-1][same], coords[1:][same]


def _finish(group: Group, a: NDArray[np.float64], b: NDArray[np.float64],
            sg_centres: NDArray[np.float64], sg_radius_m: float) -> VPrime:
    a, b = _split_at_circles(a, b, sg_centres, sg_radius_m)
    allp = np.concatenate([a, b])
    key = np.round(allp, _MERGE_DIGITS)
    uniq, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    sa, sb = inv[: len(a)], inv[len(a):]
    seg = np.stack([np.minimum(sa, sb), np.maximum(sa, sb)], axis=1)
    seg = seg[seg[:, 0] != seg[:, 1]]
    seg = np.unique(seg, axis=0)
    pts = uniq.astype(np.float64)
    # exact check against K (shrunk by the touch epsilon)
    if len(seg):
        lines_g = shapely.linestrings(np.stack([pts[seg[:, 0]], pts[seg[:, 1]]], axis=1))
        seg = seg[~shapely.intersects(lines_g, group.k_check)]
    if not len(seg):
        return EMPTY
    ports = _ports(pts, seg, group.b, sg_centres, sg_radius_m)
    return VPrime(points=pts, segments=seg, ports=ports)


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


def _split_at_circles(a: NDArray[np.float64], b: NDArray[np.float64],
                      centres: NDArray[np.float64], radius_m: float
                      ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Split segments a→b where they cross any circle (centre, radius) (vectorised)."""
    if radius_m <= 0 or not len(a):
        return a, b
    ts = [np.zeros(len(a)), np.ones(len(a))]
    d = b - a
    dd = np.einsum("ij,ij->i", d, d)
    for c in centres:
        f = a - c
        bq = 2 * np.einsum("ij,ij->i", f, d)
        cq = np.einsum("ij,ij->i", f, f) - radius_m**2
        disc = bq * bq - 4 * dd * cq
        ok = (disc > 0) & (dd > 0)
        sq = np.sqrt(np.where(ok, disc, 0.0))
        for sgn in (-1.0, 1.0):
            t = np.where(ok, (-bq + sgn * sq) / np.where(dd > 0, 2 * dd, 1.0), -1.0)
            ts.append(np.where((t > 1e-9) & (t < 1 - 1e-9), t, np.nan))
    t_all = np.sort(np.stack(ts, axis=1), axis=1)   # NaNs sort last
    pa, pb = [], []
    for k in range(t_all.shape[1] - 1):
        t0, t1 = t_all[:, k], t_all[:, k + 1]
        ok = np.isfinite(t0) & np.isfinite(t1) & (t1 > t0)
        pa.append(a[ok] + d[ok] * t0[ok, None])
        pb.append(a[ok] + d[ok] * t1[ok, None])
    return np.concatenate(pa), np.concatenate(pb)


def _ports(pts: NDArray[np.float64], seg: NDArray[np.int64], b: shapely.Geometry,
           centres: NDArray[np.float64], radius_m: float
           ) -> tuple[tuple[int, tuple[int, ...]], ...]:
    nbrs: dict[int, list[int]] = {}
    for u, v in seg.tolist():
        nbrs.setdefault(u, []).append(v)
        nbrs.setdefault(v, []).append(u)
    deg = np.zeros(len(pts), dtype=np.int64)
    np.add.at(deg, seg.reshape(-1), 1)
    on_boundary = shapely.distance(b.boundary, shapely.points(pts)) < 1e-6
    if radius_m > 0 and len(centres):
        dist_c = np.linalg.norm(pts[:, None, :] - centres[None, :, :], axis=2)
        on_circle = np.any(np.abs(dist_c - radius_m) < 1e-6, axis=1)
    else:
        on_circle = np.zeros(len(pts), dtype=bool)
    out = []
    for p in range(len(pts)):
        if deg[p] == 1 and on_boundary[p]:
            out.append((p, tuple(nbrs[p])))
        elif deg[p] == 2 and on_circle[p]:
            out.append((p, tuple(sorted(nbrs[p]))))
    return tuple(out)
