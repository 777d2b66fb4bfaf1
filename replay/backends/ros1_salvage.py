"""Sequential reader for damaged ROS1 bags (v2.0) whose index cannot be read, typically a
recording that was cut off before rosbag wrote the index (what `rosbag reindex` repairs).

The bag is a sequence of records `<u32 header_len><header: u32-length-prefixed name=value
fields><u32 data_len><data>`; opcodes (field `op`): 0x02 message data, 0x03 bag header, 0x04 index
data, 0x05 chunk (compression none/bz2/lz4, records inside), 0x06 chunk info, 0x07 connection.
We read records front to back, open each chunk, and collect connections and messages. A chunk
that fails to decompress or parse is skipped with a warning; at the first unreadable top-level
record replay stops with a warning saying where. Messages are sorted by time within each chunk
(rosbag writes chunks in time order); an earlier chunk end than a later chunk start shows up as a
"log time goes backwards" warning, never a silent reorder across chunks.
"""

from __future__ import annotations

import bz2
import struct
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO, TypeAlias

from replay.base import ROS1_MAGIC, LogReader, Payload, RawMessage, TopicInfo
from replay.decode import normalize_msgtype
from replay.errors import LogCorruptError, LogFormatError

Deserializer: TypeAlias = "Callable[[Payload, str], object]"

OP_MSG_DATA, OP_BAG_HEADER, OP_INDEX, OP_CHUNK, OP_CHUNK_INFO, OP_CONNECTION = 2, 3, 4, 5, 6, 7
MAX_RECORD_BYTES = 1 << 31


@dataclass
class _Conn:
    id: int
    topic: str
    msgtype: str
    msgdef: str


def _fields(header: bytes) -> dict[str, bytes]:
    out: dict[str, bytes] = {}
    pos = 0
    while pos < len(header):
        (n,) = struct.unpack_from("<I", header, pos)
        pos += 4
        if n > len(header) - pos:
            raise ValueError("header field runs past the header")
        name, sep, value = header[pos : pos + n].partition(b"=")
        if not sep:
            raise ValueError("header field without '='")
        out[name.decode("ascii", "replace")] = value
        pos += n
    return out


def _records(buf: bytes | memoryview) -> Iterator[tuple[dict[str, bytes] | None, memoryview, int]]:
    """(header fields, data, end offset) of each record in an in-memory buffer. A record whose
    lengths are sound but whose header fields are not (a flipped bit) comes with header None, so
    the caller can skip just that record; broken lengths raise ValueError (nothing after them
    can be found)."""
    view = memoryview(buf)
    pos = 0
    while pos < len(view):
        if pos + 4 > len(view):
            raise ValueError(f"record header length cut off at byte {pos}")
        (hlen,) = struct.unpack_from("<I", view, pos)
        if hlen > len(view) - pos - 8:
            raise ValueError(f"record header at byte {pos} runs past the end")
        header: dict[str, bytes] | None
        try:
            header = _fields(bytes(view[pos + 4 : pos + 4 + hlen]))
        except (ValueError, struct.error):
            header = None
        (dlen,) = struct.unpack_from("<I", view, pos + 4 + hlen)
        dstart = pos + 8 + hlen
        if dlen > len(view) - dstart:
            raise ValueError(f"record data at byte {pos} runs past the end")
        pos = dstart + dlen
        yield header, view[dstart:pos], pos


def _u32(v: bytes) -> int:
    return int(struct.unpack("<I", v[:4])[0])


def _time_ns(v: bytes) -> int:
    sec, nsec = struct.unpack("<II", v[:8])
    return int(sec) * 1_000_000_000 + int(nsec)


def _decompress(kind: str) -> Callable[[bytes], bytes]:
    if kind == "none":
        return bytes
    if kind == "bz2":
        return bz2.decompress
    if kind == "lz4":
        import lz4.frame

        def lz4_decompress(data: bytes) -> bytes:
            out: bytes = lz4.frame.decompress(data)
            return out

        return lz4_decompress
    raise ValueError(f"unknown chunk compression {kind!r}")


class Ros1SalvageLog(LogReader):
    """A ROS1 bag read front to back without its index (see module docstring)."""

    def __init__(
        self, path: Path, *, reason: str, known: tuple[Mapping[str, TopicInfo], int, int] | None = None,
        emit_warnings: bool = True,
    ) -> None:
        """Open `path` for sequential reading: one pass counts the messages (LogCorruptError
        when none is readable); `reason` says why the index is not used (the first warning).
        `known` = (topics, start_ns, end_ns) from an index skips that pass (`continuing`)."""
        super().__init__(path, emit_warnings=emit_warnings)
        self.format_name = "ros1"
        self._f: IO[bytes] = path.open("rb")
        self._size = path.stat().st_size
        self._conns: dict[int, _Conn] = {}
        self._deser: dict[int, Deserializer] = {}
        self._t0_seen: int | None = None
        if known is not None:
            topics, start_ns, end_ns = known
            self._infos = dict(topics)
            self._span = (start_ns, end_ns)
            return
        self._warn(f"{path}: bag index unreadable ({reason}): reading the bag sequentially")
        counts: dict[int, int] = {}
        first: dict[int, int] = {}
        last: dict[int, int] = {}
        for cid, t_ns, _data in self._iter(None, None, None):
            counts[cid] = counts.get(cid, 0) + 1
            first[cid] = min(first.get(cid, t_ns), t_ns)
            last[cid] = max(last.get(cid, t_ns), t_ns)
        if not counts:
            self.close()
            raise LogCorruptError(
                f"{path}: damaged ROS1 bag ({reason}) with no readable message; nothing could be salvaged"
            )
        self._span = (min(first.values()), max(last.values()))
        by_topic: dict[str, list[int]] = {}
        for cid, c in sorted(self._conns.items()):
            by_topic.setdefault(c.topic, []).append(cid)
        self._infos = {
            topic: TopicInfo(
                topic,
                self._conns[cids[0]].msgtype,
                sum(counts.get(c, 0) for c in cids),
                min((first[c] for c in cids if c in first), default=None),
                max((last[c] for c in cids if c in last), default=None),
            )
            for topic, cids in sorted(by_topic.items())
        }

    @classmethod
    def continuing(cls, indexed: LogReader, *, reason: str) -> Ros1SalvageLog:
        """A reader that goes on where an indexed read of the same bag met damage (`reason`):
        the topics and span are the index's, and its warnings are only collected, for the
        indexed reader to relay."""
        known = (indexed.topics(), indexed.start_ns, indexed.end_ns)
        return cls(indexed.path, reason=reason, known=known, emit_warnings=False)

    def _rel(self, t_ns: int) -> str:
        """Seconds after the log start (or after the first message met, while scanning)."""
        t0 = self._span[0] if self._span else self._t0_seen
        return f"{(t_ns - t0) / 1e9:.3f} s" if t0 is not None else f"{t_ns / 1e9:.3f} s (log time)"

    def _connection(self, header: dict[str, bytes], data: memoryview) -> None:
        cid = _u32(header["conn"])
        if cid in self._conns:
            return
        info = _fields(bytes(data))
        topic = header.get("topic", info.get("topic", b"")).decode("utf-8", "replace")
        msgtype = normalize_msgtype(info.get("type", b"").decode("utf-8", "replace"))
        self._conns[cid] = _Conn(
            cid, topic, msgtype, info.get("message_definition", b"").decode("utf-8", "replace")
        )

    def _iter(
        self, topics: set[str] | None, start_ns: int | None, stop_ns: int | None
    ) -> Iterator[tuple[int, int, bytes]]:
        f = self._f
        f.seek(0)
        if f.read(len(ROS1_MAGIC)) != ROS1_MAGIC:
            raise LogFormatError(f"{self.path}: not a ROS1 v2.0 bag (bad magic)")
        last_t: int | None = None
        pos = len(ROS1_MAGIC)
        while pos < self._size:
            try:
                f.seek(pos)
                head = f.read(4)
                if len(head) < 4:
                    raise ValueError("file ends inside a record")
                (hlen,) = struct.unpack("<I", head)
                if hlen > min(MAX_RECORD_BYTES, self._size - pos):
                    raise ValueError(f"implausible record header length {hlen}")
                header = _fields(f.read(hlen))
                dlen_b = f.read(4)
                if len(dlen_b) < 4:
                    raise ValueError("file ends inside a record")
                (dlen,) = struct.unpack("<I", dlen_b)
                if dlen > self._size - pos - 8 - hlen:
                    raise ValueError("file ends inside a record's data")
                op = header["op"][0] if header.get("op") else None
                data = f.read(dlen)
            except (ValueError, KeyError, IndexError, struct.error, OSError) as exc:
                where = (
                    f"replayed up to t={self._rel(last_t)}"
                    if last_t is not None
                    else "no message replayed"
                )
                self._warn(
                    key=("stop",),
                    message=f"{self.path}: bag ends abruptly or is damaged at byte {pos} of {self._size} "
                    f"({exc}); {where}",
                )
                return
            rec_start, pos = pos, pos + 8 + hlen + dlen
            if op is None:  # lengths fine, header fields damaged: skip this record only
                self._warn(
                    key=("badop", rec_start),
                    message=f"{self.path}: record at byte {rec_start} has a damaged header "
                    "(no op field); skipped",
                )
                continue
            if op == OP_CONNECTION:
                try:
                    self._connection(header, memoryview(data))
                except (ValueError, KeyError, struct.error):
                    self._warn(
                        key=("conn", rec_start),
                        message=f"{self.path}: damaged connection record at byte {rec_start}",
                    )
            elif op == OP_CHUNK:
                batch: list[tuple[int, int, bytes]] = []
                broken = 0
                try:
                    raw = _decompress(header["compression"].decode("ascii", "replace"))(data)
                    for h, d, _end in _records(raw):
                        if h is None:  # lengths fine, header fields damaged
                            broken += 1
                            continue
                        try:
                            hop = h["op"][0]
                            if hop == OP_CONNECTION:
                                self._connection(h, d)
                            elif hop == OP_MSG_DATA:
                                batch.append((_time_ns(h["time"]), _u32(h["conn"]), bytes(d)))
                        except (KeyError, IndexError, struct.error, ValueError):
                            broken += 1
                    if broken:
                        self._warn(
                            key=("broken", rec_start),
                            message=f"{self.path}: chunk at byte {rec_start}: {broken} record(s) "
                            "with a damaged header skipped",
                        )
                except Exception as exc:  # noqa: BLE001 - bz2/lz4/struct/key errors: a bad chunk
                    self._warn(
                        key=("chunk", rec_start),
                        message=f"{self.path}: damaged chunk at byte {rec_start}: {len(batch)} message(s) "
                        f"before the damage kept, the rest skipped ({type(exc).__name__}: {exc})",
                    )
                batch.sort(key=lambda m: m[0])
                if batch and self._t0_seen is None:
                    self._t0_seen = batch[0][0]
                for t_ns, cid, payload in batch:
                    conn = self._conns.get(cid)
                    if conn is None or (topics is not None and conn.topic not in topics):
                        continue
                    if (start_ns is not None and t_ns < start_ns) or (
                        stop_ns is not None and t_ns >= stop_ns
                    ):
                        continue
                    last_t = t_ns
                    yield cid, t_ns, payload
            elif op == OP_MSG_DATA:  # unchunked message (not written by rosbag, but legal)
                try:
                    t_ns, cid = _time_ns(header["time"]), _u32(header["conn"])
                except (KeyError, struct.error):
                    continue
                conn = self._conns.get(cid)
                if conn is not None and (topics is None or conn.topic in topics):
                    if (start_ns is None or t_ns >= start_ns) and (
                        stop_ns is None or t_ns < stop_ns
                    ):
                        last_t = t_ns
                        yield cid, t_ns, data
            # bag header, index data and chunk info records carry nothing we need

    def _raw(
        self, topics: set[str] | None, start_ns: int | None, stop_ns: int | None
    ) -> Iterator[RawMessage]:
        for cid, t_ns, data in self._iter(topics, start_ns, stop_ns):
            c = self._conns[cid]
            yield c.topic, t_ns, c.msgtype, data

    def deserialize(self, topic: str, msgtype: str, data: Payload) -> object:
        for cid, c in self._conns.items():
            if c.topic != topic or c.msgtype != msgtype:
                continue
            if cid not in self._deser:
                from rosbags.typesys import Stores, get_types_from_msg, get_typestore

                store = get_typestore(Stores.EMPTY)
                store.register(get_types_from_msg(c.msgdef, c.msgtype))
                self._deser[cid] = store.deserialize_ros1
            return self._deser[cid](data, msgtype)
        raise LogFormatError(f"{self.path}: topic {topic}: no connection with type {msgtype}")

    def close(self) -> None:
        f = getattr(self, "_f", None)
        if f is not None and not f.closed:
            f.close()
