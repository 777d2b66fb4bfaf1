"""`vvplan synth --sensors vrx`: VRX topic and frame names, one 360 deg 16-beam lidar at 10 Hz,
GPS on a lever arm, IMU, sim-time stamps, and a task file that names no topics."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from eval.synth import get_scene, synthesize, true_motion
from eval.synth.lidar import BeamPattern
from eval.synth.suites import VRX_START_NS, get_suite

LIDAR = "/wamv/sensors/lidars/lidar_wamv_sensor/points"
FIX = "/wamv/sensors/gps/gps/fix"
IMU = "/wamv/sensors/imu/imu/data"


@pytest.fixture(scope="module")
def vrx_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("vrx") / "vrx.mcap"
    synthesize("robotx2018-dock", out, fmt="mcap", seed=2, duration_s=2.0, ins_noise=False,
               pattern=BeamPattern(hfov_deg=360.0, az_step_deg=2.0), suite="vrx")
    return out


def _read(path: Path) -> dict[str, list]:
    from replay.factory import open_log

    out: dict[str, list] = {}
    with open_log(path) as r:
        for topic, t_ns, rec in r.messages():
            out.setdefault(topic, []).append((t_ns, rec))
    return out


def test_vrx_names_rates_and_stamps(vrx_log: Path) -> None:
    recs = _read(vrx_log)
    assert sorted(recs) == sorted(["/tf_static", LIDAR, FIX, IMU])
    assert len(recs[LIDAR]) == 20 and len(recs[FIX]) == 20 and len(recs[IMU]) == 100
    assert {r.frame_id for _, r in recs[LIDAR]} == {"wamv/lidar_wamv_link"}
    assert {r.frame_id for _, r in recs[FIX]} == {"wamv/gps_wamv_link"}
    assert {r.frame_id for _, r in recs[IMU]} == {"wamv/imu_wamv_link"}
    tfs = [r for _, r in recs["/tf_static"]]
    assert {(t.parent_frame, t.child_frame) for t in tfs} == {
        ("wamv/base_link", "wamv/lidar_wamv_link"),
        ("wamv/base_link", "wamv/gps_wamv_link"),
        ("wamv/base_link", "wamv/imu_wamv_link"),
    }
    # Simulation time: the log starts 8 s after 1970-01-01T00:00:00; header stamp = log time.
    first = min(t for v in recs.values() for t, _ in v)
    assert first == VRX_START_NS
    assert all(t == r.stamp_ns for v in recs.values() for t, r in v)
    # One lidar, 16 rings, points all round (360 deg field of view).
    ring_az = np.concatenate([np.arctan2(r.points[:, 1], r.points[:, 0]) for _, r in recs[LIDAR]])
    assert ring_az.min() < -2.5 and ring_az.max() > 2.5


def test_vrx_fix_is_the_antenna_position(vrx_log: Path) -> None:
    import pymap3d

    suite = get_suite("vrx")
    fixes = [f for _, f in _read(vrx_log)[FIX]]
    motion = true_motion(get_scene("robotx2018-dock"), 2)
    st = motion.state(np.array([(f.stamp_ns - VRX_START_NS) / 1e9 for f in fixes]))
    e, n, u = pymap3d.geodetic2enu([f.lat_deg for f in fixes], [f.lon_deg for f in fixes],
                                   [f.alt_m for f in fixes], 21.30996, -157.8901, 0.0)
    ant = st.rotation() @ np.asarray(suite.gps_translation_m)
    np.testing.assert_allclose(e, st.x + ant[:, 0], atol=1e-6)
    np.testing.assert_allclose(n, st.y + ant[:, 1], atol=1e-6)
    np.testing.assert_allclose(u, st.z + ant[:, 2], atol=1e-5)
    # The lever arm is not negligible: the antenna is 0.85 m behind the hull centre.
    assert np.hypot(e - st.x, n - st.y).min() > 0.8


def test_vrx_task_file_names_no_topics_or_frames(vrx_log: Path) -> None:
    doc = json.loads(vrx_log.with_suffix(".tasks.json").read_text())
    assert "topics" not in doc and "extrinsics" not in doc and "vessel_frame" not in doc
    assert [r["name"] for r in doc["requests"]] == []  # the dock request is at t_s 60
    truth = json.loads(vrx_log.with_suffix(".truth.json").read_text())
    assert truth["sensor_suite"] == "vrx"
    assert list(truth["lidars"]["mounts"]) == ["wamv_sensor"]


def test_synth_cli_sensors_option(tmp_path: Path) -> None:
    from eval.cli import main

    out = tmp_path / "v.bag"
    assert main(["synth", "robotx2018-field", "--sensors", "vrx", "--duration-s", "0.3",
                 "--azimuth-step-deg", "4", "-q", "-o", str(out)]) == 0
    assert sorted(_read(out)) == sorted(["/tf_static", LIDAR, FIX, IMU])
