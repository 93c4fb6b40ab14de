"""Where a study's scenarios run: one interface, local worker processes by default.

An executor takes a picklable function and chunks of work and yields ``(chunk index, results)``
as chunks finish, in any order. The chunks may be a lazy iterable: an executor draws the next
one only when a worker is free (at most :data:`IN_FLIGHT` per worker are submitted and not yet
finished), so a study of a million points never holds them all, as work or as futures.
:class:`LocalExecutor` runs them in worker processes on this machine (the ``spawn`` start
method: nothing of the parent, rclpy included, is inherited); ``workers = 1`` runs them in
this process, in order. :class:`DaskExecutor` sends them to a Dask cluster instead
(:func:`executor_for` picks one).
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
import sys
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, Protocol

#: One task's work: whatever the function given to :meth:`Executor.run` takes.
Chunk = Any
#: Chunks submitted per worker and not yet finished (one running, one waiting to start)
IN_FLIGHT = 2


def bounded(submit: Callable[[Chunk], Any], wait_one: Callable[[set[Any]], Any],
            chunks: Iterable[Chunk], limit: int) -> Iterator[tuple[int, Any]]:
    """``(chunk index, finished future)`` for every chunk, submitted through ``submit`` with
    at most ``limit`` unfinished at a time; ``wait_one(pending)`` returns one finished future
    of ``pending``."""
    pending: dict[Any, int] = {}
    source = iter(enumerate(chunks))
    exhausted = False
    while True:
        while not exhausted and len(pending) < limit:
            try:
                index, chunk = next(source)
            except StopIteration:
                exhausted = True
                break
            pending[submit(chunk)] = index
        if not pending:
            return
        done = wait_one(set(pending))
        yield pending.pop(done), done


#: The variables that set a worker's threads (numba's parallel loops, OpenBLAS), read once
#: when their library is imported.
THREAD_VARIABLES = ("NUMBA_NUM_THREADS", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")


def share_cores(threads: int) -> None:
    """A worker process's start: ``threads`` threads for each library that runs in parallel
    (the cores shared among the workers, not every worker's parallel loops on every core),
    unless the user set them. Runs before the worker imports numpy or numba."""
    for name in THREAD_VARIABLES:
        os.environ.setdefault(name, str(threads))


class Executor(Protocol):
    def run(self, fn: Callable[[Chunk], list[Any]], chunks: Iterable[Chunk]
            ) -> Iterator[tuple[int, list[Any]]]:
        """Run ``fn`` on every chunk; yield ``(index of the chunk, fn(chunk))`` as each ends
        (the chunks drawn as workers free up)."""
        ...

    def close(self) -> None:
        """Stop the workers (also after an interruption)."""
        ...


class LocalExecutor:
    """Worker processes on this machine (``workers`` of them, default: one per core)."""

    def __init__(self, workers: int | None = None) -> None:
        self.workers = max(1, workers or os.cpu_count() or 1)
        self._pool: concurrent.futures.ProcessPoolExecutor | None = None

    def run(self, fn: Callable[[Chunk], list[Any]], chunks: Iterable[Chunk]
            ) -> Iterator[tuple[int, list[Any]]]:
        if self.workers == 1:
            for index, chunk in enumerate(chunks):
                yield index, fn(chunk)
            return
        if self._pool is None:  # one pool for every run until close()
            self._pool = concurrent.futures.ProcessPoolExecutor(
                self.workers, mp_context=multiprocessing.get_context("spawn"),
                initializer=share_cores,
                initargs=(max(1, (os.cpu_count() or 1) // self.workers),))
        pool = self._pool

        def wait_one(pending: set[Any]) -> Any:
            done, _ = concurrent.futures.wait(
                pending, return_when=concurrent.futures.FIRST_COMPLETED)
            return next(iter(done))

        for index, future in bounded(lambda chunk: pool.submit(fn, chunk), wait_one, chunks,
                                     IN_FLIGHT * self.workers):
            yield index, future.result()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class DaskExecutor:
    """The chunks as tasks of a Dask cluster (``distributed``) whose scheduler is at
    ``address`` (``tcp://HOST:PORT``). Its workers need this project installed in the same
    versions; results travel back by value, so they equal a local run's."""

    def __init__(self, address: str, timeout_s: float = 10.0, client: Any = None) -> None:
        from distributed import Client

        from xy_interfaces_py.errors import InputError

        self.address = address
        self._owned = client is None
        self._futures: set[Any] = set()
        if client is not None:  # (a client of the caller's: used, not closed)
            self.client = client
            return
        try:
            self.client = Client(address, timeout=timeout_s)
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(f"no Dask scheduler reached at {address} within {timeout_s:g} s "
                             f"({type(exc).__name__}: {exc})") from None
        # a scheduler with no workers would take the tasks and never run them: wait for one
        # (saying so), then refuse
        if not self.client.scheduler_info().get("workers"):
            print(f"sweep: the Dask scheduler at {address} has no workers yet; waiting "
                  f"{timeout_s:g} s for one (--connect-timeout)", file=sys.stderr, flush=True)
            try:
                self.client.wait_for_workers(1, timeout=timeout_s)
            except (TimeoutError, OSError):
                self.client.close()
                raise InputError(f"the Dask scheduler at {address} has no workers (none "
                                 f"joined within {timeout_s:g} s): start one with `dask "
                                 f"worker {address}`") from None

    @classmethod
    def of(cls, client: Any) -> DaskExecutor:
        """An executor on a ``distributed.Client`` the caller made (and closes)."""
        return cls(str(getattr(client.scheduler, "address", "") or "its scheduler"),
                   client=client)

    def run(self, fn: Callable[[Chunk], list[Any]], chunks: Iterable[Chunk]
            ) -> Iterator[tuple[int, list[Any]]]:
        from distributed import wait

        def submit(chunk: Chunk) -> Any:
            future = self.client.submit(fn, chunk, pure=False)
            self._futures.add(future)
            return future

        def wait_one(pending: set[Any]) -> Any:
            return next(iter(wait(list(pending), return_when="FIRST_COMPLETED").done))

        # two chunks in flight per thread the cluster has when the run starts
        threads = sum(w.get("nthreads", 1) for w in
                      self.client.scheduler_info().get("workers", {}).values())
        for index, future in bounded(submit, wait_one, chunks, IN_FLIGHT * max(1, threads)):
            self._futures.discard(future)
            yield index, future.result()

    def close(self) -> None:
        for future in self._futures:
            future.cancel()
        self._futures.clear()
        if self._owned:
            self.client.close()


def executor_for(scheduler: str | None, workers: int | None,
                 connect_timeout_s: float = 10.0) -> Executor:
    """A Dask executor when a scheduler is named (the option, else the environment's
    ``DASK_SCHEDULER_ADDRESS``), else local worker processes."""
    address = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS")
    return DaskExecutor(address, connect_timeout_s) if address else LocalExecutor(workers)


def _apply(job: tuple[Callable[[Any], Any], Sequence[Any]]) -> list[Any]:
    fn, items = job
    return [fn(item) for item in items]


def mapper(executor: Executor, chunk_size: int = 1) -> Callable[[Callable[[Any], Any],
                                                                  Iterable[Any]], list[Any]]:
    """A ``map(fn, items)`` over an executor, results in the order of ``items`` (what
    ``scipy.optimize.differential_evolution(workers=...)`` takes)."""
    def run(fn: Callable[[Any], Any], items: Iterable[Any]) -> list[Any]:
        todo = list(items)
        chunks = [(fn, todo[i:i + chunk_size]) for i in range(0, len(todo), chunk_size)]
        results: list[list[Any]] = [[] for _ in chunks]
        for index, values in executor.run(_apply, chunks):
            results[index] = values
        return [value for chunk in results for value in chunk]
    return run
