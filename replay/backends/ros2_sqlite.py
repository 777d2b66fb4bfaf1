"""ROS2 bags with sqlite3 storage (a bag directory, or a bare .db3), read with Python's sqlite3.

What the storage says wins over metadata.yaml (rosbag2 writes metadata after the fact, and real
bags disagree with it: other offered-QoS text, `pkg/Name` instead of `pkg/msg/Name`, topics
listed in one and not the other). Every message of every topic in the .db3 files' own `topics`
tables is read; disagreements are warnings. Counts and the time span come from the messages
(`min`/`max(timestamp)`), never from metadata's `starting_time`/`duration`; a count that differs
from metadata's `topics_with_message_count` is a warning and listed in `count_mismatches`
(`vvplan info --check` fails on it).

Metadata versions 1-9: `relative_file_paths` are resolved against the bag directory and may
point into subfolders (absent in a very old file: every *.db3 in the folder); zstd compression
is undone per file (`compression_mode: FILE`, `.db3.zstd` decompressed by streaming into a
temporary folder) or per message (`MESSAGE`). Split bags are merged in log-time order.

Damage: where SQLite meets a corrupt page, the rows before it are replayed, then the remaining
rows are fetched one by one by row id (the rows on damaged pages fail and are skipped, with a
warning counting them); a file SQLite cannot open at all is LogCorruptError (one line). Counts
of a damaged file come from the rows readable in order before the damage.
"""

from __future__ import annotations

import heapq
import sqlite3
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from replay.errors import LogCorruptError, LogFormatError
from replay.reader import LogReader, TopicInfo


@dataclass
class _File:
    path: Path  # the .db3 read (decompressed copy for FILE compression)
    shown: Path  # the file as the user knows it
    conn: sqlite3.Connection
    topics: dict[int, tuple[str, str]]  # topic_id -> (name, type)


def _zstd_decompress_file(src: Path, dst: Path) -> None:
    import zstandard

    with src.open("rb") as fin, dst.open("wb") as fout:
        zstandard.ZstdDecompressor().copy_stream(fin, fout)


def _load_metadata(bag_dir: Path) -> dict[str, Any]:
    from ruamel.yaml import YAML

    meta_path = bag_dir / "metadata.yaml"
    try:
        meta = YAML(typ="safe").load(meta_path.read_text())
        info = meta["rosbag2_bagfile_information"]
        if not isinstance(info, dict):
            raise TypeError("rosbag2_bagfile_information is not a mapping")
        return info
    except Exception as exc:  # noqa: BLE001 - any YAML/shape problem means a broken metadata file
        raise LogFormatError(
            f"{meta_path}: unreadable ROS2 bag metadata ({type(exc).__name__}); restore the file or "
            "open the .db3 inside directly"
        ) from exc


def _resolve_bag_files(
    reader: LogReader, bag_dir: Path, meta: dict[str, Any], pattern: str
) -> list[Path]:
    """The storage files metadata.yaml lists, resolved against the bag directory (subfolders
    kept; a listed file found elsewhere below the folder is used with a warning); every
    `pattern` file in the folder when metadata lists none (very old bags)."""
    rel = meta.get("relative_file_paths") or []
    mode = str(meta.get("compression_mode") or "").upper()
    fmt = str(meta.get("compression_format") or "").lower()
    if mode and mode != "NONE" and fmt not in ("zstd", ""):
        raise LogFormatError(
            f"{bag_dir}: compression_format {fmt!r} is not supported (rosbag2 writes zstd)"
        )
    if rel:
        files = [bag_dir / str(r) for r in rel]
    else:
        files = sorted(bag_dir.glob(pattern))
    missing = [f for f in files if not f.is_file()]
    if missing:
        # rosbag2 sometimes lists bare names for files it wrote into a subfolder (or the
        # reverse): look for the same file name anywhere below the bag directory.
        found = []
        for f in files:
            if f.is_file():
                found.append(f)
                continue
            alt = sorted(bag_dir.rglob(f.name))
            if not alt:
                break
            found.append(alt[0])
            reader._warn(f"{bag_dir}: metadata.yaml lists {f.relative_to(bag_dir)}, found it "
                         f"at {alt[0].relative_to(bag_dir)}")
        if len(found) != len(files):
            names = ", ".join(str(f.relative_to(bag_dir)) for f in missing)
            raise LogFormatError(
                f"{bag_dir}: bag file(s) listed in metadata.yaml are missing: {names}; "
                "copy the whole bag folder"
            )
        files = found
    if not files:
        raise LogFormatError(f"{bag_dir}: metadata.yaml lists no storage files and the folder "
                             f"holds no {pattern}; copy the whole bag folder")
    return files


def _compare_metadata(reader: Any, meta: dict[str, Any]) -> None:
    """Warn where metadata.yaml disagrees with the storage (types, topics); list count
    mismatches in `reader.count_mismatches`."""
    listed: dict[str, tuple[str, int]] = {}
    for entry in meta.get("topics_with_message_count") or []:
        tm = (entry or {}).get("topic_metadata") or {}
        if "name" in tm:
            listed[str(tm["name"])] = (str(tm.get("type", "")), int(entry.get("message_count", 0)))
    have = reader._infos or {}
    for name, (msgtype, n) in sorted(listed.items()):
        info = have.get(name)
        if info is None:
            reader._warn(f"{reader.path}: metadata.yaml lists topic {name} ({msgtype}), which "
                         "the storage does not have; ignored")
            continue
        if msgtype and msgtype != info.msgtype:
            reader._warn(f"{reader.path}: metadata.yaml gives topic {name} type {msgtype}, the "
                         f"storage {info.msgtype}; using the storage's")
        if n != info.count:
            text = f"{name}: metadata.yaml says {n} message(s), the storage holds {info.count}"
            reader.count_mismatches.append(text)
            reader._warn(f"{reader.path}: message count mismatch: {text}")
    for name in sorted(set(have) - set(listed)):
        if listed:
            reader._warn(f"{reader.path}: topic {name} is in the storage but not in "
                         "metadata.yaml; read anyway")


class Ros2SqliteLog(LogReader):
    """A ROS2 sqlite3 bag directory (`metadata.yaml`) or a bare `.db3` file."""

    def __init__(self, path: Path) -> None:
        super().__init__(path)
        self.format_name = "ros2-sqlite3" if path.is_dir() else "ros2-db3"
        self.count_mismatches: list[str] = []
        self._tmp: tempfile.TemporaryDirectory[str] | None = None
        self._files: list[_File] = []
        self._message_zstd = False
        self._decompressor: Any = None
        meta: dict[str, Any] | None = None
        if path.is_dir():
            meta = _load_metadata(path)
            mode = str(meta.get("compression_mode") or "").upper()
            self._message_zstd = mode == "MESSAGE"
            files = _resolve_bag_files(self, path, meta, "*.db3")
        else:
            files = [path]
        self.paths = files
        try:
            for f in files:
                self._files.append(self._open_file(f))
        except BaseException:
            self.close()
            raise
        self._index(meta)

    # --- opening ------------------------------------------------------------------------
    def _open_file(self, f: Path) -> _File:
        if f.stat().st_size == 0:
            raise LogFormatError(f"{f}: file is empty (0 bytes); re-record or re-copy the log")
        read = f
        if f.suffix == ".zstd":
            if self._tmp is None:
                self._tmp = tempfile.TemporaryDirectory(prefix="vvplan-ros2-")
            read = Path(self._tmp.name) / f.stem
            try:
                _zstd_decompress_file(f, read)
            except Exception as exc:  # noqa: BLE001 - zstandard raises ZstdError and others
                raise LogCorruptError(
                    f"{f}: cannot decompress the zstd file ({exc}); the file is damaged"
                ) from exc
        try:
            conn = sqlite3.connect(f"file:{read}?mode=ro&immutable=1", uri=True)
            rows = conn.execute("SELECT id, name, type FROM topics").fetchall()
        except sqlite3.DatabaseError as exc:
            raise LogCorruptError(
                f"{f}: SQLite cannot read this .db3 ({exc}); the file is damaged or truncated and "
                "nothing could be salvaged"
            ) from exc
        topics = {int(i): (str(n), str(t)) for i, n, t in rows}
        return _File(read, f, conn, topics)

    def _index(self, meta: dict[str, Any] | None) -> None:
        counts: dict[str, int] = {}
        first: dict[str, int] = {}
        last: dict[str, int] = {}
        types: dict[str, str] = {}
        for f in self._files:
            for name, msgtype in f.topics.values():
                prev = types.setdefault(name, msgtype)
                if prev != msgtype:
                    self._warn(f"{self.path}: topic {name} has type {prev} in one file and "
                               f"{msgtype} in {f.shown.name}; using {prev}")
            try:
                rows = f.conn.execute(
                    "SELECT topic_id, count(*), min(timestamp), max(timestamp) FROM messages "
                    "GROUP BY topic_id"
                ).fetchall()
            except sqlite3.DatabaseError as exc:
                rows = self._count_until_damage(f, exc)
            for tid, n, t0, t1 in rows:
                if int(tid) not in f.topics:
                    self._warn(f"{f.shown}: {n} message(s) of unknown topic id {tid} skipped")
                    continue
                name = f.topics[int(tid)][0]
                counts[name] = counts.get(name, 0) + int(n)
                first[name] = min(first.get(name, int(t0)), int(t0))
                last[name] = max(last.get(name, int(t1)), int(t1))
        self._infos = {
            name: TopicInfo(name, types[name], counts.get(name, 0), first.get(name), last.get(name))
            for name in sorted(types)
        }
        if first:
            self._span = (min(first.values()), max(last.values()))
        else:
            self._span = None
        if meta is not None:
            _compare_metadata(self, meta)

    def _count_until_damage(
        self, f: _File, exc: sqlite3.DatabaseError
    ) -> list[tuple[int, int, int, int]]:
        """Counts by fetching the rows one by one by row id (rows on damaged pages skipped),
        with a warning."""
        stats: dict[int, list[int]] = {}
        try:
            row = f.conn.execute("SELECT max(id) FROM messages").fetchone()
            max_id = int(row[0]) if row and row[0] is not None else 0
        except sqlite3.DatabaseError:
            max_id = 0
        lost = 0
        for rowid in range(1, max_id + 1):
            try:
                r = f.conn.execute(
                    "SELECT topic_id, timestamp FROM messages WHERE id = ?", (rowid,)
                ).fetchone()
            except sqlite3.DatabaseError:
                lost += 1
                continue
            if r is None:
                continue
            tid, t = int(r[0]), int(r[1])
            s = stats.setdefault(tid, [0, t, t])
            s[0] += 1
            s[1], s[2] = min(s[1], t), max(s[2], t)
        self._warn(
            f"{f.shown}: damaged SQLite data ({exc}); {sum(s[0] for s in stats.values())} "
            f"message(s) readable, {lost} on damaged pages skipped",
            key=("damaged", str(f.shown)),
        )
        return [(tid, s[0], s[1], s[2]) for tid, s in stats.items()]

    # --- reading ------------------------------------------------------------------------
    def _file_rows(
        self, f: _File, topics: set[str] | None, start_ns: int | None, stop_ns: int | None,
        order: int,
    ) -> Iterator[tuple[int, int, int, str, str, Any]]:
        ids = [i for i, (n, _t) in f.topics.items() if topics is None or n in topics]
        if not ids:
            return
        sql = (f"SELECT timestamp, id, topic_id, data FROM messages WHERE topic_id IN "
               f"({','.join('?' * len(ids))})")
        args: list[int] = list(ids)
        if start_ns is not None:
            sql += " AND timestamp >= ?"
            args.append(int(start_ns))
        if stop_ns is not None:
            sql += " AND timestamp < ?"
            args.append(int(stop_ns))
        sql += " ORDER BY timestamp, id"
        last: tuple[int, int] | None = None
        try:
            for t, rowid, tid, data in f.conn.execute(sql, args):
                last = (int(t), int(rowid))
                name, msgtype = f.topics[int(tid)]
                yield int(t), order, int(rowid), name, msgtype, data
            return
        except sqlite3.DatabaseError as exc:
            error = exc
        yield from self._rows_after_damage(f, set(ids), start_ns, stop_ns, order, last, error)

    def _rows_after_damage(
        self, f: _File, ids: set[int], start_ns: int | None, stop_ns: int | None, order: int,
        last: tuple[int, int] | None, error: sqlite3.DatabaseError,
    ) -> Iterator[tuple[int, int, int, str, str, Any]]:
        """After SQLite met a damaged page: fetch the remaining rows one by one by row id (the
        rows on damaged pages fail and are skipped), in id order, which is rosbag2's write
        order. Rows already yielded (up to `last` in (timestamp, id) order) are not repeated."""
        where = "the start" if last is None else f"t={(last[0] - self.start_ns) / 1e9:.3f} s"
        try:
            row = f.conn.execute("SELECT max(id) FROM messages").fetchone()
            max_id = int(row[0]) if row and row[0] is not None else 0
        except sqlite3.DatabaseError:
            max_id = 0
        lost = kept = 0
        for rowid in range(1, max_id + 1):
            try:
                r = f.conn.execute(
                    "SELECT timestamp, topic_id, data FROM messages WHERE id = ?", (rowid,)
                ).fetchone()
            except sqlite3.DatabaseError:
                lost += 1
                continue
            if r is None:
                continue
            t, tid = int(r[0]), int(r[1])
            if last is not None and (t, rowid) <= last:
                continue
            if tid not in ids or (start_ns is not None and t < start_ns) or (
                stop_ns is not None and t >= stop_ns
            ):
                continue
            kept += 1
            name, msgtype = f.topics[tid]
            yield t, order, rowid, name, msgtype, r[2]
        self._warn(
            f"{f.shown}: damaged SQLite data ({error}) after {where}: {lost} row(s) on damaged "
            f"pages skipped, {kept} later row(s) read by row id",
            key=("stop", str(f.shown), start_ns, stop_ns),
        )

    def _raw(
        self, topics: set[str] | None, start_ns: int | None, stop_ns: int | None
    ) -> Iterator[tuple[str, int, str, Any]]:
        streams = [self._file_rows(f, topics, start_ns, stop_ns, k) for k, f in enumerate(self._files)]
        merged = heapq.merge(*streams) if len(streams) > 1 else streams[0] if streams else iter(())
        for t, _k, _rowid, name, msgtype, data in merged:
            if self._message_zstd:
                data = self._unzstd(data, name, t)
                if data is None:
                    continue
            yield name, t, msgtype, data

    def _unzstd(self, data: bytes, topic: str, t_ns: int) -> bytes | None:
        import zstandard

        if self._decompressor is None:
            self._decompressor = zstandard.ZstdDecompressor()
        try:
            out: bytes = self._decompressor.decompressobj().decompress(data)
            return out
        except zstandard.ZstdError as exc:
            self._warn(f"{self.path}: {topic} at t={(t_ns - self.start_ns) / 1e9:.3f} s: "
                       f"undecompressable message skipped ({exc})", key=("zstd", topic))
            return None

    def _deserialize(self, topic: str, msgtype: str, data: Any) -> Any:
        from replay.decode import normalize_msgtype

        return _typestore().deserialize_cdr(bytes(data), normalize_msgtype(msgtype))

    def close(self) -> None:
        for f in self._files:
            f.conn.close()
        self._files = []
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None


_TS: Any = None


def _typestore() -> Any:
    global _TS
    if _TS is None:
        from rosbags.typesys import Stores, get_typestore

        _TS = get_typestore(Stores.ROS2_HUMBLE)
    return _TS

