"""Write a synthetic log of a scene plus its task and truth files (streaming, deterministic).

Time base: the log starts at LOG_START_NS (2018-12-13T22:00:00Z, fixed; no wall clock). The
log is produced in windows of one lidar period (0.1 s): per window the vessel state is evaluated
at every event time, the four lidars are ray cast, and the window's messages are written in log
time order, so memory does not grow with the duration.

Topics and rates (the default "vvplan" sensor suite; `eval/synth/suites.py` has the others, e.g.
"vrx" with VRX's names, one 360 deg lidar and sim-time stamps): /lidar/{front,rear,port,starboard}/points PointCloud2 10 Hz (stamps staggered
0/25/50/75 ms), /gps/fix NavSatFix 10 Hz (status 2 = GBAS/RTK-like fix, sigma 2 cm horizontal /
4 cm vertical), /imu/data Imu 50 Hz (orientation in ENU; gyro white noise 0.002 rad/s, accel
0.02 m/s^2), /tf_static once at t = 0 (base_link -> lidar_*, gps, imu). With ins_noise=False,
fixes and orientations are exact.

INS orientation error (a high-grade dual-antenna RTK GNSS/INS, as the paper's vessel carries):
a first-order Gauss-Markov process per axis, stationary sigma 0.02 deg roll/pitch and 0.03 deg
yaw, correlation time 10 s (INS_CORRELATION_S). Such units are specified at a few hundredths
of a degree RMS (heading ~0.02-0.03 deg with a 2-4 m antenna baseline, roll/pitch ~0.01-0.02
deg), and their error is low-frequency (the Kalman filter's estimate wanders slowly), not white
per sample. (Until 2026-12 the model was white noise of 0.05 deg roll/pitch, 0.1 deg yaw per
50 Hz sample - pessimistic; at the dock's 60-80 m range it scattered wall returns 0.3 m.) The GPS/INS reports
the position of the base_link origin (lever arm compensated in the INS), so the gps frame
coincides with base_link. Header stamps equal log times.

Random streams (numpy default_rng via SeedSequence(seed).spawn): sea state, lidar noise, INS
noise — independent, so switching INS noise off leaves the lidar points bit-identical.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from eval.formats.truth import TruthObstacle, truth_document, truth_path_for_output, write_json
from eval.synth.lidar import DEFAULT_MOUNTS, BeamPattern, Clutter, LidarMount, LidarSimulator
from eval.synth.scenes import Scene, get_scene
from eval.synth.suites import VVPLAN_START_NS, SensorSuite, get_suite
from eval.synth.vessel import (
    VESSEL_LENGTH_M,
    VESSEL_WIDTH_M,
    GnssError,
    GnssNoise,
    SeaState,
    VesselMotion,
    VesselState,
    rpy_quaternion,
)
from replay.types import Attitude, LidarScan, NavFix, StaticTransform
from replay.writers import LogWriter, open_writer

LOG_START_NS = VVPLAN_START_NS  # 2018-12-13T22:00:00Z (the default suite's start)
GPS_RATE_HZ = 10
IMU_RATE_HZ = 50
TRUTH_RATE_HZ = 10
GPS_SIGMA_H_M = 0.02
GPS_SIGMA_V_M = 0.04
IMU_SIGMA_RP_RAD = float(np.radians(0.02))
IMU_SIGMA_YAW_RAD = float(np.radians(0.03))
INS_CORRELATION_S = 10.0
GYRO_SIGMA_RAD_S = 0.002
ACCEL_SIGMA_M_S2 = 0.02
PLANNER_PARAMS = {"d_min": 1.5, "d_safe": 5.0, "turn_radius": 2.5, "budget_ms": 1000}
FORMAT_SUFFIX = {"mcap": ".mcap", "ros1": ".bag", "ros2-db3": "", "ros2-mcap": ""}


@dataclass(frozen=True)
class SynthResult:
    """What `synthesize` wrote."""

    log_path: Path
    tasks_path: Path
    truth_path: Path
    duration_s: float
    message_count: int
    scan_count: int
    point_count: int


def tasks_path_for_output(log_path: str | Path) -> Path:
    """`<stem>.tasks.json` beside the log (a ROS2 bag folder: `<dir>.tasks.json`)."""
    p = Path(log_path)
    if p.suffix in (".mcap", ".bag", ".db3"):
        return p.with_suffix(".tasks.json")
    return p.with_name(p.name + ".tasks.json")


def _static_transforms(stamp_ns: int) -> list[StaticTransform]:
    return get_suite("vvplan").static_transforms(stamp_ns)


def _lidar_info(pattern: BeamPattern, mounts: tuple[LidarMount, ...] = DEFAULT_MOUNTS) -> dict[str, Any]:
    info = {
        m.name: {
            "topic": m.topic,
            "frame_id": m.frame_id,
            "translation_m": list(m.translation_m),
            "rpy_rad": [round(float(a), 9) for a in m.rpy_rad],
            "stamp_offset_s": m.phase_s,
        }
        for m in mounts
    }
    return {"mounts": info, "pattern": asdict(pattern)}


def sensors_document(gnss: GnssNoise, pattern: BeamPattern) -> dict[str, Any]:
    """The task file's "sensors" key: the accuracy and lidar model the log's sensors declare
    (perception derives its noise-dependent parameters from it: PerceptionParams.for_sensors)."""
    return {
        "gnss_sigma_m": gnss.sigma_h_m,
        "gnss_correlation_s": gnss.correlation_s,
        "heading_sigma_deg": float(np.degrees(IMU_SIGMA_YAW_RAD)),
        "lidar": {"beams": pattern.n_beams, "vfov_deg": list(pattern.vfov_deg),
                  "hfov_deg": pattern.hfov_deg, "range_sigma_m": pattern.range_sigma_m},
    }


def _tasks_document(
    scene: Scene, duration_s: float, suite: SensorSuite | None = None,
    sensors: dict[str, Any] | None = None,
) -> dict[str, Any]:
    requests = [r for r in scene.requests if float(r["t_s"]) <= duration_s]
    topics = (suite or get_suite("vvplan")).task_topics()
    doc: dict[str, Any] = {
        "scene": scene.name,
        "datum": dict(scene.datum),
        **({"topics": topics} if topics is not None else {}),
        "params": dict(PLANNER_PARAMS),
        "requests": requests,
        "heading_convention": "ENU yaw in radians: 0 = east, counter-clockwise positive",
        "notes": scene.notes,
    }
    if sensors is not None:
        doc["sensors"] = sensors
    if len(requests) < len(scene.requests):
        doc["dropped_requests"] = [r["name"] for r in scene.requests if r not in requests]
    return doc


Event = tuple[int, int, Callable[[], None]]
"""(log time ns, tie-break order, write call): a window's messages are sorted by the first two."""

_GPS_COV = (GPS_SIGMA_H_M**2, 0.0, 0.0, 0.0, GPS_SIGMA_H_M**2, 0.0, 0.0, 0.0, GPS_SIGMA_V_M**2)
_ORI_COV = (IMU_SIGMA_RP_RAD**2, 0.0, 0.0, 0.0, IMU_SIGMA_RP_RAD**2, 0.0, 0.0, 0.0, IMU_SIGMA_YAW_RAD**2)
_GYRO_COV = tuple(float(v) for v in np.diag([GYRO_SIGMA_RAD_S**2] * 3).reshape(-1))
_ACC_COV = tuple(float(v) for v in np.diag([ACCEL_SIGMA_M_S2**2] * 3).reshape(-1))


class OrientationError:
    """The INS orientation error (roll, pitch, yaw) as a first-order Gauss-Markov process:
    e_k = a e_(k-1) + sigma sqrt(1 - a^2) w_k, a = exp(-dt / INS_CORRELATION_S), w_k ~ N(0, 1),
    started in its stationary distribution (e_0 ~ N(0, sigma^2)) and carried across windows.
    Exact for the fixed IMU step dt; vectorised with scipy.signal.lfilter."""

    def __init__(self, rng: np.random.Generator, *, step_s: float):
        self.sigma_rad = np.array([IMU_SIGMA_RP_RAD, IMU_SIGMA_RP_RAD, IMU_SIGMA_YAW_RAD])
        self.a = float(np.exp(-step_s / INS_CORRELATION_S))
        self.state_rad = rng.normal(size=3) * self.sigma_rad

    def step(self, w: NDArray[np.float64]) -> NDArray[np.float64]:
        """Errors (n, 3) for the next n samples driven by unit normals w (n, 3)."""
        from scipy.signal import lfilter

        if w.shape[0] == 0:
            return np.zeros((0, 3))
        b = self.sigma_rad * np.sqrt(1.0 - self.a**2)
        out = np.empty_like(w)
        for j in range(3):  # three axes
            out[:, j], _ = lfilter([b[j]], [1.0, -self.a], w[:, j], zi=[self.a * self.state_rad[j]])
        self.state_rad = out[-1].copy()
        return out


def _imu_events(
    w: LogWriter,
    t_ns: NDArray[np.int64],
    st: VesselState,
    rng: np.random.Generator | None,
    ori_error: OrientationError | None = None,
    suite: SensorSuite | None = None,
) -> list[Event]:
    """Imu messages at t_ns (relative to the log start): orientation, body rates and specific
    force of the true state, plus noise when rng is given (one (n, 9) normal draw: columns 0-2
    drive the Gauss-Markov orientation error `ori_error`, 3-8 are white gyro/accel noise)."""
    n = len(t_ns)
    noise = rng.normal(size=(n, 9)) if rng is not None else np.zeros((n, 9))
    ori = ori_error.step(noise[:, :3]) if (rng is not None and ori_error is not None) else np.zeros((n, 3))
    q = rpy_quaternion(
        st.roll_rad + ori[:, 0],
        st.pitch_rad + ori[:, 1],
        st.yaw_rad + ori[:, 2],
    )
    gyro = st.body_rate_rad_s + noise[:, 3:6] * GYRO_SIGMA_RAD_S
    acc = st.body_accel_m_s2 + noise[:, 6:9] * ACCEL_SIGMA_M_S2
    suite = suite or get_suite("vvplan")
    events: list[Event] = []
    for j in range(n):
        stamp = suite.start_ns + int(t_ns[j])
        qx, qy, qz, qw = (float(v) for v in q[j])
        gx, gy, gz = (float(v) for v in gyro[j])
        ax, ay, az = (float(v) for v in acc[j])
        att = Attitude(stamp, suite.imu_frame, qx, qy, qz, qw, gz)
        emit = partial(
            w.write_attitude, suite.imu_topic, att, angular_velocity_rad_s=(gx, gy, gz),
            linear_acceleration_m_s2=(ax, ay, az), orientation_covariance=_ORI_COV,
            angular_velocity_covariance=_GYRO_COV, linear_acceleration_covariance=_ACC_COV,
        )
        events.append((stamp, 1, emit))
    return events


def _gps_events(
    w: LogWriter,
    t_ns: NDArray[np.int64],
    st: VesselState,
    rng: np.random.Generator | None,
    datum: dict[str, float],
    gnss_error: GnssError | None = None,
    suite: SensorSuite | None = None,
) -> list[Event]:
    """NavSatFix messages at t_ns: the base_link origin (+ noise when rng is given, one (n, 3)
    normal draw, shaped by gnss_error: white at our RTK σ by default) converted ENU -> WGS-84
    about the datum with pymap3d (float64 throughout)."""
    import pymap3d

    n = len(t_ns)
    if n == 0:
        return []
    if gnss_error is None:
        gnss_error = GnssError(GnssNoise(GPS_SIGMA_H_M, GPS_SIGMA_V_M), step_s=1.0 / GPS_RATE_HZ)
    err = gnss_error.step(rng.normal(size=(n, 3))) if rng is not None else np.zeros((n, 3))
    cov = _GPS_COV if gnss_error.noise == GnssNoise(GPS_SIGMA_H_M, GPS_SIGMA_V_M) else tuple(
        float(v) for v in np.diag(gnss_error.noise.sigma_m**2).reshape(-1))
    lat, lon, alt = (
        np.atleast_1d(np.asarray(a, dtype=np.float64))
        for a in pymap3d.enu2geodetic(
            st.x + err[:, 0],
            st.y + err[:, 1],
            st.z + err[:, 2],
            datum["lat"], datum["lon"], datum.get("alt", 0.0),
        )
    )
    suite = suite or get_suite("vvplan")
    events: list[Event] = []
    for j in range(n):
        stamp = suite.start_ns + int(t_ns[j])
        fix = NavFix(stamp, suite.gps_frame, float(lat[j]), float(lon[j]), float(alt[j]), 2, cov)
        events.append((stamp, 0, partial(w.write_fix, suite.gps_topic, fix)))
    return events


def true_motion(scene: Scene, seed: int) -> VesselMotion:
    """The exact vessel motion (incl. roll, pitch, heave) `synthesize` uses for scene + seed."""
    ss_motion = np.random.SeedSequence(seed).spawn(3)[0]
    sea = SeaState.from_rng(np.random.default_rng(ss_motion))
    return VesselMotion(scene.path, scene.speed_m_s, scene.s_start_m, sea)


def synthesize(
    scene_name: str,
    out_path: str | Path,
    *,
    fmt: str = "mcap",
    seed: int = 0,
    duration_s: float | None = None,
    ins_noise: bool = True,
    pattern: BeamPattern | None = None,
    compression: str = "zstd",
    progress: Callable[[float], None] | None = None,
    gnss: GnssNoise | None = None,
    clutter: Clutter | None = None,
    mounts: tuple[LidarMount, ...] | None = None,
    suite: str = "vvplan",
) -> SynthResult:
    """Write `scene_name`'s log to out_path (format `fmt`), plus `.tasks.json` and `.truth.json`.

    duration_s defaults to the scene's (dock 70 s, field 105 s); a longer duration keeps the
    vessel driving its loop. Requests after the end of the log are left out of the task file.
    `progress(t_s)` is called after every written second of log time. `suite` names the sensor
    setup (`eval/synth/suites.py`: "vvplan" or "vrx"); `pattern` defaults to the suite's.
    gnss / clutter / mounts are the noise matrix's knobs (defaults: our shipped logs' RTK GNSS,
    near-field spray, the suite's lidars; `tilted` mounts, a pattern with other beams): with any
    of them, or another suite, the task file declares the sensors' accuracy and lidar model in
    its "sensors" key (perception.PerceptionParams.from_task reads it).
    """
    scene = get_scene(scene_name)
    sensors = get_suite(suite)
    if mounts is not None:  # e.g. the suite's lidars tilted (lidar.tilted)
        sensors = replace(sensors, mounts=tuple(mounts))
    duration = float(scene.default_duration_s if duration_s is None else duration_s)
    if not duration > 0:
        raise ValueError("duration_s must be > 0")
    pattern = pattern or sensors.pattern
    out = Path(out_path)
    rec = _Recorder.create(scene, sensors, pattern, seed=seed, duration=duration,
                           ins_noise=ins_noise, gnss=gnss, clutter=clutter)
    with open_writer(out, fmt, compression=compression, chunk_size=sensors.mcap_chunk_size) as w:
        scans, points = rec.write_log(w, progress)
        message_count = w.message_count
    default_sensors = rec.gnss == GnssNoise(GPS_SIGMA_H_M, GPS_SIGMA_V_M) and mounts is None
    declare = not (default_sensors and suite == "vvplan" and pattern == get_suite("vvplan").pattern)
    sensors_doc = sensors_document(rec.gnss, pattern) if declare or clutter is not None else None
    tasks_path = tasks_path_for_output(out)
    write_json(tasks_path, _tasks_document(scene, duration, sensors, sensors_doc))
    truth_path = truth_path_for_output(out)
    write_json(truth_path, rec.truth_document(
        seed=seed, fmt=fmt, suite=suite, ins_noise=ins_noise, message_count=message_count,
        with_noise=sensors_doc is not None))
    return SynthResult(out, tasks_path, truth_path, duration, message_count, scans, points)


@dataclass
class _Recorder:
    """One synthetic log's sources: the vessel motion, the lidar simulator and the random
    streams (lidar noise; INS noise, None without ins_noise), and its window timing."""

    scene: Scene
    sensors: SensorSuite
    pattern: BeamPattern
    duration: float
    gnss: GnssNoise
    motion: VesselMotion
    sim: LidarSimulator
    rng_lidar: np.random.Generator
    rng_ins: np.random.Generator | None
    ori_error: OrientationError | None
    gnss_error: GnssError

    @classmethod
    def create(cls, scene: Scene, sensors: SensorSuite, pattern: BeamPattern, *, seed: int,
               duration: float, ins_noise: bool, gnss: GnssNoise | None,
               clutter: Clutter | None) -> _Recorder:
        _, ss_lidar, ss_ins = np.random.SeedSequence(seed).spawn(3)
        rng_lidar = np.random.default_rng(ss_lidar)
        rng_ins = np.random.default_rng(ss_ins)
        ori_error = OrientationError(rng_ins, step_s=1.0 / IMU_RATE_HZ) if ins_noise else None
        gnss = gnss or GnssNoise(GPS_SIGMA_H_M, GPS_SIGMA_V_M)
        # A correlated error starts in its stationary distribution (its own seed stream, so the
        # default logs' draws are unchanged).
        gnss_w0 = (np.random.default_rng([seed, 11]).normal(size=3) if gnss.correlation_s > 0
                   else None)
        gnss_error = GnssError(gnss, step_s=1.0 / GPS_RATE_HZ, w0=gnss_w0)
        motion = true_motion(scene, seed)
        sim = LidarSimulator(scene.objects, pattern=pattern, mounts=sensors.mounts,
                             clutter=clutter)
        return cls(scene, sensors, pattern, duration, gnss, motion, sim, rng_lidar,
                   rng_ins if ins_noise else None, ori_error, gnss_error)

    def write_log(self, w: LogWriter, progress: Callable[[float], None] | None
                  ) -> tuple[int, int]:
        """/tf_static, then window by window (one lidar period) every message in log time
        order; `progress(t_s)` after every written second. Returns (scans, points)."""
        period_ns = int(round(1e9 / self.pattern.rate_hz))
        duration_ns = int(round(self.duration * 1e9))
        n_windows = -(-duration_ns // period_ns)
        # Scans after the last fix would have no pose to interpolate (readers do not
        # extrapolate): the recorder stops the lidars with the last fix.
        gps_step = 1_000_000_000 // GPS_RATE_HZ
        last_fix_ns = ((duration_ns - 1) // gps_step) * gps_step
        scans = points = 0
        next_progress_ns = 1_000_000_000
        w.write_static_tf(self.sensors.static_transforms(self.sensors.start_ns),
                          log_time_ns=self.sensors.start_ns)
        for k in range(n_windows):
            w0, w1 = k * period_ns, min((k + 1) * period_ns, duration_ns)
            events, n_scans, n_points = self._window_events(w, w0, w1, last_fix_ns)
            scans += n_scans
            points += n_points
            events.sort(key=lambda e: (e[0], e[1]))
            for _, _, write in events:
                write()
            if progress is not None and w1 >= next_progress_ns:
                progress(w1 / 1e9)
                next_progress_ns += 1_000_000_000
        return scans, points

    def _window_events(self, w: LogWriter, w0: int, w1: int, last_fix_ns: int
                       ) -> tuple[list[Event], int, int]:
        """The messages of the window [w0, w1) ns: the lidar scans (all mounts cast together),
        the IMU and the GPS; (events, scans, points)."""
        imu_step = 1_000_000_000 // IMU_RATE_HZ
        gps_step = 1_000_000_000 // GPS_RATE_HZ
        start_ns = self.sensors.start_ns
        imu_t = np.arange(-(-w0 // imu_step) * imu_step, w1, imu_step, dtype=np.int64)
        gps_t = np.arange(-(-w0 // gps_step) * gps_step, w1, gps_step, dtype=np.int64)
        lid_t = np.array([w0 + int(round(m.phase_s * 1e9)) for m in self.sensors.mounts],
                         dtype=np.int64)
        lid_ok = (lid_t < w1) & (lid_t <= last_fix_ns)
        st_lid = self.motion.state(lid_t / 1e9)
        events: list[Event] = []
        scans = points = 0
        if lid_ok.any():
            outs = self.sim.scan(list(st_lid.matrix()), self.rng_lidar)
            for i, so in enumerate(outs):
                if not lid_ok[i]:
                    continue
                t_ns = start_ns + int(lid_t[i])
                scan = LidarScan(t_ns, so.mount.frame_id, so.mount.topic, so.points)
                events.append((t_ns, 2 + i, partial(w.write_scan, scan.topic, scan, ring=so.ring)))
                scans += 1
                points += len(so.points)
        events += _imu_events(w, imu_t, self.motion.state(imu_t / 1e9), self.rng_ins,
                              self.ori_error, self.sensors)
        events += _gps_events(w, gps_t, self.sensors.antenna_state(self.motion.state(gps_t / 1e9)),
                              self.rng_ins, self.scene.datum, self.gnss_error, self.sensors)
        return events, scans, points

    def truth_document(self, *, seed: int, fmt: str, suite: str, ins_noise: bool,
                       message_count: int, with_noise: bool) -> dict[str, Any]:
        """The truth file: footprints, the exact trajectory at TRUTH_RATE_HZ, the vessel, the
        lidars and the log (with the GNSS and clutter models when the task file declares them)."""
        scene, sensors = self.scene, self.sensors
        duration_ns = int(round(self.duration * 1e9))
        t_truth = np.arange(0, duration_ns, 1_000_000_000 // TRUTH_RATE_HZ, dtype=np.int64) / 1e9
        st = self.motion.state(t_truth)
        traj = np.column_stack([t_truth, st.x, st.y, st.yaw_rad])
        obstacles = [TruthObstacle(o.id, o.kind, o.footprint(), o.height_m) for o in scene.objects]
        extra: dict[str, Any] = {
            "vessel": {"length_m": VESSEL_LENGTH_M, "width_m": VESSEL_WIDTH_M,
                       "speed_m_s": scene.speed_m_s, "frame": sensors.vessel_note()},
            "lidars": _lidar_info(self.pattern, sensors.mounts),
            "log": {"format": fmt, "start_ns": sensors.start_ns, "duration_s": self.duration,
                    "ins_noise": bool(ins_noise), "messages": message_count},
            **({"sensor_suite": suite} if suite != "vvplan" else {}),
            "scene_extra": scene.extra,
            "notes": scene.notes,
        }
        if with_noise:
            extra["log"].update(gnss=asdict(self.gnss), clutter=asdict(self.sim.clutter))
        return truth_document(scene=scene.name, seed=seed, datum=scene.datum, obstacles=obstacles,
                              trajectory=traj, extra=extra)
