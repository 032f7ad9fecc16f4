"""The local engine: a process pool on this host (``--engine local``, the default).

Workers are started with ``spawn`` (fresh interpreters, as Dask's are), so a point never
inherits state from the client; each worker runs points one after another.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from types import TracebackType

from hil_bench.sweep.point import PointOutcome, PointTask, run_point


class LocalEngine:
    """Runs points in a :class:`~concurrent.futures.ProcessPoolExecutor` of ``workers``."""

    name = "local"

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self._pool: ProcessPoolExecutor | None = None

    def describe(self) -> str:
        return f"local process pool, {self.workers} workers"

    def __enter__(self) -> LocalEngine:
        self._pool = ProcessPoolExecutor(
            max_workers=self.workers, mp_context=multiprocessing.get_context("spawn")
        )
        return self

    def run(self, tasks: Sequence[PointTask]) -> Iterator[PointOutcome]:
        """Submit every task; yield the outcomes as they finish."""
        assert self._pool is not None, "use LocalEngine as a context manager"
        futures: list[Future[PointOutcome]] = [self._pool.submit(run_point, t) for t in tasks]
        for future in as_completed(futures):
            yield future.result()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
