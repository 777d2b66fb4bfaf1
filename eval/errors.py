"""User-facing errors and warnings of the CLI. An `InputError` is printed as one line and exits
with code 2; warnings go through `warning_channel`, one line each."""

from __future__ import annotations

import contextlib
import sys
import warnings
from collections.abc import Iterator
from typing import TextIO


class InputError(Exception):
    """Bad input: a file or field is wrong. Message: '<file>: <field>: what is wrong; what to do'."""

    def __init__(self, message: str, *, path: str | None = None, field: str | None = None):
        self.path = path
        self.field = field
        parts = [p for p in (path, field) if p]
        super().__init__(": ".join([*parts, message]) if parts else message)


@contextlib.contextmanager
def warning_channel(prefix: str, stream: TextIO | None = None) -> Iterator[None]:
    """Print Python warnings (UserWarning, RuntimeWarning from numpy/shapely, LogWarning, ...)
    as one concise line each, '<prefix>: warning: <message>', instead of the interpreter's
    two-line 'file:line: Category: message' + source text; a message repeated is printed once.
    The warning filters are left as they are (so `-W error` and pytest's filters still work)."""
    seen: set[tuple[str, str]] = set()

    def show(message: Warning | str, category: type[Warning], filename: str, lineno: int,
             file: TextIO | None = None, line: str | None = None) -> None:
        text = " ".join(str(message).split())
        key = (category.__name__, text)
        if key in seen:
            return
        seen.add(key)
        kind = "" if category is UserWarning else f" ({category.__name__})"
        out = stream if stream is not None else sys.stderr
        try:
            print(f"{prefix}: warning: {text}{kind}", file=out)
        except (OSError, ValueError):  # a closed stream must not turn a warning into a crash
            pass

    saved = warnings.showwarning
    warnings.showwarning = show
    try:
        yield
    finally:
        warnings.showwarning = saved
