"""Where a study's scenarios run: one interface, local worker processes by default.

An executor takes a picklable function and chunks of work and yields ``(chunk index, results)``
as chunks finish, in any order. :class:`LocalExecutor` runs them in worker processes on this
machine (the ``spawn`` start method: nothing of the parent, rclpy included, is inherited);
``workers = 1`` runs them in this process, in order.
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Protocol

#: One task's work: whatever the function given to :meth:`Executor.run` takes.
Chunk = Any


class Executor(Protocol):
    def run(self, fn: Callable[[Chunk], list[Any]], chunks: Sequence[Chunk]
            ) -> Iterator[tuple[int, list[Any]]]:
        """Run ``fn`` on every chunk; yield ``(index of the chunk, fn(chunk))`` as each ends."""
        ...

    def close(self) -> None:
        """Stop the workers (also after an interruption)."""
        ...


class LocalExecutor:
    """Worker processes on this machine (``workers`` of them, default: one per core)."""

    def __init__(self, workers: int | None = None) -> None:
        self.workers = max(1, workers or os.cpu_count() or 1)
        self._pool: concurrent.futures.ProcessPoolExecutor | None = None

    def run(self, fn: Callable[[Chunk], list[Any]], chunks: Sequence[Chunk]
            ) -> Iterator[tuple[int, list[Any]]]:
        if self.workers == 1:
            for index, chunk in enumerate(chunks):
                yield index, fn(chunk)
            return
        self._pool = concurrent.futures.ProcessPoolExecutor(
            self.workers, mp_context=multiprocessing.get_context("spawn"))
        futures = {self._pool.submit(fn, chunk): i for i, chunk in enumerate(chunks)}
        for future in concurrent.futures.as_completed(futures):
            yield futures[future], future.result()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
