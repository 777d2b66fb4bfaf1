"""ROS1 .bag files (one, or several split bags merged), ROS2 bag directories and bare .db3 files,
through rosbags' AnyReader (default typestore ROS2 Humble for bags without embedded definitions).

A ROS2 bag directory is read by our own backends: one uncompressed .mcap file by the MCAP
backend (per-chunk CRC checks, salvage of damaged files), several or zstd-compressed .mcap
files by `ros2_mcap_split`, sqlite3 storage by `ros2_sqlite`.
Damage found while iterating (rosbags ReaderError, zstd/lz4 errors) stops replay with a warning
saying where; rosbags cannot resume after a bad chunk.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from replay.errors import LogCorruptError, LogFormatError
from replay.reader import LogReader, TopicInfo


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


def open_ros2_dir(path: Path) -> LogReader:
    """A ROS2 bag directory: single uncompressed mcap storage -> McapLog, else AnyReader."""
    from ruamel.yaml import YAML

    meta_path = path / "metadata.yaml"
    try:
        meta = YAML(typ="safe").load(meta_path.read_text())
        info = meta["rosbag2_bagfile_information"]
    except Exception as exc:  # noqa: BLE001 - any YAML/shape problem means a broken metadata file
        raise LogFormatError(
            f"{meta_path}: unreadable ROS2 bag metadata ({type(exc).__name__}); restore the file or "
            "open the .db3/.mcap inside directly"
        ) from exc
    storage = str(info.get("storage_identifier", ""))
    files = [path / f for f in info.get("relative_file_paths", []) or []]
    compression = str(info.get("compression_mode", "") or "").lower()
    if (
        storage == "mcap"
        and len(files) == 1
        and compression in ("", "none")
        and files[0].suffix == ".mcap"
    ):
        if not files[0].is_file():
            raise LogFormatError(
                f"{path}: bag file {files[0].name} listed in metadata.yaml is missing"
            )
        if files[0].stat().st_size == 0:
            raise LogFormatError(
                f"{files[0]}: file is empty (0 bytes); re-record or re-copy the log"
            )
        from replay.backends.mcap_file import McapLog

        log = McapLog(files[0], display_path=path)
        log.format_name = "ros2-mcap"
        return log
    if storage in ("sqlite3", ""):
        from replay.backends.ros2_sqlite import Ros2SqliteLog

        return Ros2SqliteLog(path)
    if storage == "mcap":
        from replay.backends.ros2_mcap_split import Ros2McapSplitLog

        return Ros2McapSplitLog(path, info)
    return RosbagsLog([path], format_name=f"ros2-{storage}")


class RosbagsLog(LogReader):
    """rosbags AnyReader behind the LogReader interface."""

    def __init__(self, paths: Sequence[Path], *, format_name: str) -> None:
        from rosbags.highlevel import AnyReader, AnyReaderError
        from rosbags.typesys import Stores, get_typestore

        super().__init__(paths[0] if len(paths) == 1 else Path(", ".join(map(str, paths))))
        self.paths = list(paths)
        self.format_name = format_name
        default = get_typestore(Stores.ROS2_HUMBLE)
        try:
            self._reader = AnyReader(self.paths, default_typestore=default)
            self._reader.open()
        except (AnyReaderError, *_iteration_errors()) as exc:  # type: ignore[misc]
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
    ) -> Iterator[tuple[str, int, str, Any]]:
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
        if self.format_name == "ros1" and len(self.paths) == 1:
            yield from self._resume_ros1(topics, start_ns, stop_ns, last_t, detail, where)
            return
        self._warn(
            key=("stop", start_ns, stop_ns),
            message=f"{self.path}: damaged data ({detail}); replay stopped after {where}",
        )

    def _resume_ros1(
        self,
        topics: set[str] | None,
        start_ns: int | None,
        stop_ns: int | None,
        last_t: int | None,
        detail: str,
        where: str,
    ) -> Iterator[tuple[str, int, str, Any]]:
        """After damage inside an indexed ROS1 bag, go on reading it sequentially (bad chunks
        skipped) from just after the last message replayed."""
        from replay.backends.ros1_salvage import Ros1SalvageLog

        self._warn(
            key=("resume", start_ns, stop_ns),
            message=f"{self.path}: damaged data after {where} ({detail}); skipping the damaged "
            "chunk(s) and reading the rest of the bag sequentially",
        )
        seq = Ros1SalvageLog(self.paths[0], reason=detail, resume_after_ns=self.start_ns)
        try:
            after = start_ns if last_t is None else max(last_t + 1, start_ns or 0)
            for cid, t_ns, data in seq._iter(topics, after, stop_ns):
                conn = seq._conns[cid]
                yield conn.topic, t_ns, conn.msgtype, data
        finally:
            for w in seq.warnings:
                self._warn(key=("resume", w), message=w)
            seq.close()

    def _deserialize(self, topic: str, msgtype: str, data: Any) -> Any:
        return self._reader.deserialize(data, msgtype)

    def close(self) -> None:
        reader = getattr(self, "_reader", None)
        if reader is not None and reader.stack is not None:
            reader.close()
