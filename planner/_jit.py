"""Lazy access to the compiled loops (planner/_kernels.py).

Importing numba and loading the cached kernels takes ~0.6–0.9 s per process. Modules that only
need the planner's types (the CLI, the plan-file readers) must not pay that, and no timed plan
may pay it either: `kernels()` imports them on first use, and `VVPlanner.__init__` calls it
before any query is timed.
"""

from __future__ import annotations

from types import ModuleType


def kernels() -> ModuleType:
    """planner._kernels, imported on first call (numba, cached compiled code)."""
    from planner import _kernels

    return _kernels
