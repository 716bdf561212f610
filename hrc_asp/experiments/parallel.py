"""Running independent jobs in spawned worker processes, one per core."""

from __future__ import annotations

import multiprocessing
import os
import threading
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any, TypeVar

from threadpoolctl import threadpool_limits

Item = TypeVar("Item")


def _exit_with_parent() -> None:
    """End this worker as soon as the process that started it is gone.

    A pool's workers otherwise outlive a parent that was killed (``kill -9``): they finish
    their jobs, write their results where nobody reads them, then wait for work forever.
    :func:`multiprocessing.parent_process` watches the parent on every platform (a pipe the
    parent holds open on POSIX, its process handle on Windows), unlike Linux's
    ``PR_SET_PDEATHSIG``, which fires when the parent's *thread* ends.
    """
    parent = multiprocessing.parent_process()
    if parent is None:  # not a multiprocessing child
        return

    def watch() -> None:
        parent.join()  # returns once the parent has exited, however it ended
        os._exit(1)  # at once: the job's half-done work is the parent's to redo on resume

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _worker_init() -> None:
    """Start the watch of :func:`_exit_with_parent`, and one BLAS/OpenMP thread per worker:
    the workers already use every core.

    The variable alone comes too late (a spawned worker imports NumPy, and with it OpenBLAS,
    before the initializer runs), so the already loaded thread pools are limited as well;
    the variable covers processes the worker starts.
    """
    _exit_with_parent()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    threadpool_limits(limits=1)


def run_parallel(function: Callable[[Item], Any], items: Iterable[Item], jobs: int,
                 on_done: Callable[[Item, Any], None] | None = None) -> None:
    """Call ``function(item)`` for every item in ``jobs`` spawned processes.

    ``on_done(item, result)`` runs in this process as each job finishes. The first job that
    raises cancels the jobs not yet started and re-raises here. "spawn": workers start clean
    (no inherited torch thread pools), at a one-off import cost. A worker ends as soon as
    this process is gone, even killed with no chance to stop them.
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
