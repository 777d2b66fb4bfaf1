"""ObstacleMapper: streaming lidar scans + vessel poses → ObstacleMap at any time.

Per scan (all vectorised numpy):
 1. drop non-finite points; keep sensor ranges in [min_range_m, max_range_m];
 2. sensor → vessel (static extrinsics); drop self-returns inside the hull box
    (vessel_length_m × vessel_width_m, grown by self_margin_m; any height);
 3. vessel → world (pose at the scan stamp); keep heights above the waterline in
    [min_height_m, max_height_m] (roll/pitch removed, GPS altitude not used);
 4. add to the decaying EvidenceGrid (one unit of evidence per scan and cell), with the
    horizontal sensor→return directions and distances (occlusion completion of small objects,
    face fitting of large ones).
A scan without a pose (GPS dropout: world_from_vessel is None) is skipped and counted, never
smeared with a guessed pose. On request, occupied cells (the persistence test) are segmented,
outlined (small objects: fitted cells + occlusion completion; objects longer than
small_object_max_m: face fitting, perception.faces), Douglas–Peucker simplified and given
stable ids (perception.segment / .faces / .tracking).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray
from shapely.geometry import Polygon

from perception.faces import face_fitted_polygon
from perception.freespace import BeamModel
from perception.grid import EvidenceGrid
from perception.params import PerceptionParams
from perception.segment import (
    Segment,
    cells_polygon,
    complete_occlusion,
    fitted_cells_polygon,
    persistent_cells,
    planning_polygon,
    segment_cells,
    with_pose_margin,
)
from perception.tracking import IdTracker
from perception.types import Obstacle, ObstacleMap, ScanStats
from replay.types import LidarScan

_DEFAULT_PARAMS = PerceptionParams()
_KELVIN_TAN = 0.354
"""tan of the Kelvin wake's half-angle, 19.47° (deep-water ship wakes, independent of speed)."""


def _check_transform(name: str, m: NDArray) -> NDArray[np.float64]:
    a = np.asarray(m, dtype=np.float64)
    if a.shape != (4, 4) or not np.isfinite(a).all():
        raise ValueError(f"{name}: expected a finite 4x4 homogeneous transform, got shape {a.shape}")
    return a


class ObstacleMapper:
    """Accumulates scans into an evidence grid and extracts obstacle maps (see module doc).

    `vessel_from_sensor` maps each lidar frame_id to its 4x4 vessel_from_sensor (base_link)
    transform; more can be added with add_sensor().
    """

    def __init__(
        self,
        params: PerceptionParams = _DEFAULT_PARAMS,
        *,
        vessel_from_sensor: Mapping[str, NDArray],
    ):
        self.params = params
        self._extrinsics: dict[str, NDArray[np.float64]] = {}
        for frame, m in vessel_from_sensor.items():
            self.add_sensor(frame, m)
        self.grid = EvidenceGrid(params)
        self._beams = BeamModel(params)
        self._tracker = IdTracker(params)
        self._last_stamp_ns: int | None = None
        self._last_prune_ns: int | None = None
        self._vessel_xy: tuple[float, float] | None = None
        p = params
        self._half_len = p.vessel_length_m / 2 + p.self_margin_m
        self._half_wid = p.vessel_width_m / 2 + p.self_margin_m
        self._fov_half = np.radians(p.lidar_hfov_deg) / 2 + 0.1 if p.lidar_hfov_deg < 360 else None
        self._miss_margin = p.miss_margin_m + 2.0 * p.pose_sigma_m
        self.peak_tiles = 0
        self.peak_grid_bytes = 0

    # -- configuration -------------------------------------------------------------------------
    def add_sensor(self, frame_id: str, vessel_from_sensor: NDArray) -> None:
        self._extrinsics[frame_id] = _check_transform(f"vessel_from_sensor[{frame_id!r}]", vessel_from_sensor)

    @property
    def sensors(self) -> tuple[str, ...]:
        return tuple(sorted(self._extrinsics))

    @property
    def last_stamp_ns(self) -> int | None:
        return self._last_stamp_ns

    # -- per scan ----------------------------------------------------------------------------------
    def _filter(
        self, scan: LidarScan, world_from_vessel: NDArray, *, height_filter: bool = True
    ) -> tuple[NDArray[np.float64], ScanStats, NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Filtered world points, stats, the sensor's world position (3,), the kept points'
        heights above the waterline and every finite return ≥ min_range_m in the sensor frame
        (what blocked a ray, for the free-space test)."""
        try:
            vfs = self._extrinsics[scan.frame_id]
        except KeyError:
            raise KeyError(
                f"no vessel_from_sensor transform for lidar frame {scan.frame_id!r} (topic "
                f"{scan.topic}); known frames: {list(self.sensors)}"
            ) from None
        p = self.params
        pts = np.asarray(scan.points)
        n_in = int(pts.shape[0])
        if n_in == 0 or pts.ndim != 2 or pts.shape[1] < 3:
            empty = ScanStats(scan.stamp_ns, scan.topic, n_in, skipped="empty")
            return np.zeros((0, 3)), empty, np.zeros(3), np.zeros(0), np.zeros((0, 3))
        xyz = pts[:, :3].astype(np.float64)
        finite = np.isfinite(xyz).all(axis=1)
        n_nonfinite = n_in - int(np.count_nonzero(finite))
        if n_nonfinite:
            xyz = xyz[finite]
        r2 = np.einsum("ij,ij->i", xyz, xyz)
        near_ok = r2 >= p.min_range_m**2
        blocking = xyz[near_ok]
        in_range = near_ok & (r2 <= p.max_range_m**2)
        n_range = int(xyz.shape[0] - np.count_nonzero(in_range))
        if n_range:
            xyz = xyz[in_range]
        v = xyz @ vfs[:3, :3].T + vfs[:3, 3]
        selfret = (np.abs(v[:, 0]) <= self._half_len) & (np.abs(v[:, 1]) <= self._half_wid)
        n_self = int(np.count_nonzero(selfret))
        if n_self:
            v = v[~selfret]
        wfv = world_from_vessel
        w = v @ wfv[:3, :3].T + wfv[:3, 3]
        n_height = 0
        water_z = wfv[2, 3] + wfv[2, 2] * p.waterline_z_m
        h = w[:, 2] - water_z
        if height_filter:
            lo = np.full(h.shape, p.min_height_m)
            if p.near_field_min_height_m != p.min_height_m:
                d2 = (w[:, 0] - wfv[0, 3]) ** 2 + (w[:, 1] - wfv[1, 3]) ** 2
                lo[d2 < p.near_field_m**2] = p.near_field_min_height_m
            ok = (h >= lo) & (h <= p.max_height_m)
            if p.wake_length_m > 0:
                behind = -v[:, 0] - p.vessel_length_m / 2
                ok &= ~((behind >= 0) & (behind <= p.wake_length_m) & (h < p.wake_max_height_m)
                        & (np.abs(v[:, 1]) <= p.vessel_width_m / 2 + _KELVIN_TAN * behind))
            n_height = int(w.shape[0] - np.count_nonzero(ok))
            if n_height:
                w = w[ok]
                h = h[ok]
        stats = ScanStats(
            stamp_ns=scan.stamp_ns,
            topic=scan.topic,
            n_points=n_in,
            n_nonfinite=n_nonfinite,
            n_range=n_range,
            n_self=n_self,
            n_height=n_height,
            n_used=int(w.shape[0]),
        )
        sensor_w = wfv[:3, :3] @ vfs[:3, 3] + wfv[:3, 3]
        return w, stats, sensor_w, h, blocking

    def world_points(
        self, scan: LidarScan, world_from_vessel: NDArray | None, *, height_filter: bool = True
    ) -> NDArray[np.float64]:
        """(N, 3) world points of `scan` that pass the filters (empty without a pose).
        height_filter=False keeps water/spray heights (used to decide what was in view)."""
        if world_from_vessel is None:
            return np.zeros((0, 3))
        pts = self._filter(scan, _check_transform("world_from_vessel", world_from_vessel),
                           height_filter=height_filter)[0]
        return pts

    def add_scan(self, scan: LidarScan, world_from_vessel: NDArray | None) -> ScanStats:
        """Add one scan. world_from_vessel None (GPS dropout) → skipped, counted, not mapped."""
        return self.add_scan_points(scan, world_from_vessel)[0]

    def add_scan_points(
        self, scan: LidarScan, world_from_vessel: NDArray | None
    ) -> tuple[ScanStats, NDArray[np.float64]]:
        """add_scan that also returns the filtered (N, 3) world points it mapped."""
        if world_from_vessel is None:
            n = int(np.asarray(scan.points).shape[0])
            return ScanStats(scan.stamp_ns, scan.topic, n, skipped="no_pose"), np.zeros((0, 3))
        wfv = _check_transform("world_from_vessel", world_from_vessel)
        pts, stats, sensor_w, height, blocking = self._filter(scan, wfv)
        stamp = int(scan.stamp_ns)
        self._vessel_xy = (float(wfv[0, 3]), float(wfv[1, 3]))
        if self.params.free_space and stats.skipped is None:
            self._cast_misses(blocking, wfv @ self._extrinsics[scan.frame_id], wfv)
        if pts.shape[0]:
            view = pts[:, :2] - sensor_w[:2]
            norm = np.hypot(view[:, 0], view[:, 1])
            view /= np.maximum(norm, 1e-9)[:, None]
            self.grid.add_points(pts[:, :2], stamp, view_xy=view, range_m=norm, height_m=height)
        if self._last_stamp_ns is None or stamp > self._last_stamp_ns:
            self._last_stamp_ns = stamp
        if self._last_prune_ns is None:
            self._last_prune_ns = stamp
        elif stamp - self._last_prune_ns >= self.params.prune_interval_s * 1e9:
            self.grid.prune(stamp, self._vessel_xy)
            self._last_prune_ns = stamp
        if len(self.grid) > self.peak_tiles:
            self.peak_tiles = len(self.grid)
            self.peak_grid_bytes = self.grid.nbytes
        return stats, pts

    def _cast_misses(
        self, blocking: NDArray[np.float64], world_from_sensor: NDArray[np.float64],
        world_from_vessel: NDArray[np.float64],
    ) -> None:
        """Free-space evidence of one scan (perception.freespace) on the live cells near it."""
        p = self.params
        t = world_from_sensor[:3, 3]
        near = self.grid.live_cells_near(float(t[0]), float(t[1]), p.miss_range_m)
        if near is None:
            return
        flat, cx, cy, z_top = near
        dx = cx - t[0]
        dy = cy - t[1]
        # Cells in range and in the field of view (heading of the sensor's x axis, horizontal).
        rot = world_from_sensor[:3, :3]
        keep = dx * dx + dy * dy <= p.miss_range_m**2
        if self._fov_half is not None:
            heading = np.arctan2(rot[1, 0], rot[0, 0])
            off = np.abs(np.angle(np.exp(1j * (np.arctan2(dy, dx) - heading))))
            keep &= off <= self._fov_half
        idx = np.flatnonzero(keep)
        if idx.size == 0:
            return
        ztop = z_top[idx].astype(np.float64)
        water_z = world_from_vessel[2, 3] + world_from_vessel[2, 2] * p.waterline_z_m
        bottom = np.column_stack([dx[idx], dy[idx], np.full(idx.shape, water_z - t[2])]) @ rot
        top = bottom + np.outer(np.maximum(ztop, 0.05), rot[2])  # + z_top · (world z in sensor frame)
        table = self._beams.range_image(blocking)
        missed = self._beams.missed(table, bottom, top, self._miss_margin)
        self.grid.add_misses_at(flat[idx[missed]])

    def _is_large(self, seg: Segment) -> bool:
        c = self.params.cell_size_m
        size = max(int(np.ptp(seg.cells_ix)), int(np.ptp(seg.cells_iy))) * c + c
        return size > self.params.small_object_max_m

    def _outline(self, seg: Segment) -> Polygon:
        p = self.params
        if p.face_fit and self._is_large(seg):
            return face_fitted_polygon(seg, p)
        if p.edge_fit:
            return fitted_cells_polygon(
                seg, p.cell_size_m, margin_m=p.edge_margin_m,
                hidden_margin_m=p.edge_hidden_margin_m, guard_m=p.edge_guard_m,
                hidden_extension_m=p.edge_hidden_extension_m,
            )
        return cells_polygon(seg.cells_ix, seg.cells_iy, p.cell_size_m)

    # -- maps ----------------------------------------------------------------------------------------
    def obstacle_map(self, stamp_ns: int | None = None) -> ObstacleMap:
        """Obstacles from every scan added so far, evidence decayed to stamp_ns (default: the
        latest scan stamp). Ids are matched to the previous call's map."""
        t = self._last_stamp_ns if stamp_ns is None else int(stamp_ns)
        if t is None:
            return ObstacleMap(stamp_ns=0 if stamp_ns is None else int(stamp_ns), obstacles=())
        p = self.params
        cells = persistent_cells(self.grid.live(t), p)
        segments = segment_cells(cells, p)
        confirm_ns = int(p.confirm_s * 1e9)
        segments = [s for s in segments if t - s.first_ns >= confirm_ns]
        raws = [with_pose_margin(complete_occlusion(self._outline(s), s, p), s, p) for s in segments]
        ids, firsts = self._tracker.assign(raws, [s.first_ns for s in segments], t)
        planned = [planning_polygon(raw, p, large=self._is_large(s)) for raw, s in zip(raws, segments, strict=True)]
        obstacles = [
            Obstacle(
                id=i,
                polygon=poly,
                raw_polygon=raw,
                n_hits=s.n_hits,
                first_seen_ns=f,
                last_seen_ns=s.last_ns,
                simplify_tolerance_m=float(tol),
            )
            for i, f, raw, s, (poly, tol) in zip(ids, firsts, raws, segments, planned, strict=True)
        ]
        obstacles.sort(key=lambda o: o.id)
        return ObstacleMap(stamp_ns=t, obstacles=tuple(obstacles))
