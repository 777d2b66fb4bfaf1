"""A `ros2 bag info`-like summary of a log: format, size, time span, and per topic the message
type, count and mean rate (Hz = (count - 1) / (last - first))."""

from __future__ import annotations

import datetime as _dt
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from replay.base import LogReader, TopicInfo
from replay.factory import open_log


@dataclass(frozen=True)
class TopicSummary:
    name: str
    msgtype: str
    count: int
    rate_hz: float | None
    first_ns: int | None
    last_ns: int | None


@dataclass(frozen=True)
class LogInfo:
    path: str
    format: str
    size_bytes: int
    start_ns: int
    end_ns: int
    duration_s: float
    message_count: int
    topics: tuple[TopicSummary, ...]
    warnings: tuple[str, ...]
    count_mismatches: tuple[str, ...] = ()
    roles: dict[str, Any] | None = None  # what a task file without topics would get

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        empty = self.message_count == 0
        # A log without messages has no time span: null, not 1970-01-01.
        d["start_ns"] = None if empty else self.start_ns
        d["end_ns"] = None if empty else self.end_ns
        d["start_utc"] = None if empty else _utc(self.start_ns)
        d["end_utc"] = None if empty else _utc(self.end_ns)
        d["count_mismatches"] = list(self.count_mismatches)
        d["roles"] = self.roles
        d["topics"] = [asdict(t) for t in self.topics]
        d["warnings"] = list(self.warnings)
        return d


def _utc(t_ns: int) -> str:
    dt = _dt.datetime.fromtimestamp(t_ns // 1_000_000_000, tz=_dt.timezone.utc)
    return dt.strftime("%Y-%m-%dT%H:%M:%S") + f".{t_ns % 1_000_000_000:09d}Z"


def _sec(t_ns: int) -> str:
    return f"{t_ns // 1_000_000_000}.{t_ns % 1_000_000_000:09d}"


def _size(path: Path) -> int:
    if path.is_dir():
        return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())
    return path.stat().st_size if path.exists() else 0


def log_info(log: str | Path | Sequence[str | Path] | LogReader, *, check: bool = False) -> LogInfo:
    """Summarise a log. `check=True` also reads every message (decompressing and CRC-checking
    each chunk) so that damage shows up in `warnings`. Message counts that disagree with a ROS2
    bag's metadata.yaml are in `count_mismatches` (and `warnings`)."""
    reader = open_log(log) if not isinstance(log, LogReader) else log
    try:
        infos = reader.scan_topics()
        if check:
            for _ in reader.raw_messages():
                pass
        topics = []
        for t in infos.values():
            rate = None
            if (
                t.count >= 2
                and t.first_ns is not None
                and t.last_ns is not None
                and t.last_ns > t.first_ns
            ):
                rate = (t.count - 1) / ((t.last_ns - t.first_ns) / 1e9)
            topics.append(TopicSummary(t.name, t.msgtype, t.count, rate, t.first_ns, t.last_ns))
        return LogInfo(
            path=str(reader.path),
            format=reader.format_name,
            size_bytes=sum(_size(p) for p in reader.paths),
            start_ns=reader.start_ns,
            end_ns=reader.end_ns,
            duration_s=reader.duration_ns / 1e9,
            message_count=sum(t.count for t in topics),
            topics=tuple(topics),
            warnings=tuple(reader.warnings),
            count_mismatches=tuple(reader.count_mismatches),
            roles=log_roles(reader, infos),
        )
    finally:
        if not isinstance(log, LogReader):
            reader.close()


def log_roles(reader: LogReader, infos: dict[str, TopicInfo] | None = None) -> dict[str, Any]:
    """What replay would use with a task file that names no topics: the topics chosen by
    message type, the time base, the vessel frame from /tf_static (each, or the error)."""
    from replay.clock import time_base_from, topic_clocks
    from replay.errors import LogError
    from replay.tf import StaticTf, find_vessel_frame
    from replay.topics import choose_topics

    out: dict[str, Any] = {}
    try:
        t = choose_topics(infos if infos is not None else reader.topics(), where=str(reader.path))
    except LogError as exc:
        out["error"] = str(exc)
        return out
    out["topics"] = {"lidar": list(t.lidar), "fix": t.fix, "imu": t.imu, "odom": t.odom}
    try:
        clocks = topic_clocks(reader, [*t.lidar, *t.pose_topics()])
        tb = time_base_from(clocks)
        out["time_base"] = {"kind": tb.kind, "note": tb.note}
        tree = StaticTf.for_log(reader, topic=t.tf_static)
        frames = [c.frame_id for c in clocks if c.frame_id]
        out["vessel_frame"] = find_vessel_frame(tree, frames, where=str(reader.path))
    except LogError as exc:
        out.setdefault("vessel_frame", None)
        out["error"] = str(exc)
    return out


def _human_size(n: int) -> str:
    size = float(n)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if size < 1024 or unit == "GiB":
            return f"{size:.1f} {unit}" if unit != "B" else f"{n} B"
        size /= 1024
    return f"{n} B"  # pragma: no cover


def format_info(info: LogInfo) -> str:
    """Human-readable text, one topic per line."""
    lines = [
        f"Path:       {info.path}",
        f"Format:     {info.format}",
        f"Size:       {_human_size(info.size_bytes)}",
        f"Duration:   {info.duration_s:.3f} s",
        f"Start:      {_utc(info.start_ns)} ({_sec(info.start_ns)})",
        f"End:        {_utc(info.end_ns)} ({_sec(info.end_ns)})",
        f"Messages:   {info.message_count}",
        f"Topics:     {len(info.topics)}",
    ]
    if info.topics:
        wn = max(len(t.name) for t in info.topics)
        wt = max(len(t.msgtype) for t in info.topics)
        wc = max(len(str(t.count)) for t in info.topics)
        for t in info.topics:
            rate = f"{t.rate_hz:8.2f} Hz" if t.rate_hz is not None else "       - Hz"
            lines.append(f"  {t.name:<{wn}}  {t.msgtype:<{wt}}  {t.count:>{wc}} msgs  {rate}")
    r = info.roles or {}
    if r.get("topics"):
        t = r["topics"]
        lines.append("Auto roles: (what replay uses when the task file names no topics)")
        lines.append(f"  lidar        {', '.join(t['lidar'])}")
        for role in ("fix", "imu", "odom"):
            lines.append(f"  {role:<12} {t[role] or '-'}")
        if r.get("time_base"):
            lines.append(f"  time base    {r['time_base']['kind']}: {r['time_base']['note']}")
        lines.append(f"  vessel frame {r.get('vessel_frame') or '-'}")
    if r.get("error"):
        lines.append(f"Auto roles: {r['error']}")
    if info.warnings:
        lines.append(f"Warnings:   {len(info.warnings)}")
        lines += [f"  - {w}" for w in info.warnings]
    return "\n".join(lines)
