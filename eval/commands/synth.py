"""`vvplan synth SCENE -o PATH`: write a realistic synthetic RobotX 2018 log + tasks + truth."""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from eval.errors import InputError

HELP = "write a synthetic RobotX 2018 log (dock or obstacle field) with its task and truth files"

SCENE_NAMES = ("robotx2018-dock", "robotx2018-field")
FORMAT_NAMES = ("mcap", "ros1", "ros2-db3", "ros2-mcap")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", choices=SCENE_NAMES, help="scene to synthesize")
    parser.add_argument(
        "--format", dest="fmt", choices=FORMAT_NAMES, default=None,
        help="mcap: plain .mcap file; ros1: .bag file; ros2-db3 / ros2-mcap: ROS2 bag folder "
        "(default: from the -o name: .mcap -> mcap, .bag -> ros1, no suffix -> ros2-mcap)",
    )
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0); same seed, same bytes")
    parser.add_argument(
        "--duration-s", type=float, default=None,
        help="log length in seconds (default: dock 70, field 105); the vessel keeps driving its loop",
    )
    parser.add_argument(
        "--ins-noise", choices=("on", "off"), default="on",
        help="GPS/IMU noise (default on); off writes exact poses, for accuracy tests",
    )
    parser.add_argument(
        "--azimuth-step-deg", type=float, default=None,
        help="lidar azimuth resolution in degrees (default 0.4)",
    )
    parser.add_argument(
        "--sensors", choices=("vvplan", "vrx"), default="vvplan",
        help="sensor suite: vvplan (four lidars, /lidar/*, /gps/fix, /imu/data; default) or vrx "
        "(VRX WAM-V names: one 16-beam 360 deg lidar at 10 Hz, GPS, IMU, frames wamv/*, sim-time "
        "stamps; the task file names no topics)",
    )
    noise = parser.add_argument_group("noise matrix (README: perception on other sensors and rougher seas)")
    noise.add_argument("--gnss-sigma-m", type=float, default=None,
                       help="GNSS horizontal position sigma per axis, metres (default 0.02, RTK)")
    noise.add_argument("--gnss-correlation-s", type=float, default=0.0,
                       help="GNSS error correlation time, seconds (Gauss-Markov; default 0: white)")
    noise.add_argument("--spray-fraction", type=float, default=None,
                       help="fraction of water rays within --spray-radius-m returning spray (default 0.002)")
    noise.add_argument("--spray-radius-m", type=float, default=None, help="spray range, metres (default 8)")
    noise.add_argument("--spray-height-m", type=float, default=0.0,
                       help="airborne spray up to this height on the ray (default 0: at the water)")
    noise.add_argument("--wake-fraction", type=float, default=0.0,
                       help="fraction of water rays in the wake behind the hull returning (default 0)")
    noise.add_argument("--lidar-beams", type=int, default=None, help="beams per lidar, evenly over the suite's vertical field of view (default 16)")
    noise.add_argument("--lidar-tilt-deg", type=float, default=0.0,
                       help="pitch every lidar down by this many degrees (default 0)")
    parser.add_argument("-o", "--output", required=True, type=Path, help="output log path (must not exist)")
    parser.add_argument("--force", action="store_true", help="overwrite an existing output")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar or summary")


def _remove(path: Path) -> None:
    import shutil

    if path.is_dir():
        shutil.rmtree(path)
    elif path.exists():
        path.unlink()


def run(args: argparse.Namespace) -> int:
    from eval.synth.suites import get_suite

    _check_arguments(args)
    late = _late_requests(args)
    _prepare_output(args.output, force=args.force)
    if late:  # a short log for perception / replay tests is fine, but never silently
        import warnings

        warnings.warn(
            f"--duration-s {args.duration_s:g} s leaves no log after request(s) "
            f"{', '.join(late)}; the task file will not have them, so `vvplan replay` has "
            "nothing to plan (give a --duration-s past the request time)",
            UserWarning, stacklevel=1)
    pattern = get_suite(args.sensors).pattern
    if args.azimuth_step_deg is not None:
        pattern = replace(pattern, az_step_deg=args.azimuth_step_deg)
    knobs = _noise_knobs(args, pattern)
    res = _synthesize_with_progress(args, knobs)
    if not args.quiet:
        out: Path = args.output
        size = sum(f.stat().st_size for f in out.rglob("*")) if out.is_dir() else out.stat().st_size
        print(
            f"wrote {res.log_path} ({args.fmt}, {res.duration_s:g} s, {res.message_count} messages, "
            f"{res.scan_count} scans, {res.point_count} points, {size / 1e6:.1f} MB)\n"
            f"      {res.tasks_path}\n      {res.truth_path}"
        )
    return 0


def _check_arguments(args: argparse.Namespace) -> None:
    """The log format (from -o's suffix unless --format; sets args.fmt) and its file name,
    --seed, --duration-s and --azimuth-step-deg; bad values: InputError."""
    from eval.synth.generate import FORMAT_SUFFIX

    out: Path = args.output
    if args.fmt is None:
        args.fmt = {".mcap": "mcap", ".bag": "ros1", "": "ros2-mcap"}.get(out.suffix)
        if args.fmt is None:
            raise InputError(
                "cannot tell the log format from the suffix; name it .mcap or .bag, a folder "
                "without suffix, or pass --format", path=str(out), field="-o",
            )
    suffix = FORMAT_SUFFIX[args.fmt]
    if suffix and out.suffix != suffix:
        raise InputError(f"a {args.fmt} log needs a {suffix} file name", path=str(out), field="-o")
    if not suffix and out.suffix in (".mcap", ".bag", ".db3"):
        raise InputError(f"a {args.fmt} log is a bag folder; give a folder name without a suffix",
                         path=str(out), field="-o")
    if args.seed < 0:
        raise InputError("must be >= 0", field="--seed")
    if args.duration_s is not None and not args.duration_s > 0:
        raise InputError("must be > 0", field="--duration-s")
    if args.azimuth_step_deg is not None and not 0.01 <= args.azimuth_step_deg <= 10:
        raise InputError("must be between 0.01 and 10", field="--azimuth-step-deg")


def _late_requests(args: argparse.Namespace) -> list[str]:
    """The scene's requests after --duration-s (eval/synth/generate.py drops them), named."""
    if args.duration_s is None:
        return []
    from eval.synth.scenes import get_scene

    return [f"{r['name']!r} at t_s {float(r['t_s']):g} s"
            for r in get_scene(args.scene).requests if float(r["t_s"]) > args.duration_s]


def _prepare_output(out: Path, *, force: bool) -> None:
    """An existing output is removed with --force, else refused; its folder must exist."""
    if out.exists() or (out.is_symlink()):
        if not force:
            raise InputError("exists already; remove it or pass --force", path=str(out))
        _remove(out)
    if not out.parent.is_dir():
        raise InputError("output folder does not exist", path=str(out.parent))


def _synthesize_with_progress(args: argparse.Namespace, knobs: dict[str, Any]) -> Any:
    """synthesize() with a progress bar on a terminal stderr (unless -q); a half-written log is
    removed on Ctrl-C or an error."""
    from eval.synth.generate import synthesize

    bar = None
    if not args.quiet and sys.stderr.isatty():
        from tqdm import tqdm

        from eval.synth.scenes import get_scene

        total = args.duration_s or get_scene(args.scene).default_duration_s
        bar = tqdm(total=round(total), unit="s", desc=f"synth {args.scene}", file=sys.stderr)

    def progress(t_s: float) -> None:
        if bar is not None:
            bar.n = min(round(t_s), bar.total)
            bar.refresh()

    try:
        return synthesize(
            args.scene, args.output, fmt=args.fmt, seed=args.seed, duration_s=args.duration_s,
            ins_noise=args.ins_noise == "on", progress=progress, suite=args.sensors, **knobs,
        )
    except BaseException:
        # Never leave a half-written log behind (Ctrl-C or error).
        _remove(args.output)
        raise
    finally:
        if bar is not None:
            bar.close()


def _noise_knobs(args: argparse.Namespace, pattern: Any) -> dict[str, Any]:
    """synthesize() keyword arguments for the noise-matrix flags, composed with the --sensors
    suite (its pattern and mounts); bad values: InputError."""
    from eval.synth.lidar import Clutter, tilted
    from eval.synth.suites import get_suite
    from eval.synth.vessel import GnssNoise

    if args.lidar_beams is not None and not 2 <= args.lidar_beams <= 128:
        raise InputError("must be between 2 and 128", field="--lidar-beams")
    if not -30 <= args.lidar_tilt_deg <= 30:
        raise InputError("must be between -30 and 30", field="--lidar-tilt-deg")
    if args.lidar_beams is not None:
        pattern = replace(pattern, n_beams=args.lidar_beams)
    mounts = tilted(get_suite(args.sensors).mounts, args.lidar_tilt_deg) if args.lidar_tilt_deg else None
    try:
        gnss = None if args.gnss_sigma_m is None and not args.gnss_correlation_s else GnssNoise(
            sigma_h_m=0.02 if args.gnss_sigma_m is None else args.gnss_sigma_m,
            sigma_v_m=0.04 if args.gnss_sigma_m is None else 2 * args.gnss_sigma_m,
            correlation_s=args.gnss_correlation_s)
    except ValueError as exc:
        raise InputError(str(exc), field="--gnss-sigma-m / --gnss-correlation-s") from None
    clutter = None
    if (args.spray_fraction, args.spray_radius_m, args.spray_height_m, args.wake_fraction) != (None, None, 0.0, 0.0):
        try:
            clutter = Clutter(
                spray_fraction=0.002 if args.spray_fraction is None else args.spray_fraction,
                spray_radius_m=8.0 if args.spray_radius_m is None else args.spray_radius_m,
                spray_height_m=args.spray_height_m, wake_fraction=args.wake_fraction)
        except ValueError as exc:
            raise InputError(str(exc), field="--spray-* / --wake-fraction") from None
    return {"pattern": pattern, "mounts": mounts, "gnss": gnss, "clutter": clutter}
