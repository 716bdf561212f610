"""Running independent jobs in spawned worker processes, one per core."""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any, TypeVar

from threadpoolctl import threadpool_limits

Item = TypeVar("Item")


def _worker_init() -> None:
    """One BLAS/OpenMP thread per worker: the workers already use every core.

    The variable alone comes too late (a spawned worker imports NumPy, and with it OpenBLAS,
    before the initializer runs), so the already loaded thread pools are limited as well;
    the variable covers processes the worker starts.
    """
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    threadpool_limits(limits=1)


def run_parallel(function: Callable[[Item], Any], items: Iterable[Item], jobs: int,
                 on_done: Callable[[Item, Any], None] | None = None) -> None:
    """Call ``function(item)`` for every item in ``jobs`` spawned processes.

    ``on_done(item, result)`` runs in this process as each job finishes. The first job that
    raises cancels the jobs not yet started and re-raises here. "spawn": workers start clean
    (no inherited torch thread pools), at a one-off import cost.
    """
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=jobs, mp_context=context,
                             initializer=_worker_init) as pool:
        futures = {pool.submit(function, item): item for item in items}
        try:
            while futures:
                finished, _ = wait(futures, return_when=FIRST_COMPLETED)
                for future in finished:
                    item = futures.pop(future)
                    result = future.result()  # re-raises a worker's error here
                    if on_done is not None:
                        on_done(item, result)
        except BaseException:
            for future in futures:
                future.cancel()
            raise
