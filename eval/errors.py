"""User-facing errors of the CLI. An `InputError` is printed as one line and exits with code 2."""

from __future__ import annotations


class InputError(Exception):
    """Bad input: a file or field is wrong. Message: '<file>: <field>: what is wrong; what to do'."""

    def __init__(self, message: str, *, path: str | None = None, field: str | None = None):
        self.path = path
        self.field = field
        parts = [p for p in (path, field) if p]
        super().__init__(": ".join([*parts, message]) if parts else message)
