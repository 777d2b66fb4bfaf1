"""Vessel pose over time in a local ENU frame, from NavSatFix + Imu (or nav_msgs/Odometry).

Positions: WGS-84 fixes -> local ENU about the datum with pymap3d.geodetic2enu (float64,
vectorised); fixes with status < 0 (no fix) are ignored. A fix gives the position of its own
frame (the GPS antenna); when the static tree knows `base_link -> <fix frame>`, the lever arm is
removed: p_base = p_antenna - R_world_from_base * t_base_antenna.
Orientation: the Imu quaternion is the imu frame's orientation in ENU (yaw CCW from east);
with `base_link -> imu` known, q_world_base = q_world_imu * conj(q_base_imu). Without an Imu,
the Odometry orientation; with fixes alone, the course over ground (a warning says so).
Interpolation: positions linearly, orientations by quaternion slerp (shortest arc), both
vectorised with searchsorted. No extrapolation: a stamp is valid only if it is bracketed by
two position samples and by two orientation samples that are each at most `max_gap_s` apart
(GPS dropouts longer than that are listed in `dropouts`).
Non-increasing stamps within a source are dropped (counted in `warnings`), never reordered.
The track holds only the small fix/attitude arrays (tens of bytes per sample).
"""

from __future__ import annotations

import bisect
import math
from array import array
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from replay.errors import LogError
from replay.rotation import (
    matrix_to_quat,
    quat_multiply,
    quat_slerp,
    quat_to_matrix,
    quat_to_rpy,
    rpy_to_matrix,
)
from replay.types import Attitude, Datum, NavFix, Odometry, StaticTransform

if TYPE_CHECKING:
    from replay.base import LogReader
    from replay.clock import TimeBase
    from replay.tf import StaticTf

VESSEL_FRAME = "base_link"


@dataclass(frozen=True)
class VesselPose:
    """Vessel (base_link) pose in local ENU. world_from_vessel = T(x, y, z) Rz(yaw) Ry(pitch) Rx(roll)."""

    stamp_ns: int
    x: float
    y: float
    z: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float

    def matrix(self) -> NDArray[np.float64]:
        """4x4 world_from_vessel."""
        m = np.eye(4)
        m[:3, :3] = rpy_to_matrix(
            np.array([self.roll_rad]), np.array([self.pitch_rad]), np.array([self.yaw_rad])
        )[0]
        m[:3, 3] = (self.x, self.y, self.z)
        return m


@dataclass(frozen=True)
class PoseSamples:
    """Vectorised poses; entries with valid=False are NaN."""

    stamp_ns: NDArray[np.int64]
    x: NDArray[np.float64]
    y: NDArray[np.float64]
    z: NDArray[np.float64]
    roll_rad: NDArray[np.float64]
    pitch_rad: NDArray[np.float64]
    yaw_rad: NDArray[np.float64]
    valid: NDArray[np.bool_]

    def __len__(self) -> int:
        return int(self.stamp_ns.shape[0])


# --- the track --------------------------------------------------------------------------------
def _bracket(
    times: NDArray[np.int64], query: NDArray[np.int64], max_gap_ns: int
) -> tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.bool_]]:
    """Left index i, fraction in [t_i, t_{i+1}], and whether the query is bracketed by samples at
    most max_gap_ns apart (a query equal to a sample is always bracketed)."""
    n = times.shape[0]
    if n == 0:
        z = np.zeros(query.shape, dtype=np.intp)
        return z, np.zeros(query.shape), np.zeros(query.shape, dtype=bool)
    right = np.searchsorted(times, query, side="right")
    i = np.clip(right - 1, 0, max(n - 2, 0))
    if n == 1:
        exact = query == times[0]
        return i, np.zeros(query.shape), exact
    t0 = times[i]
    t1 = times[i + 1]
    span = (t1 - t0).astype(np.float64)
    frac = np.clip((query - t0).astype(np.float64) / np.where(span > 0, span, 1.0), 0.0, 1.0)
    inside = (query >= times[0]) & (query <= times[-1])
    ok = inside & (((t1 - t0) <= max_gap_ns) | (query == t0) | (query == t1))
    return i, frac, ok


def _bracket_one(times: list[int], t: int, max_gap_ns: int) -> tuple[int, float] | None:
    """Scalar `_bracket`: (left index, fraction) or None if not bracketed within max_gap_ns."""
    n = len(times)
    if n == 0 or t < times[0] or t > times[-1]:
        return None
    i = bisect.bisect_right(times, t) - 1
    if i >= n - 1:
        return (n - 1, 0.0)  # t == last sample
    t0, t1 = times[i], times[i + 1]
    if t != t0 and t1 - t0 > max_gap_ns:
        return None
    return (i, (t - t0) / (t1 - t0))


def _slerp_one(q0: list[float], q1: list[float], f: float) -> tuple[float, ...]:
    """Scalar `quat_slerp` (shortest arc, normalised)."""
    dot = q0[0] * q1[0] + q0[1] * q1[1] + q0[2] * q1[2] + q0[3] * q1[3]
    if dot < 0:
        q1 = [-c for c in q1]
        dot = -dot
    theta = math.acos(min(1.0, dot))
    if theta < 1e-6:
        w0, w1 = 1.0 - f, f
    else:
        s = math.sin(theta)
        w0, w1 = math.sin((1.0 - f) * theta) / s, math.sin(f * theta) / s
    q = [w0 * a + w1 * b for a, b in zip(q0, q1, strict=True)]
    norm = math.sqrt(sum(c * c for c in q))
    return tuple(c / norm for c in q)


COG_CHORD_M = 1.0
"""Course over ground: heading of the chord between the positions COG_CHORD_M / 2 behind and
ahead of each fix (along the track), so GPS noise of a few cm moves it by a few degrees only."""


def course_over_ground(pos: NDArray[np.float64]) -> NDArray[np.float64]:
    """(N, 4) yaw-only quaternions (x, y, z, w) of the course over ground at each position
    (N, >=2) ENU. Where the vessel has not moved a chord's length at all (stopped), the
    previous heading is held (the first one is back-filled)."""
    xy = pos[:, :2]
    step = np.hypot(*np.diff(xy, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(step)])
    half = COG_CHORD_M / 2
    ahead = np.clip(np.searchsorted(cum, cum + half, side="left"), 0, len(cum) - 1)
    behind = np.clip(np.searchsorted(cum, cum - half, side="right") - 1, 0, len(cum) - 1)
    d = xy[ahead] - xy[behind]
    moved = np.hypot(d[:, 0], d[:, 1]) > 1e-6
    yaw = np.arctan2(d[:, 1], d[:, 0])
    if moved.any():
        idx = np.where(moved, np.arange(len(yaw)), 0)
        np.maximum.accumulate(idx, out=idx)
        first = int(np.flatnonzero(moved)[0])
        idx[:first] = first
        yaw = yaw[idx]
    else:
        yaw = np.zeros(len(yaw))
    q = np.zeros((len(yaw), 4))
    q[:, 2], q[:, 3] = np.sin(yaw / 2), np.cos(yaw / 2)
    return q


def _monotonic(t: NDArray[np.int64]) -> NDArray[np.bool_]:
    """Mask of samples whose stamp is strictly greater than every earlier one."""
    if t.size == 0:
        return np.zeros(0, dtype=bool)
    prev_max = np.maximum.accumulate(t)
    keep = np.ones(t.shape, dtype=bool)
    keep[1:] = t[1:] > prev_max[:-1]
    return keep


class _Columns:
    """Compact numeric columns (array.array) of the pose sources: tens of bytes per sample
    instead of a Python object per record, so memory stays small on long logs."""

    def __init__(self) -> None:
        self.fix_t = array("q")
        self.fix_lla = array("d")
        self.fix_status = array("b")
        self.fix_frame = ""
        self.att_t = array("q")
        self.att_q = array("d")
        self.att_frame = ""
        self.odom_t = array("q")
        self.odom_xyz = array("d")
        self.odom_q = array("d")
        self.odom_child = ""

    def add_fix(self, f: NavFix) -> None:
        self.fix_frame = self.fix_frame or f.frame_id
        self.fix_t.append(f.stamp_ns)
        self.fix_lla.extend((f.lat_deg, f.lon_deg, f.alt_m))
        self.fix_status.append(max(-128, min(127, int(f.status))))

    def add_attitude(self, a: Attitude) -> None:
        self.att_frame = self.att_frame or a.frame_id
        self.att_t.append(a.stamp_ns)
        self.att_q.extend((a.qx, a.qy, a.qz, a.qw))

    def add_odometry(self, o: Odometry) -> None:
        self.odom_child = self.odom_child or o.child_frame_id
        self.odom_t.append(o.stamp_ns)
        self.odom_xyz.extend((o.x, o.y, o.z))
        self.odom_q.extend((o.qx, o.qy, o.qz, o.qw))

    def array(self, name: str, width: int = 0) -> NDArray[Any]:
        """Column `name` as a numpy copy, reshaped to (N, width) when width > 0."""
        col = getattr(self, name)
        dtype = np.int64 if col.typecode == "q" else np.float64
        arr = np.frombuffer(col, dtype=dtype).copy() if len(col) else np.zeros(0, dtype)
        return arr.reshape(-1, width) if width else arr


class PoseTrack:
    """Vessel pose at any time (see module docstring). Build with `from_log` or `from_records`."""

    def __init__(
        self,
        *,
        datum: Datum,
        pos_t_ns: NDArray[np.int64],
        pos_enu: NDArray[np.float64],
        att_t_ns: NDArray[np.int64],
        att_q: NDArray[np.float64],
        max_gap_s: float,
        warnings: Sequence[str] = (),
    ) -> None:
        self.datum = datum
        self.max_gap_s = float(max_gap_s)
        self._max_gap_ns = int(round(max_gap_s * 1e9))
        self._pos_t = pos_t_ns
        self._pos = pos_enu
        self._att_t = att_t_ns
        self._att_q = att_q
        self.warnings: list[str] = list(warnings)
        self._scalar: tuple[list[int], list[int]] | None = None  # stamps, for bisect
        if pos_t_ns.size == 0:
            raise LogError(
                "no valid position samples (no GPS fix with status >= 0, or no odometry)"
            )
        if att_t_ns.size == 0:
            raise LogError("no orientation samples (give an Imu or Odometry topic)")
        gaps = np.diff(pos_t_ns)
        big = np.flatnonzero(gaps > self._max_gap_ns)
        self.dropouts: list[tuple[int, int]] = [
            (int(pos_t_ns[k]), int(pos_t_ns[k + 1])) for k in big
        ]
        self.start_ns = int(max(pos_t_ns[0], att_t_ns[0]))
        self.end_ns = int(min(pos_t_ns[-1], att_t_ns[-1]))

    # --- constructors ---------------------------------------------------------------------
    @classmethod
    def from_records(
        cls,
        fixes: Sequence[NavFix],
        attitudes: Sequence[Attitude],
        *,
        datum: Datum | None = None,
        max_gap_s: float = 1.0,
        odometry: Sequence[Odometry] = (),
        tf: StaticTf | None = None,
        vessel_frame: str = VESSEL_FRAME,
    ) -> PoseTrack:
        """Positions from `fixes` (or from `odometry` if there are no fixes), orientation from
        `attitudes` (or from `odometry`). `tf` (base_link -> gps/imu frames) removes the antenna
        lever arm and the IMU mounting rotation."""
        cols = _Columns()
        for f in fixes:
            cols.add_fix(f)
        for a in attitudes:
            cols.add_attitude(a)
        for o in odometry:
            cols.add_odometry(o)
        return cls._from_columns(
            cols, datum=datum, max_gap_s=max_gap_s, tf=tf, vessel_frame=vessel_frame
        )

    @classmethod
    def _from_columns(
        cls,
        cols: _Columns,
        *,
        datum: Datum | None,
        max_gap_s: float,
        tf: StaticTf | None,
        vessel_frame: str,
    ) -> PoseTrack:
        warn: list[str] = []
        # position: NavSatFix, else Odometry
        gps_frame = ""
        if len(cols.fix_t):
            pos_t, lla = cols.array("fix_t"), cols.array("fix_lla", 3)
            status = np.frombuffer(cols.fix_status, dtype=np.int8)
            ok = (status >= 0) & np.isfinite(lla[:, 0]) & np.isfinite(lla[:, 1])
            if not ok.all():
                warn.append(f"{int((~ok).sum())} GPS fix(es) without a fix (status < 0) ignored")
            pos_t, lla = pos_t[ok], lla[ok]
            if datum is None and lla.shape[0]:
                datum = Datum(float(lla[0, 0]), float(lla[0, 1]), float(lla[0, 2]))
            pos_t, lla = cls._clean(pos_t, lla, "GPS fix", warn)
            pos = cls._enu(lla, datum) if datum is not None else np.zeros((0, 3))
            gps_frame = cols.fix_frame
        elif len(cols.odom_t):
            pos_t, pos = cls._clean(
                cols.array("odom_t"), cols.array("odom_xyz", 3), "odometry", warn
            )
        else:
            pos_t, pos = np.zeros(0, np.int64), np.zeros((0, 3))
        # orientation: Imu, else Odometry, else the GPS course over ground
        if len(cols.att_t):
            att_t, att_q, frame = cols.array("att_t"), cols.array("att_q", 4), cols.att_frame
        elif len(cols.odom_t):
            att_t, att_q = cols.array("odom_t"), cols.array("odom_q", 4)
            frame = cols.odom_child or vessel_frame
        elif len(cols.fix_t) and pos_t.size >= 2:
            att_t, att_q = pos_t, course_over_ground(pos)
            frame = vessel_frame
            warn.append(
                "no Imu or Odometry orientation: heading from the GPS course over ground (roll and "
                "pitch taken as 0; wrong while the vessel drifts sideways, turns on the spot or stops)"
            )
        else:
            att_t, att_q, frame = np.zeros(0, np.int64), np.zeros((0, 4)), vessel_frame
        att_t, att_q = cls._clean(att_t, att_q, "orientation", warn)
        if att_q.size:
            norms = np.linalg.norm(att_q, axis=1)
            good = norms > 1e-9
            if not good.all():
                warn.append(f"{int((~good).sum())} zero orientation quaternion(s) dropped")
            att_t, att_q = att_t[good], att_q[good] / norms[good, None]
            base_from_sensor = cls._mount(tf, frame, vessel_frame)
            if base_from_sensor is not None:
                q_bs = matrix_to_quat(base_from_sensor[:3, :3])
                conj = np.array([-q_bs[0], -q_bs[1], -q_bs[2], q_bs[3]])
                att_q = quat_multiply(att_q, np.broadcast_to(conj, att_q.shape))
        if datum is None:
            datum = Datum(0.0, 0.0, 0.0)
        track = cls(
            datum=datum,
            pos_t_ns=pos_t,
            pos_enu=pos,
            att_t_ns=att_t,
            att_q=att_q,
            max_gap_s=max_gap_s,
            warnings=warn,
        )
        lever = cls._mount(tf, gps_frame, vessel_frame) if gps_frame else None
        if lever is not None and np.any(lever[:3, 3] != 0):
            track._remove_lever_arm(lever[:3, 3])
        return track

    @classmethod
    def from_log(
        cls,
        reader: LogReader,
        *,
        fix_topic: str | None,
        imu_topic: str | None = None,
        odom_topic: str | None = None,
        datum: Datum | None = None,
        max_gap_s: float = 1.0,
        tf: StaticTf | None = None,
        tf_topic: str | None = "/tf_static",
        vessel_frame: str = VESSEL_FRAME,
        time_base: TimeBase | None = None,
    ) -> PoseTrack:
        """Read the fix/imu/odom topics (only those) and build the track. The static tree comes
        from `tf`, else from `tf_topic` when the log has it (None: no lever-arm correction);
        `vessel_frame` is the frame the track describes (VRX: "wamv/base_link"); `time_base`
        (replay.clock) restamps the records (default: header stamps as they are)."""
        from replay.tf import StaticTf

        topics = [t for t in (fix_topic, imu_topic, odom_topic) if t]
        if not topics:
            raise LogError(f"{reader.path}: PoseTrack needs a fix_topic or an odom_topic")
        cols = _Columns()
        tfs: list[StaticTransform] = []
        want_tf = tf is None and tf_topic is not None and tf_topic in reader.topics()
        read: list[str] = (
            [*topics, tf_topic] if want_tf and tf_topic and tf_topic not in topics else topics
        )
        restamp = time_base is not None and not time_base.identity
        for _topic, _t, rec in reader.messages(topics=read):
            if restamp and not isinstance(rec, StaticTransform):
                assert time_base is not None
                rec = replace(rec, stamp_ns=time_base.stamp(rec.stamp_ns, _t))
            if isinstance(rec, NavFix):
                cols.add_fix(rec)
            elif isinstance(rec, Attitude):
                cols.add_attitude(rec)
            elif isinstance(rec, Odometry):
                cols.add_odometry(rec)
            elif isinstance(rec, StaticTransform):
                tfs.append(rec)
        if want_tf:
            tf = StaticTf.from_transforms(tfs)
        try:
            return cls._from_columns(
                cols, datum=datum, max_gap_s=max_gap_s, tf=tf, vessel_frame=vessel_frame
            )
        except LogError as exc:
            raise LogError(
                f"{reader.path}: cannot build the vessel track from {', '.join(topics)}: {exc}"
            ) from exc

    # --- construction helpers ------------------------------------------------------------
    @staticmethod
    def _clean(
        t: NDArray[np.int64], values: NDArray[np.float64], what: str, warn: list[str]
    ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        keep = _monotonic(t)
        if not keep.all():
            warn.append(f"{int((~keep).sum())} {what} sample(s) with non-increasing stamps dropped")
        return t[keep], values[keep]

    @staticmethod
    def _enu(lla: NDArray[np.float64], datum: Datum) -> NDArray[np.float64]:
        import pymap3d as pm

        if lla.shape[0] == 0:
            return np.zeros((0, 3))
        e, n, u = pm.geodetic2enu(
            lla[:, 0], lla[:, 1], lla[:, 2], datum.lat_deg, datum.lon_deg, datum.alt_m
        )
        return np.column_stack([e, n, u]).astype(np.float64)

    @staticmethod
    def _mount(tf: StaticTf | None, frame: str, vessel_frame: str) -> NDArray[np.float64] | None:
        """base_link_from_<frame>, or None if unknown or the frame is base_link itself."""
        if tf is None or not frame or frame.lstrip("/") == vessel_frame.lstrip("/"):
            return None
        try:
            return tf.lookup(vessel_frame, frame)
        except LogError:
            return None

    def _remove_lever_arm(self, t_base_gps: NDArray[np.float64]) -> None:
        """p_base = p_gps - R_world_from_base(t) t_base_gps at every fix (orientation held at the
        nearest sample outside the attitude range: only the lever arm uses it)."""
        i, frac, _ok = _bracket(
            self._att_t, np.clip(self._pos_t, self._att_t[0], self._att_t[-1]), 1 << 62
        )
        if self._att_t.size == 1:
            q = np.repeat(self._att_q, self._pos_t.size, axis=0)
        else:
            q = quat_slerp(self._att_q[i], self._att_q[i + 1], frac)
        rot = quat_to_matrix(q)
        self._pos = self._pos - np.einsum("nij,j->ni", rot, t_base_gps)
        self._scalar = None

    # --- queries --------------------------------------------------------------------------
    def _interp(
        self, stamps: NDArray[np.int64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
        ip, fp, okp = _bracket(self._pos_t, stamps, self._max_gap_ns)
        ia, fa, oka = _bracket(self._att_t, stamps, self._max_gap_ns)
        if self._pos_t.size == 1:
            pos = np.repeat(self._pos, stamps.size, axis=0)
        else:
            pos = self._pos[ip] + fp[:, None] * (self._pos[ip + 1] - self._pos[ip])
        if self._att_t.size == 1:
            q = np.repeat(self._att_q, stamps.size, axis=0)
        else:
            q = quat_slerp(self._att_q[ia], self._att_q[ia + 1], fa)
        return pos, q, okp & oka

    def sample(self, stamps_ns: ArrayLike) -> PoseSamples:
        """Poses at many stamps at once; valid=False (values NaN) outside the track, in a GPS
        dropout or an IMU gap longer than max_gap_s."""
        stamps = np.atleast_1d(np.asarray(stamps_ns, dtype=np.int64))
        pos, q, ok = self._interp(stamps)
        roll, pitch, yaw = quat_to_rpy(q)
        nan = np.where(ok, 0.0, np.nan)
        return PoseSamples(
            stamp_ns=stamps,
            x=pos[:, 0] + nan,
            y=pos[:, 1] + nan,
            z=pos[:, 2] + nan,
            roll_rad=roll + nan,
            pitch_rad=pitch + nan,
            yaw_rad=yaw + nan,
            valid=ok,
        )

    def _interp_one(
        self, stamp_ns: int
    ) -> tuple[tuple[float, float, float], tuple[float, ...]] | None:
        """Scalar twin of `_interp` (same rules, plain Python: ~10x faster for one stamp)."""
        if self._scalar is None:
            self._scalar = (self._pos_t.tolist(), self._att_t.tolist())
        pos_t, att_t = self._scalar
        pos, att_q = self._pos, self._att_q
        t = int(stamp_ns)
        p = _bracket_one(pos_t, t, self._max_gap_ns)
        a = _bracket_one(att_t, t, self._max_gap_ns)
        if p is None or a is None:
            return None
        i, f = p
        p0, p1 = pos[i].tolist(), pos[min(i + 1, len(pos_t) - 1)].tolist()
        xyz = (
            p0[0] + f * (p1[0] - p0[0]),
            p0[1] + f * (p1[1] - p0[1]),
            p0[2] + f * (p1[2] - p0[2]),
        )
        j, g = a
        q = _slerp_one(att_q[j].tolist(), att_q[min(j + 1, len(att_t) - 1)].tolist(), g)
        return xyz, q

    def pose_at(self, stamp_ns: int) -> VesselPose | None:
        """The pose at one stamp, or None where `sample` says invalid."""
        r = self._interp_one(stamp_ns)
        if r is None:
            return None
        (x, y, z), q = r
        roll, pitch, yaw = quat_to_rpy(np.asarray(q))
        return VesselPose(int(stamp_ns), x, y, z, float(roll), float(pitch), float(yaw))

    def world_from_vessel_many(
        self, stamps_ns: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """(N, 4, 4) world_from_vessel matrices (NaN where invalid) and the valid mask."""
        stamps = np.atleast_1d(np.asarray(stamps_ns, dtype=np.int64))
        pos, q, ok = self._interp(stamps)
        m = np.zeros((stamps.size, 4, 4))
        m[:, :3, :3] = quat_to_matrix(q)
        m[:, :3, 3] = pos
        m[:, 3, 3] = 1.0
        m[~ok] = np.nan
        return m, ok

    def world_from_vessel(self, stamp_ns: int) -> NDArray[np.float64] | None:
        """4x4 world_from_vessel at one stamp, or None (outside the track / in a dropout)."""
        r = self._interp_one(stamp_ns)
        if r is None:
            return None
        xyz, (x, y, z, w) = r
        return np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w), xyz[0]],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w), xyz[1]],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y), xyz[2]],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )

    def in_dropout(self, stamp_ns: int) -> bool:
        return any(a < stamp_ns < b for a, b in self.dropouts)

    @property
    def n_fixes(self) -> int:
        return int(self._pos_t.size)

    @property
    def n_attitudes(self) -> int:
        return int(self._att_t.size)

    def __repr__(self) -> str:
        return (
            f"PoseTrack({self.n_fixes} positions, {self.n_attitudes} attitudes, "
            f"{(self.end_ns - self.start_ns) / 1e9:.1f} s, {len(self.dropouts)} dropout(s))"
        )
