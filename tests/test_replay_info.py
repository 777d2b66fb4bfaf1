"""`vvplan info` / replay.info, plus MCAP variants (lz4, unchunked, no summary)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from test_replay_damage import _chunk_offsets, _patch
from test_replay_logs import T0_NS, write_log

from eval.cli import main
from replay import open_log
from replay.info import format_info, log_info


@pytest.mark.parametrize("fmt", ["mcap", "ros2-db3"])
def test_log_info_counts_and_rates(tmp_path: Path, fmt: str) -> None:
    path, exp = write_log(tmp_path / "log", fmt)
    info = log_info(path)
    assert info.message_count == sum(exp.counts.values())
    assert info.start_ns == T0_NS and info.duration_s == pytest.approx(1.95)
    rates = {t.name: t.rate_hz for t in info.topics}
    assert rates["/imu/data"] == pytest.approx(20.0) and rates["/gps/fix"] == pytest.approx(10.0)
    assert rates["/tf_static"] is None  # a single message has no rate
    text = format_info(info)
    assert "sensor_msgs/msg/PointCloud2" in text and "20.00 Hz" in text and str(path) in text
    assert info.size_bytes > 0 and info.warnings == ()


# damaged logs warn by design; tests that care assert on them with pytest.warns
pytestmark = pytest.mark.filterwarnings("ignore::replay.base.LogWarning")


def test_cli_info_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path, exp = write_log(tmp_path / "log", "ros1")
    assert main(["info", "--json", str(path)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["format"] == "ros1" and doc["message_count"] == sum(exp.counts.values())
    assert {t["name"]: t["count"] for t in doc["topics"]} == exp.counts
    assert doc["start_utc"].startswith("2023-11-14T22:13:20")


def test_cli_info_check_finds_a_corrupt_chunk(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path, _ = write_log(tmp_path / "log", "mcap", chunk_size=4096)
    off, length = _chunk_offsets(path)[2]
    _patch(path, off + length // 2, bytes(32))
    assert main(["info", str(path)]) == 0
    assert "Warnings" not in capsys.readouterr().out  # the index alone looks fine
    assert main(["info", "--check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "Warnings:   1" in out and f"damaged chunk at byte {off}" in out


@pytest.mark.parametrize("compression", ["lz4", "none"])
def test_mcap_compressions(tmp_path: Path, compression: str) -> None:
    path, exp = write_log(tmp_path / "log", "mcap", compression=compression, chunk_size=8192)
    with open_log(path) as reader:
        n = sum(1 for _ in reader.raw_messages())
        assert reader.warnings == []
    assert n == sum(exp.counts.values())


def test_unchunked_mcap_without_summary(tmp_path: Path) -> None:
    """A writer that neither chunks nor writes a summary: read front to back, no warnings."""
    from mcap.well_known import MessageEncoding, SchemaEncoding
    from mcap.writer import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    p = tmp_path / "flat.mcap"
    with p.open("wb") as f:
        w = Writer(
            f,
            use_chunking=False,
            use_summary_offsets=False,
            repeat_channels=False,
            repeat_schemas=False,
        )
        w.start(profile="ros2", library="test")
        text, _ = ts.generate_msgdef("sensor_msgs/msg/NavSatFix", ros_version=2)
        sid = w.register_schema("sensor_msgs/msg/NavSatFix", SchemaEncoding.ROS2, text.encode())
        cid = w.register_channel("/gps/fix", MessageEncoding.CDR, sid)
        for k in range(5):
            t = T0_NS + k * 100_000_000
            hdr = T["std_msgs/msg/Header"](
                stamp=T["builtin_interfaces/msg/Time"](sec=t // 10**9, nanosec=t % 10**9),
                frame_id="gps",
            )
            fix = T["sensor_msgs/msg/NavSatFix"](
                header=hdr,
                status=T["sensor_msgs/msg/NavSatStatus"](status=0, service=1),
                latitude=21.0 + k * 1e-5,
                longitude=-157.0,
                altitude=0.0,
                position_covariance=np.zeros(9),
                position_covariance_type=0,
            )
            w.add_message(
                cid,
                log_time=t,
                publish_time=t,
                data=bytes(ts.serialize_cdr(fix, "sensor_msgs/msg/NavSatFix")),
            )
        w.finish()
    with open_log(p) as reader:
        assert reader.topics()["/gps/fix"].count == 5 and reader.end_ns == T0_NS + 400_000_000
        lats = [r.lat_deg for _, _, r in reader.messages(topics=["/gps/fix"], start_ns=T0_NS + 1)]
        assert reader.warnings == []
    assert lats == pytest.approx([21.0 + k * 1e-5 for k in range(1, 5)])


def test_cli_info_merges_split_ros1_bags(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    a, exp = write_log(tmp_path / "a", "ros1", seed=1)
    b, _ = write_log(tmp_path / "b", "ros1", seed=2)
    assert main(["info", "--json", str(a), str(b)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["message_count"] == 2 * sum(exp.counts.values())
