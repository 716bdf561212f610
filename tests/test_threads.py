"""Study workers and the training commands run NumPy's BLAS (and torch) on the threads asked for."""

from __future__ import annotations

import torch
from threadpoolctl import threadpool_info, threadpool_limits

from hrc_asp.cli.common import limit_threads
from hrc_asp.experiments.parallel import run_parallel


def blas_threads(_: object = None) -> list[int]:
    """Thread counts of the BLAS libraries loaded in this process."""
    return [pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas"]


def test_a_study_worker_runs_one_blas_thread(monkeypatch):
    # NumPy (and its BLAS) is loaded in a spawned worker before the pool's initializer runs,
    # so OMP_NUM_THREADS alone would not reach it. The worker inherits two BLAS threads from
    # this environment, so the test fails without the worker's limit whatever BLAS would pick.
    for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        monkeypatch.setenv(name, "2")
    seen: list[list[int]] = []
    run_parallel(blas_threads, [0], jobs=1, on_done=lambda item, threads: seen.append(threads))
    assert seen and seen[0] and all(threads == 1 for threads in seen[0]), seen


def test_limit_threads_sets_blas_and_torch_threads():
    torch_threads = torch.get_num_threads()
    try:
        with threadpool_limits(limits=2):  # restores the process's limits on exit
            limit_threads(1)
            assert blas_threads() and set(blas_threads()) == {1}
            assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(torch_threads)
