"""Replay throughput and memory benchmark (issue 5 targets: >= 50x real time, flat peak RSS).

For each log: open it, build the PoseTrack (fix + imu) and the static TF tree, then decode every
lidar scan and transform its points into the world frame (world_from_vessel(stamp) @
base_link_from_lidar). Each log is measured in its own child process so that peak RSS
(resource.getrusage ru_maxrss) belongs to that log alone; the wall time is the median of
--repeat runs inside the child.

    .venv/bin/python scripts/bench_replay.py data/logs/robotx2018_dock.mcap data/logs/robotx2018_field.mcap
    .venv/bin/python scripts/bench_replay.py --synth-minutes 1 10 --points 2000   # streaming check
    ... --jsonl bench/replay.jsonl   # append one JSON row per log (git SHA, versions, machine)

Synthetic logs (--synth-minutes) are plain MCAP (ros2/cdr, zstd chunks) written here, streaming:
four 10 Hz lidars with --points points each (x, y, z, intensity float32 + ring uint16), 10 Hz
NavSatFix, 50 Hz Imu, /tf_static; the vessel drives a 40 m circle at 1.5 m/s.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # allow running from a checkout without installing
    sys.path.insert(0, str(REPO))

LIDARS = {
    "/lidar/front/points": ("lidar_front", (2.2, 0.0, 1.05), 0.0),
    "/lidar/rear/points": ("lidar_rear", (-2.2, 0.0, 1.05), np.pi),
    "/lidar/port/points": ("lidar_port", (0.3, 1.0, 0.95), np.pi / 2),
    "/lidar/starboard/points": ("lidar_starboard", (0.3, -1.0, 0.95), -np.pi / 2),
}
LAT0, LON0 = 21.30996, -157.8901


def write_synthetic_log(path: Path, *, minutes: float, points: int, seed: int = 0) -> Path:
    """Stream a synthetic plain-MCAP log (see module docstring) to `path`."""
    import pymap3d as pm
    from mcap.well_known import MessageEncoding, SchemaEncoding
    from mcap.writer import CompressionType, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    rng = np.random.default_rng(seed)
    t0 = 1_544_738_400 * 10**9
    dur_ns = int(minutes * 60 * 1e9)
    radius, speed = 20.0, 1.5

    def hdr(t: int, frame: str) -> Any:
        return T["std_msgs/msg/Header"](
            stamp=T["builtin_interfaces/msg/Time"](sec=t // 10**9, nanosec=t % 10**9),
            frame_id=frame,
        )

    def quat(yaw: float) -> Any:
        return T["geometry_msgs/msg/Quaternion"](
            x=0.0, y=0.0, z=float(np.sin(yaw / 2)), w=float(np.cos(yaw / 2))
        )

    pf = T["sensor_msgs/msg/PointField"]
    fields = [
        pf(name=n, offset=4 * i, datatype=7, count=1)
        for i, n in enumerate(("x", "y", "z", "intensity"))
    ]
    fields.append(pf(name="ring", offset=16, datatype=4, count=1))
    dtype = np.dtype(
        {
            "names": ["x", "y", "z", "intensity", "ring"],
            "formats": ["<f4"] * 4 + ["<u2"],
            "offsets": [0, 4, 8, 12, 16],
            "itemsize": 20,
        }
    )
    with path.open("wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="vvplan-bench")
        chans: dict[str, int] = {}

        def chan(topic: str, msgtype: str) -> int:
            if topic not in chans:
                text, _ = ts.generate_msgdef(msgtype, ros_version=2)
                sid = w.register_schema(msgtype, SchemaEncoding.ROS2, text.encode())
                chans[topic] = w.register_channel(topic, MessageEncoding.CDR, sid)
            return chans[topic]

        def put(topic: str, msgtype: str, t: int, msg: Any) -> None:
            w.add_message(
                chan(topic, msgtype),
                log_time=t,
                publish_time=t,
                data=bytes(ts.serialize_cdr(msg, msgtype)),
            )

        trs = []
        for frame, xyz, yaw in [
            *LIDARS.values(),
            ("gps", (0.0, 0.0, 0.0), 0.0),
            ("imu", (0.0, 0.0, 0.3), 0.0),
        ]:
            trs.append(
                T["geometry_msgs/msg/TransformStamped"](
                    header=hdr(t0, "base_link"),
                    child_frame_id=frame,
                    transform=T["geometry_msgs/msg/Transform"](
                        translation=T["geometry_msgs/msg/Vector3"](x=xyz[0], y=xyz[1], z=xyz[2]),
                        rotation=quat(yaw),
                    ),
                )
            )
        put("/tf_static", "tf2_msgs/msg/TFMessage", t0, T["tf2_msgs/msg/TFMessage"](transforms=trs))
        zeros9 = np.zeros(9)
        step_ns = 20_000_000  # 50 Hz base tick
        for k in range(dur_ns // step_ns):
            t = t0 + k * step_ns
            s = k * step_ns / 1e9
            ang = speed * s / radius
            x, y, yaw = radius * np.cos(ang), radius * np.sin(ang), ang + np.pi / 2
            imu = T["sensor_msgs/msg/Imu"](
                header=hdr(t, "imu"),
                orientation=quat(yaw),
                orientation_covariance=zeros9,
                angular_velocity=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=speed / radius),
                angular_velocity_covariance=zeros9,
                linear_acceleration=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=9.81),
                linear_acceleration_covariance=zeros9,
            )
            put("/imu/data", "sensor_msgs/msg/Imu", t, imu)
            if k % 5 == 0:
                lat, lon, alt = pm.enu2geodetic(x, y, 0.0, LAT0, LON0, 0.0)
                fix = T["sensor_msgs/msg/NavSatFix"](
                    header=hdr(t, "gps"),
                    status=T["sensor_msgs/msg/NavSatStatus"](status=2, service=1),
                    latitude=float(lat),
                    longitude=float(lon),
                    altitude=float(alt),
                    position_covariance=np.full(9, 4e-4),
                    position_covariance_type=2,
                )
                put("/gps/fix", "sensor_msgs/msg/NavSatFix", t, fix)
                for topic, (frame, _xyz, _yaw) in LIDARS.items():
                    pts = np.zeros(points, dtype=dtype)
                    rng_m = rng.uniform(2.0, 60.0, points).astype(np.float32)
                    az = rng.uniform(-1.7, 1.7, points).astype(np.float32)
                    ring = rng.integers(0, 16, points)
                    el = np.deg2rad(-15.0 + 2.0 * ring).astype(np.float32)
                    pts["x"] = rng_m * np.cos(el) * np.cos(az)
                    pts["y"] = rng_m * np.cos(el) * np.sin(az)
                    pts["z"] = rng_m * np.sin(el)
                    pts["intensity"] = rng.uniform(0, 255, points).astype(np.float32)
                    pts["ring"] = ring
                    cloud = T["sensor_msgs/msg/PointCloud2"](
                        header=hdr(t, frame),
                        height=1,
                        width=points,
                        fields=fields,
                        is_bigendian=False,
                        point_step=20,
                        row_step=20 * points,
                        data=pts.view(np.uint8).reshape(-1),
                        is_dense=True,
                    )
                    put(topic, "sensor_msgs/msg/PointCloud2", t, cloud)
        w.finish()
    return path


def measure(log: Path, *, repeat: int) -> dict[str, Any]:
    """One child-process measurement (see module docstring)."""
    import warnings

    from eval.job import open_job
    from eval.tasks import task_file_for

    warnings.simplefilter("ignore")
    task = task_file_for(log)
    walls, cpus, pose_s, scan_s = [], [], [], []
    n_scans = n_points = n_invalid = n_pose_msgs = 0
    duration_s = 0.0
    for _ in range(repeat):
        n_scans = n_points = n_invalid = 0
        t_start = time.perf_counter()
        c_start = time.process_time()
        # the seam: reader, topics (task file, else by message type), tree, vessel frame, track
        with open_job(log, tasks_path=task, tasks_required=False) as job:
            duration_s = (job.end_ns - job.start_ns) / 1e9
            have = job.reader.topics()
            n_pose_msgs = sum(have[t].count for t in job.topics.pose_topics() if t in have)
            t_pose = time.perf_counter()
            for posed in job.posed_scans():
                n_scans += 1
                if posed.world_from_vessel is None:
                    n_invalid += 1
                    continue
                m = posed.world_from_vessel @ job.vessel_from_scan(posed.scan)
                xyz = posed.scan.points[:, :3].astype(np.float64) @ m[:3, :3].T + m[:3, 3]
                n_points += xyz.shape[0]
        t_end = time.perf_counter()
        cpus.append(time.process_time() - c_start)
        walls.append(t_end - t_start)
        pose_s.append(t_pose - t_start)
        scan_s.append(t_end - t_pose)
    wall = statistics.median(walls)
    peak_rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return {
        "log": str(log),
        "size_mb": round(log.stat().st_size / 2**20, 2) if log.is_file() else None,
        "duration_s": round(duration_s, 3),
        "repeat": repeat,
        "wall_s_median": round(wall, 4),
        "wall_s_all": [round(x, 4) for x in walls],
        "pose_track_s": round(statistics.median(pose_s), 4),
        "scans_s": round(statistics.median(scan_s), 4),
        "x_real_time": round(duration_s / wall, 1) if wall > 0 else None,
        "cpu_s_median": round(statistics.median(cpus), 4),
        "x_real_time_cpu": round(duration_s / statistics.median(cpus), 1)
        if statistics.median(cpus) > 0
        else None,
        "messages": n_scans + n_pose_msgs,
        "messages_per_s": round((n_scans + n_pose_msgs) / wall, 1),
        "scans": n_scans,
        "scans_without_pose": n_invalid,
        "points_per_s": round(n_points / wall, 1),
        "peak_rss_mb": round(peak_rss_mb, 1),
    }


def _provenance() -> dict[str, Any]:
    import importlib.metadata as md

    def ver(name: str) -> str | None:
        try:
            return md.version(name)
        except md.PackageNotFoundError:
            return None

    try:
        sha = subprocess.run(
            ["git", "-C", str(REPO), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            check=False,
        ).stdout.strip()
    except OSError:
        sha = ""
    return {
        "git_sha": sha or None,
        "python": platform.python_version(),
        "versions": {n: ver(n) for n in ("numpy", "mcap", "rosbags", "pymap3d")},
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
        "time_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("logs", nargs="*", type=Path, help="logs to replay (any format open_log reads)")
    ap.add_argument(
        "--synth-minutes",
        type=float,
        nargs="*",
        default=[],
        help="also benchmark synthetic logs of these lengths",
    )
    ap.add_argument(
        "--points", type=int, default=1500, help="points per synthetic scan (default 1500)"
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--repeat", type=int, default=3, help="runs per log; the median wall time is reported"
    )
    ap.add_argument("--jsonl", type=Path, help="append one JSON row per log to this file")
    ap.add_argument(
        "--workdir", type=Path, help="where synthetic logs go (default: a temp dir, deleted)"
    )
    ap.add_argument("--child", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(measure(args.child, repeat=args.repeat)))
        return 0
    if not args.logs and not args.synth_minutes:
        ap.error("give LOG paths and/or --synth-minutes")
    tmp = None
    workdir = args.workdir
    if args.synth_minutes and workdir is None:
        tmp = tempfile.TemporaryDirectory(prefix="bench_replay_")
        workdir = Path(tmp.name)
    logs = list(args.logs)
    for minutes in args.synth_minutes:
        assert workdir is not None
        workdir.mkdir(parents=True, exist_ok=True)
        p = workdir / f"synthetic_{minutes:g}min_{args.points}pts.mcap"
        if not p.exists():
            t = time.perf_counter()
            write_synthetic_log(p, minutes=minutes, points=args.points, seed=args.seed)
            print(
                f"wrote {p} ({p.stat().st_size / 2**20:.1f} MiB) in {time.perf_counter() - t:.1f} s",
                file=sys.stderr,
            )
        logs.append(p)
    prov = _provenance()
    rows = []
    for log in logs:
        out = subprocess.run(
            [sys.executable, __file__, "--child", str(log), "--repeat", str(args.repeat)],
            capture_output=True,
            text=True,
            check=False,
        )
        if out.returncode != 0:
            print(f"{log}: benchmark failed:\n{out.stderr.strip()}", file=sys.stderr)
            return 2
        row = json.loads(out.stdout.strip().splitlines()[-1])
        rows.append(row)
        print(
            f"{row['log']}: {row['duration_s']:.1f} s of log in {row['wall_s_median']:.3f} s "
            f"(median of {row['repeat']}) = {row['x_real_time']}x real time "
            f"(CPU {row['cpu_s_median']:.3f} s = {row['x_real_time_cpu']}x); "
            f"{row['messages_per_s']:.0f} msg/s, {row['points_per_s'] / 1e6:.2f} Mpts/s; "
            f"pose track {row['pose_track_s']:.3f} s, scans {row['scans_s']:.3f} s; "
            f"peak RSS {row['peak_rss_mb']:.0f} MB"
        )
        if args.jsonl:
            args.jsonl.parent.mkdir(parents=True, exist_ok=True)
            with args.jsonl.open("a") as f:
                f.write(
                    json.dumps(
                        {**prov, "bench": "replay", "seed": args.seed, "points": args.points, **row}
                    )
                    + "\n"
                )
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
