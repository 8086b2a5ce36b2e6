"""Executors: where units of work run. Local process pool (default) or a Dask cluster.

An executor maps one picklable, module-level function over a list of tasks and yields each
task's result as it finishes. Every unit is idempotent (see ``graspforge.store.workspace``), so an
executor may run a unit twice after a worker dies: the second run rewrites identical bytes.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any, Protocol, TypeVar

from graspforge.core.console import log
from graspforge.core.errors import InvalidInputError, StageFailedError

T = TypeVar("T")
R = TypeVar("R")

#: How many times a local pool is rebuilt after a worker process dies before giving up.
MAX_POOL_RESTARTS = 3


class Executor(Protocol):
    """Runs ``fn`` over tasks, yielding ``(task index, result)`` in completion order."""

    name: str
    workers: int

    def map_unordered(self, fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[tuple[int, R]]: ...


def available_cores() -> int:
    """Cores this process may use (respects CPU affinity / cgroup cpusets)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


@dataclass
class LocalExecutor:
    """A process pool on this machine; ``workers=1`` runs tasks inline in this process."""

    workers: int = 0
    name: str = "local"

    def __post_init__(self) -> None:
        if self.workers <= 0:
            self.workers = available_cores()

    def map_unordered(self, fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[tuple[int, R]]:
        if self.workers == 1 or len(tasks) <= 1:
            for i, task in enumerate(tasks):
                yield i, fn(task)
            return
        pending = set(range(len(tasks)))
        restarts = 0
        context = multiprocessing.get_context("forkserver")
        while pending:
            pool = ProcessPoolExecutor(max_workers=min(self.workers, len(pending)), mp_context=context)
            futures: dict[Future, int] = {pool.submit(fn, tasks[i]): i for i in sorted(pending)}
            try:
                while futures:
                    done, _ = wait(futures, return_when=FIRST_COMPLETED)
                    for fut in done:
                        i = futures.pop(fut)
                        result = fut.result()
                        pending.discard(i)
                        yield i, result
            except BrokenProcessPool:
                restarts += 1
                if restarts > MAX_POOL_RESTARTS:
                    raise StageFailedError(f"worker processes died {restarts} times; giving up") from None
                log.warning("a worker process died; restarting the pool for %d unfinished units", len(pending))
            finally:
                pool.shutdown(wait=True, cancel_futures=True)


@dataclass
class DaskExecutor:
    """Tasks on a dask.distributed cluster (``scheduler`` is its address, e.g. tcp://host:8786).

    Dask reschedules the tasks of a worker that dies; units are idempotent, so that is safe.
    """

    scheduler: str
    workers: int = 0
    name: str = "dask"

    def map_unordered(self, fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[tuple[int, R]]:
        from distributed import Client, as_completed

        with Client(self.scheduler) as client:
            self.workers = sum(client.nthreads().values())
            futures = client.map(fn, list(tasks), pure=False)
            index = {f.key: i for i, f in enumerate(futures)}
            for fut in as_completed(futures):
                yield index[fut.key], fut.result()


def make_executor(name: str = "local", *, workers: int = 0, scheduler: str | None = None) -> Executor:
    """The executor named on the command line (``local`` or ``dask``)."""
    if name == "local":
        return LocalExecutor(workers=workers)
    if name == "dask":
        if not scheduler:
            raise InvalidInputError("--executor dask needs --scheduler ADDRESS (e.g. tcp://127.0.0.1:8786)")
        return DaskExecutor(scheduler=scheduler, workers=workers)
    raise InvalidInputError(f"--executor {name!r}: unknown executor (choose local or dask)")


def describe(executor: Any) -> str:
    """A short human description, e.g. 'local ×2'."""
    return f"{executor.name} ×{executor.workers}" if executor.workers else executor.name
