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

import copy
import datetime as _dt
import hashlib
import json
import os
import platform
import socket
import subprocess
import sys
from collections.abc import Iterable, Mapping, Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any

from eval.errors import InputError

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


@lru_cache(maxsize=1)
def provenance() -> dict[str, Any]:
    """Where and with what a run happened: {"git", "packages", "machine"} (computed once per
    process). The one source of provenance for run manifests and benchmark rows."""
    return {"git": git_info(), "packages": package_versions(), "machine": machine_info()}


def git_sha_text(git: Mapping[str, Any]) -> str | None:
    """"<sha>" or "<sha>-dirty" (local changes) from a git_info dict; None outside a checkout."""
    if not git.get("sha"):
        return None
    return str(git["sha"]) + ("-dirty" if git.get("dirty") else "")


def build_manifest(
    *,
    command: Sequence[str],
    params: Mapping[str, Any],
    inputs: Sequence[str | Path],
    started_utc: str | None = None,
    outputs: Sequence[str] | None = None,
) -> dict[str, Any]:
    """A manifest with status "running"; `finish_manifest` completes it. `outputs` lists the
    files this run writes (relative to its folder) so that a later --force run replaces exactly
    those (see `check_run_dir`)."""
    doc: dict[str, Any] = {
        "tool": "vvplan",
        "command": list(command),
        "cwd": os.getcwd(),
        "started_utc": started_utc or utc_now_iso(),
        "finished_utc": None,
        "status": "running",
        **copy.deepcopy(provenance()),
        "params": dict(params),
        "inputs": [
            {"path": str(Path(p)), "sha256": sha256_file(p) if Path(p).exists() else None}
            for p in inputs
        ],
    }
    if outputs is not None:
        doc["outputs"] = sorted({*outputs, "manifest.json"})
    return doc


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
    from eval.formats.plans import atomic_write_text

    atomic_write_text(path, dumps_json(obj))


# ------------------------------------------------------------------------------ run folders
# A run folder holds what one vvplan run wrote. Its manifest lists those files ("outputs",
# paths relative to the folder), so a later run with --force replaces exactly them and never a
# file the user put there. The golden baseline (data/baseline, README written by `vvplan demo
# --update-baseline`) is never a run folder.
BASELINE_README_HEAD = "# Baseline plans of `vvplan demo`"
_LEGACY_OUTPUTS = ("manifest.json", "metrics.json", "recording.rrd", "compare.json")


def is_baseline_dir(path: str | Path) -> bool:
    """True for a folder written by `vvplan demo --update-baseline` (its README says so)."""
    readme = Path(path) / "README.md"
    try:
        with readme.open(encoding="utf-8") as fh:
            return fh.read(len(BASELINE_README_HEAD)) == BASELINE_README_HEAD
    except (OSError, UnicodeDecodeError):
        return False


def _manifest_outputs(run_dir: Path) -> set[str] | None:
    """Files the vvplan manifest in run_dir says vvplan wrote (None: no vvplan manifest)."""
    try:
        doc = json.loads((run_dir / "manifest.json").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    if not isinstance(doc, dict) or doc.get("tool") != "vvplan":
        return None
    outs = doc.get("outputs")
    if isinstance(outs, list):
        return {str(o) for o in outs if isinstance(o, str)} | {"manifest.json"}
    # manifests written before outputs were tracked: the fixed layout of a replay run
    plans = doc.get("plans")
    names = plans if isinstance(plans, list) else []
    return set(_LEGACY_OUTPUTS) | {f"plans/{n}.json" for n in names if isinstance(n, str)}


def owned_outputs(run_dir: str | Path) -> set[str]:
    """Relative paths of the files previous vvplan runs wrote in run_dir (and in its immediate
    sub-folders that are run folders themselves, as in a many-log replay)."""
    root = Path(run_dir)
    owned = set(_manifest_outputs(root) or ())
    if root.is_dir():
        for sub in sorted(p for p in root.iterdir() if p.is_dir()):
            inner = _manifest_outputs(sub)
            if inner:
                owned |= {f"{sub.name}/{o}" for o in inner}
    return owned


def _files_under(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file() or p.is_symlink())


def check_run_dir(
    run_dir: str | Path, planned: Sequence[str], *, force: bool, flag: str = "--out"
) -> list[Path]:
    """Check that a run may write `planned` (paths relative to run_dir) into run_dir, before any
    work starts. Returns the files of earlier vvplan runs that are to be removed (with --force).

    Refused (InputError, exit 2): run_dir is a file; it is the golden baseline; it is not empty
    and force is False; with force, a planned file exists that vvplan did not write."""
    root = Path(run_dir)
    if root.exists() and not root.is_dir():
        raise InputError(f"is a file, not a folder; give a folder for {flag}", path=str(root))
    if any(is_baseline_dir(p) for p in (root, *root.resolve().parents)):
        raise InputError(
            "is (in) the golden baseline; only `vvplan demo --update-baseline` writes it; "
            f"pick another {flag}",
            path=str(root),
        )
    if not root.exists():
        return []
    present = _files_under(root)
    if not present:
        return []
    if not force:
        example = present[0] if len(present) == 1 else f"{present[0]}, ..."
        raise InputError(
            f"is not empty ({len(present)} file(s): {example}); pick a new or empty {flag}, or "
            "pass --force to replace the files an earlier vvplan run wrote there (other files "
            "are kept)",
            path=str(root),
        )
    owned = owned_outputs(root)
    foreign = sorted(set(planned) & (set(present) - owned))
    if foreign:
        raise InputError(
            f"{foreign[0]} was not written by vvplan and would be overwritten; move it away "
            "(--force only replaces vvplan's own files)",
            path=str(root),
        )
    return [root / p for p in present if p in owned]


def ensure_writable_dir(path: str | Path, *, flag: str = "--out") -> Path:
    """Create the folder (and its parents) and prove that a file can be written in it: an
    unusable output path is one InputError line before any work starts."""
    import tempfile

    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(f"is a file, not a folder; give a folder for {flag}", path=str(p))
    try:
        p.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".vvplan-probe.", dir=p)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise InputError(
            f"cannot write there ({exc.strerror or exc}); pick another {flag}", path=str(p)
        ) from None
    return p


def prepare_run_dir(
    run_dir: str | Path, planned: Sequence[str], *, force: bool, flag: str = "--out"
) -> Path:
    """`check_run_dir`, then remove the earlier run's files and make the folder writable."""
    stale = check_run_dir(run_dir, planned, force=force, flag=flag)
    for f in stale:
        try:
            f.unlink(missing_ok=True)
        except OSError as exc:
            raise InputError(f"cannot remove an earlier output ({exc.strerror})",
                             path=str(f)) from None
    return ensure_writable_dir(run_dir, flag=flag)


def check_output_file(path: str | Path, *, flag: str = "-o") -> Path:
    """An output FILE path that can be written: not a folder, and its folder can be created and
    written (checked with a probe file before any work starts)."""
    p = Path(path)
    if p.is_dir():
        raise InputError(f"is a folder; give a file name for {flag}", path=str(p))
    ensure_writable_dir(p.parent if str(p.parent) else Path("."), flag=flag)
    return p
