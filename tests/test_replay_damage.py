"""Bad logs (issue 5): empty / non-log files, truncation, corrupt chunks, missing topics, time going
backwards. Each gives a one-line error naming the file, or replays the intact part with a warning."""

from __future__ import annotations

import shutil
import sqlite3
import warnings
from pathlib import Path

import pytest
from test_replay_logs import write_log

from eval.cli import main
from replay import LogCorruptError, LogFormatError, LogWarning, MissingTopicError, open_log

# damaged logs warn by design; tests that care assert on them with pytest.warns
pytestmark = pytest.mark.filterwarnings("ignore::replay.base.LogWarning")


def _count(path: Path) -> tuple[int, list[str]]:
    with open_log(path) as reader:
        n = sum(1 for _ in reader.messages())
        return n, list(reader.warnings)


def _chunk_offsets(path: Path) -> list[tuple[int, int]]:
    """(chunk start offset, chunk length) of every chunk, from the MCAP summary."""
    from mcap.reader import make_reader

    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
        assert summary is not None
        return [(c.chunk_start_offset, c.chunk_length) for c in summary.chunk_indexes]


def _patch(path: Path, offset: int, data: bytes) -> None:
    with path.open("r+b") as f:
        f.seek(offset)
        f.write(data)


@pytest.mark.parametrize("name", ["empty.mcap", "empty.bag", "empty.db3", "empty"])
def test_zero_byte_file(tmp_path: Path, name: str) -> None:
    p = tmp_path / name
    p.touch()
    with pytest.raises(LogFormatError, match=r"empty \(0 bytes\)") as exc:
        open_log(p)
    assert str(p) in str(exc.value)


@pytest.mark.parametrize("name", ["notes.txt", "fake.mcap", "fake.bag", "fake.db3"])
def test_not_a_log(tmp_path: Path, name: str) -> None:
    p = tmp_path / name
    p.write_text("hello, this is not a log\n" * 10)
    with pytest.raises(LogFormatError) as exc:
        open_log(p)
    assert str(p) in str(exc.value)


def test_missing_path_and_plain_directory(tmp_path: Path) -> None:
    with pytest.raises(LogFormatError, match="no such file"):
        open_log(tmp_path / "nope.mcap")
    with pytest.raises(LogFormatError, match="metadata.yaml"):
        open_log(tmp_path)


@pytest.mark.parametrize("fmt", ["mcap", "mcap-ros1", "ros2-mcap"])
def test_truncated_mcap_replays_the_intact_prefix(tmp_path: Path, fmt: str) -> None:
    # rosbags closes its MCAP chunks at 1 MiB: big clouds make several
    n_points = 15_000 if fmt == "ros2-mcap" else 200
    path, exp = write_log(tmp_path / "log", fmt, chunk_size=4096, n_points=n_points)
    total = sum(exp.counts.values())
    f = path if path.is_file() else next(path.glob("*.mcap"))
    data = f.read_bytes()
    f.write_bytes(data[: len(data) // 2])
    with pytest.warns(LogWarning, match="replayed up to t="):
        n, warns = _count(path)
    assert 0 < n < total
    assert any(str(path) in w and "byte" in w for w in warns)


def test_mcap_with_nothing_intact_is_corrupt(tmp_path: Path) -> None:
    path, _ = write_log(tmp_path / "log", "ros2-mcap")  # a single 1 MiB-bounded chunk
    f = next(path.glob("*.mcap"))
    data = f.read_bytes()
    # Cut inside the chunk's header: no record of it can be recovered (a cut further in is
    # stream-decompressed: tests/test_replay_damage_foreign.py).
    f.write_bytes(data[:60])
    with (
        pytest.raises(LogCorruptError, match="nothing could be salvaged") as exc,
        pytest.warns(LogWarning),
    ):
        open_log(path)
    assert str(path) in str(exc.value)


@pytest.mark.parametrize("compression", ["zstd", "none"])
def test_corrupt_chunk_is_skipped_and_replay_goes_on(tmp_path: Path, compression: str) -> None:
    path, exp = write_log(tmp_path / "log", "mcap", chunk_size=4096, compression=compression)
    total = sum(exp.counts.values())
    chunks = _chunk_offsets(path)
    assert len(chunks) >= 4
    off, length = chunks[len(chunks) // 2]
    _patch(path, off + length // 2, bytes(16))  # zero 16 bytes inside the chunk's records
    with pytest.warns(LogWarning, match="damaged chunk at byte"):
        n, warns = _count(path)
    assert total // 2 < n < total  # only that chunk's messages are lost
    assert any(f"byte {off}" in w for w in warns)
    # messages after the bad chunk are still replayed, in time order
    with open_log(path) as reader:
        times = [t for _, t, _ in reader.messages()]
    assert times == sorted(times) and times[-1] == reader.end_ns


def test_corrupt_record_header_in_rosbags_mcap(tmp_path: Path) -> None:
    """rosbags writes CRC 0 (unchecked): a garbage channel id is caught per message."""
    import struct

    path, exp = write_log(tmp_path / "log", "ros2-mcap")
    f = next(path.glob("*.mcap"))
    off, _length = _chunk_offsets(f)[0]
    raw = f.read_bytes()
    assert raw[off] == 0x06  # chunk opcode
    comp_len = struct.unpack_from("<I", raw, off + 9 + 28)[0]
    records = off + 9 + 32 + comp_len + 8  # start of the chunk's records (uncompressed)
    pos, n_before = records, 0
    for _ in range(40):  # skip 40 records (schemas, channels, messages)
        n_before += raw[pos] == 0x05
        pos += 9 + struct.unpack_from("<Q", raw, pos + 1)[0]
    _patch(f, pos, b"\xff" * 9)  # garbage opcode and length on record 41
    total = sum(exp.counts.values())
    with open_log(path) as reader, pytest.warns(LogWarning, match="damaged chunk at byte"):
        n = sum(1 for _ in reader.raw_messages())
        warns = reader.warnings
    assert n == n_before > 0
    assert any(f"{total - n} of {total} message(s) unreadable" in w for w in warns)


def test_truncated_ros1_bag_is_read_sequentially(tmp_path: Path) -> None:
    path, exp = write_log(tmp_path / "log", "ros1", chunk_size=4096)
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * 0.6)])
    with pytest.warns(LogWarning, match="bag index unreadable"):
        reader = open_log(path)
    with reader:
        assert set(reader.topics()) == set(exp.topics)
        recs = list(reader.messages())
        assert any("replayed up to t=" in w for w in reader.warnings)
    total = sum(exp.counts.values())
    assert 0 < len(recs) < total
    times = [t for _, t, _ in recs]
    assert times == sorted(times)
    # the salvaged scans are the first ones, exactly
    scans = [r for topic, _, r in recs if topic == "/lidar/front/points"]
    assert scans and (scans[0].points == exp.scans[0][1]).all()


def test_ros1_bag_cut_inside_the_header_is_corrupt(tmp_path: Path) -> None:
    path, _ = write_log(tmp_path / "log", "ros1")
    path.write_bytes(path.read_bytes()[:100])
    with (
        pytest.raises(LogCorruptError, match="nothing could be salvaged") as exc,
        pytest.warns(LogWarning),
    ):
        open_log(path)
    assert str(path) in str(exc.value)


def test_truncated_db3_is_a_one_line_corrupt_error(tmp_path: Path) -> None:
    path, _ = write_log(tmp_path / "log", "ros2-db3")
    db = next(path.glob("*.db3"))
    db.write_bytes(db.read_bytes()[:3000])
    with pytest.raises(LogCorruptError) as exc:
        with open_log(path) as reader:
            list(reader.messages())
    assert str(path) in str(exc.value) and "\n" not in str(exc.value)


def test_db3_without_metadata_opens_bare(tmp_path: Path) -> None:
    path, exp = write_log(tmp_path / "log", "ros2-db3")
    bare = tmp_path / "bare.db3"
    shutil.copy(next(path.glob("*.db3")), bare)
    with open_log(bare) as reader:
        assert reader.topics()["/imu/data"].count == exp.counts["/imu/data"]
    with sqlite3.connect(bare) as con:  # sanity: it really is a plain sqlite file
        assert con.execute("select count(*) from messages").fetchone()[0] == sum(
            exp.counts.values()
        )


@pytest.mark.parametrize("fmt", ["mcap", "ros1"])
def test_missing_topic_lists_what_the_log_has(tmp_path: Path, fmt: str) -> None:
    path, _ = write_log(tmp_path / "log", fmt)
    with open_log(path) as reader, pytest.raises(MissingTopicError) as exc:
        next(reader.messages(topics=["/lidar/rear/points"]))
    msg = str(exc.value)
    assert (
        str(path) in msg
        and "/lidar/rear/points" in msg
        and "/gps/fix" in msg
        and "/imu/data" in msg
    )


def test_unsupported_type_on_requested_topic(tmp_path: Path) -> None:
    path, _ = write_log(tmp_path / "log", "mcap", extra_topic=True)
    with open_log(path) as reader:
        assert "/chatter" not in {t for t, _, _ in reader.messages()}  # skipped when not asked for
        with pytest.raises(LogFormatError, match="/chatter.*std_msgs/msg/String"):
            next(reader.messages(topics=["/chatter"]))
        raw = list(reader.raw_messages(topics=["/chatter"]))
    assert len(raw) == 3


@pytest.mark.parametrize("fmt", ["mcap", "ros1", "ros2-db3"])
def test_time_going_backwards_is_a_warning_not_a_reorder(tmp_path: Path, fmt: str) -> None:
    path, exp = write_log(tmp_path / "log", fmt, backwards_at=20)
    with (
        open_log(path) as reader,
        pytest.warns(LogWarning, match="/gps/fix: header stamp goes backwards"),
    ):
        stamps = [r.stamp_ns for _, _, r in reader.messages(topics=["/gps/fix"])]
    assert stamps == [f[0] for f in exp.fixes]  # log order kept
    assert stamps != sorted(stamps)


def _cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_cli_info_on_bad_logs_exits_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    empty = tmp_path / "e.mcap"
    empty.touch()
    junk = tmp_path / "j.bag"
    junk.write_bytes(b"\x00" * 100)
    for p in (empty, junk, tmp_path / "missing.db3"):
        rc, out, err = _cli(capsys, "info", str(p))
        assert rc == 2 and out == ""
        assert err.count("\n") == 1 and err.startswith("vvplan info: error: ") and str(p) in err
        assert "Traceback" not in err


def test_cli_info_shows_warnings_of_a_damaged_log(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path, _ = write_log(tmp_path / "log", "mcap", chunk_size=4096)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    rc, out, err = _cli(capsys, "info", str(path))
    assert rc == 0 and "Warnings:" in out and "replayed up to" in out
    assert "LogWarning" not in err


@pytest.mark.parametrize(
    ("name", "magic"), [("junk.mcap", b"\x89MCAP0\r\n"), ("junk.bag", b"#ROSBAG V2.0\n")]
)
def test_right_magic_then_garbage_is_corrupt(tmp_path: Path, name: str, magic: bytes) -> None:
    p = tmp_path / name
    p.write_bytes(magic + bytes(range(256)) * 4)
    with pytest.raises(LogCorruptError) as exc, warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        open_log(p)
    assert str(p) in str(exc.value) and "\n" not in str(exc.value)


def test_mcap_without_indexes(tmp_path: Path) -> None:
    from mcap.well_known import MessageEncoding, SchemaEncoding
    from mcap.writer import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    p = tmp_path / "noidx.mcap"
    with p.open("wb") as f:
        w = Writer(f, chunk_size=256, index_types=__import__("mcap.writer").writer.IndexType.NONE)
        w.start(profile="ros2", library="test")
        text, _ = ts.generate_msgdef("std_msgs/msg/String", ros_version=2)
        sid = w.register_schema("std_msgs/msg/String", SchemaEncoding.ROS2, text.encode())
        cid = w.register_channel("/chatter", MessageEncoding.CDR, sid)
        for k in range(20):
            data = bytes(
                ts.serialize_cdr(
                    T["std_msgs/msg/String"](data=f"msg {k:03d}" * 5), "std_msgs/msg/String"
                )
            )
            w.add_message(cid, log_time=1000 + k, publish_time=1000 + k, data=data)
        w.finish()
    with open_log(p) as reader:
        assert reader.topics()["/chatter"].count == 20
        assert (reader.start_ns, reader.end_ns) == (1000, 1019)
        assert reader.scan_topics()["/chatter"].last_ns == 1019
        assert [t for _, t, _, _ in reader.raw_messages()] == list(range(1000, 1020))
        assert reader.warnings == []


def test_corrupt_lz4_chunk_in_indexed_ros1_bag_is_skipped(tmp_path: Path) -> None:
    """The index is intact, a compressed chunk is not: rosbags fails part-way, we skip that
    chunk and read the rest of the bag sequentially."""
    from rosbags.rosbag1 import Writer as Writer1
    from test_replay_logs import _messages, _stores

    ts1, _ = _stores()
    msgs, exp = _messages(
        ts1, duration_s=2.0, seed=0, n_points=200, ros1=True, backwards_at=None, extra_topic=False
    )
    path = tmp_path / "lz4.bag"
    w = Writer1(path)
    w.set_compression(Writer1.CompressionFormat.LZ4)
    w.chunk_threshold = 4096
    with w:
        conns = {}
        for topic, msgtype, t, msg in msgs:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, msgtype, typestore=ts1)
            w.write(conns[topic], t, ts1.serialize_ros1(msg, msgtype))
    raw = bytearray(path.read_bytes())
    chunks = [i for i in range(len(raw) - 4) if raw[i : i + 4] == b"op=\x05"]
    assert len(chunks) > 6
    mid = chunks[len(chunks) // 2]
    raw[mid + 200 : mid + 232] = bytes(32)
    path.write_bytes(bytes(raw))
    total = sum(exp.counts.values())
    with (
        open_log(path) as reader,
        pytest.warns(LogWarning, match="reading the rest of the bag sequentially"),
    ):
        times = [t for _, t, _, _ in reader.raw_messages()]
        warns = reader.warnings
    assert total // 2 < len(times) < total  # one chunk lost, the rest replayed
    assert times == sorted(times) and times[-1] == reader.end_ns
    assert any("damaged chunk at byte" in w for w in warns)


@pytest.mark.parametrize("truncate", [False, True])
def test_two_interleaved_iterators_on_one_reader(tmp_path: Path, truncate: bool) -> None:
    path, _ = write_log(tmp_path / "log", "mcap", chunk_size=4096)
    if truncate:  # sequential (salvage) mode
        data = path.read_bytes()
        path.write_bytes(data[: int(len(data) * 0.7)])
    with open_log(path) as reader:
        alone = [(t, topic) for topic, t, _ in reader.messages()]
        a = reader.messages(topics=["/imu/data"])
        b = reader.messages()
        mixed_a, mixed_b = [], []
        for x, y in zip(a, b, strict=False):  # advance both in lock-step
            mixed_a.append(x[1])
            mixed_b.append((y[1], y[0]))
        mixed_b += [(t, topic) for topic, t, _ in b]
    assert mixed_b == alone
    assert mixed_a == [t for t, topic in alone if topic == "/imu/data"][: len(mixed_a)]
