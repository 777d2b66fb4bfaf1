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

import functools
import heapq
import sqlite3
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeAlias

from replay.backends.ros2_bag import (
    Metadata,
    StorageFiles,
    compare_metadata,
    load_metadata,
    resolve_bag_files,
)
from replay.base import LogReader, Payload, RawMessage, TopicInfo
from replay.decode import normalize_msgtype
from replay.errors import LogCorruptError

if TYPE_CHECKING:
    import zstandard
    from rosbags.typesys.store import Typestore

_Row: TypeAlias = "tuple[int, int, int, str, str, bytes]"
"""(timestamp, file order, row id, topic, msgtype, data): merge-sortable across files."""


@dataclass
class _File:
    path: Path  # the .db3 read (decompressed copy for FILE compression)
    shown: Path  # the file as the user knows it
    conn: sqlite3.Connection
    topics: dict[int, tuple[str, str]]  # topic_id -> (name, type)


class Ros2SqliteLog(LogReader):
    """A ROS2 sqlite3 bag directory (`metadata.yaml`) or a bare `.db3` file."""

    def __init__(self, path: Path, *, meta: Metadata | None = None) -> None:
        """A bag directory (its metadata.yaml, or `meta` already read from it) or a .db3 file."""
        super().__init__(path)
        self.format_name = "ros2-sqlite3" if path.is_dir() else "ros2-db3"
        self._storage = StorageFiles()
        self._files: list[_File] = []
        self._message_zstd = False
        self._decompressor: zstandard.ZstdDecompressor | None = None
        if path.is_dir():
            meta = load_metadata(path) if meta is None else meta
            mode = str(meta.get("compression_mode") or "").upper()
            self._message_zstd = mode == "MESSAGE"
            files = resolve_bag_files(path, meta, "*.db3", warn=self._warn)
        else:
            meta = None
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
        read = self._storage.readable(f)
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

    def _index(self, meta: Metadata | None) -> None:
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
            self.count_mismatches += compare_metadata(self.path, self.topics(), meta, warn=self._warn)

    def _count_until_damage(
        self, f: _File, exc: sqlite3.DatabaseError
    ) -> list[tuple[int, int, int, int]]:
        """Counts by fetching the rows one by one by row id (rows on damaged pages skipped),
        with a warning."""
        stats: dict[int, list[int]] = {}
        lost = [0]
        for _rowid, r in _rows_by_id(f.conn, "topic_id, timestamp", lost):
            tid, t = int(r[0]), int(r[1])
            s = stats.setdefault(tid, [0, t, t])
            s[0] += 1
            s[1], s[2] = min(s[1], t), max(s[2], t)
        self._warn(
            f"{f.shown}: damaged SQLite data ({exc}); {sum(s[0] for s in stats.values())} "
            f"message(s) readable, {lost[0]} on damaged pages skipped",
            key=("damaged", str(f.shown)),
        )
        return [(tid, s[0], s[1], s[2]) for tid, s in stats.items()]

    # --- reading ------------------------------------------------------------------------
    def _file_rows(
        self, f: _File, topics: set[str] | None, start_ns: int | None, stop_ns: int | None,
        order: int,
    ) -> Iterator[_Row]:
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
    ) -> Iterator[_Row]:
        """After SQLite met a damaged page: fetch the remaining rows one by one by row id (the
        rows on damaged pages fail and are skipped), in id order, which is rosbag2's write
        order. Rows already yielded (up to `last` in (timestamp, id) order) are not repeated."""
        where = "the start" if last is None else f"t={(last[0] - self.start_ns) / 1e9:.3f} s"
        lost = [0]
        kept = 0
        for rowid, r in _rows_by_id(f.conn, "timestamp, topic_id, data", lost):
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
            f"{f.shown}: damaged SQLite data ({error}) after {where}: {lost[0]} row(s) on damaged "
            f"pages skipped, {kept} later row(s) read by row id",
            key=("stop", str(f.shown), start_ns, stop_ns),
        )

    def _raw(
        self, topics: set[str] | None, start_ns: int | None, stop_ns: int | None
    ) -> Iterator[RawMessage]:
        streams = [self._file_rows(f, topics, start_ns, stop_ns, k) for k, f in enumerate(self._files)]
        merged = heapq.merge(*streams) if len(streams) > 1 else streams[0] if streams else iter(())
        for t, _k, _rowid, name, msgtype, data in merged:
            if self._message_zstd:
                plain = self._unzstd(data, name, t)
                if plain is None:
                    continue
                data = plain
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

    def deserialize(self, topic: str, msgtype: str, data: Payload) -> object:
        return _typestore().deserialize_cdr(bytes(data), normalize_msgtype(msgtype))

    def close(self) -> None:
        for f in self._files:
            f.conn.close()
        self._files = []
        self._storage.close()


@functools.cache
def _typestore() -> Typestore:
    """rosbags' bundled ROS2 Humble types (sqlite3 bags embed no message definitions)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def _rows_by_id(conn: sqlite3.Connection, columns: str,
                lost: list[int]) -> Iterator[tuple[int, tuple[Any, ...]]]:
    """(row id, row) of every messages row fetched one by one by row id, in id order (rosbag2's
    write order); a row on a damaged page fails, is skipped and counted in lost[0]."""
    try:
        row = conn.execute("SELECT max(id) FROM messages").fetchone()
        max_id = int(row[0]) if row and row[0] is not None else 0
    except sqlite3.DatabaseError:
        max_id = 0
    for rowid in range(1, max_id + 1):
        try:
            r = conn.execute(f"SELECT {columns} FROM messages WHERE id = ?", (rowid,)).fetchone()
        except sqlite3.DatabaseError:
            lost[0] += 1
            continue
        if r is not None:
            yield rowid, tuple(r)
