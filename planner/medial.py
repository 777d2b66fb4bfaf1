"""Medial-axis pruning for V′ inside one object's concavities (the bays of a dock).

The paper builds V′ between *different* objects; a bay that is a dent in ONE obstacle (an
H-shaped dock perceived as a single polygon) then has no V′ and cannot be entered. We keep a
Voronoi edge between two sites of the same object when it is a genuine gap, by the object-angle
criterion of the θ-medial axis (after Foskey, Lin & Manocha 2003): seen from the edge's midpoint
m, the closest points of the two sites subtend an angle ≥ `min_angle_deg`. Between two facing
walls the angle is ~180°; the spokes of a convex corner (closest points coincide) have 0°. The
default of 20° keeps the bay's axis out through the mouth until it leaves b (a 3.2 m mouth
subtends 20° up to ~9 m away; b reaches d_safe = 5 m out), so the bay gets an entry port.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

MIN_GAP_ANGLE_DEG = 20.0


def closest_on_sites(m: NDArray[np.float64], seg: NDArray[np.float64], point_end: NDArray[np.int64]
                     ) -> NDArray[np.float64]:
    """Closest point to m (n, 2) of each site: seg (n, 2, 2) with point_end (n,) = -1 for the
    segment itself, 0 / 1 for its start / end point."""
    return np.stack(_closest(m[:, 0], m[:, 1], seg, point_end), axis=1)


def _closest(mx: NDArray[np.float64], my: NDArray[np.float64], seg: NDArray[np.float64],
             point_end: NDArray[np.int64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """`closest_on_sites` as x and y arrays (component-wise arithmetic, vectorised)."""
    ax, ay, bx, by = seg[:, 0, 0], seg[:, 0, 1], seg[:, 1, 0], seg[:, 1, 1]
    abx, aby = bx - ax, by - ay
    den = abx * abx + aby * aby
    pos = den > 0
    t = np.where(pos, ((mx - ax) * abx + (my - ay) * aby) / np.where(pos, den, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    at_a, at_b = point_end == 0, point_end == 1
    return (np.where(at_a, ax, np.where(at_b, bx, ax + t * abx)),
            np.where(at_a, ay, np.where(at_b, by, ay + t * aby)))


def opposite_sites(m: NDArray[np.float64], seg1: NDArray[np.float64], end1: NDArray[np.int64],
                   seg2: NDArray[np.float64], end2: NDArray[np.int64], *,
                   min_angle_deg: float = MIN_GAP_ANGLE_DEG) -> NDArray[np.bool_]:
    """True where the two sites' closest points, seen from m, subtend ≥ min_angle_deg."""
    mx, my = m[:, 0], m[:, 1]
    x1, y1 = _closest(mx, my, seg1, end1)
    x2, y2 = _closest(mx, my, seg2, end2)
    x1, y1, x2, y2 = x1 - mx, y1 - my, x2 - mx, y2 - my
    n1 = np.sqrt(x1 * x1 + y1 * y1)
    n2 = np.sqrt(x2 * x2 + y2 * y2)
    ok = (n1 > 1e-9) & (n2 > 1e-9)
    cos = (x1 * x2 + y1 * y2) / np.where(ok, n1 * n2, 1.0)
    out: NDArray[np.bool_] = ok & (cos <= np.cos(np.radians(min_angle_deg)))
    return out
