"""Where a sweep's runs execute: this process, a local process pool, or a Dask cluster.

:func:`iter_rows` yields each run's row as soon as it finishes, in the order
runs finish. A run that raises in its worker (which :func:`~pinadapt.studies.sweep.run_task`
itself never does) still yields a row, with the error text. Only the loss of
the local pool (a worker process killed from outside) stops the iteration,
with :class:`~pinadapt.errors.CampaignError`: the rows already yielded are
kept and ``--resume`` runs the rest.

* ``workers=0``: one run after the other in this process (debugging).
* ``workers=k``: a :class:`concurrent.futures.ProcessPoolExecutor` of k
  processes started with ``spawn`` (no state shared with this process).
  Each worker exits within a second of this process dying (even by
  SIGKILL), instead of waiting for work forever.
* ``client``: a ``dask.distributed.Client`` (:func:`connect`); the workers
  need pinadapt installed. Dask retries a task whose worker died, and reports
  it as failed (``KilledWorker``) after its retries: that run is then a row
  with the error text.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from pinadapt.errors import CampaignError
from pinadapt.studies.sweep import SweepTask, run_task


def connect(address: str, *, timeout_s: float = 10.0) -> Any:
    """A ``dask.distributed.Client`` for the scheduler at ``address`` (e.g. ``tcp://10.0.0.5:8786``).

    Raises:
        CampaignError: dask.distributed is missing, or the scheduler cannot be reached.
    """
    try:
        from dask.distributed import Client
    except ImportError:  # pragma: no cover - a dependency
        raise CampaignError("--scheduler needs dask.distributed: pip install 'dask[distributed]'") from None
    try:
        return Client(address, timeout=timeout_s)
    except (OSError, TimeoutError, ValueError) as exc:
        raise CampaignError(f"cannot connect to the Dask scheduler at {address!r}: {exc}") from None


def iter_rows(tasks: Sequence[SweepTask], *, workers: int, client: Any = None) -> Iterator[dict[str, Any]]:
    """Run ``tasks``; yield each row as its run finishes (module docstring)."""
    if client is not None:
        yield from _dask(tasks, client)
    elif workers == 0:
        for task in tasks:
            yield run_task(task)
    else:
        yield from _pool(tasks, workers)


def failed_row(task: SweepTask, exc: BaseException) -> dict[str, Any]:
    """The row of a run whose worker failed."""
    return {"index": task.index, "completed": False, "met": False, "error": f"{type(exc).__name__}: {exc}"}


def _pool(tasks: Sequence[SweepTask], workers: int) -> Iterator[dict[str, Any]]:
    pool = ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_exit_with_parent,
        initargs=(os.getpid(),),
    )
    try:
        futures = {pool.submit(run_task, task): task for task in tasks}
        for fut in as_completed(futures):
            try:
                row = fut.result()
            except BrokenProcessPool:
                raise CampaignError(
                    "a worker process of the local pool died (killed from outside?); the finished rows are "
                    "saved: run the same command with --resume to run the rest"
                ) from None
            except Exception as exc:
                row = failed_row(futures[fut], exc)
            yield row
    finally:
        pool.shutdown(wait=False, cancel_futures=True)


def _exit_with_parent(parent: int) -> None:
    """Pool initializer: a daemon thread ends this worker once ``parent`` is gone."""

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="pinadapt-parent-watch", daemon=True).start()


def _dask(tasks: Sequence[SweepTask], client: Any) -> Iterator[dict[str, Any]]:
    from dask.distributed import as_completed as dask_completed

    futures = client.map(run_task, list(tasks), pure=False)
    by_key = {fut.key: task for fut, task in zip(futures, tasks, strict=True)}
    try:
        for fut in dask_completed(futures):
            try:
                row = fut.result()
            except Exception as exc:
                row = failed_row(by_key[fut.key], exc)
            yield row
    finally:
        client.cancel(futures)
