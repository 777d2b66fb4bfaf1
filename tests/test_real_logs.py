"""Logs this project did not write: every log in ../shared/real-logs (ROS1 bags, ROS2 sqlite3 and
mcap bags with metadata versions 1-7, zstd file compression, split bags, an empty bag, plain MCAP)
read by `vvplan info --json` and compared with MANIFEST.json's independent reference (counts,
types, time span). CI has ../shared beside the clone; VVPLAN_SHARED overrides the location."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

import pytest

SHARED = Path(os.environ.get("VVPLAN_SHARED", Path(__file__).resolve().parents[1].parent / "shared"))
REAL = SHARED / "real-logs"
MANIFEST = REAL / "MANIFEST.json"

needs_real = pytest.mark.skipif(not MANIFEST.is_file(), reason=f"{MANIFEST} not present")


def _entries() -> list[dict[str, Any]]:
    if not MANIFEST.is_file():
        return []
    return list(json.loads(MANIFEST.read_text())["logs"])


def _info_json(log: Path, capsys: pytest.CaptureFixture[str], *extra: str) -> tuple[int, dict[str, Any]]:
    from eval.cli import main

    rc = main(["info", str(log), "--json", *extra])
    out = capsys.readouterr().out
    return rc, json.loads(out)


@needs_real
def test_manifest_lists_twelve_logs() -> None:
    assert len(_entries()) == 12


@needs_real
@pytest.mark.parametrize("entry", _entries(), ids=lambda e: e["name"])
def test_info_matches_the_reference(entry: dict[str, Any], capsys: pytest.CaptureFixture[str]) -> None:
    ref = entry["reference"]
    rc, info = _info_json(REAL / entry["log"], capsys)
    assert rc == 0
    counts = {t["name"]: t["count"] for t in info["topics"]}
    types = {t["name"]: t["msgtype"] for t in info["topics"]}
    assert counts == ref["counts"]
    assert types == ref["types"]
    assert info["message_count"] == ref["total"]
    assert (info["start_ns"], info["end_ns"]) == (ref["start_ns"], ref["end_ns"])


@needs_real
@pytest.mark.parametrize("entry", _entries(), ids=lambda e: e["name"])
def test_every_message_reads_back(entry: dict[str, Any]) -> None:
    """A raw pass yields exactly the reference counts (what replay would see), no traceback."""
    from replay import open_log

    with open_log(REAL / entry["log"]) as r:
        seen: dict[str, int] = {}
        for topic, _t, _type, _data in r.raw_messages():
            seen[topic] = seen.get(topic, 0) + 1
    assert seen == {k: v for k, v in entry["reference"]["counts"].items() if v}


@needs_real
def test_metadata_disagreements_are_warnings(capsys: pytest.CaptureFixture[str]) -> None:
    """r2_v1: metadata.yaml names other types (test_msgs/BasicTypes) and fewer topics than the
    storage; the storage wins and the difference is a warning."""
    rc, info = _info_json(REAL / "r2_v1_cdr_sqlite", capsys)
    assert rc == 0
    text = "\n".join(info["warnings"])
    assert "test_msgs/BasicTypes" in text and "using the storage's" in text
    assert "/clock" in text  # in the storage, not in metadata.yaml


@needs_real
def test_count_mismatch_fails_info_check(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / "talker"
    shutil.copytree(REAL / "r2_v4_talker_sqlite", bag)
    meta = bag / "metadata.yaml"
    meta.write_text(meta.read_text().replace("message_count: 10\n", "message_count: 12\n", 1))
    rc, info = _info_json(bag, capsys)
    assert rc == 0 and info["count_mismatches"] and "12" in info["count_mismatches"][0]
    rc, _ = _info_json(bag, capsys, "--check")
    assert rc == 1
    rc, _ = _info_json(REAL / "r2_v4_talker_sqlite", capsys, "--check")
    assert rc == 0


@needs_real
def test_empty_bag_has_no_time_span(capsys: pytest.CaptureFixture[str]) -> None:
    rc, info = _info_json(REAL / "r2_v4_empty_sqlite", capsys)
    assert rc == 0 and info["message_count"] == 0
    assert info["start_ns"] is None and info["start_utc"] is None


def _compressed_bag(
    tmp_path: Path, mode: str, version: int, storage: str = "sqlite3"
) -> tuple[Path, list[tuple[int, float]]]:
    """A rosbags-written ROS2 bag (sqlite3 or mcap storage) with zstd compression (FILE or
    MESSAGE mode) of 30 NavSatFix messages; returns the bag and the (log time, latitude)."""
    import numpy as np
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    bag = tmp_path / f"bag_{mode}_{version}_{storage}"
    want = []
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    w = Writer(bag, version=version, storage_plugin=plugin)
    w.set_compression(getattr(CompressionMode, mode), CompressionFormat.ZSTD)
    with w:
        c = w.add_connection("/fix", "sensor_msgs/msg/NavSatFix", typestore=ts)
        for i in range(30):
            t = 1_700_000_000_000_000_000 + i * 100_000_000
            hdr = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
                sec=t // 10**9, nanosec=t % 10**9), frame_id="gps")
            lat = 21.3 + i * 1e-5
            msg = T["sensor_msgs/msg/NavSatFix"](
                header=hdr, status=T["sensor_msgs/msg/NavSatStatus"](status=0, service=1),
                latitude=lat, longitude=-157.89, altitude=0.0,
                position_covariance=np.zeros(9), position_covariance_type=0)
            w.write(c, t, ts.serialize_cdr(msg, c.msgtype))
            want.append((t, lat))
    return bag, want


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
@pytest.mark.parametrize("mode", ["FILE", "MESSAGE"])
@pytest.mark.parametrize("version", [8, 9])
def test_zstd_compressed_ros2_bags(tmp_path: Path, mode: str, version: int, storage: str) -> None:
    from replay import open_log

    bag, want = _compressed_bag(tmp_path, mode, version, storage)
    if mode == "FILE":
        assert next(bag.glob("*.zstd"))
    with open_log(bag) as r:
        got = [(t, rec.lat_deg) for _, t, rec in r.messages()]
        assert r.topics()["/fix"].count == 30 and not r.warnings
        assert (r.start_ns, r.end_ns) == (want[0][0], want[-1][0])
    assert got == want


def test_split_mcap_bag_in_a_subfolder_and_file_compressed(tmp_path: Path) -> None:
    """rosbag2 writes split bags as `<bag>/<name>_0.mcap, ...` and may list them with a
    subfolder in relative_file_paths; rosbags keeps only the names. Two mcap-storage bags are
    joined into one split bag whose files sit in `part/`, one of them zstd FILE-compressed."""
    import numpy as np
    import zstandard
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    from ruamel.yaml import YAML

    from replay import open_log

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    want = []
    parts = []
    for k in range(2):
        src = tmp_path / f"src{k}"
        with Writer(src, version=9, storage_plugin=StoragePlugin.MCAP) as w:
            c = w.add_connection("/fix", "sensor_msgs/msg/NavSatFix", typestore=ts)
            for i in range(10):
                t = 1_700_000_000_000_000_000 + (k * 10 + i) * 100_000_000
                hdr = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
                    sec=t // 10**9, nanosec=t % 10**9), frame_id="gps")
                msg = T["sensor_msgs/msg/NavSatFix"](
                    header=hdr, status=T["sensor_msgs/msg/NavSatStatus"](status=0, service=1),
                    latitude=21.3 + (k * 10 + i) * 1e-5, longitude=-157.89, altitude=0.0,
                    position_covariance=np.zeros(9), position_covariance_type=0)
                w.write(c, t, ts.serialize_cdr(msg, c.msgtype))
                want.append(t)
        parts.append(next(src.glob("*.mcap")))
    bag = tmp_path / "bag"
    (bag / "part").mkdir(parents=True)
    shutil.copy(parts[0], bag / "part" / "bag_0.mcap")
    with parts[1].open("rb") as fin, (bag / "part" / "bag_1.mcap.zstd").open("wb") as fout:
        zstandard.ZstdCompressor().copy_stream(fin, fout)
    yaml = YAML(typ="safe")
    meta = yaml.load((parts[0].parent / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    info["relative_file_paths"] = ["part/bag_0.mcap", "part/bag_1.mcap.zstd"]
    info["compression_mode"], info["compression_format"] = "FILE", "zstd"
    info["topics_with_message_count"][0]["message_count"] = 20
    with (bag / "metadata.yaml").open("w") as fh:
        yaml.dump(meta, fh)
    with open_log(bag) as r:
        assert r.format_name == "ros2-mcap"
        assert r.topics()["/fix"].count == 20 and (r.start_ns, r.end_ns) == (want[0], want[-1])
        got = [t for _, t, _rec in r.messages()]
        assert not r.warnings and not r.count_mismatches
    assert got == want
