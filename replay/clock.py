"""One time base per log: header stamps, or log (receive) times when the stamps cannot be trusted.

Header stamps are what sensors meant (a lidar sweep's start, a fix's epoch); log time is when the
recorder received the message. They usually agree within a fraction of a second. They do not
when a topic is stamped on another clock: simulation time against a wall-clock recorder (VRX
without `--use-sim-time`), a driver with an unset or free-running clock, two machines.
`detect_time_base` compares, per role topic, the first messages' header stamp with their log
time (offset = stamp - log time):
- every |offset| <= tolerance (5 s): kind "header", stamps used as they are;
- offsets far from 0 but within the tolerance of each other (one foreign clock for everything):
  kind "header", stamps shifted by the median offset onto the log clock (task `t_s` values
  are seconds after the log's first message, so they stay right);
- offsets that disagree between topics (two clocks in one log): kind "log", every record is
  stamped with its log time, with a warning that names the clocks.
"""

from __future__ import annotations

import datetime as _dt
import statistics
from collections.abc import Sequence
from dataclasses import dataclass, field

from replay.base import LogReader

TOLERANCE_S = 5.0
SAMPLES_PER_TOPIC = 5


def utc(t_ns: int) -> str:
    """ISO-8601 UTC with milliseconds, e.g. 2020-03-12T00:06:10.015Z."""
    dt = _dt.datetime.fromtimestamp(t_ns // 1_000_000_000, tz=_dt.timezone.utc)
    return dt.strftime("%Y-%m-%dT%H:%M:%S") + f".{(t_ns % 1_000_000_000) // 1_000_000:03d}Z"


@dataclass(frozen=True)
class TopicClock:
    """First header stamp and log time of a topic, their median offset (ns) over the first
    few messages, and the frame the messages are in (Odometry: its child frame, the vessel's)."""

    topic: str
    first_stamp_ns: int
    first_log_ns: int
    offset_ns: int
    frame_id: str = ""


@dataclass(frozen=True)
class TimeBase:
    """How records are stamped for pose lookup and map times (see module docstring)."""

    kind: str  # "header" | "log"
    shift_ns: int = 0  # subtracted from header stamps (kind "header")
    note: str = "header stamps (they agree with log time)"
    clocks: tuple[TopicClock, ...] = field(default=())

    def stamp(self, header_ns: int, log_ns: int) -> int:
        """The record's time on this base."""
        if self.kind == "log":
            return int(log_ns)
        return int(header_ns) - self.shift_ns

    @property
    def identity(self) -> bool:
        return self.kind == "header" and self.shift_ns == 0

    def to_json(self) -> dict[str, object]:
        return {
            "kind": self.kind,
            "shift_ns": self.shift_ns,
            "note": self.note,
            "topics": {c.topic: {"first_stamp_utc": utc(c.first_stamp_ns),
                                 "first_log_utc": utc(c.first_log_ns),
                                 "offset_s": c.offset_ns / 1e9} for c in self.clocks},
        }


def topic_clocks(
    reader: LogReader, topics: Sequence[str], *, window_s: float = 30.0
) -> list[TopicClock]:
    """Header stamp vs log time of the first few messages of each topic (decoded), in one pass
    over the start of the log (a topic not met within `window_s` of log time is read alone)."""
    from replay.types import Odometry, StaticTransform

    have = reader.topics()
    wanted = [t for t in dict.fromkeys(topics) if t in have and have[t].count > 0]
    pairs: dict[str, list[tuple[int, int]]] = {t: [] for t in wanted}
    frames: dict[str, str] = {}

    def take(topic: str, log_ns: int, rec: object) -> None:
        if isinstance(rec, StaticTransform) or len(pairs[topic]) >= SAMPLES_PER_TOPIC:
            return
        if not pairs[topic]:
            frame = rec.child_frame_id if isinstance(rec, Odometry) else getattr(rec, "frame_id", "")
            frames[topic] = str(frame).lstrip("/")
        pairs[topic].append((int(getattr(rec, "stamp_ns", log_ns)), int(log_ns)))

    if wanted:
        stop = reader.start_ns + int(window_s * 1e9)
        for topic, log_ns, rec in reader.messages(topics=wanted):
            take(topic, log_ns, rec)
            if all(len(v) >= SAMPLES_PER_TOPIC for v in pairs.values()) or log_ns > stop:
                break
    for topic in wanted:
        if not pairs[topic]:  # starts late: read it alone
            for _t, log_ns, rec in reader.messages(topics=[topic]):
                take(topic, log_ns, rec)
                if len(pairs[topic]) >= SAMPLES_PER_TOPIC:
                    break
    out = []
    for topic in wanted:
        got = pairs[topic]
        if got:
            offset = int(statistics.median(s - lg for s, lg in got))
            out.append(TopicClock(topic, got[0][0], got[0][1], offset, frames.get(topic, "")))
    return out


def detect_time_base(
    reader: LogReader, topics: Sequence[str], *, tolerance_s: float = TOLERANCE_S
) -> TimeBase:
    """The time base for these (role) topics of the log (module docstring)."""
    return time_base_from(topic_clocks(reader, topics), tolerance_s=tolerance_s)


def time_base_from(
    clock_list: Sequence[TopicClock], *, tolerance_s: float = TOLERANCE_S
) -> TimeBase:
    """`detect_time_base` on clocks already read."""
    clocks = tuple(clock_list)
    tol = int(tolerance_s * 1e9)
    if not clocks or all(abs(c.offset_ns) <= tol for c in clocks):
        return TimeBase("header", 0, "header stamps (they agree with log time)", clocks)
    offsets = [c.offset_ns for c in clocks]
    if max(offsets) - min(offsets) <= tol:
        shift = int(statistics.median(offsets))
        return TimeBase(
            "header", shift,
            f"header stamps on a clock {shift / 1e9:+.3f} s from log time (simulation time or "
            "an unsynchronised clock), shifted onto log time", clocks)
    desc = "; ".join(f"{c.topic} stamped {utc(c.first_stamp_ns)}" for c in clocks)
    return TimeBase(
        "log", 0,
        f"log (receive) times: header stamps disagree between topics by up to "
        f"{(max(offsets) - min(offsets)) / 1e9:.1f} s (two clocks: {desc})", clocks)
