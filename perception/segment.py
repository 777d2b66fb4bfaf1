"""Occupied cells → objects → polygons.

Segmentation ("components", the default): rasterise the occupied cells, morphological closing
with a (2r+1)² square, r = round(merge_gap_m / (2·cell_size_m)), which fills gaps of up to
merge_gap_m between cells of one object (ring gaps on the dock top, a buoy's shadowed middle)
but not the 3.2 m dock bays; then 8-connected component labelling (scipy.ndimage.label).
"dbscan": open3d DBSCAN over occupied cell centres with eps = merge_gap_m + 1.5·cell_size_m,
min_points = 1, then the same closing per cluster.

Polygon of one object: the union of its cells (each cell is its centre grown by half a cell),
built from one box per horizontal run of cells (shapely.union_all), holes dropped — an enclosed
pocket is unreachable for a planner anyway; small objects are then completed for occlusion.
The simplified polygon is Douglas–Peucker (shapely simplify, preserve_topology=True), by
default conservative (see simplify): it contains the raw outline and lies within
simplify_tolerance_m of it (Hausdorff).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy import ndimage
from shapely.geometry import Polygon

from perception.grid import OccupiedCells
from perception.params import PerceptionParams

_EIGHT = np.ones((3, 3), bool)


@dataclass(frozen=True)
class Segment:
    """One object: its filled cells (after closing) and its occupied cells' records."""

    cells_ix: NDArray[np.int64]
    cells_iy: NDArray[np.int64]
    n_occupied: int
    n_hits: int
    first_ns: int
    last_ns: int
    view_x: float = 0.0
    view_y: float = 0.0


def persistent_cells(cells: OccupiedCells, params: PerceptionParams) -> OccupiedCells:
    """The persistence test. A cell is occupied when the evidence summed over the square window
    of half-width support_radius_m around it is ≥ occupied_evidence (and it has evidence
    itself). A window, not a single cell, because a flat dock top is sampled by sparse lidar
    rings that rarely hit one 0.2 m cell twice, while spray is sparse *and* unrepeated.
    support_radius_m = 0 tests each cell alone."""
    if len(cells) == 0:
        return cells
    k = int(round(params.support_radius_m / params.cell_size_m))
    thr = np.float32(params.occupied_evidence)
    if k == 0:
        return cells.subset(cells.evidence >= thr)
    x0, y0 = int(cells.ix.min()) - k, int(cells.iy.min()) - k
    shape = (int(cells.ix.max()) - x0 + k + 1, int(cells.iy.max()) - y0 + k + 1)
    ev = np.zeros(shape, np.float32)
    cx, cy = cells.ix - x0, cells.iy - y0
    ev[cx, cy] = cells.evidence
    # Box sum via a 2-D cumulative sum (exact, O(cells of the raster)).
    cs = np.zeros((shape[0] + 1, shape[1] + 1), np.float64)
    cs[1:, 1:] = ev.cumsum(0).cumsum(1)
    a0, a1 = np.maximum(cx - k, 0), np.minimum(cx + k + 1, shape[0])
    b0, b1 = np.maximum(cy - k, 0), np.minimum(cy + k + 1, shape[1])
    win = cs[a1, b1] - cs[a0, b1] - cs[a1, b0] + cs[a0, b0]
    return cells.subset(win >= thr - 1e-4)


def closing_radius_cells(params: PerceptionParams) -> int:
    return int(round(params.merge_gap_m / (2.0 * params.cell_size_m)))


def segment_cells(cells: OccupiedCells, params: PerceptionParams) -> list[Segment]:
    """Group occupied cells into objects (see module docstring). Deterministic order:
    by the smallest (ix, iy) key in raster order."""
    if len(cells) == 0:
        return []
    r = closing_radius_cells(params)
    if params.segmentation == "dbscan":
        labels_occ = _dbscan_labels(cells, params)
    else:
        labels_occ = None
    pad = r + 1
    x0 = int(cells.ix.min()) - pad
    y0 = int(cells.iy.min()) - pad
    shape = (int(cells.ix.max()) - x0 + pad + 1, int(cells.iy.max()) - y0 + pad + 1)
    cx = cells.ix - x0
    cy = cells.iy - y0
    segments: list[Segment] = []
    if labels_occ is None:
        mask = np.zeros(shape, bool)
        mask[cx, cy] = True
        closed = ndimage.binary_closing(mask, structure=np.ones((2 * r + 1,) * 2, bool)) if r else mask
        closed |= mask
        lab, n = ndimage.label(closed, structure=_EIGHT)
        occ_lab = lab[cx, cy]
        fx, fy = np.nonzero(closed)
        fill_lab = lab[fx, fy]
        groups = [(fill_lab, fx, fy, occ_lab, np.arange(1, n + 1))]

    else:
        groups = []
        # Per DBSCAN cluster: close within its own bounding raster.
        for lab_id in np.unique(labels_occ):
            sel = labels_occ == lab_id
            m = np.zeros(shape, bool)
            m[cx[sel], cy[sel]] = True
            if r:
                sl = _bbox_slices(cx[sel], cy[sel], pad, shape)
                sub = ndimage.binary_closing(m[sl], structure=np.ones((2 * r + 1,) * 2, bool))
                m[sl] |= sub
            fx, fy = np.nonzero(m)
            occ = np.where(sel, 1, 0)
            groups.append((np.ones(fx.shape[0], np.int64), fx, fy, occ, np.array([1])))
    for fill_lab, fx, fy, occ_lab, ids in groups:
        f_order = np.argsort(fill_lab, kind="stable")
        f_bounds = np.searchsorted(fill_lab[f_order], np.concatenate([ids, [ids[-1] + 1]]))
        o_order = np.argsort(occ_lab, kind="stable")
        o_bounds = np.searchsorted(occ_lab[o_order], np.concatenate([ids, [ids[-1] + 1]]))
        for k in range(len(ids)):
            fsel = f_order[f_bounds[k] : f_bounds[k + 1]]
            osel = o_order[o_bounds[k] : o_bounds[k + 1]]
            if osel.size < params.min_object_cells or osel.size == 0:
                continue
            n_hits = int(cells.hits[osel].sum())
            if n_hits < params.min_object_hits:
                continue
            segments.append(
                Segment(
                    cells_ix=fx[fsel].astype(np.int64) + x0,
                    cells_iy=fy[fsel].astype(np.int64) + y0,
                    n_occupied=int(osel.size),
                    n_hits=n_hits,
                    first_ns=int(cells.first_ns[osel].min()),
                    last_ns=int(cells.last_ns[osel].max()),
                    view_x=float(cells.view_x[osel].sum()),
                    view_y=float(cells.view_y[osel].sum()),
                )
            )
    segments.sort(key=lambda s: (int(s.cells_ix.min()), int(s.cells_iy.min())))
    return segments


def _bbox_slices(x: NDArray, y: NDArray, pad: int, shape: tuple[int, int]) -> tuple[slice, slice]:
    return (
        slice(max(int(x.min()) - pad, 0), min(int(x.max()) + pad + 1, shape[0])),
        slice(max(int(y.min()) - pad, 0), min(int(y.max()) + pad + 1, shape[1])),
    )


def _dbscan_labels(cells: OccupiedCells, params: PerceptionParams) -> NDArray[np.int64]:
    import open3d as o3d  # heavy import, only for this option

    c = params.cell_size_m
    xyz = np.column_stack([(cells.ix + 0.5) * c, (cells.iy + 0.5) * c, np.zeros(len(cells))])
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz.astype(np.float64)))
    eps = params.merge_gap_m + 1.5 * c
    return np.asarray(pcd.cluster_dbscan(eps=eps, min_points=1), dtype=np.int64)


def cells_polygon(ix: NDArray[np.int64], iy: NDArray[np.int64], cell_size_m: float) -> Polygon:
    """Outline of the union of cells (ix, iy), holes dropped. One box per horizontal run;
    boxes are grown by 1e-4 cell so that diagonal neighbours join into one polygon."""
    order = np.lexsort((ix, iy))
    x, y = ix[order], iy[order]
    brk = np.ones(x.shape[0], bool)
    brk[1:] = (y[1:] != y[:-1]) | (x[1:] != x[:-1] + 1)
    starts = np.flatnonzero(brk)
    ends = np.concatenate([starts[1:], [x.shape[0]]]) - 1
    c = cell_size_m
    eps = 1e-4 * c
    boxes = shapely.box(
        x[starts] * c - eps, y[starts] * c - eps, (x[ends] + 1) * c + eps, (y[starts] + 1) * c + eps
    )
    union = shapely.union_all(boxes)
    if union.geom_type != "Polygon":  # cannot happen for 8-connected cells; be safe anyway
        union = union.convex_hull
    return Polygon(union.exterior)


def complete_occlusion(poly: Polygon, seg: Segment, params: PerceptionParams) -> Polygon:
    """Occlusion completion of a small object (longest side of its bounding box ≤
    small_object_max_m). A lidar sees only the near surface of an object, and small maritime
    objects (buoys, cans, markers) are round. The outline is swept away from the sensor along
    the mean view direction u of its returns so that it becomes as deep as the circle through
    what was seen: with w the width across u and d the depth along u, both less one cell (the
    half-cell growth on each side), a visible arc narrower than a half-circle (d < w/2) has
    radius r = (w²/4 + d²) / 2d (chord and sagitta) and the sweep is 2r − d; otherwise the sweep
    is w − d (as deep as wide). The sweep is capped at the measured width + one cell. A
    half-disc swept by r covers its whole disc; an object seen all round (d ≈ w) is left alone.
    Returns convex_hull(P ∪ (P + sweep·u)). Skipped when the view directions cancel out
    (|Σ u| / hits < 0.1: no dominant side)."""
    if not params.occlusion_completion or seg.n_hits <= 0:
        return poly
    minx, miny, maxx, maxy = poly.bounds
    if max(maxx - minx, maxy - miny) > params.small_object_max_m:
        return poly
    vx, vy = seg.view_x, seg.view_y
    norm = float(np.hypot(vx, vy))
    if norm < 0.1 * seg.n_hits:
        return poly
    ux, uy = vx / norm, vy / norm
    ring = np.asarray(poly.exterior.coords)
    c = params.cell_size_m
    w = max(float(np.ptp(ring[:, 0] * -uy + ring[:, 1] * ux)) - c, 0.0)
    d = max(float(np.ptp(ring[:, 0] * ux + ring[:, 1] * uy)) - c, 0.0)
    if d < w / 2 and d > 0.25 * c:
        shift = 2.0 * (w * w / 4 + d * d) / (2 * d) - d
    else:
        shift = w - d
    shift = min(shift, w + c)
    if shift < 1e-3:
        return poly
    moved = ring + (ux * shift, uy * shift)
    return Polygon(shapely.convex_hull(shapely.multipoints(np.vstack([ring, moved]))).exterior)


def simplify(poly: Polygon, tolerance_m: float, *, outward: bool = True) -> Polygon:
    """Douglas–Peucker (shapely simplify, preserve_topology=True: never empties or
    self-intersects a polygon), Hausdorff distance to `poly` ≤ tolerance_m.

    outward=False: plain DP at tolerance_m (may cut up to tolerance_m into the raw outline).
    outward=True (conservative, the default for obstacles): DP at tolerance_m / 2, then the result
    is grown (mitre joins, limit 2; bevel joins if that overshoots) by δ, the largest distance
    of the raw outline (densified to 2 cm) outside it (δ ≤ tolerance_m / 2), so the simplified
    polygon contains the raw one and stays within tolerance_m of it."""
    if tolerance_m <= 0:
        return poly
    if not outward:
        return _dp(poly, tolerance_m)
    simp = _dp(poly, tolerance_m / 2)
    ring = shapely.get_coordinates(shapely.segmentize(poly.exterior, 0.02))
    outside = ~shapely.contains_xy(simp, ring[:, 0], ring[:, 1])
    if not outside.any():
        return simp
    delta = float(np.max(shapely.distance(shapely.points(ring[outside]), simp.exterior)))
    if delta <= 1e-9:
        return simp
    for join in ("mitre", "bevel"):
        grown = simp.buffer(delta + 1e-6, join_style=join, mitre_limit=2.0)
        if grown.geom_type == "Polygon" and (
            join == "bevel"
            or shapely.hausdorff_distance(grown, poly, densify=0.05) <= 0.98 * tolerance_m
        ):
            return Polygon(grown.exterior)
    return poly  # pragma: no cover - a buffer of a polygon is a polygon


def _dp(poly: Polygon, tolerance_m: float) -> Polygon:
    out = poly.simplify(tolerance_m, preserve_topology=True)
    if out.geom_type != "Polygon" or out.is_empty:  # pragma: no cover - defensive
        return poly
    return Polygon(out.exterior)
