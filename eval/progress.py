"""Progress bars for long runs: tqdm on a terminal, silent otherwise.

`progress_bar(total=..., desc=...)` returns a tqdm bar when stderr is a TTY (or `enabled=True`)
and a no-op object with the same small interface (`update`, `set_postfix_str`, `close`, context
manager) otherwise, so callers never branch on "are we interactive". Output goes to stderr so
that stdout stays machine-readable (tables, --json).
"""

from __future__ import annotations

import sys
from typing import Any, Protocol


class Bar(Protocol):
    def update(self, n: int = 1) -> Any: ...
    def set_postfix_str(self, s: str = "", refresh: bool = True) -> Any: ...
    def close(self) -> Any: ...
    def __enter__(self) -> Bar: ...
    def __exit__(self, *exc: object) -> Any: ...


class NullBar:
    """The bar used when not on a terminal: counts but prints nothing."""

    def __init__(self, total: int | None = None, desc: str = "") -> None:
        self.total = total
        self.desc = desc
        self.n = 0

    def update(self, n: int = 1) -> None:
        self.n += n

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        return None

    def close(self) -> None:
        return None

    def __enter__(self) -> NullBar:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def is_interactive(stream: Any = None) -> bool:
    """True when `stream` (default sys.stderr) is a terminal."""
    stream = sys.stderr if stream is None else stream
    isatty = getattr(stream, "isatty", None)
    try:
        return bool(isatty and isatty())
    except (ValueError, OSError):  # closed stream
        return False


def progress_bar(
    *,
    total: int | None,
    desc: str,
    unit: str = "it",
    enabled: bool | None = None,
    position: int | None = None,
    leave: bool = True,
) -> Bar:
    """A tqdm bar on stderr if `enabled` (None = only when stderr is a TTY), else a `NullBar`."""
    if enabled is None:
        enabled = is_interactive()
    if not enabled:
        return NullBar(total=total, desc=desc)
    from tqdm import tqdm

    return tqdm(
        total=total,
        desc=desc,
        unit=unit,
        position=position,
        leave=leave,
        file=sys.stderr,
        dynamic_ncols=True,
        smoothing=0.1,
    )
