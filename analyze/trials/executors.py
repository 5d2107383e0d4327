"""Executors: where the trial tasks run. `Executor.map(fn, tasks)` yields results in task order.

`InlineExecutor` runs in this process; `LocalProcessPool` in worker processes started with
"forkserver" (or "spawn"), never plain fork (a forked child would inherit the parent's MuJoCo and
EGL state), and runs again the tasks of a worker that died.
`analyze.trials.ray_executor.RayExecutor` has the same `map`.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Protocol, TypeVar

from analyze.trials.plan import TrialError
from atglab.processes import die_with

T = TypeVar("T")
R = TypeVar("R")

START_METHODS = ("forkserver", "spawn")


class Executor(Protocol):
    def map(self, fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[R]:
        """Apply `fn` to every task; yield the results in task order."""
        ...


class InlineExecutor:
    """Runs every task here, one after another (tests, or a single worker)."""

    def map(self, fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[R]:
        for task in tasks:
            yield fn(task)


@dataclass(frozen=True)
class LocalProcessPool:
    """A process pool on this machine; `fn` and the tasks must be picklable.

    Workers die with this process (atglab.lifeline). A worker that dies mid-task breaks the whole
    pool (concurrent.futures' rule), so the pool is started again for the tasks without a result,
    at most `max_retries` times; the tasks must therefore be safe to run again.
    """

    workers: int
    start_method: str = "forkserver"
    max_retries: int = 3

    def __post_init__(self) -> None:
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {self.workers}")
        if self.start_method not in START_METHODS:
            raise ValueError(f"start_method must be one of {', '.join(START_METHODS)}")
        if self.max_retries < 0:
            raise ValueError(f"max_retries must be >= 0, got {self.max_retries}")

    def map(self, fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[R]:
        context = multiprocessing.get_context(self.start_method)
        remaining = list(range(len(tasks)))  # still to yield, in task order
        finished: dict[int, R] = {}  # results that arrived before a pool broke
        deaths = 0
        while remaining:
            to_run = [i for i in remaining if i not in finished]
            pool = ProcessPoolExecutor(
                max(1, min(self.workers, len(to_run))),
                mp_context=context,
                initializer=die_with,
                initargs=(os.getpid(),),
            )
            futures = {i: pool.submit(fn, tasks[i]) for i in to_run}
            try:
                while remaining:
                    i = remaining[0]
                    result = finished.pop(i) if i in finished else futures[i].result()
                    remaining.pop(0)
                    yield result
            except BrokenProcessPool:
                deaths += 1
                if deaths > self.max_retries:
                    raise TrialError(
                        f"a worker process died {deaths} times (killed, or out of memory); "
                        f"gave up after {self.max_retries} retries"
                    ) from None
                for i, future in futures.items():
                    if future.done() and not future.cancelled() and future.exception() is None:
                        finished[i] = future.result()
            finally:
                for future in futures.values():  # after a failure, don't start the tasks queued
                    future.cancel()
                pool.shutdown(wait=True, cancel_futures=True)


def executor_for(workers: int) -> Executor:
    """One worker runs inline (no process start-up); more use a local process pool."""
    return InlineExecutor() if workers == 1 else LocalProcessPool(workers)
