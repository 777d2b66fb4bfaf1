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
        (self.ex0, self.ey0, self.ex1, self.ey1, self.part_lo, self.part_hi, self.part_box,
         self.chunk_lo, self.chunk_hi, self.chunk_box, self.cell_start, self.cell_chunk,
         self.row_start, self.row_edge, self.gx0, self.gy0, self.cell, self.nx,
         self.ny) = _kernels().index_build(
            np.ascontiguousarray(xy, dtype=np.float64),
            np.ascontiguousarray(ring_of, dtype=np.int64),
            np.ascontiguousarray(ring_part, dtype=np.int64), len(parts), self.cap, _CHUNK,
            _MAX_CELLS)

    def distances(self, pts: NDArray[np.float64], offsets: NDArray[np.int64],
                  cap: float | NDArray[np.float64] | None = None, floor: float = -1.0
                  ) -> NDArray[np.float64]:
        """Distance (m) of each polyline pts[offsets[k]:offsets[k + 1]] (x, y columns; one
        vertex = a point) to the nearest polygon where it is <= the cap (the index's, or a
        smaller one per polyline); inf beyond. With `floor` >= 0, a polyline's scan stops at
        the first distance <= floor (its value is then <= floor but not necessarily the
        least): for answers compared only with thresholds >= floor."""
        out = np.empty(len(offsets) - 1)
        if not len(out):
            return out
        caps = np.full(len(out), self.cap) if cap is None else \
            np.minimum(np.broadcast_to(np.asarray(cap, dtype=np.float64), out.shape), self.cap)
        _kernels().polyline_distances(
            np.ascontiguousarray(pts[:, :2], dtype=np.float64),
            np.ascontiguousarray(offsets, dtype=np.int64), np.ascontiguousarray(caps),
            float(floor), self.ex0, self.ey0, self.ex1, self.ey1, self.chunk_box,
            self.chunk_lo, self.chunk_hi, self.cell_start, self.cell_chunk, self.part_box,
            self.part_lo, self.part_hi, self.gx0, self.gy0, self.cell, self.nx, self.ny, out)
        return out

    def point_distances(self, xy: NDArray[np.float64],
                        cap: float | NDArray[np.float64] | None = None, floor: float = -1.0
                        ) -> NDArray[np.float64]:
        """`distances` of single points."""
        return self.distances(xy, np.arange(len(xy) + 1, dtype=np.int64), cap, floor)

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
