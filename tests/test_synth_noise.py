"""The noise matrix's synth knobs: correlated GNSS, spray out to tens of metres, wake returns,
beams and tilt composed with the sensor suites, and the task file declaring what was simulated."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from eval.cli import main
from eval.synth.lidar import Clutter, LidarSimulator, tilted
from eval.synth.suites import get_suite
from eval.synth.vessel import GnssError, GnssNoise


def test_gnss_error_is_gauss_markov_with_the_declared_sigma_and_time() -> None:
    rng = np.random.default_rng(3)
    step = 0.1
    noise = GnssNoise(sigma_h_m=0.3, sigma_v_m=0.6, correlation_s=10.0)
    err = GnssError(noise, step_s=step, w0=rng.normal(size=3))
    # Draw in chunks, as synthesize() does one window at a time: the state carries over.
    e = np.vstack([err.step(rng.normal(size=(500, 3))) for _ in range(400)])
    assert e[:, :2].std() == pytest.approx(0.3, rel=0.1)
    assert e[:, 2].std() == pytest.approx(0.6, rel=0.1)
    lag = int(10.0 / step)  # one correlation time: autocorrelation e^-1
    x = e[:, 0]
    rho = np.corrcoef(x[:-lag], x[lag:])[0, 1]
    assert rho == pytest.approx(np.exp(-1.0), abs=0.08)
    white = GnssError(GnssNoise(0.02, 0.04), step_s=step).step(rng.normal(size=(20000, 3)))
    assert abs(np.corrcoef(white[:-1, 0], white[1:, 0])[0, 1]) < 0.03
    with pytest.raises(ValueError):
        GnssNoise(sigma_h_m=-1.0)


def _low_returns(clutter: Clutter | None) -> np.ndarray:
    """Horizontal ranges of the returns below 1.2 m over open water (no objects), 5 sweeps of
    the VRX suite's one lidar standing still."""
    suite = get_suite("vrx")
    sim = LidarSimulator([], pattern=suite.pattern, mounts=suite.mounts, clutter=clutter)
    rng = np.random.default_rng(0)
    out = []
    for _ in range(5):
        for so in sim.scan([np.eye(4)], rng):
            p = so.points[:, :3].astype(np.float64) + np.asarray(so.mount.translation_m)
            out.append(p[p[:, 2] < 1.2])
    pts = np.vstack(out)
    # Self returns (hull) lie within the footprint: keep the water's.
    return np.hypot(pts[:, 0], pts[:, 1])[(np.abs(pts[:, 0]) > 3.2) | (np.abs(pts[:, 1]) > 1.8)]


def test_spray_reaches_the_declared_range_and_wake_returns_lie_astern() -> None:
    near = _low_returns(None)  # our default: spray within 8 m, at the water
    far = _low_returns(Clutter(spray_fraction=0.005, spray_radius_m=30.0, spray_height_m=1.0))
    assert near.size and near.max() < 9.0
    assert far.size > near.size and far.max() > 15.0 and far.max() < 31.0
    suite = get_suite("vrx")
    sim = LidarSimulator([], pattern=suite.pattern, mounts=suite.mounts,
                         clutter=Clutter(spray_fraction=0.0, wake_fraction=0.2))
    pts = np.vstack([so.points[:, :3].astype(np.float64) + np.asarray(so.mount.translation_m)
                     for so in sim.scan([np.eye(4)], np.random.default_rng(1))])
    water = pts[(np.abs(pts[:, 0]) > 3.2) | (np.abs(pts[:, 1]) > 1.8)]
    assert water.shape[0] > 0
    assert np.all(water[:, 0] < -2.45 + 1e-6)  # behind the stern only
    assert np.all(water[:, 2] <= 0.4 + 0.2)  # crests below wake_height_m (+ range noise)
    with pytest.raises(ValueError):
        Clutter(spray_fraction=1.5)


def test_tilted_keeps_the_suite_names_and_pitches_down() -> None:
    vrx = get_suite("vrx").mounts
    t = tilted(vrx, 3.0)
    assert [m.frame_id for m in t] == [m.frame_id for m in vrx]
    assert [m.topic for m in t] == [m.topic for m in vrx]
    assert t[0].rpy_rad[1] == pytest.approx(vrx[0].rpy_rad[1] + np.radians(3.0))


def test_cli_knobs_compose_with_the_vrx_suite_and_declare_the_sensors(tmp_path: Path) -> None:
    out = tmp_path / "harsh.mcap"
    rc = main(["synth", "robotx2018-dock", "--sensors", "vrx", "--duration-s", "2", "-q",
               "--gnss-sigma-m", "0.3", "--gnss-correlation-s", "10", "--spray-fraction", "0.005",
               "--spray-radius-m", "30", "--spray-height-m", "1", "--wake-fraction", "0.05",
               "--lidar-beams", "32", "--lidar-tilt-deg", "2", "-o", str(out)])
    assert rc == 0
    tasks = json.loads(out.with_name(out.name[: -len(".mcap")] + ".tasks.json").read_text())
    assert "topics" not in tasks  # the VRX suite's task file names no topics
    sensors = tasks["sensors"]
    assert sensors["gnss_sigma_m"] == 0.3 and sensors["gnss_correlation_s"] == 10.0
    assert sensors["lidar"]["beams"] == 32 and sensors["lidar"]["hfov_deg"] == 360.0
    truth = json.loads(out.with_name(out.name[: -len(".mcap")] + ".truth.json").read_text())
    assert truth["log"]["clutter"]["spray_radius_m"] == 30.0
    assert truth["lidars"]["mounts"]["wamv_sensor"]["rpy_rad"][1] == pytest.approx(np.radians(2.0))
    from perception import PerceptionParams

    p = PerceptionParams.from_task(tasks, d_min_m=tasks["params"]["d_min"])
    assert p.pose_sigma_m == 0.3 and p.pose_correlation_s == 10.0
    assert p.lidar_beams == 32 and p.lidar_hfov_deg == 360.0
    assert p.simplify_tolerance_m == pytest.approx(0.1)  # d_min 1.5 m / 15
    # The default suite with default knobs declares nothing (the shipped logs' task files).
    plain = tmp_path / "plain.mcap"
    assert main(["synth", "robotx2018-dock", "--duration-s", "1", "-q", "-o", str(plain)]) == 0
    assert "sensors" not in json.loads(plain.with_name("plain.tasks.json").read_text())
    for bad in (["--lidar-beams", "1"], ["--lidar-tilt-deg", "45"], ["--gnss-sigma-m", "-1"],
                ["--spray-fraction", "2"]):
        assert main(["synth", "robotx2018-dock", "--duration-s", "1", "-q", "--force",
                     "-o", str(tmp_path / "bad.mcap"), *bad]) != 0
