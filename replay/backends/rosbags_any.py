"""ROS1 .bag files (one, or several split bags merged) and ROS2 bags of a storage our own
backends do not read, through rosbags' AnyReader (default typestore ROS2 Humble for bags without
embedded definitions).

Damage found while iterating (rosbags ReaderError, zstd/lz4 errors) stops replay with a warning
saying where, since rosbags cannot resume after a bad chunk, unless the reader was opened with
`continue_with`: then that reader takes over from just after the last message replayed (for a
ROS1 bag, `replay.factory` hands over to the sequential salvage reader).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

from replay.base import LogReader, Payload, RawMessage, TopicInfo
from replay.errors import LogCorruptError

ContinueWith = Callable[[LogReader, str], LogReader]
"""(the reader that met damage, what the damage was) -> a reader of the same log that reads on
past it; its `raw_messages` is asked for the rest, its warnings are relayed."""


def _iteration_errors() -> tuple[type[BaseException], ...]:
    """What rosbags lets escape on damaged data (API-NOTES §3): its reader errors, unwrapped
    zstd errors, lz4's RuntimeError, struct/EOF/IO errors, bare KeyErrors, and the
    UnicodeDecodeError / ValueError of a damaged ROS1 record header."""
    import struct

    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag1 import ReaderError as Reader1Error
    from rosbags.rosbag2 import ReaderError as Reader2Error

    errs: list[type[BaseException]] = [
        AnyReaderError,
        Reader1Error,
        Reader2Error,
        struct.error,
        EOFError,
        OSError,
        KeyError,
        RuntimeError,
        UnicodeDecodeError,  # a flipped bit in a ROS1 record header's field name
        ValueError,
    ]
    try:
        from backports.zstd import ZstdError

        errs.append(ZstdError)
    except ImportError:  # pragma: no cover - Python >= 3.14 ships compression.zstd
        pass
    return tuple(errs)


class RosbagsLog(LogReader):
    """rosbags AnyReader behind the LogReader interface."""

    def __init__(
        self, paths: Sequence[Path], *, format_name: str, continue_with: ContinueWith | None = None
    ) -> None:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore

        super().__init__(paths[0] if len(paths) == 1 else Path(", ".join(map(str, paths))))
        self.paths = list(paths)
        self.format_name = format_name
        self._continue_with = continue_with
        default = get_typestore(Stores.ROS2_HUMBLE)
        try:
            self._reader = AnyReader(self.paths, default_typestore=default)
            self._reader.open()
        except _iteration_errors() as exc:
            detail = " ".join(str(a) for a in exc.args) or type(exc).__name__
            raise LogCorruptError(
                f"{self.path}: cannot open the {format_name} log ({detail}); the file is damaged or "
                "truncated and nothing could be salvaged (for ROS1 try `rosbag reindex`)"
            ) from exc
        self._conns = {c.id: c for c in self._reader.connections}
        if self._reader.message_count:  # rosbags reports end_time as the last stamp + 1
            start = int(self._reader.start_time)
            self._span = (start, max(start, int(self._reader.end_time) - 1))
        else:
            self._span = (0, 0)
        self._infos = self._build_infos()

    def _build_infos(self) -> dict[str, TopicInfo]:
        infos: dict[str, TopicInfo] = {}
        first: dict[str, int] = {}
        last: dict[str, int] = {}
        # ROS1 bags carry a per-connection time index: exact first/last for free.
        for reader in self._reader.readers:
            indexes = getattr(reader, "indexes", None)
            if not isinstance(indexes, dict):
                continue
            for conn in reader.connections:
                idx = indexes.get(conn.id) or []
                if idx:
                    first[conn.topic] = min(first.get(conn.topic, idx[0].time), idx[0].time)
                    last[conn.topic] = max(last.get(conn.topic, idx[-1].time), idx[-1].time)
        for name, t in sorted(self._reader.topics.items()):
            infos[name] = TopicInfo(
                name, t.msgtype or "", int(t.msgcount), first.get(name), last.get(name)
            )
        return infos

    def _raw(
        self, topics: set[str] | None, start_ns: int | None, stop_ns: int | None
    ) -> Iterator[RawMessage]:
        conns = [c for c in self._reader.connections if topics is None or c.topic in topics]
        if not conns:
            return
        last_t: int | None = None
        errors = _iteration_errors()
        try:
            for conn, t_ns, raw in self._reader.messages(
                connections=conns, start=start_ns, stop=stop_ns
            ):
                last_t = t_ns
                yield conn.topic, t_ns, conn.msgtype, raw
            return
        except errors as exc:
            detail = " ".join(str(a) for a in exc.args) or type(exc).__name__
        where = f"t={(last_t - self.start_ns) / 1e9:.3f} s" if last_t is not None else "the start"
        if self._continue_with is not None:
            yield from self._continue(topics, start_ns, stop_ns, last_t, detail, where)
            return
        self._warn(
            key=("stop", start_ns, stop_ns),
            message=f"{self.path}: damaged data ({detail}); replay stopped after {where}",
        )

    def _continue(
        self,
        topics: set[str] | None,
        start_ns: int | None,
        stop_ns: int | None,
        last_t: int | None,
        detail: str,
        where: str,
    ) -> Iterator[RawMessage]:
        """After damage part-way: `continue_with`'s reader yields the rest of the window, from
        just after the last message replayed; its warnings become this reader's."""
        assert self._continue_with is not None
        self._warn(
            key=("resume", start_ns, stop_ns),
            message=f"{self.path}: damaged data after {where} ({detail}); skipping the damaged "
            "chunk(s) and reading the rest of the bag sequentially",
        )
        rest = self._continue_with(self, detail)
        try:
            after = start_ns if last_t is None else max(last_t + 1, start_ns or 0)
            yield from rest.raw_messages(topics=topics, start_ns=after, stop_ns=stop_ns)
        finally:
            for w in rest.warnings:
                self._warn(key=("resume", w), message=w)
            rest.close()

    def deserialize(self, topic: str, msgtype: str, data: Payload) -> object:
        return self._reader.deserialize(bytes(data), msgtype)

    def close(self) -> None:
        reader = getattr(self, "_reader", None)
        if reader is not None and reader.stack is not None:
            reader.close()
