"""`open_log(path)`: one reader interface over ROS1 .bag, ROS2 bags (sqlite3 or mcap storage),
bare .db3 and plain .mcap (ROS2 cdr or ROS1 encoding).

A `LogReader` is a context manager. `messages()` yields `(topic, log_time_ns, record)` merged in
log-time order, lazily, decoding only the requested topics into `replay.types` values. Damage is
handled where the format allows: the intact part is replayed and `reader.warnings` (also emitted
with `warnings.warn(..., LogWarning)`) says what was skipped or where replay stopped.
A stamp going backwards within a topic is reported as a warning; records stay in log order.

Format selection (`open_log`): a directory with metadata.yaml is a ROS2 bag; a file is picked by
its magic bytes (MCAP magic, `#ROSBAG V2.0`, `SQLite format 3`) and then its suffix.
"""

from __future__ import annotations

import warnings as _warnings
from abc import ABC, abstractmethod
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

from replay.decode import decoder_for
from replay.errors import LogCorruptError, LogError, LogFormatError, MissingTopicError
from replay.types import Record, StaticTransform

MCAP_MAGIC = b"\x89MCAP0\r\n"
ROS1_MAGIC = b"#ROSBAG V2.0\n"
SQLITE_MAGIC = b"SQLite format 3\x00"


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

    def __init__(self, path: Path) -> None:
        self.path = path
        self.warnings: list[str] = []
        self._warned: set[Any] = set()
        self._emit_warnings = True  # False for helper readers whose warnings another reader relays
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
    ) -> Iterator[tuple[str, int, str, Any]]:
        """(topic, log_time_ns, msgtype, serialized bytes) in log-time order, within [start, stop)."""

    @abstractmethod
    def _deserialize(self, topic: str, msgtype: str, data: Any) -> Any:
        """Serialized bytes -> a message object with ROS field attributes."""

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

    def _warn(self, message: str, *, key: Any = None) -> None:
        """Record a warning once per `key` (default: the text) in reader.warnings and emit it
        as a LogWarning."""
        key = message if key is None else key
        if key in self._warned:
            return
        self._warned.add(key)
        self.warnings.append(message)
        if self._emit_warnings:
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
                msg = self._deserialize(topic, msgtype, data)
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
    ) -> Iterator[tuple[str, int, str, Any]]:
        """Undecoded `(topic, log_time_ns, msgtype, bytes)` in log-time order (any type)."""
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


def _sniff(path: Path) -> bytes:
    with path.open("rb") as f:
        return f.read(16)


def open_log(path: str | Path | Sequence[str | Path]) -> LogReader:
    """Open a log, picking the reader from the path and the file's magic bytes.

    Accepts a ROS1 `.bag` (or a list of split `.bag` files, merged), a ROS2 bag directory
    (metadata.yaml; sqlite3 or mcap storage), a bare `.db3`, or a plain `.mcap` (profile ros2 ->
    cdr, ros1 -> ROS1 encoding). Raises LogFormatError (missing, empty, not a log, unknown
    suffix) or LogCorruptError (damaged with nothing salvageable); messages name the file.
    """
    if not isinstance(path, (str, Path)):
        paths = [Path(p) for p in path]
        if len(paths) == 1:
            return open_log(paths[0])
        if not paths or any(p.suffix != ".bag" for p in paths):
            raise LogFormatError(
                f"{', '.join(map(str, paths)) or '(none)'}: only split ROS1 .bag files can be opened together"
            )
        for p in paths:
            _check_file(p)
        from replay.backends.rosbags_any import RosbagsLog

        return RosbagsLog(paths, format_name="ros1")
    p = Path(path)
    if not p.exists():
        raise LogFormatError(f"{p}: no such file or directory; check the log path")
    if p.is_dir():
        return _open_dir(p)
    magic = _check_file(p)
    if magic.startswith(MCAP_MAGIC):
        from replay.backends.mcap_file import McapLog

        return McapLog(p)
    if magic.startswith(ROS1_MAGIC[:12]):
        if p.suffix != ".bag":
            raise LogFormatError(
                f"{p}: looks like a ROS1 bag but is not named *.bag; rename it to end in .bag"
            )
        from replay.backends.ros1_salvage import Ros1SalvageLog
        from replay.backends.rosbags_any import RosbagsLog

        try:
            return RosbagsLog([p], format_name="ros1")
        except LogCorruptError as exc:
            reason = str(exc.__cause__ or exc)
            try:
                return Ros1SalvageLog(p, reason=reason)
            except LogCorruptError:
                raise exc from exc.__cause__
    if magic.startswith(SQLITE_MAGIC):
        if p.suffix != ".db3":
            raise LogFormatError(
                f"{p}: looks like a ROS2 sqlite3 bag but is not named *.db3; rename it"
            )
        from replay.backends.ros2_sqlite import Ros2SqliteLog

        return Ros2SqliteLog(p)
    kind = {".bag": "ROS1 bag", ".mcap": "MCAP file", ".db3": "ROS2 sqlite3 bag"}.get(p.suffix)
    if kind:
        raise LogFormatError(
            f"{p}: not a valid {kind} (wrong magic bytes); the file is damaged or mislabelled"
        )
    raise LogFormatError(
        f"{p}: not a log vvplan can read (expected a ROS1 .bag, a ROS2 bag directory, a .db3 or an .mcap)"
    )


def _check_file(p: Path) -> bytes:
    if not p.is_file():
        raise LogFormatError(f"{p}: not a regular file; pass a log file or a ROS2 bag directory")
    if p.stat().st_size == 0:
        raise LogFormatError(f"{p}: file is empty (0 bytes); re-record or re-copy the log")
    return _sniff(p)


def _open_dir(p: Path) -> LogReader:
    meta = p / "metadata.yaml"
    if not meta.is_file():
        inner = sorted(x.name for x in p.iterdir() if x.suffix in (".db3", ".mcap", ".bag"))
        hint = f" (it holds {', '.join(inner)}: open that file directly)" if inner else ""
        raise LogFormatError(f"{p}: directory has no metadata.yaml, so it is not a ROS2 bag{hint}")
    from replay.backends.rosbags_any import open_ros2_dir

    return open_ros2_dir(p)
