"""planner/clearance.py: distances to polygons equal GEOS's (shapely.distance) bit for bit
where they are within the cap, inf beyond; points, polylines, holes, multipolygons, boxes,
polygons of many vertices, and curves crossing or inside a polygon (distance 0)."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from numpy.typing import NDArray

from planner.clearance import EdgeIndex


def _polygons(rng: np.random.Generator) -> NDArray[np.object_]:
    out = []
    for i in range(60):
        c = rng.uniform(0, 100, 2)
        r = rng.uniform(0.3, 6)
        kind = i % 5
        if kind == 0:
            p = shapely.Point(*c).buffer(r, quad_segs=int(rng.integers(1, 8)))
        elif kind == 1:                                   # star-shaped, concave
            ang = np.sort(rng.uniform(0, 2 * np.pi, 12))
            rad = rng.uniform(0.3, 1, 12) * r
            p = shapely.Polygon(np.column_stack([c[0] + rad * np.cos(ang),
                                                 c[1] + rad * np.sin(ang)]))
        elif kind == 2:                                   # ring with a hole
            p = shapely.Point(*c).buffer(r).difference(shapely.Point(*c).buffer(r / 2))
        elif kind == 3:
            p = shapely.box(c[0], c[1], c[0] + r, c[1] + r / 3)
        else:                                             # many vertices (a perceived dock)
            p = shapely.Point(*c).buffer(r, quad_segs=64)
        if p.is_valid and not p.is_empty:
            out.append(p)
    out.append(shapely.MultiPolygon([shapely.box(120, 0, 125, 5), shapely.box(130, 0, 131, 50)]))
    return np.array(out, dtype=object)


def _reference(geoms: NDArray[np.object_], polys: NDArray[np.object_], cap: float
               ) -> NDArray[np.float64]:
    d = shapely.distance(geoms[:, None], polys[None, :]).min(axis=1)
    return np.where(d <= cap, d, np.inf)


@pytest.mark.parametrize("seed,cap", [(0, 5.0), (1, 1.515), (2, 12.0)])
def test_point_and_polyline_distances_equal_geos(seed: int, cap: float) -> None:
    rng = np.random.default_rng(seed)
    polys = _polygons(rng)
    idx = EdgeIndex(polys, cap)
    pts = rng.uniform(-5, 135, (3000, 2))
    ref = _reference(shapely.points(pts), polys, cap)
    got = idx.point_distances(pts)
    assert got.tobytes() == ref.tobytes()
    assert (ref == 0).sum() > 50 and ((ref > 0) & np.isfinite(ref)).sum() > 200 \
        and np.isinf(ref).sum() > 100
    lines, off = [], [0]
    for _ in range(1200):
        n = int(rng.integers(2, 12))
        p0 = rng.uniform(-5, 135, 2)
        line = np.vstack([p0, p0 + np.cumsum(rng.normal(0, rng.uniform(0.1, 8), (n - 1, 2)),
                                             axis=0)])
        lines.append(line)
        off.append(off[-1] + n)
    xy = np.vstack(lines)
    offsets = np.array(off, dtype=np.int64)
    ls = shapely.linestrings(xy, indices=np.repeat(np.arange(len(lines)), np.diff(offsets)))
    ref = _reference(ls, polys, cap)
    got = idx.distances(xy, offsets)
    assert got.tobytes() == ref.tobytes()
    assert (ref == 0).sum() > 50 and np.isfinite(ref).sum() > 300


def test_curve_inside_a_polygon_far_from_its_edges_is_at_distance_zero() -> None:
    dock = shapely.box(0, 0, 60, 40)
    idx = EdgeIndex(np.array([dock], dtype=object), 5.0)
    xy = np.array([[30.0, 20.0], [31.0, 20.5], [29.0, 19.0]])
    assert idx.distances(xy, np.array([0, 3])).tolist() == [0.0]
    assert idx.point_distances(xy[:1]).tolist() == [0.0]
    assert idx.point_distances(np.array([[70.0, 20.0]])).tolist() == [np.inf]
    assert idx.point_distances(np.array([[63.0, 20.0]])).tolist() == [3.0]


def test_no_polygons_and_no_queries() -> None:
    idx = EdgeIndex(np.empty(0, dtype=object), 5.0)
    assert idx.point_distances(np.array([[1.0, 2.0]])).tolist() == [np.inf]
    full = EdgeIndex(np.array([shapely.box(0, 0, 1, 1)], dtype=object), 5.0)
    assert full.distances(np.empty((0, 2)), np.array([0])).shape == (0,)
