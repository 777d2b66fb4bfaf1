"""Damage in logs as other recorders leave them: a flipped bit in a ROS2 .db3 page, a flipped bit
in a ROS1 record header, a single-chunk MCAP cut in half. Never a traceback: the intact part is
read, with a warning saying where."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

from replay import LogWarning, open_log
from tests.test_replay_logs import write_log


def _read_all(path: Path) -> tuple[dict[str, int], list[str]]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        with open_log(path) as reader:
            counts: dict[str, int] = {}
            for topic, _t, _rec in reader.messages():
                counts[topic] = counts.get(topic, 0) + 1
            return counts, list(reader.warnings)


def test_bit_flip_in_a_db3_page_gives_the_rows_before_it(tmp_path: Path) -> None:
    path, exp = write_log(tmp_path / "log", "ros2-db3")
    db = next(path.glob("*.db3"))
    data = bytearray(db.read_bytes())
    n_pages = len(data) // 4096
    assert n_pages >= 4
    page = n_pages // 2
    data[page * 4096] ^= 0x10  # the b-tree page type byte: SQLite sees a malformed page
    db.write_bytes(bytes(data))
    counts, warns = _read_all(path)
    total = sum(exp.counts.values())
    # the rows on the damaged page are lost; those before and after it are read
    assert 0.7 * total < sum(counts.values()) < total
    assert any("damaged SQLite data" in w for w in warns), warns
    assert set(counts) == set(exp.counts)


def test_bit_flip_in_a_db3_cli_info_exits_0_with_warnings(tmp_path: Path, capsys) -> None:
    from eval.cli import main

    path, _ = write_log(tmp_path / "log", "ros2-db3")
    db = next(path.glob("*.db3"))
    data = bytearray(db.read_bytes())
    data[(len(data) // 4096 // 2) * 4096] ^= 0x10
    db.write_bytes(bytes(data))
    assert main(["info", str(path)]) == 0
    assert "damaged SQLite data" in capsys.readouterr().out
    assert main(["info", "--check", str(path)]) == 1  # counts now disagree with metadata.yaml


def test_unopenable_db3_is_one_line_exit_2(tmp_path: Path, capsys) -> None:
    from eval.cli import main

    path, _ = write_log(tmp_path / "log", "ros2-db3")
    db = next(path.glob("*.db3"))
    data = bytearray(db.read_bytes())
    data[:100] = b"SQLite format 3\x00" + bytes(84)  # header zeroed: page size 0
    db.write_bytes(bytes(data))
    assert main(["info", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(db) in err


def _flip_record_header(path: Path, k: int) -> Path:
    """Flip a bit in the k-th record header field name 'op' (-> invalid UTF-8) of a ROS1 bag."""
    import re

    data = bytearray(path.read_bytes())
    offs = [m.start() for m in re.finditer(b"op=", bytes(data))]
    data[offs[k] + 1] ^= 0x80
    out = path.with_name(f"flip{k}.bag")
    out.write_bytes(bytes(data))
    return out


@pytest.mark.parametrize("where", ["start", "middle", "index"])
def test_bit_flip_in_a_ros1_record_header_skips_that_record(tmp_path: Path, where: str) -> None:
    path, _exp = write_log(tmp_path / "log", "ros1")
    ref, _ = _read_all(path)
    import re

    n_ops = len(re.findall(b"op=", path.read_bytes()))
    k = {"start": 3, "middle": n_ops // 2, "index": n_ops - 3}[where]
    counts, warns = _read_all(_flip_record_header(path, k))
    total, got = sum(ref.values()), sum(counts.values())
    assert total - 3 <= got <= total  # the damaged record (and at most two more) lost
    assert set(counts) <= set(ref) and len(counts) >= len(ref) - 1
    assert any("damaged header" in w or "index unreadable" in w for w in warns), warns


def test_ros1_header_flip_cli_exit_0(tmp_path: Path, capsys) -> None:
    from eval.cli import main

    path, _ = write_log(tmp_path / "log", "ros1")
    bad = _flip_record_header(path, 3)
    assert main(["info", "--check", str(bad)]) == 0
    assert "damaged header" in capsys.readouterr().out


@pytest.mark.parametrize("fmt", ["mcap", "ros2-mcap"])
def test_single_chunk_mcap_cut_in_half_replays_its_first_half(tmp_path: Path, fmt: str) -> None:
    """One zstd (mcap) / uncompressed (rosbags ros2-mcap) chunk holding the whole log, cut in
    half: the records its compressed stream still decodes to are replayed."""
    path, _ = write_log(tmp_path / "log", fmt, chunk_size=1 << 24, n_points=4000)
    f = next(path.glob("*.mcap")) if path.is_dir() else path
    with open_log(path) as r:
        full_span = r.end_ns - r.start_ns
        total = sum(1 for _ in r.raw_messages())
    from mcap.reader import make_reader

    with f.open("rb") as fh:
        assert len(make_reader(fh).get_summary().chunk_indexes) == 1
    data = f.read_bytes()
    f.write_bytes(data[: len(data) // 2])
    counts, warns = _read_all(path)
    got = sum(counts.values())
    assert 0.3 * total < got < total, (got, total)
    assert any("cut off" in w for w in warns), warns
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        with open_log(path) as r:
            assert 0.3 * full_span < r.end_ns - r.start_ns < full_span
