"""Termination conditions for anytime planning (after OMPL's PlannerTerminationCondition).

A condition is a callable returning True when the planner must stop. Conditions combine with
`any_of`; `Cancel` can be triggered from another thread. The planner checks the condition inside
its loop and reports *why* it stopped via `reason()`.

    cond = any_of(deadline(0.2), max_iterations(50))
    while not cond(): ...
"""

from __future__ import annotations

import abc
import math
import threading
import time
from collections.abc import Callable

from planner.types import TerminationReason


class TerminationCondition(abc.ABC):
    """Base class: `__call__()` is True when planning must stop."""

    @abc.abstractmethod
    def __call__(self) -> bool:
        """True when the planner must stop."""

    def reason(self) -> TerminationReason | None:
        """Why the condition fired (None if it has not)."""
        return None

    def start(self) -> None:  # noqa: B027 - optional hook, a no-op by default
        """Called once by the planner when solve() begins (deadlines start counting here)."""

    def on_iteration(self) -> None:  # noqa: B027 - optional hook, a no-op by default
        """Called by the planner after each completed iteration."""

    def max_wait_s(self) -> float | None:
        """How long (s, perf_counter time) the condition surely stays False if no iteration
        ends meanwhile: math.inf for a condition that changes only at iterations, the time
        left for a deadline, None when unknown (another thread may fire it). The planner
        waits that long for a long build before it looks again (None: it polls every 2 ms;
        planner.geometry.Builds)."""
        return None


class Never(TerminationCondition):
    """Run to completion."""

    def __call__(self) -> bool:
        return False

    def max_wait_s(self) -> float | None:
        return math.inf


class Deadline(TerminationCondition):
    """Fires `seconds` after `start()` (monotonic clock)."""

    def __init__(self, seconds: float, *, clock: Callable[[], float] = time.perf_counter):
        if not seconds >= 0:
            raise ValueError(f"deadline must be >= 0 s, got {seconds!r}")
        self.seconds = float(seconds)
        self._clock = clock
        self._t0: float | None = None

    def start(self) -> None:
        self._t0 = self._clock()

    def remaining_s(self) -> float:
        if self._t0 is None:
            return self.seconds
        return self.seconds - (self._clock() - self._t0)

    def __call__(self) -> bool:
        if self._t0 is None:
            self.start()
        return self.remaining_s() <= 0.0

    def reason(self) -> TerminationReason | None:
        return TerminationReason.DEADLINE if self._t0 is not None and self() else None

    def max_wait_s(self) -> float | None:
        if self._clock is not time.perf_counter:
            return None              # another clock: its seconds need not be ours
        return max(0.0, self.remaining_s())


class MaxIterations(TerminationCondition):
    """Fires after `n` completed iterations."""

    def __init__(self, n: int):
        if n < 0:
            raise ValueError(f"iteration cap must be >= 0, got {n}")
        self.n = int(n)
        self.count = 0

    def start(self) -> None:
        self.count = 0

    def on_iteration(self) -> None:
        self.count += 1

    def __call__(self) -> bool:
        return self.count >= self.n

    def reason(self) -> TerminationReason | None:
        return TerminationReason.ITERATION_CAP if self() else None

    def max_wait_s(self) -> float | None:
        return 0.0 if self() else math.inf


class Cancel(TerminationCondition):
    """Fires once `terminate()` has been called (thread-safe)."""

    def __init__(self) -> None:
        self._event = threading.Event()

    def terminate(self) -> None:
        self._event.set()

    def __call__(self) -> bool:
        return self._event.is_set()

    def reason(self) -> TerminationReason | None:
        return TerminationReason.CANCELLED if self() else None


class AnyOf(TerminationCondition):
    """Fires when any member fires; reports the first member's reason that fired."""

    def __init__(self, *conds: TerminationCondition):
        self.conds = tuple(conds)

    def start(self) -> None:
        for c in self.conds:
            c.start()

    def on_iteration(self) -> None:
        for c in self.conds:
            c.on_iteration()

    def __call__(self) -> bool:
        return any(c() for c in self.conds)

    def reason(self) -> TerminationReason | None:
        for c in self.conds:
            r = c.reason()
            if r is not None:
                return r
        return None

    def max_wait_s(self) -> float | None:
        waits = [c.max_wait_s() for c in self.conds]
        if any(w is None for w in waits):
            return None
        return min((w for w in waits if w is not None), default=math.inf)


def deadline(seconds: float) -> Deadline:
    return Deadline(seconds)


def max_iterations(n: int) -> MaxIterations:
    return MaxIterations(n)


def any_of(*conds: TerminationCondition) -> AnyOf:
    return AnyOf(*conds)
