"""Run manifests and atomic JSON output.

A manifest (DIR/manifest.json) records what produced a run so that it can be reproduced and
compared: git SHA (and whether the work tree had local changes), package versions, Python and
machine, the parameters, SHA-256 of every input file, the command line, start/end time (UTC,
ISO 8601) and the run status ("running", "ok", "interrupted", "failed: <error>").

`write_json_atomic` writes to a temporary file in the same directory and renames it over the
target, so a crash never leaves a half-written file; keys are written in insertion order with a
fixed float format, so the same dict gives the same bytes.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import platform
import socket
import subprocess
import sys
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

# Distributions whose versions go into every manifest (missing ones are recorded as null).
PACKAGES: tuple[str, ...] = (
    "vvplan",
    "numpy",
    "scipy",
    "shapely",
    "pyvoronoi",
    "mcap",
    "mcap-ros2-support",
    "mcap-ros1-support",
    "rosbags",
    "rerun-sdk",
    "open3d-cpu",
    "pymap3d",
    "tqdm",
    "ray",
)

_REPO = Path(__file__).resolve().parents[1]


def utc_now_iso() -> str:
    """Current UTC time, ISO 8601 with a Z suffix (second resolution plus microseconds)."""
    return _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.%fZ")


def sha256_file(path: str | Path, *, chunk_bytes: int = 1 << 20) -> str:
    """Hex SHA-256 of a file (streamed) or of every file under a directory (sorted relative
    paths and contents, for ROS2 bag folders)."""
    p = Path(path)
    h = hashlib.sha256()
    files = sorted(q for q in p.rglob("*") if q.is_file()) if p.is_dir() else [p]
    for f in files:
        if p.is_dir():
            h.update(str(f.relative_to(p)).encode() + b"\0")
        with open(f, "rb") as fh:
            while True:
                block = fh.read(chunk_bytes)
                if not block:
                    break
                h.update(block)
    return h.hexdigest()


def git_info(repo: Path = _REPO) -> dict[str, Any]:
    """{"sha": HEAD commit or None, "dirty": local changes or None} (read-only git calls)."""

    def _git(*args: str) -> str | None:
        try:
            out = subprocess.run(
                ["git", "-C", str(repo), *args],
                capture_output=True,
                text=True,
                timeout=10,
                check=True,
            )
        except (OSError, subprocess.SubprocessError):
            return None
        return out.stdout.strip()

    sha = _git("rev-parse", "HEAD")
    status = _git("status", "--porcelain", "--untracked-files=no") if sha else None
    return {"sha": sha or None, "dirty": None if status is None else bool(status)}


def package_versions(names: Iterable[str] = PACKAGES) -> dict[str, str | None]:
    from importlib import metadata

    out: dict[str, str | None] = {}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def machine_info() -> dict[str, Any]:
    cpu = None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "hostname": socket.gethostname(),
        "platform": platform.platform(),
        "python": sys.version.split()[0],
        "cpu": cpu,
        "cpu_count": os.cpu_count(),
    }


def build_manifest(
    *,
    command: Sequence[str],
    params: Mapping[str, Any],
    inputs: Sequence[str | Path],
    started_utc: str | None = None,
) -> dict[str, Any]:
    """A manifest with status "running"; `finish_manifest` completes it."""
    return {
        "tool": "vvplan",
        "command": list(command),
        "cwd": os.getcwd(),
        "started_utc": started_utc or utc_now_iso(),
        "finished_utc": None,
        "status": "running",
        "git": git_info(),
        "packages": package_versions(),
        "machine": machine_info(),
        "params": dict(params),
        "inputs": [
            {"path": str(Path(p)), "sha256": sha256_file(p) if Path(p).exists() else None}
            for p in inputs
        ],
    }


def finish_manifest(manifest: dict[str, Any], *, status: str, **extra: Any) -> dict[str, Any]:
    """Return a copy with the end time, final status and any extra keys set."""
    out = dict(manifest)
    out["finished_utc"] = utc_now_iso()
    out["status"] = status
    out.update(extra)
    return out


def _json_default(obj: Any) -> Any:
    if isinstance(obj, Path):
        return str(obj)
    try:
        import numpy as np

        if isinstance(obj, np.integer):
            return int(obj)
        if isinstance(obj, np.floating):
            return float(obj)
        if isinstance(obj, np.bool_):
            return bool(obj)
        if isinstance(obj, np.ndarray):
            return obj.tolist()
    except ImportError:  # pragma: no cover
        pass
    if hasattr(obj, "value") and isinstance(obj.value, str):  # str enums
        return obj.value
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def dumps_json(obj: Any) -> str:
    """Deterministic JSON text (insertion-ordered keys, 2-space indent, trailing newline)."""
    return json.dumps(obj, indent=2, allow_nan=False, default=_json_default) + "\n"


def write_json_atomic(path: str | Path, obj: Any) -> None:
    """Write JSON to `path` atomically (temporary file in the same directory + os.replace)."""
    from eval.formats import atomic_write_text

    atomic_write_text(path, dumps_json(obj))
