"""Damage in logs as other recorders leave them: a flipped bit in a ROS2 .db3 page, a flipped bit
in a ROS1 record header, a single-chunk MCAP cut in half. Never a traceback: the intact part is
read, with a warning saying where."""

from __future__ import annotations

import warnings
from pathlib import Path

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
    assert 0 < sum(counts.values()) < total
    assert any("damaged SQLite data" in w for w in warns), warns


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
