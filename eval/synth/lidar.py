"""Multi-beam lidar simulation by ray casting (open3d RaycastingScene, float32 rays).

Sensor model (per lidar): `BeamPattern` beams spread evenly over the vertical field of view
(default 16 beams, -15..+15 deg, 2 deg apart), azimuth steps over a horizontal field of view
centred on the mount's forward axis (default 200 deg in 0.4 deg steps, so four mounts overlap
all round), one sweep per 1/rate_hz, ranges 0.1..130 m, Gaussian range noise sigma 0.015 m.
Each sweep is a snapshot from the pose at its stamp (no motion distortion), so points carry no
per-point time field. Ring = beam index, 0 = lowest beam (Velodyne convention); points are in
azimuth-major order.

What returns:
- obstacle meshes (world frame): boxes (dock blocks), cylinders (cans, markers), spheres
  (Polyform balls), tessellated finely (cylinders 48 sides, spheres resolution 24: < 2 mm
  facet error at these radii);
- the vessel's own hull (pontoon tops and deck tray, cast in the vessel frame) — self returns
  inside the footprint;
- the water plane z = 0 absorbs: a ray that meets water first returns nothing, except clutter
  (`Clutter`): a fraction `spray_fraction` of the water rays within `spray_radius_m`
  horizontally of the sensor returns spray, at the water (range sigma 0.05 m; our default,
  8 m) or, with spray_height_m > 0, from a droplet at a uniform height below spray_height_m
  on the ray's way down (airborne spray, the VRX-style logs' clutter); and, with
  wake_fraction > 0, that fraction of the water rays landing in the wake behind the hull (a
  wedge from the stern, wake_length_m long, widening from the hull width at 0.25 m per m)
  returns from a crest at a uniform height below wake_height_m.
Intensity = 100 * reflectivity * |cos(incidence)| + N(0, 2), clipped to 0..255.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from eval.synth.scenes import Box, Cylinder, SceneObject, Sphere
from eval.synth.vessel import HULL_BOXES_M, rpy_matrix, rpy_quaternion
from replay.types import StaticTransform

HULL_REFLECTIVITY = 0.3
SPRAY_INTENSITY = 5.0


@dataclass(frozen=True)
class Clutter:
    """Transient returns over the water (see the module docstring). Defaults: our shipped logs'."""

    spray_fraction: float = 0.002
    spray_radius_m: float = 8.0
    spray_height_m: float = 0.0
    wake_fraction: float = 0.0
    wake_length_m: float = 12.0
    wake_height_m: float = 0.4

    def __post_init__(self) -> None:
        for name in ("spray_fraction", "wake_fraction"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"Clutter.{name} must be in [0, 1], got {getattr(self, name)!r}")
        for name in ("spray_radius_m", "spray_height_m", "wake_length_m", "wake_height_m"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"Clutter.{name} must be >= 0, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class BeamPattern:
    """Scan pattern of one lidar (angles in degrees, ranges in metres)."""

    n_beams: int = 16
    vfov_deg: tuple[float, float] = (-15.0, 15.0)
    hfov_deg: float = 200.0
    az_step_deg: float = 0.4
    rate_hz: float = 10.0
    min_range_m: float = 0.1
    max_range_m: float = 130.0
    range_sigma_m: float = 0.015

    def directions(self) -> tuple[NDArray[np.float64], NDArray[np.uint16]]:
        """Unit ray directions in the sensor frame (azimuth-major) and the ring of each ray."""
        elev = np.radians(np.linspace(self.vfov_deg[0], self.vfov_deg[1], self.n_beams))
        n_az = int(round(self.hfov_deg / self.az_step_deg))
        az = np.radians((np.arange(n_az) + 0.5) * self.az_step_deg - self.hfov_deg / 2)
        a, e = np.meshgrid(az, elev, indexing="ij")
        d = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=-1)
        ring = np.broadcast_to(np.arange(self.n_beams, dtype=np.uint16), a.shape)
        return d.reshape(-1, 3), ring.reshape(-1).copy()


@dataclass(frozen=True)
class LidarMount:
    """Where a lidar sits on base_link: translation (m), roll/pitch/yaw (rad), stamp phase (s)."""

    name: str
    translation_m: tuple[float, float, float]
    rpy_rad: tuple[float, float, float]
    phase_s: float

    @property
    def frame_id(self) -> str:
        return f"lidar_{self.name}"

    @property
    def topic(self) -> str:
        return f"/lidar/{self.name}/points"

    def vessel_from_sensor(self) -> NDArray[np.float64]:
        m = np.eye(4)
        m[:3, :3] = rpy_matrix(*self.rpy_rad)
        m[:3, 3] = self.translation_m
        return m

    def static_transform(self, stamp_ns: int) -> StaticTransform:
        qx, qy, qz, qw = (float(v) for v in rpy_quaternion(*self.rpy_rad))
        tx, ty, tz = (float(v) for v in self.translation_m)
        return StaticTransform(stamp_ns, "base_link", self.frame_id, (tx, ty, tz), (qx, qy, qz, qw))


# WAM-V mounts: bow and stern crossbars on the centre line, port/starboard on the side arms
# above the pontoons (low enough to see the pontoon tops). Stamps staggered by 25 ms.
DEFAULT_MOUNTS: tuple[LidarMount, ...] = (
    LidarMount("front", (2.2, 0.0, 1.05), (0.0, 0.0, 0.0), 0.000),
    LidarMount("rear", (-2.2, 0.0, 1.05), (0.0, 0.0, np.pi), 0.025),
    LidarMount("port", (0.3, 1.0, 0.95), (0.0, 0.0, np.pi / 2), 0.050),
    LidarMount("starboard", (0.3, -1.0, 0.95), (0.0, 0.0, -np.pi / 2), 0.075),
)


def tilted(mounts: Sequence[LidarMount], pitch_deg: float) -> tuple[LidarMount, ...]:
    """The mounts pitched down by pitch_deg (positive: looking down; ROS pitch is about y)."""
    pitch = float(np.radians(pitch_deg))
    return tuple(replace(m, rpy_rad=(m.rpy_rad[0], m.rpy_rad[1] + pitch, m.rpy_rad[2])) for m in mounts)


def _box_mesh(b: Box) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    hx, hy = b.size_x_m / 2, b.size_y_m / 2
    corners = np.array(
        [[sx * hx, sy * hy, z] for z in (b.zmin_m, b.zmax_m) for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    )
    c, s = np.cos(b.yaw_rad), np.sin(b.yaw_rad)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    verts = corners @ rot.T + (b.cx, b.cy, 0.0)
    faces = np.array(
        [[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
         [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]]
    )
    return verts, faces


def _part_mesh(part: Box | Cylinder | Sphere) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    import open3d as o3d

    if isinstance(part, Box):
        return _box_mesh(part)
    if isinstance(part, Cylinder):
        h = part.zmax_m - part.zmin_m
        m = o3d.geometry.TriangleMesh.create_cylinder(radius=part.radius_m, height=h, resolution=48)
        m.translate((part.cx, part.cy, (part.zmin_m + part.zmax_m) / 2))
    else:
        m = o3d.geometry.TriangleMesh.create_sphere(radius=part.radius_m, resolution=24)
        m.translate((part.cx, part.cy, part.cz_m))
    return np.asarray(m.vertices), np.asarray(m.triangles)


def object_mesh(obj: SceneObject) -> tuple[NDArray[np.float32], NDArray[np.uint32]]:
    """All parts of an object merged into one triangle mesh (float32 vertices, uint32 faces)."""
    vs, fs, base = [], [], 0
    for part in obj.parts:
        v, f = _part_mesh(part)
        vs.append(v)
        fs.append(f + base)
        base += len(v)
    return np.concatenate(vs).astype(np.float32), np.concatenate(fs).astype(np.uint32)


def build_raycasting_scene(meshes: Sequence[tuple[NDArray[np.float32], NDArray[np.uint32]]]) -> Any:
    """open3d RaycastingScene holding the meshes; geometry id i = meshes[i]."""
    import open3d as o3d

    tensor: Any = o3d.core.Tensor
    scene = o3d.t.geometry.RaycastingScene()
    for v, f in meshes:
        scene.add_triangles(tensor(v), tensor(f))
    return scene


def hull_meshes() -> list[tuple[NDArray[np.float32], NDArray[np.uint32]]]:
    out = []
    for xmin, xmax, ymin, ymax, zmin, zmax in HULL_BOXES_M:
        b = Box((xmin + xmax) / 2, (ymin + ymax) / 2, 0.0, xmax - xmin, ymax - ymin, zmin, zmax)
        v, f = _box_mesh(b)
        out.append((v.astype(np.float32), f.astype(np.uint32)))
    return out


@dataclass(frozen=True)
class ScanOutput:
    """One simulated sweep: points (N, 4) float32 x, y, z, intensity in the sensor frame, ring."""

    mount: LidarMount
    points: NDArray[np.float32]
    ring: NDArray[np.uint16]


class LidarSimulator:
    """Ray-cast several lidars against scene objects, the vessel hull and the water plane."""

    def __init__(
        self,
        objects: Sequence[SceneObject],
        *,
        pattern: BeamPattern | None = None,
        mounts: Sequence[LidarMount] = DEFAULT_MOUNTS,
        spray_fraction: float = 0.002,
        spray_radius_m: float = 8.0,
        clutter: Clutter | None = None,
    ) -> None:
        self.pattern = pattern or BeamPattern()
        self.mounts = tuple(mounts)
        self.clutter = clutter or Clutter(spray_fraction=spray_fraction, spray_radius_m=spray_radius_m)
        self.spray_fraction = self.clutter.spray_fraction
        self.spray_radius_m = self.clutter.spray_radius_m
        self._dirs, self._ring = self.pattern.directions()
        self._reflect = np.array([o.reflectivity for o in objects] + [0.0], dtype=np.float64)
        self._world = build_raycasting_scene([object_mesh(o) for o in objects])
        self._hull = build_raycasting_scene(hull_meshes())
        self._n_obj = len(objects)

    @staticmethod
    def _cast(scene: Any, rays: NDArray[np.float32]) -> tuple[NDArray[Any], ...]:
        import open3d as o3d

        tensor: Any = o3d.core.Tensor
        ans = scene.cast_rays(tensor(rays))
        return ans["t_hit"].numpy(), ans["geometry_ids"].numpy(), ans["primitive_normals"].numpy()

    def scan(
        self, world_from_vessel: Sequence[NDArray[np.float64]], rng: np.random.Generator
    ) -> list[ScanOutput]:
        """One sweep of every mount; world_from_vessel[i] is the 4x4 pose at mount i's stamp.

        Random draws (deterministic for the generator state): one uniform per near-field water
        ray (spray), [one uniform height per spray ray when spray_height_m > 0; one uniform per
        water ray in the wake and one height per wake return when wake_fraction > 0,] then one
        range and one intensity normal per returned point.
        """
        rays_w, rays_v = self._rays(world_from_vessel)
        t_obj, gid, n_obj = self._cast(self._world, rays_w)
        t_hull, _, n_hull = self._cast(self._hull, rays_v)
        oz, dz = rays_w[:, 2].astype(np.float64), rays_w[:, 5].astype(np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_water = np.where(dz < -1e-9, -oz / dz, np.inf)
        t_water[~(t_water > 0)] = np.inf
        hull_first = t_hull < np.minimum(t_obj, t_water)
        obj_first = ~hull_first & (t_obj < t_water)
        water = ~hull_first & ~obj_first & np.isfinite(t_water)
        spray, t_clutter = self._clutter(rays_w, t_water, water, world_from_vessel, rng)

        idx = np.flatnonzero(hull_first | obj_first | spray)
        hf, sp = hull_first[idx], spray[idx]
        t = np.where(hf, t_hull[idx], np.where(sp, t_clutter[idx], t_obj[idx])).astype(np.float64)
        sigma = np.where(sp, 0.05, self.pattern.range_sigma_m)
        r = t + rng.normal(0.0, 1.0, size=len(idx)) * sigma
        gid_c = np.where(hf | sp, self._n_obj, np.minimum(gid[idx], self._n_obj)).astype(np.int64)
        refl = np.where(hf, HULL_REFLECTIVITY, self._reflect[gid_c])
        normal = np.where(hf[:, None], n_hull[idx], n_obj[idx]).astype(np.float64)
        dirs = np.where(hf[:, None], rays_v[idx, 3:], rays_w[idx, 3:]).astype(np.float64)
        cos_inc = np.abs(np.einsum("ij,ij->i", normal, dirs))
        inten = np.where(sp, SPRAY_INTENSITY, 100.0 * refl * cos_inc)
        inten = np.clip(inten + rng.normal(0.0, 2.0, size=len(idx)), 0.0, 255.0)
        ok = (r >= self.pattern.min_range_m) & (r <= self.pattern.max_range_m)
        return self._per_mount(idx[ok], r[ok], inten[ok])

    def _rays(self, world_from_vessel: Sequence[NDArray[np.float64]]
              ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """Every mount's beams as rays (origin, direction; mount i's at rows i*n..(i+1)*n), in
        the world frame and in the vessel frame (for the hull)."""
        n = len(self._dirs)
        m = len(self.mounts)
        rays_w = np.empty((m * n, 6), dtype=np.float32)
        rays_v = np.empty((m * n, 6), dtype=np.float32)
        for i, (mount, wfv) in enumerate(zip(self.mounts, world_from_vessel, strict=True)):
            vfs = mount.vessel_from_sensor()
            wfs = wfv @ vfs
            sl = slice(i * n, (i + 1) * n)
            rays_v[sl, :3] = vfs[:3, 3]
            rays_v[sl, 3:] = self._dirs @ vfs[:3, :3].T
            rays_w[sl, :3] = wfs[:3, 3]
            rays_w[sl, 3:] = self._dirs @ wfs[:3, :3].T
        return rays_w, rays_v

    def _clutter(self, rays_w: NDArray[np.float32], t_water: NDArray[np.float64],
                 water: NDArray[np.bool_], world_from_vessel: Sequence[NDArray[np.float64]],
                 rng: np.random.Generator) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
        """Which water rays (`water`: meeting the water first) return clutter, and the ray
        parameter of every return: spray near the sensor (at the water, or airborne with
        spray_height_m > 0), then wake crests behind the hull (wake_fraction > 0)."""
        oz, dz = rays_w[:, 2].astype(np.float64), rays_w[:, 5].astype(np.float64)
        near_water = water & (t_water * np.hypot(rays_w[:, 3], rays_w[:, 4]) < self.spray_radius_m)
        near_idx = np.flatnonzero(near_water)
        spray_idx = near_idx[rng.random(len(near_idx)) < self.spray_fraction]
        spray = np.zeros(len(rays_w), dtype=bool)
        spray[spray_idx] = True
        t_clutter = t_water.copy()
        cl = self.clutter
        if cl.spray_height_m > 0 and spray_idx.size:
            # Airborne spray: the droplet sits on the ray at a uniform height below the sensor's
            # and below spray_height_m.
            h = rng.random(spray_idx.size) * np.minimum(cl.spray_height_m, oz[spray_idx])
            t_clutter[spray_idx] = (h - oz[spray_idx]) / dz[spray_idx]
        if cl.wake_fraction > 0:
            wake_idx = np.flatnonzero(water & ~spray & self._in_wake(rays_w, t_water,
                                                                     world_from_vessel))
            wake_idx = wake_idx[rng.random(wake_idx.size) < cl.wake_fraction]
            if wake_idx.size:
                h = rng.random(wake_idx.size) * np.minimum(cl.wake_height_m, oz[wake_idx])
                t_clutter[wake_idx] = (h - oz[wake_idx]) / dz[wake_idx]
                spray[wake_idx] = True
        return spray, t_clutter

    def _in_wake(self, rays_w: NDArray[np.float32], t_water: NDArray[np.float64],
                 world_from_vessel: Sequence[NDArray[np.float64]]) -> NDArray[np.bool_]:
        """Rays whose water point lies in the wake: a wedge from the stern, wake_length_m long,
        widening from the hull width at 0.25 m per m."""
        n = len(self._dirs)
        wake = np.zeros(len(rays_w), dtype=bool)
        for i, wfv in enumerate(world_from_vessel):
            sl = slice(i * n, (i + 1) * n)
            hit = rays_w[sl, :3].astype(np.float64) + rays_w[sl, 3:].astype(np.float64) * np.where(
                np.isfinite(t_water[sl]), t_water[sl], 0.0)[:, None]
            v = (hit - wfv[:3, 3]) @ wfv[:3, :3]  # vessel frame (R^T (p - t))
            behind = -v[:, 0] - HULL_BOXES_M[0][1]  # metres aft of the stern
            wake[sl] = (behind >= 0) & (behind <= self.clutter.wake_length_m) & (
                np.abs(v[:, 1]) <= HULL_BOXES_M[0][3] + 0.25 * behind)
        return wake

    def _per_mount(self, idx: NDArray[np.int64], r: NDArray[np.float64],
                   inten: NDArray[np.float64]) -> list[ScanOutput]:
        """The returns (ray indices, ranges, intensities) split into one ScanOutput per mount,
        points in the sensor frame."""
        n = len(self._dirs)
        out = []
        bounds = np.searchsorted(idx, np.arange(len(self.mounts) + 1) * n)
        for i, mount in enumerate(self.mounts):
            sel = slice(bounds[i], bounds[i + 1])
            local = idx[sel] - i * n
            xyz = self._dirs[local] * r[sel, None]
            pts = np.column_stack([xyz, inten[sel]]).astype(np.float32)
            out.append(ScanOutput(mount, pts, self._ring[local]))
        return out
