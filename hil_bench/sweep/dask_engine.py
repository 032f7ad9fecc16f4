"""The Dask engine (``--engine dask``): a loopback ``LocalCluster``, or an existing cluster.

Without ``--scheduler`` the engine starts a ``LocalCluster`` on 127.0.0.1 (no dashboard, one
thread per worker process: a point is single-threaded numerical code that holds the GIL). With
``--scheduler tcp://HOST:PORT`` it connects a client to that scheduler; the cluster's workers
must have the same hil-bench installed (checked before anything runs). Points travel as
:class:`~hil_bench.sweep.point.PointTask` (scenario bytes + overrides) and come back as their
run folder's files, so workers need no shared file system.
"""

from __future__ import annotations

import logging
import re
import uuid
from collections.abc import Iterator, Sequence
from types import TracebackType
from typing import Any

from hil_bench.errors import InputError
from hil_bench.sweep.point import PointOutcome, PointTask, run_point

_ADDRESS = re.compile(r"(tcp|tls)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9.-]+):([0-9]{1,5})")


def check_scheduler_address(address: str) -> str:
    """``tcp://HOST:PORT`` (or ``tls://``), checked for form (not yet for reachability)."""
    match = _ADDRESS.fullmatch(address)
    if match is None or not 0 < int(match.group(3)) < 65536:
        raise InputError("--scheduler", "", "a scheduler address tcp://HOST:PORT", repr(address))
    return address


def _hil_bench_version() -> str:
    """Run on each worker: the hil-bench version it imports (same as the client's?)."""
    import hil_bench

    return hil_bench.__version__


class DaskEngine:
    """Runs points on Dask distributed workers."""

    name = "dask"

    def __init__(
        self, workers: int | None, scheduler: str | None, connect_timeout_s: float = 10.0
    ) -> None:
        self.workers = workers
        self.scheduler = scheduler
        self.connect_timeout_s = connect_timeout_s
        self._cluster: Any = None
        self._client: Any = None

    def describe(self) -> str:
        if self.scheduler is None:
            return f"Dask LocalCluster on 127.0.0.1, {self.workers} workers"
        n = len(self._client.scheduler_info().get("workers", {})) if self._client else "?"
        return f"Dask cluster at {self.scheduler}, {n} workers"

    def __enter__(self) -> DaskEngine:
        from dask.distributed import Client, LocalCluster

        if self.scheduler is None:
            self._cluster = LocalCluster(
                host="127.0.0.1",
                dashboard_address=None,
                n_workers=self.workers,
                threads_per_worker=1,
                processes=True,
                silence_logs=logging.ERROR,
            )
            self._client = Client(self._cluster)
            return self
        try:
            self._client = Client(self.scheduler, timeout=f"{self.connect_timeout_s}s")
            self._client.wait_for_workers(1, timeout=self.connect_timeout_s)
        except (OSError, TimeoutError) as exc:
            self.__exit__(None, None, None)
            found = (
                f"{self.scheduler}: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}"
            )
            raise InputError(
                "--scheduler", "", "a reachable Dask scheduler with at least one worker", found
            ) from None
        self._check_versions()
        return self

    def _check_versions(self) -> None:
        import hil_bench

        versions = self._client.run(_hil_bench_version)
        wrong = {w: v for w, v in versions.items() if v != hil_bench.__version__}
        if wrong:
            self.__exit__(None, None, None)
            found = ", ".join(f"{w}: {v}" for w, v in sorted(wrong.items()))
            raise InputError(
                "--scheduler", "", f"workers with hil-bench {hil_bench.__version__}", found
            )

    def run(self, tasks: Sequence[PointTask]) -> Iterator[PointOutcome]:
        """Submit every task; yield the outcomes as they finish."""
        from dask.distributed import as_completed

        assert self._client is not None, "use DaskEngine as a context manager"
        token = uuid.uuid4().hex[:12]  # keys unique to this sweep on a shared cluster
        futures = [
            self._client.submit(run_point, t, key=f"hil-bench-point-{token}-{t.index}")
            for t in tasks
        ]
        for future in as_completed(futures):
            outcome = future.result()
            future.release()
            yield outcome

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None
