"""One executor for the replay pipeline and the benchmark.

`executor.map(fn, items)` applies a picklable module-level function to every item and yields a
`TaskResult` per item IN ITEM ORDER, whichever executor or worker count ran it:

- `LocalExecutor(workers=1)` runs in this process (the timing reference); an exception raised
  by `fn` propagates unchanged.
- `LocalExecutor(workers=N)` uses N spawned worker processes (fork is unsafe with rerun, Ray
  and BLAS threads). The pool is hand-rolled (item indices in, results out over two
  multiprocessing queues, re-ordered here) rather than multiprocessing.Pool, whose terminate()
  can deadlock after a Ctrl-C while an idle worker holds the task-queue lock. An exception in
  `fn` comes back as the result's `error`; a worker that dies (e.g. the OOM killer) raises
  RuntimeError instead of hanging the run. Ctrl-C: with `worker_sigint=False` the workers
  ignore SIGINT and the parent terminates them; with `worker_sigint=True` they see it too (a
  replay finalises its run folder) and get `grace_s` to finish before they are terminated.
- `RayExecutor(address)` submits Ray tasks to the cluster at `address`, or to a local Ray
  instance with `num_cpus`; at most `max_in_flight` tasks at once (default 2 x the cluster's
  CPUs), so an interrupted run wastes little work; a task Ray could not run comes back as the
  result's `error`; Ctrl-C cancels the tasks in flight.

`close()` releases the workers (or the Ray instance this executor started); call it in a
finally block, also after an early `break` out of `map`.
"""

from __future__ import annotations

import multiprocessing as mp
import queue
import signal
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Generic, Protocol, TypeVar

from eval.errors import InputError

T = TypeVar("T")
R = TypeVar("R")


@dataclass(frozen=True)
class TaskResult(Generic[R]):
    """The outcome of fn(items[index]): its value, or the error text ("Type: message")."""

    index: int
    value: R | None
    error: str | None = None


class Executor(Protocol):
    def map(self, fn: Callable[[T], R], items: Sequence[T]) -> Iterator[TaskResult[R]]: ...

    def close(self) -> None: ...


def _worker_main(fn: Callable[[Any], Any], items: Sequence[Any], tasks: Any, results: Any,
                 see_sigint: bool) -> None:
    """A local worker process: run item indices from `tasks` until the None sentinel. With
    `see_sigint`, Ctrl-C interrupts the item at hand (fn may catch it and return) and the
    worker takes no further item."""
    stop = False

    def on_sigint(signum: int, frame: Any) -> None:
        nonlocal stop
        stop = True
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, on_sigint if see_sigint else signal.SIG_IGN)
    while not stop:
        try:
            i = tasks.get()
            if i is None:
                return
            results.put((i, fn(items[i]), None))
        except KeyboardInterrupt:
            return
        except Exception as exc:  # noqa: BLE001 - handed to the parent
            results.put((i, None, f"{type(exc).__name__}: {exc}"))


class LocalExecutor:
    """This process (`workers` = 1) or that many spawned worker processes (see module doc)."""

    def __init__(self, workers: int = 1, *, worker_sigint: bool = False,
                 grace_s: float = 0.0) -> None:
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.workers = int(workers)
        self.worker_sigint = worker_sigint
        self.grace_s = float(grace_s)
        self._procs: list[Any] = []

    def map(self, fn: Callable[[T], R], items: Sequence[T]) -> Iterator[TaskResult[R]]:
        items = list(items)
        if self.workers == 1:
            for i, item in enumerate(items):
                yield TaskResult(i, fn(item))
            return
        ctx = mp.get_context("spawn")
        tasks, results = ctx.Queue(), ctx.Queue()
        tasks.cancel_join_thread()  # never block exit on undelivered item indices
        for i in range(len(items)):
            tasks.put(i)
        n = min(self.workers, max(1, len(items)))
        for _ in range(n):
            tasks.put(None)
        self._procs = [
            ctx.Process(target=_worker_main,
                        args=(fn, items, tasks, results, self.worker_sigint), daemon=True)
            for _ in range(n)
        ]
        for p in self._procs:
            p.start()
        done: dict[int, TaskResult[R]] = {}
        interrupted = False
        try:
            for want in range(len(items)):
                while want not in done:
                    try:
                        i, value, err = results.get(timeout=0.5)
                    except queue.Empty:
                        dead = [p for p in self._procs if p.exitcode not in (None, 0)]
                        if dead:
                            raise RuntimeError(
                                f"worker pid {dead[0].pid} died with exit code "
                                f"{dead[0].exitcode}") from None
                        continue
                    done[i] = TaskResult(i, value, err)
                yield done.pop(want)
        except KeyboardInterrupt:
            interrupted = True
            raise
        finally:
            self._stop(grace_s=self.grace_s if interrupted and self.worker_sigint else 0.0)

    def _stop(self, *, grace_s: float) -> None:
        if grace_s > 0:  # interrupted workers finish what they write on Ctrl-C
            for p in self._procs:
                p.join(timeout=grace_s)
        self.close()

    def close(self) -> None:
        for p in self._procs:
            if p.is_alive():
                p.terminate()
        for p in self._procs:
            p.join(timeout=5)
            if p.is_alive():
                p.kill()
                p.join(timeout=5)
        self._procs = []


class RayExecutor:
    """Ray tasks on the cluster at `address`, or on a local Ray instance (see module doc)."""

    def __init__(self, address: str | None = None, *, num_cpus: int | None = None,
                 max_in_flight: int | None = None) -> None:
        self.address = address
        self.num_cpus = num_cpus
        self.max_in_flight = max_in_flight
        self._started = False

    def map(self, fn: Callable[[T], R], items: Sequence[T]) -> Iterator[TaskResult[R]]:
        try:
            import ray
        except ImportError as exc:
            raise InputError(
                "--executor ray needs the 'ray' package (pip install 'vvplan[ray]')"
            ) from exc
        items = list(items)
        if not ray.is_initialized():
            if self.address:
                ray.init(address=self.address, log_to_driver=False)
            else:
                ray.init(num_cpus=self.num_cpus, include_dashboard=False, log_to_driver=False)
            self._started = True
        remote = ray.remote(num_cpus=1, max_retries=0)(fn)
        window = self.max_in_flight or max(2, 2 * int(ray.cluster_resources().get("CPU", 1)))
        pending: dict[int, Any] = {}
        nxt = 0
        try:
            for i in range(len(items)):
                while nxt < len(items) and len(pending) < window:
                    pending[nxt] = remote.remote(items[nxt])
                    nxt += 1
                ref = pending.pop(i)
                try:
                    value = ray.get(ref)
                except ray.exceptions.RayError as exc:  # fn raised, or the worker died
                    yield TaskResult(i, None, f"ray: {exc}")
                    continue
                yield TaskResult(i, value)
        except KeyboardInterrupt:
            for ref in pending.values():
                ray.cancel(ref, force=True)
            raise

    def close(self) -> None:
        if self._started:
            import ray

            ray.shutdown()
            self._started = False
