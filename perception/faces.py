"""Face fitting: the outline of a large object (a dock) corrected along its faces.

Used for objects whose cells span more than small_object_max_m (small, round objects keep
perception.segment.fitted_cells_polygon and occlusion completion). A large object's fitted-cell
outline follows the outermost returns of each cell, and at the dock's 40-80 m range that goes
wrong in two ways (measured on the dock logs, scripts/bench_perception.py --dock-accuracy):
  - on a face the lidar saw, the outermost returns are the extremes of a cloud blurred by pose
    error (GNSS position noise, and heading error × range): they lie 0.05-0.13 m outside the
    true wall, most of a 3.2 m bay's 0.1 m budget;
  - on a face the lidar never saw (it faced away from the sensor: only the top next to it was
    hit, by sparse ring crossings), the outermost returns stop up to 0.6 m short of the edge.

face_fitted_polygon (numpy / shapely array operations; the only loop is over the ~20 offsets
of the pooling disc):
 1. the object's cells with holes filled; the outward normal n of every rim cell (within two
    cells of the outside) is the gradient of the cell mask smoothed by a Gaussian of
    face_normal_sigma_m (one normal along a face slanted across the grid, not the staircase's
    axis-aligned sides);
 2. pool: the boundary cells (an 8-neighbour outside) with returns within face_pool_radius_m
    of the rim cell whose normals agree with n to 30°. Over the pool:
      A = the outermost return along n (of each cell's support points in the three directions
          nearest n), N = the number of returns, ρ = N per m² of the pooled cells,
      r = their mean horizontal range, u = the mean of their unit view directions;
 3. face line, a half-plane n·p ≤ L:
      hidden face (u·n > cos 60°: the sensor was behind the face's plane for the returns next
        to it): L = A + min(face_hidden_gaps / √ρ, face_hidden_extension_m), i.e. the unseen
        edge is placed a few return spacings (1/√ρ) beyond the outermost return;
      seen face: L = A − z(N)·σ(r) + edge_margin_m, with
        σ(r)² = pose_sigma_m² + (r · heading_sigma_deg)²  (pose error, normal to the face) and
        z(N) = Φ⁻¹((N − 0.375) / (N + 0.25))  (Blom: expected maximum of N unit normals):
        the outermost of N returns blurred by σ lies z(N)·σ outside the face (z(1) = 0: a lone
        return is not trimmed);
 4. outline = fitted-cell outline (perception.segment.fitted_cells_polygon)
      − for seen rim cells, the part of the cell's box beyond its face line or beyond the face
        line of a seen rim cell up to two cells away whose normal agrees to 30° (near a convex
        corner a cell's smoothed normal turns and its own line is slanted; its neighbours along
        the face still hold the face),
      ∪ for hidden boundary cells, the box (grown by a quarter cell) swept along u up to the
        face line (the unseen continuation of a surface lies along the rays that hit it);
    then an opening and closing by 1 mm (hairline remnants along cell seams), holes dropped.
Cells without a pool (no returns near them) are left as the fitted-cell outline has them.
"""

from __future__ import annotations

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy import ndimage
from scipy.special import ndtri
from shapely.geometry import Polygon

from perception.grid import SUPPORT_DIRS
from perception.params import PerceptionParams
from perception.segment import Segment, _bridge, fitted_cells_polygon

_POOL_COS = float(np.cos(np.radians(30.0)))
"""Boundary cells pool when their normals agree to within 30°."""
_NEIGHBOUR_CELLS = 2
"""A seen rim cell is also cut by the face lines of the seen rim cells this many cells away."""
_HIDDEN_COS = 0.5
"""A face is hidden when the mean view direction of its pooled returns is within 60° of its
outward normal (the threshold of perception.segment's hidden cell sides)."""


def expected_max_normal(n: NDArray[np.float64] | float) -> NDArray[np.float64]:
    """Expected maximum of n independent standard normal samples (Blom's approximation
    Φ⁻¹((n − 0.375) / (n + 0.25))): 0 for n ≤ 1, 1.16 for 5, 2.04 for 30, 2.50 for 100."""
    n = np.maximum(np.asarray(n, dtype=np.float64), 1.0)
    return np.maximum(ndtri((n - 0.375) / (n + 0.25)), 0.0)


def face_fitted_polygon(seg: Segment, params: PerceptionParams) -> Polygon:
    """Outline of a large object by face fitting (see the module docstring)."""
    c = float(params.cell_size_m)
    base = fitted_cells_polygon(
        seg, c, margin_m=params.edge_margin_m, hidden_margin_m=params.edge_hidden_margin_m,
        guard_m=params.edge_guard_m, hidden_extension_m=params.edge_hidden_extension_m,
    )
    if seg.extent is None or seg.support is None or seg.extent.shape[1] < 8:
        return base
    rho = float(params.face_pool_radius_m)
    k = int(np.ceil(rho / c))
    pad = k + 3
    x0, y0 = int(seg.cells_ix.min()) - pad, int(seg.cells_iy.min()) - pad
    shape = (int(seg.cells_ix.max()) - x0 + pad + 1, int(seg.cells_iy.max()) - y0 + pad + 1)
    src = np.full(shape, -1, np.int64)
    src[seg.cells_ix - x0, seg.cells_iy - y0] = np.arange(seg.cells_ix.shape[0])
    filled = ndimage.binary_fill_holes(src >= 0)
    cx, cy = np.nonzero(filled)
    j_src = src[cx, cy]
    known = j_src >= 0
    j_src = np.maximum(j_src, 0)
    ext = np.where(known[:, None], seg.extent[j_src].astype(np.float64), np.nan)
    sup = np.where(known[:, None, None], seg.support[j_src].astype(np.float64), np.nan)
    corner = np.column_stack([(cx + x0) * c, (cy + y0) * c])
    have = np.isfinite(ext[:, 0])  # cells with returns of their own
    hits = np.where(have, ext[:, 6], 0.0)
    range_sum = np.where(have, ext[:, 7], 0.0)
    view_sum = np.where(have[:, None], ext[:, 4:6], 0.0)
    sup_abs = sup + corner[:, None, :]
    # 1. Outward normals, boundary cells (an 8-neighbour outside), rim cells (within 2 cells).
    smooth = ndimage.gaussian_filter(filled.astype(np.float64), params.face_normal_sigma_m / c)
    gx, gy = np.gradient(smooth)
    nrm = -np.column_stack([gx[cx, cy], gy[cx, cy]])
    nrm /= np.maximum(np.hypot(nrm[:, 0], nrm[:, 1]), 1e-12)[:, None]
    boundary = ~ndimage.minimum_filter(filled, size=3, mode="constant", cval=False)[cx, cy]
    rim = ~ndimage.minimum_filter(filled, size=5, mode="constant", cval=False)[cx, cy]
    index = np.full(shape, -1, np.int64)
    index[cx, cy] = np.arange(cx.shape[0])
    # 2. Pools of boundary cells with returns around every rim cell.
    b = np.flatnonzero(rim)
    nb = nrm[b]
    n_dirs = SUPPORT_DIRS.shape[0]
    d_near = np.round(np.arctan2(nb[:, 1], nb[:, 0]) / (2 * np.pi / n_dirs)).astype(np.int64)
    dirs = (d_near[:, None] + np.array([-1, 0, 1])) % n_dirs  # (B, 3) support directions
    poolable = boundary & have
    outer = np.full(b.shape[0], -np.inf)
    n_ret = np.zeros(b.shape[0])
    r_sum = np.zeros(b.shape[0])
    v_sum = np.zeros((b.shape[0], 2))
    area_hits = np.zeros(b.shape[0])  # returns and cells of the object within the disc
    area_cells = np.zeros(b.shape[0])
    for dx in range(-k, k + 1):
        for dy in range(-k, k + 1):
            if (dx * dx + dy * dy) * c * c > rho * rho + 1e-12:
                continue
            j = index[cx[b] + dx, cy[b] + dy]
            jj = np.maximum(j, 0)
            ok = (j >= 0) & poolable[jj] & (np.einsum("ij,ij->i", nrm[jj], nb) > _POOL_COS)
            proj = np.einsum("ikj,ij->ik", sup_abs[jj[:, None], dirs], nb)  # (B, 3)
            a = np.max(np.where(np.isfinite(proj), proj, -np.inf), axis=1)
            outer = np.where(ok, np.maximum(outer, a), outer)
            n_ret += np.where(ok, hits[jj], 0.0)
            inside = j >= 0
            area_hits += np.where(inside, hits[jj], 0.0)
            area_cells += inside
            r_sum += np.where(ok, range_sum[jj], 0.0)
            v_sum += np.where(ok[:, None], view_sum[jj], 0.0)
    pooled = np.isfinite(outer) & (n_ret > 0)
    sel = b[pooled]
    if sel.size == 0:
        return base
    n_s, outer_s, n_p = nb[pooled], outer[pooled], n_ret[pooled]
    view = v_sum[pooled] / n_p[:, None]
    hidden = np.einsum("ij,ij->i", view, n_s) > _HIDDEN_COS
    # 3. Face lines n·p ≤ line.
    sigma = np.hypot(params.pose_sigma_m, r_sum[pooled] / n_p * np.radians(params.heading_sigma_deg))
    # Correlated pose error (a GNSS wandering over pose_correlation_s) moves all returns of a
    # stretch together: only about 1 + span / (2 τ) of them are independent draws.
    n_eff = n_p
    if params.pose_correlation_s > 0:
        span_s = max(seg.last_ns - seg.first_ns, 0) * 1e-9
        n_eff = np.minimum(n_p, 1.0 + span_s / (2.0 * params.pose_correlation_s))
    trim = expected_max_normal(n_eff) * sigma
    density = area_hits[pooled] / (area_cells[pooled] * c * c)  # returns per m² of the object nearby
    extension = np.minimum(params.face_hidden_gaps / np.sqrt(density), params.face_hidden_extension_m)
    line = np.where(hidden, outer_s + extension, outer_s - trim + params.edge_margin_m)
    # 4. Cut the seen faces back to their lines, grow the hidden ones to theirs.
    centre = corner[sel] + 0.5 * c
    out = base
    seen = ~hidden
    if seen.any():
        # The part of a seen rim cell's box (to 1e-4 of a cell) beyond its own face line and
        # beyond those of the seen rim cells within _NEIGHBOUR_CELLS whose normals agree to 30°
        # goes: near a convex corner the cell's own normal has turned and its line is slanted,
        # its neighbours along the face still hold the face.
        ids = np.flatnonzero(seen)
        raster = np.full(shape, -1, np.int64)
        raster[cx[sel][ids], cy[sel][ids]] = ids
        pairs_i, pairs_j = [], []
        r = _NEIGHBOUR_CELLS
        for dx in range(-r, r + 1):
            for dy in range(-r, r + 1):
                if dx * dx + dy * dy > r * r:
                    continue
                j = raster[cx[sel][ids] + dx, cy[sel][ids] + dy]
                ok = j >= 0
                ok[ok] &= np.einsum("ij,ij->i", n_s[ids[ok]], n_s[j[ok]]) > _POOL_COS
                pairs_i.append(ids[ok])
                pairs_j.append(j[ok])
        pi, pj = np.concatenate(pairs_i), np.concatenate(pairs_j)
        box = shapely.polygons(_boxes(corner[sel][pi], c, 1e-4 * c))
        beyond = _half_planes(-n_s[pj], -line[pj], centre[pi], np.full(pi.shape[0], 5 * c))
        out = shapely.difference(out, shapely.union_all(shapely.intersection(box, beyond)))
    grow = hidden & boundary[sel]
    if grow.any():
        # The box, grown by a quarter cell so that neighbours swept along slightly different
        # directions overlap instead of leaving slivers, swept along the mean view up to the line.
        q, n, lg = _boxes(corner[sel][grow], c, 0.25 * c), n_s[grow], line[grow]
        u = view[grow] / np.maximum(np.hypot(view[grow, 0], view[grow, 1]), 1e-12)[:, None]
        cos_un = np.maximum(np.einsum("ij,ij->i", u, n), _HIDDEN_COS)
        inner = np.min(np.einsum("ikj,ij->ik", q, n), axis=1)
        length = np.clip(lg - inner, 0.0, None) / cos_un  # takes the whole box to the line
        add = shapely.intersection(_swept(q, length[:, None] * u), _half_planes(n, lg, centre[grow], 5 * c + length))
        out = shapely.union(out, shapely.union_all(add))
    # Remove hairline spikes and cracks left along cell seams (boxes overlap by 1e-4 of a cell,
    # cut and uncut neighbours leave zero-width remnants): opening and closing by 1 mm, mitre
    # joins keep the corners.
    hair = 1e-3
    for d in (-hair, 2 * hair, -hair):
        out = out.buffer(d, join_style="mitre")
    parts = [p for p in shapely.get_parts(out) if p.area > (0.1 * c) ** 2]
    if not parts:  # pragma: no cover - the object's cells are never all cut away
        return base
    out = shapely.union_all(parts)
    if out.geom_type != "Polygon":
        out = _bridge(out)
    if out.geom_type != "Polygon":  # pragma: no cover - bridged parts form one polygon
        return base
    return Polygon(out.exterior)


def _boxes(corner: NDArray[np.float64], c: float, grow: float) -> NDArray[np.float64]:
    """(K, 4, 2) corners of the cells with lower-left corners `corner`, grown by `grow`."""
    unit = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    return (corner - grow)[:, None, :] + (c + 2 * grow) * unit


def _swept(quads: NDArray[np.float64], shift: NDArray[np.float64]) -> NDArray:
    """Convex hulls of each quadrilateral (K, 4, 2) and its copy moved by shift (K, 2)."""
    pts = np.concatenate([quads, quads + shift[:, None, :]], axis=1)
    return shapely.convex_hull(
        shapely.multipoints(pts.reshape(-1, 2), indices=np.repeat(np.arange(quads.shape[0]), 8))
    )


def _half_planes(
    normal: NDArray[np.float64], offset: NDArray[np.float64], near: NDArray[np.float64],
    size: NDArray[np.float64],
) -> NDArray:
    """Squares standing for the half-planes normal·p ≤ offset near the points `near`: the
    outer edge lies on the line, centred at near's foot on it, 2·size long and 2·size deep."""
    t = np.column_stack([-normal[:, 1], normal[:, 0]])
    base = offset[:, None] * normal
    base = base + np.einsum("ij,ij->i", near - base, t)[:, None] * t
    s = size[:, None]
    q = np.stack([base + s * t, base - s * t, base - s * t - 2 * s * normal, base + s * t - 2 * s * normal], axis=1)
    return shapely.polygons(q)
