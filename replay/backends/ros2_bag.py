"""What the ROS2 bag readers share: a bag directory's metadata.yaml, the storage files it lists,
how it compares with what the storage holds, and zstd file compression.

rosbag2 writes metadata after the fact, and real bags disagree with it (other offered-QoS text,
`pkg/Name` instead of `pkg/msg/Name`, topics listed in one and not the other): the storage wins
and each disagreement is a warning, passed to the reader's `warn`.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from replay.base import TopicInfo
from replay.errors import LogCorruptError, LogFormatError

Metadata = dict[str, Any]
"""The `rosbag2_bagfile_information` mapping of a metadata.yaml (YAML values, versions 1-9)."""

Warn = Callable[[str], None]


def load_metadata(bag_dir: Path) -> Metadata:
    """`rosbag2_bagfile_information` of `bag_dir/metadata.yaml`; LogFormatError if unreadable."""
    from ruamel.yaml import YAML

    meta_path = bag_dir / "metadata.yaml"
    try:
        meta = YAML(typ="safe").load(meta_path.read_text())
        info = meta["rosbag2_bagfile_information"]
        if not isinstance(info, dict):
            raise TypeError("rosbag2_bagfile_information is not a mapping")
        return info
    except Exception as exc:  # noqa: BLE001 - any YAML/shape problem means a broken metadata file
        raise LogFormatError(
            f"{meta_path}: unreadable ROS2 bag metadata ({type(exc).__name__}); restore the file or "
            "open the .db3/.mcap inside directly"
        ) from exc


def resolve_bag_files(bag_dir: Path, meta: Mapping[str, Any], pattern: str, *, warn: Warn) -> list[Path]:
    """The storage files metadata.yaml lists, resolved against the bag directory (subfolders
    kept; a listed file found elsewhere below the folder is used with a warning); every
    `pattern` file in the folder when metadata lists none (very old bags)."""
    rel = meta.get("relative_file_paths") or []
    mode = str(meta.get("compression_mode") or "").upper()
    fmt = str(meta.get("compression_format") or "").lower()
    if mode and mode != "NONE" and fmt not in ("zstd", ""):
        raise LogFormatError(
            f"{bag_dir}: compression_format {fmt!r} is not supported (rosbag2 writes zstd)"
        )
    if rel:
        files = [bag_dir / str(r) for r in rel]
    else:
        files = sorted(bag_dir.glob(pattern))
    missing = [f for f in files if not f.is_file()]
    if missing:
        # rosbag2 sometimes lists bare names for files it wrote into a subfolder (or the
        # reverse): look for the same file name anywhere below the bag directory.
        found = []
        for f in files:
            if f.is_file():
                found.append(f)
                continue
            alt = sorted(bag_dir.rglob(f.name))
            if not alt:
                break
            found.append(alt[0])
            warn(f"{bag_dir}: metadata.yaml lists {f.relative_to(bag_dir)}, found it "
                 f"at {alt[0].relative_to(bag_dir)}")
        if len(found) != len(files):
            names = ", ".join(str(f.relative_to(bag_dir)) for f in missing)
            raise LogFormatError(
                f"{bag_dir}: bag file(s) listed in metadata.yaml are missing: {names}; "
                "copy the whole bag folder"
            )
        files = found
    if not files:
        raise LogFormatError(f"{bag_dir}: metadata.yaml lists no storage files and the folder "
                             f"holds no {pattern}; copy the whole bag folder")
    return files


def compare_metadata(
    path: Path, have: Mapping[str, TopicInfo], meta: Mapping[str, Any], *, warn: Warn
) -> list[str]:
    """Warn where metadata.yaml disagrees with the storage's topics `have` (types, topics);
    returns the count mismatches (`LogReader.count_mismatches`), each also a warning."""
    listed: dict[str, tuple[str, int]] = {}
    for entry in meta.get("topics_with_message_count") or []:
        tm = (entry or {}).get("topic_metadata") or {}
        if "name" in tm:
            listed[str(tm["name"])] = (str(tm.get("type", "")), int(entry.get("message_count", 0)))
    mismatches: list[str] = []
    for name, (msgtype, n) in sorted(listed.items()):
        info = have.get(name)
        if info is None:
            warn(f"{path}: metadata.yaml lists topic {name} ({msgtype}), which "
                 "the storage does not have; ignored")
            continue
        if msgtype and msgtype != info.msgtype:
            warn(f"{path}: metadata.yaml gives topic {name} type {msgtype}, the "
                 f"storage {info.msgtype}; using the storage's")
        if n != info.count:
            text = f"{name}: metadata.yaml says {n} message(s), the storage holds {info.count}"
            mismatches.append(text)
            warn(f"{path}: message count mismatch: {text}")
    for name in sorted(set(have) - set(listed)):
        if listed:
            warn(f"{path}: topic {name} is in the storage but not in "
                 "metadata.yaml; read anyway")
    return mismatches


def zstd_decompress_file(src: Path, dst: Path) -> None:
    """Stream-decompress a `.zstd` storage file (`compression_mode: FILE`) into `dst`."""
    import zstandard

    with src.open("rb") as fin, dst.open("wb") as fout:
        zstandard.ZstdDecompressor().copy_stream(fin, fout)


class StorageFiles:
    """The storage files of one bag as their reader opens them: an empty file is refused, a
    file-compressed one (`.zstd`) is decompressed into a temporary folder that `close` removes."""

    def __init__(self) -> None:
        self._tmp: tempfile.TemporaryDirectory[str] | None = None

    def readable(self, f: Path) -> Path:
        """The path to read `f` from (itself, or its decompressed copy)."""
        if f.stat().st_size == 0:
            raise LogFormatError(f"{f}: file is empty (0 bytes); re-record or re-copy the log")
        if f.suffix != ".zstd":
            return f
        if self._tmp is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="vvplan-ros2-")
        read = Path(self._tmp.name) / f.stem
        try:
            zstd_decompress_file(f, read)
        except Exception as exc:  # noqa: BLE001 - zstandard raises ZstdError and others
            raise LogCorruptError(
                f"{f}: cannot decompress the zstd file ({exc}); the file is damaged"
            ) from exc
        return read

    def close(self) -> None:
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None
