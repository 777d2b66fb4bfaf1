"""The synthetic vessel: a 16-ft WAM-V driving a filleted polyline at constant speed.

Path model: a polyline whose corners are replaced by circular fillet arcs (radius per corner,
metres), so heading is continuous and curvature is 0 or 1/radius. Sampling by arc length is
vectorised (numpy searchsorted over the primitive table).

Motion model: constant speed along the path; small sea-state roll/pitch (two sinusoids each,
random phases from the seed, |roll| <= 1.5 deg, |pitch| <= 1.0 deg) and heave (<= 3 cm). The IMU
rates/accelerations are the analytic derivatives of this model, so IMU and lidar agree.

Frames: base_link x forward, y left, z up, origin at the hull centre on the waterline. World is
local ENU; yaw CCW from east. world_from_vessel = T(x, y, z) Rz(yaw) Ry(pitch) Rx(roll).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from replay.rotation import rpy_to_matrix, rpy_to_quat

VESSEL_LENGTH_M = 4.9
VESSEL_WIDTH_M = 2.4
GRAVITY_M_S2 = 9.80665

# Hull boxes in base_link, (xmin, xmax, ymin, ymax, zmin, zmax): the two pontoons and the deck
# tray; the lidars see their tops ("self returns" inside the vessel footprint).
HULL_BOXES_M: tuple[tuple[float, float, float, float, float, float], ...] = (
    (-2.45, 2.45, 0.70, 1.20, -0.15, 0.35),
    (-2.45, 2.45, -1.20, -0.70, -0.15, 0.35),
    (-1.20, 1.20, -0.70, 0.70, 0.50, 0.60),
)


@dataclass(frozen=True)
class FilletPath:
    """Polyline with circular fillets. Primitives: kind 0 = line, 1 = arc.

    Arrays (one row per primitive): s0 (start arc length), length, x0, y0, heading0 (at start),
    curvature (signed, 1/m; 0 for lines). Arcs are integrated exactly from their start pose.
    """

    s0: NDArray[np.float64]
    length: NDArray[np.float64]
    x0: NDArray[np.float64]
    y0: NDArray[np.float64]
    heading0: NDArray[np.float64]
    curvature: NDArray[np.float64]
    closed: bool
    vertices: tuple[tuple[float, float], ...] = field(default=())

    @property
    def total_length_m(self) -> float:
        return float(self.s0[-1] + self.length[-1])

    @classmethod
    def from_vertices(
        cls,
        vertices: Sequence[tuple[float, float]],
        *,
        radius_m: float | Sequence[float],
        closed: bool,
    ) -> FilletPath:
        """Fillet each corner with a tangent arc of its radius. Raises ValueError if two fillets
        overlap on a leg (leg too short for the radii)."""
        v = np.asarray(vertices, dtype=np.float64)
        n = len(v)
        if n < 2 or (closed and n < 3):
            raise ValueError("a path needs at least 2 vertices (3 when closed)")
        radii = np.broadcast_to(np.asarray(radius_m, dtype=np.float64), (n,)).copy()
        corners = range(n) if closed else range(1, n - 1)
        # Per corner: tangent points t_in, t_out, heading in, signed turn angle.
        t_in: dict[int, NDArray[np.float64]] = {}
        t_out: dict[int, NDArray[np.float64]] = {}
        turn: dict[int, float] = {}
        for i in corners:
            p_prev, p, p_next = v[(i - 1) % n], v[i], v[(i + 1) % n]
            u_in = (p - p_prev) / np.linalg.norm(p - p_prev)
            u_out = (p_next - p) / np.linalg.norm(p_next - p)
            ang = float(np.arctan2(u_in[0] * u_out[1] - u_in[1] * u_out[0], u_in @ u_out))
            tl = radii[i] * np.tan(abs(ang) / 2.0)
            t_in[i], t_out[i], turn[i] = p - u_in * tl, p + u_out * tl, ang
        rows: list[tuple[float, float, float, float, float]] = []  # len, x0, y0, h0, kappa

        order = list(range(n)) if closed else list(range(n - 1))
        for i in order:
            j = (i + 1) % n
            a = t_out.get(i, v[i])
            b = t_in.get(j, v[j])
            seg = v[j] - v[i]
            if (b - a) @ seg < -1e-9:
                raise ValueError(f"leg {i}->{j} too short for its fillet radii")
            rows.append((float(np.hypot(*(b - a))), a[0], a[1], float(np.arctan2(seg[1], seg[0])), 0.0))
            if j in turn:
                h0 = float(np.arctan2(seg[1], seg[0]))
                kappa = np.sign(turn[j]) / radii[j]
                rows.append((abs(turn[j]) * radii[j], b[0], b[1], h0, kappa))
        arr = np.asarray(rows, dtype=np.float64)
        s0 = np.concatenate([[0.0], np.cumsum(arr[:-1, 0])])
        return cls(
            s0=s0,
            length=arr[:, 0],
            x0=arr[:, 1],
            y0=arr[:, 2],
            heading0=arr[:, 3],
            curvature=arr[:, 4],
            closed=closed,
            vertices=tuple((float(a), float(b)) for a, b in v),
        )

    def _locate(self, s_m: ArrayLike) -> tuple[NDArray[np.intp], NDArray[np.float64]]:
        s = np.asarray(s_m, dtype=np.float64)
        total = self.total_length_m
        s = np.mod(s, total) if self.closed else np.clip(s, 0.0, total)
        idx = np.clip(np.searchsorted(self.s0, s, side="right") - 1, 0, len(self.s0) - 1)
        return idx, s - self.s0[idx]

    def sample(self, s_m: ArrayLike) -> tuple[NDArray[np.float64], ...]:
        """(x, y, heading_rad, curvature_1_m) at arc lengths s (wrapped when closed)."""
        idx, ds = self._locate(s_m)
        k = self.curvature[idx]
        h0 = self.heading0[idx]
        h = h0 + k * ds
        straight = np.abs(k) < 1e-12
        ksafe = np.where(straight, 1.0, k)
        x = self.x0[idx] + np.where(straight, ds * np.cos(h0), (np.sin(h) - np.sin(h0)) / ksafe)
        y = self.y0[idx] + np.where(straight, ds * np.sin(h0), (np.cos(h0) - np.cos(h)) / ksafe)
        return x, y, np.arctan2(np.sin(h), np.cos(h)), k

    def project(self, x: float, y: float, *, step_m: float = 0.01) -> float:
        """Arc length of the path point nearest (x, y) (dense sampling, step_m metres)."""
        s = np.arange(0.0, self.total_length_m, step_m)
        px, py, _, _ = self.sample(s)
        return float(s[np.argmin((px - x) ** 2 + (py - y) ** 2)])

    def polyline(self, *, step_m: float = 0.25) -> NDArray[np.float64]:
        """(M, 2) dense samples of the path (for clearance checks and plots)."""
        s = np.arange(0.0, self.total_length_m + step_m, step_m)
        x, y, _, _ = self.sample(np.minimum(s, self.total_length_m))
        return np.column_stack([x, y])


@dataclass(frozen=True)
class SeaState:
    """Roll/pitch/heave as sums of two sinusoids each: amplitude (rad or m), period (s), phase."""

    roll_amp_rad: tuple[float, float]
    roll_period_s: tuple[float, float]
    roll_phase_rad: tuple[float, float]
    pitch_amp_rad: tuple[float, float]
    pitch_period_s: tuple[float, float]
    pitch_phase_rad: tuple[float, float]
    heave_amp_m: float
    heave_period_s: float
    heave_phase_rad: float

    @classmethod
    def from_rng(cls, rng: np.random.Generator) -> SeaState:
        ph = rng.uniform(0.0, 2 * np.pi, size=5)
        return cls(
            roll_amp_rad=(np.radians(1.1), np.radians(0.4)),
            roll_period_s=(3.1, 1.9),
            roll_phase_rad=(float(ph[0]), float(ph[1])),
            pitch_amp_rad=(np.radians(0.7), np.radians(0.3)),
            pitch_period_s=(2.3, 1.4),
            pitch_phase_rad=(float(ph[2]), float(ph[3])),
            heave_amp_m=0.03,
            heave_period_s=2.7,
            heave_phase_rad=float(ph[4]),
        )

    @staticmethod
    def _wave(
        t: NDArray[np.float64],
        amps: tuple[float, float],
        periods: tuple[float, float],
        phases: tuple[float, float],
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        val = np.zeros_like(t)
        rate = np.zeros_like(t)
        for a, p, f in zip(amps, periods, phases, strict=True):
            w = 2 * np.pi / p
            val = val + a * np.sin(w * t + f)
            rate = rate + a * w * np.cos(w * t + f)
        return val, rate

    def evaluate(self, t_s: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
        """(roll, roll_rate, pitch, pitch_rate, heave, heave_acc) at times t_s."""
        r, rd = self._wave(t_s, self.roll_amp_rad, self.roll_period_s, self.roll_phase_rad)
        p, pd = self._wave(t_s, self.pitch_amp_rad, self.pitch_period_s, self.pitch_phase_rad)
        w = 2 * np.pi / self.heave_period_s
        z = self.heave_amp_m * np.sin(w * t_s + self.heave_phase_rad)
        zdd = -self.heave_amp_m * w * w * np.sin(w * t_s + self.heave_phase_rad)
        return r, rd, p, pd, z, zdd


@dataclass(frozen=True)
class VesselState:
    """Vectorised vessel state at times t_s (all arrays of the same shape)."""

    t_s: NDArray[np.float64]
    x: NDArray[np.float64]
    y: NDArray[np.float64]
    z: NDArray[np.float64]
    roll_rad: NDArray[np.float64]
    pitch_rad: NDArray[np.float64]
    yaw_rad: NDArray[np.float64]
    body_rate_rad_s: NDArray[np.float64]  # (N, 3) about base_link x, y, z
    body_accel_m_s2: NDArray[np.float64]  # (N, 3) specific force in base_link (gravity incl.)

    def rotation(self) -> NDArray[np.float64]:
        """(N, 3, 3) world_from_vessel rotations Rz(yaw) Ry(pitch) Rx(roll)."""
        return rpy_matrix(self.roll_rad, self.pitch_rad, self.yaw_rad)

    def matrix(self) -> NDArray[np.float64]:
        """(N, 4, 4) world_from_vessel."""
        m = np.zeros((*self.x.shape, 4, 4))
        m[..., :3, :3] = self.rotation()
        m[..., 0, 3], m[..., 1, 3], m[..., 2, 3] = self.x, self.y, self.z
        m[..., 3, 3] = 1.0
        return m

    def quaternion_xyzw(self) -> NDArray[np.float64]:
        """(N, 4) world_from_vessel quaternion x, y, z, w (ZYX yaw-pitch-roll)."""
        return rpy_quaternion(self.roll_rad, self.pitch_rad, self.yaw_rad)


rpy_matrix = rpy_to_matrix    # Rz(yaw) Ry(pitch) Rx(roll), vectorised: (..., 3, 3)


def rpy_quaternion(roll: ArrayLike, pitch: ArrayLike, yaw: ArrayLike) -> NDArray[np.float64]:
    """Quaternion (x, y, z, w) of Rz(yaw) Ry(pitch) Rx(roll), vectorised: (..., 4), with the
    sign chosen so that w >= 0 (the synthesizer writes one of the two equal quaternions)."""
    q = rpy_to_quat(roll, pitch, yaw)
    return np.where(q[..., 3:4] < 0, -q, q)


@dataclass(frozen=True)
class VesselMotion:
    """Vessel driving `path` at `speed_m_s`, at arc length `s_start_m` when t = 0."""

    path: FilletPath
    speed_m_s: float
    s_start_m: float
    sea: SeaState

    def state(self, t_s: ArrayLike) -> VesselState:
        t = np.atleast_1d(np.asarray(t_s, dtype=np.float64))
        x, y, yaw, kappa = self.path.sample(self.s_start_m + self.speed_m_s * t)
        roll, roll_d, pitch, pitch_d, z, zdd = self.sea.evaluate(t)
        yaw_d = kappa * self.speed_m_s
        # Small-angle body rates (exact for the Euler-rate kinematics to first order).
        rates = np.column_stack(
            [
                roll_d - np.sin(pitch) * yaw_d,
                np.cos(roll) * pitch_d + np.sin(roll) * np.cos(pitch) * yaw_d,
                -np.sin(roll) * pitch_d + np.cos(roll) * np.cos(pitch) * yaw_d,
            ]
        )
        # Specific force: R^T (a_world + g z_hat); a_world = centripetal + heave.
        v2k = self.speed_m_s**2 * kappa
        a_world = np.column_stack([-np.sin(yaw) * v2k, np.cos(yaw) * v2k, zdd + GRAVITY_M_S2])
        rot = rpy_matrix(roll, pitch, yaw)
        accel = np.einsum("nji,nj->ni", rot, a_world)
        return VesselState(t, x, y, z, roll, pitch, yaw, rates, accel)


@dataclass(frozen=True)
class GnssNoise:
    """Position error of the GNSS fixes (metres, per axis; seconds).

    correlation_s = 0: white noise per fix (our RTK default: 2 cm horizontal, 4 cm vertical).
    correlation_s > 0: a first-order Gauss-Markov process per axis, stationary σ, correlation
    time correlation_s (a GNSS receiver's error wanders: multipath and atmosphere change over
    seconds), e_k = a e_(k-1) + σ √(1 − a²) w_k, a = exp(−dt / correlation_s), started in its
    stationary distribution. A standalone GNSS is σ ≈ 0.3 m, correlated over ~10 s."""

    sigma_h_m: float = 0.02
    sigma_v_m: float = 0.04
    correlation_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("sigma_h_m", "sigma_v_m", "correlation_s"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"GnssNoise.{name} must be >= 0, got {getattr(self, name)!r}")

    @property
    def sigma_m(self) -> NDArray[np.float64]:
        return np.array([self.sigma_h_m, self.sigma_h_m, self.sigma_v_m])


class GnssError:
    """The GNSS error stream of a GnssNoise (carried across calls, deterministic for the draws).
    step(w) turns unit normals w (n, 3) into errors (n, 3), east/north/up, metres."""

    def __init__(self, noise: GnssNoise, *, step_s: float, w0: NDArray[np.float64] | None = None):
        self.noise = noise
        self.a = float(np.exp(-step_s / noise.correlation_s)) if noise.correlation_s > 0 else 0.0
        self.state_m = (np.zeros(3) if w0 is None else np.asarray(w0, dtype=np.float64)) * noise.sigma_m

    def step(self, w: NDArray[np.float64]) -> NDArray[np.float64]:
        sig = self.noise.sigma_m
        if self.a == 0.0 or w.shape[0] == 0:
            return w * sig
        from scipy.signal import lfilter

        b = sig * np.sqrt(1.0 - self.a**2)
        out = np.empty_like(w)
        for j in range(3):
            out[:, j], _ = lfilter([b[j]], [1.0, -self.a], w[:, j], zi=[self.a * self.state_m[j]])
        self.state_m = out[-1].copy()
        return out
