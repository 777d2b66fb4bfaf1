"""Distances from polylines and points to a fixed set of polygons, as GEOS computes them, in
compiled loops (planner/_kernels.py `polyline_distances`).

The smoother asks, per waypoint, whether each of ~20 candidate curves keeps a clearance that
depends on the candidate and the tolerance tier, and for the pointwise tier the same of every
sample. With GEOS that is an STRtree `dwithin` query per check, after building a LineString per
curve. Here each curve's distance (up to a cap) is computed once, in one call for the batch, and
every tier compares it with its requirement: `dwithin(d)` is `distance <= d`, and the distance
is GEOS's own formula (segment to segment: 0 where they cross, else the least of the four
point-to-segment distances; 0 for a curve inside a polygon), so the answers are the same
(tests/test_clearance.py compares values bit for bit with shapely.distance).

`EdgeIndex` holds the polygons' ring edges in chunks of ≤ `_CHUNK` consecutive edges with their
boxes, registered in a uniform grid of cells (≥ the cap, at most `_MAX_CELLS` per axis), and
the polygon parts' boxes for the inside test.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from numpy.typing import NDArray

from planner._jit import kernels as _kernels

_CHUNK = 8            # ring edges per chunk (one box)
_MAX_CELLS = 256      # grid cells per axis at most


class EdgeIndex:
    def __init__(self, polys: NDArray[np.object_], cap_m: float) -> None:
        self.cap = float(cap_m)
        parts = shapely.get_parts(np.asarray(polys, dtype=object)) if len(polys) else \
            np.empty(0, dtype=object)
        rings, ring_part = shapely.get_rings(parts, return_index=True)
        xy, ring_of = shapely.get_coordinates(rings, return_index=True)
        # edges: consecutive vertices of one ring (rings are closed)
        same = ring_of[1:] == ring_of[:-1]
        a = np.flatnonzero(same)
        self.ex0 = np.ascontiguousarray(xy[a, 0])
        self.ey0 = np.ascontiguousarray(xy[a, 1])
        self.ex1 = np.ascontiguousarray(xy[a + 1, 0])
        self.ey1 = np.ascontiguousarray(xy[a + 1, 1])
        edge_ring = ring_of[a]
        edge_part = ring_part[edge_ring] if len(a) else np.empty(0, np.int64)
        n_parts = len(parts)
        # the edges of a part are contiguous (rings come part by part)
        self.part_lo = np.searchsorted(edge_part, np.arange(n_parts)).astype(np.int64)
        self.part_hi = np.searchsorted(edge_part, np.arange(n_parts), side="right").astype(
            np.int64)
        self.part_box = np.ascontiguousarray(shapely.bounds(parts).reshape(-1, 4)) \
            if n_parts else np.empty((0, 4))
        # chunks of <= _CHUNK consecutive edges of one ring
        if len(a):
            ring_first = np.r_[True, edge_ring[1:] != edge_ring[:-1]]
            start = np.flatnonzero(ring_first)
            k_in = np.arange(len(a)) - np.repeat(start, np.diff(np.r_[start, len(a)]))
            new_chunk = ring_first | (k_in % _CHUNK == 0)
            lo = np.flatnonzero(new_chunk)
            hi = np.r_[lo[1:], len(a)]
            bx0 = np.minimum(self.ex0, self.ex1)
            bx1 = np.maximum(self.ex0, self.ex1)
            by0 = np.minimum(self.ey0, self.ey1)
            by1 = np.maximum(self.ey0, self.ey1)
            box = np.stack([np.minimum.reduceat(bx0, lo), np.minimum.reduceat(by0, lo),
                            np.maximum.reduceat(bx1, lo), np.maximum.reduceat(by1, lo)],
                           axis=1)
        else:
            lo = hi = np.empty(0, np.int64)
            box = np.empty((0, 4))
        self.chunk_lo = lo.astype(np.int64)
        self.chunk_hi = hi.astype(np.int64)
        self.chunk_box = np.ascontiguousarray(box)
        # uniform grid over the chunk boxes
        if len(box):
            x0, y0 = float(box[:, 0].min()), float(box[:, 1].min())
            x1, y1 = float(box[:, 2].max()), float(box[:, 3].max())
        else:
            x0 = y0 = 0.0
            x1 = y1 = 1.0
        span = max(x1 - x0, y1 - y0, 1e-9)
        self.cell = max(self.cap, 1.0, span / _MAX_CELLS)
        self.gx0, self.gy0 = x0, y0
        self.nx = int(math.floor((x1 - x0) / self.cell)) + 1
        self.ny = int(math.floor((y1 - y0) / self.cell)) + 1
        ix0 = np.floor((box[:, 0] - x0) / self.cell).astype(np.int64)
        ix1 = np.floor((box[:, 2] - x0) / self.cell).astype(np.int64)
        iy0 = np.floor((box[:, 1] - y0) / self.cell).astype(np.int64)
        iy1 = np.floor((box[:, 3] - y0) / self.cell).astype(np.int64)
        wx, wy = ix1 - ix0 + 1, iy1 - iy0 + 1
        per = wx * wy
        ch = np.repeat(np.arange(len(box)), per)
        j = np.arange(len(ch)) - np.repeat(np.cumsum(per) - per, per)
        cx = ix0[ch] + j // wy[ch]
        cy = iy0[ch] + j % wy[ch]
        cid = cx * self.ny + cy
        order = np.argsort(cid, kind="stable")
        self.cell_chunk = np.ascontiguousarray(ch[order].astype(np.int64))
        self.cell_start = np.searchsorted(cid[order], np.arange(self.nx * self.ny + 1)).astype(
            np.int64)
        # grid rows: every edge in each row its y-range spans (the inside test's ray)
        r0 = np.floor((np.minimum(self.ey0, self.ey1) - y0) / self.cell).astype(np.int64)
        r1 = np.floor((np.maximum(self.ey0, self.ey1) - y0) / self.cell).astype(np.int64)
        span_r = r1 - r0 + 1
        edge = np.repeat(np.arange(len(r0)), span_r)
        row = r0[edge] + np.arange(len(edge)) - np.repeat(np.cumsum(span_r) - span_r, span_r)
        order = np.argsort(row, kind="stable")
        self.row_edge = np.ascontiguousarray(edge[order].astype(np.int64))
        self.row_start = np.searchsorted(row[order], np.arange(self.ny + 1)).astype(np.int64)

    def distances(self, pts: NDArray[np.float64], offsets: NDArray[np.int64]
                  ) -> NDArray[np.float64]:
        """Distance (m) of each polyline pts[offsets[k]:offsets[k + 1]] (x, y columns; one
        vertex = a point) to the nearest polygon where it is <= the cap; inf beyond."""
        out = np.empty(len(offsets) - 1)
        if not len(out):
            return out
        _kernels().polyline_distances(
            np.ascontiguousarray(pts[:, :2], dtype=np.float64),
            np.ascontiguousarray(offsets, dtype=np.int64), self.cap, self.ex0, self.ey0,
            self.ex1, self.ey1, self.chunk_box, self.chunk_lo, self.chunk_hi, self.cell_start,
            self.cell_chunk, self.part_box, self.part_lo, self.part_hi, self.gx0, self.gy0,
            self.cell, self.nx, self.ny, out)
        return out

    def point_distances(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """`distances` of single points."""
        return self.distances(xy, np.arange(len(xy) + 1, dtype=np.int64))

    def hits(self, pts: NDArray[np.float64], offsets: NDArray[np.int64],
             active: NDArray[np.bool_], out: NDArray[np.bool_]) -> None:
        """out[k] |= polyline k (active, >= 2 vertices) meets the polygons: a segment meets a
        ring edge, or it lies inside (floating-point orientation tests: the answer can differ
        from GEOS's exact one only for a curve within rounding error of touching). The
        polygons must be disjoint (one valid polygon or multipolygon: a B′)."""
        if len(offsets) < 2:
            return
        _kernels().polyline_hits(
            np.ascontiguousarray(pts[:, :2], dtype=np.float64),
            np.ascontiguousarray(offsets, dtype=np.int64), np.ascontiguousarray(active),
            self.ex0, self.ey0, self.ex1, self.ey1, self.chunk_box, self.chunk_lo,
            self.chunk_hi, self.cell_start, self.cell_chunk, self.row_start, self.row_edge,
            self.gx0, self.gy0, self.cell, self.nx, self.ny, out)

    def inside(self, xy: NDArray[np.float64], out: NDArray[np.bool_]) -> None:
        """out[k] |= point k is inside the (disjoint) polygons (on a ring: either way)."""
        if not len(xy):
            return
        _kernels().points_inside(np.ascontiguousarray(xy[:, :2], dtype=np.float64), self.ex0,
                                 self.ey0, self.ex1, self.ey1, self.row_start, self.row_edge,
                                 self.gy0, self.cell, self.ny, out)
