"""ROS2 bags with mcap storage in several files and/or zstd compression, one `McapLog` per file.

rosbags' reader keeps only the file names of `relative_file_paths`, so a split bag that rosbag2
wrote into a subfolder looks "missing" to it. Here every listed path is resolved against the bag
directory (subfolders kept; a bare name also found below the folder); `compression_mode: FILE`
(`.mcap.zstd`) is stream-decompressed into a temporary folder; `MESSAGE` mode decompresses
each message's zstd frame. The files are merged in log-time order; topics, counts and spans are
the union over the files (from each file's summary, else a scan), compared with metadata.yaml
like the sqlite3 reader does (`count_mismatches`).
"""

from __future__ import annotations

import heapq
from collections.abc import Iterator
from pathlib import Path

from replay.backends.mcap_file import McapLog
from replay.backends.ros2_bag import (
    Metadata,
    StorageFiles,
    compare_metadata,
    resolve_bag_files,
)
from replay.base import LogReader, Payload, RawMessage, TopicInfo
from replay.errors import LogFormatError


class Ros2McapSplitLog(LogReader):
    """A ROS2 mcap-storage bag directory with several files or zstd compression."""

    def __init__(self, path: Path, meta: Metadata) -> None:
        super().__init__(path)
        self.format_name = "ros2-mcap"
        self._storage = StorageFiles()
        self._logs: list[McapLog] = []
        mode = str(meta.get("compression_mode") or "").upper()
        self._message_zstd = mode == "MESSAGE"
        files = resolve_bag_files(path, meta, "*.mcap", warn=self._warn)
        self.paths = files
        try:
            for f in files:
                self._logs.append(self._open(f))
        except BaseException:
            self.close()
            raise
        for log in self._logs:
            for w in log.warnings:
                self._warn(w)
        infos: dict[str, TopicInfo] = {}
        for log in self._logs:
            for name, t in log.scan_topics().items():
                prev = infos.get(name)
                if prev is None:
                    infos[name] = t
                    continue
                firsts = [v for v in (prev.first_ns, t.first_ns) if v is not None]
                lasts = [v for v in (prev.last_ns, t.last_ns) if v is not None]
                infos[name] = TopicInfo(name, prev.msgtype, prev.count + t.count,
                                        min(firsts) if firsts else None,
                                        max(lasts) if lasts else None)
        self._infos = dict(sorted(infos.items()))
        firsts = [t.first_ns for t in infos.values() if t.first_ns is not None and t.count]
        lasts = [t.last_ns for t in infos.values() if t.last_ns is not None and t.count]
        self._span = (min(firsts), max(lasts)) if firsts else None
        self.count_mismatches += compare_metadata(self.path, self.topics(), meta, warn=self._warn)

    def _open(self, f: Path) -> McapLog:
        read = self._storage.readable(f)
        return McapLog(read, display_path=f, emit_warnings=False)  # relayed by this reader

    def _raw(
        self, topics: set[str] | None, start_ns: int | None, stop_ns: int | None
    ) -> Iterator[RawMessage]:
        def keyed(k: int, log: McapLog) -> Iterator[tuple[int, int, int, str, str, Payload]]:
            have = log.topics()
            sel = None if topics is None else {t for t in topics if t in have}
            if sel is not None and not sel:
                return
            raw = log.raw_messages(topics=sel, start_ns=start_ns, stop_ns=stop_ns)
            for i, (topic, t_ns, msgtype, data) in enumerate(raw):
                yield t_ns, k, i, topic, msgtype, data

        streams = [keyed(k, log) for k, log in enumerate(self._logs)]
        try:
            for t_ns, _k, _i, topic, msgtype, data in heapq.merge(*streams):
                if self._message_zstd:
                    plain = self._unzstd(bytes(data), topic, t_ns)
                    if plain is None:
                        continue
                    data = plain
                yield topic, t_ns, msgtype, data
        finally:
            for log in self._logs:
                for w in log.warnings:
                    self._warn(w)

    def _unzstd(self, data: bytes, topic: str, t_ns: int) -> bytes | None:
        import zstandard

        try:
            out: bytes = zstandard.ZstdDecompressor().decompressobj().decompress(data)
            return out
        except zstandard.ZstdError as exc:
            self._warn(f"{self.path}: {topic} at t={(t_ns - self.start_ns) / 1e9:.3f} s: "
                       f"undecompressable message skipped ({exc})", key=("zstd", topic))
            return None

    def deserialize(self, topic: str, msgtype: str, data: Payload) -> object:
        for log in self._logs:
            if topic in log.topics():
                return log.deserialize(topic, msgtype, data)
        raise LogFormatError(f"{self.path}: topic {topic} is in none of the bag's files")

    def close(self) -> None:
        for log in self._logs:
            log.close()
        self._logs = []
        self._storage.close()
