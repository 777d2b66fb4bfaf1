"""eval.executor: the one executor replay and bench share. Results in item order, errors in fn
as results (worker processes, Ray) or raised (in this process), a dead worker raises."""

from __future__ import annotations

import json
import math
import os

import pytest

from eval.executor import LocalExecutor, RayExecutor, TaskResult


def _run(ex, fn, items):
    try:
        return list(ex.map(fn, items))
    finally:
        ex.close()


@pytest.mark.parametrize("workers", [1, 2])
def test_results_come_back_in_item_order(workers: int) -> None:
    got = _run(LocalExecutor(workers), math.sqrt, [16.0, 1.0, 4.0, 9.0, 25.0])
    assert [r.index for r in got] == [0, 1, 2, 3, 4]
    assert [r.value for r in got] == [4.0, 1.0, 2.0, 3.0, 5.0]
    assert all(r.error is None for r in got)


def test_an_error_in_a_worker_process_is_the_result_of_that_item() -> None:
    got = _run(LocalExecutor(2), math.sqrt, [4.0, -1.0, 9.0])
    assert got[0] == TaskResult(0, 2.0) and got[2] == TaskResult(2, 3.0)
    assert got[1].value is None and got[1].error == "ValueError: math domain error"


def test_an_error_in_this_process_propagates() -> None:
    with pytest.raises(ValueError, match="math domain error"):
        _run(LocalExecutor(1), math.sqrt, [4.0, -1.0])


def test_a_dead_worker_raises_instead_of_hanging() -> None:
    with pytest.raises(RuntimeError, match="died with exit code 3"):
        _run(LocalExecutor(2), os._exit, [3, 3])


def test_breaking_out_early_stops_the_workers() -> None:
    ex = LocalExecutor(2)
    it = ex.map(math.sqrt, [1.0] * 50)
    assert next(it).value == 1.0
    it.close()  # GeneratorExit: the finally block terminates the workers
    assert ex._procs == []


def test_ray_results_in_item_order_and_errors_as_results() -> None:
    got = _run(RayExecutor(num_cpus=2), json.loads, ["3", "not json", "[2]"])
    assert [r.value for r in got] == [3, None, [2]]
    assert got[1].error is not None and "JSONDecodeError" in got[1].error
