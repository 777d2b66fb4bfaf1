"""Lazy access to the compiled loops (planner/_kernels.py).

Importing numba and loading the cached kernels takes ~0.6–0.9 s per process. Modules that only
need the planner's types (the CLI, the plan-file readers) must not pay that, and no timed plan
may pay it either: `kernels()` imports them on first use, and `VVPlanner.__init__` calls it
before any query is timed.

numba's import leaves ~80 000 objects tracked by Python's cyclic garbage collector, and every
full collection walks them all: 12 → 43 ms per collection, measured, and one such collection
landed in a field leg of every third planner. So after the import the collector runs once and
`gc.freeze()` moves the objects alive then (numba's, and whatever the process holds at that
moment) to the permanent generation, which later collections skip. The price: an object alive
at that moment that later becomes part of a reference cycle is not reclaimed.
"""

from __future__ import annotations

import gc
from types import ModuleType

_loaded: list[ModuleType] = []


def kernels() -> ModuleType:
    """planner._kernels, imported on first call (numba, cached compiled code)."""
    if not _loaded:
        from planner import _kernels

        gc.collect()
        gc.freeze()
        _loaded.append(_kernels)
    return _loaded[0]
