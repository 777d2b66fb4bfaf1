"""A small analytic multi-beam lidar simulator, for perception tests and benchmarks only.

Scene objects stand on the water (z = 0 is the waterline, world frame): vertical cylinders
(buoys, cans) and axis-aligned boxes (dock blocks). A lidar is n_beams rings spread evenly over
±fov_half_deg, sampled every az_step_deg; each ray returns its first hit with the cylinders'
sides and tops and the boxes (slab test), plus Gaussian range noise σ. Rays that hit only water
return nothing, as on a real lidar. Optional clutter: near-field spray (points just above the
water within spray_radius_m of the vessel, random every scan) and hull self-returns.
All vectorised over rays × objects.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from replay.types import LidarScan


@dataclass(frozen=True)
class Cylinder:
    x: float
    y: float
    radius_m: float
    height_m: float


@dataclass(frozen=True)
class Box:
    xmin: float
    ymin: float
    xmax: float
    ymax: float
    height_m: float


@dataclass(frozen=True)
class LidarModel:
    n_beams: int = 16
    fov_half_deg: float = 15.0
    az_step_deg: float = 0.4
    max_range_m: float = 100.0
    sigma_m: float = 0.015


def pose_matrix(x: float, y: float, yaw_rad: float, z: float = 0.0,
                *, roll_rad: float = 0.0, pitch_rad: float = 0.0) -> NDArray[np.float64]:
    """4x4 parent_from_child for a pose (ZYX: yaw, pitch, roll)."""
    cr, sr = np.cos(roll_rad), np.sin(roll_rad)
    cp, sp = np.cos(pitch_rad), np.sin(pitch_rad)
    cy, sy = np.cos(yaw_rad), np.sin(yaw_rad)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    m = np.eye(4)
    m[:3, :3] = rz @ ry @ rx
    m[:3, 3] = (x, y, z)
    return m


def _ray_dirs(model: LidarModel) -> NDArray[np.float64]:
    el = np.deg2rad(np.linspace(-model.fov_half_deg, model.fov_half_deg, model.n_beams))
    az = np.deg2rad(np.arange(0.0, 360.0, model.az_step_deg))
    e, a = np.meshgrid(el, az, indexing="ij")
    return np.column_stack(
        [(np.cos(e) * np.cos(a)).ravel(), (np.cos(e) * np.sin(a)).ravel(), np.sin(e).ravel()]
    )


def cast(
    origin: NDArray[np.float64],
    dirs: NDArray[np.float64],
    cylinders: tuple[Cylinder, ...],
    boxes: tuple[Box, ...],
) -> NDArray[np.float64]:
    """Distance along each unit ray (K,) to the first object surface; inf on a miss."""
    k = dirs.shape[0]
    best = np.full(k, np.inf)
    o = origin
    if cylinders:
        c = np.array([[q.x, q.y, q.radius_m, q.height_m] for q in cylinders])
        dx, dy, dz = dirs[:, 0:1], dirs[:, 1:2], dirs[:, 2:3]
        ox, oy = o[0] - c[None, :, 0], o[1] - c[None, :, 1]
        a = dx**2 + dy**2
        b = 2 * (ox * dx + oy * dy)
        cc = ox**2 + oy**2 - c[None, :, 2] ** 2
        disc = b**2 - 4 * a * cc
        with np.errstate(invalid="ignore", divide="ignore"):
            t_side = (-b - np.sqrt(disc)) / (2 * a)
            z = o[2] + t_side * dz
            ok = (disc >= 0) & (t_side > 0) & (z >= 0) & (z <= c[None, :, 3])
            t_side = np.where(ok, t_side, np.inf)
            t_top = (c[None, :, 3] - o[2]) / dz
            px, py = o[0] + t_top * dx, o[1] + t_top * dy
            ok_top = (t_top > 0) & ((px - c[None, :, 0]) ** 2 + (py - c[None, :, 1]) ** 2 <= c[None, :, 2] ** 2)
            t_top = np.where(ok_top, t_top, np.inf)
        best = np.minimum(best, np.minimum(t_side, t_top).min(axis=1))
    if boxes:
        lo = np.array([[q.xmin, q.ymin, 0.0] for q in boxes])
        hi = np.array([[q.xmax, q.ymax, q.height_m] for q in boxes])
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / dirs  # (K,3)
            t1 = (lo[None, :, :] - o[None, None, :]) * inv[:, None, :]
            t2 = (hi[None, :, :] - o[None, None, :]) * inv[:, None, :]
        tmin = np.nanmax(np.minimum(t1, t2), axis=2)
        tmax = np.nanmin(np.maximum(t1, t2), axis=2)
        hit = (tmax >= tmin) & (tmax > 0)
        t_box = np.where(hit, np.where(tmin > 0, tmin, np.inf), np.inf)
        best = np.minimum(best, t_box.min(axis=1))
    return best


def simulate_scan(
    *,
    cylinders: tuple[Cylinder, ...] = (),
    boxes: tuple[Box, ...] = (),
    world_from_vessel: NDArray[np.float64],
    vessel_from_sensor: NDArray[np.float64],
    stamp_ns: int,
    frame_id: str = "lidar",
    topic: str = "/lidar/points",
    model: LidarModel = LidarModel(),
    rng: np.random.Generator,
    n_spray: int = 0,
    spray_radius_m: float = 8.0,
    n_self: int = 0,
    hull_half_m: tuple[float, float] = (2.45, 1.2),
) -> LidarScan:
    """One scan in the sensor frame (float32 x, y, z, intensity). See module docstring."""
    wfs = world_from_vessel @ vessel_from_sensor
    dirs_s = _ray_dirs(model)
    dirs_w = dirs_s @ wfs[:3, :3].T
    t = cast(wfs[:3, 3], dirs_w, cylinders, boxes)
    hit = np.isfinite(t) & (t <= model.max_range_m)
    r = t[hit] + rng.normal(0.0, model.sigma_m, int(hit.sum()))
    pts_s = dirs_s[hit] * r[:, None]
    extra = []
    sfw = np.linalg.inv(wfs)
    if n_spray:
        ang = rng.uniform(0, 2 * np.pi, n_spray)
        rad = rng.uniform(1.5, spray_radius_m, n_spray)
        wx = world_from_vessel[0, 3] + rad * np.cos(ang)
        wy = world_from_vessel[1, 3] + rad * np.sin(ang)
        wz = np.abs(rng.normal(0.0, 0.05, n_spray))
        pw = np.column_stack([wx, wy, wz])
        extra.append(pw @ sfw[:3, :3].T + sfw[:3, 3])
    if n_self:
        pv = np.column_stack(
            [
                rng.uniform(-hull_half_m[0], hull_half_m[0], n_self),
                rng.uniform(-hull_half_m[1], hull_half_m[1], n_self),
                rng.uniform(0.0, 1.5, n_self),
            ]
        )
        svf = np.linalg.inv(vessel_from_sensor)
        extra.append(pv @ svf[:3, :3].T + svf[:3, 3])
    allp = np.vstack([pts_s, *extra]) if extra else pts_s
    out = np.zeros((allp.shape[0], 4), np.float32)
    out[:, :3] = allp
    out[:, 3] = 100.0
    return LidarScan(stamp_ns=int(stamp_ns), frame_id=frame_id, topic=topic, points=out)


def four_lidars(mount_height_m: float = 1.6) -> dict[str, NDArray[np.float64]]:
    """vessel_from_sensor for four lidars at the hull corners, facing outwards (like Minion)."""
    out = {}
    for name, x, y, yaw in (
        ("lidar_front", 2.0, 0.0, 0.0),
        ("lidar_left", 0.0, 1.0, np.pi / 2),
        ("lidar_right", 0.0, -1.0, -np.pi / 2),
        ("lidar_rear", -2.0, 0.0, np.pi),
    ):
        out[name] = pose_matrix(x, y, yaw, mount_height_m)
    return out


def h_dock(x0: float, y0: float, *, block_m: float = 2.0, bay_m: float = 3.2,
           height_m: float = 0.4) -> tuple[Box, ...]:
    """An H-shaped dock of blocks: a spine along x with three arms along +y and −y, bays of
    bay_m between arms. Lower-left corner of the spine at (x0, y0)."""
    boxes = []
    arm_x = [x0, x0 + block_m + bay_m, x0 + 2 * (block_m + bay_m)]
    length = arm_x[-1] + block_m - x0
    boxes.append(Box(x0, y0, x0 + length, y0 + block_m, height_m))
    for ax in arm_x:
        boxes.append(Box(ax, y0 + block_m, ax + block_m, y0 + 3 * block_m, height_m))
        boxes.append(Box(ax, y0 - 2 * block_m, ax + block_m, y0, height_m))
    return tuple(boxes)
