"""Plain MCAP reader (profile ros2 with cdr messages, or ros1 with ROS1 serialisation).

Two modes, chosen at open:
- indexed: the footer and summary are intact. Chunks are visited through the chunk index in
  message-start-time order and merged with a heap (like mcap's SeekingReader), but every chunk is
  decompressed and CRC-checked (a CRC of 0 means "not stored") on its own: a damaged chunk is
  skipped with a warning and replay goes on with the next one.
- sequential (salvage): no readable footer/summary (typically a truncated file). Records are read
  front to back with a StreamReader (`emit_chunks=True`); bad chunks are skipped; at the first
  unreadable top-level record replay stops with a warning saying where. Messages are merged in
  time order within a window bounded by the next chunk's start time.

Messages are deserialised with rosbags typestores built from each schema's embedded definition
(ros2msg / ros2idl / ros1msg), falling back to rosbags' bundled ROS2 Humble / ROS1 Noetic types.
"""

from __future__ import annotations

import functools
import heapq
import io
import struct
import zlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, TypeAlias

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, DataEnd, Footer, Header, Message, MessageIndex, Schema
from mcap.stream_reader import StreamReader

from replay.base import LogReader, Payload, RawMessage, TopicInfo
from replay.decode import normalize_msgtype
from replay.errors import LogCorruptError, LogFormatError

if TYPE_CHECKING:
    from rosbags.interfaces.typing import Typesdict
    from rosbags.typesys.store import Typestore

Deserializer: TypeAlias = "Callable[[Payload, str], object]"
"""deserialize(data, msgtype) of one channel (a rosbags typestore's cdr or ros1 deserializer)."""

RECORD_SIZE_LIMIT = 1 << 31  # 2 GiB: a longer record length is garbage, not data
_OPCODE_MESSAGE_INDEX = 0x07
IDL_SEPARATOR = "=" * 80 + "\n"


def _typestore_for(
    schema: Schema | None, message_encoding: str
) -> tuple[str, Deserializer | None]:
    """(normalised msgtype, deserialize(data, msgtype)) for one channel; cached per schema
    content because building a rosbags typestore costs tens of milliseconds."""
    if schema is None:
        return "", None
    return _typestore_cached(schema.name, schema.encoding, bytes(schema.data), message_encoding)


@functools.lru_cache(maxsize=128)
def _typestore_cached(
    schema_name: str, schema_encoding: str, schema_data: bytes, message_encoding: str
) -> tuple[str, Deserializer | None]:
    return _build_typestore(
        Schema(id=0, name=schema_name, encoding=schema_encoding, data=schema_data), message_encoding
    )


def _build_typestore(
    schema: Schema | None, message_encoding: str
) -> tuple[str, Deserializer | None]:
    """(normalised msgtype, deserialize(data, msgtype)) for one channel."""
    from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

    if schema is None:
        return "", None
    msgtype = normalize_msgtype(schema.name)
    ros1 = message_encoding == "ros1"
    if message_encoding not in ("cdr", "ros1"):
        return msgtype, None
    store = get_typestore(Stores.EMPTY)
    try:
        text = bytes(schema.data).decode("utf-8")
        if schema.encoding in ("ros2msg", "ros1msg"):
            store.register(get_types_from_msg(text, msgtype))
        elif schema.encoding == "ros2idl":
            typs: Typesdict = {}
            if text.startswith(f"{IDL_SEPARATOR}IDL: "):
                for block in text.split(IDL_SEPARATOR)[1:]:
                    typs.update(get_types_from_idl(block.split("\n", 1)[1]))
            else:
                typs.update(get_types_from_idl(text))
            store.register(typs)
        else:
            raise ValueError(f"schema encoding {schema.encoding!r}")
        if msgtype not in store.fielddefs:
            raise KeyError(msgtype)
    except Exception:  # noqa: BLE001 - unparsable embedded definition: use the bundled types
        store = _bundled_store(ros1)
        if msgtype not in store.fielddefs:
            return msgtype, None
    deser = store.deserialize_ros1 if ros1 else store.deserialize_cdr
    return msgtype, deser


_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE = 0x03, 0x04, 0x05
_U64 = struct.Struct("<Q")
_MSG_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time


def _decompress_chunk(chunk: Chunk) -> bytes:
    """The chunk's records, CRC-checked when a CRC is stored (0 = not stored)."""
    if chunk.compression == "zstd":
        import zstandard

        data = zstandard.ZstdDecompressor().decompress(
            chunk.data, max_output_size=chunk.uncompressed_size
        )
    elif chunk.compression == "lz4":
        import lz4.frame

        data = lz4.frame.decompress(chunk.data)
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise ValueError(f"unsupported chunk compression {chunk.compression!r}")
    if len(data) != chunk.uncompressed_size:
        raise ValueError(
            f"chunk holds {len(data)} bytes, its header says {chunk.uncompressed_size}"
        )
    if chunk.uncompressed_crc != 0 and zlib.crc32(data) != chunk.uncompressed_crc:
        raise ValueError("chunk CRC mismatch")
    return data


_OP_CHUNK = 0x06


def _stream_decompress(compression: str, data: bytes) -> bytes:
    """Whatever a zstd / lz4 frame that was cut off still decodes to (stream decompression:
    the blocks before the cut), or the bytes themselves when uncompressed."""
    if compression == "zstd":
        import zstandard

        out: bytes = zstandard.ZstdDecompressor().decompressobj().decompress(data)
        return out
    if compression == "lz4":
        import lz4.frame

        dec = lz4.frame.LZ4FrameDecompressor()
        got: bytes = dec.decompress(data)
        return got
    if compression == "":
        return data
    raise ValueError(f"unsupported chunk compression {compression!r}")


def _salvage_cut_chunk(f: IO[bytes], offset: int) -> tuple[list[Any], str] | None:
    """The records of a chunk record at `offset` that the file cuts off: its header fields are
    read, what is left of its compressed records is stream-decompressed and parsed up to the
    cut. None when no chunk starts at `offset` or its header is incomplete."""
    f.seek(offset)
    head = f.read(9)
    if len(head) < 9 or head[0] != _OP_CHUNK:
        return None
    fixed = f.read(8 + 8 + 8 + 4 + 4)
    if len(fixed) < 32:
        return None
    _start, _end, _usize, _crc, clen = struct.unpack("<QQQII", fixed)
    if clen > 64:
        return None
    compression = f.read(clen).decode("ascii", "replace")
    rlen = f.read(8)
    if len(rlen) < 8:
        return None
    data = f.read(_U64.unpack(rlen)[0])
    try:
        raw = _stream_decompress(compression, data)
    except Exception:  # noqa: BLE001 - a frame damaged at its very start decodes to nothing
        return None
    inner, problem = _parse_chunk(raw)
    return inner, problem or "cut at the end of its decodable data"


def _decompress_chunk_salvage(chunk: Chunk) -> tuple[bytes, str | None]:
    """The chunk's records, plus what went wrong: a zstd/lz4 error mid-stream keeps what
    decoded before it. A CRC mismatch raises (the chunk is skipped): it cannot say which
    record is damaged, and a damaged fix or transform would move the whole track."""
    try:
        return _decompress_chunk(chunk), None
    except ValueError as exc:
        if "CRC mismatch" in str(exc) or "unsupported chunk compression" in str(exc):
            raise
        reason = str(exc)
    except Exception as exc:  # noqa: BLE001 - zstd/lz4 errors
        reason = f"{type(exc).__name__}: {exc}"
    data = _stream_decompress_until_error(chunk.compression, chunk.data)
    if not data:
        raise ValueError(reason)
    return data, f"{reason}; the {len(data)} bytes decoded before the damage are replayed"


def _stream_decompress_until_error(compression: str, data: bytes, piece: int = 1 << 14) -> bytes:
    """Feed the compressed stream piece by piece and keep the output until the decoder fails."""
    out = bytearray()
    if compression == "zstd":
        import zstandard

        dec: Any = zstandard.ZstdDecompressor().decompressobj()
    elif compression == "lz4":
        import lz4.frame

        dec = lz4.frame.LZ4FrameDecompressor()
    else:
        return bytes(data)
    for k in range(0, len(data), piece):
        try:
            out += dec.decompress(data[k : k + piece])
        except Exception:  # noqa: BLE001 - the damage: stop here
            break
    return bytes(out)


def _parse_chunk(data: bytes) -> tuple[list[Any], str | None]:
    """Strictly parse a decompressed chunk: Schema, Channel and (channel_id, log_time, payload)
    tuples (payload a memoryview). Stops at the first record that cannot be right (unknown
    opcode, length past the end) and returns what came before plus the reason."""
    view = memoryview(data)
    out: list[Any] = []
    pos, end = 0, len(data)
    while pos < end:
        if pos + 9 > end:
            return out, f"record header cut off at chunk byte {pos}"
        op = data[pos]
        (length,) = _U64.unpack_from(data, pos + 1)
        body = pos + 9
        if length > end - body:
            return out, f"record at chunk byte {pos} runs past the chunk end"
        if op == _OP_MESSAGE:
            if length < _MSG_HEAD.size:
                return out, f"message record at chunk byte {pos} is too short"
            cid, _seq, log_time, _pub = _MSG_HEAD.unpack_from(data, body)
            out.append((cid, log_time, view[body + _MSG_HEAD.size : body + length]))
        elif op in (_OP_SCHEMA, _OP_CHANNEL):
            stream = ReadDataStream(io.BytesIO(bytes(view[body : body + length])))
            try:
                out.append(Schema.read(stream) if op == _OP_SCHEMA else Channel.read(stream))
            except Exception as exc:  # noqa: BLE001 - garbage inside a schema/channel record
                return (
                    out,
                    f"unreadable {'schema' if op == _OP_SCHEMA else 'channel'} record ({exc})",
                )
        else:
            return out, f"unexpected record opcode 0x{op:02x} at chunk byte {pos}"
        pos = body + length
    return out, None


_BUNDLED: dict[bool, Typestore] = {}


def _bundled_store(ros1: bool) -> Typestore:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    if ros1 not in _BUNDLED:
        store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
        if "tf2_msgs/msg/TFMessage" not in store.fielddefs:
            store.register(
                get_types_from_msg(
                    "geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"
                )
            )
        _BUNDLED[ros1] = store
    return _BUNDLED[ros1]


class McapLog(LogReader):
    """A plain .mcap file (see module docstring)."""

    def __init__(
        self, path: Path, *, display_path: Path | None = None, format_name: str | None = None,
        emit_warnings: bool = True,
    ) -> None:
        """Read `path`, named `display_path` in messages (a bag folder, a compressed file);
        `format_name` None: mcap-ros2 / mcap-ros1 / mcap by the file's profile."""
        super().__init__(display_path or path, emit_warnings=emit_warnings)
        self._file_path = path
        self._f: IO[bytes] = path.open("rb")
        self.format_name = "mcap"
        self.profile = ""
        self.library = ""
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._topic_deser: dict[tuple[str, str], Deserializer] = {}
        self._t0_seen: int | None = None  # first message time met before the span is known
        self._chunk_counts: dict[int, int] = {}  # chunk offset -> messages its index lists
        self._summary = None
        self._file_size = path.stat().st_size
        try:
            header = next(StreamReader(self._f, record_size_limit=RECORD_SIZE_LIMIT).records)
        except Exception as exc:  # noqa: BLE001 - magic matched but header is unreadable
            self.close()
            raise LogCorruptError(
                f"{self.path}: MCAP header is unreadable ({exc}); the file is damaged"
            ) from exc
        if isinstance(header, Header):
            self.profile, self.library = header.profile, header.library
        if self.profile == "ros1":
            self.format_name = "mcap-ros1"
        elif self.profile == "ros2":
            self.format_name = "mcap-ros2"
        if format_name is not None:
            self.format_name = format_name
        try:
            self._f.seek(0)
            self._summary = SeekingReader(
                self._f, record_size_limit=RECORD_SIZE_LIMIT
            ).get_summary()
        except Exception as exc:  # noqa: BLE001 - EndOfFile/McapError/struct errors: no usable footer
            self._warn(
                f"{self.path}: no intact MCAP footer/summary ({type(exc).__name__}; file truncated?): "
                "reading sequentially and replaying the intact part"
            )
            self._summary = None
        if self._summary is not None and self._summary.chunk_indexes:
            self._schemas = dict(self._summary.schemas)
            self._channels = dict(self._summary.channels)
            self._indexed = True
        else:
            self._indexed = False
            if self._summary is not None:
                self._schemas = dict(self._summary.schemas)
                self._channels = dict(self._summary.channels)
        if self._indexed:
            self._infos = self._infos_from_index()
        else:
            self._infos = self._infos_from_scan()
            if not any(t.count for t in self._infos.values()) and self._summary is None:
                self.close()
                raise LogCorruptError(
                    f"{self.path}: damaged MCAP with no readable messages; nothing could be salvaged"
                )

    # --- metadata ----------------------------------------------------------------------
    def _msgtype(self, channel: Channel) -> str:
        schema = self._schemas.get(channel.schema_id)
        return normalize_msgtype(schema.name) if schema is not None else ""

    def _infos_from_index(self) -> dict[str, TopicInfo]:
        """Counts and first/last times from the per-chunk message indexes (small reads)."""
        assert self._summary is not None
        counts: dict[int, int] = {}
        first: dict[int, int] = {}
        last: dict[int, int] = {}
        complete = True
        for ci in self._summary.chunk_indexes:
            if not ci.message_index_offsets:
                complete = False
                break
            for cid, offset in ci.message_index_offsets.items():
                try:
                    self._f.seek(offset)
                    stream = ReadDataStream(self._f)
                    if stream.read1() != _OPCODE_MESSAGE_INDEX:
                        raise McapError("not a message index")
                    stream.read8()
                    index = MessageIndex.read(stream)
                except Exception:  # noqa: BLE001 - damaged index: fall back to chunk bounds
                    complete = False
                    break
                self._chunk_counts[ci.chunk_start_offset] = self._chunk_counts.get(
                    ci.chunk_start_offset, 0
                ) + len(index.records)
                if index.records:
                    times = [t for t, _ in index.records]
                    counts[cid] = counts.get(cid, 0) + len(times)
                    first[cid] = min(first.get(cid, times[0]), min(times))
                    last[cid] = max(last.get(cid, times[0]), max(times))
            if not complete:
                break
        if not complete:
            self._chunk_counts.clear()
            stats = self._summary.statistics
            if stats is not None and stats.message_count:
                # counts and the overall span from the Statistics record; per-topic times unknown
                self._span = (stats.message_start_time, stats.message_end_time)
                return self._collect(dict(stats.channel_message_counts), {}, {})
            return self._infos_from_scan()
        self._set_span_from(first, last)
        return self._collect(counts, first, last)

    def _infos_from_scan(self) -> dict[str, TopicInfo]:
        counts: dict[int, int] = {}
        first: dict[int, int] = {}
        last: dict[int, int] = {}
        for cid, t_ns, _data in self._iter_records(None, None, None):
            counts[cid] = counts.get(cid, 0) + 1
            first[cid] = min(first.get(cid, t_ns), t_ns)
            last[cid] = max(last.get(cid, t_ns), t_ns)
        self._set_span_from(first, last)
        return self._collect(counts, first, last)

    def _set_span_from(self, first: dict[int, int], last: dict[int, int]) -> None:
        if first:
            self._span = (min(first.values()), max(last.values()))
        else:
            self._span = (0, 0)

    def _collect(
        self, counts: dict[int, int], first: dict[int, int], last: dict[int, int]
    ) -> dict[str, TopicInfo]:
        """Per-topic TopicInfo; several channels on one topic are summed."""
        by_topic: dict[str, list[int]] = {}
        for cid, ch in sorted(self._channels.items()):
            by_topic.setdefault(ch.topic, []).append(cid)
        infos: dict[str, TopicInfo] = {}
        for topic in sorted(by_topic):
            cids = by_topic[topic]
            firsts = [first[c] for c in cids if c in first]
            lasts = [last[c] for c in cids if c in last]
            infos[topic] = TopicInfo(
                topic,
                self._msgtype(self._channels[cids[0]]),
                sum(counts.get(c, 0) for c in cids),
                min(firsts) if firsts else None,
                max(lasts) if lasts else None,
            )
        return infos

    # --- messages ----------------------------------------------------------------------
    def _raw(
        self, topics: set[str] | None, start_ns: int | None, stop_ns: int | None
    ) -> Iterator[RawMessage]:
        for cid, t_ns, data in self._iter_records(topics, start_ns, stop_ns):
            ch = self._channels[cid]
            yield ch.topic, t_ns, self._msgtype(ch), data

    def deserialize(self, topic: str, msgtype: str, data: Payload) -> object:
        deser = self._topic_deser.get((topic, msgtype))
        if deser is None:
            for ch in self._channels.values():
                if ch.topic != topic:
                    continue
                schema = self._schemas.get(ch.schema_id)
                name, fn = _typestore_for(schema, ch.message_encoding)
                if fn is not None and name == msgtype:
                    deser = fn
                    break
            if deser is None:
                encodings = {
                    ch.message_encoding for ch in self._channels.values() if ch.topic == topic
                }
                raise LogFormatError(
                    f"{self.path}: topic {topic}: no decoder for {msgtype or 'schema-less'} messages "
                    f"({', '.join(sorted(encodings)) or '?'} encoding)"
                )
            self._topic_deser[(topic, msgtype)] = deser
        return deser(data, msgtype)

    def _iter_records(
        self, topics: set[str] | None, start_ns: int | None, stop_ns: int | None
    ) -> Iterator[tuple[int, int, Any]]:
        """(channel id, log_time_ns, payload) in log-time order."""
        if self._indexed:
            yield from self._iter_indexed(topics, start_ns, stop_ns)
        else:
            yield from self._iter_sequential(topics, start_ns, stop_ns)

    def _in_window(self, t_ns: int, start_ns: int | None, stop_ns: int | None) -> bool:
        return (start_ns is None or t_ns >= start_ns) and (stop_ns is None or t_ns < stop_ns)

    def _rel_s(self, t_ns: int) -> str:
        """Seconds after the log start (or after the first message met, while scanning)."""
        t0 = self.start_ns if self._span else self._t0_seen
        return f"{(t_ns - t0) / 1e9:.3f} s" if t0 is not None else f"{t_ns / 1e9:.3f} s (log time)"

    def _iter_indexed(
        self, topics: set[str] | None, start_ns: int | None, stop_ns: int | None
    ) -> Iterator[tuple[int, int, Any]]:
        assert self._summary is not None
        wanted = {cid for cid, ch in self._channels.items() if topics is None or ch.topic in topics}
        # heap entries: (time, kind, offset, index, payload); kind 0 = chunk to expand, 1 = message
        heap: list[tuple[int, int, int, int, Any]] = []
        for ci in self._summary.chunk_indexes:
            if ci.message_index_offsets and not wanted.intersection(ci.message_index_offsets):
                continue
            if start_ns is not None and ci.message_end_time < start_ns:
                continue
            if stop_ns is not None and ci.message_start_time >= stop_ns:
                continue
            heap.append((ci.message_start_time, 0, ci.chunk_start_offset, 0, ci))
        heapq.heapify(heap)
        while heap:
            t_ns, kind, offset, _i, payload = heapq.heappop(heap)
            if kind == 1:
                yield payload
                continue
            ci = payload
            try:
                self._f.seek(ci.chunk_start_offset + 1 + 8)
                raw, damage = _decompress_chunk_salvage(Chunk.read(ReadDataStream(self._f)))
                records, problem = _parse_chunk(raw)
                if damage is not None:
                    problem = damage if problem is None else f"{damage}; {problem}"
            except Exception as exc:  # noqa: BLE001 - CRC, zstd, lz4, struct, EndOfFile: a bad chunk
                self._warn(
                    key=("chunk", ci.chunk_start_offset),
                    message=f"{self.path}: damaged chunk at byte {ci.chunk_start_offset} (messages "
                    f"{self._rel_s(ci.message_start_time)}–{self._rel_s(ci.message_end_time)}) skipped: "
                    f"{type(exc).__name__}: {exc}",
                )
                continue
            n_msgs = 0
            unknown = 0
            for j, rec in enumerate(records):
                if isinstance(rec, tuple):
                    n_msgs += 1
                    cid, log_time, data = rec
                    if cid not in self._channels:
                        unknown += 1
                    elif cid in wanted and self._in_window(log_time, start_ns, stop_ns):
                        heapq.heappush(heap, (log_time, 1, offset, j, rec))
            expected = self._chunk_counts.get(ci.chunk_start_offset)
            if problem is not None or unknown or (expected is not None and n_msgs < expected):
                lost = (
                    f"{expected - n_msgs + unknown} of {expected}"
                    if expected is not None
                    else "some"
                )
                self._warn(
                    key=("chunk", ci.chunk_start_offset),
                    message=f"{self.path}: damaged chunk at byte {ci.chunk_start_offset} (messages "
                    f"{self._rel_s(ci.message_start_time)}–{self._rel_s(ci.message_end_time)}): "
                    f"{lost} message(s) unreadable and skipped"
                    + (f" ({problem})" if problem else "")
                    + (f"; {unknown} with an unknown channel id" if unknown else ""),
                )

    def _iter_sequential(
        self, topics: set[str] | None, start_ns: int | None, stop_ns: int | None
    ) -> Iterator[tuple[int, int, Any]]:
        def wanted(cid: int) -> bool:
            ch = self._channels.get(cid)
            return ch is not None and (topics is None or ch.topic in topics)

        heap: list[tuple[int, int, int, Any]] = []
        seq = 0
        last_t: int | None = None
        unknown = 0
        # own file handle: several iterators over one reader must not share a file position
        f = self._file_path.open("rb")
        reader = StreamReader(f, emit_chunks=True, record_size_limit=RECORD_SIZE_LIMIT)

        def take(rec: Message) -> None:
            nonlocal seq, unknown
            if self._t0_seen is None:
                self._t0_seen = rec.log_time
            if rec.channel_id not in self._channels:
                unknown += 1
            elif wanted(rec.channel_id) and self._in_window(rec.log_time, start_ns, stop_ns):
                heapq.heappush(heap, (rec.log_time, seq, rec.channel_id, rec.data))
                seq += 1

        def flush(before: int | None) -> Iterator[tuple[int, int, Any]]:
            nonlocal last_t
            while heap and (before is None or heap[0][0] < before):
                t_ns, _s, cid, data = heapq.heappop(heap)
                last_t = t_ns
                yield cid, t_ns, data

        rec_end = 8  # end of the last whole top-level record (after the magic at first)
        try:
            for rec in reader.records:
                if isinstance(rec, Header):
                    rec_end = f.tell()
                if isinstance(rec, Schema):
                    self._schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    self._channels[rec.id] = rec
                elif isinstance(rec, Message):
                    yield from flush(rec.log_time + 1)
                    take(rec)
                elif isinstance(rec, Chunk):
                    yield from flush(rec.message_start_time)
                    end_byte = rec_end = f.tell()
                    try:
                        raw, damage = _decompress_chunk_salvage(rec)
                        inner, problem = _parse_chunk(raw)
                        if damage is not None:
                            problem = damage if problem is None else f"{damage}; {problem}"
                    except Exception as exc:  # noqa: BLE001 - a bad chunk: skip it, keep reading
                        self._warn(
                            key=("chunk", end_byte),
                            message=f"{self.path}: damaged chunk ending near byte {end_byte} (messages "
                            f"{self._rel_s(rec.message_start_time)}–{self._rel_s(rec.message_end_time)}) "
                            f"skipped: {type(exc).__name__}: {exc}",
                        )
                        continue
                    if problem is not None:
                        self._warn(
                            key=("chunk", end_byte),
                            message=f"{self.path}: damaged chunk ending near byte {end_byte}: the "
                            f"messages after the damage were skipped ({problem})",
                        )
                    for x in inner:
                        if isinstance(x, Schema):
                            self._schemas[x.id] = x
                        elif isinstance(x, Channel):
                            self._channels[x.id] = x
                        else:
                            take(
                                Message(
                                    channel_id=x[0],
                                    log_time=x[1],
                                    data=x[2],
                                    publish_time=0,
                                    sequence=0,
                                )
                            )
                elif isinstance(rec, (DataEnd, Footer)):
                    break
                if not isinstance(rec, Chunk):
                    rec_end = f.tell()
        except Exception as exc:  # noqa: BLE001 - EndOfFile, RecordLengthLimitExceeded, garbage
            salvaged = _salvage_cut_chunk(f, rec_end)
            if salvaged is not None:
                inner, problem = salvaged
                n_msgs = 0
                for x in inner:
                    if isinstance(x, Schema):
                        self._schemas[x.id] = x
                    elif isinstance(x, Channel):
                        self._channels[x.id] = x
                    else:
                        n_msgs += 1
                        take(Message(channel_id=x[0], log_time=x[1], data=x[2], publish_time=0,
                                     sequence=0))
                self._warn(
                    key=("cut",),
                    message=f"{self.path}: the chunk at byte {rec_end} is cut off; {n_msgs} message(s) "
                    f"recovered from what its compressed data still decodes to ({problem})",
                )
            yield from flush(None)
            where = (
                f"replayed up to t={self._rel_s(last_t)}"
                if last_t is not None
                else "no message replayed"
            )
            self._warn(
                key=("stop",),
                message=f"{self.path}: log ends abruptly or is damaged near byte {_tell(f)} of "
                f"{self._file_size} ({type(exc).__name__}); {where}",
            )
            return
        finally:
            f.close()
            if unknown:
                self._warn(
                    key=("unknown",),
                    message=f"{self.path}: {unknown} message(s) with an unknown channel id skipped",
                )
        yield from flush(None)

    def close(self) -> None:
        f = getattr(self, "_f", None)
        if f is not None and not f.closed:
            f.close()


def _tell(f: IO[bytes]) -> int:
    try:
        return f.tell()
    except (OSError, ValueError):
        return -1


__all__ = ["McapLog"]
