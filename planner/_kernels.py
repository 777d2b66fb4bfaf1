"""Compiled (numba) loops of the Dubins solver and the Dubins sample layouts.

The planner asks for Dubins curves in thousands of small batches (a smoothing fan: ~20 targets;
a roadmap chunk: a few hundred), where a vectorised numpy formula costs mostly its per-call
overhead (~90 µs for one pair, ~170 µs for 20). These loops compute the same formulas, one
pair or one sample at a time, in the same operation order as the numpy references kept in
planner/dubins.py (`_candidates`, `_sample`) and planner/geometry.py (`DubinsLayout`), so the
floats are the same to the last bit: tests/test_kernels.py compares them on random and
degenerate inputs. numba's `math.sin` / `cos` / `atan2` / `hypot` / `sqrt` and `%` are the C
library's and Python's, as numpy's float64 loops are on this platform (the tests would show a
platform where they are not).

Every kernel has an explicit signature and `cache=True`: it is compiled when this module is
first imported on a machine (a few seconds, once) and loaded from `__pycache__` afterwards, so
no plan ever pays for a compilation.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

_TWO_PI = 2.0 * math.pi
_ZERO_ARC_TOL_RAD = 1e-10
_SAME_CENTRE_TOL = 1e-12
_SAME_POSE_TOL = 1e-9
_INF = math.inf

_f8 = nb.float64
_i8 = nb.int64
_i1 = nb.int8
# inputs are read-only array types (a writable array matches them too; a slice of a
# broadcast view does not match a writable one); outputs are writable C arrays
_F1 = nb.types.Array(_f8, 1, "C", readonly=True)
_F2 = nb.types.Array(_f8, 2, "C", readonly=True)
_I1 = nb.types.Array(_i8, 1, "C", readonly=True)
_B2 = nb.types.Array(_i1, 2, "C", readonly=True)


@nb.njit(_f8(_f8), cache=True, nogil=True)
def _mod2pi(a):
    a = a % _TWO_PI
    if a > _TWO_PI - _ZERO_ARC_TOL_RAD:
        a = 0.0
    return a


@nb.njit(nb.void(_F2, _F2, _f8, _f8[::1], _i1[::1], _f8[:, ::1]),
         cache=True, nogil=True)
def dubins_shortest(starts, goals, r, out_len, out_word, out_seg):
    """Shortest Dubins word of every (start, goal) pair (rows broadcast when one side has one
    row): length, word id (ties: the lower id) and segment lengths, as planner.dubins
    `_candidates` + `shortest_lengths` compute them."""
    n = out_len.shape[0]
    one_a = starts.shape[0] == 1
    one_b = goals.shape[0] == 1
    four_rr = 4.0 * r * r
    inner_lim = 4.0 * r * r * (1.0 - 1e-12)
    near_lim = 4.0 * r * (1.0 + 1e-12)
    same_c = _SAME_CENTRE_TOL * r
    seg = np.empty((6, 3))
    for i in range(n):
        ia = 0 if one_a else i
        ib = 0 if one_b else i
        dx = goals[ib, 0] - starts[ia, 0]
        dy = goals[ib, 1] - starts[ia, 1]
        h0 = starts[ia, 2]
        h1 = goals[ib, 2]
        hm = (h0 + h1) * 0.5
        hd = (h1 - h0) * 0.5
        s0 = math.sin(h0)
        s1 = math.sin(h1)
        shm = math.sin(hm)
        shd = math.sin(hd)
        c0 = math.cos(h0)
        c1 = math.cos(h1)
        chm = math.cos(hm)
        # q = r [[s1 - s0, s1 + s0], [c1 - c0, c1 + c0]] without cancellation
        q00 = chm * 2.0 * shd * r
        q10 = shm * -2.0 * shd * r
        q01 = (s0 + s1) * r
        q11 = (c0 + c1) * r
        # CSC words LSL, RSR (outer tangents), LSR, RSL (inner tangents)
        for w in range(4):
            if w == 0:
                lx = q00 * -1.0 + dx
                ly = q10 * 1.0 + dy
                sa = 1.0
                sb = 1.0
            elif w == 1:
                lx = q00 * 1.0 + dx
                ly = q10 * -1.0 + dy
                sa = -1.0
                sb = -1.0
            elif w == 2:
                lx = q01 * 1.0 + dx
                ly = q11 * -1.0 + dy
                sa = 1.0
                sb = -1.0
            else:
                lx = q01 * -1.0 + dx
                ly = q11 * 1.0 + dy
                sa = -1.0
                sb = 1.0
            phi = math.atan2(ly, lx)
            ok = True
            if w < 2:
                mid = math.hypot(lx, ly)
                if mid <= same_c:
                    phi = h0
            else:
                d2 = lx * lx + ly * ly
                ok = d2 >= inner_lim
                mid = math.sqrt(max(d2 - four_rr, 0.0))
                beta = math.atan2(2.0 * r, mid)
                if w == 2:
                    phi += beta
                else:
                    phi -= beta
            if ok:
                seg[w, 0] = _mod2pi((phi - h0) * sa) * r
                seg[w, 1] = mid
                seg[w, 2] = _mod2pi((h1 - phi) * sb) * r
            else:
                seg[w, 0] = _INF
                seg[w, 1] = _INF
                seg[w, 2] = _INF
        # CCC words RLR, LRL: a middle circle tangent to both end circles
        rs0 = r * s0
        rs1 = r * s1
        rc0 = r * c0
        rc1 = r * c1
        for w in range(2):
            sg = 1.0 if w == 0 else -1.0          # centre sign (right circles for RLR)
            k = -1.0 if w == 0 else 1.0           # turn of the end arcs
            ax = rs0 * sg
            ay = rc0 * -sg
            bx = rs1 * sg + dx
            by = rc1 * -sg + dy
            vx = bx - ax
            vy = by - ay
            d = math.hypot(vx, vy)
            if d > near_lim:
                seg[4 + w, 0] = _INF
                seg[4 + w, 1] = _INF
                seg[4 + w, 2] = _INF
                continue
            if d <= same_c:
                ux = 1.0
                uy = 0.0
            else:
                ux = vx / d
                uy = vy / d
            off = 0.25 * d
            off *= d
            off = math.sqrt(max(four_rr - off, 0.0))
            mx = 0.5 * vx + ax
            my = 0.5 * vy + ay
            px = uy * -1.0 * off
            py = ux * 1.0 * off
            contact = k * 0.5 * math.pi
            bt = 0.0
            for side in range(2):
                if side == 0:
                    cx = mx + px
                    cy = my + py
                else:
                    cx = mx - px
                    cy = my - py
                psa = math.atan2(cy - ay, cx - ax) + contact
                psb = math.atan2(cy - by, cx - bx) + contact
                a0 = _mod2pi((psa - h0) * k) * r
                a1 = _mod2pi((psb - psa) * -k) * r
                a2 = _mod2pi((h1 - psb) * k) * r
                t = a0 + a1
                t += a2
                if side == 0 or t < bt:
                    seg[4 + w, 0] = a0
                    seg[4 + w, 1] = a1
                    seg[4 + w, 2] = a2
                    bt = t
        dist = math.hypot(dx, dy)
        if dist <= _SAME_POSE_TOL and \
                abs((h1 - h0 + math.pi) % _TWO_PI - math.pi) <= _SAME_POSE_TOL:
            seg[0, 0] = 0.0
            seg[0, 2] = 0.0
            seg[0, 1] = dist
        bw = 0
        best = _INF
        for w in range(6):
            t = seg[w, 0] + seg[w, 1]
            t += seg[w, 2]
            if w == 0 or t < best:
                best = t
                bw = w
        out_len[i] = best
        out_word[i] = bw
        out_seg[i, 0] = seg[bw, 0]
        out_seg[i, 1] = seg[bw, 1]
        out_seg[i, 2] = seg[bw, 2]


@nb.njit(nb.void(_F2, _B2, _F2, _f8, _f8, _i8[:, ::1], _f8[:, ::1], _f8[::1], _f8[::1]),
         cache=True, nogil=True)
def layout_init(starts, turns, seg, r, step, cnt, s0, sin0, cos0):
    """planner.geometry.DubinsLayout: samples per segment (arcs ceil(L / step), straights 1,
    zero-length 0), each segment's start pose and its heading's sin / cos."""
    n = starts.shape[0]
    for i in range(n):
        x = starts[i, 0]
        y = starts[i, 1]
        h = starts[i, 2]
        sh = math.sin(h)
        ch = math.cos(h)
        for k in range(3):
            f = 3 * i + k
            d = seg[i, k]
            tk = turns[i, k]
            if d <= 0.0:
                cnt[i, k] = 0
            elif tk == 0:
                cnt[i, k] = 1
            else:
                cnt[i, k] = np.int64(math.ceil(d / step))
            s0[f, 0] = x
            s0[f, 1] = y
            s0[f, 2] = h
            sin0[f] = sh
            cos0[f] = ch
            t = np.float64(tk)
            h2 = h + t * d / r
            sh2 = math.sin(h2)
            ch2 = math.cos(h2)
            if tk == 0:
                x = x + d * ch
                y = y + d * sh
            else:
                x = x + t * r * (sh2 - sh)
                y = y - t * r * (ch2 - ch)
            h = h2
            sh = sh2
            ch = ch2


@nb.njit(nb.void(_I1, _I1, _I1, _F1, _F1, _F2, _F1, _F1, _f8, _f8[:, ::1]),
         cache=True, nogil=True)
def layout_xy(rep, k_in, flat_cnt, seg_flat, t_seg, s0, sin0, cos0, r, out):
    """Sample k_in[m] of flat segment rep[m] (DubinsLayout.xy): at the fraction
    (k + 1) / cnt of the segment from its start pose."""
    for m in range(rep.shape[0]):
        f = rep[m]
        frac = (k_in[m] + 1) / flat_cnt[f]
        d = seg_flat[f] * frac
        t = t_seg[f]
        if t == 0.0:
            out[m, 0] = s0[f, 0] + d * cos0[f]
            out[m, 1] = s0[f, 1] + d * sin0[f]
        else:
            h2 = s0[f, 2] + t * d / r
            out[m, 0] = s0[f, 0] + t * r * (math.sin(h2) - sin0[f])
            out[m, 1] = s0[f, 1] - t * r * (math.cos(h2) - cos0[f])


@nb.njit(nb.void(_F2, _I1, _F1, _F1, _F2, _F1, _F1, _f8, _I1, _f8[:, ::1]),
         cache=True, nogil=True)
def layout_polylines(starts, flat_cnt, seg_flat, t_seg, s0, sin0, cos0, r, offsets, out):
    """Every path's start position, then its samples in segment order (DubinsLayout.polylines);
    offsets (n + 1,) are given."""
    n = starts.shape[0]
    for i in range(n):
        p = offsets[i]
        out[p, 0] = starts[i, 0]
        out[p, 1] = starts[i, 1]
        p += 1
        for j in range(3):
            f = 3 * i + j
            c = flat_cnt[f]
            t = t_seg[f]
            for k in range(c):
                frac = (k + 1) / c
                d = seg_flat[f] * frac
                if t == 0.0:
                    out[p, 0] = s0[f, 0] + d * cos0[f]
                    out[p, 1] = s0[f, 1] + d * sin0[f]
                else:
                    h2 = s0[f, 2] + t * d / r
                    out[p, 0] = s0[f, 0] + t * r * (math.sin(h2) - sin0[f])
                    out[p, 1] = s0[f, 1] - t * r * (math.cos(h2) - cos0[f])
                p += 1


@nb.njit(nb.void(_F2, _B2, _F2, _f8, _F1, _I1, _f8[:, ::1]),
         cache=True, nogil=True)
def sample_paths(starts, turns, seg, r, spacing, offsets, out):
    """planner.dubins `_sample`: path i sampled at s = j · spacing[i], j = 0 .. count − 1
    (offsets), each sample advanced from the start pose of its segment (`_knots`,
    `_poses_on`); the first sample is the start pose, the last the analytic end pose."""
    n = starts.shape[0]
    kx = np.empty(4)
    ky = np.empty(4)
    kh = np.empty(4)
    for i in range(n):
        # knots: the start of each segment and the end pose
        kx[0] = starts[i, 0]
        ky[0] = starts[i, 1]
        kh[0] = starts[i, 2]
        for j in range(3):
            k = np.float64(turns[i, j])
            phi = seg[i, j] / r
            kh[j + 1] = kh[j] + k * phi
        for j in range(3):
            k = np.float64(turns[i, j])
            phi = seg[i, j] / r
            if k == 0.0:
                chord = seg[i, j]
            else:
                chord = math.sin(0.5 * phi) * (2.0 * r)
            mid = 0.5 * k * phi + kh[j]
            kx[j + 1] = kx[j] + chord * math.cos(mid)
            ky[j + 1] = ky[j] + chord * math.sin(mid)
        c0 = seg[i, 0]
        c1 = c0 + seg[i, 1]
        a = offsets[i]
        b = offsets[i + 1]
        sp = spacing[i]
        for m in range(a, b):
            s = (m - a) * sp
            j = 0
            before = 0.0
            if s > c0:
                j = 1
                before = c0
            if s > c1:
                j = 2
                before = c1
            local = s - before
            if local < 0.0:
                local = 0.0
            if local > seg[i, j]:
                local = seg[i, j]
            k = np.float64(turns[i, j])
            if k == 0.0:
                hl = kh[j] + 0.0
                out[m, 2] = hl
                out[m, 0] = kx[j] + local * math.cos(hl)
                out[m, 1] = ky[j] + local * math.sin(hl)
            else:
                phi = local / r
                mid = 0.5 * k * phi + kh[j]
                out[m, 2] = k * phi + kh[j]
                chord = math.sin(0.5 * phi) * (2.0 * r)
                out[m, 0] = kx[j] + math.cos(mid) * chord
                out[m, 1] = ky[j] + math.sin(mid) * chord
        out[b - 1, 0] = kx[3]
        out[b - 1, 1] = ky[3]
        out[b - 1, 2] = kh[3]
        out[a, 0] = starts[i, 0]
        out[a, 1] = starts[i, 1]
        out[a, 2] = starts[i, 2]


# -- distances to polygons (the smoother's clearance; GEOS's formulas) ------------------------
@nb.njit(_f8(_f8, _f8, _f8, _f8, _f8, _f8), cache=True, nogil=True)
def _point_segment(px, py, ax, ay, bx, by):
    """Distance from p to segment ab, as GEOS's algorithm::Distance::pointToSegment."""
    if ax == bx and ay == by:
        dx = px - ax
        dy = py - ay
        return math.sqrt(dx * dx + dy * dy)
    len2 = (bx - ax) * (bx - ax) + (by - ay) * (by - ay)
    r = ((px - ax) * (bx - ax) + (py - ay) * (by - ay)) / len2
    if r <= 0.0:
        dx = px - ax
        dy = py - ay
        return math.sqrt(dx * dx + dy * dy)
    if r >= 1.0:
        dx = px - bx
        dy = py - by
        return math.sqrt(dx * dx + dy * dy)
    s = ((ay - py) * (bx - ax) - (ax - px) * (by - ay)) / len2
    return abs(s) * math.sqrt(len2)


@nb.njit(_f8(_f8, _f8, _f8, _f8, _f8, _f8, _f8, _f8), cache=True, nogil=True)
def _segment_segment(ax, ay, bx, by, cx, cy, dx, dy):
    """Distance between segments ab and cd, as GEOS's algorithm::Distance::segmentToSegment:
    0 where they intersect, else the least of the four end-point distances."""
    if ax == bx and ay == by:
        return _point_segment(ax, ay, cx, cy, dx, dy)
    if cx == dx and cy == dy:
        return _point_segment(dx, dy, ax, ay, bx, by)
    hit = not (max(ax, bx) < min(cx, dx) or min(ax, bx) > max(cx, dx)
               or max(ay, by) < min(cy, dy) or min(ay, by) > max(cy, dy))
    if hit:
        denom = (bx - ax) * (dy - cy) - (by - ay) * (dx - cx)
        if denom == 0.0:
            hit = False
        else:
            r_num = (ay - cy) * (dx - cx) - (ax - cx) * (dy - cy)
            s_num = (ay - cy) * (bx - ax) - (ax - cx) * (by - ay)
            s = s_num / denom
            r = r_num / denom
            if r < 0.0 or r > 1.0 or s < 0.0 or s > 1.0:
                hit = False
    if hit:
        return 0.0
    return min(_point_segment(ax, ay, cx, cy, dx, dy), _point_segment(bx, by, cx, cy, dx, dy),
               _point_segment(cx, cy, ax, ay, bx, by), _point_segment(dx, dy, ax, ay, bx, by))


@nb.njit(nb.boolean(_f8, _f8, _F1, _F1, _F1, _F1, _i8, _i8), cache=True, nogil=True)
def _inside_part(px, py, ex0, ey0, ex1, ey1, lo, hi):
    """Crossing-number test of p against the rings of one polygon part (edges lo..hi): odd =
    inside. Only used where p is farther than the cap from every edge (a point on or within
    rounding error of an edge has distance ~0 whichever way this falls)."""
    inside = False
    for e in range(lo, hi):
        y0 = ey0[e]
        y1 = ey1[e]
        if (y0 > py) != (y1 > py):
            xc = ex0[e] + (py - y0) * (ex1[e] - ex0[e]) / (y1 - y0)
            if px < xc:
                inside = not inside
    return inside


@nb.njit(nb.types.UniTuple(_i8, 4)(_f8, _f8, _f8, _f8, _f8, _f8, _f8, _i8, _i8), cache=True,
         nogil=True)
def _cells(lo_x, hi_x, lo_y, hi_y, gx0, gy0, cell, nx, ny):
    """The grid cells (ix0, ix1, iy0, iy1, inclusive, clipped to the grid) a box meets."""
    return (max(int(math.floor((lo_x - gx0) / cell)), 0),
            min(int(math.floor((hi_x - gx0) / cell)), nx - 1),
            max(int(math.floor((lo_y - gy0) / cell)), 0),
            min(int(math.floor((hi_y - gy0) / cell)), ny - 1))


@nb.njit(nb.void(_F2, _I1, _F1, _f8, _F1, _F1, _F1, _F1, _F2, _I1, _I1, _I1, _I1, _F2, _I1,
                 _I1, _f8, _f8, _f8, _i8, _i8, _f8[::1]), cache=True, nogil=True)
def polyline_distances(pts, offsets, caps, floor, ex0, ey0, ex1, ey1, chunk_box, chunk_lo,
                       chunk_hi, cell_start, cell_chunk, part_box, part_lo, part_hi, gx0, gy0,
                       cell, nx, ny, out):
    """Distance of each polyline pts[offsets[k]:offsets[k + 1]] (one vertex: a point) to the
    nearest polygon, as GEOS computes it (0 inside or crossing), where it is <= caps[k]; inf
    where every polygon is farther. Once a distance <= floor is found the polyline's scan
    stops (its value is then some distance <= floor, not the least: for callers that only
    compare it with thresholds >= floor). Polygon edges are found through a uniform grid of
    edge chunks (cell_start / cell_chunk: CSR over cells, chunk boxes) and the parts through
    their boxes (linear scan, only for a polyline's first vertex)."""
    n = offsets.shape[0] - 1
    n_parts = part_box.shape[0]
    for k in range(n):
        a = offsets[k]
        b = offsets[k + 1]
        cap = caps[k]
        best = _INF
        if b == a:
            out[k] = _INF
            continue
        m_last = b - 1 if b - a > 1 else b
        for m in range(a, max(m_last, a + 1)):
            px0 = pts[m, 0]
            py0 = pts[m, 1]
            if b - a > 1:
                px1 = pts[m + 1, 0]
                py1 = pts[m + 1, 1]
            else:
                px1 = px0
                py1 = py0
            lo_x = min(px0, px1) - cap
            hi_x = max(px0, px1) + cap
            lo_y = min(py0, py1) - cap
            hi_y = max(py0, py1) + cap
            cx0, cx1, cy0, cy1 = _cells(lo_x, hi_x, lo_y, hi_y, gx0, gy0, cell, nx, ny)
            for ix in range(cx0, cx1 + 1):
                for iy in range(cy0, cy1 + 1):
                    c = ix * ny + iy
                    for q in range(cell_start[c], cell_start[c + 1]):
                        ch = cell_chunk[q]
                        if chunk_box[ch, 0] > hi_x or chunk_box[ch, 2] < lo_x or \
                                chunk_box[ch, 1] > hi_y or chunk_box[ch, 3] < lo_y:
                            continue
                        for e in range(chunk_lo[ch], chunk_hi[ch]):
                            if b - a > 1:
                                d = _segment_segment(px0, py0, px1, py1, ex0[e], ey0[e],
                                                     ex1[e], ey1[e])
                            else:
                                d = _point_segment(px0, py0, ex0[e], ey0[e], ex1[e], ey1[e])
                            if d < best:
                                best = d
            if best <= floor or best == 0.0:
                break
        if best > 0.0 and best > floor:
            # a polyline with no edge within cap is inside a part or outside all: its first
            # vertex decides
            px0 = pts[a, 0]
            py0 = pts[a, 1]
            for p in range(n_parts):
                if part_box[p, 0] <= px0 <= part_box[p, 2] and \
                        part_box[p, 1] <= py0 <= part_box[p, 3]:
                    if _inside_part(px0, py0, ex0, ey0, ex1, ey1, part_lo[p], part_hi[p]):
                        best = 0.0
                        break
        out[k] = best if best <= cap else _INF


# -- intersections with polygons (the collision checker's B′) ---------------------------------
@nb.njit(_f8(_f8, _f8, _f8, _f8, _f8, _f8), cache=True, nogil=True)
def _orient(ax, ay, bx, by, cx, cy):
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


# (`polyline_hits` walks the grid like `polyline_distances` does; one shared walker with a
# mode flag, tried, made the hit test 1.6x slower, so the walk is written twice)
@nb.njit(nb.boolean(_f8, _f8, _f8, _f8, _f8, _f8, _f8, _f8), cache=True, nogil=True)
def _segments_meet(ax, ay, bx, by, cx, cy, dx, dy):
    """Closed segments ab and cd share a point (orientation tests in floating point)."""
    if max(ax, bx) < min(cx, dx) or min(ax, bx) > max(cx, dx) or \
            max(ay, by) < min(cy, dy) or min(ay, by) > max(cy, dy):
        return False
    d1 = _orient(cx, cy, dx, dy, ax, ay)
    d2 = _orient(cx, cy, dx, dy, bx, by)
    d3 = _orient(ax, ay, bx, by, cx, cy)
    d4 = _orient(ax, ay, bx, by, dx, dy)
    if ((d1 > 0.0 and d2 < 0.0) or (d1 < 0.0 and d2 > 0.0)) and \
            ((d3 > 0.0 and d4 < 0.0) or (d3 < 0.0 and d4 > 0.0)):
        return True
    # touching or collinear: an end point on the other segment (the boxes overlap)
    if d1 == 0.0 and min(cx, dx) <= ax <= max(cx, dx) and min(cy, dy) <= ay <= max(cy, dy):
        return True
    if d2 == 0.0 and min(cx, dx) <= bx <= max(cx, dx) and min(cy, dy) <= by <= max(cy, dy):
        return True
    if d3 == 0.0 and min(ax, bx) <= cx <= max(ax, bx) and min(ay, by) <= cy <= max(ay, by):
        return True
    if d4 == 0.0 and min(ax, bx) <= dx <= max(ax, bx) and min(ay, by) <= dy <= max(ay, by):
        return True
    return False


@nb.njit(nb.boolean(_f8, _f8, _F1, _F1, _F1, _F1, _I1, _I1, _f8, _f8, _i8), cache=True,
         nogil=True)
def _inside_rows(px, py, ex0, ey0, ex1, ey1, row_start, row_edge, gy0, cell, ny):
    """p inside the polygons: crossing number of the ray from p towards +x, over the edges
    registered in p's grid row (each edge once per row it spans). The parts must be disjoint
    (one valid polygon or multipolygon); a point on a ring may fall either way."""
    iy = int(math.floor((py - gy0) / cell))
    if iy < 0 or iy >= ny:
        return False
    inside = False
    for q in range(row_start[iy], row_start[iy + 1]):
        e = row_edge[q]
        y0 = ey0[e]
        y1 = ey1[e]
        if (y0 > py) != (y1 > py):
            if px < ex0[e] + (py - y0) * (ex1[e] - ex0[e]) / (y1 - y0):
                inside = not inside
    return inside


@nb.njit(nb.void(_F2, _I1, nb.types.Array(nb.boolean, 1, "C", readonly=True), _F1, _F1, _F1,
                 _F1, _F2, _I1, _I1, _I1, _I1, _I1, _I1, _f8, _f8, _f8, _i8, _i8,
                 nb.boolean[::1]), cache=True, nogil=True)
def polyline_hits(pts, offsets, active, ex0, ey0, ex1, ey1, chunk_box, chunk_lo, chunk_hi,
                  cell_start, cell_chunk, row_start, row_edge, gx0, gy0, cell, nx, ny, out):
    """For each active polyline with >= 2 vertices: does it meet the (disjoint) polygons (a
    segment meets a ring edge, or its first vertex is inside)? Sets out[k] = True where it
    does (others untouched)."""
    n = offsets.shape[0] - 1
    for k in range(n):
        if not active[k]:
            continue
        a = offsets[k]
        b = offsets[k + 1]
        if b - a < 2:
            continue
        hit = False
        for m in range(a, b - 1):
            px0 = pts[m, 0]
            py0 = pts[m, 1]
            px1 = pts[m + 1, 0]
            py1 = pts[m + 1, 1]
            lo_x = min(px0, px1)
            hi_x = max(px0, px1)
            lo_y = min(py0, py1)
            hi_y = max(py0, py1)
            cx0, cx1, cy0, cy1 = _cells(lo_x, hi_x, lo_y, hi_y, gx0, gy0, cell, nx, ny)
            for ix in range(cx0, cx1 + 1):
                for iy in range(cy0, cy1 + 1):
                    c = ix * ny + iy
                    for q in range(cell_start[c], cell_start[c + 1]):
                        ch = cell_chunk[q]
                        if chunk_box[ch, 0] > hi_x or chunk_box[ch, 2] < lo_x or \
                                chunk_box[ch, 1] > hi_y or chunk_box[ch, 3] < lo_y:
                            continue
                        for e in range(chunk_lo[ch], chunk_hi[ch]):
                            if _segments_meet(px0, py0, px1, py1, ex0[e], ey0[e], ex1[e],
                                              ey1[e]):
                                hit = True
                                break
                        if hit:
                            break
                    if hit:
                        break
                if hit:
                    break
            if hit:
                break
        if not hit:
            hit = _inside_rows(pts[a, 0], pts[a, 1], ex0, ey0, ex1, ey1, row_start, row_edge,
                               gy0, cell, ny)
        if hit:
            out[k] = True


@nb.njit(nb.void(_F2, _F1, _F1, _F1, _F1, _I1, _I1, _f8, _f8, _i8, nb.boolean[::1]),
         cache=True, nogil=True)
def points_inside(xy, ex0, ey0, ex1, ey1, row_start, row_edge, gy0, cell, ny, out):
    """out[k] = True where point k is inside the (disjoint) polygons (`_inside_rows`)."""
    for k in range(xy.shape[0]):
        if _inside_rows(xy[k, 0], xy[k, 1], ex0, ey0, ex1, ey1, row_start, row_edge, gy0, cell,
                        ny):
            out[k] = True


_A1 = _f8[::1]
_L1 = _i8[::1]


@nb.njit(nb.types.Tuple((_A1, _A1, _A1, _A1, _L1, _L1, _f8[:, ::1], _L1, _L1, _f8[:, ::1], _L1,
                         _L1, _L1, _L1, _f8, _f8, _f8, _i8, _i8))(
    _F2, _I1, _I1, _i8, _f8, _i8, _i8), cache=True, nogil=True)
def index_build(xy, ring_of, ring_part, n_parts, cap, chunk, max_cells):
    """planner.clearance.EdgeIndex from the rings' coordinates (xy, ring id of each vertex,
    part id of each ring; rings closed): edges, chunks of <= `chunk` consecutive edges of one
    ring with their boxes, the parts' edge ranges and boxes, the uniform grid of chunks (CSR
    over cells) and the grid rows of edges (CSR over rows)."""
    nv = xy.shape[0]
    ne = 0
    for i in range(nv - 1):
        if ring_of[i + 1] == ring_of[i]:
            ne += 1
    ex0 = np.empty(ne)
    ey0 = np.empty(ne)
    ex1 = np.empty(ne)
    ey1 = np.empty(ne)
    part_lo = np.zeros(n_parts, dtype=np.int64)
    part_hi = np.zeros(n_parts, dtype=np.int64)
    part_box = np.empty((n_parts, 4))
    for p in range(n_parts):
        part_box[p, 0] = _INF
        part_box[p, 1] = _INF
        part_box[p, 2] = -_INF
        part_box[p, 3] = -_INF
    lo = np.empty(ne + 1, dtype=np.int64)
    n_ch = 0
    e = 0
    k_in = 0
    prev_ring = -1
    seen = np.zeros(n_parts, dtype=np.bool_)
    for i in range(nv - 1):
        r = ring_of[i]
        if ring_of[i + 1] != r:
            continue
        if r != prev_ring:
            k_in = 0
            prev_ring = r
        if k_in % chunk == 0:
            lo[n_ch] = e
            n_ch += 1
        k_in += 1
        ex0[e] = xy[i, 0]
        ey0[e] = xy[i, 1]
        ex1[e] = xy[i + 1, 0]
        ey1[e] = xy[i + 1, 1]
        p = ring_part[r]
        if not seen[p]:
            seen[p] = True
            part_lo[p] = e
        part_hi[p] = e + 1
        for x, y in ((xy[i, 0], xy[i, 1]), (xy[i + 1, 0], xy[i + 1, 1])):
            if x < part_box[p, 0]:
                part_box[p, 0] = x
            if y < part_box[p, 1]:
                part_box[p, 1] = y
            if x > part_box[p, 2]:
                part_box[p, 2] = x
            if y > part_box[p, 3]:
                part_box[p, 3] = y
        e += 1
    chunk_lo = lo[:n_ch].copy()
    chunk_hi = np.empty(n_ch, dtype=np.int64)
    chunk_box = np.empty((n_ch, 4))
    x0 = _INF
    y0 = _INF
    x1 = -_INF
    y1 = -_INF
    for c in range(n_ch):
        chunk_hi[c] = lo[c + 1] if c + 1 < n_ch else ne
        bx0 = _INF
        by0 = _INF
        bx1 = -_INF
        by1 = -_INF
        for j in range(chunk_lo[c], chunk_hi[c]):
            bx0 = min(bx0, ex0[j], ex1[j])
            by0 = min(by0, ey0[j], ey1[j])
            bx1 = max(bx1, ex0[j], ex1[j])
            by1 = max(by1, ey0[j], ey1[j])
        chunk_box[c, 0] = bx0
        chunk_box[c, 1] = by0
        chunk_box[c, 2] = bx1
        chunk_box[c, 3] = by1
        x0 = min(x0, bx0)
        y0 = min(y0, by0)
        x1 = max(x1, bx1)
        y1 = max(y1, by1)
    if n_ch == 0:
        x0 = 0.0
        y0 = 0.0
        x1 = 1.0
        y1 = 1.0
    span = max(x1 - x0, y1 - y0, 1e-9)
    cell = max(cap, 1.0, span / max_cells)
    nx = int(math.floor((x1 - x0) / cell)) + 1
    ny = int(math.floor((y1 - y0) / cell)) + 1
    # chunks per cell (two passes: counts, then fill)
    cell_start = np.zeros(nx * ny + 1, dtype=np.int64)
    for c in range(n_ch):
        ix0, ix1, iy0, iy1 = _cells(chunk_box[c, 0], chunk_box[c, 2], chunk_box[c, 1],
                                    chunk_box[c, 3], x0, y0, cell, nx, ny)
        for ix in range(ix0, ix1 + 1):
            for iy in range(iy0, iy1 + 1):
                cell_start[ix * ny + iy + 1] += 1
    for c in range(nx * ny):
        cell_start[c + 1] += cell_start[c]
    fill = cell_start[:-1].copy()
    cell_chunk = np.empty(cell_start[nx * ny], dtype=np.int64)
    for c in range(n_ch):
        ix0, ix1, iy0, iy1 = _cells(chunk_box[c, 0], chunk_box[c, 2], chunk_box[c, 1],
                                    chunk_box[c, 3], x0, y0, cell, nx, ny)
        for ix in range(ix0, ix1 + 1):
            for iy in range(iy0, iy1 + 1):
                q = ix * ny + iy
                cell_chunk[fill[q]] = c
                fill[q] += 1
    # edges per grid row
    row_start = np.zeros(ny + 1, dtype=np.int64)
    for j in range(ne):
        r0 = int(math.floor((min(ey0[j], ey1[j]) - y0) / cell))
        r1 = int(math.floor((max(ey0[j], ey1[j]) - y0) / cell))
        for r in range(r0, r1 + 1):
            row_start[r + 1] += 1
    for r in range(ny):
        row_start[r + 1] += row_start[r]
    rfill = row_start[:-1].copy()
    row_edge = np.empty(row_start[ny], dtype=np.int64)
    for j in range(ne):
        r0 = int(math.floor((min(ey0[j], ey1[j]) - y0) / cell))
        r1 = int(math.floor((max(ey0[j], ey1[j]) - y0) / cell))
        for r in range(r0, r1 + 1):
            row_edge[rfill[r]] = j
            rfill[r] += 1
    return (ex0, ey0, ex1, ey1, part_lo, part_hi, part_box, chunk_lo, chunk_hi, chunk_box,
            cell_start, cell_chunk, row_start, row_edge, x0, y0, cell, nx, ny)
