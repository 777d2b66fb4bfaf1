"""Free-space evidence: which of the grid's live cells did a scan's rays cross without a return?

The scan's returns (sensor frame, every finite return at or beyond min_range_m: hull, water and
spray returns block a ray as well) are binned into a range image over the declared beam
pattern: ring = the beam nearest the return's elevation (lidar_beams spread evenly over the
vertical field of view; no ring field needed), azimuth in miss_azimuth_bin_deg bins; each bin
keeps its nearest return (∞: no ray of that bin returned; bins outside lidar_hfov_deg cast no
rays and block).

A live cell is missed by the scan when some beam crosses the cell's column between the water
surface and the highest return seen in the cell (z_top: a floating object stands on the water,
so a ray that reaches its column anywhere below its top would have hit it) and the bin of that
beam, widened sideways to cover margin = miss_margin_m + 2·pose_sigma_m at the cell's range,
returned nothing nearer than the cell's distance along the beam + margin. The margin keeps a
persistent object whose returns wander with the pose error from being seen through by the rays
that just pass it; transient clutter in open water is seen through by the next scans.
Vectorised over cells × beams; O(returns + live cells within miss_range_m) per scan.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from perception.params import PerceptionParams

_MAX_HALF_BINS = 48
"""Widest sideways window (bins each side); a cell so near that its margin needs more is not
tested (it lies within a metre or two of the sensor, inside the self-return box)."""


class RangeTable:
    """A scan's range image as a sparse table: levels[l, beam, j] = min(image[beam, j : j + 2^l])
    over the padded columns. Level 0 is filled by BeamModel.range_image, the others only on
    demand for the beams a scan's cells cross (up_to); columns past the last whole window of a
    level are never read."""

    def __init__(self, levels: NDArray[np.float64]):
        self.levels = levels

    def up_to(self, level: int, b0: int, b1: int) -> NDArray[np.float64]:
        """The table with levels 1..level built for beams b0..b1 - 1."""
        t = self.levels
        size = t.shape[2]
        width = 1
        for lv in range(1, level + 1):
            size -= width
            np.minimum(t[lv - 1, b0:b1, :size], t[lv - 1, b0:b1, width : width + size],
                       out=t[lv, b0:b1, :size])
            width *= 2
        return t


class BeamModel:
    """The declared beam pattern of one lidar (PerceptionParams.lidar_*)."""

    def __init__(self, params: PerceptionParams):
        self.n_beams = int(params.lidar_beams)
        self.el_min = float(np.radians(params.lidar_vfov_min_deg))
        self.spacing = (float(np.radians(params.lidar_vfov_max_deg)) - self.el_min) / (self.n_beams - 1)
        self.elevations = self.el_min + self.spacing * np.arange(self.n_beams)
        self._cos_el = np.cos(self.elevations)
        beams = np.arange(self.n_beams)
        self._crosses = (beams >= beams[:, None, None]) & (beams <= beams[None, :, None])
        """[lo, hi, beam]: lo <= beam <= hi."""
        w = np.arange(1, 2 * _MAX_HALF_BINS + 2)
        lvl = np.floor(np.log2(w)).astype(np.int64)
        self._win_level = np.concatenate([[0], lvl])
        """[w]: the sparse-table level of a window of w bins (the widest 2^l <= w)."""
        self._win_span = np.concatenate([[1], 1 << lvl])
        self.bin_rad = float(np.radians(params.miss_azimuth_bin_deg))
        self.n_bins = int(np.ceil(2 * np.pi / self.bin_rad))
        centres = -np.pi + (np.arange(self.n_bins) + 0.5) * self.bin_rad
        half = float(np.radians(params.lidar_hfov_deg)) / 2
        self.outside = np.abs(centres) + 0.5 * self.bin_rad > half + 1e-9
        self.wrap = params.lidar_hfov_deg >= 360 - 1e-9
        # The padded range image before any return: ∞ (no return) in the bins that cast rays,
        # −∞ (blocked) outside the field of view and, without wrapping round, in the padding.
        pad = _MAX_HALF_BINS
        width = self.n_bins + 2 * pad
        self._levels = 1
        while 2 ** self._levels <= 2 * pad + 1:
            self._levels += 1
        self._empty = np.full((self.n_beams, width), np.inf)
        row = self._empty
        row[:, pad : pad + self.n_bins][:, self.outside] = -np.inf
        if not self.wrap:
            row[:, :pad] = -np.inf
            row[:, pad + self.n_bins :] = -np.inf

    def range_image(self, xyz: NDArray[np.float64]) -> RangeTable:
        """Nearest return range per beam and azimuth bin as a sparse table for sideways minima
        (RangeTable): columns padded by _MAX_HALF_BINS (wrapped round for a 360° lidar,
        blocked otherwise)."""
        pad, nb = _MAX_HALF_BINS, self.n_bins
        table = RangeTable(np.empty((self._levels, *self._empty.shape)))
        row = table.levels[0]
        row[...] = self._empty
        if xyz.shape[0]:
            h = np.hypot(xyz[:, 0], xyz[:, 1])
            el = np.arctan2(xyz[:, 2], h)
            k = np.rint((el - self.el_min) / self.spacing).astype(np.int64)
            ok = (k >= 0) & (k < self.n_beams)
            az = np.arctan2(xyz[:, 1], xyz[:, 0])
            j = np.floor((az + np.pi) / self.bin_rad).astype(np.int64) % nb
            r = np.sqrt(h * h + xyz[:, 2] ** 2)
            np.minimum.at(row, (k[ok], j[ok] + pad), r[ok])
        if self.wrap:
            row[:, :pad] = row[:, nb : nb + pad]
            row[:, pad + nb :] = row[:, pad : 2 * pad]
        return table

    def missed(
        self,
        table: RangeTable,
        bottom_s: NDArray[np.float64],
        top_s: NDArray[np.float64],
        margin_m: float,
    ) -> NDArray[np.bool_]:
        """Which cells the scan saw through. bottom_s / top_s (C, 3): the cells' columns (water
        surface / highest return) in the sensor frame; table from range_image."""
        out = np.zeros(bottom_s.shape[0], bool)
        el_b = np.arctan2(bottom_s[:, 2], np.hypot(bottom_s[:, 0], bottom_s[:, 1]))
        el_t = np.arctan2(top_s[:, 2], np.hypot(top_s[:, 0], top_s[:, 1]))
        lo = np.ceil((np.minimum(el_b, el_t) - self.el_min) / self.spacing - 1e-9).astype(np.int64)
        hi = np.floor((np.maximum(el_b, el_t) - self.el_min) / self.spacing + 1e-9).astype(np.int64)
        lo, hi = np.maximum(lo, 0), np.minimum(hi, self.n_beams - 1)
        mid = 0.5 * (bottom_s + top_s)
        d = np.hypot(mid[:, 0], mid[:, 1])
        half = np.ceil(np.arctan2(margin_m, np.maximum(d, 1e-6)) / self.bin_rad).astype(np.int64)
        cand = np.flatnonzero((lo <= hi) & (half <= _MAX_HALF_BINS))
        if cand.size == 0:
            return out
        az = np.arctan2(mid[cand, 1], mid[cand, 0])
        j = np.floor((az + np.pi) / self.bin_rad).astype(np.int64) % self.n_bins
        hc = half[cand]
        w = 2 * hc + 1  # window [j - half, j + half] in the padded columns
        a = j - hc + _MAX_HALF_BINS
        lvl = self._win_level[w]
        span = self._win_span[w]
        lo_c, hi_c = lo[cand], hi[cand]
        b0, b1 = int(lo_c.min()), int(hi_c.max()) + 1  # the beams any cell crosses
        crosses = self._crosses[lo_c, hi_c, b0:b1]  # (C, b1 - b0)
        along = d[cand, None] / self._cos_el[None, b0:b1]  # range at the column
        # Two overlapping windows of 2^lvl bins cover [a, a + w): (C, b1 - b0) each.
        levels = table.up_to(int(lvl.max()), b0, b1)
        nearest = np.minimum(levels[lvl, b0:b1, a], levels[lvl, b0:b1, a + w - span])
        out[cand] = np.any(crosses & (nearest > along + margin_m), axis=1)
        return out
