"""Occupied cells → objects → polygons.

Segmentation ("components", the default): rasterise the occupied cells, morphological closing
with a (2r+1)² square, r = round(merge_gap_m / (2·cell_size_m)), which fills gaps of up to
merge_gap_m between cells of one object (ring gaps on the dock top, a buoy's shadowed middle)
but not the 3.2 m dock bays; then 8-connected component labelling (scipy.ndimage.label).
"dbscan": open3d DBSCAN over occupied cell centres with eps = merge_gap_m + 1.5·cell_size_m,
min_points = 1, then the same closing per cluster.

Polygon of one object: the union of its cells (each cell is its centre grown by half a cell),
built from one box per horizontal run of cells (shapely.union_all), holes dropped — an enclosed
pocket is unreachable for a planner anyway — or, with edge_fit, the fitted-cell outline
(fitted_cells_polygon: boundary cells cut back to their returns); small objects are then
completed for occlusion, large ones (longer than small_object_max_m) are face fitted
(perception.faces).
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

from perception.grid import OccupiedCells, cell_keys
from perception.outline import outward_simplify
from perception.params import PerceptionParams

_EIGHT = np.ones((3, 3), bool)
_HIDDEN_COS = 0.5
"""A cell side counts as facing away from the sensor when the mean view direction of the
cell's returns is within 60° of the side's outward normal."""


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
    extent: NDArray[np.float32] | None = None
    """(M, 8) per filled cell: lo_x, hi_x, lo_y, hi_y of its returns as offsets (m) from the
    cell's lower-left corner, the sums of its returns' unit view directions (x, y), its number
    of returns and the sum of their horizontal ranges (m); NaN for cells filled by the closing
    (no returns of their own)."""
    support: NDArray[np.float32] | None = None
    """(M, 8, 2) per filled cell: its support points (perception.grid), offsets from the
    cell's corner; NaN for cells filled by the closing."""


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
    occ_keys = cell_keys(cells.ix, cells.iy)
    occ_order = np.argsort(occ_keys)
    occ_sorted = occ_keys[occ_order]
    occ_ext = np.column_stack(
        [cells.lo_x, cells.hi_x, cells.lo_y, cells.hi_y, cells.view_x, cells.view_y,
         cells.hits.astype(np.float32), cells.range_sum]
    ).astype(np.float32)

    def records(ix: NDArray[np.int64], iy: NDArray[np.int64]) -> tuple[NDArray, NDArray]:
        """Per-cell extent (M, 8) and support (M, 8, 2) records, NaN where not occupied."""
        k = cell_keys(ix, iy)
        pos = np.minimum(np.searchsorted(occ_sorted, k), occ_sorted.shape[0] - 1)
        found = occ_sorted[pos] == k
        j = occ_order[pos]
        ext = np.where(found[:, None], occ_ext[j], np.nan).astype(np.float32)
        sup = np.where(found[:, None, None], cells.support[j], np.nan).astype(np.float32)
        return ext, sup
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
            if params.unrepeated_returns_test and unrepeated_returns(
                n_hits, int(osel.size), float(cells.range_sum[osel].sum()), params
            ):
                continue
            ext, sup = records(fx[fsel].astype(np.int64) + x0, fy[fsel].astype(np.int64) + y0)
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
                    extent=ext,
                    support=sup,
                )
            )
    segments.sort(key=lambda s: (int(s.cells_ix.min()), int(s.cells_iy.min())))
    return segments


def unrepeated_returns(n_hits: int, n_cells: int, range_sum_m: float, params: PerceptionParams) -> bool:
    """True when an object's occupied cells hold on average fewer returns than one ring
    crossing of a solid surface leaves in a cell at the object's mean horizontal range r̄:
    cell_size_m / (r̄ · lidar_azimuth_step_deg) (≥ 1 return). A surface seen for confirm_s is
    crossed by a ring scan after scan and piles up many times that; single returns that never
    repeated in place (airborne spray the vessel closes in on, unseen under its lowest beams)
    do not. Far objects (beyond ~29 m at 0.4°, 0.2 m cells) are never dropped by it: there one
    crossing leaves at most one return per cell."""
    if n_hits <= 0 or n_cells <= 0:
        return False
    mean_range = max(range_sum_m / n_hits, 1e-6)
    per_crossing = params.cell_size_m / (mean_range * np.radians(params.lidar_azimuth_step_deg))
    return n_hits / n_cells < max(per_crossing, 1.0)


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


def fitted_cells_polygon(
    seg: Segment,
    cell_size_m: float,
    *,
    margin_m: float,
    hidden_margin_m: float | None = None,
    guard_m: float = 0.0,
    diagonal_cuts: bool = True,
    hidden_extension_m: float = 0.0,
) -> Polygon:
    """Outline of a segment's cells with sub-cell edge placement ("edge fitting").

    Every filled cell is a box; on each of its four sides whose 4-neighbour is not filled (a
    boundary side) the box is cut back from the cell edge to the bounding box of the cell's
    returns grown by margin_m (never beyond the cell) unless the side faces away from the
    sensor (the mean view direction of the cell's returns within 60° of the side's outward
    normal: the returns are on the top near an edge that was not seen, so the true edge may lie
    beyond them); such sides are grown by hidden_margin_m (default one cell: not cut). Interior sides stay at the cell edge,
    so neighbouring boxes still meet. A cell filled by the closing (no returns of its own) takes
    the outermost extent of the cells with returns in its 3 × 3 neighbourhood (full cell if
    none) in absolute coordinates, and is left out when that lies beyond it. The outline therefore follows the returns to within margin_m (+ the slant of a wall
    across one cell) instead of overshooting them by up to one cell, and it still contains every
    return kept in the grid, grown by margin_m. Falls back to cells_polygon when the cut boxes
    do not form one polygon (a chain of cells touching only at cut corners), holes dropped."""
    if seg.extent is None:
        return cells_polygon(seg.cells_ix, seg.cells_iy, cell_size_m)
    c = float(cell_size_m)
    ix, iy = seg.cells_ix, seg.cells_iy
    x0, y0 = int(ix.min()) - 2, int(iy.min()) - 2
    shape = (int(ix.max()) - x0 + 3, int(iy.max()) - y0 + 3)
    cx, cy = ix - x0, iy - y0
    filled = np.zeros(shape, bool)
    filled[cx, cy] = True
    e = seg.extent
    have = np.isfinite(e[:, 0])
    m = float(margin_m)
    hm = float(c if hidden_margin_m is None else hidden_margin_m)
    corner = np.stack([ix * c, iy * c]).astype(np.float64)  # (2, M) lower-left corners
    # Returns' box in absolute coordinates, grown by hidden_margin_m on sides facing away from
    # the sensor (the mean unit view direction leaves through the side: its component along the
    # side's outward normal > _HIDDEN_COS) and by margin_m on the others (seen or grazed).
    v = e[:, 4:6].T / np.maximum(np.hypot(e[:, 4], e[:, 5]), 1e-9)
    lo_a = corner + e[:, [0, 2]].T - np.where(-v < _HIDDEN_COS, m, hm)
    hi_a = corner + e[:, [1, 3]].T + np.where(v < _HIDDEN_COS, m, hm)
    # Cells without returns (filled by the closing): the outermost box of their neighbours
    # with returns, in absolute coordinates (3 x 3 neighbourhood).
    lo = np.full((2, *shape), np.inf)
    hi = np.full((2, *shape), -np.inf)
    lo[:, cx[have], cy[have]] = lo_a[:, have]
    hi[:, cx[have], cy[have]] = hi_a[:, have]
    lo_n = ndimage.minimum_filter(lo, size=(1, 3, 3), mode="constant", cval=np.inf)[:, cx, cy]
    hi_n = ndimage.maximum_filter(hi, size=(1, 3, 3), mode="constant", cval=-np.inf)[:, cx, cy]
    lo_a = np.where(have, lo_a, np.where(np.isfinite(lo_n), lo_n, -np.inf))
    hi_a = np.where(have, hi_a, np.where(np.isfinite(hi_n), hi_n, np.inf))
    left = ~filled[cx - 1, cy]
    right = ~filled[cx + 1, cy]
    down = ~filled[cx, cy - 1]
    up = ~filled[cx, cy + 1]
    eps = 1e-4 * c
    bx0 = np.where(left, np.maximum(lo_a[0], corner[0]), corner[0]) - eps
    bx1 = np.where(right, np.minimum(hi_a[0], corner[0] + c), corner[0] + c) + eps
    by0 = np.where(down, np.maximum(lo_a[1], corner[1]), corner[1]) - eps
    by1 = np.where(up, np.minimum(hi_a[1], corner[1] + c), corner[1] + c) + eps
    if hidden_extension_m > 0:
        # Boundary sides of cells with returns that face away from the sensor: the true edge
        # was not seen and may lie beyond the cell (the far edge of a dock top at grazing
        # incidence); extend the box past the cell edge.
        hx = np.where(have, hidden_extension_m, 0.0)
        bx0 = np.where(left & (-v[0] > _HIDDEN_COS), bx0 - hx, bx0)
        bx1 = np.where(right & (v[0] > _HIDDEN_COS), bx1 + hx, bx1)
        by0 = np.where(down & (-v[1] > _HIDDEN_COS), by0 - hx, by0)
        by1 = np.where(up & (v[1] > _HIDDEN_COS), by1 + hx, by1)
    # A closing-filled cell beyond its neighbours' returns on a boundary side is left out.
    keep = (bx1 > bx0 + 2 * eps) & (by1 > by0 + 2 * eps)
    boxes = shapely.box(bx0, by0, bx1, by1)
    if seg.support is not None:
        boxes = _neighbour_hull_cut(boxes, seg, cx, cy, shape, have, left | right | down | up,
                                    corner, margin_m=m)
    union = shapely.union_all(boxes[keep])
    if seg.support is not None and diagonal_cuts and union.geom_type == "Polygon":
        cut_boxes = _diagonal_cuts(
            boxes, seg.support, corner, v, have, (left, right, down, up), margin_m=m, cell_size_m=c
        )[keep]
        plain = boxes[keep]
        # The corner cuts may split off thin parts (sparse returns on a dock top): give the
        # cells touching every piece but the largest their uncut box back (up to 4 rounds);
        # a piece still apart is joined to the largest by a 1 cm wide bridge (nothing that
        # was kept is dropped).
        for _ in range(4):
            cut = shapely.union_all(cut_boxes)
            if cut.geom_type == "Polygon":
                break
            parts = sorted(shapely.get_parts(cut), key=lambda g: -g.area)
            stray = shapely.union_all(parts[1:]).buffer(1e-3 * c)
            cut_boxes = np.where(shapely.intersects(cut_boxes, stray), plain, cut_boxes)
        else:
            cut = _bridge(cut)
        if cut.geom_type == "Polygon":
            union = cut
    full = cells_polygon(ix, iy, c)
    if guard_m > 0:
        # Never more than guard_m inside the cell union: returns between sample rays (corners
        # of a face seen at long range) may lie in a cut-away part of a cell.
        union = shapely.union(union, full.buffer(-guard_m, join_style="mitre"))
    if union.geom_type != "Polygon":
        union = _bridge(union)
    if union.geom_type != "Polygon":  # pragma: no cover - bridged parts form one polygon
        return full
    return Polygon(union.exterior)


def _bridge(geom: object) -> object:
    """Join every part of a multi-part geometry to its largest part by a 1 cm wide bridge
    along the shortest line between them (nothing that was kept is dropped)."""
    parts = sorted(shapely.get_parts(geom), key=lambda g: -g.area)
    bridges = shapely.buffer(shapely.shortest_line(parts[1:], parts[0]), 0.005, cap_style="square")
    return shapely.union_all([*parts, *bridges])


def _neighbour_hull_cut(
    boxes: NDArray,
    seg: Segment,
    cx: NDArray[np.int64],
    cy: NDArray[np.int64],
    shape: tuple[int, int],
    have: NDArray[np.bool_],
    boundary: NDArray[np.bool_],
    corner: NDArray[np.float64],
    *,
    margin_m: float,
) -> NDArray:
    """A boundary cell filled by the closing (no returns of its own: a step of the staircase
    a slanted face makes in the grid) keeps only the part of its box inside the convex hull of
    its 8 neighbours' support points grown by margin_m: the face runs between those returns."""
    sel = np.flatnonzero(~have & boundary)
    if sel.size == 0:
        return boxes
    assert seg.support is not None
    sup = np.full((*shape, seg.support.shape[1], 2), np.nan)
    sup[cx[have], cy[have]] = seg.support[have] + corner[:, have].T[:, None, :]
    offs = [(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1) if dx or dy]
    pts = np.stack([sup[cx[sel] + dx, cy[sel] + dy] for dx, dy in offs], axis=1)  # (k, 8, 8, 2)
    pts = pts.reshape(sel.size, -1, 2)
    ok = np.isfinite(pts[:, :, 0])
    rows = np.flatnonzero(ok.sum(axis=1) >= 3)
    if rows.size == 0:
        return boxes
    owner, which = np.nonzero(ok[rows])
    hulls = shapely.convex_hull(shapely.multipoints(pts[rows][owner, which], indices=owner))
    region = shapely.buffer(hulls, margin_m + 1e-6, quad_segs=2)
    out = boxes.copy()
    out[sel[rows]] = shapely.intersection(boxes[sel[rows]], region)
    return out


def _diagonal_cuts(
    boxes: NDArray,
    support: NDArray[np.float32],
    corner: NDArray[np.float64],
    view: NDArray[np.float64],
    have: NDArray[np.bool_],
    sides: tuple[NDArray[np.bool_], ...],
    *,
    margin_m: float,
    cell_size_m: float,
) -> NDArray:
    """Cut the corners of cell boxes along the four diagonals (45°, 135°, 225°, 315°): the box
    keeps {p : n·p ≤ max over the cell's returns of n·r + margin_m} for every diagonal n that
    leaves through a boundary side of the cell and neither points away from the sensor nor
    leaves through a boundary side that faces away from it (its edge was not seen). A straight face slanted across a cell is then followed to within a few cm instead
    of the cell's axis-aligned box (0.06 m over at the dock's 17° slant in 0.2 m cells)."""
    from perception.grid import SUPPORT_DIRS

    left, right, down, up = sides
    c = cell_size_m
    out = boxes.copy()
    for d in (1, 3, 5, 7):  # diagonal directions of SUPPORT_DIRS
        n = SUPPORT_DIRS[d]
        through = ((n[0] > 0) & right) | ((n[0] < 0) & left) | ((n[1] > 0) & up) | ((n[1] < 0) & down)
        hidden = (view[0] * n[0] + view[1] * n[1]) > _HIDDEN_COS
        # ... nor through a boundary side that faces away from the sensor (unseen edge).
        hidden |= ((n[0] > 0) & right & (view[0] > _HIDDEN_COS)) | (
            (n[0] < 0) & left & (-view[0] > _HIDDEN_COS)
        )
        hidden |= ((n[1] > 0) & up & (view[1] > _HIDDEN_COS)) | (
            (n[1] < 0) & down & (-view[1] > _HIDDEN_COS)
        )
        sel = np.flatnonzero(have & through & ~hidden)
        if sel.size == 0:
            continue
        h = np.einsum("kj,j->k", support[sel, d].astype(np.float64) + corner[:, sel].T, n) + margin_m
        # Half-plane n·p ≤ h as a square of side 4c whose outer edge lies on the line.
        t = np.array([-n[1], n[0]])
        base = h[:, None] * n  # (k, 2) point on the line
        mid = (corner[:, sel].T + 0.5 * c)
        base = base + ((mid - base) @ t)[:, None] * t  # foot of the cell centre on the line
        q = np.stack([base + 2 * c * t, base - 2 * c * t, base - 2 * c * t - 4 * c * n,
                      base + 2 * c * t - 4 * c * n], axis=1)
        out[sel] = shapely.intersection(out[sel], shapely.polygons(q))
    return out


def complete_occlusion(poly: Polygon, seg: Segment, params: PerceptionParams) -> Polygon:
    """Occlusion completion of a small object (longest side of its bounding box ≤
    small_object_max_m). A lidar sees only the near surface of an object, and small maritime
    objects (buoys, cans, markers) are round. The outline is swept away from the sensor along
    the mean view direction u of its returns so that it becomes as deep as the circle through
    what was seen: with w the width across u and d the depth along u, both less g (the
    growth of the outline beyond the returns), a visible arc narrower than a half-circle (d < w/2) has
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
    # Growth of the outline beyond the returns, both sides together: one cell for the cell
    # union (half a cell each side), 2 · edge_margin_m for a fitted outline.
    g = 2.0 * params.edge_margin_m if params.edge_fit else c
    w = max(float(np.ptp(ring[:, 0] * -uy + ring[:, 1] * ux)) - g, 0.0)
    d = max(float(np.ptp(ring[:, 0] * ux + ring[:, 1] * uy)) - g, 0.0)
    if d < w / 2 and d > 0.25 * c:
        shift = 2.0 * (w * w / 4 + d * d) / (2 * d) - d
    else:
        shift = w - d
    shift = min(shift, w + c)
    if shift < 1e-3:
        return poly
    moved = ring + (ux * shift, uy * shift)
    return Polygon(shapely.convex_hull(shapely.multipoints(np.vstack([ring, moved]))).exterior)


_WHITE_TAU_S = 0.05
"""A white GNSS (pose_correlation_s 0) is taken as Gauss-Markov with τ = half the 10 Hz fix
period: its mean over T then has the variance of the mean of T · 10 independent fixes."""


def pose_offset_sigma_m(seen_s: float, params: PerceptionParams) -> float:
    """Per-axis standard deviation (m) of the map offset of an object seen for seen_s seconds:
    the pose error averaged over that time. For a Gauss-Markov error (σ = pose_sigma_m,
    τ = pose_correlation_s) the variance of its mean over T is σ² · g(T/τ),
    g(x) = 2/x − 2(1 − e^(−x))/x² (1 at T = 0, ≈ 2τ/T for T ≫ τ)."""
    tau = max(params.pose_correlation_s, _WHITE_TAU_S)
    x = max(seen_s, 0.0) / tau
    g = 1.0 if x < 1e-6 else 2.0 / x - 2.0 * (1.0 - np.exp(-x)) / (x * x)
    return float(params.pose_sigma_m * np.sqrt(min(max(g, 0.0), 1.0)))


def pose_margin_m(seg: Segment, params: PerceptionParams) -> float:
    """How far the planning polygon of `seg` is grown: pose_margin_sigmas × the standard
    deviation of its map offset over the span its returns came from (params.pose_margin_sigmas)."""
    seen_s = max(seg.last_ns - seg.first_ns, 0) * 1e-9
    return params.pose_margin_sigmas * pose_offset_sigma_m(seen_s, params)


def with_pose_margin(poly: Polygon, seg: Segment, params: PerceptionParams) -> Polygon:
    """`poly` grown by pose_margin_m (a mitred buffer, bevelled beyond twice the margin: it
    covers the Minkowski sum with the disc and adds at most one vertex per sharp corner),
    holes dropped; unchanged below 1 mm."""
    m = pose_margin_m(seg, params)
    if m < 1e-3:
        return poly
    grown = poly.buffer(m, join_style="mitre", mitre_limit=2.0)
    if grown.geom_type != "Polygon" or grown.is_empty:  # pragma: no cover - a positive buffer is one polygon
        return poly
    return Polygon(grown.exterior)


def simplify(poly: Polygon, tolerance_m: float, *, outward: bool = True) -> Polygon:
    """Simplify an outline with Hausdorff distance to `poly` ≤ tolerance_m; the result is valid.

    outward=True (conservative, the default for obstacles): outward-only Visvalingam–Whyatt
    (perception.outline.outward_simplify: every removal adds area), so the result covers poly.
    outward=False: plain Douglas–Peucker (shapely simplify, preserve_topology=True), which may
    cut up to tolerance_m into the outline."""
    if tolerance_m <= 0:
        return poly
    if not outward:
        return _dp(poly, tolerance_m)
    return outward_simplify(_valid(poly), tolerance_m, free_fraction=1.0)[0]


def planning_polygon(raw: Polygon, params: PerceptionParams, *, large: bool) -> tuple[Polygon, float]:
    """The polygon the planner gets for one object: valid (shapely is_valid; a self-touching
    raw outline is first made valid), conservative (it covers the raw outline, which covers the
    returns) and simple: at most max_vertices_large (objects longer than small_object_max_m,
    e.g. the dock) or max_vertices_small vertices (a small object is first replaced by its
    convex hull, which covers it). perception.outline.outward_simplify: removals within half
    of simplify_tolerance_m always, then within simplify_tolerance_m down to the budget, the
    tolerance growing 1.25× at a time only if the budget is still not met.
    The roadmap's cost grows as O(N²) in the vertices (the paper's reason for decimating).
    simplify_outward=False: plain DP at the tolerance, grown until within budget.
    Returns the polygon and the bound on how far it reaches beyond the raw outline: the
    tolerance used (more than simplify_tolerance_m only when the budget needed it) plus, for
    a small object, how far its convex hull reaches beyond the raw outline."""
    raw = _valid(raw)
    budget = params.max_vertices_large if large else params.max_vertices_small
    hull_reach = 0.0
    if not large:  # a buoy or can is convex: its hull covers it
        hull = Polygon(raw.convex_hull.exterior)
        hull_reach, raw = outward_distance(hull, raw), hull
    tol = params.simplify_tolerance_m
    if params.simplify_outward:
        out, used = outward_simplify(raw, tol, max_vertices=budget)
        return out, max(used, tol) + hull_reach
    out = _dp(raw, tol)
    for _ in range(24):
        if _n_vertices(out) <= budget and out.is_valid:
            break
        tol *= 1.25
        out = _valid(_dp(raw, tol))
    return out, tol + hull_reach


def _n_vertices(poly: Polygon) -> int:
    return len(poly.exterior.coords) - 1


def _valid(poly: Polygon) -> Polygon:
    """poly if valid, else one valid polygon without holes that covers it: make_valid (a
    self-touching ring is split at the touching point) and the parts united by the smallest
    of a 1 mm, 1 cm or 5 cm buffer that joins them into one; failing that, the convex hull."""
    if poly.is_valid:
        return Polygon(poly.exterior)
    fixed = shapely.make_valid(poly)
    for grow_m in (1e-3, 1e-2, 5e-2):
        joined = fixed.buffer(grow_m, join_style="mitre")
        if joined.geom_type == "Polygon" and not joined.is_empty:
            return Polygon(joined.exterior)
    return Polygon(poly.convex_hull.exterior)


def outward_distance(simplified: Polygon, raw: Polygon) -> float:
    """How far (m) the simplified outline reaches beyond the raw one: the largest distance of a
    point of its boundary (densified to 2 cm) from `raw` (0 inside): the area a planner loses
    to simplification lies within this band."""
    pts = shapely.get_coordinates(shapely.segmentize(simplified.exterior, 0.02))
    shapely.prepare(raw)
    return float(np.max(shapely.distance(shapely.points(pts), raw)))


def _dp(poly: Polygon, tolerance_m: float) -> Polygon:
    out = poly.simplify(tolerance_m, preserve_topology=True)
    if out.geom_type != "Polygon" or out.is_empty:  # pragma: no cover - defensive
        return poly
    return Polygon(out.exterior)
