"""`open_log(path)`: which reader reads a log, and what takes over when it meets damage.

The one place that knows the formats and the fallbacks between them (the backends know only
their own format and `replay.base`):

- A directory with metadata.yaml is a ROS2 bag: one uncompressed .mcap file -> the MCAP reader;
  sqlite3 storage -> the sqlite3 reader; several or zstd-compressed .mcap files -> the split-MCAP
  reader; any other storage -> rosbags' AnyReader.
- A file is picked by its magic bytes (MCAP magic, `#ROSBAG V2.0`, `SQLite format 3`), then its
  suffix must agree.
- A ROS1 bag is read through its index with rosbags. When the index cannot be read, the bag is
  read front to back by the salvage reader instead; when damage stops the indexed read part-way,
  the salvage reader goes on from just after the last message replayed (`continue_with`).
  Split ROS1 bags and other AnyReader formats stop at damage with a warning saying where.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from replay.backends.ros2_bag import load_metadata
from replay.base import MCAP_MAGIC, ROS1_MAGIC, SQLITE_MAGIC, LogReader
from replay.errors import LogCorruptError, LogFormatError


def open_log(path: str | Path | Sequence[str | Path]) -> LogReader:
    """Open a log, picking the reader from the path and the file's magic bytes.

    Accepts a ROS1 `.bag` (or a list of split `.bag` files, merged), a ROS2 bag directory
    (metadata.yaml; sqlite3 or mcap storage), a bare `.db3`, or a plain `.mcap` (profile ros2 ->
    cdr, ros1 -> ROS1 encoding). Raises LogFormatError (missing, empty, not a log, unknown
    suffix) or LogCorruptError (damaged with nothing salvageable); messages name the file.
    """
    if not isinstance(path, (str, Path)):
        return _open_split_ros1([Path(p) for p in path])
    p = Path(path)
    if not p.exists():
        raise LogFormatError(f"{p}: no such file or directory; check the log path")
    if p.is_dir():
        return _open_ros2_dir(p)
    magic = _check_file(p)
    if magic.startswith(MCAP_MAGIC):
        from replay.backends.mcap_file import McapLog

        return McapLog(p)
    if magic.startswith(ROS1_MAGIC[:12]):
        if p.suffix != ".bag":
            raise LogFormatError(
                f"{p}: looks like a ROS1 bag but is not named *.bag; rename it to end in .bag"
            )
        return _open_ros1(p)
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
    """The first 16 bytes of a non-empty regular file."""
    if not p.is_file():
        raise LogFormatError(f"{p}: not a regular file; pass a log file or a ROS2 bag directory")
    if p.stat().st_size == 0:
        raise LogFormatError(f"{p}: file is empty (0 bytes); re-record or re-copy the log")
    with p.open("rb") as f:
        return f.read(16)


# --- ROS1 -------------------------------------------------------------------------------------
def _open_ros1(p: Path) -> LogReader:
    """Indexed read with rosbags, continued by the salvage reader after damage part-way; the
    salvage reader alone when the index cannot be read (the original error if it finds nothing)."""
    from replay.backends.ros1_salvage import Ros1SalvageLog
    from replay.backends.rosbags_any import RosbagsLog

    try:
        return RosbagsLog([p], format_name="ros1", continue_with=_salvage_after)
    except LogCorruptError as exc:
        reason = str(exc.__cause__ or exc)
        try:
            return Ros1SalvageLog(p, reason=reason)
        except LogCorruptError:
            raise exc from exc.__cause__


def _salvage_after(indexed: LogReader, reason: str) -> LogReader:
    """The sequential reader that takes over a single ROS1 bag whose indexed read hit damage."""
    from replay.backends.ros1_salvage import Ros1SalvageLog

    return Ros1SalvageLog.continuing(indexed, reason=reason)


def _open_split_ros1(paths: list[Path]) -> LogReader:
    """Several split ROS1 bags merged by rosbags (damage stops the read with a warning)."""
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


# --- ROS2 bag directories ---------------------------------------------------------------------
def _open_ros2_dir(p: Path) -> LogReader:
    """A ROS2 bag directory, by its metadata.yaml's storage (module docstring)."""
    if not (p / "metadata.yaml").is_file():
        inner = sorted(x.name for x in p.iterdir() if x.suffix in (".db3", ".mcap", ".bag"))
        hint = f" (it holds {', '.join(inner)}: open that file directly)" if inner else ""
        raise LogFormatError(f"{p}: directory has no metadata.yaml, so it is not a ROS2 bag{hint}")
    meta = load_metadata(p)
    storage = str(meta.get("storage_identifier", ""))
    files = [p / str(f) for f in meta.get("relative_file_paths", []) or []]
    compression = str(meta.get("compression_mode", "") or "").lower()
    if (
        storage == "mcap"
        and len(files) == 1
        and compression in ("", "none")
        and files[0].suffix == ".mcap"
    ):
        if not files[0].is_file():
            raise LogFormatError(f"{p}: bag file {files[0].name} listed in metadata.yaml is missing")
        if files[0].stat().st_size == 0:
            raise LogFormatError(f"{files[0]}: file is empty (0 bytes); re-record or re-copy the log")
        from replay.backends.mcap_file import McapLog

        return McapLog(files[0], display_path=p, format_name="ros2-mcap")
    if storage in ("sqlite3", ""):
        from replay.backends.ros2_sqlite import Ros2SqliteLog

        return Ros2SqliteLog(p, meta=meta)
    if storage == "mcap":
        from replay.backends.ros2_mcap_split import Ros2McapSplitLog

        return Ros2McapSplitLog(p, meta)
    from replay.backends.rosbags_any import RosbagsLog

    return RosbagsLog([p], format_name=f"ros2-{storage}")
