"""Conservative outline simplification for planning: Visvalingam–Whyatt that only adds area.

The planner's roadmap cost grows as O(N²) in the obstacle vertices (the paper's reason for
decimating with Douglas–Peucker or Visvalingam–Whyatt), but plain DP or VW also cut into the
outline (by up to the tolerance) and can make it self-intersect. `outward_simplify` keeps the
outline conservative and valid:

- it removes a vertex only where that adds area: a reflex vertex b between a and c is dropped
  (the triangle a-b-c joins the polygon), and an edge b-c between two convex turns is collapsed
  onto the point X where the lines a-b and d-c meet beyond it (the triangle b-X-c joins);
- in Visvalingam–Whyatt order, smallest added triangle first (a priority queue, updated
  locally), as long as the new boundary stays within `tolerance_m` of the ORIGINAL outline
  (directed distance, sampled every 2 cm and checked against tolerance_m − 1 cm, so the
  Hausdorff distance of the result to the input is at most tolerance_m) and crosses no other edge (so the ring never self-intersects or
  self-touches);
- the result therefore contains the input, is valid, and has no more vertices than it.

A gap between two walls (a dock bay) narrows by at most the tolerance on each side; a round
buoy becomes a circumscribed polygon.
"""

from __future__ import annotations

import heapq

import numpy as np
from numpy.typing import NDArray
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

_SAMPLE_M = 0.02  # spacing of the distance samples on a new boundary part
_EPS = 1e-12


def outward_simplify(
    poly: Polygon, tolerance_m: float, *, max_vertices: int | None = None, inward_m: float = 0.0,
    free_fraction: float = 0.5, growth: float = 1.25, max_steps: int = 12,
) -> tuple[Polygon, float]:
    """Conservative Visvalingam–Whyatt of poly's exterior (module docstring); returns the
    polygon and the tolerance it used (the Hausdorff distance bound to poly, metres).

    1. Every removal that keeps the boundary within free_fraction · tolerance_m of poly
       (near-collinear roughness: cheap, always taken).
    2. With max_vertices and still over it: further removals within tolerance_m, smallest
       added area first, until the ring has max_vertices vertices.
    3. Still over: the tolerance grows by `growth` (up to max_steps times) and step 2 repeats.
    inward_m > 0 also lets a convex vertex be cut off (VW's usual removal) where every vertex
    of poly the cut leaves outside lies within inward_m of the new edge: the result then
    covers poly shrunk by inward_m instead of poly (measured on the dock: README).
    Holes are filled (conservative). The result is valid and (inward_m = 0) covers poly."""
    if poly.is_empty:
        return poly, 0.0
    ring = orient(Polygon(poly.exterior), 1.0)
    xy = _clean(np.asarray(ring.exterior.coords)[:-1])
    if xy.shape[0] <= 3 or tolerance_m <= 0:
        return (Polygon(xy) if xy.shape[0] >= 3 else ring), 0.0
    simp = _Simplifier(xy, ring, free_fraction * tolerance_m, inward=inward_m)
    out = simp.run()
    tol = free_fraction * tolerance_m
    if max_vertices is not None and simp.count > max_vertices:
        tol = tolerance_m
        for _ in range(max_steps + 1):
            simp.retol(tol)
            out = simp.run(stop_at=max_vertices)
            if simp.count <= max_vertices:
                break
            tol *= growth
    return out, tol


def _clean(xy: NDArray[np.float64]) -> NDArray[np.float64]:
    """Drop repeated consecutive points."""
    d = np.hypot(*(np.roll(xy, -1, axis=0) - xy).T)
    return xy[d > 1e-9]


def _cross(o: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


class _Simplifier:
    """The ring as a doubly linked list of point ids over a growable coordinate array."""

    def __init__(
        self, xy: NDArray[np.float64], ref: Polygon, tol: float, *, inward: float = 0.0,
    ) -> None:
        self.inward = inward
        n = xy.shape[0]
        cap = 2 * n + 1  # every collapse adds one point and removes two
        self.xy = np.zeros((cap, 2))
        self.xy[:n] = xy
        self.nxt = np.zeros(cap, dtype=np.int64)
        self.prv = np.zeros(cap, dtype=np.int64)
        self.nxt[:n] = np.roll(np.arange(n), -1)
        self.prv[:n] = np.roll(np.arange(n), 1)
        self.alive = np.zeros(cap, dtype=bool)
        self.alive[:n] = True
        self.version = np.zeros(cap, dtype=np.int64)
        self.used = n
        self.count = n
        rxy = np.asarray(ref.exterior.coords)
        self.ref_a, self.ref_e = rxy[:-1], np.diff(rxy, axis=0)
        self.ref_len2 = np.maximum(np.sum(self.ref_e**2, axis=1), 1e-18)
        self.ref_lo, self.ref_hi = np.minimum(rxy[:-1], rxy[1:]), np.maximum(rxy[:-1], rxy[1:])
        self.tol = tol
        self.heap: list[tuple[float, int, int, str, int, int]] = []
        self._serial = 0
        for i in range(n):
            self._push(i)

    # -- candidates ----------------------------------------------------------------------------
    def _push(self, b: int) -> None:
        """Queue the removal that centres on vertex b (vertex removal if reflex) and the
        collapse of edge b → next(b) (if both its ends turn convexly)."""
        if not self.alive[b] or self.count <= 3:
            return
        a, c = int(self.prv[b]), int(self.nxt[b])
        pa, pb, pc = self.xy[a], self.xy[b], self.xy[c]
        turn = _cross(pa, pb, pc)
        if turn <= _EPS:  # reflex or straight: dropping b adds the triangle a-b-c
            self._queue(0.5 * abs(turn), "v", b, c)
        elif self.inward > 0 and _height(pa, pc, pb) <= self.inward:  # convex: cut inward
            self._queue(0.5 * abs(turn), "c", b, c)
        d = int(self.nxt[c])
        if d == a:
            return
        pd = self.xy[d]
        if turn > _EPS and _cross(pb, pc, pd) > _EPS:
            x = _meet(pa, pb, pd, pc)
            if x is not None and _height(pb, pc, x) <= self.tol:  # X itself is new boundary
                self._queue(0.5 * abs(_cross(pb, x, pc)), "e", b, c)

    def _queue(self, area: float, kind: str, b: int, c: int) -> None:
        self._serial += 1
        heapq.heappush(self.heap, (area, self._serial, b, kind, int(self.version[b]), int(self.version[c])))

    def _stale(self, b: int, c: int, vb: int, vc: int) -> bool:
        return not (self.alive[b] and self.alive[c] and self.version[b] == vb and self.version[c] == vc
                    and self.nxt[b] == c)

    # -- checks ----------------------------------------------------------------------------------
    def _within(self, parts: list[tuple[NDArray[np.float64], NDArray[np.float64]]]) -> bool:
        """Every new boundary part lies within tol of the reference outline."""
        pts = []
        for p, q in parts:
            k = max(int(np.ceil(np.hypot(*(q - p)) / _SAMPLE_M)), 1)
            t = np.linspace(0.0, 1.0, k + 1)[:, None]
            pts.append(p + t * (q - p))
        s = np.vstack(pts)
        # New parts lie outside the current ring, which covers the reference: their distance
        # to it is the distance to its boundary, of which only segments near them matter.
        lo, hi = s.min(axis=0) - self.tol, s.max(axis=0) + self.tol
        near = np.all((self.ref_lo <= hi) & (self.ref_hi >= lo), axis=1)
        if not near.any():
            return False
        a, e = self.ref_a[near], self.ref_e[near]
        ap = s[:, None, :] - a[None, :, :]
        t = np.clip(np.einsum("kmj,mj->km", ap, e) / self.ref_len2[near][None, :], 0.0, 1.0)
        d2 = np.sum((ap - t[:, :, None] * e[None, :, :]) ** 2, axis=2)
        # The distance is 1-Lipschitz along a part: between samples h apart it exceeds the
        # samples' by at most h / 2, so samples within tol - h / 2 bound the whole part.
        lim = max(self.tol - _SAMPLE_M / 2, 0.0)
        return bool(np.max(np.min(d2, axis=1)) <= lim * lim)

    def _crosses(self, new: list[tuple[NDArray[np.float64], NDArray[np.float64]]], skip: set[int]) -> bool:
        """Whether a new segment meets a live edge (edges start at their id) other than those in skip."""
        mask = self.alive.copy()
        mask[list(skip)] = False
        ids = np.flatnonzero(mask)
        if ids.size == 0:
            return False
        p1 = self.xy[ids]
        p2 = self.xy[self.nxt[ids]]
        lo, hi = np.minimum(p1, p2), np.maximum(p1, p2)
        for q1, q2 in new:
            # `_segments_meet` is False wherever the boxes do not overlap: test only those that do
            qlo, qhi = np.minimum(q1, q2), np.maximum(q1, q2)
            box = np.flatnonzero(np.all((lo <= qhi + 1e-12) & (qlo <= hi + 1e-12), axis=1))
            if box.size and _segments_meet(q1, q2, p1[box], p2[box]).any():
                return True
        return False

    # -- main loop -------------------------------------------------------------------------------
    def run(self, *, stop_at: int = 3) -> Polygon:
        """Apply queued removals, smallest added area first, until none is left within the
        tolerance or the ring has stop_at vertices."""
        while self.heap and self.count > max(stop_at, 3):
            _area, _s, b, kind, vb, vc = heapq.heappop(self.heap)
            c = int(self.nxt[b]) if self.alive[b] else -1
            if c < 0 or self._stale(b, c, vb, vc):
                continue
            if kind == "v":
                self._remove_vertex(b)
            elif kind == "c":
                self._cut_vertex(b)
            else:
                self._collapse_edge(b, c)
        return Polygon(self.xy[self._ring_ids()])

    def retol(self, tol: float) -> None:
        """A new tolerance: every vertex is queued again (removals that failed may pass now)."""
        self.tol = tol
        self.heap.clear()
        for i in np.flatnonzero(self.alive):
            self._push(int(i))

    def _ring_ids(self) -> list[int]:
        start = int(np.flatnonzero(self.alive)[0])
        ids, i = [start], int(self.nxt[start])
        while i != start:
            ids.append(i)
            i = int(self.nxt[i])
        return ids

    def _unlink(self, a: int, b: int, c: int) -> None:
        """Drop vertex b from the ring a-b-c and queue the removals around the new edge a-c."""
        self.alive[b] = False
        self.nxt[a], self.prv[c] = c, a
        self.count -= 1
        for v in (a, c):
            self.version[v] += 1
        for v in (int(self.prv[a]), a, c):
            self._push(v)

    def _remove_vertex(self, b: int) -> None:
        a, c = int(self.prv[b]), int(self.nxt[b])
        pa, pc = self.xy[a], self.xy[c]
        if self.prv[a] == c:  # a triangle: never
            return
        # Not a spike back along the neighbouring edges.
        if not self._within([(pa, pc)]) or self._crosses([(pa, pc)], {int(self.prv[a]), a, b, c}):
            return
        self._unlink(a, b, c)

    def _cut_vertex(self, b: int) -> None:
        """Drop convex vertex b, cutting the triangle a-b-c off: only if every reference vertex
        near it that the cut leaves outside lies within `inward` of the new edge a-c."""
        a, c = int(self.prv[b]), int(self.nxt[b])
        pa, pb, pc = self.xy[a], self.xy[b], self.xy[c]
        if self.prv[a] == c:
            return
        lo = np.minimum(np.minimum(pa, pb), pc) - self.inward
        hi = np.maximum(np.maximum(pa, pb), pc) + self.inward
        r = self.ref_a
        near = r[np.all((r >= lo) & (r <= hi), axis=1)]
        if near.size:
            e = pc - pa
            outside = (e[0] * (near[:, 1] - pa[1]) - e[1] * (near[:, 0] - pa[0])) < 0  # right of a → c
            q = near[outside]
            if q.size:
                t = np.clip((q - pa) @ e / max(float(e @ e), 1e-18), 0.0, 1.0)
                d = np.hypot(*(q - (pa + t[:, None] * e)).T)
                if float(d.max()) > self.inward:
                    return
        if self._crosses([(pa, pc)], {int(self.prv[a]), a, b, c}):
            return
        self._unlink(a, b, c)

    def _collapse_edge(self, b: int, c: int) -> None:
        a, d = int(self.prv[b]), int(self.nxt[c])
        x = _meet(self.xy[a], self.xy[b], self.xy[d], self.xy[c])
        if x is None:
            return
        if _height(self.xy[b], self.xy[c], x) > self.tol:
            return
        parts = [(self.xy[b], x), (x, self.xy[c])]
        if not self._within(parts):
            return
        if self._crosses([(self.xy[a], x), (x, self.xy[d])], {int(self.prv[a]), a, b, c, d}):
            return
        xid = self.used
        self.used += 1
        self.xy[xid] = x  # after the checks: parts above hold views of xy rows
        self.alive[xid] = True
        self.nxt[xid], self.prv[xid] = d, a
        self.alive[b] = self.alive[c] = False
        self.nxt[a], self.prv[d] = xid, xid
        self.count -= 1
        for v in (a, d):
            self.version[v] += 1
        for v in (int(self.prv[a]), a, xid, d):
            self._push(v)


def _height(p: NDArray[np.float64], q: NDArray[np.float64], x: NDArray[np.float64]) -> float:
    """Distance of x from the line p-q."""
    return abs(_cross(p, q, x)) / max(float(np.hypot(*(q - p))), 1e-12)


def _meet(
    pa: NDArray[np.float64], pb: NDArray[np.float64], pd: NDArray[np.float64], pc: NDArray[np.float64]
) -> NDArray[np.float64] | None:
    """Where the ray a → b (beyond b) meets the ray d → c (beyond c), or None."""
    u, w = pb - pa, pc - pd
    det = u[0] * w[1] - u[1] * w[0]
    if abs(det) < _EPS:
        return None
    r = pc - pb
    s = (r[0] * w[1] - r[1] * w[0]) / det
    t = (r[0] * u[1] - r[1] * u[0]) / det
    if s <= 0 or t <= 0:
        return None
    return pb + s * u


def _segments_meet(
    q1: NDArray[np.float64], q2: NDArray[np.float64], p1: NDArray[np.float64], p2: NDArray[np.float64]
) -> NDArray[np.bool_]:
    """Whether segment q1-q2 meets each segment p1[i]-p2[i] (touching counts)."""
    def orient2(a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64]) -> NDArray[np.float64]:
        return (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0])

    o1 = orient2(q1, q2, p1)
    o2 = orient2(q1, q2, p2)
    o3 = orient2(p1, p2, q1)
    o4 = orient2(p1, p2, q2)
    eps = 1e-14
    proper = (o1 * o2 <= eps) & (o3 * o4 <= eps)
    # Collinear segments: they meet only if their bounding boxes overlap.
    col = (np.abs(o1) <= eps) & (np.abs(o2) <= eps)
    lo, hi = np.minimum(p1, p2), np.maximum(p1, p2)
    qlo, qhi = np.minimum(q1, q2), np.maximum(q1, q2)
    box = np.all((lo <= qhi + 1e-12) & (qlo <= hi + 1e-12), axis=1)
    return np.where(col, box, proper & box)
