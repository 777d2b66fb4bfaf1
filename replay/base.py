"""The reader interface every log format implements, and the types it shares with them.

A `LogReader` is a context manager. `messages()` yields `(topic, log_time_ns, record)` merged in
log-time order, lazily, decoding only the requested topics into `replay.types` values. Damage is
handled where the format allows: the intact part is replayed and `reader.warnings` (also emitted
with `warnings.warn(..., LogWarning)`) says what was skipped or where replay stopped.
A stamp going backwards within a topic is reported as a warning; records stay in log order.

A backend implements three hooks: `_raw` (undecoded messages in log-time order), `deserialize`
(bytes -> message object) and `close`, and fills `_infos` and `_span` when it opens the log.
Which backend reads a path, and what takes over when one meets damage, is `replay.factory`'s.
"""

from __future__ import annotations

import warnings as _warnings
from abc import ABC, abstractmethod
from collections.abc import Hashable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import TypeAlias

from replay.decode import decoder_for
from replay.errors import LogError, LogFormatError, MissingTopicError
from replay.types import Record, StaticTransform

# First bytes of each file format (`replay.factory` picks the reader by them).
MCAP_MAGIC = b"\x89MCAP0\r\n"
ROS1_MAGIC = b"#ROSBAG V2.0\n"
SQLITE_MAGIC = b"SQLite format 3\x00"

Payload: TypeAlias = "bytes | memoryview"
"""A message as the log stores it (serialised; a memoryview into a chunk where that saves a copy)."""

RawMessage: TypeAlias = "tuple[str, int, str, Payload]"
"""(topic, log_time_ns, msgtype, payload) of one undecoded message."""


class LogWarning(UserWarning):
    """A log was damaged or odd but could (partly) be replayed."""


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a log. first_ns/last_ns are log times; None when the format does not say
    without a full scan (use `LogReader.scan_topics()`)."""

    name: str
    msgtype: str
    count: int
    first_ns: int | None
    last_ns: int | None


def _fmt_s(t_ns: int, start_ns: int) -> str:
    return f"{(t_ns - start_ns) / 1e9:.3f} s"


class LogReader(ABC):
    """The interface every format backend implements (see module docstring)."""

    path: Path
    format_name: str = "?"

    def __init__(self, path: Path, *, emit_warnings: bool = True) -> None:
        """`emit_warnings=False` for a reader whose warnings another reader relays (they are
        still collected in `warnings`)."""
        self.path = path
        self.paths: list[Path] = [path]
        """The files (or bag folder) the log is read from; a backend that reads several sets it."""
        self.warnings: list[str] = []
        self.emit_warnings = emit_warnings
        self.count_mismatches: list[str] = []
        """Topics whose message count disagrees with the log's own metadata (ROS2 bags)."""
        self._warned: set[Hashable] = set()
        # set by the backend when it opens the log
        self._infos: dict[str, TopicInfo] | None = None
        self._span: tuple[int, int] | None = None

    # --- metadata (backends fill _infos and _span) -------------------------------------
    def topics(self) -> dict[str, TopicInfo]:
        """Topics by name (cheap: from the log's index/summary where there is one)."""
        return dict(self._infos or {})

    @property
    def start_ns(self) -> int:
        """Log time of the first message (ns); 0 for a log without messages."""
        return self._span[0] if self._span else 0

    @property
    def end_ns(self) -> int:
        """Log time of the last message (ns); 0 for a log without messages."""
        return self._span[1] if self._span else 0

    # --- backend hooks -------------------------------------------------------------------

    @abstractmethod
    def _raw(
        self, topics: set[str] | None, start_ns: int | None, stop_ns: int | None
    ) -> Iterator[RawMessage]:
        """Undecoded messages of `topics` (None: all) in log-time order, within [start, stop)."""

    @abstractmethod
    def deserialize(self, topic: str, msgtype: str, data: Payload) -> object:
        """Serialised bytes of a `msgtype` message on `topic` -> a message object with the
        ROS fields as attributes (what `replay.decode` reads)."""

    @abstractmethod
    def close(self) -> None:
        """Release files. Idempotent."""

    # --- shared behaviour ----------------------------------------------------------------
    def __enter__(self) -> LogReader:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def _warn(self, message: str, *, key: Hashable = None) -> None:
        """Record a warning once per `key` (default: the text) in reader.warnings and emit it
        as a LogWarning."""
        key = message if key is None else key
        if key in self._warned:
            return
        self._warned.add(key)
        self.warnings.append(message)
        if self.emit_warnings:
            _warnings.warn(message, LogWarning, stacklevel=3)

    @property
    def duration_ns(self) -> int:
        return max(0, self.end_ns - self.start_ns)

    def message_count(self) -> int:
        return sum(t.count for t in self.topics().values())

    def scan_topics(self) -> dict[str, TopicInfo]:
        """Topics with exact counts and first/last log times, by a raw pass if needed."""
        infos = self.topics()
        if all(t.first_ns is not None for t in infos.values()):
            return infos
        counts: dict[str, int] = {}
        first: dict[str, int] = {}
        last: dict[str, int] = {}
        for topic, t_ns, _msgtype, _data in self._raw(None, None, None):
            counts[topic] = counts.get(topic, 0) + 1
            first.setdefault(topic, t_ns)
            last[topic] = max(last.get(topic, t_ns), t_ns)
        return {
            name: TopicInfo(
                name, info.msgtype, counts.get(name, 0), first.get(name), last.get(name)
            )
            for name, info in infos.items()
        }

    def _resolve_topics(self, topics: Iterable[str] | None) -> set[str]:
        have = self.topics()
        if topics is None:
            return {n for n, t in have.items() if decoder_for(t.msgtype) is not None}
        wanted = set([topics] if isinstance(topics, str) else topics)
        missing = sorted(wanted - have.keys())
        if missing:
            raise MissingTopicError(
                f"{self.path}: topic(s) {', '.join(missing)} not in the log; it has: "
                f"{', '.join(sorted(have)) or 'no topics'}"
            )
        for name in sorted(wanted):
            msgtype = have[name].msgtype
            if decoder_for(msgtype) is None:
                raise LogFormatError(
                    f"{self.path}: topic {name} has message type {msgtype}, which vvplan cannot "
                    "decode (supported: PointCloud2, NavSatFix, Imu, Odometry, TFMessage); "
                    "remove it from the task file's topics"
                )
        return wanted

    def messages(
        self,
        *,
        topics: Iterable[str] | None = None,
        start_ns: int | None = None,
        stop_ns: int | None = None,
    ) -> Iterator[tuple[str, int, Record]]:
        """Decoded records `(topic, log_time_ns, record)` merged in log-time order, lazily.

        `topics=None` means every topic of a supported type (others are skipped); naming a
        topic the log lacks raises MissingTopicError, one of an unsupported type LogFormatError.
        Time window [start_ns, stop_ns) on log time. A TFMessage yields one StaticTransform per
        transform. An undecodable message is skipped with a warning.
        """
        wanted = self._resolve_topics(topics)
        if not wanted:
            return
        t0 = self.start_ns
        last_log: dict[str, int] = {}
        last_stamp: dict[str, int] = {}
        backwards: dict[str, int] = {}
        skipped: dict[str, int] = {}
        decoders = {name: decoder_for(self.topics()[name].msgtype) for name in wanted}
        for topic, t_ns, msgtype, data in self._raw(wanted, start_ns, stop_ns):
            decoder = decoders[topic]
            assert decoder is not None
            try:
                msg = self.deserialize(topic, msgtype, data)
                records = decoder(msg, topic=topic, log_time_ns=t_ns)
            except LogError as exc:
                skipped[topic] = skipped.get(topic, 0) + 1
                if skipped[topic] == 1:
                    self._warn(
                        f"{self.path}: {topic} at t={_fmt_s(t_ns, t0)}: bad message skipped ({exc})"
                    )
                continue
            except Exception as exc:  # noqa: BLE001 - any deserializer failure means a damaged payload
                skipped[topic] = skipped.get(topic, 0) + 1
                if skipped[topic] == 1:
                    self._warn(
                        f"{self.path}: {topic} at t={_fmt_s(t_ns, t0)}: undecodable {msgtype} skipped "
                        f"({type(exc).__name__}: {exc})"
                    )
                continue
            prev_log = last_log.get(topic)
            if prev_log is not None and t_ns < prev_log:
                self._warn(
                    f"{self.path}: {topic}: log time goes backwards at t={_fmt_s(t_ns, t0)} "
                    f"(by {(prev_log - t_ns) / 1e9:.3f} s); records kept in log order"
                )
            last_log[topic] = t_ns if prev_log is None else max(prev_log, t_ns)
            for rec in records:
                prev = last_stamp.get(topic)
                if prev is not None and rec.stamp_ns < prev and not _is_tf(rec):
                    backwards[topic] = backwards.get(topic, 0) + 1
                    if backwards[topic] == 1:
                        self._warn(
                            f"{self.path}: {topic}: header stamp goes backwards at "
                            f"t={_fmt_s(t_ns, t0)} (by {(prev - rec.stamp_ns) / 1e9:.3f} s); "
                            "records kept in log order"
                        )
                last_stamp[topic] = rec.stamp_ns if prev is None else max(prev, rec.stamp_ns)
                yield topic, t_ns, rec
        for topic, n in sorted(backwards.items()):
            if n > 1:
                self._warn(f"{self.path}: {topic}: header stamp went backwards {n} times in all")
        for topic, n in sorted(skipped.items()):
            if n > 1:
                self._warn(f"{self.path}: {topic}: {n} undecodable messages skipped in all")

    def raw_messages(
        self,
        *,
        topics: Iterable[str] | None = None,
        start_ns: int | None = None,
        stop_ns: int | None = None,
    ) -> Iterator[RawMessage]:
        """Undecoded `(topic, log_time_ns, msgtype, bytes)` in log-time order (any type);
        naming a topic the log lacks raises MissingTopicError."""
        wanted = None
        if topics is not None:
            wanted = set([topics] if isinstance(topics, str) else topics)
            missing = sorted(wanted - self.topics().keys())
            if missing:
                raise MissingTopicError(
                    f"{self.path}: topic(s) {', '.join(missing)} not in the log; it has: "
                    f"{', '.join(sorted(self.topics())) or 'no topics'}"
                )
        yield from self._raw(wanted, start_ns, stop_ns)

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.format_name} {self.path}>"


def _is_tf(rec: Record) -> bool:
    # Static transforms are latched: republished stamps may legitimately be old.
    return isinstance(rec, StaticTransform)
