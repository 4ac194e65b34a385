"""Executors: where the runs of a campaign execute. Each run is its own process either way.

- :class:`LocalExecutor` (default): N runs at a time on this machine. A small thread pool only
  waits: each thread starts one run's process (:func:`~orchestrator.campaign.execute.execute`)
  and collects it, so the runs never share an interpreter and never wait for each other's GIL.
- :class:`DaskExecutor`: the same function as Dask tasks (``dask.distributed``): a
  ``LocalCluster`` of N single-threaded worker processes, or the workers of an existing
  scheduler (``--scheduler ADDRESS``). The workers must import this package and see the FMUs
  and the campaign's output folder at the same paths (a shared file system).

Both yield results as runs finish (any order); the campaign sorts rows by run id, so the
results do not depend on the executor, the number of workers or the completion order.
"""

from __future__ import annotations

import logging
import threading
import uuid
from collections.abc import Iterator, Sequence
from concurrent.futures import Future, ThreadPoolExecutor, as_completed
from typing import Any

from .errors import ExecutorError
from .execute import _REPO, RunResult, RunTask, execute, repo_on_path

log = logging.getLogger("orchestrator.campaign")
#: Seconds to wait for a first worker of an existing scheduler that has none yet.
WAIT_FOR_WORKERS_S = 30.0
#: Seconds to wait for the connection to an existing scheduler.
CONNECT_TIMEOUT_S = 10.0


class Executor:
    """Base: ``for result in executor.run(tasks): ...``; ``cancel()`` stops, ``close()``
    releases the workers."""

    def __init__(self) -> None:
        self.workers = 1

    def run(self, tasks: Sequence[RunTask]) -> Iterator[RunResult]:
        raise NotImplementedError

    def cancel(self) -> None:
        """Drop the runs not started; stop the running ones (they are not recorded)."""

    def close(self) -> None:
        """Release the workers."""


class LocalExecutor(Executor):
    """``workers`` runs at a time, each in a fresh process of this machine."""

    def __init__(self, workers: int) -> None:
        super().__init__()
        self.workers = workers
        self._cancel = threading.Event()
        self._pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="campaign-run")
        self._futures: list[Future[RunResult]] = []

    def run(self, tasks: Sequence[RunTask]) -> Iterator[RunResult]:
        self._futures = [self._pool.submit(execute, t, self._cancel) for t in tasks]
        for fut in as_completed(self._futures):
            if not fut.cancelled():
                yield fut.result()         # execute never raises

    def cancel(self) -> None:
        self._cancel.set()
        for fut in self._futures:
            fut.cancel()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class DaskExecutor(Executor):
    """Runs as ``dask.distributed`` tasks: a LocalCluster or an existing scheduler.

    Parameters
    ----------
    workers : int
        Worker processes of the LocalCluster (one thread each); ignored with ``scheduler``.
    scheduler : str or None
        Address of an existing scheduler (``tcp://host:8786``); None starts a LocalCluster.
    """

    def __init__(self, workers: int, scheduler: str | None = None) -> None:
        super().__init__()
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise ExecutorError("the dask executor needs dask[distributed]: pip install "
                                "'dask[distributed]'") from None
        self._cluster: Any = None
        if scheduler:
            try:
                self._client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S:g}s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise ExecutorError(f"cannot connect to the Dask scheduler {scheduler}: "
                                    f"{exc}") from None
        else:
            import dask
            with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
                # a run whose worker dies is one failed "worker" row, not re-run elsewhere
                self._cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                             processes=True, dashboard_address=None,
                                             silence_logs=logging.ERROR, env=repo_on_path())
            self._client = Client(self._cluster)
        self.workers = self._check_workers(scheduler) or workers
        self._futures: list[Any] = []

    def _check_workers(self, scheduler: str | None) -> int:
        """Every worker imports the run function; returns the number of workers."""
        def probe() -> str:                # sent by value (cloudpickle): needs no import
            import orchestrator.campaign.execute as mod
            return str(mod.__file__)
        try:
            found = self._client.run(probe)
        except Exception as exc:  # noqa: BLE001 - whatever the workers raise, say what to do
            self.close()
            raise ExecutorError(
                f"the Dask workers cannot import the campaign runner ({type(exc).__name__}: "
                f"{exc}); start them with this repository on PYTHONPATH (PYTHONPATH={_REPO} "
                "dask worker ADDRESS), with the FMUs and the output folder on a shared file "
                "system") from None
        if not found and scheduler:
            try:                           # workers may still be registering
                self._client.wait_for_workers(1, timeout=WAIT_FOR_WORKERS_S)
                found = self._client.run(probe)
            except (TimeoutError, OSError):
                found = {}
            if not found:
                self.close()
                raise ExecutorError(f"the Dask scheduler {scheduler} has no workers (waited "
                                    f"{WAIT_FOR_WORKERS_S:g} s); start some with "
                                    f"PYTHONPATH={_REPO} dask worker {scheduler}")
        return len(found)

    def run(self, tasks: Sequence[RunTask]) -> Iterator[RunResult]:
        from dask.distributed import as_completed as dask_completed
        token = uuid.uuid4().hex[:8]
        by_key = {f"scv-run-{t.run_id}-{token}": t for t in tasks}
        self._futures = [self._client.submit(execute, t, key=k, pure=False, retries=0)
                         for k, t in by_key.items()]
        for fut in dask_completed(self._futures):
            task = by_key[fut.key]
            try:
                yield fut.result()
            except Exception as exc:  # noqa: BLE001 - a lost worker is one failed run
                yield RunResult(task.run_id, "failed", "worker",
                                f"the Dask task failed: {type(exc).__name__}: {exc}",
                                {m: None for m in task.metrics})

    def cancel(self) -> None:
        if self._futures:
            self._client.cancel(self._futures)

    def close(self) -> None:
        try:
            self._client.close()
        finally:
            if self._cluster is not None:
                self._cluster.close()


def make_executor(kind: str, workers: int, scheduler: str | None = None) -> Executor:
    """``local`` or ``dask`` (with a LocalCluster of ``workers``, or ``scheduler``)."""
    if kind == "dask":
        return DaskExecutor(workers, scheduler)
    if kind == "local":
        return LocalExecutor(workers)
    raise ValueError(f"unknown executor {kind!r}; use local or dask")
